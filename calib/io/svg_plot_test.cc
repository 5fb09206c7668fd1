// Tests for the SVG plot writer (calib/io/svg_plot.h): the document's
// texts, legend and data-to-pixel mapping, XML escaping, skipped NaN and
// non-positive log points, degenerate ranges, log ticks, categorical
// ticks, Check() and byte-identical output.
#include "calib/io/svg_plot.h"

#include <clocale>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace mmcal {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using Points = std::vector<std::pair<double, double>>;

// The points of every <polyline> in `svg`, in document order.
std::vector<Points> Polylines(const std::string& svg) {
  std::vector<Points> lines;
  const std::string key = "<polyline points=\"";
  for (std::size_t pos = svg.find(key); pos != std::string::npos;
       pos = svg.find(key, pos + 1)) {
    const std::size_t begin = pos + key.size();
    const std::string list = svg.substr(begin, svg.find('"', begin) - begin);
    Points points;
    const char* p = list.c_str();
    while (*p != '\0') {
      char* end = nullptr;
      const double x = std::strtod(p, &end);
      EXPECT_EQ(*end, ',') << list;
      const double y = std::strtod(end + 1, &end);
      points.emplace_back(x, y);
      p = end;
      while (*p == ' ') ++p;
    }
    lines.push_back(points);
  }
  return lines;
}

// The contents of every <text> element.
std::vector<std::string> Texts(const std::string& svg) {
  std::vector<std::string> texts;
  for (std::size_t pos = svg.find("<text"); pos != std::string::npos;
       pos = svg.find("<text", pos + 1)) {
    const std::size_t begin = svg.find('>', pos) + 1;
    texts.push_back(svg.substr(begin, svg.find("</text>", begin) - begin));
  }
  return texts;
}

int Count(const std::string& svg, const std::string& what) {
  int n = 0;
  for (std::size_t pos = svg.find(what); pos != std::string::npos;
       pos = svg.find(what, pos + 1)) {
    ++n;
  }
  return n;
}

std::string Lower(std::string s) {
  for (char& c : s) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return s;
}

std::string Fixed2(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.2f", v);
  return buf;
}

SvgPlot FullPlot() {
  SvgPlot plot;
  plot.title = "Yaw sweep";
  plot.x_label = "offset (mm)";
  plot.y_label = "yaw (deg)";
  SvgSeries a;
  a.label = "alpha";
  a.x = {0, 1, 2, 3, 4};
  a.y = {1, 3, 2, 5, 4};
  a.line = true;
  SvgSeries b;
  b.label = "beta";
  b.x = {0.5, 2.5};
  b.y = {2, 3};
  b.y_error = {0.5, 0.5};
  plot.series = {a, b};
  plot.bands.push_back({1.5, 2.5, "tolerance", ""});
  plot.hlines.push_back({4.5, "limit", "", true});
  plot.vlines.push_back({3.5, "cutoff", "#ff0000", false});
  plot.x_bands.push_back({1, 2, "1-sigma", ""});
  return plot;
}

