// Rigid registration of a point cloud to a reference: point-to-plane ICP.
//
// Problem: find target_from_source (p_in_target = target_from_source *
// p_in_source; for the evaluation the source is the lidar `cloud` and the
// target the reference `ref`, so the result is ref_from_cloud) minimising
//   sum_i  rho( n_j(i) . (target_from_source * s_i - c_j(i)) )
// over a subsample s_i of the source, where j(i) is the nearest target
// point of the moved s_i and (n_j, c_j) the plane of its k nearest target
// points (PCA: unit normal, centroid; computed once per target point on
// first use), and rho a Huber loss. The plane through the centroid rather
// than through t_j itself: the nearest t_j is preferentially one whose own
// noise leans towards the query, which would shrink every residual (by
// ~2.5 % for 8 mm against a 1 mm-noise target 1.2 cm apart). Correspondences
// farther than the current gate are dropped; the gate shrinks through a
// schedule (e.g. 0.20, 0.10, 0.05, 0.03 m), each stage iterating until the
// update is below the step thresholds, so a start a few cm and degrees off is
// pulled in and the final estimate uses only close correspondences. Optionally
// only the trim_fraction with the smallest residuals is kept (trimmed ICP).
//
// Each iteration is one Gauss-Newton step on the 6 parameters of a left
// update about the correspondences' centroid c:
//   q' = Exp(w) (q - c) + c + v,   r' ~ r + ((q - c) x n) . w + n . v,
// solved from the 6x6 normal equations with Eigen (no Ceres: the problem is
// linear in the step). A Hessian whose smallest eigenvalue is below
// min_eigenvalue_ratio times its largest is reported as kDegenerate (one
// plane, two parallel planes or a corridor leave directions unobserved).
// Units: metres and radians; frames as named.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/kdtree.h"
#include "calib/core/rigid.h"

namespace mmcal {

// A least-squares plane through a neighbourhood: its centroid, unit normal
// (the eigenvector of the smallest eigenvalue of the scatter matrix; sign
// arbitrary) and surface variation lambda_min / (lambda_0 + lambda_1 +
// lambda_2) in [0, 1/3] (0 on a perfect plane).
struct LocalPlane {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double surface_variation = 0.0;
  int neighbours = 0;
};
// The plane of points[indices]; neighbours = 0 (and the defaults) when
// fewer than 3 indices are given.
LocalPlane FitLocalPlane(const std::vector<Eigen::Vector3d>& points,
                         const std::vector<int>& indices);

// The permutation that orders the points along a Z-order (Morton) curve
// over their bounding box (21 bits an axis): neighbours in space become
// neighbours in memory. A KD-tree built over points in this order, and
// queried in this order, touches far fewer cache lines: on this machine
// 1 M nearest-neighbour queries into a 1 M-point tree take ~7x less time
// than in random order, and the tree builds ~4x faster.
std::vector<int> SpatialOrder(const std::vector<Eigen::Vector3d>& points);

// One point a voxel: the centroid of the points in each cube of side
// voxel_m (a grid anchored at the origin), in the Z-order of the voxels
// (spatially coherent); deterministic. A dense, noisy reference (a 2 mm,
// 1 mm-noise survey) registers faster and gets steadier normals so.
// CHECK-fails unless voxel_m > 0 and every coordinate / voxel_m fits in
// +-2^20.
std::vector<Eigen::Vector3d> VoxelDownsample(
    const std::vector<Eigen::Vector3d>& points, double voxel_m);

// The target cloud of a registration: its KD-tree, built once, and
// per-point normals computed on demand and cached.
class RegistrationTarget {
 public:
  // normal_neighbours: k of the PCA normals (>= 3).
  explicit RegistrationTarget(std::vector<Eigen::Vector3d> points_in_target,
                              int normal_neighbours = 20);
  int size() const { return tree_.size(); }
  const std::vector<Eigen::Vector3d>& points() const { return tree_.points(); }
  const KdTree3d& tree() const { return tree_; }
  int normal_neighbours() const { return normal_neighbours_; }

