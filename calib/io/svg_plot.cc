// Standalone SVG line / scatter plots; see svg_plot.h.
#include "calib/io/svg_plot.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <system_error>
#include <vector>

namespace mmcal {
namespace {

constexpr double kPadFraction = 0.05;  // axis padding on each side of the data
constexpr double kTickFontPx = 11;
constexpr double kLabelFontPx = 13;
constexpr double kTitleFontPx = 15;
constexpr double kLegendFontPx = 12;
constexpr double kCharWidthEm = 0.6;  // mean glyph advance of a sans font
constexpr double kLegendRowPx = 18;
constexpr double kLegendSamplePx = 24;
constexpr double kTickLengthPx = 5;
constexpr double kMinAreaPx = 40;  // smallest plot area kept by the margins
constexpr int kMinSizePx = 100;
constexpr double kMarkerRadiusPx = 3;
constexpr double kErrorCapPx = 3;  // half width of an error bar's caps
constexpr const char* kGridColour = "#e0e0e0";
constexpr const char* kAxisColour = "#333333";
constexpr const char* kBandColour = "#c8c8c8";
constexpr const char* kRefLineColour = "#555555";
constexpr const char* kDash = "6,4";
// Tableau 10: distinguishable, also for most colour-blind readers.
constexpr const char* kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728",
                                    "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                                    "#bcbd22", "#17becf"};
constexpr std::size_t kPaletteSize = sizeof(kPalette) / sizeof(kPalette[0]);

// Fixed-point pixel coordinate with 2 decimals; std::to_chars never looks at
// the locale. Non-finite values (never produced by the layout) and -0.00 are
// written as 0.00 so that the document stays valid and canonical.
std::string Px(double v) {
  if (!std::isfinite(v) || std::fabs(v) < 0.005) return "0.00";
  char buf[64];
  const auto res =
      std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, 2);
  if (res.ec != std::errc()) return "0.00";
  return std::string(buf, res.ptr);
}

// A tick value like printf("%.*g", digits, v) in the "C" locale.
std::string TickText(double v, int digits) {
  if (!std::isfinite(v)) return "0";
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v,
                                 std::chars_format::general, digits);
  if (res.ec != std::errc()) return "0";
  return std::string(buf, res.ptr);
}

// Estimated rendered width of `text`: code points times a mean advance.
double TextWidthPx(const std::string& text, double font_px) {
  std::size_t code_points = 0;
  for (const char c : text) {
    if ((static_cast<unsigned char>(c) & 0xC0) != 0x80) ++code_points;
  }
  return static_cast<double>(code_points) * font_px * kCharWidthEm;
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void Add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool Empty() const { return lo > hi; }
};

// y in axis units: log10(y) on a log axis (NaN for y <= 0), else y.
double AxisY(double y, bool log_y) {
  if (!log_y) return y;
  return y > 0 ? std::log10(y) : std::numeric_limits<double>::quiet_NaN();
}

// Ranges of all finite data in axis units (x linear, y maybe log10).
void DataRanges(const SvgPlot& plot, Range* x, Range* y) {
  const bool lg = plot.log_y;
  for (const SvgSeries& s : plot.series) {
    const std::size_t n = std::min(s.x.size(), s.y.size());
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(AxisY(s.y[i], lg))) {
        continue;
      }
      x->Add(s.x[i]);
      y->Add(AxisY(s.y[i], lg));
      if (i < s.y_error.size() && std::isfinite(s.y_error[i])) {
        const double e = std::fabs(s.y_error[i]);
        y->Add(AxisY(s.y[i] - e, lg));
        y->Add(AxisY(s.y[i] + e, lg));
      }
    }
  }
  for (const SvgBand& b : plot.bands) {
    y->Add(AxisY(b.y_lo, lg));
    y->Add(AxisY(b.y_hi, lg));
  }
  for (const SvgHLine& h : plot.hlines) y->Add(AxisY(h.y, lg));
  for (const SvgVLine& v : plot.vlines) x->Add(v.x);
  for (const SvgXBand& b : plot.x_bands) {
    x->Add(b.x_lo);
    x->Add(b.x_hi);
  }
  if (!plot.x_tick_labels.empty()) {
    x->Add(0);
    x->Add(static_cast<double>(plot.x_tick_labels.size() - 1));
  }
}

