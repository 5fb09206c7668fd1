#include "report/report_plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "calib/io/svg_plot.h"

namespace mmcal {
namespace {

constexpr const char* kBarColours[] = {"#1f77b4", "#ff7f0e", "#2ca02c",
                                       "#d62728", "#9467bd"};
constexpr int kNumBarColours = 5;
constexpr const char* kRejectedColour = "#d62728";
constexpr double kTitleFontPx = 15, kLabelFontPx = 13, kTickFontPx = 11;

std::string Px(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.2f", std::abs(v) < 5e-3 ? 0.0 : v);
  return buffer;
}

std::string Text(double x, double y, const std::string& text, double font_px,
                 const char* anchor, const std::string& extra = "") {
  return "<text x=\"" + Px(x) + "\" y=\"" + Px(y) + "\" font-size=\"" +
         Px(font_px) + "\" text-anchor=\"" + anchor + "\"" + extra + ">" +
         SvgEscape(text) + "</text>\n";
}

std::string Rect(double x, double y, double w, double h,
                 const std::string& fill, const std::string& extra = "") {
  return "<rect x=\"" + Px(x) + "\" y=\"" + Px(y) + "\" width=\"" + Px(w) +
         "\" height=\"" + Px(h) + "\" fill=\"" + fill + "\"" + extra + "/>\n";
}

std::string Line(double x0, double y0, double x1, double y1,
                 const std::string& stroke, double width_px) {
  return "<line x1=\"" + Px(x0) + "\" y1=\"" + Px(y0) + "\" x2=\"" + Px(x1) +
         "\" y2=\"" + Px(y1) + "\" stroke=\"" + stroke + "\" stroke-width=\"" +
         Px(width_px) + "\"/>\n";
}

// `content` appended before the closing tag of an SVG document.
std::string Annotated(const std::string& svg, const std::string& content) {
  const std::size_t end = svg.rfind("</svg>");
  if (end == std::string::npos) return svg;
  return svg.substr(0, end) + content + svg.substr(end);
}

std::string Document(double width, double height, const std::string& body) {
  return "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + Px(width) +
         "\" height=\"" + Px(height) + "\" viewBox=\"0 0 " + Px(width) + " " +
         Px(height) + "\" font-family=\"sans-serif\">\n" +
         Rect(0, 0, width, height, "white") + body + "</svg>\n";
}

// A step of 1, 2 or 5 x 10^k giving about `count` ticks over `span`.
double NiceStep(double span, int count) {
  const double raw = span / std::max(count, 1);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / p;
  return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
}

std::string TickLabel(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g", std::abs(v) < 1e-12 ? 0.0 : v);
  return buffer;
}

// A blue-white-red diverging colour of c in [-1, 1].
std::string Diverging(double c) {
  c = std::clamp(c, -1.0, 1.0);
  const auto mix = [](double a, double b, double t) {
    return static_cast<int>(std::lround(a + (b - a) * t));
  };
  int r, g, b;
  if (c < 0) {
    r = mix(255, 33, -c), g = mix(255, 102, -c), b = mix(255, 172, -c);
  } else {
    r = mix(255, 178, c), g = mix(255, 24, c), b = mix(255, 43, c);
  }
  char buffer[16];
  std::snprintf(buffer, sizeof(buffer), "#%02x%02x%02x", r, g, b);
  return buffer;
}

// A viridis-like sequential colour of t in [0, 1] (5 control points).
std::string Sequential(double t) {
  static constexpr double kStops[5][3] = {{68, 1, 84},
                                          {59, 82, 139},
                                          {33, 145, 140},
                                          {94, 201, 98},
                                          {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 4;
  const int k = std::min(static_cast<int>(t), 3);
  const double f = t - k;
  int rgb[3];
  for (int c = 0; c < 3; ++c) {
    rgb[c] = static_cast<int>(
        std::lround(kStops[k][c] + (kStops[k + 1][c] - kStops[k][c]) * f));
  }
  char buffer[16];
  std::snprintf(buffer, sizeof(buffer), "#%02x%02x%02x", rgb[0], rgb[1],
                rgb[2]);
  return buffer;
}

// The frame of an image drawn at `scale` px per image px from (x0, y0):
// the title, the border, u and v ticks and labels.
struct ImageFrame {
  double x0 = 70, y0 = 46, scale = 1;
  int width = 0, height = 0;
  double X(double u) const { return x0 + (u + 0.5) * scale; }
  double Y(double v) const { return y0 + (v + 0.5) * scale; }
};

ImageFrame MakeFrame(int width, int height, double max_width_px) {
  ImageFrame f;
  f.width = std::max(width, 1);
  f.height = std::max(height, 1);
  f.scale = std::min(max_width_px / f.width, 420.0 / f.height);
  return f;
}

std::string FrameAxes(const ImageFrame& f, const std::string& title) {
  std::string out;
  const double w = f.width * f.scale, h = f.height * f.scale;
  out += Text(f.x0 + w / 2, 22, title, kTitleFontPx, "middle",
              " font-weight=\"bold\"");
  out += Rect(f.x0, f.y0, w, h, "none", " stroke=\"#444\" stroke-width=\"1\"");
  const double step_u = NiceStep(f.width, 6), step_v = NiceStep(f.height, 5);
  for (double u = 0; u <= f.width; u += step_u) {
    const double x = f.x0 + u * f.scale;
    out += Line(x, f.y0 + h, x, f.y0 + h + 5, "#444", 1);
    out += Text(x, f.y0 + h + 18, TickLabel(u), kTickFontPx, "middle");
  }
  for (double v = 0; v <= f.height; v += step_v) {
    const double y = f.y0 + v * f.scale;
    out += Line(f.x0 - 5, y, f.x0, y, "#444", 1);
    out += Text(f.x0 - 8, y + 4, TickLabel(v), kTickFontPx, "end");
  }
  out += Text(f.x0 + w / 2, f.y0 + h + 38, "u (px)", kLabelFontPx, "middle");
  const double cy = f.y0 + h / 2;
  out += Text(18, cy, "v (px, downwards)", kLabelFontPx, "middle",
              " transform=\"rotate(-90 18 " + Px(cy) + ")\"");
  return out;
}

// A series that only widens the axes' range: an unstroked line, no
// markers, no legend entry.
SvgSeries ExtentSeries() {
  SvgSeries s;
  s.line = true;
  s.markers = false;
  s.colour = "none";
  return s;
}

// `content` inside a nested viewport of the frame's image area: what
// reaches beyond the image is cut at its border.
std::string ClippedToFrame(const ImageFrame& f, const std::string& content) {
  const std::string x = Px(f.x0), y = Px(f.y0);
  const std::string w = Px(f.width * f.scale), h = Px(f.height * f.scale);
  return "<svg x=\"" + x + "\" y=\"" + y + "\" width=\"" + w + "\" height=\"" +
         h + "\" viewBox=\"" + x + " " + y + " " + w + " " + h +
         "\" overflow=\"hidden\">\n" + content + "</svg>\n";
}

// A histogram's axes: counts on y.
SvgPlot CountPlot(const std::string& title, const std::string& x_label,
                  int width_px, int height_px) {
  SvgPlot plot;
  plot.title = title;
  plot.x_label = x_label;
  plot.y_label = "count";
  plot.width_px = width_px;
  plot.height_px = height_px;
  return plot;
}

}  // namespace

std::string HistogramSvg(const std::string& title, const std::string& x_label,
                         const std::vector<double>& values, int num_bins,
                         bool fit_normal) {
  std::vector<double> v;
  for (const double x : values) {
    if (std::isfinite(x)) v.push_back(x);
  }
  num_bins = std::max(num_bins, 1);
  SvgPlot plot = CountPlot(title, x_label, 640, 320);
  if (v.empty()) {
    plot.title = title + " (no values)";
    return RenderSvgPlot(plot);
  }
  const auto [lo_it, hi_it] = std::minmax_element(v.begin(), v.end());
  double lo = *lo_it, hi = *hi_it;
  if (hi - lo < 1e-12) {
    lo -= 0.5;
    hi += 0.5;
  }
  const double width = (hi - lo) / num_bins;
  std::vector<int> counts(num_bins, 0);
  for (const double x : v) {
    ++counts[std::min(static_cast<int>((x - lo) / width), num_bins - 1)];
  }
  const int max_count = *std::max_element(counts.begin(), counts.end());
  SvgSeries extent = ExtentSeries();  // the data range: the bars' corners
  extent.x = {lo, hi};
  extent.y = {0.0, static_cast<double>(max_count)};
  plot.series.push_back(extent);
  if (fit_normal && v.size() > 1) {
    double mean = 0;
    for (const double x : v) mean += x;
    mean /= v.size();
    double var = 0;
    for (const double x : v) var += (x - mean) * (x - mean);
    const double sigma = std::sqrt(var / (v.size() - 1));
    SvgSeries normal;
    char label[96];
    std::snprintf(label, sizeof(label), "normal, sd %.3g", sigma);
    normal.label = label;
    normal.line = true;
    normal.markers = false;
    normal.colour = "#d62728";
    if (sigma > 0) {
      for (int k = 0; k <= 120; ++k) {
        const double x = lo + (hi - lo) * k / 120.0;
        const double z = (x - mean) / sigma;
        normal.x.push_back(x);
        normal.y.push_back(v.size() * width * std::exp(-0.5 * z * z) /
                           (sigma * std::sqrt(2 * M_PI)));
      }
      plot.series.push_back(normal);
    }
  }
  const SvgPlotLayout layout = LayoutSvgPlot(plot);
  std::string bars;
  for (int k = 0; k < num_bins; ++k) {
    if (counts[k] == 0) continue;
    const double x0 = layout.XToPx(lo + k * width);
    const double x1 = layout.XToPx(lo + (k + 1) * width);
    const double y = layout.YToPx(counts[k]);
    bars += Rect(x0, y, std::max(x1 - x0 - 0.5, 0.5), layout.YToPx(0) - y,
                 "#1f77b4", " fill-opacity=\"0.55\"");
  }
  return Annotated(RenderSvgPlot(plot), bars);
}

std::string BinnedHistogramSvg(const std::string& title,
                               const std::string& x_label, double lo,
                               double bin_width,
                               const std::vector<BinnedSeries>& series) {
  SvgPlot plot = CountPlot(title, x_label, 560, 280);
  for (std::size_t i = 0; i < series.size(); ++i) {
    // Each bin as a flat step: (left, c), (right, c), then the next bin.
    SvgSeries s;
    s.label = series[i].label;
    s.line = true;
    s.markers = false;
    s.colour = kBarColours[i % kNumBarColours];
    for (std::size_t k = 0; k < series[i].counts.size(); ++k) {
      const double left = lo + k * bin_width;
      s.x.insert(s.x.end(), {left, left + bin_width});
      s.y.insert(s.y.end(), 2, static_cast<double>(series[i].counts[k]));
    }
    plot.series.push_back(s);
  }
  return RenderSvgPlot(plot);
}

std::string BarsSvg(const std::string& title, const std::string& x_label,
                    const std::string& y_label,
                    const std::vector<std::string>& categories,
                    const std::vector<BarSeries>& series) {
  SvgPlot plot;
  plot.title = title;
  plot.x_label = x_label;
  plot.y_label = y_label;
  plot.x_tick_labels = categories;
  plot.width_px = 720;
  plot.height_px = 340;
  if (categories.empty()) {
    plot.x_tick_labels.clear();
    plot.title = title + " (no values)";
    return RenderSvgPlot(plot);
  }
  SvgSeries extent = ExtentSeries();
  double top = 0;
  for (const BarSeries& s : series) {
    for (const double v : s.values) {
      if (std::isfinite(v)) top = std::max(top, v);
    }
  }
  extent.x = {0.0, static_cast<double>(categories.size() - 1)};
  extent.y = {0.0, top > 0 ? top : 1.0};
  plot.series.push_back(extent);
  // Legend entries: a markers-only series per bar series, with no point.
  for (std::size_t i = 0; i < series.size(); ++i) {
    SvgSeries legend;
    legend.label = series[i].label;
    legend.colour = kBarColours[i % kNumBarColours];
    plot.series.push_back(legend);
  }
  const SvgPlotLayout layout = LayoutSvgPlot(plot);
  const double slot = categories.size() > 1
                          ? layout.XToPx(1) - layout.XToPx(0)
                          : 0.6 * (layout.right_px - layout.left_px);
  const double group = 0.8 * slot;
  const double bar = group / std::max<std::size_t>(series.size(), 1);
  std::string bars;
  for (std::size_t i = 0; i < series.size(); ++i) {
    for (std::size_t c = 0;
         c < categories.size() && c < series[i].values.size(); ++c) {
      const double v = series[i].values[c];
      if (!std::isfinite(v) || v <= 0) continue;
      const double x = layout.XToPx(c) - group / 2 + i * bar;
      const double y = layout.YToPx(v);
      bars += Rect(x, y, std::max(bar - 1, 0.5), layout.YToPx(0) - y,
                   kBarColours[i % kNumBarColours]);
    }
  }
  return Annotated(RenderSvgPlot(plot), bars);
}

std::string CorrelationHeatmapSvg(const std::string& title,
                                  const std::vector<std::string>& names,
                                  const Eigen::MatrixXd& correlation) {
  const int n = static_cast<int>(names.size());
  const double cell = n > 0 ? std::clamp(480.0 / n, 8.0, 28.0) : 10;
  double label_w = 0;
  for (const std::string& s : names) {
    label_w = std::max(label_w, 0.6 * kTickFontPx * s.size());
  }
  const double x0 = 16 + label_w, y0 = 46;
  const double size = n * cell;
  std::string body = Text((x0 + size) / 2 + 40, 22, title, kTitleFontPx,
                          "middle", " font-weight=\"bold\"");
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      const double v = r < correlation.rows() && c < correlation.cols()
                           ? correlation(r, c)
                           : std::nan("");
      body += Rect(x0 + c * cell, y0 + r * cell, cell, cell,
                   std::isfinite(v) ? Diverging(v) : "#dddddd",
                   " stroke=\"#ffffff\" stroke-width=\"0.5\"");
    }
    body +=
        Text(x0 - 4, y0 + (r + 0.5) * cell + 4, names[r], kTickFontPx, "end");
    const double lx = x0 + (r + 0.5) * cell, ly = y0 + size + 6;
    body += Text(lx, ly, names[r], kTickFontPx, "end",
                 " transform=\"rotate(-90 " + Px(lx) + " " + Px(ly) + ")\"");
  }
  // The colour bar, -1 .. +1.
  const double bx = x0 + size + 24, bh = std::max(size, 120.0);
  for (int k = 0; k < 40; ++k) {
    const double c = 1 - 2.0 * k / 39;
    body += Rect(bx, y0 + k * bh / 40, 14, bh / 40 + 0.5, Diverging(c));
  }
  body += Text(x0 + size / 2, y0 - 8, "parameter (columns; rows the same)",
               kTickFontPx, "middle");
  body += Text(bx + 18, y0 + 10, "+1", kTickFontPx, "start");
  body += Text(bx + 18, y0 + bh / 2 + 4, "0", kTickFontPx, "start");
  body += Text(bx + 18, y0 + bh, "-1", kTickFontPx, "start");
  body += Text(
      bx + 36, y0 + bh / 2, "correlation (unitless)", kTickFontPx, "middle",
      " transform=\"rotate(90 " + Px(bx + 36) + " " + Px(y0 + bh / 2) + ")\"");
  const double width = bx + 120;
  const double height = y0 + std::max(size + label_w + 20, bh + 30);
  return Document(width, height, body);
}

std::string VectorsOverImageSvg(const std::string& title, int width, int height,
                                const std::vector<ImagePoint>& points,
                                double scale) {
  const ImageFrame f = MakeFrame(width, height, 600);
  char note[96];
  std::snprintf(note, sizeof(note), " (arrows %gx their length)", scale);
  std::string body = FrameAxes(f, title + note);
  std::string arrows;
  for (const ImagePoint& p : points) {
    const double x = f.X(p.px.x()), y = f.Y(p.px.y());
    const double x1 = x + scale * f.scale * p.vector_px.x();
    const double y1 = y + scale * f.scale * p.vector_px.y();
    arrows += Line(x, y, x1, y1, p.rejected ? kRejectedColour : "#1f77b4",
                   p.rejected ? 1.2 : 0.8);
  }
  body += ClippedToFrame(f, arrows);
  return Document(f.x0 + f.width * f.scale + 20, f.y0 + f.height * f.scale + 50,
                  body);
}

std::string CoverageSvg(const std::string& title, int width, int height,
                        const std::vector<ImagePoint>& points) {
  const ImageFrame f = MakeFrame(width, height, 600);
  std::string body = FrameAxes(f, title);
  for (const ImagePoint& p : points) {
    const double x = f.X(p.px.x()), y = f.Y(p.px.y());
    if (p.rejected) continue;
    body += "<circle cx=\"" + Px(x) + "\" cy=\"" + Px(y) +
            "\" r=\"1.3\" fill=\"#1f77b4\" fill-opacity=\"0.5\"/>\n";
  }
  for (const ImagePoint& p : points) {  // rejected on top
    if (!p.rejected) continue;
    const double x = f.X(p.px.x()), y = f.Y(p.px.y());
    body += Line(x - 3, y - 3, x + 3, y + 3, kRejectedColour, 1.2);
    body += Line(x - 3, y + 3, x + 3, y - 3, kRejectedColour, 1.2);
  }
  return Document(f.x0 + f.width * f.scale + 20, f.y0 + f.height * f.scale + 50,
                  body);
}

std::string ScalarMapSvg(const std::string& title, int width, int height,
                         int cells_u, int cells_v,
                         const std::vector<double>& values,
                         const std::string& unit) {
  const ImageFrame f = MakeFrame(width, height, 560);
  std::string body = FrameAxes(f, title);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const double v : values) {
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  }
  if (!(hi >= lo)) lo = 0, hi = 1;
  if (hi - lo < 1e-12) hi = lo + 1e-12;
  const double cw = f.width * f.scale / std::max(cells_u, 1);
  const double ch = f.height * f.scale / std::max(cells_v, 1);
  for (int r = 0; r < cells_v; ++r) {
    for (int c = 0; c < cells_u; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * cells_u + c;
      if (i >= values.size() || !std::isfinite(values[i])) continue;
      body += Rect(f.x0 + c * cw, f.y0 + r * ch, cw + 0.3, ch + 0.3,
                   Sequential((values[i] - lo) / (hi - lo)));
    }
  }
  const double bx = f.x0 + f.width * f.scale + 20;
  const double bh = f.height * f.scale;
  for (int k = 0; k < 40; ++k) {
    body += Rect(bx, f.y0 + k * bh / 40, 14, bh / 40 + 0.5,
                 Sequential(1 - k / 39.0));
  }
  body += Text(bx + 18, f.y0 + 10, TickLabel(hi), kTickFontPx, "start");
  body += Text(bx + 18, f.y0 + bh, TickLabel(lo), kTickFontPx, "start");
  body += Text(bx + 7, f.y0 + bh + 18, unit, kTickFontPx, "middle");
  return Document(bx + 90, f.y0 + bh + 50, body);
}

}  // namespace mmcal