  // Computes the plane of every listed point that has none yet, on
  // `threads` threads (0: all cores). Indices may repeat.
  void EnsurePlanes(const std::vector<int>& indices, int threads);
  bool HasPlane(int i) const { return has_plane_[i] != 0; }
  // The cached plane at point i (CHECK: has one): {x : normal . x =
  // plane_offset_m} through the centroid of its neighbourhood (so the
  // target's own noise is averaged over k points), and its surface
  // variation.
  const Eigen::Vector3f& normal(int i) const;
  double plane_offset_m(int i) const;
  float surface_variation(int i) const;

 private:
  KdTree3d tree_;
  int normal_neighbours_;
  std::vector<Eigen::Vector3f> normals_;
  std::vector<double> offsets_;
  std::vector<float> variation_;
  std::vector<uint8_t> has_plane_;
};

struct IcpOptions {
  // Correspondence gates, metres, largest first: one stage each.
  std::vector<double> max_correspondence_distances_m = {0.20, 0.10, 0.05, 0.03};
  int max_iterations_per_stage = 20;  // Gauss-Newton steps a stage at most
  // A stage has converged when a step rotates less than this (rad) and
  // translates less than min_translation_step_m (m).
  double min_rotation_step_rad = 1e-5;
  double min_translation_step_m = 1e-5;
  // Source points used: a seeded random subset of at most this many (0:
  // all). ICP's precision barely improves beyond ~1e4 points.
  int max_source_points = 20000;
  // Huber threshold on the point-to-plane residual, metres (0: plain least
  // squares within the gate).
  double huber_threshold_m = 0.01;
  // Keep only this share of the gated correspondences, smallest |residual|
  // first (1: keep all; trimmed ICP below 1 for partial overlap).
  double trim_fraction = 1.0;
  // Correspondences whose target neighbourhood is not flat (surface
  // variation above this; 1/3 is isotropic scatter) are skipped.
  double max_surface_variation = 0.15;
  // Fewer correspondences than this in any iteration: kTooFewCorrespondences.
  int min_correspondences = 30;
  // Smallest over largest eigenvalue of the 6x6 Hessian (rotations scaled
  // by the RMS lever arm) below this: kDegenerate. Noisy normals give an
  // unobserved direction a floor of about the normals' variance (one plane
  // of a 1 mm-noise target: 6e-5); the room corner of the tests has 0.22.
  double min_eigenvalue_ratio = 1e-3;
  uint64_t seed = 1;    // source subsample
  int num_threads = 0;  // 0: all cores
  bool Check(std::string* why) const;
};

enum class IcpStatus {
  kConverged,              // the last stage's step fell below the thresholds
  kNotConverged,           // the last stage ran out of iterations
  kTooFewCorrespondences,  // an iteration had < min_correspondences
  kDegenerate,             // the geometry leaves a direction unobserved
};
const char* ToString(IcpStatus status);

struct IcpStageSummary {
  double max_distance_m = 0.0;
  int iterations = 0;
  bool converged = false;
  int correspondences = 0;  // in its last iteration
  double rms_m = 0.0;       // point-to-plane RMS in its last iteration
};

struct IcpSummary {
  IcpStatus status = IcpStatus::kNotConverged;
  std::string message;  // why, for a status other than kConverged
  // The estimate (the initial transform moved by every step taken; on
  // kTooFewCorrespondences or kDegenerate the last good estimate).
  Rigid3d target_from_source;
  int iterations = 0;          // Gauss-Newton steps, all stages
  int source_points_used = 0;  // the subsample's size
  // At the returned transform, within the last gate (after the last step):
  int correspondences = 0;
  double rms_m = 0.0;         // unweighted point-to-plane RMS
  double inlier_share = 0.0;  // correspondences / source_points_used
  std::vector<IcpStageSummary> stages;
  double seconds = 0.0;
  bool usable() const { return status == IcpStatus::kConverged; }
};

// Registers points_in_source to the target starting from
// initial_target_from_source. CHECK-fails on options that fail Check();
// an empty source or target is kTooFewCorrespondences.
IcpSummary RegisterPointToPlane(
    const std::vector<Eigen::Vector3d>& points_in_source,
    RegistrationTarget* target, const Rigid3d& initial_target_from_source,
    const IcpOptions& options);

}  // namespace mmcal