TEST(SvgPlotTest, FullPlotHasTextsLegendAndMapsDataToPixels) {
  const SvgPlot plot = FullPlot();
  std::string why;
  ASSERT_TRUE(plot.Check(&why)) << why;
  const std::string svg = RenderSvgPlot(plot);
  EXPECT_THAT(svg, StartsWith("<svg xmlns=\"http://www.w3.org/2000/svg\""));
  ASSERT_GE(svg.size(), 7u);
  EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
  EXPECT_EQ(Count(svg, "<svg"), 1);
  const std::vector<std::string> texts = Texts(svg);
  for (const char* text : {"Yaw sweep", "offset (mm)", "yaw (deg)", "alpha",
                           "beta", "tolerance", "limit", "cutoff", "1-sigma"}) {
    EXPECT_THAT(texts, ::testing::Contains(std::string(text))) << text;
  }
  EXPECT_THAT(svg, HasSubstr("rotate(-90"));  // the y label

  // x: data, vline and x band span 0..4, padded by 5 % of 4 on each side;
  // y: data and error bars 1..5 (band 1.5..2.5, hline 4.5), padded by 0.2.
  const SvgPlotLayout l = LayoutSvgPlot(plot);
  EXPECT_NEAR(l.x_min, -0.2, 1e-12);
  EXPECT_NEAR(l.x_max, 4.2, 1e-12);
  EXPECT_NEAR(l.y_min, 0.8, 1e-12);
  EXPECT_NEAR(l.y_max, 5.2, 1e-12);
  EXPECT_GT(l.left_px, 0);
  EXPECT_LT(l.left_px + 100, l.right_px);
  EXPECT_LT(l.right_px, plot.width_px);
  EXPECT_GT(l.top_px, 0);
  EXPECT_LT(l.top_px + 100, l.bottom_px);
  EXPECT_LT(l.bottom_px, plot.height_px);
  EXPECT_NEAR(l.XToPx(l.x_min), l.left_px, 1e-9);
  EXPECT_NEAR(l.XToPx(l.x_max), l.right_px, 1e-9);
  EXPECT_NEAR(l.YToPx(l.y_min), l.bottom_px, 1e-9);
  EXPECT_NEAR(l.YToPx(l.y_max), l.top_px, 1e-9);
  EXPECT_GE(l.x_ticks.size(), 4u);
  EXPECT_LE(l.x_ticks.size(), 8u);
  EXPECT_GE(l.y_ticks.size(), 4u);
  EXPECT_LE(l.y_ticks.size(), 8u);

  // Only "alpha" is joined: its 5 points, mapped linearly into the area.
  const std::vector<Points> lines = Polylines(svg);
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_EQ(lines[0].size(), 5u);
  const double w = l.right_px - l.left_px, h = l.bottom_px - l.top_px;
  for (std::size_t i = 0; i < 5; ++i) {
    const double x = l.left_px + (plot.series[0].x[i] + 0.2) / 4.4 * w;
    const double y = l.bottom_px - (plot.series[0].y[i] - 0.8) / 4.4 * h;
    EXPECT_NEAR(lines[0][i].first, x, 0.006) << i;
    EXPECT_NEAR(lines[0][i].second, y, 0.006) << i;
  }
  // The point at the data's x minimum lies the padding (0.2 of 4.4) right of
  // the left edge; the one at the y maximum the padding below the top.
  EXPECT_NEAR(lines[0][0].first, l.left_px + 0.2 / 4.4 * w, 1.0);
  EXPECT_NEAR(lines[0][3].second, l.top_px + 0.2 / 4.4 * h, 1.0);

  // Markers: 5 + 2 in the plot, one per series in the legend.
  EXPECT_EQ(Count(svg, "<circle"), 9);
  // The band covers the whole x range between its y bounds.
  EXPECT_THAT(
      svg, HasSubstr("<rect x=\"" + Fixed2(l.left_px) + "\" y=\"" +
                     Fixed2(l.YToPx(2.5)) + "\" width=\"" + Fixed2(w) + "\""));
  EXPECT_THAT(svg, HasSubstr("stroke=\"#ff0000\""));  // the vline's colour
  EXPECT_THAT(svg, HasSubstr("stroke-dasharray"));    // the dashed hline
}

TEST(SvgPlotTest, EscapesXmlSpecialCharactersInEveryText) {
  SvgPlot plot;
  plot.title = "a < b & \"c\"";
  plot.x_label = "it's > 0";
  plot.y_label = "y&y";
  SvgSeries s;
  s.label = "<script>";
  s.x = {0, 1};
  s.y = {0, 1};
  s.colour = "\"red";
  plot.series = {s};
  plot.x_tick_labels = {"p<q", "r"};
  const std::string svg = RenderSvgPlot(plot);
  EXPECT_THAT(svg, HasSubstr(">a &lt; b &amp; &quot;c&quot;</text>"));
  EXPECT_THAT(svg, HasSubstr(">it&apos;s &gt; 0</text>"));
  EXPECT_THAT(svg, HasSubstr(">y&amp;y</text>"));
  EXPECT_THAT(svg, HasSubstr(">&lt;script&gt;</text>"));
  EXPECT_THAT(svg, HasSubstr(">p&lt;q</text>"));
  EXPECT_THAT(svg, HasSubstr("fill=\"&quot;red\""));
  EXPECT_THAT(svg, Not(HasSubstr("a < b")));
  EXPECT_THAT(svg, Not(HasSubstr("<script")));
  EXPECT_EQ(SvgEscape("&<>\"'\x01x"), "&amp;&lt;&gt;&quot;&apos;x");
}

