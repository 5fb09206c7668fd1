// mmcal calibrate-axis: flags -> AxisJobOptions -> RunAxisJob.
#include "pipeline/lidar_stage.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunCalibrateAxis(int argc, char** argv) {
  AxisJobOptions o;
  FlagSet flags(
      "calibrate-axis", "--dataset DIR_OR_SWEEP --out axis.yaml",
      "Calibrates the rotating lidar's mount on the servo axis "
      "(servo_from_lidar) from\n"
      "the planarity of the scene: multi-plane RANSAC on the nominal (eq. 2) "
      "cloud,\n"
      "one Ceres problem over the 4 observable parameters (tilts about x and "
      "z,\n"
      "offsets along x and z) and the planes, robust rounds with "
      "re-segmentation,\n"
      "then a least-squares solve with k-sigma rejection and the covariance. "
      "The 2\n"
      "gauge parameters (rotation about and translation along the servo axis) "
      "are\n"
      "fixed. Writes axis.yaml (docs/axis-calibration.md) only when the scene "
      "determines\n"
      "every parameter; otherwise names what it cannot determine and exits "
      "3.");
  flags.Add("dataset", &o.dataset,
            "dataset directory (its lidar/sweep.sweep) or a .sweep file");
  flags.Add("out", &o.out, "axis.yaml to write");
  flags.Add("cloud_out", &o.cloud_out,
            "also write the calibrated cloud (.ply binary or .pcd)");
  flags.Add("average", &o.stage.average_repeated_scans,
            "average the repeated scans of a stop beam by beam (static mode)");
  flags.Add("max_points", &o.stage.solver.max_points,
            "random subsample of the cloud in the solve (0: every point)",
            FlagRange::Between(0, 100000000));
  flags.Add("loss", &o.stage.solver.loss,
            "robust loss of the rounds: trivial, huber or cauchy");
  flags.Add("loss_scale", &o.stage.solver.loss_scale,
            "scale of the robust loss, in range sigmas", FlagRange::Positive());
  flags.Add(
      "rounds", &o.stage.solver.rounds,
      "segmentation + robust solve rounds before the final solve",
      FlagRange::Between(1, 100).Because("each round re-segments and re-solves "
                                         "the whole cloud; 3 is the default"));
  flags.Add("outlier_k_sigma", &o.stage.solver.outlier_k_sigma,
            "final solve: reject points beyond k range sigmas",
            FlagRange::Above(1));
  flags.Add("ball_radius_m", &o.stage.solver.ball_radius_m,
            "radius of the balls resting on the walls, left out of the "
            "planes (0: none)",
            FlagRange::Between(0, 10));
  flags.Add("near_sigma_m", &o.stage.solver.noise.near_sigma_m,
            "range 1-sigma below near_limit_m (Hokuyo: 30 mm / 3)",
            FlagRange::Positive(1));
  flags.Add("far_relative_sigma", &o.stage.solver.noise.far_relative_sigma,
            "range 1-sigma / range beyond near_limit_m (Hokuyo: 3 % / 3)",
            FlagRange::Positive(1));
  flags.Add("near_limit_m", &o.stage.solver.noise.near_limit_m,
            "where the relative noise branch starts, m",
            FlagRange::Between(0, 1000));
  flags.Add("threads", &o.stage.solver.num_threads,
            "Ceres and assignment threads",
            FlagRange::Between(1, kMaxFlagThreads));
  flags.Add("seed", &o.stage.solver.seed, "subsampling and segmentation seed");
  flags.Add("progress", &o.stage.progress, "print a line per stage on stderr");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.dataset.empty() || o.out.empty()) {
    std::fprintf(stderr,
                 "mmcal calibrate-axis: --dataset and --out are required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  std::string why;
  if (!o.stage.solver.Check(&why)) {
    std::fprintf(stderr, "mmcal calibrate-axis: %s\n", why.c_str());
    return 2;
  }
  return RunAxisJob(o, nullptr);
}

}  // namespace mmcal
