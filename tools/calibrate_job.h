// `mmcal calibrate` and the full `mmcal demo`: every stage in order on one
// dataset, each stage's files kept in OUT, the way a user would chain the
// commands:
//   OUT/stereo/           calibrate-stereo (stereo.yaml and the exports)
//   OUT/axis.yaml         calibrate-axis, OUT/cloud.ply its cloud
//   OUT/extrinsic.yaml    calibrate-extrinsic (+ extrinsic_overlays/)
//   OUT/coloured.ply      colorize
//   OUT/evaluation.yaml   evaluate against the dataset's reference cloud
// and, for comparison, the paper's method on the same data in OUT/paper/:
// the cloud of eq. 2 (no axis offset), Horn's closed form on the ball
// centres as the extrinsic (the automated counterpart of the paper's manual
// alignment), and paper-mode colouring (no distortion, nearest pixel, no
// occlusion test).
#pragma once

#include <cmath>
#include <string>

#include "calib/rigid.h"
#include "solvers/stereo_calibration.h"

namespace mmcal {

struct CalibrateJobOptions {
  std::string dataset;
  std::string out;
  bool paper_mode_too = true;  // also run the paper's method into OUT/paper
  int threads = 2;
  bool progress = true;
};

// What one method gives, for the results table (NaN where not measured).
struct MethodFigures {
  bool ok = false;
  std::string failed_stage;  // when !ok
  double rmse_m = std::nan(""), mae_m = std::nan(""), std_m = std::nan("");
  double density_all_per_m2 = std::nan("");
  double density_near_per_m2 = std::nan("");  // within 1 m of the lidar
  double wrong_colour_share = std::nan("");   // synthetic datasets only
  Rigid3d left_from_cloud;
  std::string coloured_cloud, evaluation_yaml, extrinsic_yaml;
};

// Returns the exit code of the first stage that failed (1 bad input, 3 a
// solve refused), or 0. `full`, `paper` and `stereo` may be null.
int RunCalibrateJob(const CalibrateJobOptions& options, MethodFigures* full,
                    MethodFigures* paper,
                    StereoCalibrationResult* stereo = nullptr);

}  // namespace mmcal
