// The calibration chain as a library (docs/architecture.md, "The chain"):
// every stage in order on one dataset's inputs, read once
// (pipeline/dataset_inputs.h), in memory, with no file written unless asked:
//
//   DatasetInputs
//     -> stereo      StereoStage        (board pairs -> stereo rig)
//     -> axis        AxisStage          (sweep -> eq. 2 cloud -> mount ->
//                                        the same cloud re-projected)
//     -> image balls ImageBalls         (scene pair, detected once)
//     -> extrinsic   ExtrinsicPipelineResult (left_from_cloud)
//     -> colour      ColourStage        (the calibrated cloud coloured)
//     -> evaluate    CloudEvaluation    (against the reference, if any)
//   and, for comparison, the paper's method on the same data (paper mode):
//     the eq. 2 cloud (AxisStage::prior_cloud), its balls matched to the same
//     image balls, Horn's closed form as the extrinsic, colouring without
//     distortion, nearest pixel and occlusion test, evaluated likewise.
//
// The file form (WriteChainOutputs, RunCalibrateJob behind `mmcal
// calibrate` and `mmcal demo`) writes what the single-stage commands would:
//   OUT/stereo/           stereo.yaml and the exports (calibrate-stereo)
//   OUT/axis.yaml         calibrate-axis, OUT/cloud.ply its cloud
//   OUT/extrinsic.yaml    calibrate-extrinsic (+ extrinsic_overlays/)
//   OUT/coloured.ply      colorize
//   OUT/evaluation.yaml   evaluate against the dataset's reference cloud
//   OUT/ros/              static_transforms.sh (tf2_ros, ROS 1 and 2) and,
//                         with the extrinsic, rig.urdf: the calibrations
//                         that succeeded (calib/io/ros_export.h)
//   OUT/paper/            cloud.ply, extrinsic.yaml (Horn), coloured.ply,
//                         evaluation.yaml
// A paper-mode comparison that fails does not fail the run: the message says
// what was and was not written.
#pragma once

#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calib/cloud/cloud_evaluation.h"
#include "calib/cloud/registration.h"
#include "calib/core/rigid.h"
#include "calib/core/stats.h"
#include "pipeline/colour_stage.h"
#include "pipeline/dataset_inputs.h"
#include "pipeline/extrinsic_stage.h"
#include "pipeline/lidar_stage.h"
#include "pipeline/stereo_stage.h"

namespace mmcal {

struct ChainOptions {
  int threads = 2;       // every stage's threads
  bool progress = true;  // a line per stage on stderr
  bool reports = false;  // each stage's report on stdout as it completes
  bool paper_mode_too = true;
  // Also the full chain's extrinsic, colouring and evaluation on the eq. 2
  // cloud, without the offset model (the axis offset ignored, nothing of
  // the axis carried): what the model buys at a given offset
  // (docs/sensitivity.md, "What the offset model buys").
  bool without_offset_model_too = false;
  StereoCalibrationConfig stereo_config;
  StereoCalibrationOptions stereo_solver;
  // A stereo stage already run on board pairs identical to this dataset's
  // (by another run of a design sweep: datasets/simulate.h, BoardPairsKey):
  // used as it is instead of detecting and calibrating again, and the
  // dataset then needs no board pairs. Null: the chain calibrates.
  std::shared_ptr<const StereoStage> given_stereo;
  AxisStageOptions axis;
  ExtrinsicStageOptions extrinsic;
  ColorizeOptions colour;
  IcpOptions icp;
  CloudEvaluationOptions evaluation;
  // Paper mode's matching: the uncorrected cloud bends the ball pattern by
  // up to twice the axis offset; the paper matched its balls by hand, the
  // matcher needs wider distance tolerances here (and Horn's residuals are
  // its figure of merit).
  SphereMatchingOptions paper_matching = PaperMatching();

  static SphereMatchingOptions PaperMatching();
  // The threads and progress settings copied into every stage's options.
  ChainOptions Resolved() const;
};

// What one method gives, for the results table (NaN where not measured).
struct MethodFigures {
  bool ok = false;
  std::string failed_stage;  // when !ok
  std::string message;       // why, when !ok
  double rmse_m = std::nan(""), mae_m = std::nan(""), std_m = std::nan("");
  double density_all_per_m2 = std::nan("");
  double density_near_per_m2 = std::nan("");  // within 1 m of the lidar
  double wrong_colour_share = std::nan("");   // synthetic datasets only
  Rigid3d left_from_cloud;
};

// One method's colouring and evaluation.
struct ColourAndEvaluation {
  ColourStage colour;
  std::optional<CloudEvaluation> evaluation;  // when there is a reference
  bool coloured_only = false;  // evaluated on the coloured points only
};

struct ChainResult {
  // 0: the full chain succeeded; 3: a stage's solve or detection failed
  // (failed_stage, message). Bad input throws InputError instead.
  int status = 0;
  std::string failed_stage, message;
  bool stereo_ran = false;  // the stereo stage ran (or was given)
  StereoStage stereo;
  AxisStage axis;
  ImageBalls image_balls;
  ExtrinsicPipelineResult extrinsic;
  ColourAndEvaluation full_output;
  MethodFigures full;
  // Paper mode (when asked and the full chain got past the axis stage).
  bool paper_ran = false;
  ExtrinsicPipelineResult paper_horn;
  ColourAndEvaluation paper_output;
  MethodFigures paper;
  // Without the offset model (when asked and the chain got past the axis
  // stage); the extrinsic's ball matching is paper mode's (the eq. 2 cloud
  // bends the ball pattern).
  bool without_offset_model_ran = false;
  ExtrinsicPipelineResult without_offset_model_extrinsic;
  ColourAndEvaluation without_offset_model_output;
  MethodFigures without_offset_model;
  double total_s = 0.0;
  // Wall seconds of each stage, in order (the progress lines' names).
  std::vector<std::pair<std::string, double>> stage_times_s;
  SteadyTime stage_start;  // of the last stage (RunChain's bookkeeping)
  ChainOptions options;    // as resolved for the run
};

// Runs the chain on loaded inputs. Writes nothing; prints only progress
// lines (when options.progress). Throws InputError for bad input.
ChainResult RunChain(const DatasetInputs& inputs, const ChainOptions& options);

// Writes the stage files listed above into `out` (created if missing): the
// full chain's when it succeeded, then OUT/paper/ when paper mode did; each
// stage's files are rendered in full before they are written. Returns a
// description of what was written, and of what was not and why.
std::string WriteChainOutputs(const ChainResult& result,
                              const DatasetInputs& inputs,
                              const std::string& out);

struct CalibrateJobOptions {
  std::string dataset;
  std::string out;
  bool paper_mode_too = true;  // also run the paper's method into OUT/paper
  int threads = 2;
  bool progress = true;
  double ball_radius_m = 0.02;  // the balls' radius (extrinsic and axis)
  // Also write OUT/report.html (report/run_report.h) from the files written.
  bool report = true;
};

// `mmcal calibrate`: loads the dataset, runs the chain, prints each stage's
// report and writes the files. Returns the exit code: 0 the full chain
// succeeded (paper mode may have failed: reported), 1 bad input, 3 a stage
// failed (what was written is said). `result` and `inputs` (the dataset as
// loaded, for a caller that compares with its truth) may be null.
int RunCalibrateJob(const CalibrateJobOptions& options, ChainResult* result,
                    DatasetInputs* inputs = nullptr);

}  // namespace mmcal
