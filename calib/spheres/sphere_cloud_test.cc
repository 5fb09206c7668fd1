#include "calib/spheres/sphere_cloud.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

constexpr double kExactM = 1e-9;  // closed forms on exact points
// Noisy fits: n points of noise s give a centre to ~s / sqrt(n) a
// coordinate; the tolerances are several times that.
constexpr double kNoisyCentreM = 0.01;
constexpr double kNoisyRadiusM = 0.01;

std::vector<Eigen::Vector3d> PointsOnSphere(const Sphere3d& s, int n,
                                            double noise_m, uint64_t seed,
                                            double max_polar_rad = M_PI) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> out;
  while (static_cast<int>(out.size()) < n) {
    Eigen::Vector3d d(g(rng), g(rng), g(rng));
    d.normalize();
    // A cap around -x (the side a sensor at the origin sees for spheres at
    // +x).
    if (std::acos(-d.x()) > max_polar_rad) continue;
    out.push_back(s.centre + (s.radius_m + noise_m * g(rng)) * d);
  }
  return out;
}

std::vector<int> AllIndices(size_t n) {
  std::vector<int> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<int>(i);
  return v;
}

TEST(SphereCloud, SphereThroughFourPoints) {
  const Sphere3d truth{Eigen::Vector3d(2, 3, 4), 1.5};
  const auto p = [&](double x, double y, double z) {
    return Eigen::Vector3d(truth.centre + 1.5 * Eigen::Vector3d(x, y, z));
  };
  const std::optional<Sphere3d> s =
      SphereThrough4Points(p(1, 0, 0), p(0, 1, 0), p(0, 0, 1), p(-1, 0, 0));
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR((s->centre - truth.centre).norm(), 0, kExactM);
  EXPECT_NEAR(s->radius_m, 1.5, kExactM);
  // Coplanar points define no sphere.
  EXPECT_FALSE(
      SphereThrough4Points(p(1, 0, 0), p(0, 1, 0), p(-1, 0, 0), p(0, -1, 0))
          .has_value());
}

TEST(SphereCloud, SphereCentresThroughThreePoints) {
  // Three points of the circle x^2 + y^2 = 0.3^2 at z = 0, radius 0.5: the
  // centres are at z = +-0.4.
  const Eigen::Vector3d a(0.3, 0, 0), b(0, 0.3, 0), c(-0.3, 0, 0);
  Eigen::Vector3d centres[2];
  ASSERT_EQ(SphereCentresThrough3Points(a, b, c, 0.5, centres), 2);
  EXPECT_NEAR(std::abs(centres[0].z()), 0.4, kExactM);
  EXPECT_NEAR(centres[0].z(), -centres[1].z(), kExactM);
  EXPECT_NEAR(centres[0].head<2>().norm(), 0, kExactM);
  // The circle is wider than the sphere: none.
  EXPECT_EQ(SphereCentresThrough3Points(a, b, c, 0.2, centres), 0);
  // Collinear: none.
  EXPECT_EQ(
      SphereCentresThrough3Points(a, Eigen::Vector3d(0, 0, 0), c, 0.5, centres),
      0);
}

TEST(SphereCloud, AlgebraicAndGeometricFits) {
  const Sphere3d truth{Eigen::Vector3d(1.7, -0.2, 0.3), 0.3};
  const auto exact = PointsOnSphere(truth, 50, 0.0, 1, M_PI / 2);
  const auto algebraic = FitSphereAlgebraic(exact, AllIndices(exact.size()));
  ASSERT_TRUE(algebraic.has_value());
  EXPECT_NEAR((algebraic->centre - truth.centre).norm(), 0, kExactM);
  // A noisy hemisphere: the geometric refinement from a rough start.
  const auto noisy = PointsOnSphere(truth, 800, 0.01, 2, M_PI / 2);
  Sphere3d start = truth;
  start.centre += Eigen::Vector3d(0.05, -0.03, 0.02);
  start.radius_m = 0.35;
  const GeometricSphereFit fit = RefineSphereGeometric(
      noisy, AllIndices(noisy.size()), start, /*fix_radius=*/false);
  ASSERT_TRUE(fit.ok);
  EXPECT_LT((fit.sphere.centre - truth.centre).norm(), kNoisyCentreM);
  EXPECT_NEAR(fit.sphere.radius_m, truth.radius_m, kNoisyRadiusM);
  EXPECT_NEAR(fit.rms_m, 0.01, 0.002);  // the noise
  const GeometricSphereFit fixed =
      RefineSphereGeometric(noisy, AllIndices(noisy.size()),
                            Sphere3d{start.centre, 0.3}, /*fix_radius=*/true);
  ASSERT_TRUE(fixed.ok);
  EXPECT_EQ(fixed.sphere.radius_m, 0.3);
  EXPECT_LT((fixed.sphere.centre - truth.centre).norm(), kNoisyCentreM);
  // Too few points for the unknowns.
  EXPECT_FALSE(RefineSphereGeometric(noisy, {0, 1, 2}, start, false).ok);
}

