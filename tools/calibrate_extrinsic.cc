// mmcal calibrate-extrinsic: flags -> ExtrinsicJobOptions -> RunExtrinsicJob.
#include "calib/core/input_error.h"
#include "pipeline/extrinsic_stage.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunCalibrateExtrinsic(int argc, char** argv) {
  ExtrinsicJobOptions o;
  FlagSet flags(
      "calibrate-extrinsic",
      "--dataset DIR --stereo stereo.yaml --axis axis.yaml --out "
      "extrinsic.yaml",
      "Calibrates the lidar-camera extrinsic left_from_cloud from the balls "
      "fixed at a\n"
      "room corner: balls found in the lidar cloud (each fitted with the "
      "wall behind it)\n"
      "and in both scene images (the exact image of each centre), matched "
      "without hand\n"
      "labels by their pairwise distances, Horn's closed form, then one Ceres "
      "problem\n"
      "over left_from_cloud and the ball centres: centre reprojections in "
      "both images,\n"
      "the lidar centres, the balls on the lidar's wall planes, the walls "
      "measured by\n"
      "stereo, and the tape-measured distances as hard residuals. Writes "
      "extrinsic.yaml\n"
      "(docs/formats.md) and overlays of the detections with the lidar ball "
      "points.");
  flags.Add("dataset", &o.dataset,
            "dataset directory (scene pair, sweep, ball_distances.yaml)");
  flags.Add("stereo", &o.stereo, "stereo.yaml from `mmcal calibrate-stereo`");
  flags.Add("axis", &o.axis,
            "axis.yaml from `mmcal calibrate-axis`: the cloud is built under "
            "it and its uncertainty carried into the extrinsic's (default: "
            "paper mode, the covariance then conditional on the axis)");
  flags.Add("out", &o.out, "extrinsic.yaml to write");
  flags.Add("overlay_dir", &o.overlay_dir,
            "where the overlay PNGs go (default: extrinsic_overlays/ beside "
            "--out)");
  flags.Add("ball_radius_m", &o.stage.ball_radius_m,
            "the balls' radius, metres", FlagRange::Positive(10));
  flags.Add("use_right_image", &o.stage.pipeline.config.use_right_image,
            "use the right image's ball centres too");
  flags.Add("use_walls", &o.stage.pipeline.config.use_walls,
            "balls rest on the lidar's wall planes");
  flags.Add("use_tapes", &o.stage.pipeline.config.use_tapes,
            "tape-measured distances as residuals");
  flags.Add("use_camera_planes", &o.stage.pipeline.config.use_camera_planes,
            "the corner walls measured by stereo against the lidar's");
  flags.Add("loss", &o.stage.pipeline.solver.loss,
            "robust loss of the first solve: trivial, huber or cauchy");
  flags.Add("loss_scale", &o.stage.pipeline.solver.loss_scale,
            "scale of the robust loss, in sigmas", FlagRange::Positive());
  flags.Add("threads", &o.stage.pipeline.solver.num_threads, "Ceres threads",
            FlagRange::Between(1, kMaxFlagThreads));
  flags.Add("progress", &o.stage.progress, "print a line per stage on stderr");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.dataset.empty() || o.stereo.empty() || o.out.empty()) {
    std::fprintf(stderr,
                 "mmcal calibrate-extrinsic: --dataset, --stereo and --out are "
                 "required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  try {
    ResolvePipelineOptions(o.stage);  // the options, before any work
  } catch (const InputError& e) {
    std::fprintf(stderr, "mmcal calibrate-extrinsic: %s\n", e.what());
    return 2;
  }
  return RunExtrinsicJob(o, nullptr);
}

}  // namespace mmcal
