// Greedy multi-plane RANSAC with a connectivity constraint
// (calib/lidar/plane_segmentation.h).
#include "calib/lidar/plane_segmentation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"
#include "calib/core/kdtree.h"

namespace mmcal {
namespace {

// Connectivity follows the edges from every point to those of its nearest
// neighbours that lie within the radius (a k-nearest-neighbour graph cut at
// the radius: as good as the full radius graph on a sampled surface and
// an order of magnitude faster on dense clouds, whose radius balls hold
// hundreds of points).
constexpr int kConnectivityNeighbours = 12;

// Draws for a local hypothesis' second and third point before giving up.
constexpr int kLocalDraws = 200;

// Three points closer to collinear than this (|cross| / (|a| |b|), the sine
// of the angle between the two edges) make no hypothesis.
constexpr double kMinSineOfSampleAngle = 1e-3;

// A uniform index in [0, n) from the generator (n > 0); plain modulo is
// deterministic across standard libraries, unlike
// std::uniform_int_distribution, and its bias is negligible here.
int RandomIndex(std::mt19937_64* rng, int n) {
  return static_cast<int>((*rng)() % static_cast<uint64_t>(n));
}

bool PlaneThrough(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                  const Eigen::Vector3d& c, Plane3d* plane) {
  const Eigen::Vector3d u = b - a, v = c - a;
  const Eigen::Vector3d n = u.cross(v);
  const double scale = u.norm() * v.norm();
  if (!(scale > 0) || n.norm() < kMinSineOfSampleAngle * scale) return false;
  plane->normal = n.normalized();
  plane->offset_m = -plane->normal.dot(a);
  return true;
}

// Moves points in the band of two planes (near a corner) to the one they are
// closer to, when they also touch its patch (within the connectivity
// radius), then refits the planes that changed.
void ReassignToNearest(const std::vector<Eigen::Vector3d>& points,
                       const PlaneSegmentationOptions& options,
                       std::vector<SegmentedPlane>* planes) {
  const int num_planes = static_cast<int>(planes->size());
  const double band = options.inlier_distance_m;
  const double reach = options.normal_cluster_radius_m > 0
                           ? options.normal_cluster_radius_m
                           : std::numeric_limits<double>::infinity();
  std::vector<std::unique_ptr<KdTree3d>> trees(num_planes);
  auto tree = [&](int j) -> const KdTree3d& {
    if (!trees[j]) {
      std::vector<Eigen::Vector3d> p;
      p.reserve((*planes)[j].inliers.size());
      for (int i : (*planes)[j].inliers) p.push_back(points[i]);
      trees[j] = std::make_unique<KdTree3d>(std::move(p));
    }
    return *trees[j];
  };
  std::vector<std::vector<int>> moved_in(num_planes);
  std::vector<char> changed(num_planes, 0);
  for (int a = 0; a < num_planes; ++a) {
    std::vector<int> keep;
    keep.reserve((*planes)[a].inliers.size());
    for (int i : (*planes)[a].inliers) {
      const double da = std::abs((*planes)[a].plane.SignedDistance(points[i]));
      int best = a;
      double best_d = da;
      for (int b = 0; b < num_planes; ++b) {
        if (b == a) continue;
        const double db =
            std::abs((*planes)[b].plane.SignedDistance(points[i]));
        if (db <= band && db < best_d) {
          double gap_sq = 0.0;
          if (tree(b).Nearest(points[i], &gap_sq) >= 0 &&
              gap_sq <= reach * reach) {
            best = b;
            best_d = db;
          }
        }
      }
      if (best == a) {
        keep.push_back(i);
      } else {
        moved_in[best].push_back(i);
        changed[a] = changed[best] = 1;
      }
    }
    (*planes)[a].inliers.swap(keep);
  }
  for (int j = 0; j < num_planes; ++j) {
    if (!changed[j]) continue;
    SegmentedPlane& s = (*planes)[j];
    s.inliers.insert(s.inliers.end(), moved_in[j].begin(), moved_in[j].end());
    std::sort(s.inliers.begin(), s.inliers.end());
    s.plane = FitPlane(points, s.inliers);
    s.rms_m = PlaneRms(points, s.inliers, s.plane);
  }
}

}  // namespace

bool PlaneSegmentationOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(inlier_distance_m > 0 && std::isfinite(inlier_distance_m))) {
    s << "inlier_distance_m must be > 0";
  } else if (min_inliers < 3) {
    s << "min_inliers must be >= 3";
  } else if (max_planes < 1) {
    s << "max_planes must be >= 1";
  } else if (ransac_iterations < 1) {
    s << "ransac_iterations must be >= 1";
  } else if (!(normal_cluster_radius_m >= 0 &&
               std::isfinite(normal_cluster_radius_m))) {
    s << "normal_cluster_radius_m must be >= 0 (0: no connectivity test)";
  } else if (max_sample_points < 3) {
    s << "max_sample_points must be >= 3";
  } else if (!(sample_radius_m >= 0 && std::isfinite(sample_radius_m))) {
    s << "sample_radius_m must be >= 0";
  } else if (refit_rounds < 0) {
    s << "refit_rounds must be >= 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

Plane3d FitPlane(const std::vector<Eigen::Vector3d>& points,
                 const std::vector<int>& indices) {
  Plane3d plane;
  if (indices.size() < 3) return plane;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int i : indices) centroid += points[i];
  centroid /= static_cast<double>(indices.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (int i : indices) {
    const Eigen::Vector3d d = points[i] - centroid;
    scatter.noalias() += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig =
      SymmetricEigen<Eigen::Matrix3d>(scatter);
  plane.normal = eig.eigenvectors().col(0).normalized();  // smallest
  plane.offset_m = -plane.normal.dot(centroid);
  if (plane.offset_m < 0) {
    plane.normal = -plane.normal;
    plane.offset_m = -plane.offset_m;
  }
  return plane;
}

double PlaneRms(const std::vector<Eigen::Vector3d>& points,
                const std::vector<int>& indices, const Plane3d& plane) {
  if (indices.empty()) return 0.0;
  double sum = 0.0;
  for (int i : indices) {
    const double d = plane.SignedDistance(points[i]);
    sum += d * d;
  }
  return std::sqrt(sum / indices.size());
}

std::vector<int> LargestConnectedComponent(
    const std::vector<Eigen::Vector3d>& points, const std::vector<int>& indices,
    double radius_m) {
  if (indices.empty() || radius_m <= 0) return indices;
  std::vector<Eigen::Vector3d> subset;
  subset.reserve(indices.size());
  for (int i : indices) subset.push_back(points[i]);
  const KdTree3d tree(std::move(subset));
  const int n = static_cast<int>(indices.size());
  std::vector<int> label(n, -1);
  std::vector<int> sizes;
  std::vector<int> queue;
  std::vector<double> distances_sq;
  const double radius_sq = radius_m * radius_m;
  for (int seed = 0; seed < n; ++seed) {
    if (label[seed] >= 0) continue;
    const int id = static_cast<int>(sizes.size());
    label[seed] = id;
    queue.assign(1, seed);
    for (size_t head = 0; head < queue.size(); ++head) {
      const std::vector<int> near = tree.KNearest(
          tree.points()[queue[head]], kConnectivityNeighbours, &distances_sq);
      for (size_t q = 0; q < near.size(); ++q) {
        const int j = near[q];
        if (label[j] < 0 && distances_sq[q] <= radius_sq) {
          label[j] = id;
          queue.push_back(j);
        }
      }
    }
    sizes.push_back(static_cast<int>(queue.size()));
  }
  // Largest; the first in seed order (smallest index) on a tie.
  const int best = static_cast<int>(
      std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  std::vector<int> out;
  out.reserve(sizes[best]);
  for (int k = 0; k < n; ++k) {
    if (label[k] == best) out.push_back(indices[k]);
  }
  return out;  // ascending, as `indices` is when the caller's is
}

std::vector<SegmentedPlane> SegmentPlanes(
    const std::vector<Eigen::Vector3d>& points,
    const PlaneSegmentationOptions& options, std::vector<int>* unassigned) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const int n = static_cast<int>(points.size());
  std::mt19937_64 rng(options.seed);
  std::vector<char> alive(n, 1);

  // The fixed scoring subsample (partial Fisher-Yates), ascending.
  std::vector<int> sample(n);
  std::iota(sample.begin(), sample.end(), 0);
  if (n > options.max_sample_points) {
    for (int k = 0; k < options.max_sample_points; ++k) {
      std::swap(sample[k], sample[k + RandomIndex(&rng, n - k)]);
    }
    sample.resize(options.max_sample_points);
    std::sort(sample.begin(), sample.end());
  }
  std::vector<SegmentedPlane> planes;
  const double band = options.inlier_distance_m;
  std::vector<int> alive_sample;  // positions into `sample`
  while (static_cast<int>(planes.size()) < options.max_planes) {
    alive_sample.clear();
    for (int k = 0; k < static_cast<int>(sample.size()); ++k) {
      if (alive[sample[k]]) alive_sample.push_back(k);
    }
    const int m = static_cast<int>(alive_sample.size());
    if (m < 3) break;
    Plane3d best;
    int best_score = -1;
    for (int it = 0; it < options.ransac_iterations; ++it) {
      int a = sample[alive_sample[RandomIndex(&rng, m)]];
      int b = -1, c = -1;
      if (options.sample_radius_m > 0 && it % 2 == 0) {
        // Local: two more alive points within sample_radius_m of the first,
        // by rejection from the alive sample.
        const double r2 = options.sample_radius_m * options.sample_radius_m;
        for (int draw = 0; draw < kLocalDraws && c < 0; ++draw) {
          const int q = sample[alive_sample[RandomIndex(&rng, m)]];
          if (q == a || q == b || (points[q] - points[a]).squaredNorm() > r2)
            continue;
          (b < 0 ? b : c) = q;
        }
        if (c < 0) continue;
      } else {
        b = sample[alive_sample[RandomIndex(&rng, m)]];
        c = sample[alive_sample[RandomIndex(&rng, m)]];
        if (a == b || a == c || b == c) continue;
      }
      Plane3d h;
      if (!PlaneThrough(points[a], points[b], points[c], &h)) continue;
      int score = 0;
      for (int k : alive_sample) {
        if (std::abs(h.SignedDistance(points[sample[k]])) <= band) ++score;
      }
      if (score > best_score) {
        best_score = score;
        best = h;
      }
    }
    if (best_score < 3) break;

    // The band among all remaining points, refitted.
    auto collect = [&](const Plane3d& plane) {
      std::vector<int> in;
      for (int i = 0; i < n; ++i) {
        if (alive[i] && std::abs(plane.SignedDistance(points[i])) <= band)
          in.push_back(i);
      }
      return in;
    };
    std::vector<int> inliers = collect(best);
    Plane3d plane = best;
    for (int r = 0; r < options.refit_rounds && inliers.size() >= 3; ++r) {
      plane = FitPlane(points, inliers);
      inliers = collect(plane);
    }
    if (static_cast<int>(inliers.size()) < options.min_inliers) break;
    inliers = LargestConnectedComponent(points, inliers,
                                        options.normal_cluster_radius_m);
    if (static_cast<int>(inliers.size()) < options.min_inliers) break;
    SegmentedPlane out;
    out.plane = FitPlane(points, inliers);
    out.rms_m = PlaneRms(points, inliers, out.plane);
    for (int i : inliers) alive[i] = 0;
    out.inliers = std::move(inliers);
    VLOG(2) << "plane " << planes.size() << ": n "
            << out.plane.normal.transpose() << " d " << out.plane.offset_m
            << " inliers " << out.inliers.size() << " rms " << out.rms_m;
    planes.push_back(std::move(out));
  }
  if (options.reassign_to_nearest && planes.size() > 1) {
    ReassignToNearest(points, options, &planes);
  }
  if (unassigned) {
    unassigned->clear();
    for (int i = 0; i < n; ++i) {
      if (alive[i]) unassigned->push_back(i);
    }
  }
  return planes;
}

}  // namespace mmcal
