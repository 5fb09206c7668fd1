// A plane fitted to lidar returns in the sensor's own noise model: the
// error of a return is along its beam (range noise), not normal to the
// plane (docs/extrinsic-calibration.md, "The chain", step 4).
//
// Model. The sensor sits at the cloud origin; point i is p_i (cloud frame,
// metres) on the ray u_i = p_i / |p_i| at the measured range r_i = |p_i|,
// with range sigma sigma_i. The plane n . x + d = 0 (|n| = 1) predicts the
// range where the beam meets it,
//   rhat_i = -d / (n . u_i),
// and the fit minimises sum ((r_i - rhat_i) / sigma_i)^2 over the plane by
// Gauss-Newton on three parameters (a1, a2, s) about the current plane: the
// normal n' = unit(n + a1 t1 + a2 t2) with (t1, t2) the tangent basis of n
// (the rule of PlaneTangentBasis, calib/camera/stereo_planes.h) and the
// plane moved by s along n at a reference point c on it. With q_i = rhat_i
// u_i the beam's point on the plane,
//   d rhat_i / d(a1, a2, s) = (-t1 . (q_i - c), -t2 . (q_i - c), 1) / (n .
//   u_i),
// so the information J^T W J (W = diag(1 / sigma_i^2)) has no cross terms
// between the tilts and s when c is the centroid of the q_i weighted by
// 1 / (sigma_i n . u_i)^2, the weights of the sigmas across the plane. The
// covariance of (a1, a2, s) is the inverse of that information at the
// solution, as stated by the sigmas: no variance factor, no floor.
//
// A total-least-squares fit with the sigmas across the plane (sigma_i
// |n . u_i|) has the same information but not the same estimating
// equation: it takes the noise as normal to the plane, and on a wall seen
// at grazing incidence the along-beam noise has a large component along
// the wall that tilts the normal and moves the plane (the unit test
// measures both, beam_plane_fit_test.cc).
//
// Rounds (FitPlaneAlongBeams). Each round selects, among the candidates,
// the returns whose beam meets the current plane at |n . u| >=
// min_abs_cosine (beyond grazing incidence), re-evaluates each return's
// range sigma at the range where its beam meets the current plane
// (sigma_i = range_sigma_i * noise.Sigma(rhat_i) / noise.Sigma(r_i): a
// sigma taken at the measured range gives the returns that came back short
// the larger weights and pulls the plane towards the sensor, see
// docs/extrinsic-calibration.md), rejects from the second round on the
// returns with |r_i - rhat_i| > reject_k_sigma sigma_i, and fits by
// Gauss-Newton from the current plane.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/lidar/lidar_model.h"
#include "calib/lidar/plane_segmentation.h"

