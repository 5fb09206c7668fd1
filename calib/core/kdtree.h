// A 3-D KD-tree for nearest-neighbour, k-nearest and radius queries over a
// point set in one frame (metres). Used by plane segmentation, sphere
// clustering, registration (ICP) and evaluation.
//
// It wraps nanoflann (libnanoflann-dev, header-only; docs/dependencies.md
// says why a library and not our own tree). The tree keeps its own copy of
// the points, so it stays valid whatever happens to the caller's vector;
// nanoflann stays out of this header. Queries are const and may run from
// several threads at once.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

namespace mmcal {

class KdTree3d {
 public:
  explicit KdTree3d(std::vector<Eigen::Vector3d> points, int leaf_size = 16);
  ~KdTree3d();
  KdTree3d(KdTree3d&&) noexcept;
  KdTree3d& operator=(KdTree3d&&) noexcept;
  KdTree3d(const KdTree3d&) = delete;
  KdTree3d& operator=(const KdTree3d&) = delete;

  int size() const;
  const std::vector<Eigen::Vector3d>& points() const;

  // The nearest point's index, or -1 for an empty tree; *distance_sq_m2
  // (when given) receives its squared distance.
  int Nearest(const Eigen::Vector3d& query,
              double* distance_sq_m2 = nullptr) const;
  // The k nearest points, closest first (fewer when the tree is smaller).
  std::vector<int> KNearest(
      const Eigen::Vector3d& query, int k,
      std::vector<double>* distances_sq_m2 = nullptr) const;
  // Every point within radius_m (inclusive), closest first.
  std::vector<int> WithinRadius(
      const Eigen::Vector3d& query, double radius_m,
      std::vector<double>* distances_sq_m2 = nullptr) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mmcal
