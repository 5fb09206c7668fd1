// The lidar-camera extrinsic's file (extrinsic.yaml) and its printed report.
//
// extrinsic.yaml (format "mmcal-extrinsic", version 1; docs/formats.md):
// left_from_cloud (p_in_left = left_from_cloud * p_in_cloud, the paper's
// R_PL, T_PL) as a rotation vector, a quaternion, a rotation matrix and a
// translation; the ball centres in the cloud frame; the uncertainty block
// (solvers/covariance_yaml.h); the solve (residual RMS per kind, every tape
// residual, which ball rests on which wall); the inputs' names; and, when
// written from a pipeline run, what the estimate was computed from (the
// `measurements` block: the lidar's and the cameras' wall planes and every
// ball's lidar centre and image centres). The colouriser and the evaluation
// read it back with ReadExtrinsicYaml.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"
#include "solvers/covariance.h"
#include "solvers/extrinsic_calibration.h"

namespace mmcal {

constexpr const char* kExtrinsicFormatName = "mmcal-extrinsic";
constexpr int kExtrinsicFormatVersion = 1;

struct ExtrinsicInputs {
  std::string dataset;  // the dataset directory
  std::string stereo;   // stereo.yaml
  std::string axis;     // axis.yaml
};

// Comparison figures printed and stored beside the final estimate.
struct ExtrinsicStages {
  Rigid3d horn;             // Horn's closed form on the ball centres
  double horn_rms_m = 0.0;  // its alignment RMS (the paper's 26.5 mm)
  Rigid3d balls_only;       // refinement without walls and tapes
  bool balls_only_valid = false;
};

struct ExtrinsicPipelineResult;  // solvers/extrinsic_pipeline.h

// The file without a `measurements` block (a result known only by itself).
std::string ExtrinsicCalibrationYaml(const ExtrinsicCalibrationResult& result,
                                     const ExtrinsicStages& stages,
                                     const ExtrinsicInputs& inputs);

// What of a pipeline run an estimate was computed from.
enum class ExtrinsicMeasured {
  kBallsAndWalls,  // the full solve: every problem ball and wall
  kBalls,          // Horn's closed form: the balls it aligned, no walls
};

// The file with the `measurements` block of `measured`, the pipeline run
// that `result` comes from: measured.result itself (kBallsAndWalls), or
// Horn's closed form of the same run (HornOnlyResult, kBalls). Each ball's
// estimated centre is written when `result` has one per problem ball.
std::string ExtrinsicCalibrationYaml(const ExtrinsicCalibrationResult& result,
                                     const ExtrinsicStages& stages,
                                     const ExtrinsicInputs& inputs,
                                     const ExtrinsicPipelineResult& measured,
                                     ExtrinsicMeasured what);

// One ball of the `measurements` block: its lidar centre and the image
// centres it was solved against (a camera that did not see it: nullopt).
struct ExtrinsicFileBall {
  Eigen::Vector3d centre_in_cloud_m = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector2d> centre_left_px, centre_right_px;
};

// What the later stages need back.
struct ExtrinsicFile {
  Rigid3d left_from_cloud;
  // left_from_cloud_rx .. tz (and ball centres) as written; may be !ok.
  CovarianceReport covariance;
  // measurements.balls, in file order (empty for a file written without
  // the block).
  std::vector<ExtrinsicFileBall> measured_balls;
};

// Throws InputError naming the file and the key for a missing file, another
// format or version, or ill-formed values.
ExtrinsicFile ReadExtrinsicYaml(const std::string& path);

// The printed summary: left_from_cloud +- 1-sigma (deg, mm), the residual
// RMS per kind, the tape residuals, the comparison stages.
std::string FormatExtrinsicReport(const ExtrinsicCalibrationResult& result,
                                  const ExtrinsicStages& stages);

}  // namespace mmcal