// The drawn range: [0, 1] without data, a range of width max(1, |v| / 5)
// around a single value v, then `pad` (a fraction of the span, or with
// categories half a category) on each side.
void PadRange(const Range& data, bool categorical, double* lo, double* hi) {
  if (data.Empty()) {
    *lo = 0;
    *hi = 1;
    return;
  }
  *lo = data.lo;
  *hi = data.hi;
  if (!(*hi - *lo > 0) || !std::isfinite(*hi - *lo)) {
    const double v = std::isfinite(*hi - *lo) ? *lo : 0;
    const double half = std::max(0.5, 0.1 * std::fabs(v));
    *lo = v - half;
    *hi = v + half;
  }
  const double pad = categorical ? 0.5 : kPadFraction * (*hi - *lo);
  *lo -= pad;
  *hi += pad;
}

// Multiples of a 1, 2 or 5 x 10^k step inside [lo, hi]: the step giving a
// count in [4, 8] closest to 6, else the least outside; sets the number of
// significant digits that tell the ticks apart.
std::vector<double> NiceTicks(double lo, double hi, int* digits) {
  const double span = hi - lo;
  const int e0 = static_cast<int>(std::floor(std::log10(span)));
  double best_step = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  int best_e = e0;
  for (int e = e0 - 2; e <= e0 + 1; ++e) {
    for (const double m : {1.0, 2.0, 5.0}) {
      const double step = m * std::pow(10.0, e);
      const double count =
          std::floor(hi / step + 1e-9) - std::ceil(lo / step - 1e-9) + 1;
      double cost = std::fabs(count - 6);
      if (count < 4) cost += 10 * (4 - count);
      if (count > 8) cost += 10 * (count - 8);
      if (cost < best_cost) {
        best_cost = cost;
        best_step = step;
        best_e = e;
      }
    }
  }
  const double magnitude = std::max(std::fabs(lo), std::fabs(hi));
  const int mag_e = static_cast<int>(std::floor(std::log10(magnitude)));
  *digits = std::clamp(mag_e - best_e + 1, 6, 15);
  std::vector<double> ticks;
  const auto k_lo = static_cast<long long>(std::ceil(lo / best_step - 1e-9));
  const auto k_hi = static_cast<long long>(std::floor(hi / best_step + 1e-9));
  for (long long k = k_lo; k <= k_hi; ++k) {
    ticks.push_back(static_cast<double>(k) * best_step);
  }
  return ticks;
}

// Powers of ten inside [lo, hi] (log10 units), widening the range to whole
// decades when it holds fewer than two; at most ~8 by taking every n-th.
std::vector<double> LogTicks(double* lo, double* hi) {
  auto k_lo = static_cast<long long>(std::ceil(*lo - 1e-9));
  auto k_hi = static_cast<long long>(std::floor(*hi + 1e-9));
  if (k_hi - k_lo < 1) {
    *lo = std::floor(*lo);
    *hi = std::ceil(*hi);
    if (*hi - *lo < 1) *hi = *lo + 1;
    k_lo = static_cast<long long>(*lo);
    k_hi = static_cast<long long>(*hi);
  }
  const long long stride = std::max(1LL, (k_hi - k_lo + 8) / 8);
  std::vector<double> ticks;
  for (long long k = k_lo; k <= k_hi; ++k) {
    if (k % stride == 0) ticks.push_back(std::pow(10.0, k));
  }
  return ticks;
}

// Kinds of legend entries, each with its own sample.
enum class LegendKind { kSeries, kBand, kLine };

