// The rotating lidar's axis offset as one Ceres problem
// (docs/axis-calibration.md): the scanner's mount servo_from_lidar from the
// planarity of the room's surfaces.
//
// Unknowns: the 4 observable parameters of servo_from_lidar (tilt about the
// scanner's x and z, offset along x and z; residuals/point_to_plane.h) and
// every plane (unit normal on SphereManifold<3>, offset). The gauge (rotation
// about the servo axis y = the encoder zero, translation along y) moves the
// whole cloud rigidly; it is held at the prior's values and reported fixed.
// Energy: sum over planes j and their points i of
//   rho( ((n_j . p_i(servo_from_lidar) + d_j) / sigma_i)^2 ),
// sigma_i = range_sigma_i * max(|n_j . u_i|, cos(max_incidence)) with u_i the
// beam direction: the whitened residual is the range error in sigmas.
//
// Procedure (docs/axis-calibration.md):
//  1. A random subsample of the cloud (at most max_points) is re-projected
//     with the prior (the paper's eq. 2, docs/method.md, when it is
//     identity).
//  2. Rounds, on a smaller subsample (round_max_points): SegmentPlanes on a
//     smaller one still (calib/lidar/plane_segmentation.h) finds the planes;
//     each point goes to the first plane its beam meets near that plane's
//     segmented patch (within about assign_max_gap_m), if its range is within
//     assign_k_sigma there (ray casting with the current model: the
//     selection does not depend on the point's own noise); planes with too
//     few points, and planes far less planar than the others (mixtures of
//     surfaces), are dropped; a solve with the robust loss, applied per
//     point. The refined model re-projects the points and the next round
//     segments again.
//  3. Final, on the whole solve subsample: points re-assigned with the
//     refined model and planes, the returns of balls resting on the planes
//     left out (ball_radius_m), those beyond outlier_k_sigma rejected, a
//     least-squares (trivial loss) solve, repeated until no point is
//     rejected.
//  4. Covariance of the 4 parameters (solvers/covariance.h, scaled by the
//     a-posteriori variance factor; the planes are nuisance, marginalised;
//     a weak prior, options.prior_*, keeps undetermined directions at the
//     prior instead of letting the solver wander along them).
//     Observability: the 4 x 4 information matrix with the planes
//     marginalised (Schur complement), tilts scaled to the displacement they
//     cause at reference_range_m so that its eigenvalues compare; a
//     direction whose eigenvalue is below min_relative_information times the
//     largest, or a parameter whose sigma exceeds its limit, names the
//     parameters the scene cannot determine, and the result is flagged
//     unusable (a single wall, a sweep too narrow) rather than confidently
//     wrong.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"
#include "calib/lidar/beam_plane_fit.h"
#include "calib/lidar/lidar_cloud.h"
#include "calib/lidar/plane_segmentation.h"
#include "residuals/point_to_plane.h"
#include "solvers/covariance.h"
#include "solvers/solve_summary.h"

