// KdTree3d against brute force on seeded random points.

#include "calib/core/kdtree.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

std::vector<Eigen::Vector3d> RandomPoints(int count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::vector<Eigen::Vector3d> points(count);
  for (auto& p : points) p = {uniform(rng), uniform(rng), uniform(rng)};
  return points;
}

TEST(KdTree3d, MatchesBruteForce) {
  const std::vector<Eigen::Vector3d> points = RandomPoints(5000, 3);
  const KdTree3d tree(points);
  ASSERT_EQ(tree.size(), 5000);
  const std::vector<Eigen::Vector3d> queries = RandomPoints(200, 4);
  constexpr double kRadiusM = 0.15;
  constexpr int kK = 7;
  for (const Eigen::Vector3d& q : queries) {
    std::vector<std::pair<double, int>> by_distance;
    for (int i = 0; i < static_cast<int>(points.size()); ++i) {
      by_distance.push_back({(points[i] - q).squaredNorm(), i});
    }
    std::sort(by_distance.begin(), by_distance.end());

    double nearest_sq = -1.0;
    EXPECT_EQ(tree.Nearest(q, &nearest_sq), by_distance[0].second);
    EXPECT_DOUBLE_EQ(nearest_sq, by_distance[0].first);

    std::vector<double> knn_sq;
    const std::vector<int> knn = tree.KNearest(q, kK, &knn_sq);
    ASSERT_EQ(knn.size(), size_t{kK});
    for (int j = 0; j < kK; ++j) {
      EXPECT_EQ(knn[j], by_distance[j].second);
      EXPECT_DOUBLE_EQ(knn_sq[j], by_distance[j].first);
    }

    std::vector<double> within_sq;
    const std::vector<int> within = tree.WithinRadius(q, kRadiusM, &within_sq);
    size_t expected = 0;
    while (expected < by_distance.size() &&
           by_distance[expected].first <= kRadiusM * kRadiusM) {
      ++expected;
    }
    ASSERT_EQ(within.size(), expected);
    for (size_t j = 0; j < expected; ++j) {
      EXPECT_EQ(within[j], by_distance[j].second);
      EXPECT_DOUBLE_EQ(within_sq[j], by_distance[j].first);
    }
  }
}

TEST(KdTree3d, EmptyAndSmallTrees) {
  const KdTree3d empty({});
  EXPECT_EQ(empty.Nearest(Eigen::Vector3d::Zero()), -1);
  EXPECT_TRUE(empty.KNearest(Eigen::Vector3d::Zero(), 3).empty());
  EXPECT_TRUE(empty.WithinRadius(Eigen::Vector3d::Zero(), 1.0).empty());

  KdTree3d two({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0)});
  EXPECT_EQ(two.KNearest(Eigen::Vector3d(0.9, 0, 0), 5).size(), 2u);
  // A moved tree keeps answering (its index points at its own copy).
  KdTree3d moved = std::move(two);
  EXPECT_EQ(moved.Nearest(Eigen::Vector3d(0.9, 0, 0)), 1);
}

}  // namespace
}  // namespace mmcal
