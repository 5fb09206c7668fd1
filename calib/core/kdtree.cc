// KdTree3d over nanoflann 1.4 (calib/core/kdtree.h).

#include "calib/core/kdtree.h"

#include <algorithm>
#include <cstdint>
#include <utility>

#include <glog/logging.h>

#include <nanoflann.hpp>

namespace mmcal {
namespace {

// nanoflann's dataset interface over the tree's own copy of the points.
struct PointsAdaptor {
  std::vector<Eigen::Vector3d> points;
  size_t kdtree_get_point_count() const { return points.size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return points[i][dim]; }
  template <class BoundingBox>
  bool kdtree_get_bbox(BoundingBox& /*bbox*/) const {
    return false;  // let nanoflann compute it
  }
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<double, PointsAdaptor>, PointsAdaptor, 3,
    uint32_t>;

}  // namespace

struct KdTree3d::Impl {
  PointsAdaptor adaptor;
  std::unique_ptr<Tree> tree;
};

KdTree3d::KdTree3d(std::vector<Eigen::Vector3d> points, int leaf_size)
    : impl_(std::make_unique<Impl>()) {
  CHECK_GT(leaf_size, 0);
  CHECK_LT(points.size(), size_t{UINT32_MAX});
  impl_->adaptor.points = std::move(points);
  // The constructor builds the index (nanoflann >= 1.4).
  impl_->tree =
      std::make_unique<Tree>(3, impl_->adaptor,
                             nanoflann::KDTreeSingleIndexAdaptorParams(
                                 static_cast<size_t>(leaf_size)));
}

KdTree3d::~KdTree3d() = default;
KdTree3d::KdTree3d(KdTree3d&&) noexcept = default;
KdTree3d& KdTree3d::operator=(KdTree3d&&) noexcept = default;

int KdTree3d::size() const {
  return static_cast<int>(impl_->adaptor.points.size());
}

const std::vector<Eigen::Vector3d>& KdTree3d::points() const {
  return impl_->adaptor.points;
}

int KdTree3d::Nearest(const Eigen::Vector3d& query,
                      double* distance_sq_m2) const {
  if (impl_->adaptor.points.empty()) return -1;
  uint32_t index = 0;
  double distance_sq = 0.0;
  const size_t found =
      impl_->tree->knnSearch(query.data(), 1, &index, &distance_sq);
  if (found == 0) return -1;
  if (distance_sq_m2 != nullptr) *distance_sq_m2 = distance_sq;
  return static_cast<int>(index);
}

std::vector<int> KdTree3d::KNearest(
    const Eigen::Vector3d& query, int k,
    std::vector<double>* distances_sq_m2) const {
  CHECK_GE(k, 0);
  const size_t wanted =
      std::min(static_cast<size_t>(k), impl_->adaptor.points.size());
  std::vector<uint32_t> indices(wanted);
  std::vector<double> distances_sq(wanted);
  const size_t found =
      wanted == 0 ? 0
                  : impl_->tree->knnSearch(query.data(), wanted, indices.data(),
                                           distances_sq.data());
  std::vector<int> result(indices.begin(), indices.begin() + found);
  if (distances_sq_m2 != nullptr) {
    distances_sq.resize(found);
    *distances_sq_m2 = std::move(distances_sq);
  }
  return result;
}

std::vector<int> KdTree3d::WithinRadius(
    const Eigen::Vector3d& query, double radius_m,
    std::vector<double>* distances_sq_m2) const {
  CHECK_GE(radius_m, 0.0);
  std::vector<int> result;
  if (distances_sq_m2 != nullptr) distances_sq_m2->clear();
  if (impl_->adaptor.points.empty()) return result;
  std::vector<std::pair<uint32_t, double>> matches;
  // L2_Simple_Adaptor works in squared distances, so is the search radius.
  nanoflann::SearchParams params;
  params.sorted = true;
  impl_->tree->radiusSearch(query.data(), radius_m * radius_m, matches, params);
  result.reserve(matches.size());
  if (distances_sq_m2 != nullptr) distances_sq_m2->reserve(matches.size());
  for (const auto& [index, distance_sq] : matches) {
    result.push_back(static_cast<int>(index));
    if (distances_sq_m2 != nullptr) distances_sq_m2->push_back(distance_sq);
  }
  return result;
}

}  // namespace mmcal
