// Planes in a point cloud: greedy multi-plane RANSAC with a connectivity
// constraint, and the total-least-squares plane through a set of points.
//
// A plane is n . p + d = 0 with |n| = 1, in the frame of the points (metres);
// SignedDistance is positive on the side n points to. Fitted planes are
// oriented so that the frame's origin (the sensor, for a lidar cloud) lies on
// their positive side (d >= 0).
//
// SegmentPlanes takes the largest plane first: RANSAC hypotheses from three
// points, each scored by the points of a fixed random subsample (at most
// max_sample_points of them) lying within inlier_distance_m; the best one's
// inliers among all remaining points are refitted (TLS) and re-collected,
// then restricted to their largest connected patch (points chained by gaps
// of at most normal_cluster_radius_m, each point linked to those of its 12
// nearest neighbours within that radius, via calib/core/kdtree.h), so that two
// coplanar surfaces apart (a table top and a shelf at its height) or the
// stray points of other surfaces crossing the band do not join one plane.
// The patch is refitted, its points removed, and the search repeats until
// max_planes planes are found or the best patch has fewer than min_inliers
// points. Finally the points near a corner, in the band of two planes, go to
// the nearer plane (the first plane found would otherwise keep a strip of
// every wall it meets), and the planes are refitted. Hypotheses are drawn from
// a point and two of its neighbours within sample_radius_m (three points of one
// surface far more often than three random points of a room), alternating with
// three random points. Everything is deterministic for a seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mmcal {

// A plane n . p + d = 0 with |n| = 1.
struct Plane3d {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset_m = 0.0;  // d
  double SignedDistance(const Eigen::Vector3d& p) const {
    return normal.dot(p) + offset_m;
  }
};

struct PlaneSegmentationOptions {
  double inlier_distance_m = 0.03;  // RANSAC inlier band (|distance| <= this)
  int min_inliers = 500;            // a plane needs this many points
  int max_planes = 8;               // stop after this many
  int ransac_iterations = 500;      // per plane
  double normal_cluster_radius_m =
      0.10;  // inliers must be connected: points farther than this from the
             // plane's largest connected patch are not taken (0: no check)
  uint64_t seed = 1;
  // Additions to the shared API:
  int max_sample_points = 20000;  // hypotheses are scored on a random
                                  // subsample of at most this many points
  double sample_radius_m =
      0.5;  // local hypotheses: two more points within this of the first
            // (0: only three random points)
  int refit_rounds = 2;  // refit + re-collect the band before the patch test
  bool reassign_to_nearest =
      true;  // at the end, a point in the band of two planes (a corner) goes
             // to the nearer one if it touches that one's patch
  bool Check(std::string* why) const;
};

struct SegmentedPlane {
  Plane3d plane;             // least-squares refit on the inliers
  std::vector<int> inliers;  // indices into the input points, ascending
  double rms_m = 0.0;        // RMS of the inliers' signed distances
};

// Greedy multi-plane RANSAC: largest plane first, its inliers removed, repeat.
// Deterministic for a seed. Points not in any plane are in *unassigned
// (ascending). CHECK-fails on invalid options.
std::vector<SegmentedPlane> SegmentPlanes(
    const std::vector<Eigen::Vector3d>& points,
    const PlaneSegmentationOptions& options,
    std::vector<int>* unassigned = nullptr);

// Total least squares plane through points (centroid + smallest
// eigenvector), oriented with the origin on its positive side. Fewer than 3
// indices give the default plane (z = 0).
Plane3d FitPlane(const std::vector<Eigen::Vector3d>& points,
                 const std::vector<int>& indices);

// The largest connected subset of `indices` (ascending): points chained by
// steps of at most radius_m, each point linked to those of its 12 nearest
// neighbours (among `indices`) within radius_m. Ties go to the component
// holding the smallest index.
std::vector<int> LargestConnectedComponent(
    const std::vector<Eigen::Vector3d>& points, const std::vector<int>& indices,
    double radius_m);

// RMS of the signed distances of points[indices] to the plane (0 if empty).
double PlaneRms(const std::vector<Eigen::Vector3d>& points,
                const std::vector<int>& indices, const Plane3d& plane);

}  // namespace mmcal
