// mmcal report: one self-contained HTML file of a run folder
// (report/run_report.h, docs/report.md).
//
// Exit codes: 0 written; 1 bad input (RUN_DIR missing or not a folder, an
// unwritable --out: the message names it; nothing written); 2 bad flags.
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <string>

#include "calib/core/input_error.h"
#include "report/run_report.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunReport(int argc, char** argv) {
  RunReportOptions o;
  uint64_t max_points = o.max_cloud_points;
  FlagSet flags(
      "report", "RUN_DIR [--out report.html]",
      "Writes one self-contained HTML file of a run: the folder `mmcal "
      "calibrate` or\n"
      "`mmcal demo` wrote (its summary and stage times, the stereo "
      "calibration's\n"
      "parameters, correlation, residuals, coverage and projection "
      "uncertainty, the\n"
      "axis offset's planarity and information spectrum, the extrinsic's "
      "balls,\n"
      "residuals and overlays, the coloured cloud in an interactive 3D view "
      "and its\n"
      "errors), or a sweep / Monte Carlo folder (its plots). It opens offline "
      "in any\n"
      "current browser. A stage whose files are missing is said so in its "
      "section.");
  flags.Add("run", &o.run_dir, "the run folder (or give it as RUN_DIR)");
  flags.Add("out", &o.out_path, "the HTML file (default RUN_DIR/report.html)");
  flags.Add("max_points", &max_points,
            "the 3D view's cloud is thinned to at most this many points "
            "(about 30 bytes of page a point)");
  flags.Add("point_errors", &o.point_errors,
            "colour the 3D view by each point's distance to the reference "
            "(reads the reference cloud evaluation.yaml names)");
  // RUN_DIR may come first, before the flags.
  int first = 2;
  if (argc > 2 && std::string(argv[2]).rfind("--", 0) != 0) {
    o.run_dir = argv[2];
    first = 3;
  }
  int code = 0;
  if (!flags.Parse(argc, argv, first, &code)) return code;
  if (o.run_dir.empty()) {
    std::fprintf(stderr, "mmcal report: give one RUN_DIR\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  o.max_cloud_points = static_cast<std::size_t>(max_points);
  std::string why;
  if (!o.Check(&why)) {
    std::fprintf(stderr, "mmcal report: --%s\n", why.c_str());
    return 2;
  }
  try {
    const RunReportSummary s = WriteRunReport(o);
    std::cout << s.message << "\n";
    for (const std::string& m : s.missing)
      std::cout << "  not in the run: " << m << "\n";
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal report: " << e.what()
              << "\nmmcal report: no output written\n";
    return 1;
  }
}

}  // namespace mmcal