struct LegendEntry {
  LegendKind kind;
  std::string label;
  std::string colour;
  bool line = false;     // series: drawn joined; kLine: always
  bool markers = false;  // series: drawn with markers
  bool dashed = false;   // kLine: dashed
};

std::string SeriesColour(const SvgSeries& s, std::size_t index) {
  return s.colour.empty() ? kPalette[index % kPaletteSize] : s.colour;
}

std::string OrDefault(const std::string& colour, const char* fallback) {
  return colour.empty() ? fallback : colour;
}

std::vector<LegendEntry> LegendEntries(const SvgPlot& plot) {
  std::vector<LegendEntry> entries;
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    const SvgSeries& s = plot.series[i];
    if (s.label.empty()) continue;
    entries.push_back({LegendKind::kSeries, s.label, SeriesColour(s, i), s.line,
                       s.markers || !s.line, false});
  }
  for (const SvgBand& b : plot.bands) {
    if (b.label.empty()) continue;
    entries.push_back({LegendKind::kBand, b.label,
                       OrDefault(b.colour, kBandColour), false, false, false});
  }
  for (const SvgXBand& b : plot.x_bands) {
    if (b.label.empty()) continue;
    entries.push_back({LegendKind::kBand, b.label,
                       OrDefault(b.colour, kBandColour), false, false, false});
  }
  for (const SvgHLine& h : plot.hlines) {
    if (h.label.empty()) continue;
    entries.push_back({LegendKind::kLine, h.label,
                       OrDefault(h.colour, kRefLineColour), true, false,
                       h.dashed});
  }
  for (const SvgVLine& v : plot.vlines) {
    if (v.label.empty()) continue;
    entries.push_back({LegendKind::kLine, v.label,
                       OrDefault(v.colour, kRefLineColour), true, false,
                       v.dashed});
  }
  return entries;
}

// Shrinks the margins *a and *b together so that `size - a - b` keeps at
// least kMinAreaPx.
void FitMargins(double size, double* a, double* b) {
  const double avail = size - kMinAreaPx;
  if (*a + *b <= avail) return;
  const double f = avail / (*a + *b);
  *a *= f;
  *b *= f;
}

// Significant digits of the x and y tick labels.
struct TickDigits {
  int x = 6, y = 6;
};

SvgPlotLayout Layout(const SvgPlot& plot, TickDigits* digits) {
  SvgPlotLayout l;
  l.log_y = plot.log_y;
  const bool categorical = !plot.x_tick_labels.empty();
  Range xr, yr;
  DataRanges(plot, &xr, &yr);
  PadRange(xr, categorical, &l.x_min, &l.x_max);
  double y_lo = 0, y_hi = 1;
  PadRange(yr, false, &y_lo, &y_hi);
  if (categorical) {
    for (std::size_t k = 0; k < plot.x_tick_labels.size(); ++k) {
      l.x_ticks.push_back(static_cast<double>(k));
    }
  } else {
    l.x_ticks = NiceTicks(l.x_min, l.x_max, &digits->x);
  }
  if (plot.log_y) {
    l.y_ticks = LogTicks(&y_lo, &y_hi);
    l.y_min = std::pow(10.0, y_lo);
    l.y_max = std::pow(10.0, y_hi);
  } else {
    l.y_ticks = NiceTicks(y_lo, y_hi, &digits->y);
    l.y_min = y_lo;
    l.y_max = y_hi;
  }
  const double width = std::max(plot.width_px, kMinSizePx);
  const double height = std::max(plot.height_px, kMinSizePx);
  double tick_w = 0;
  for (const double t : l.y_ticks) {
    tick_w = std::max(tick_w, TextWidthPx(TickText(t, digits->y), kTickFontPx));
  }
  double left = 10 + tick_w + kTickLengthPx + 4;
  if (!plot.y_label.empty()) left += kLabelFontPx + 8;
  double legend_w = 0;
  for (const LegendEntry& e : LegendEntries(plot)) {
    legend_w = std::max(legend_w, TextWidthPx(e.label, kLegendFontPx));
  }
  double right = 16;
  if (legend_w > 0) {
    right = std::min(12 + kLegendSamplePx + 6 + legend_w + 10, 0.4 * width);
  }
  FitMargins(width, &left, &right);
  l.left_px = left;
  l.right_px = width - right;
  double label_w = 0;
  for (const std::string& s : plot.x_tick_labels) {
    label_w = std::max(label_w, TextWidthPx(s, kTickFontPx));
  }
  const double category_px = (l.right_px - l.left_px) / (l.x_max - l.x_min);
  l.rotate_x_labels = categorical && label_w > 0.9 * category_px;
  double bottom = kTickLengthPx + 6 + kTickFontPx + 6;
  if (l.rotate_x_labels) {
    bottom += std::min(label_w * std::sqrt(0.5), 0.35 * height);
  }
  if (!plot.x_label.empty()) bottom += kLabelFontPx + 8;
  double top = plot.title.empty() ? 12 : kTitleFontPx + 22;
  FitMargins(height, &top, &bottom);
  l.top_px = top;
  l.bottom_px = height - bottom;
  return l;
}

