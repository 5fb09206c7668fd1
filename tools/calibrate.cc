// mmcal calibrate: every stage in order on one dataset (calibrate_job.h).
#include "pipeline/chain.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunCalibrate(int argc, char** argv) {
  CalibrateJobOptions o;
  FlagSet flags(
      "calibrate", "--dataset DIR --out DIR",
      "Runs every stage in order on one dataset, keeping each stage's files "
      "in OUT:\n"
      "calibrate-stereo (OUT/stereo/), calibrate-axis (OUT/axis.yaml, "
      "OUT/cloud.ply),\n"
      "calibrate-extrinsic (OUT/extrinsic.yaml), colorize (OUT/coloured.ply) "
      "and, with\n"
      "a reference cloud, evaluate (OUT/evaluation.yaml); then the paper's "
      "method on\n"
      "the same data into OUT/paper/ (eq. 2 cloud, Horn extrinsic, paper-mode "
      "colouring),\n"
      "then OUT/run.yaml (each stage's status and time) and OUT/report.html.");
  flags.Add("dataset", &o.dataset,
            "dataset directory (docs/dataset-format.md)");
  flags.Add("out", &o.out, "output directory (created if missing)");
  flags.Add("paper", &o.paper_mode_too,
            "also run the paper's method into OUT/paper");
  flags.Add("ball_radius_m", &o.ball_radius_m,
            "the balls' radius, metres (the extrinsic's targets; the axis "
            "calibration leaves them out of its planes)",
            FlagRange::Positive(10));
  flags.Add("threads", &o.threads, "threads of every stage",
            FlagRange::Between(0, kMaxFlagThreads));
  flags.Add("progress", &o.progress, "print a line per stage on stderr");
  flags.Add("report", &o.report,
            "also write OUT/report.html, the run's HTML report (mmcal report)");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.dataset.empty() || o.out.empty()) {
    std::fprintf(stderr,
                 "mmcal calibrate: --dataset and --out are required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  return RunCalibrateJob(o, nullptr);
}

}  // namespace mmcal
