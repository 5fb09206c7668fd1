// SegmentPlanes and FitPlane on seeded synthetic clouds with known planes:
// a room corner with noise and clutter, coplanar patches apart (the
// connectivity constraint), determinism and the option checks.
#include "calib/lidar/plane_segmentation.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace mmcal {
namespace {

constexpr double kExactTolerance = 1e-9;
constexpr double kNormalToleranceRad = 0.5 * M_PI / 180;  // 0.5 deg
constexpr double kOffsetToleranceM = 0.003;
// Share of a true plane's points a segmented plane must hold, and of a
// segmented plane's points that must come from its true plane.
constexpr double kMinRecall = 0.95;
constexpr double kMinPurity = 0.99;

// Points on the rectangle centre + s u + t v, |s| <= hu, |t| <= hv, with
// Gaussian noise along the normal.
void AddPatch(const Eigen::Vector3d& centre, const Eigen::Vector3d& u,
              const Eigen::Vector3d& v, double hu, double hv, int count,
              double noise_m, int label, std::mt19937_64* rng,
              std::vector<Eigen::Vector3d>* points, std::vector<int>* labels) {
  std::uniform_real_distribution<double> su(-hu, hu), sv(-hv, hv);
  std::normal_distribution<double> noise(0.0, noise_m);
  const Eigen::Vector3d n = u.cross(v).normalized();
  for (int k = 0; k < count; ++k) {
    points->push_back(centre + su(*rng) * u + sv(*rng) * v + noise(*rng) * n);
    labels->push_back(label);
  }
}

TEST(FitPlane, ExactOnNoiseFreePointsAndOrientedToTheOrigin) {
  // The plane x + 2y + 2z = 6: n = (1, 2, 2) / 3, d = -2 with that normal;
  // the fit orients it so that the origin is on the positive side: n =
  // -(1, 2, 2) / 3, d = 2.
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 4; ++j) {
      const double y = 0.3 * i, z = 0.2 * j;
      points.emplace_back(6 - 2 * y - 2 * z, y, z);
    }
  }
  std::vector<int> all(points.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const Plane3d plane = FitPlane(points, all);
  EXPECT_NEAR(plane.normal.x(), -1.0 / 3, kExactTolerance);
  EXPECT_NEAR(plane.normal.y(), -2.0 / 3, kExactTolerance);
  EXPECT_NEAR(plane.normal.z(), -2.0 / 3, kExactTolerance);
  EXPECT_NEAR(plane.offset_m, 2.0, kExactTolerance);
  EXPECT_NEAR(PlaneRms(points, all, plane), 0.0, kExactTolerance);
  // The signed distance of the origin is d.
  EXPECT_NEAR(plane.SignedDistance(Eigen::Vector3d::Zero()), 2.0,
              kExactTolerance);
}

// A room corner (floor, two walls) with 5 mm noise, a box on the floor and
// uniform clutter: the three planes come out largest first, with their
// points and nothing else.
TEST(SegmentPlanes, RoomCornerWithClutter) {
  std::mt19937_64 rng(7);
  std::vector<Eigen::Vector3d> points;
  std::vector<int> labels;  // 0 floor, 1 east wall, 2 north wall, -1 clutter
  constexpr double kNoiseM = 0.005;
  AddPatch({2, 1.5, 0}, {1, 0, 0}, {0, 1, 0}, 2.0, 1.5, 12000, kNoiseM, 0, &rng,
           &points, &labels);  // floor z = 0
  AddPatch({4, 1.5, 1.2}, {0, 0, 1}, {0, 1, 0}, 1.2, 1.5, 9000, kNoiseM, 1,
           &rng, &points, &labels);  // wall x = 4
  AddPatch({2, 3, 1.2}, {1, 0, 0}, {0, 0, 1}, 2.0, 1.2, 6000, kNoiseM, 2, &rng,
           &points, &labels);  // wall y = 3
  std::uniform_real_distribution<double> ux(0.5, 3.5), uy(0.5, 2.5),
      uz(0.2, 2.2);
  for (int k = 0; k < 1500; ++k) {
    points.emplace_back(ux(rng), uy(rng), uz(rng));
    labels.push_back(-1);
  }
  // The rig stands at (2, 1.5, 1): express the cloud there.
  for (auto& p : points) p -= Eigen::Vector3d(2, 1.5, 1);
  const Eigen::Vector3d true_normals[3] = {
      {0, 0, 1}, {-1, 0, 0}, {0, -1, 0}};  // towards the rig
  const double true_offsets[3] = {1.0, 2.0, 1.5};
  const int true_counts[3] = {12000, 9000, 6000};

  PlaneSegmentationOptions options;
  options.max_planes = 5;
  options.min_inliers = 1000;
  std::vector<int> unassigned;
  const std::vector<SegmentedPlane> planes =
      SegmentPlanes(points, options, &unassigned);
  ASSERT_EQ(planes.size(), 3u);
  for (int p = 0; p < 3; ++p) {
    const SegmentedPlane& s = planes[p];
    EXPECT_LT(std::acos(std::min(1.0, s.plane.normal.dot(true_normals[p]))),
              kNormalToleranceRad)
        << "plane " << p << " normal " << s.plane.normal.transpose();
    EXPECT_NEAR(s.plane.offset_m, true_offsets[p], kOffsetToleranceM);
    int from_true = 0;
    for (int i : s.inliers) from_true += labels[i] == p;
    EXPECT_GE(from_true, kMinRecall * true_counts[p]) << "plane " << p;
    EXPECT_GE(from_true, kMinPurity * s.inliers.size()) << "plane " << p;
    // Noise 5 mm; a 3 cm band keeps essentially all of it.
    EXPECT_NEAR(s.rms_m, kNoiseM, 0.1 * kNoiseM) << "plane " << p;
    EXPECT_TRUE(std::is_sorted(s.inliers.begin(), s.inliers.end()));
  }
  // Every point is in exactly one plane or unassigned.
  std::vector<int> seen(points.size(), 0);
  for (const auto& s : planes) {
    for (int i : s.inliers) ++seen[i];
  }
  for (int i : unassigned) ++seen[i];
  for (size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], 1) << i;

  // Deterministic for a seed.
  const std::vector<SegmentedPlane> again = SegmentPlanes(points, options);
  ASSERT_EQ(again.size(), planes.size());
  for (size_t p = 0; p < planes.size(); ++p) {
    EXPECT_EQ(again[p].inliers, planes[p].inliers);
    EXPECT_EQ(again[p].plane.normal, planes[p].plane.normal);
  }
}