// Where an element ends in pixels, clamped into the plot area: infinite (or,
// on a log axis, non-positive) values go to the edge and set *clamped.
struct Clamp {
  const SvgPlotLayout& l;
  double X(double x, bool* clamped) const {
    *clamped = !std::isfinite(x) || x < l.x_min || x > l.x_max;
    if (x <= l.x_min) return l.left_px;
    if (x >= l.x_max) return l.right_px;
    return l.XToPx(x);
  }
  double Y(double y, bool* clamped) const {
    *clamped = !std::isfinite(y) || y < l.y_min || y > l.y_max;
    if (y <= l.y_min || (l.log_y && y <= 0)) return l.bottom_px;
    if (y >= l.y_max) return l.top_px;
    return l.YToPx(y);
  }
};

void AppendLine(std::string* out, double x1, double y1, double x2, double y2,
                const std::string& colour, double width_px, bool dashed) {
  *out += "<line x1=\"" + Px(x1) + "\" y1=\"" + Px(y1) + "\" x2=\"" + Px(x2) +
          "\" y2=\"" + Px(y2) + "\" stroke=\"" + SvgEscape(colour) +
          "\" stroke-width=\"" + Px(width_px) + "\"";
  if (dashed) *out += std::string(" stroke-dasharray=\"") + kDash + "\"";
  *out += "/>\n";
}

void AppendRect(std::string* out, double x1, double y1, double x2, double y2,
                const std::string& colour, double opacity) {
  *out += "<rect x=\"" + Px(std::min(x1, x2)) + "\" y=\"" +
          Px(std::min(y1, y2)) + "\" width=\"" + Px(std::fabs(x2 - x1)) +
          "\" height=\"" + Px(std::fabs(y2 - y1)) + "\" fill=\"" +
          SvgEscape(colour) + "\" fill-opacity=\"" + Px(opacity) + "\"/>\n";
}

void AppendText(std::string* out, double x, double y, const std::string& text,
                double font_px, const char* anchor, const std::string& extra) {
  *out += "<text x=\"" + Px(x) + "\" y=\"" + Px(y) + "\" font-size=\"" +
          Px(font_px) + "\" text-anchor=\"" + anchor + "\"" + extra + ">" +
          SvgEscape(text) + "</text>\n";
}

void AppendCircle(std::string* out, double x, double y,
                  const std::string& colour) {
  *out += "<circle cx=\"" + Px(x) + "\" cy=\"" + Px(y) + "\" r=\"" +
          Px(kMarkerRadiusPx) + "\" fill=\"" + SvgEscape(colour) + "\"/>\n";
}