// A sphere cap among uniform clutter: RANSAC with the radius free and known.
TEST(SphereCloud, RansacFindsASphereInClutter) {
  const Sphere3d truth{Eigen::Vector3d(2.0, 0.5, -0.1), 0.3};
  std::vector<Eigen::Vector3d> points =
      PointsOnSphere(truth, 400, 0.005, 3, M_PI / 2);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int i = 0; i < 400; ++i)
    points.push_back(truth.centre + Eigen::Vector3d(u(rng), u(rng), u(rng)));
  SphereRansacOptions options;
  options.inlier_distance_m = 0.015;
  options.min_radius_m = 0.1;
  options.max_radius_m = 0.6;
  const SphereRansacResult free_radius =
      RansacSphere(points, AllIndices(points.size()), options);
  ASSERT_TRUE(free_radius.ok) << free_radius.message;
  EXPECT_LT((free_radius.sphere.centre - truth.centre).norm(), kNoisyCentreM);
  EXPECT_NEAR(free_radius.sphere.radius_m, 0.3, kNoisyRadiusM);
  EXPECT_GE(free_radius.inliers.size(), 390u);
  EXPECT_LT(free_radius.inliers.size(), 480u);  // few clutter points in band
  options.radius_m = 0.3;
  const SphereRansacResult known =
      RansacSphere(points, AllIndices(points.size()), options);
  ASSERT_TRUE(known.ok) << known.message;
  EXPECT_LT((known.sphere.centre - truth.centre).norm(), kNoisyCentreM);
  EXPECT_EQ(known.sphere.radius_m, 0.3);
  // Deterministic for a seed.
  const SphereRansacResult again =
      RansacSphere(points, AllIndices(points.size()), options);
  EXPECT_EQ(again.inliers, known.inliers);
  // Clutter alone has no sphere of enough support.
  std::vector<Eigen::Vector3d> clutter(points.begin() + 400, points.end());
  options.min_inliers = 100;
  EXPECT_FALSE(RansacSphere(clutter, AllIndices(clutter.size()), options).ok);
}

TEST(SphereCloud, EuclideanClustersSplitsBlobs) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 30; ++i) points.emplace_back(0.01 * i, 0, 0);
  for (int i = 0; i < 20; ++i) points.emplace_back(1.0 + 0.01 * i, 0, 0);
  for (int i = 0; i < 3; ++i) points.emplace_back(5.0, 0.01 * i, 0);
  EuclideanClusterOptions options;
  options.tolerance_m = 0.015;
  options.min_points = 5;
  const auto clusters =
      EuclideanClusters(points, AllIndices(points.size()), options);
  ASSERT_EQ(clusters.size(), 2u);
  EXPECT_EQ(clusters[0].size(), 30u);  // largest first
  EXPECT_EQ(clusters[1].size(), 20u);
  EXPECT_EQ(clusters[1].front(), 30);
  // A range-proportional tolerance joins the far pair at 1 m spacing.
  options.tolerance_m = 0.005;
  options.tolerance_per_m = 0.011;  // 11 mm at 1 m
  const auto scaled =
      EuclideanClusters(points, AllIndices(points.size()), options);
  ASSERT_EQ(scaled.size(), 1u);  // only the far cluster reaches 1 cm
  EXPECT_EQ(scaled[0].size(), 20u);
}

// A ray-cast scene: sensor at the origin, rays on an angular grid, the first
// hit of the spheres and planes, Gaussian noise along the ray.
struct Scene {
  std::vector<Sphere3d> spheres;
  std::vector<Plane3d> planes;  // infinite
};

std::vector<Eigen::Vector3d> Scan(const Scene& scene, double az_min,
                                  double az_max, double el_min, double el_max,
                                  double step_rad, double sigma_m,
                                  uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, sigma_m);
  std::vector<Eigen::Vector3d> out;
  for (double el = el_min; el <= el_max; el += step_rad) {
    for (double az = az_min; az <= az_max; az += step_rad) {
      const Eigen::Vector3d u(std::cos(el) * std::cos(az),
                              std::cos(el) * std::sin(az), std::sin(el));
      double t = std::numeric_limits<double>::infinity();
      for (const Sphere3d& s : scene.spheres) {
        const double b = u.dot(s.centre);
        const double disc =
            b * b - s.centre.squaredNorm() + s.radius_m * s.radius_m;
        if (disc >= 0 && b - std::sqrt(disc) > 0)
          t = std::min(t, b - std::sqrt(disc));
      }
      for (const Plane3d& p : scene.planes) {
        const double denom = p.normal.dot(u);
        if (std::abs(denom) < 1e-9) continue;
        const double tp = -p.offset_m / denom;
        if (tp > 0) t = std::min(t, tp);
      }
      if (!std::isfinite(t) || t > 10) continue;
      out.push_back((t + g(rng)) * u);
    }
  }
  return out;
}

