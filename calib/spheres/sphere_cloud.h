// Spheres in a lidar cloud: the geometric primitives (minimal sphere
// solvers, least-squares fits, RANSAC, Euclidean clustering) and the
// candidate detector that feeds the Ceres refinement of solvers/sphere_fit.h.
//
// All points are in one frame (the `cloud` frame for mmcal's rotating lidar;
// any sensor frame for other lidars), in metres; the sensor sits at
// `sensor_in_cloud` (the cloud origin for the rotating lidar, whose scanner
// circles the servo axis within ~12 mm of it). A point's range sigma is the
// standard deviation of its range along its ray (calib/lidar/lidar_model.h,
// RangeNoiseModel; an average of n repeated returns has sigma / sqrt(n)).
//
// Two detectors, chosen by options (presets below):
// - Off-plane clusters (large spheres standing free: the SphereCalib gym ball
//   on a chair, a radius-2 synthetic sphere): the dominant planes are
//   removed (calib/lidar/plane_segmentation.h), the rest is split into
//   Euclidean clusters (calib/core/kdtree.h), and each cluster gets a RANSAC
//   sphere fit (radius free: 4-point minimal sets; known radius: 3-point sets,
//   whose two solutions are both scored, keeping centres behind the surface the
//   sensor sees). The fit is refined (geometric Gauss-Newton), its support
//   grown back from the whole cloud (a plane may have taken part of a large
//   sphere), and kept when its radius is plausible, its RMS matches the
//   noise and its points cover a cap wide enough to fix the radius.
// - Wall bumps (small balls resting on a wall: 20 mm ping-pong balls seen by
//   a Hokuyo whose range noise is 15-19 mm at their distance, so the ball is
//   barely three sigmas deep and its rim blends into the wall): for every
//   segmented plane, the heights h of the points above it (towards the
//   sensor) are averaged over discs of the ball's radius with weights
//   1 / sigma_h^2 (sigma_h = range sigma * |n . ray|); on a bare wall the
//   normalised mean z = sum(h / s^2) / sqrt(sum(1 / s^2)) is N(0, 1), a ball
//   raises it to ~9 (23 points a ball at 1.7 m with one scan a stop). Local
//   maxima above a threshold, at least one ball diameter apart, whose
//   surrounding annulus is flat in every sector (a ridge where another
//   surface meets the wall raises two opposite sectors), are candidates; each
//   carries its neighbourhood (ball and surrounding wall) for the joint
//   ball-with-wall fit of solvers/sphere_fit.h, which decides.
// Candidates are not verdicts: solvers/sphere_fit.h refines and accepts.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/lidar/lidar_model.h"
#include "calib/lidar/plane_segmentation.h"