// Shaded bands and x bands, below everything else.
void AppendBands(const SvgPlot& plot, const SvgPlotLayout& l,
                 std::string* out) {
  const Clamp c{l};
  bool clamped = false;
  for (const SvgBand& b : plot.bands) {
    if (std::isnan(b.y_lo) || std::isnan(b.y_hi)) continue;
    if (plot.log_y && std::max(b.y_lo, b.y_hi) <= 0) continue;
    AppendRect(out, l.left_px, c.Y(b.y_hi, &clamped), l.right_px,
               c.Y(b.y_lo, &clamped), OrDefault(b.colour, kBandColour), 0.5);
  }
  for (const SvgXBand& b : plot.x_bands) {
    if (std::isnan(b.x_lo) || std::isnan(b.x_hi)) continue;
    AppendRect(out, c.X(b.x_lo, &clamped), l.top_px, c.X(b.x_hi, &clamped),
               l.bottom_px, OrDefault(b.colour, kBandColour), 0.5);
  }
}

// Grid lines, the frame, tick marks and tick labels.
void AppendAxes(const SvgPlot& plot, const SvgPlotLayout& l,
                const TickDigits& digits, std::string* out) {
  for (const double t : l.x_ticks) {
    const double x = l.XToPx(t);
    AppendLine(out, x, l.top_px, x, l.bottom_px, kGridColour, 1, false);
  }
  for (const double t : l.y_ticks) {
    const double y = l.YToPx(t);
    AppendLine(out, l.left_px, y, l.right_px, y, kGridColour, 1, false);
  }
  *out += "<rect x=\"" + Px(l.left_px) + "\" y=\"" + Px(l.top_px) +
          "\" width=\"" + Px(l.right_px - l.left_px) + "\" height=\"" +
          Px(l.bottom_px - l.top_px) + "\" fill=\"none\" stroke=\"" +
          kAxisColour + "\" stroke-width=\"1.00\"/>\n";
  const double label_y = l.bottom_px + kTickLengthPx + 4 + kTickFontPx;
  for (std::size_t k = 0; k < l.x_ticks.size(); ++k) {
    const double x = l.XToPx(l.x_ticks[k]);
    AppendLine(out, x, l.bottom_px, x, l.bottom_px + kTickLengthPx, kAxisColour,
               1, false);
    if (plot.x_tick_labels.empty()) {
      AppendText(out, x, label_y, TickText(l.x_ticks[k], digits.x), kTickFontPx,
                 "middle", "");
    } else if (l.rotate_x_labels) {
      const double y = l.bottom_px + kTickLengthPx + 4;
      AppendText(out, x, y + kTickFontPx * 0.7, plot.x_tick_labels[k],
                 kTickFontPx, "end",
                 " transform=\"rotate(-45 " + Px(x) + " " + Px(y) + ")\"");
    } else {
      AppendText(out, x, label_y, plot.x_tick_labels[k], kTickFontPx, "middle",
                 "");
    }
  }
  for (const double t : l.y_ticks) {
    const double y = l.YToPx(t);
    AppendLine(out, l.left_px - kTickLengthPx, y, l.left_px, y, kAxisColour, 1,
               false);
    AppendText(out, l.left_px - kTickLengthPx - 3, y + kTickFontPx * 0.35,
               TickText(t, digits.y), kTickFontPx, "end", "");
  }
}

// Horizontal and vertical reference lines.
void AppendRefLines(const SvgPlot& plot, const SvgPlotLayout& l,
                    std::string* out) {
  for (const SvgHLine& h : plot.hlines) {
    if (!std::isfinite(h.y) || (plot.log_y && h.y <= 0)) continue;
    const double y = l.YToPx(h.y);
    AppendLine(out, l.left_px, y, l.right_px, y,
               OrDefault(h.colour, kRefLineColour), 1.5, h.dashed);
  }
  for (const SvgVLine& v : plot.vlines) {
    if (!std::isfinite(v.x)) continue;
    const double x = l.XToPx(v.x);
    AppendLine(out, x, l.top_px, x, l.bottom_px,
               OrDefault(v.colour, kRefLineColour), 1.5, v.dashed);
  }
}

