// Ceres refinement of spheres found in a lidar cloud
// (calib/spheres/sphere_cloud.h), with covariance: a sphere alone (large
// free-standing spheres) and a ball together with the wall it rests on (small
// balls, whose rim blends into the wall).
//
// Frame and units: all points in one frame (the `cloud` frame), metres; the
// sensor at sensor_in_cloud. Every residual is whitened by the standard
// deviation of the point's distance to its surface (residuals/sphere_point.h):
// its range sigma (per point, as given: a static-mode average of n scans has
// sigma / sqrt(n)), times |cos| of the angle between its ray and the
// surface's normal when whiten_by_incidence (range noise moves a point along
// its ray), floored at min_incidence_cosine. The cosines come from the
// previous estimate and are held fixed during a solve.
//
// Sphere alone: unknowns centre (3) and radius (1, or held at the known
// value); energy sum rho(((|p - c| - r) / s)^2) with a robust rho; then
// points beyond outlier_k_sigma are dropped and the problem re-solved with
// the trivial loss; its covariance (solvers/covariance.h) is the report.
//
// Ball with wall: the neighbourhood of a candidate
// (calib/spheres/sphere_cloud.h, wall bumps) holds the ball's points and the
// wall around it. Unknowns: the ball's centre (3), its radius (held at the
// known value unless estimate_radius) and the local wall plane (unit normal on
// SphereManifold<3>, offset). Each point belongs to the ball or to the
// wall. The default (kFirstHitObjective) runs in two stages:
//   1. each point goes to the surface nearer in sigmas, re-assigned after
//      each solve until the assignment settles (a k-means-like descent that
//      converges from the detector's rough centre);
//   2. the objective becomes the first-hit model itself: a point belongs to
//      the surface its ray meets first at the current parameters
//      (residuals/sphere_point.h, BallOrWallPointResidual). Range noise moves
//      a point along its ray, so which surface a ray meets does not depend
//      on the noise; assigning by distance does, and biases the centre by
//      millimetres when the noise (15-19 mm a return) is comparable to the
//      ball (20 mm).
// Mixed pixels: a Hokuyo beam whose footprint straddles the ball's
// silhouette where the wall behind lies more than mixed_pixel_threshold_m
// deeper returns a blend of both ranges (datasets/lidar_simulator.h
// models this); such points sit inside the ball on the side away from the
// sensor and pull the centre ~2-3 mm towards it. Stage 2 predicts them from
// stage 1's estimate, holds that mask (a mask that followed the estimate
// would hide the very points that contradict it) and inflates their sigmas.
// Optionally the ball touches the wall, its centre one radius in front of
// the plane, as a soft prior of contact_sigma_m. A robust loss first, then
// outliers dropped and the trivial loss for the covariance of the centre
// (the plane is estimated jointly, so its uncertainty is in the centre's).
// The test of the candidate is the likelihood ratio of "ball and wall"
// against "wall only" on the same points (delta_chi2, under the same robust
// loss), then shape checks (enough points, resting on the wall, covering
// the disc rather than forming a streak).
//
// NOTE for consumers of the ball-with-wall centres: with use_contact_prior
// the centre's component along the wall normal is pinned by the wall plane
// (as the ball-on-wall term of solvers/extrinsic_calibration.h does): do not
// add that term again for the same ball, or fit with use_contact_prior =
// false.
//
// Covariances are scaled by the variance factor sigma0^2 = 2 cost / (m - n)
// according to covariance_scaling (default: only when it exceeds 1, i.e. the
// noise model is never trusted over the residuals).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/lidar/plane_segmentation.h"
#include "calib/spheres/sphere_cloud.h"
#include "solvers/covariance.h"

