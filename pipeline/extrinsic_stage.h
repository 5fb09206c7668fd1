// The lidar-camera extrinsic stage (docs/extrinsic-calibration.md): the
// extrinsic pipeline (solvers/extrinsic_pipeline.h) on a built cloud, the
// scene pair and the calibrated stereo pair, with the printed per-ball table
// and the overlay pictures (the detected ball outlines, their centres, and
// the lidar's ball points projected through the estimate); and the file form
// behind `mmcal calibrate-extrinsic` (read the dataset's scene pair, sweep
// and tape distances, the stereo and axis files; write extrinsic.yaml, the
// overlays and, beside extrinsic.yaml, ros/ (calib/io/ros_export.h)
// atomically and only when the solve is usable).
//
//   in memory:  LidarCloud + ImageBalls + images + StereoRig + BallTape
//               --RunExtrinsicStage--> ExtrinsicPipelineResult
//               (MatchAndAlign for paper mode: Horn only)
//   file form:  RunExtrinsicJob(ExtrinsicJobOptions)
#pragma once

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calib/lidar/lidar_cloud.h"
#include "solvers/axis_calibration.h"
#include "solvers/extrinsic_pipeline.h"

namespace mmcal {

struct ExtrinsicStageOptions {
  double ball_radius_m = 0.02;
  ExtrinsicPipelineOptions pipeline = ExtrinsicPipelineOptions::PingPongBalls();
  bool progress = true;  // stage lines on stderr
};

// The pipeline options with the ball radius applied to every part; throws
// InputError ("options: ...") when they do not pass Check().
ExtrinsicPipelineOptions ResolvePipelineOptions(
    const ExtrinsicStageOptions& options);

// The cloud's points and range sigmas as the pipeline takes them.
void CloudPointsAndSigmas(const LidarCloud& cloud,
                          std::vector<Eigen::Vector3d>* points_in_cloud,
                          std::vector<double>* range_sigmas_m);

// The full pipeline on `cloud` with image balls detected before.
// `axis` (may be null: the covariance is then conditional on the axis
// offset) is the calibration the cloud was built under, its returns those
// of `cloud` (CloudAxisOf). `stereo` (may be null: the covariance is then
// conditional on the stereo pair) is the stereo calibration's covariance
// report (stereo.yaml's uncertainty), carried when it is usable
// (StereoCalibrationCovariance; otherwise the reason is in
// stereo_message).
ExtrinsicPipelineResult RunExtrinsicStage(
    const LidarCloud& cloud, const ImageBalls& image, const cv::Mat& left,
    const cv::Mat& right, const StereoRig& rig, const BallTape& tape,
    const ExtrinsicPipelineOptions& options, const CloudAxis* axis = nullptr,
    const CovarianceReport* stereo = nullptr);

// The axis calibration (its 4 parameters, gauge and covariance) with the
// cloud's returns, for carrying the axis's uncertainty into the extrinsic
// (solvers/extrinsic_pipeline.h, CarryAxisUncertainty).
CloudAxis CloudAxisOf(const LidarCloud& cloud,
                      const std::array<double, kNumAxisParams>& params,
                      const AxisGauge& gauge,
                      const Eigen::Matrix4d& covariance);

// The same from the calibration result the cloud was built under; nullopt
// when its covariance is not ok (the extrinsic's then stays conditional).
std::optional<CloudAxis> CloudAxisOf(const LidarCloud& cloud,
                                     const AxisCalibrationResult& axis);

// Horn's closed form as an extrinsic result without covariance (the
// paper-mode comparison's extrinsic.yaml).
ExtrinsicCalibrationResult HornOnlyResult(const Rigid3d& horn_left_from_cloud);

// The per-ball table and the stages' times, as printed (with
// FormatUncertaintyShares when the run succeeded).
std::string FormatPipeline(const ExtrinsicPipelineResult& r);

// Two lines: the axis offset's and the stereo pair's shares of the
// extrinsic's 1-sigma per component, or why each was not carried.
std::string FormatUncertaintyShares(const ExtrinsicPipelineResult& r);

// extrinsic.yaml (and, when horn_out is set, Horn's extrinsic), each with
// the `measurements` it was computed from (the walls and balls; the balls
// for Horn's), and the two overlay PNGs, rendered in full: (path, bytes)
// pairs for WriteFilesAtomically.
std::vector<std::pair<std::string, std::string>> ExtrinsicFiles(
    const ExtrinsicPipelineResult& r, const cv::Mat& left, const cv::Mat& right,
    const StereoRig& rig, const ExtrinsicInputs& inputs, const std::string& out,
    const std::string& overlay_dir, const std::string& horn_out);

// Why the scene pair cannot serve the extrinsic, or empty: its two images
// are one view (CompareImagePair, solvers/image_pair_check.h: a right image
// that copies the left, or the same view with new noise), so nothing in it
// has parallax. The message names both files. Exit 3 (degenerate data).
std::string ScenePairDegeneracy(const cv::Mat& left,
                                const std::string& left_path,
                                const cv::Mat& right,
                                const std::string& right_path);

struct ExtrinsicJobOptions {
  std::string dataset;      // dataset directory
  std::string stereo;       // stereo.yaml (calibrate-stereo)
  std::string axis;         // axis.yaml (calibrate-axis); empty: paper mode
  std::string out;          // extrinsic.yaml to write
  std::string overlay_dir;  // empty: beside out, "extrinsic_overlays"
  // Also write an extrinsic file holding Horn's closed form (no
  // covariance) of the same run.
  std::string horn_out;
  ExtrinsicStageOptions stage;
};

// Returns the process exit code: 0 ok, 1 bad input (message printed), 3 the
// detection, the matching or the solve failed or is degenerate (reported,
// nothing written).
int RunExtrinsicJob(const ExtrinsicJobOptions& options,
                    ExtrinsicPipelineResult* result);

}  // namespace mmcal