void AppendPolyline(std::string* out, const std::string& points,
                    const std::string& colour) {
  *out += "<polyline points=\"" + points + "\" fill=\"none\" stroke=\"" +
          SvgEscape(colour) + "\" stroke-width=\"1.50\"/>\n";
}

// One series: error bars, then the polyline (broken at skipped points),
// then the markers.
void AppendSeries(const SvgSeries& s, const std::string& colour,
                  const SvgPlotLayout& l, std::string* out) {
  const std::size_t n = std::min(s.x.size(), s.y.size());
  std::vector<bool> valid(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    valid[i] = std::isfinite(s.x[i]) && std::isfinite(s.y[i]) &&
               (!l.log_y || s.y[i] > 0);
  }
  const Clamp c{l};
  for (std::size_t i = 0; i < n && i < s.y_error.size(); ++i) {
    if (!valid[i] || !std::isfinite(s.y_error[i])) continue;
    const double e = std::fabs(s.y_error[i]);
    const double x = l.XToPx(s.x[i]);
    bool lo_clamped = false, hi_clamped = false;
    const double y_lo = c.Y(s.y[i] - e, &lo_clamped);
    const double y_hi = c.Y(s.y[i] + e, &hi_clamped);
    AppendLine(out, x, y_lo, x, y_hi, colour, 1, false);
    if (!lo_clamped) {
      AppendLine(out, x - kErrorCapPx, y_lo, x + kErrorCapPx, y_lo, colour, 1,
                 false);
    }
    if (!hi_clamped) {
      AppendLine(out, x - kErrorCapPx, y_hi, x + kErrorCapPx, y_hi, colour, 1,
                 false);
    }
  }
  if (s.line) {
    std::string points;
    int count = 0;
    for (std::size_t i = 0; i <= n; ++i) {
      if (i < n && valid[i]) {
        if (count++ > 0) points += " ";
        points += Px(l.XToPx(s.x[i])) + "," + Px(l.YToPx(s.y[i]));
        continue;
      }
      if (count > 1) AppendPolyline(out, points, colour);
      points.clear();
      count = 0;
    }
  }
  if (s.markers || !s.line) {
    for (std::size_t i = 0; i < n; ++i) {
      if (valid[i]) AppendCircle(out, l.XToPx(s.x[i]), l.YToPx(s.y[i]), colour);
    }
  }
}

// The legend, in the right margin from the top of the plot area.
void AppendLegend(const SvgPlot& plot, const SvgPlotLayout& l,
                  std::string* out) {
  const double x0 = l.right_px + 12;
  double y = l.top_px + kLegendRowPx / 2;
  for (const LegendEntry& e : LegendEntries(plot)) {
    const double x_mid = x0 + kLegendSamplePx / 2;
    switch (e.kind) {
      case LegendKind::kBand:
        AppendRect(out, x0, y - 5, x0 + kLegendSamplePx, y + 5, e.colour, 0.5);
        break;
      case LegendKind::kLine:
        AppendLine(out, x0, y, x0 + kLegendSamplePx, y, e.colour, 1.5,
                   e.dashed);
        break;
      case LegendKind::kSeries:
        if (e.line) {
          AppendLine(out, x0, y, x0 + kLegendSamplePx, y, e.colour, 1.5, false);
        }
        if (e.markers) AppendCircle(out, x_mid, y, e.colour);
        break;
    }
    AppendText(out, x0 + kLegendSamplePx + 6, y + kLegendFontPx * 0.35, e.label,
               kLegendFontPx, "start", "");
    y += kLegendRowPx;
  }
}

}  // namespace