namespace mmcal {

struct BeamPlaneFitOptions {
  int rounds = 3;               // fits; the second and later ones reject
  double reject_k_sigma = 3.0;  // |r - rhat| beyond this many sigmas
  // Returns whose beam meets the plane at |cos incidence| below this are
  // not used (0.2: beyond ~78 deg incidence).
  double min_abs_cosine = 0.2;
  int max_iterations = 20;  // Gauss-Newton steps per round
  // Converged when a step moves the plane by less than this anywhere over
  // the used returns (metres).
  double convergence_m = 1e-10;
  int min_points = 4;  // fewer returns in a round: not ok
  bool Check(std::string* why) const;
};

struct BeamPlaneFit {
  bool ok = false;      // false: see message, other fields unset
  std::string message;  // "ok" or why not
  // Unit normal, oriented like the initial plane's; the plane is
  // normal_in_cloud . p + offset_m = 0 and passes through the centroid.
  Eigen::Vector3d normal_in_cloud = Eigen::Vector3d::UnitZ();
  double offset_m = 0.0;
  // The used beams' points on the plane, weighted by 1 / (sigma n . u)^2:
  // where the offset is uncorrelated with the normal.
  Eigen::Vector3d centroid_in_cloud = Eigen::Vector3d::Zero();
  // Covariance of (a1, a2, s): the normal's angles about tangent_1,
  // tangent_2 (rad) and the plane's offset along the normal at the centroid
  // (m), the inverse of J^T W J at the solution (PlaneMeasurement's form,
  // calib/camera/stereo_planes.h).
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  Eigen::Vector3d tangent_1_in_cloud = Eigen::Vector3d::UnitX();
  Eigen::Vector3d tangent_2_in_cloud = Eigen::Vector3d::UnitY();
  int num_candidates = 0;             // indices given
  int num_points = 0;                 // returns used in the last round
  int iterations = 0;                 // Gauss-Newton steps over all rounds
  double rms_range_residual_m = 0.0;  // RMS of r - rhat over the used returns
  double rms_distance_m = 0.0;        // RMS of n . p + d over them
  // sum ((r - rhat) / sigma)^2 / (N - 3), reported only.
  double variance_factor = 0.0;
  double angle_sigma_rad = 0.0;  // sqrt of the larger eigenvalue of the 2x2
  double offset_sigma_m = 0.0;   // sqrt(covariance(2, 2))
};

// Fits the plane to points_in_cloud[candidates] (sensor at the cloud
// origin), starting from `initial` (its normal need not be unit), with
// range_sigmas_m (one per point, the sigma at the point's measured range)
// re-evaluated through `noise` each round. Expected failures (too few
// returns, a degenerate spread) come back as ok = false with the reason;
// CHECK-fails on invalid options, sizes or indices, or a sigma <= 0.
BeamPlaneFit FitPlaneAlongBeams(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const RangeNoiseModel& noise,
    const std::vector<int>& candidates, const Plane3d& initial,
    const BeamPlaneFitOptions& options = {});

// The returns a plane fit along the beams may use, selected by their
// noise-free beams: those whose beam (from the sensor at the cloud origin
// through the point) meets planes[plane] first among the segmented planes
// of at least min_plane_points, each plane limited to its inliers' patch
// (patch_grid.h: within patch_radius_m of an inlier, never beyond 2 sqrt(3)
// times that), at a range rhat within k_sigma range
// sigmas (at rhat) of the measured one. A segmentation that assigns each
// point to the plane it is nearest to keeps, near a concave edge, a wall's
// returns that came back short and hands those that came back long to the
// other surface, which pulls a fit on its inliers towards the sensor
// (0.08-0.30 mm with one scan a stop in the labs,
// docs/extrinsic-calibration.md, "The chain", step 4); which plane a beam
// meets first does not depend on the noise, and the range window is
// symmetric. Near a junction (the beam meets another segmented plane
// within 2 k_sigma range sigmas of this one) a return of either surface
// could fall into the window, and the first plane there depends on where
// the segmentation ended each patch: those returns are left out
// (exclude_junctions; by the noise-free ranges, so without bias). Only the
// points within patch_radius_m of the plane's inliers' bounding box are
// considered. Returns indices into points_in_cloud, ascending.
struct FirstHitOptions {
  double patch_radius_m = 0.03;
  double k_sigma = 4.0;
  int min_plane_points = 500;
  bool exclude_junctions = true;
  // The other plane counts at a junction where its hit lies this near its
  // inliers (patch_grid.h: within this, never beyond 2 sqrt(3) times it):
  // wider than the band a segmentation gives one of two meeting planes.
  double junction_patch_radius_m = 0.15;
  int num_threads = 2;  // 0: every core
  bool Check(std::string* why) const;
};
std::vector<int> SelectFirstHitReturns(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const RangeNoiseModel& noise,
    const std::vector<SegmentedPlane>& planes, int plane,
    const FirstHitOptions& options = {});

// The candidates of a plane without the discs where the surface is not
// flat: an unsegmented surface meeting the plane (a wall the segmentation
// did not find, whose returns near the corner lie within the window), an
// object or ball resting on it. Disc centres are the mean feet (projections
// onto the plane) of the candidates in cells of half a disc radius; in a
// disc of disc_radius_m the normalised mean height z = sum(h / s^2) /
// sqrt(sum(1 / s^2)), h the signed distance towards the sensor (cloud
// origin) and s the range sigma times |n . u|, is N(0, 1) on a flat surface
// whatever the noise; a disc of at least min_disc_points with |z| > max_z
// (5: a chance of 6e-7 a disc) has its candidates left out. The heights
// are taken against the plane refitted along the beams (FitPlaneAlongBeams,
// from `plane`) on what is kept, up to `rounds` times until the discs
// settle: the given plane carries the uneven part's pull. Returns indices
// into points_in_cloud, ascending; *left_out (optional) counts the
// candidates removed.
struct FlatnessOptions {
  double disc_radius_m = 0.10;
  double max_z = 5.0;
  int min_disc_points = 10;
  int rounds = 3;
  bool Check(std::string* why) const;
};
std::vector<int> LeaveOutUnevenDiscs(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const RangeNoiseModel& noise,
    const Plane3d& plane, const std::vector<int>& candidates,
    const FlatnessOptions& options, int* left_out = nullptr);

}  // namespace mmcal
