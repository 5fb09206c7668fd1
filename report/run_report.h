// `mmcal report RUN_DIR`: one self-contained HTML file of a calibration
// run, read from the files the run wrote (docs/report.md): the folder of
// `mmcal calibrate` or `mmcal demo` (run.yaml, stereo/, axis.yaml,
// extrinsic.yaml, extrinsic_overlays/, coloured.ply, evaluation.yaml,
// paper/), or of `mmcal sweep` / `mmcal montecarlo` (summary.yaml and the
// plots they drew). A stage whose files are missing gets a section that
// says so, and the rest is still drawn.
//
//   RunReportOptions o;
//   o.run_dir = "out/demo";
//   o.out_path = "out/demo/report.html";
//   std::string why;
//   CHECK(o.Check(&why)) << why;
//   const RunReportSummary s = WriteRunReport(o);  // s.ok, s.message
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace mmcal {

struct RunReportOptions {
  std::string run_dir;
  std::string out_path;  // the HTML file; empty: RUN_DIR/report.html
  // The 3D view's cloud is thinned to at most this many points (a regular
  // subsample): 400,000 points make about 12 MB of page.
  std::size_t max_cloud_points = 400000;
  // The reference cloud's distance of each shown point (for the view's
  // error colouring and the error histogram) is looked up when the run's
  // evaluation.yaml names a reference that exists.
  bool point_errors = true;

  // False (with *why) for an empty run_dir or max_cloud_points < 1000.
  bool Check(std::string* why) const;
};

struct RunReportSummary {
  bool ok = false;
  std::string message;  // what was written, or why not
  std::string out_path;
  int num_plots = 0;
  int num_views = 0;
  std::size_t bytes = 0;
  // The sections and whether each stage's files were there.
  std::vector<std::string> sections;
  std::vector<std::string> missing;  // "stereo: stereo/stereo.yaml not found"
};

// The page's HTML and what it holds (nothing written).
std::string RunReportHtml(const RunReportOptions& options,
                          RunReportSummary* summary);

// Renders the page and writes it atomically. Throws InputError when
// run_dir is not a directory or the output cannot be written; a file of
// the run that cannot be read is reported in its section instead.
RunReportSummary WriteRunReport(const RunReportOptions& options);

}  // namespace mmcal