TEST(SvgPlotTest, SkipsNanPoints) {
  SvgPlot plot;
  SvgSeries s;
  s.x = {0, 1, 2, 3, kNaN, 5};
  s.y = {1, kNaN, 3, 4, 2, 6};
  s.y_error = {0.1, 0.1, kNaN, 0.1, 0.1, 0.1};
  s.line = true;
  plot.series = {s};
  plot.hlines.push_back({kNaN, "", "", true});
  const std::string svg = RenderSvgPlot(plot);
  EXPECT_THAT(Lower(svg), Not(HasSubstr("nan")));
  EXPECT_THAT(Lower(svg), Not(HasSubstr("inf")));
  // Valid points 0, 2, 3, 5: the line breaks at 1 and 4, leaving one
  // segment of two points (2, 3); single points are markers only.
  EXPECT_EQ(Count(svg, "<circle"), 4);
  const std::vector<Points> lines = Polylines(svg);
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_EQ(lines[0].size(), 2u);
  const SvgPlotLayout l = LayoutSvgPlot(plot);
  EXPECT_NEAR(lines[0][0].first, l.XToPx(2), 0.006);
  EXPECT_NEAR(lines[0][0].second, l.YToPx(3), 0.006);
  // The range comes from the finite points and their error bars only.
  EXPECT_NEAR(l.x_min, -0.25, 1e-12);
  EXPECT_NEAR(l.x_max, 5.25, 1e-12);
}

TEST(SvgPlotTest, DegenerateRangesRenderFinite) {
  SvgPlot single;
  SvgSeries s;
  s.label = "one";
  s.x = {3};
  s.y = {7};
  single.series = {s};
  SvgPlot flat;
  SvgSeries f;
  f.x = {0, 1, 2};
  f.y = {2, 2, 2};
  f.line = true;
  flat.series = {f};
  SvgPlot empty;
  empty.title = "nothing";
  for (const SvgPlot* plot : {&single, &flat, &empty}) {
    const std::string svg = RenderSvgPlot(*plot);
    EXPECT_THAT(svg, StartsWith("<svg"));
    EXPECT_THAT(Lower(svg), Not(HasSubstr("nan")));
    EXPECT_THAT(Lower(svg), Not(HasSubstr("inf")));
    const SvgPlotLayout l = LayoutSvgPlot(*plot);
    EXPECT_LT(l.x_min, l.x_max);
    EXPECT_LT(l.y_min, l.y_max);
    EXPECT_GE(l.y_ticks.size(), 2u);
    EXPECT_GE(l.x_ticks.size(), 2u);
  }
  // The single point sits in the middle of the area.
  const SvgPlotLayout l = LayoutSvgPlot(single);
  EXPECT_NEAR(l.XToPx(3), (l.left_px + l.right_px) / 2, 1e-9);
  EXPECT_NEAR(l.YToPx(7), (l.top_px + l.bottom_px) / 2, 1e-9);
  const SvgPlotLayout lf = LayoutSvgPlot(flat);
  EXPECT_LT(lf.y_min, 2);
  EXPECT_GT(lf.y_max, 2);
  EXPECT_GE(lf.y_ticks.size(), 4u);
  EXPECT_LE(lf.y_ticks.size(), 8u);
}

TEST(SvgPlotTest, LogYTicksAtPowersOfTen) {
  SvgPlot plot;
  plot.log_y = true;
  SvgSeries s;
  s.x = {0, 1, 2, 3, 4, 5};
  s.y = {1, 10, 100, 1000, 0, -5};  // the last two cannot be drawn: skipped
  s.line = true;
  plot.series = {s};
  plot.hlines.push_back({-1, "", "", true});  // skipped as well
  const std::string svg = RenderSvgPlot(plot);
  EXPECT_THAT(Lower(svg), Not(HasSubstr("nan")));
  EXPECT_THAT(Lower(svg), Not(HasSubstr("inf")));
  const SvgPlotLayout l = LayoutSvgPlot(plot);
  EXPECT_EQ(l.y_ticks, (std::vector<double>{1, 10, 100, 1000}));
  const std::vector<std::string> texts = Texts(svg);
  for (const char* label : {"1", "10", "100", "1000"}) {
    EXPECT_THAT(texts, ::testing::Contains(std::string(label))) << label;
  }
  // Decades are equally spaced; the range is padded by 5 % of 3 decades.
  EXPECT_NEAR(l.YToPx(1) - l.YToPx(10), l.YToPx(10) - l.YToPx(100), 1e-9);
  EXPECT_NEAR(l.YToPx(10) - l.YToPx(100), l.YToPx(100) - l.YToPx(1000), 1e-9);
  EXPECT_NEAR(std::log10(l.y_min), -0.15, 1e-12);
  EXPECT_NEAR(std::log10(l.y_max), 3.15, 1e-12);
  EXPECT_EQ(Count(svg, "<circle"), 4);
  const std::vector<Points> lines = Polylines(svg);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].size(), 4u);

  // Less than a decade of data: widened to whole decades.
  SvgPlot narrow;
  narrow.log_y = true;
  SvgSeries n;
  n.x = {0, 1};
  n.y = {2, 5};
  narrow.series = {n};
  EXPECT_EQ(LayoutSvgPlot(narrow).y_ticks, (std::vector<double>{1, 10}));
}