namespace mmcal {

enum class CovarianceScaling {
  kNone,                 // the noise model as given (variance factor 1)
  kVarianceFactor,       // always scaled by sigma0^2
  kVarianceFactorAbove1  // scaled by max(1, sigma0^2)
};

struct SphereFitOptions {
  bool estimate_radius = false;  // else held at the initial radius
  std::string loss = "huber";    // first solve: trivial|huber|cauchy
  double loss_scale = 2.0;       // where the loss departs, in sigmas
  double outlier_k_sigma = 4.0;  // then drop |e| > k (whitened)
  bool whiten_by_incidence = true;
  double min_incidence_cosine = 0.3;  // floor of |cos| in the whitening
  Eigen::Vector3d sensor_in_cloud = Eigen::Vector3d::Zero();
  int max_iterations = 50;
  bool compute_covariance = true;
  CovarianceScaling covariance_scaling =
      CovarianceScaling::kVarianceFactorAbove1;
  bool Check(std::string* why) const;
};

struct SphereFitResult {
  bool usable = false;  // false: see message
  std::string message;  // "ok" or why not
  Sphere3d sphere;
  Eigen::Matrix3d centre_covariance_m2 = Eigen::Matrix3d::Zero();
  double radius_sigma_m = 0.0;  // 0 when the radius is held
  CovarianceReport covariance;  // "centre_x" .. "centre_z" [, "radius"]
  std::vector<int> inliers;     // indices into the points
  std::vector<int> outliers;
  double rms_m = 0.0;         // geometric, inliers
  double rms_whitened = 0.0;  // inliers
  double variance_factor = 0.0;
  int degrees_of_freedom = 0;
  std::string termination;  // of the final solve
  int iterations = 0;
};

// Refines `initial` on points[indices]. `range_sigmas_m` has one sigma per
// point (calib/spheres/sphere_cloud.h RangeSigmas). CHECK-fails on invalid
// options or sizes.
SphereFitResult FitSphereToPoints(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<double>& range_sigmas_m,
                                  const std::vector<int>& indices,
                                  const Sphere3d& initial,
                                  const SphereFitOptions& options);

enum class BallWallAssignment {
  // EM: each point weighs on both surfaces by its posterior (equal priors,
  // Gaussian whitened distances), w_ball = 1 / (1 + exp((e_b^2 - e_w^2) / 2)).
  kSoft,
  kSmallerDistance,  // hard: the surface nearer in sigmas
  kFirstHit,         // hard: the surface the point's ray meets first
  // Smaller distance to start, then the first-hit model as the objective
  // itself (residuals/sphere_point.h, BallOrWallPointResidual).
  kFirstHitObjective,
};

struct BallWallFitOptions {
  bool estimate_radius = false;  // else held at the initial (known) radius
  BallWallAssignment assignment = BallWallAssignment::kFirstHitObjective;
  bool use_contact_prior = true;   // the ball touches the wall ...
  double contact_sigma_m = 0.001;  // ... within this (glue, dents, waviness)
  std::string loss = "huber";      // trivial|huber|cauchy
  double loss_scale = 2.0;         // in sigmas
  double outlier_k_sigma = 4.0;    // dropped before the final solve
  int max_assignment_rounds = 10;  // ball/wall re-assignment rounds
  bool whiten_by_incidence = true;
  double min_incidence_cosine = 0.6;  // floor of |cos| in the whitening
  Eigen::Vector3d sensor_in_cloud = Eigen::Vector3d::Zero();
  // kFirstHitObjective's second stage: each point's residual is its range
  // error along its ray over its range sigma (BallOrWallRangeResidual,
  // residuals/sphere_point.h: the sensor's noise model, unbiased), or
  // (false) its distance to the surface whitened by the incidence cosine,
  // which pulls a small ball's centre towards the sensor by sigma^2 / (4 r)
  // or so when the range noise is comparable to the radius.
  bool range_residuals = true;
  // Mixed pixels: a beam whose footprint (full angle beam_divergence_rad)
  // straddles the ball's silhouette while the wall behind lies more than
  // mixed_pixel_threshold_m deeper returns a blend of the two ranges (the
  // Hokuyo does, and datasets/lidar_simulator.h models it). Such points,
  // predicted from the estimate (not from their ranges, so the mask does not
  // depend on the noise), get their sigmas inflated. 0: no mask.
  double beam_divergence_rad = 0.0;
  double mixed_pixel_threshold_m = 0.05;
  // Their sigmas are multiplied by this (a large factor removes them).
  double mixed_pixel_sigma_factor = 3.0;
  // The mask is predicted from the first estimate and held (false), or
  // follows the estimate through the second stage (true).
  bool mixed_pixel_mask_follows = false;
  int max_iterations = 50;
  bool compute_covariance = true;
  CovarianceScaling covariance_scaling =
      CovarianceScaling::kVarianceFactorAbove1;
  // Restarts: the first-hit objective has local minima (with one scan a
  // stop, a ball 5 sigma deep can slide 25 mm onto a noise bulge beside
  // it). When a usable fit ends more than restart_trigger_radii radii from
  // the candidate, restart_starts more fits start on a circle of
  // restart_offset_radii radii around it in the wall, and the usable fit
  // with the largest delta_chi2 is kept (0 starts: no restarts).
  int restart_starts = 4;
  double restart_trigger_radii = 0.5;
  double restart_offset_radii = 0.75;
  // Acceptance of the candidate.
  int min_ball_points = 6;       // points assigned to the ball, at least
  double min_delta_chi2 = 25.0;  // ball-and-wall over wall-only
  // The centre may move this many radii from the candidate's.
  double max_centre_shift_radii = 1.5;
  // Without the contact prior: |distance to the wall - r| must stay within
  // this many of its sigmas (with it, within max_contact_error_m).
  double max_contact_error_m = 0.01;
  // Whitened RMS of the ball's points, at most (a mixed-pixel streak or an
  // object edge is no ball).
  double max_ball_rms_whitened = 2.0;
  // The ball's points must cover its disc: seen along the wall normal,
  // their centroid within max_ball_centroid_offset_radii radii of the
  // centre and the ratio of the smaller to the larger eigenvalue of their
  // spread at least min_ball_isotropy (a mixed-pixel streak behind a table
  // leg or along an edge is long and thin).
  double max_ball_centroid_offset_radii = 0.6;
  double min_ball_isotropy = 0.15;
  bool Check(std::string* why) const;
};

struct BallWallFitResult {
  bool usable = false;  // false: see message (the estimate is still filled)
  std::string message;
  Sphere3d ball;
  Plane3d wall;  // local wall plane, normal towards the sensor
  Eigen::Matrix3d centre_covariance_m2 = Eigen::Matrix3d::Zero();
  double radius_sigma_m = 0.0;
  CovarianceReport covariance;   // "centre_x" .. [, "radius"]
  std::vector<int> ball_points;  // indices into the points
  std::vector<int> wall_points;
  std::vector<int> outliers;
  std::vector<int> mixed_pixels;  // left out by the mixed-pixel mask
  double rms_ball_whitened = 0.0;
  double rms_wall_whitened = 0.0;
  double rms_ball_m = 0.0;  // geometric
  double variance_factor = 0.0;
  int degrees_of_freedom = 0;
  // Distance of the centre from the wall plane (r when touching).
  double contact_distance_m = 0.0;
  // 2 (cost of the wall-only fit - cost of the joint fit), same points,
  // same robust loss: the evidence for a ball.
  double delta_chi2 = 0.0;
  int assignment_rounds = 0;  // of the fit kept
  std::string termination;
  int iterations = 0;  // of the fit kept
  int starts = 0;      // fits tried (1 + restarts)
};

// Fits a ball and its wall to points[neighbourhood] from a candidate
// (restarting around it when the fit slides away, see restart_starts).
// CHECK-fails on invalid options or sizes.
BallWallFitResult FitBallWithWall(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<double>& range_sigmas_m,
                                  const std::vector<int>& neighbourhood,
                                  const Sphere3d& initial_ball,
                                  const Plane3d& initial_wall,
                                  const BallWallFitOptions& options);

// Detection, refinement and acceptance in one call.
struct LidarSphereFinderOptions {
  LidarSphereDetectionOptions detection;
  SphereFitOptions sphere_fit;   // for off-plane clusters
  BallWallFitOptions ball_wall;  // for wall bumps
  // Off-plane spheres: at least this many inliers after the fit, and a
  // whitened RMS at most max_rms_whitened.
  int min_sphere_points = 20;
  double max_rms_whitened = 2.0;
  // Keep at most this many spheres, best first (0: all).
  int max_spheres = 0;
  // Presets matching LidarSphereDetectionOptions'.
  static LidarSphereFinderOptions BallsOnWalls(double radius_m = 0.02);
  static LidarSphereFinderOptions FreeSpheres(double min_radius_m,
                                              double max_radius_m,
                                              const RangeNoiseModel& noise);
  bool Check(std::string* why) const;
};

struct LidarSphere {
  LidarSphereSource source = LidarSphereSource::kOffPlaneCluster;
  Sphere3d sphere;
  Eigen::Matrix3d centre_covariance_m2 = Eigen::Matrix3d::Zero();
  double radius_sigma_m = 0.0;  // 0 when the radius was known
  std::vector<int> points;      // indices of the sphere's points
  // Wall bumps: the wall (index into LidarSphereResult::planes) and the
  // locally refitted plane, normal towards the sensor.
  int wall = -1;
  Plane3d wall_plane;
  double contact_distance_m = 0.0;
  // Ranking: delta_chi2 (wall bumps) or the number of points.
  double score = 0.0;
  double rms_whitened = 0.0;
  double variance_factor = 0.0;
};

struct LidarSphereResult {
  std::vector<LidarSphere> spheres;  // best first
  std::vector<SegmentedPlane> planes;
  std::vector<double> range_sigmas_m;  // per input point
  int num_candidates = 0;
  std::vector<std::string> rejections;  // one line per rejected candidate
  double time_detection_s = 0.0;
  double time_total_s = 0.0;
};

// `range_sigmas_m`: empty (from options.detection.noise) or one per point.
LidarSphereResult FindLidarSpheres(const std::vector<Eigen::Vector3d>& points,
                                   const std::vector<double>& range_sigmas_m,
                                   const LidarSphereFinderOptions& options);

}  // namespace mmcal