// Two coplanar patches 1 m apart: with the connectivity test they are two
// planes (the larger first); without it, one.
TEST(SegmentPlanes, CoplanarPatchesApartAreSeparatePlanes) {
  std::mt19937_64 rng(11);
  std::vector<Eigen::Vector3d> points;
  std::vector<int> labels;
  AddPatch({0.5, 0.5, -1}, {1, 0, 0}, {0, 1, 0}, 0.5, 0.5, 2500, 0.002, 0, &rng,
           &points, &labels);
  AddPatch({2.25, 0.25, -1}, {1, 0, 0}, {0, 1, 0}, 0.25, 0.25, 900, 0.002, 1,
           &rng, &points, &labels);
  PlaneSegmentationOptions options;
  options.min_inliers = 500;
  const std::vector<SegmentedPlane> planes = SegmentPlanes(points, options);
  ASSERT_EQ(planes.size(), 2u);
  EXPECT_EQ(planes[0].inliers.size(), 2500u);
  EXPECT_EQ(planes[1].inliers.size(), 900u);
  for (int i : planes[0].inliers) EXPECT_EQ(labels[i], 0);
  for (int i : planes[1].inliers) EXPECT_EQ(labels[i], 1);

  options.normal_cluster_radius_m = 0.0;
  const std::vector<SegmentedPlane> merged = SegmentPlanes(points, options);
  ASSERT_EQ(merged.size(), 1u);
  EXPECT_EQ(merged[0].inliers.size(), 3400u);
}

TEST(LargestConnectedComponent, ChainsBySteps) {
  // 0 - 1 - 2 in steps of 0.08 m, then 0.84 m to 3 and 0.5 m to 4.
  const std::vector<Eigen::Vector3d> points = {
      {0, 0, 0}, {0.08, 0, 0}, {0.16, 0, 0}, {1, 0, 0}, {1.5, 0, 0}};
  const std::vector<int> all = {0, 1, 2, 3, 4};
  EXPECT_EQ(LargestConnectedComponent(points, all, 0.1),
            (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(LargestConnectedComponent(points, all, 0.9),
            (std::vector<int>{0, 1, 2, 3, 4}));
  // A tie goes to the component with the smallest index.
  EXPECT_EQ(LargestConnectedComponent(points, {3, 4}, 0.1),
            (std::vector<int>{3}));
}

TEST(SegmentPlanes, TooFewPointsGiveNoPlane) {
  std::mt19937_64 rng(3);
  std::vector<Eigen::Vector3d> points;
  std::vector<int> labels;
  AddPatch({0, 0, -1}, {1, 0, 0}, {0, 1, 0}, 0.5, 0.5, 300, 0.002, 0, &rng,
           &points, &labels);
  std::vector<int> unassigned;
  EXPECT_TRUE(
      SegmentPlanes(points, PlaneSegmentationOptions(), &unassigned).empty());
  EXPECT_EQ(unassigned.size(), 300u);
  EXPECT_TRUE(
      SegmentPlanes({}, PlaneSegmentationOptions(), &unassigned).empty());
  EXPECT_TRUE(unassigned.empty());
}

TEST(PlaneSegmentationOptions, CheckRejectsBadValues) {
  std::string why;
  EXPECT_TRUE(PlaneSegmentationOptions().Check(&why)) << why;
  PlaneSegmentationOptions o;
  o.inlier_distance_m = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("inlier_distance_m"), std::string::npos);
  o = PlaneSegmentationOptions();
  o.min_inliers = 2;
  EXPECT_FALSE(o.Check(&why));
  o = PlaneSegmentationOptions();
  o.normal_cluster_radius_m = -1;
  EXPECT_FALSE(o.Check(&why));
  o = PlaneSegmentationOptions();
  o.ransac_iterations = 0;
  EXPECT_FALSE(o.Check(&why));
}

}  // namespace
}  // namespace mmcal
