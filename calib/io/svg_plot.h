// A small, dependency-free writer of standalone SVG line / scatter plots, for
// the Monte Carlo and sensitivity-sweep plots (and the HTML report that
// embeds them). Fill an SvgPlot with series, shaded bands and reference
// lines, Check() it, and RenderSvgPlot gives the whole document. The output
// is deterministic (same plot, same bytes: fixed-precision numbers written
// independently of the locale, no ids, no timestamps) and every text is
// XML-escaped. Axis ranges cover all finite data with ~5 % padding; ticks
// are "nice" (1, 2, 5 x 10^k), or powers of ten on a log10 y axis, or the
// category names of a categorical x axis.
#pragma once

#include <string>
#include <vector>

namespace mmcal {

struct SvgSeries {
  std::string label;         // legend text
  std::vector<double> x, y;  // same length; NaN points are skipped
  // Optional: the +- error bar of each point (empty: none).
  std::vector<double> y_error;
  bool line = false;  // join the points by a polyline (else markers only)
  bool markers = true;
  std::string colour;  // CSS colour; empty: from a fixed palette by index
};

struct SvgBand {  // a shaded horizontal band y_lo..y_hi over the whole x range
  double y_lo = 0, y_hi = 0;
  std::string label;
  std::string colour;  // empty: light grey
};

struct SvgHLine {
  double y = 0;
  std::string label;
  std::string colour;  // empty: dark grey
  bool dashed = true;
};

struct SvgVLine {
  double x = 0;
  std::string label;
  std::string colour;  // empty: dark grey
  bool dashed = true;
};

// A shaded vertical band (e.g. a 1-sigma interval).
struct SvgXBand {
  double x_lo = 0, x_hi = 0;
  std::string label;
  std::string colour;  // empty: light grey
};

struct SvgPlot {
  std::string title, x_label, y_label;  // axis labels carry units: "yaw (deg)"
  std::vector<SvgSeries> series;
  std::vector<SvgBand> bands;
  std::vector<SvgXBand> x_bands;
  std::vector<SvgHLine> hlines;
  std::vector<SvgVLine> vlines;
  // Categorical x axis: when not empty, tick k is labelled x_tick_labels[k] at
  // x = k (labels rotated if long); otherwise numeric "nice" ticks.
  std::vector<std::string> x_tick_labels;
  bool log_y = false;  // log10 y axis (non-positive y skipped)
  int width_px = 720, height_px = 440;
  // False (with the reason in *why, when why is not null) for a series whose
  // x, y and (non-empty) y_error sizes differ, width_px or height_px < 100,
  // or a band with y_lo > y_hi or an x band with x_lo > x_hi.
  bool Check(std::string* why) const;
};

// Where RenderSvgPlot puts things: the plot area in SVG pixels (y grows
// downwards, so top_px < bottom_px), the data range drawn across it and the
// ticks. All values are in data units, also with log_y.
struct SvgPlotLayout {
  double left_px = 0, right_px = 0;  // plot area's left and right edges
  double top_px = 0, bottom_px = 0;  // plot area's top and bottom edges
  double x_min = 0, x_max = 1;       // data x at left_px and right_px
  double y_min = 0, y_max = 1;       // data y at bottom_px and top_px
  bool log_y = false;                // y maps through log10
  std::vector<double> x_ticks;       // tick values along x (data units)
  std::vector<double> y_ticks;       // tick values along y (data units)
  bool rotate_x_labels = false;      // category labels drawn at -45 degrees

  // Pixel x of the data value x.
  double XToPx(double x) const;
  // Pixel y of the data value y (with log_y, y must be > 0).
  double YToPx(double y) const;
};

// The layout RenderSvgPlot uses for `plot`; exposed for tests and for
// callers that annotate the document.
SvgPlotLayout LayoutSvgPlot(const SvgPlot& plot);

// A complete standalone SVG document (starts with "<svg" and xmlns, ends with
// "</svg>\n"). Callers should Check() the plot first; an invalid plot still
// renders what can be drawn (only the common prefix of a series' x, y and
// y_error, sizes clamped to 100 px, inverted bands drawn as their swap).
std::string RenderSvgPlot(const SvgPlot& plot);

// `text` with & < > " ' written as XML entities (and the control characters
// XML 1.0 forbids dropped): safe in element content and attribute values.
std::string SvgEscape(const std::string& text);

}  // namespace mmcal