namespace mmcal {

// What is free: the 4 parameters, starting from the prior; the prior's
// gauge components (its rotation vector's y and translation's y) are held.
struct AxisCalibrationConfig {
  Rigid3d prior_servo_from_lidar;  // identity: start from the paper's eq. 2
                                   // (docs/method.md)
  bool Check(std::string* why) const;
};

// How to solve.
struct AxisCalibrationOptions {
  int max_points = 400000;  // random subsample of the cloud in the solve (0:
                            // every point)
  int round_max_points = 100000;  // random subsample (of those) in the robust
                                  // rounds (0: all); the final solve has all
  int segmentation_max_points =
      30000;  // random subsample (of the rounds') that SegmentPlanes sees
  PlaneSegmentationOptions segmentation = DefaultSegmentation();
  double assign_k_sigma = 4.0;  // a point joins a plane within k sigma
  double assign_max_gap_m =
      0.20;  // ... and this close to its patch (voxels of half this, dilated
             // by one: from 0.5 to 1.7 times this)
  int min_plane_points = 1000;  // fewer assigned points: the plane is dropped
  double max_plane_rms_ratio =
      1.5;  // a plane whose whitened RMS exceeds this times the median
            // plane's is a mixture of surfaces: dropped
  double max_incidence_deg = 80.0;  // points seen more obliquely are not used
  // Balls resting on the walls (the extrinsic's targets, of this radius;
  // 0: none) stand up to two radii proud of their wall, inside the
  // assignment's window when one scan a stop makes the range sigma
  // comparable to the ball: their returns would pull the plane locally
  // towards the sensor, the same way on every sweep of the scene. The final
  // stage finds them as bumps on its planes (DetectWallBumpsOnPlanes,
  // calib/spheres/sphere_cloud.h, its ping-pong-ball preset) and leaves out
  // the returns whose beam meets the plane within ball_exclusion_radii radii
  // of a bump's centre: a selection on the beam, not on the measured range,
  // so a wider disc costs wall points but adds no bias (the extrinsic's wall
  // refit uses the same rule, solvers/extrinsic_pipeline.h).
  double ball_radius_m = 0.02;
  double ball_exclusion_radii = 3.0;
  // Leave out the returns whose beam meets another plane within twice the
  // assignment window of its own (the junctions of two planes, where a
  // return could fall into either window: the first-hit choice there
  // depends on patches that end short of the junction, and hands one
  // plane's long or short returns to the other).
  bool exclude_junctions = true;
  // Leave out the discs of each final plane where the surface is not flat
  // (LeaveOutUnevenDiscs, calib/lidar/beam_plane_fit.h; the extrinsic's wall
  // refit uses the same rule and defaults): a surface the segmentation did
  // not find meeting the plane (a ceiling seen only near its corners, whose
  // returns there fall within the walls' windows), an object standing on
  // it. configs/scenes/lab_wide.yaml without range noise: 901 ceiling
  // returns at +49 mm in the north wall's window and 560 in the west
  // wall's put offset_x 0.54 mm off (docs/axis-calibration.md).
  bool leave_out_uneven = true;
  FlatnessOptions flatness;
  RangeNoiseModel noise;  // how a point's range sigma scales with range (its
                          // sigma is re-evaluated at the plane's range)
  std::string loss =
      "huber";              // robust loss of the rounds: trivial|huber|cauchy
  double loss_scale = 2.0;  // where it departs from quadratic, in sigmas
  int rounds = 3;           // segment + robust solve, before the final solve
  double outlier_k_sigma = 4.0;  // final: reject |whitened residual| > k
  int max_iterations = 50;       // Levenberg-Marquardt iterations per solve
  int num_threads = 2;           // Ceres and assignment threads
  int batch_size = 256;          // points per residual block (one plane each)
  // A weak prior on the 4 parameters at the config's prior (0 to drop it):
  // it holds what the scene cannot determine where the prior puts it,
  // instead of letting the solver wander, and moves a determined estimate
  // by a negligible fraction of its sigma. The covariance includes it (an
  // undetermined parameter reports about these sigmas, above the limits
  // below); the information spectrum does not.
  double prior_tilt_sigma_rad = 5.0 * M_PI / 180;
  double prior_offset_sigma_m = 0.05;
  // Observability.
  double reference_range_m = 1.0;  // a tilt counts as tilt * this (metres)
  double min_relative_information =
      1e-4;  // eigenvalue / largest below this: an unobservable direction
  double max_offset_sigma_m = 0.010;  // larger 1-sigma: offset unobservable
  double max_tilt_sigma_rad = 0.2 * M_PI / 180;  // larger: tilt unobservable
  uint64_t seed = 1;                             // subsampling and segmentation
  bool verbose = false;                          // Ceres progress to the log
  bool Check(std::string* why) const;