bool SvgPlot::Check(std::string* why) const {
  auto fail = [why](const std::string& reason) {
    if (why != nullptr) *why = reason;
    return false;
  };
  if (width_px < kMinSizePx || height_px < kMinSizePx) {
    return fail("plot size " + std::to_string(width_px) + " x " +
                std::to_string(height_px) + " px is below 100 x 100 px");
  }
  for (std::size_t i = 0; i < series.size(); ++i) {
    const SvgSeries& s = series[i];
    const std::string name =
        "series " + std::to_string(i) + " ('" + s.label + "')";
    if (s.x.size() != s.y.size()) {
      return fail(name + " has " + std::to_string(s.x.size()) + " x but " +
                  std::to_string(s.y.size()) + " y values");
    }
    if (!s.y_error.empty() && s.y_error.size() != s.y.size()) {
      return fail(name + " has " + std::to_string(s.y.size()) + " y but " +
                  std::to_string(s.y_error.size()) + " y_error values");
    }
  }
  for (std::size_t i = 0; i < bands.size(); ++i) {
    if (bands[i].y_lo > bands[i].y_hi) {
      return fail("band " + std::to_string(i) + " ('" + bands[i].label +
                  "') has y_lo > y_hi");
    }
  }
  for (std::size_t i = 0; i < x_bands.size(); ++i) {
    if (x_bands[i].x_lo > x_bands[i].x_hi) {
      return fail("x band " + std::to_string(i) + " ('" + x_bands[i].label +
                  "') has x_lo > x_hi");
    }
  }
  if (why != nullptr) why->clear();
  return true;
}

double SvgPlotLayout::XToPx(double x) const {
  return left_px + (x - x_min) / (x_max - x_min) * (right_px - left_px);
}

double SvgPlotLayout::YToPx(double y) const {
  double t = 0;
  if (log_y) {
    const double lo = std::log10(y_min);
    t = (std::log10(y) - lo) / (std::log10(y_max) - lo);
  } else {
    t = (y - y_min) / (y_max - y_min);
  }
  return bottom_px - t * (bottom_px - top_px);
}

SvgPlotLayout LayoutSvgPlot(const SvgPlot& plot) {
  TickDigits digits;
  return Layout(plot, &digits);
}

std::string SvgEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        if (static_cast<unsigned char>(c) >= 0x20 || c == '\t' || c == '\n' ||
            c == '\r') {
          out += c;
        }
    }
  }
  return out;
}

std::string RenderSvgPlot(const SvgPlot& plot) {
  TickDigits digits;
  const SvgPlotLayout l = Layout(plot, &digits);
  const std::string w = std::to_string(std::max(plot.width_px, kMinSizePx));
  const std::string h = std::to_string(std::max(plot.height_px, kMinSizePx));
  std::string out = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + w +
                    "\" height=\"" + h + "\" viewBox=\"0 0 " + w + " " + h +
                    "\" font-family=\"sans-serif\">\n";
  out += "<rect x=\"0\" y=\"0\" width=\"" + w + "\" height=\"" + h +
         "\" fill=\"#ffffff\"/>\n";
  AppendBands(plot, l, &out);
  AppendAxes(plot, l, digits, &out);
  AppendRefLines(plot, l, &out);
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    AppendSeries(plot.series[i], SeriesColour(plot.series[i], i), l, &out);
  }
  const double width = std::max(plot.width_px, kMinSizePx);
  const double height = std::max(plot.height_px, kMinSizePx);
  if (!plot.title.empty()) {
    AppendText(&out, width / 2, kTitleFontPx + 6, plot.title, kTitleFontPx,
               "middle", " font-weight=\"bold\"");
  }
  const double mid_x = (l.left_px + l.right_px) / 2;
  if (!plot.x_label.empty()) {
    AppendText(&out, mid_x, height - 8, plot.x_label, kLabelFontPx, "middle",
               "");
  }
  if (!plot.y_label.empty()) {
    const double mid_y = (l.top_px + l.bottom_px) / 2;
    const double x = 6 + kLabelFontPx * 0.8;
    AppendText(&out, x, mid_y, plot.y_label, kLabelFontPx, "middle",
               " transform=\"rotate(-90 " + Px(x) + " " + Px(mid_y) + ")\"");
  }
  AppendLegend(plot, l, &out);
  out += "</svg>\n";
  return out;
}

}  // namespace mmcal