namespace mmcal {

struct Sphere3d {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius_m = 0.0;
  // |p - centre| - radius: positive outside.
  double SignedDistance(const Eigen::Vector3d& p) const {
    return (p - centre).norm() - radius_m;
  }
};

// The sphere through four points; nullopt when they are (nearly) coplanar.
std::optional<Sphere3d> SphereThrough4Points(const Eigen::Vector3d& p0,
                                             const Eigen::Vector3d& p1,
                                             const Eigen::Vector3d& p2,
                                             const Eigen::Vector3d& p3);

// Centres of the spheres of radius radius_m through three points: 0 (the
// points' circumcircle is wider than the sphere, or they are collinear),
// or 2 (mirror images about the points' plane; equal when the circumradius
// equals the radius). Returns how many were written to centres[0..1].
int SphereCentresThrough3Points(const Eigen::Vector3d& p0,
                                const Eigen::Vector3d& p1,
                                const Eigen::Vector3d& p2, double radius_m,
                                Eigen::Vector3d centres[2]);

// Linear (algebraic, Kasa) least-squares sphere through points[indices]:
// minimises sum (|p|^2 + D . p + E)^2. Biased for small caps with noise;
// a start for RefineSphereGeometric. nullopt for fewer than 4 points or a
// singular system.
std::optional<Sphere3d> FitSphereAlgebraic(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<int>& indices);

struct GeometricSphereFit {
  bool ok = false;
  Sphere3d sphere;
  double rms_m = 0.0;  // of the geometric distances |p - c| - r
  int iterations = 0;
};

// Orthogonal-distance Gauss-Newton (Levenberg damping) on points[indices]
// from `initial`, the radius held at initial.radius_m when fix_radius;
// `weights` (optional, one per input point, not per index) weigh the
// squared distances. Not ok when the normal equations are singular (fewer
// points than unknowns, all points coincident) or the fit diverges.
GeometricSphereFit RefineSphereGeometric(
    const std::vector<Eigen::Vector3d>& points, const std::vector<int>& indices,
    const Sphere3d& initial, bool fix_radius,
    const std::vector<double>* weights = nullptr, int max_iterations = 30);

struct SphereRansacOptions {
  // > 0: the radius is known (3-point minimal sets); 0: free (4 points).
  double radius_m = 0.0;
  double min_radius_m = 0.0;  // free radius: hypotheses outside are skipped
  double max_radius_m = std::numeric_limits<double>::infinity();
  // A point is an inlier when | |p - c| - r | <= its band:
  // max(inlier_distance_m, inlier_k_sigma * range sigma).
  double inlier_distance_m = 0.02;
  double inlier_k_sigma = 2.5;
  int iterations = 1000;
  int min_inliers = 12;  // fewer: no sphere
  // The sensor sees the outside of a sphere: its centre must lie farther
  // from the sensor than the inliers' centroid (removes the mirror solution
  // of 3-point sets and concave fits).
  bool centre_behind_surface = true;
  Eigen::Vector3d sensor_in_cloud = Eigen::Vector3d::Zero();
  uint64_t seed = 1;
  bool Check(std::string* why) const;
};

struct SphereRansacResult {
  bool ok = false;
  std::string message;       // why not
  Sphere3d sphere;           // the best hypothesis, refitted on its inliers
  std::vector<int> inliers;  // indices into the input points, ascending
  double rms_m = 0.0;        // geometric RMS of the inliers
};

// RANSAC over points[indices]; `range_sigmas_m` (optional, one per input
// point) widen the inlier bands. Deterministic for a seed. CHECK-fails on
// invalid options.
SphereRansacResult RansacSphere(
    const std::vector<Eigen::Vector3d>& points, const std::vector<int>& indices,
    const SphereRansacOptions& options,
    const std::vector<double>* range_sigmas_m = nullptr);

struct EuclideanClusterOptions {
  // Two points join a cluster when closer than tolerance_m + tolerance_per_m
  // * (range of the first from the sensor): multi-beam and rotating lidars
  // spread their points with distance.
  double tolerance_m = 0.05;
  double tolerance_per_m = 0.0;
  int min_points = 10;       // smaller clusters are dropped
  int max_points = 1000000;  // larger clusters are dropped
  Eigen::Vector3d sensor_in_cloud = Eigen::Vector3d::Zero();
  bool Check(std::string* why) const;
};

// Connected components of points[indices] under the distance rule above,
// largest first (each ascending). CHECK-fails on invalid options.
std::vector<std::vector<int>> EuclideanClusters(
    const std::vector<Eigen::Vector3d>& points, const std::vector<int>& indices,
    const EuclideanClusterOptions& options);

// Per-point range sigmas: `given` when non-empty (must have one per point),
// else noise.Sigma(|p - sensor|).
std::vector<double> RangeSigmas(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<double>& given,
                                const RangeNoiseModel& noise,
                                const Eigen::Vector3d& sensor_in_cloud);

struct LidarSphereDetectionOptions {
  // The radius: known (> 0, ping-pong balls) or free within
  // [min_radius_m, max_radius_m].
  double radius_m = 0.0;
  double min_radius_m = 0.05;
  double max_radius_m = 1.0;
  // Range noise for points without a given sigma.
  RangeNoiseModel noise;
  Eigen::Vector3d sensor_in_cloud = Eigen::Vector3d::Zero();

  // Dominant planes (walls, floor) to remove or to look for bumps on.
  bool find_planes = true;
  PlaneSegmentationOptions planes;
  // Plane segmentation runs on every plane_sample_step-th point (1: all),
  // then every point within the band of a found plane and within
  // plane_sample_gap_m of its sampled inliers joins it. Large clouds only.
  int plane_sample_step = 1;
  double plane_sample_gap_m = 0.05;

  // Detector 1: clusters standing off the planes.
  bool detect_off_plane_clusters = true;
  EuclideanClusterOptions clusters;
  SphereRansacOptions ransac;       // radius fields are set from the above
  int max_spheres_per_cluster = 2;  // RANSAC repeats on what is left
  // Accept: geometric RMS <= max_rms_k_sigma * (median range sigma of the
  // inliers), and the inliers' unit normals (p - c) / |p - c| have a mean
  // resultant length <= cos(min_cap_half_angle_deg) (a cap narrower than
  // that does not fix the radius).
  double max_rms_k_sigma = 2.0;
  double min_cap_half_angle_deg = 15.0;
  // Support regrown from the whole cloud around an accepted sphere (points
  // within the inlier band) before the final refit.
  bool regrow_support = true;

