// Stereo calibration as one Ceres problem (docs/stereo-calibration.md).
//
// Unknowns: both cameras' intrinsics (calib/camera/camera_model.h, 9 doubles
// each, k3 fixed unless configured free), right_from_left, and every view's
// left_from_board. Energy: the board-corner reprojection errors of
// residuals/board_reprojection.h in both images, in pixels. The left camera
// is the rig frame, so there is no gauge freedom.
//
// Procedure: Zhang's closed form per camera (calib/camera/zhang.h), PnP per
// view, a mono bundle adjustment per camera, the stereo pose from the views
// both cameras saw, then the joint solve with a robust loss, then k-sigma
// outlier rejection (as mrcal does: a corner whose reprojection error exceeds k
// times the per-coordinate sigma is dropped; mmcal adds a floor under that
// threshold, outlier_floor_px) and re-solves with the trivial loss until the
// inlier set is stable. The covariance (solvers/covariance.h) is
// that of the final least-squares solve, scaled by the a-posteriori
// variance factor.
//
// Kept apart as COLMAP does: what is free (Config), how to solve (Options),
// what happened (Summary).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/observations.h"
#include "calib/camera/stereo_rig.h"
#include "calib/core/rigid.h"
#include "solvers/covariance.h"
#include "solvers/solve_summary.h"

