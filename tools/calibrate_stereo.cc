// mmcal calibrate-stereo: flags -> StereoJobOptions -> RunStereoJob.
#include "pipeline/stereo_stage.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunCalibrateStereo(int argc, char** argv) {
  StereoJobOptions o;
  FlagSet flags(
      "calibrate-stereo",
      "--left DIR_OR_GLOB --right DIR_OR_GLOB --target target.yaml --out DIR",
      "Calibrates a stereo pair from board images: Zhang initialisation, one "
      "Ceres\n"
      "bundle adjustment over both cameras' intrinsics (Brown-Conrady), "
      "right_from_left\n"
      "and every board pose, robust loss then k-sigma outlier rejection, and "
      "the\n"
      "covariance. Writes stereo.yaml (mmcal, with uncertainty), "
      "opencv_stereo.yaml\n"
      "(cv::FileStorage), left.yaml/right.yaml (ROS camera_info) and "
      "camchain.yaml\n"
      "(Kalibr). Left and right images are paired by sorted file name.");
  flags.Add("left", &o.left,
            "left images: a directory or a glob such as 'cap/left_*.png'");
  flags.Add("right", &o.right, "right images: a directory or a glob");
  flags.Add("target", &o.target,
            "target YAML (docs/targets.md; configs/targets/)");
  flags.Add("out", &o.out, "output directory (created if missing)");
  flags.Add("loss", &o.solver.loss,
            "robust loss of the first solve: trivial, huber or cauchy");
  flags.Add("loss_scale_px", &o.solver.loss_scale_px,
            "scale of the robust loss, pixels", FlagRange::Positive());
  flags.Add(
      "outlier_k_sigma", &o.solver.outlier_k_sigma,
      "reject corners whose error exceeds k times the per-coordinate sigma "
      "and the floor",
      FlagRange::Above(1));
  flags.Add("outlier_floor_px", &o.solver.outlier_floor_px,
            "floor of the rejection threshold, pixels: a corner is rejected "
            "only beyond max(k sigma, floor), so that the small sigma of a "
            "precise capture does not reject clean corners (0: the plain "
            "k-sigma rule; docs/stereo-calibration.md)",
            FlagRange::Between(0, 1000));
  flags.Add("min_corners_per_view", &o.solver.min_corners_per_view,
            "an image with fewer corners (after the detector's checks) is "
            "not used",
            FlagRange::Between(4, 100000));
  flags.Add("estimate_k3", &o.config.estimate_k3,
            "estimate the sixth-order radial term k3");
  flags.Add("estimate_tangential", &o.config.estimate_tangential,
            "estimate p1, p2");
  flags.Add("estimate_board_warp", &o.config.estimate_board_warp,
            "estimate the board's warp out of its plane (two parabolic "
            "factors, mrcal's board deformation; docs/stereo-calibration.md)");
  flags.Add("threads", &o.solver.num_threads, "Ceres threads",
            FlagRange::Between(1, kMaxFlagThreads));
  flags.Add("progress", &o.progress,
            "print a line per image pair while detecting");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.left.empty() || o.right.empty() || o.target.empty() || o.out.empty()) {
    std::fprintf(stderr,
                 "mmcal calibrate-stereo: --left, --right, --target and --out "
                 "are required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  std::string why;
  if (!o.solver.Check(&why)) {
    std::fprintf(stderr, "mmcal calibrate-stereo: %s\n", why.c_str());
    return 2;
  }
  return RunStereoJob(o, nullptr);
}

}  // namespace mmcal