  // Detector 2: bumps on planes (balls resting on walls; known radius).
  bool detect_wall_bumps = false;
  double bump_min_z = 5.0;          // detection threshold (normalised mean)
  int bump_min_points = 6;          // points in the ball's disc, at least
  double bump_front_k_sigma = 3.0;  // slab: heights in [-k s, 2 r + k s]
  // Around a ball the wall is flat: the annulus between
  // bump_annulus_radii[0] and [1] radii, cut into bump_annulus_sectors
  // sectors, must have no sector whose normalised mean height exceeds
  // bump_max_annulus_z (rejects the ridges along room corners and the edges
  // of objects, where another surface rises out of the plane).
  double bump_annulus_inner_radii = 1.3;
  double bump_annulus_outer_radii = 2.5;
  int bump_annulus_sectors = 6;
  double bump_max_annulus_z = 3.5;
  // ... and the wall must surround the ball: every sector but one (the
  // ball's shadow) holds at least this many points (a bump at the edge of a
  // wall, where it meets the floor or another wall, cannot be told from the
  // junction). Points whose rays pass within the inner radius of the ball's
  // centre (its shadow) are not counted.
  int bump_min_sector_points = 3;
  // The joint fit's neighbourhood: points within this many radii of the
  // candidate's axis (normal through the centre), in the slab.
  double bump_neighbourhood_radii = 5.0;
  int max_candidates = 200;  // bumps kept (highest z first)

  // Presets. Ping-pong balls (radius known) on walls in a Hokuyo cloud.
  static LidarSphereDetectionOptions BallsOnWalls(double radius_m = 0.02);
  // Free-standing spheres of unknown radius within [min, max] (radius_m =
  // 0) or known radius (min = max = radius), noise sigma as given.
  static LidarSphereDetectionOptions FreeSpheres(double min_radius_m,
                                                 double max_radius_m,
                                                 const RangeNoiseModel& noise);
  bool Check(std::string* why) const;
};

enum class LidarSphereSource {
  kOffPlaneCluster,  // detector 1
  kWallBump,         // detector 2
};

struct LidarSphereCandidate {
  LidarSphereSource source = LidarSphereSource::kOffPlaneCluster;
  Sphere3d sphere;  // initial estimate
  // Detector 1: the sphere's inliers. Detector 2: the points of the disc
  // that raised the bump.
  std::vector<int> support;
  // Detector 2: ball and surrounding wall points for the joint fit, and the
  // wall: index into LidarSphereDetection::planes and its plane (normal
  // towards the sensor).
  std::vector<int> neighbourhood;
  int wall = -1;
  Plane3d wall_plane;
  double score = 0.0;  // detector 1: inlier count; detector 2: z
  double rms_m = 0.0;  // detector 1: geometric RMS of the support
  int cluster = -1;    // detector 1: index of its cluster
};

struct LidarSphereDetection {
  std::vector<SegmentedPlane> planes;  // inliers index the input points
  std::vector<int> off_plane;          // points in no plane
  int num_clusters = 0;                // detector 1: clusters examined
  std::vector<LidarSphereCandidate> candidates;
  // Why clusters were not taken (one line each, for reports).
  std::vector<std::string> rejections;
  std::vector<double> range_sigmas_m;  // per input point (given or modelled)
  double time_planes_s = 0.0;
  double time_total_s = 0.0;
};

// Runs the enabled detectors. `range_sigmas_m` may be empty (then from
// options.noise) or hold one sigma per point. CHECK-fails on invalid
// options or a sigma vector of the wrong size.
LidarSphereDetection DetectLidarSphereCandidates(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<double>& range_sigmas_m,
    const LidarSphereDetectionOptions& options);

// Detector 2 alone, on planes found elsewhere (their inliers index
// `points`; each is turned to face options.sensor_in_cloud): the wall bumps
// of radius options.radius_m, found and judged as
// DetectLidarSphereCandidates does (options.find_planes and the detector
// switches are not used). The axis calibration (solvers/axis_calibration.h)
// uses it to leave the balls out of its planes. Same preconditions.
LidarSphereDetection DetectWallBumpsOnPlanes(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<double>& range_sigmas_m,
    std::vector<SegmentedPlane> planes,
    const LidarSphereDetectionOptions& options);

}  // namespace mmcal