namespace mmcal {

// What is free.
struct StereoCalibrationConfig {
  bool estimate_k3 = false;         // sixth-order radial term (both cameras)
  bool estimate_tangential = true;  // p1, p2
  // The board's warp out of its plane, one (w_x, w_y) for every view
  // (residuals/board_reprojection.h, calib/camera/target.h BoardWarpShape;
  // mrcal's calobject_warp; on by default, as in mrcal). Off: the board is
  // the flat nominal target.
  bool estimate_board_warp = true;
  // The print's scale 1-sigma (TargetSpec::scale_sigma, relative): its
  // share s^2 t t^T is added to right_from_left's translation covariance.
  // 0 here (the board is exact); the stereo stage passes the target's.
  double board_scale_sigma = 0.0;
  bool Check(std::string* why) const;
};

// How to solve.
struct StereoCalibrationOptions {
  std::string loss =
      "huber";  // robust loss of the first solve: trivial|huber|cauchy
  double loss_scale_px = 1.0;  // where the robust loss departs from quadratic
  double outlier_k_sigma =
      4.0;  // reject |r| > max(k * sigma, floor) (sigma per coordinate)
  // The floor of the rejection threshold, px (|r| per point; 0: none, the
  // plain k-sigma rule). Without it the threshold follows sigma0 down to
  // clean data's 0.005 px and rejects clean corners (131 of the clean lab's
  // 3240). The model that sets 1 px (docs/stereo-calibration.md, "Rejection
  // floor"): clean corners of a real capture have per-coordinate noise
  // sigma_real = 0.17 px per point / sqrt(2) = 0.12 px, so P(|r| > 1 px) =
  // exp(-(1 / sigma_real)^2 / 2) = 1e-15, and 1 px is k sigma (k = 4) of a
  // capture twice as noisy; a wrong corner (another junction, an occluder
  // the detector's checks let through) is off by a good fraction of a
  // square, and squares are 5 px and more where the detector finds a board:
  // 2 px and more, twice the floor.
  double outlier_floor_px = 1.0;
  int max_outlier_rounds = 6;    // re-solves after rejection, at most
  int max_iterations = 200;      // Levenberg-Marquardt iterations per solve
  int num_threads = 2;           // Ceres threads (this machine has 2 cores)
  int min_corners_per_view = 8;  // fewer corners: the view is not used
  int min_views_per_camera = 3;  // fewer usable views: the solve is refused
  bool compute_covariance = true;
  // Errors that corners share (a board that bends as it is held, a print
  // that is not exact, a lens model that misses part of the lens;
  // docs/stereo-calibration.md, "Errors the corners share") make the
  // covariance of independent corners too small. With this on, the
  // covariance is that of corners with three families of shared errors
  // beside their own noise: the board's flex in each view, the print's
  // position error of each corner, an offset of each image cell; the four
  // variances are estimated from the residuals
  // (ComputeModalCovarianceReport, solvers/covariance.h) and written in
  // the summary (shared_errors). A family the residuals do not show comes
  // out near 0 and adds nothing.
  bool view_robust_covariance = true;
  bool verbose = false;  // Ceres progress to the log
  bool Check(std::string* why) const;
};

// Statistics of one camera in one view.
struct ViewStatistics {
  std::string name;
  std::string camera;  // "left" or "right"
  int num_corners = 0;
  int num_rejected = 0;
  double rms_reproj_px = 0.0;  // per point (norm), inliers only
};

// A corner observation the k-sigma rejection dropped.
struct RejectedCorner {
  int view = 0;              // index into the input views
  bool right = false;        // camera
  int index = 0;             // index into that view's CornerObservations
  int corner_id = 0;         // target corner id
  double residual_px = 0.0;  // |r| at the final estimate
};

// Every corner observation of the used views at the final estimate.
struct CornerResidual {
  int view = 0;        // index into the input views
  bool right = false;  // camera
  int corner_id = 0;   // target corner id
  Eigen::Vector2d observed_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d residual_px =
      Eigen::Vector2d::Zero();  // predicted - observed
  bool inlier = true;           // false: dropped by the k-sigma rejection
};

// The errors the corners share, as estimated from the residuals
// (StereoCalibrationOptions::view_robust_covariance); all 0 when not.
struct SharedCornerErrors {
  bool estimated = false;
  double corner_sigma_px = 0.0;      // each corner's own, per coordinate
  double board_flex_sigma_m = 0.0;   // each flex mode's amplitude a view
  double print_sigma_m = 0.0;        // each printed point, per axis
  double image_cell_sigma_px = 0.0;  // each image cell's offset, per axis
};

// What happened. From SolveSummary (solvers/solve_summary.h): usable (false:
// see message; rig holds the best estimate), message, termination (of the
// final solve), iterations (summed over all solves), solve_time_s (the
// initialisation and all solves, wall time), variance_factor (sigma0^2 = 2 *
// final cost / (residuals - free parameters), px^2) and degrees_of_freedom.
struct StereoCalibrationSummary : SolveSummary {
  double covariance_time_s = 0.0;
  SharedCornerErrors shared_errors;
  int num_views_total = 0;
  int num_views_left = 0;  // views used by the left camera
  int num_views_right = 0;
  int num_views_both = 0;
  int num_corners_used =
      0;  // corner observations (both cameras) in the final solve
  int num_corners_rejected = 0;
  int outlier_rounds = 0;
  // RMS of the inlier reprojection errors, in pixels. Per point is OpenCV's
  // convention (sqrt(mean |r|^2)); per coordinate is mrcal's (sqrt(mean of
  // u and v residuals squared)) = per point / sqrt(2).
  double rms_reproj_px_per_point = 0.0;
  double rms_reproj_px_per_coordinate = 0.0;
  double rms_reproj_px_per_point_left = 0.0;
  double rms_reproj_px_per_point_right = 0.0;
  std::vector<ViewStatistics> views;
  std::vector<RejectedCorner> rejected;
  std::vector<CornerResidual> corner_residuals;  // left views, then right
  // The rig's parameters (StereoParameterNames' order; not the board poses).
  CovarianceReport covariance;
};

struct StereoCalibrationResult {
  StereoRig rig;
  // The board's warp (w_x, w_y), metres: the board's centre lies
  // w_x + w_y off its plane along board +z. Zero unless
  // StereoCalibrationConfig::estimate_board_warp.
  Eigen::Vector2d board_warp_m = Eigen::Vector2d::Zero();
  // Per input view; meaningful where left_from_board_valid is true.
  std::vector<Rigid3d> left_from_board;
  std::vector<bool> left_from_board_valid;
  StereoCalibrationSummary summary;
};

// image sizes come from the images; corners_in_board from the target.
StereoCalibrationResult CalibrateStereo(
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const std::vector<StereoView>& views, int left_width, int left_height,
    int right_width, int right_height, const StereoCalibrationConfig& config,
    const StereoCalibrationOptions& options);

// A calibration whose baseline shows the two cameras are one viewpoint
// (right images that copy the left, a pair mounted as one): why it is
// degenerate, or empty. Degenerate when |right_from_left.t| is below
// kMinBaselineM (1 mm, the bound every reader of stereo.yaml applies,
// calib/camera/camera_io.h) or below kMinBaselineSigmas times its own
// 1-sigma along t (a baseline not distinguishable from zero; a copy of the
// left images gives |t| of nanometres with a sigma of micrometres).
// CalibrateStereo marks such a result not usable with this message.
constexpr double kMinBaselineSigmas = 5.0;
std::string StereoBaselineDegeneracy(const StereoCalibrationResult& result);

// Names of the rig parameters in the order of the covariance report:
// left fx fy cx cy k1 k2 p1 p2 [k3], right likewise, then right_from_left as
// rx ry rz (rad, left full-angle rotation vector) tx ty tz (m), then, with
// estimate_board_warp, board_warp_x board_warp_y (m).
std::vector<std::string> StereoParameterNames(const StereoCalibrationConfig& c);

}  // namespace mmcal