TEST(SvgPlotTest, CategoricalXAxisLabelsEachIndex) {
  SvgPlot plot;
  SvgSeries s;
  s.x = {0, 1, 2};
  s.y = {0.5, 0.7, 0.6};
  plot.series = {s};
  plot.x_tick_labels = {"fx", "fy", "cx"};
  const SvgPlotLayout l = LayoutSvgPlot(plot);
  EXPECT_EQ(l.x_ticks, (std::vector<double>{0, 1, 2}));
  EXPECT_NEAR(l.x_min, -0.5, 1e-12);
  EXPECT_NEAR(l.x_max, 2.5, 1e-12);
  EXPECT_FALSE(l.rotate_x_labels);
  const std::string svg = RenderSvgPlot(plot);
  for (const char* label : {"fx", "fy", "cx"}) {
    EXPECT_THAT(Texts(svg), ::testing::Contains(std::string(label)));
  }
  EXPECT_THAT(svg, Not(HasSubstr("rotate(-45")));
  // Three long names fit side by side; twelve do not (55 px each).
  plot.x_tick_labels = {"stereo baseline (mm)", "left principal point",
                        "right principal point"};
  EXPECT_FALSE(LayoutSvgPlot(plot).rotate_x_labels);
  plot.x_tick_labels.clear();
  for (int k = 0; k < 12; ++k) {
    plot.x_tick_labels.push_back("parameter " + std::to_string(k));
  }
  EXPECT_TRUE(LayoutSvgPlot(plot).rotate_x_labels);
  const std::string rotated = RenderSvgPlot(plot);
  EXPECT_EQ(Count(rotated, "rotate(-45"), 12);
  EXPECT_THAT(Texts(rotated), ::testing::Contains(std::string("parameter 11")));
}

TEST(SvgPlotTest, CheckRefusesMismatchedSizesAndInvertedBands) {
  std::string why;
  EXPECT_TRUE(FullPlot().Check(&why)) << why;
  EXPECT_TRUE(FullPlot().Check(nullptr));

  SvgPlot plot = FullPlot();
  plot.series[0].y.pop_back();
  EXPECT_FALSE(plot.Check(&why));
  EXPECT_THAT(why, HasSubstr("series 0"));
  EXPECT_FALSE(plot.Check(nullptr));
  EXPECT_THAT(RenderSvgPlot(plot), StartsWith("<svg"));  // still renders

  plot = FullPlot();
  plot.series[1].y_error = {0.5};
  EXPECT_FALSE(plot.Check(&why));
  EXPECT_THAT(why, HasSubstr("y_error"));

  plot = FullPlot();
  plot.bands[0] = {3, 2, "inverted", ""};
  EXPECT_FALSE(plot.Check(&why));
  EXPECT_THAT(why, HasSubstr("y_lo > y_hi"));

  plot = FullPlot();
  plot.x_bands[0] = {3, 2, "inverted", ""};
  EXPECT_FALSE(plot.Check(&why));
  EXPECT_THAT(why, HasSubstr("x_lo > x_hi"));

  plot = FullPlot();
  plot.width_px = 99;
  EXPECT_FALSE(plot.Check(&why));
  plot = FullPlot();
  plot.height_px = 50;
  EXPECT_FALSE(plot.Check(&why));
  EXPECT_THAT(why, HasSubstr("100"));
}

TEST(SvgPlotTest, OutputIsDeterministicAndLocaleIndependent) {
  const SvgPlot plot = FullPlot();
  const std::string first = RenderSvgPlot(plot);
  EXPECT_EQ(RenderSvgPlot(plot), first);
  // With a comma-decimal locale installed, the numbers keep their points.
  const char* locale = nullptr;
  for (const char* name : {"de_DE.UTF-8", "fr_FR.UTF-8", "de_DE", "fr_FR"}) {
    if (std::setlocale(LC_NUMERIC, name) != nullptr) {
      locale = name;
      break;
    }
  }
  if (locale != nullptr) {
    const std::string localised = RenderSvgPlot(plot);
    std::setlocale(LC_NUMERIC, "C");
    EXPECT_EQ(localised, first) << locale;
  }
  EXPECT_THAT(first, HasSubstr(".00"));
}

}  // namespace
}  // namespace mmcal