  static PlaneSegmentationOptions DefaultSegmentation() {
    PlaneSegmentationOptions s;
    s.inlier_distance_m = 0.06;  // the uncorrected cloud bends by centimetres
    s.min_inliers = 150;         // of segmentation_max_points
    s.max_planes = 12;
    s.normal_cluster_radius_m = 0.15;  // a subsample is sparse
    return s;
  }
};

// One plane of the final solve.
struct AxisPlaneStatistics {
  Plane3d plane;  // estimated, in the calibrated cloud
  Eigen::Vector3d centroid_in_cloud = Eigen::Vector3d::Zero();
  int num_points = 0;
  // RMS of the point-to-plane distances (m): before = the points under the
  // prior model against their own least-squares plane; after = under the
  // estimate against the estimated plane.
  double rms_before_m = 0.0;
  double rms_after_m = 0.0;
  // RMS of the modelled distance sigmas of these points (range sigma x
  // incidence): what rms_after_m is when only range noise remains.
  double expected_rms_m = 0.0;
  double whitened_rms = 0.0;  // RMS of distance / sigma after (1 if honest)
  // The signed distances before and after as histograms of
  // kAxisResidualBins bins of residual_bin_m from residual_lo_m (the bins
  // span +-4 times the larger RMS; farther distances are counted in the
  // end bins), for the report's per-plane histograms.
  double residual_lo_m = 0.0;
  double residual_bin_m = 0.0;
  std::vector<int> residuals_before, residuals_after;
};
inline constexpr int kAxisResidualBins = 40;

// One of the six components of servo_from_lidar.
struct AxisParameterEstimate {
  std::string name;  // tilt_x ... or rotation_y / translation_y (gauge)
  std::string unit;  // "rad" or "m"
  double value = 0.0;
  double sigma = 0.0;  // 1-sigma (0 for fixed ones, NaN when undetermined)
  bool fixed = false;  // gauge: held at the prior
  bool observable = true;
};

// What happened. From SolveSummary (solvers/solve_summary.h): usable,
// message, termination (of the final solve), iterations (summed over all
// solves), solve_time_s (the rounds' solves and the whole final stage),
// variance_factor (sigma0^2 = 2 * final cost of the data / (residuals - free
// parameters); ~1 when the noise model is right: the residuals are
// whitened) and degrees_of_freedom.
struct AxisCalibrationSummary : SolveSummary {
  std::vector<std::string> warnings;  // unobservable parameters, etc.
  int rounds = 0;                     // robust rounds done
  // Wall times (s).
  double subsample_time_s = 0.0;
  double segmentation_time_s = 0.0;
  double assignment_time_s = 0.0;
  double covariance_time_s = 0.0;
  double total_time_s = 0.0;
  // Points.
  int64_t num_cloud_points = 0;       // in the input cloud
  int num_points_subsampled = 0;      // in the solve subsample
  int num_points_used = 0;            // in the final solve
  int num_points_rejected = 0;        // final k-sigma rejection
  int num_points_grazing = 0;         // beyond max_incidence_deg (final)
  int num_points_near_balls = 0;      // left out near a ball (final)
  int num_points_near_junctions = 0;  // left out at junctions (final)
  int num_points_uneven = 0;          // left out in uneven discs (final)
  // The balls found on the final planes (centres in the cloud, m) whose
  // returns were left out (AxisCalibrationOptions::ball_radius_m).
  std::vector<Eigen::Vector3d> ball_centres_in_cloud;
  DroppedReturns dropped;  // returns the cloud did not make points of
  // Planarity over all planes (pooled RMS, m).
  double rms_before_m = 0.0;
  double rms_after_m = 0.0;
  double expected_rms_m = 0.0;
  std::vector<AxisPlaneStatistics> planes;
  // The 4 parameters: covariance (tangent = the parameters themselves, rad
  // and m), scaled by variance_factor.
  CovarianceReport covariance;
  // The 6 components of servo_from_lidar, gauge included.
  std::vector<AxisParameterEstimate> parameters;
  // Information of the 4 parameters with the planes marginalised (Schur
  // complement of J^T J, unscaled: whitened residuals), in the parameters'
  // units; and its spectrum with the tilts scaled by reference_range_m
  // (ascending eigenvalues, 1/m^2, and unit eigenvectors as columns over
  // tilt_x*L, tilt_z*L, offset_x, offset_z).
  Eigen::Matrix4d information = Eigen::Matrix4d::Zero();
  Eigen::Vector4d information_eigenvalues = Eigen::Vector4d::Zero();
  Eigen::Matrix4d information_eigenvectors = Eigen::Matrix4d::Identity();
  double reference_range_m = 1.0;
  std::vector<std::string> unobservable;  // parameter names
  std::vector<std::string> fixed = {"rotation_y", "translation_y"};
};

struct AxisCalibrationResult {
  Rigid3d servo_from_lidar;  // the estimate (gauge from the prior)
  std::array<double, kNumAxisParams> params{};  // tilt_x tilt_z offset_x
                                                // offset_z (rad, m)
  AxisGauge gauge;
  AxisCalibrationSummary summary;
  // The points of each final plane (parallel to summary.planes): indices
  // into the input cloud's points, ascending.
  std::vector<std::vector<int>> plane_point_indices;
};

// Calibrates from a cloud (any model: the points' ranges and angles are
// re-projected with the prior). CHECK-fails on invalid config or options;
// expected failures (no planes, no convergence, unobservable parameters) are
// a summary that is not usable.
AxisCalibrationResult CalibrateAxis(const LidarCloud& cloud,
                                    const AxisCalibrationConfig& config,
                                    const AxisCalibrationOptions& options);

// BuildLidarCloud (cloud_options with the prior as its model) then
// CalibrateAxis. Throws InputError for a bad sweep (naming `source`).
AxisCalibrationResult CalibrateAxisFromSweep(
    const Sweep& sweep, const CloudOptions& cloud_options,
    const AxisCalibrationConfig& config, const AxisCalibrationOptions& options,
    const std::string& source = "(sweep in memory)");

}  // namespace mmcal
