// The report's building blocks and the page of a run folder without the
// pipeline: escaping, base64, numbers, plots and what a folder with only
// a stereo calibration gives.
#include "report/html_page.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "report/report_plots.h"
#include "report/run_report.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

int Count(const std::string& text, const std::string& needle) {
  int n = 0;
  for (std::size_t at = text.find(needle); at != std::string::npos;
       at = text.find(needle, at + needle.size())) {
    ++n;
  }
  return n;
}

TEST(HtmlPage, EscapesAndEncodes) {
  EXPECT_EQ(HtmlEscape("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
  // RFC 4648's test vectors.
  EXPECT_EQ(Base64("", 0), "");
  EXPECT_EQ(Base64("f", 1), "Zg==");
  EXPECT_EQ(Base64("fo", 2), "Zm8=");
  EXPECT_EQ(Base64("foo", 3), "Zm9v");
  EXPECT_EQ(Base64("foobar", 6), "Zm9vYmFy");
  EXPECT_EQ(FormatNumber(0.123456, 3), "0.123");
  EXPECT_EQ(FormatNumber(1234.5, 4), "1234");  // round half to even
  EXPECT_EQ(FormatNumber(std::nan("")), "-");
  EXPECT_EQ(FormatNumber(2.5e-6, 2), "2.5e-06");
}

TEST(HtmlPage, InlinedScriptsCloseOnceAndPlotsAreCounted) {
  ReportPage page;
  page.title = "t <1>";
  page.sections.push_back(
      {"S", AsPlot(HistogramSvg("h", "x (m)", {1, 2, 2, 3}, 3, true))});
  page.sections.push_back(
      {"T", AsPlot(BarsSvg("b", "category", "y (mm)", {"a", "b"},
                           {{"one", {1.0, 2.0}}}))});
  EXPECT_EQ(CountPlots(page.sections[0].html + page.sections[1].html), 2);
  const std::string html = page.Render();
  EXPECT_NE(html.find("<title>t &lt;1&gt;</title>"), std::string::npos);
  // The inlined report.js keeps no "</script" of its own text; without a
  // cloud view three.js is not inlined.
  EXPECT_EQ(html.find("THREE.OrbitControls"), std::string::npos);
  page.has_cloud_view = true;
  const std::string with_view = page.Render();
  EXPECT_NE(with_view.find("OrbitControls"), std::string::npos);
  // Every <script> opened is closed once, by its own end tag (the inlined
  // files' own "</script" text is written "<\/script"): report.js,
  // three.js, OrbitControls and viewer.js.
  EXPECT_EQ(Count(with_view, "<script>"), 4);
  EXPECT_EQ(Count(with_view, "</script>"), 4);
}

TEST(ReportPlots, HistogramBarsSumToTheValues) {
  const std::vector<double> values = {0, 0.1, 0.2, 0.2, 0.9, 1.0, std::nan("")};
  const std::string svg = HistogramSvg("h", "x (px)", values, 4, false);
  // 4 bins of width 0.25 over [0, 1]: 4, 0, 0, 2 -> 2 bars drawn.
  EXPECT_EQ(Count(svg, "fill-opacity=\"0.55\""), 2);
  EXPECT_NE(svg.find("x (px)"), std::string::npos);
  EXPECT_NE(svg.find(">count<"), std::string::npos);
}

// A folder with only stereo/stereo.yaml: the stereo section is drawn, the
// others say their files are missing, and the page still renders.
TEST(RunReport, AFolderWithOnlyAStereoCalibrationStillRenders) {
  const fs::path dir = fs::temp_directory_path() /
                       ("mmcal_report_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "stereo");
  std::ofstream(dir / "stereo/stereo.yaml")
      << "format: mmcal-stereo\nformat_version: 1\n"
         "cameras:\n  left: {image_width: 64, image_height: 48, intrinsics: "
         "[50, 50, 32, 24, 0, 0, 0, 0, 0]}\n"
         "  right: {image_width: 64, image_height: 48, intrinsics: "
         "[50, 50, 32, 24, 0, 0, 0, 0, 0]}\n"
         "right_from_left: {rotation_vector_rad: [0, 0, 0], translation_m: "
         "[-0.1, 0, 0]}\n"
         "solve: {usable: true, message: ok}\n";
  std::ofstream(dir / "stereo/corner_residuals.csv")
      << "view,camera,corner_id,u_px,v_px,du_px,dv_px,inlier\n"
         "v0,left,0,10,10,0.1,-0.1,1\nv0,right,0,12,10,0.2,0.1,1\n"
         "v1,left,1,20,30,2.0,1.0,0\nbad row\n";
  RunReportOptions o;
  o.run_dir = dir.string();
  RunReportSummary s;
  const std::string html = RunReportHtml(o, &s);
  EXPECT_EQ(s.num_views, 0);
  // u and v histograms, RMS per view, vectors and coverage per camera.
  EXPECT_EQ(s.num_plots, 7);
  EXPECT_NE(html.find("1 rows of corner_residuals.csv"), std::string::npos);
  bool axis_missing = false;
  for (const std::string& m : s.missing) {
    axis_missing |= m.find("axis.yaml not found") != std::string::npos;
  }
  EXPECT_TRUE(axis_missing);
  EXPECT_NE(html.find("coloured.ply not found"), std::string::npos);
  fs::remove_all(dir);
  o.run_dir = (dir / "nothing").string();
  EXPECT_THROW(RunReportHtml(o, &s), InputError);
}

// A run folder whose files another tool or a damaged disk wrote: sizes
// and counts out of any range, NaN, strings for numbers, a matrix of the
// wrong size, a map key that is a sequence, a cloud that is not a PLY.
// The page is still made, and says what it could not read.
TEST(RunReport, HostileFilesGiveAPageNotACrash) {
  const fs::path dir = fs::temp_directory_path() /
                       ("mmcal_report_hostile_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "stereo");
  std::ofstream(dir / "stereo/stereo.yaml")
      << "cameras:\n  left: {image_width: 1e30, image_height: -7, "
         "intrinsics: [a, .nan, 1e308]}\n  right: 5\n"
         "uncertainty: {ok: true, names: [left_fx, left_fy], sigma: [1], "
         "covariance_row_major: [1, 2, 3], correlation_row_major: [1]}\n"
         "solve: [not, a, map]\n";
  std::ofstream(dir / "stereo/corner_residuals.csv")
      << "view,camera,corner_id,u_px,v_px,du_px,dv_px,inlier\n"
         "v,left,0,1e400,nan,inf,-inf,1\n";
  std::ofstream(dir / "axis.yaml")
      << "planarity: {planes: [{points: 1e40, residual_histogram: {lo_m: "
         "-1, bin_m: 1e-300, before: [1e20, -5, .nan, x], after: 3}}]}\n"
         "observability: {eigenvalues_per_m2: [0, -1, .inf]}\n";
  std::ofstream(dir / "evaluation.yaml")
      << "? [a, b]\n: {rmse_m: 1}\ninputs: {reference: "
      << (dir / "ref.ply").string()
      << "}\nref_from_cloud: {rotation_vector_rad: [0, 0, 0], translation_m: "
         "[0, 0, 0]}\n";
  std::ofstream(dir / "ref.ply") << "ply\nformat nonsense\n";
  std::ofstream(dir / "coloured.ply") << "not a cloud";
  std::ofstream(dir / "run.yaml") << "stages: 3\nresults: {a: 1}\n";
  RunReportOptions o;
  o.run_dir = dir.string();
  RunReportSummary s;
  std::string html;
  EXPECT_NO_THROW(html = RunReportHtml(o, &s));
  fs::remove_all(dir);
  EXPECT_EQ(s.num_views, 0);
  EXPECT_NE(html.find("coloured.ply could not be read"), std::string::npos);
  EXPECT_NE(html.find("</html>"), std::string::npos);
}

// A sweep's folder: its summary and its plots, each plot once.
TEST(RunReport, ASweepFolderGetsItsPlots) {
  const fs::path dir = fs::temp_directory_path() / ("mmcal_report_sweep_test_" +
                                                    std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "summary.yaml") << "kind: design\n";
  std::ofstream(dir / "sweep.csv") << "property,value\n";
  for (const char* name : {"a_deg.svg", "b_nees.svg"}) {
    std::ofstream(dir / name)
        << "<?xml version=\"1.0\"?>\n"
        << BarsSvg(name, "value", "y (deg)", {"1", "2"}, {{"s", {1.0, 2.0}}});
  }
  RunReportOptions o;
  o.run_dir = dir.string();
  RunReportSummary s;
  const std::string html = RunReportHtml(o, &s);
  fs::remove_all(dir);
  EXPECT_EQ(s.num_plots, 2);
  EXPECT_EQ(s.num_views, 0);
  EXPECT_EQ(html.find("<?xml"), std::string::npos);
  EXPECT_NE(html.find("a_deg.svg"), std::string::npos);
  EXPECT_EQ(s.sections, std::vector<std::string>{"Study"});
}

}  // namespace
}  // namespace mmcal