// A gym ball on a floor 1 m below the sensor, 2.5 m ahead.
TEST(SphereCloud, DetectsAFreeStandingSphereOnAFloor) {
  Scene scene;
  const Sphere3d ball{Eigen::Vector3d(2.5, 0.2, -0.7), 0.3};
  scene.spheres = {ball};
  Plane3d floor;
  floor.normal = Eigen::Vector3d(0, 0, 1);
  floor.offset_m = 1.0;  // z = -1
  scene.planes = {floor};
  const auto points = Scan(scene, -0.6, 0.6, -0.6, -0.05, 0.006, 0.01, 5);
  RangeNoiseModel noise;
  noise.near_sigma_m = 0.01;
  noise.near_limit_m = 100;
  const LidarSphereDetectionOptions options =
      LidarSphereDetectionOptions::FreeSpheres(0.15, 0.5, noise);
  const LidarSphereDetection d =
      DetectLidarSphereCandidates(points, {}, options);
  ASSERT_GE(d.planes.size(), 1u);
  EXPECT_NEAR(d.planes[0].plane.normal.z(), 1.0, 1e-3);
  ASSERT_EQ(d.candidates.size(), 1u) << d.rejections.size();
  const LidarSphereCandidate& c = d.candidates[0];
  EXPECT_EQ(c.source, LidarSphereSource::kOffPlaneCluster);
  EXPECT_LT((c.sphere.centre - ball.centre).norm(), kNoisyCentreM);
  EXPECT_NEAR(c.sphere.radius_m, ball.radius_m, kNoisyRadiusM);
}

// Two 20 mm balls resting on a wall 1.6 m away, range noise 10 mm: both are
// found as wall bumps, nothing else.
TEST(SphereCloud, DetectsBallsOnAWallAsBumps) {
  Scene scene;
  Plane3d wall;
  wall.normal = Eigen::Vector3d(-1, 0, 0);
  wall.offset_m = 1.6;  // x = 1.6, facing the sensor
  scene.planes = {wall};
  const Sphere3d ball_a{Eigen::Vector3d(1.58, 0.05, 0.02), 0.02};
  const Sphere3d ball_b{Eigen::Vector3d(1.58, -0.12, -0.06), 0.02};
  scene.spheres = {ball_a, ball_b};
  const auto points = Scan(scene, -0.12, 0.1, -0.08, 0.06, 0.0025, 0.01, 6);
  LidarSphereDetectionOptions options =
      LidarSphereDetectionOptions::BallsOnWalls(0.02);
  options.noise.near_sigma_m = 0.01;
  options.noise.far_relative_sigma = 0.01 / 1.6;  // 10 mm at the wall
  options.plane_sample_step = 1;
  options.planes.min_inliers = 500;
  const LidarSphereDetection d =
      DetectLidarSphereCandidates(points, {}, options);
  ASSERT_EQ(d.planes.size(), 1u);
  ASSERT_EQ(d.candidates.size(), 2u);
  for (const Sphere3d& ball : {ball_a, ball_b}) {
    double best = 1e9;
    for (const auto& c : d.candidates) {
      EXPECT_EQ(c.source, LidarSphereSource::kWallBump);
      EXPECT_EQ(c.wall, 0);
      EXPECT_GE(c.neighbourhood.size(), c.support.size());
      best = std::min(best, (c.sphere.centre - ball.centre).norm());
    }
    EXPECT_LT(best, kNoisyCentreM);
  }
}

TEST(SphereCloud, OptionsCheck) {
  std::string why;
  EXPECT_TRUE(LidarSphereDetectionOptions::BallsOnWalls().Check(&why)) << why;
  EXPECT_TRUE(
      LidarSphereDetectionOptions::FreeSpheres(0.1, 0.5, RangeNoiseModel())
          .Check(&why))
      << why;
  LidarSphereDetectionOptions o = LidarSphereDetectionOptions::BallsOnWalls();
  o.radius_m = 0;  // bumps need a known radius
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("detect_wall_bumps"), std::string::npos);
  SphereRansacOptions r;
  r.min_inliers = 2;
  EXPECT_FALSE(r.Check(&why));
}

}  // namespace
}  // namespace mmcal
