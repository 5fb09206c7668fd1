#include "solvers/sphere_fit.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "solvers/sphere_fit_test_scene.h"

namespace mmcal {
namespace {

// Chi-square(3) 99.9 % quantile: a single centre error beyond this many
// squared sigmas means the covariance lies.
constexpr double kChi2Dof3Q999 = 16.27;
// The mean of 20 chi-square(3) draws has sigma sqrt(6 / 20) = 0.55: a band
// of 3 sigma around 3.
constexpr double kMeanNeesLow = 3.0 - 3.0 * 0.55;
constexpr double kMeanNeesHigh = 3.0 + 3.0 * 0.55;

using sphere_fit_testing::AllIndices;
using sphere_fit_testing::BallScene;
using sphere_fit_testing::Nees;
using sphere_fit_testing::Scan;

// A 0.3 m ball 2.5 m away, range noise 10 mm: the centre over 20 seeds is
// unbiased and its covariance honest (mean NEES near 3).
TEST(FitSphereToPoints, CentreAndCovarianceOverSeeds) {
  const Sphere3d truth{Eigen::Vector3d(2.5, 0.2, -0.1), 0.3};
  double sum_nees = 0.0;
  constexpr int kSeeds = 20;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto points =
        Scan({truth}, {}, -0.1, 0.25, -0.17, 0.1, 0.008, 0.01, seed);
    const std::vector<double> sigmas(points.size(), 0.01);
    Sphere3d start = truth;
    start.centre += Eigen::Vector3d(0.02, -0.01, 0.015);
    SphereFitOptions options;
    const SphereFitResult fit = FitSphereToPoints(
        points, sigmas, AllIndices(points.size()), start, options);
    ASSERT_TRUE(fit.usable) << fit.message;
    EXPECT_EQ(fit.sphere.radius_m, 0.3);
    const double nees =
        Nees(fit.sphere.centre - truth.centre, fit.centre_covariance_m2);
    EXPECT_LT(nees, kChi2Dof3Q999) << "seed " << seed;
    sum_nees += nees;
    EXPECT_NEAR(fit.variance_factor, 1.0, 0.3);
  }
  EXPECT_GT(sum_nees / kSeeds, kMeanNeesLow);
  EXPECT_LT(sum_nees / kSeeds, kMeanNeesHigh);
}

TEST(FitSphereToPoints, FreeRadiusAndOutliers) {
  const Sphere3d truth{Eigen::Vector3d(2.0, -0.3, 0.1), 0.25};
  auto points = Scan({truth}, {}, -0.3, 0.0, -0.07, 0.2, 0.006, 0.005, 3);
  const size_t clean = points.size();
  // Gross outliers the robust first solve and the rejection must drop.
  for (int k = 0; k < 20; ++k)
    points.push_back(truth.centre + Eigen::Vector3d(-0.4, 0.01 * k, 0.0));
  const std::vector<double> sigmas(points.size(), 0.005);
  SphereFitOptions options;
  options.estimate_radius = true;
  const SphereFitResult fit =
      FitSphereToPoints(points, sigmas, AllIndices(points.size()),
                        Sphere3d{truth.centre, 0.3}, options);
  ASSERT_TRUE(fit.usable) << fit.message;
  EXPECT_EQ(fit.outliers.size(), 20u);
  EXPECT_EQ(fit.inliers.size(), clean);
  EXPECT_GT(fit.radius_sigma_m, 0.0);
  EXPECT_LT(std::abs(fit.sphere.radius_m - 0.25), 4 * fit.radius_sigma_m);
  EXPECT_LT(Nees(fit.sphere.centre - truth.centre, fit.centre_covariance_m2),
            kChi2Dof3Q999);
  EXPECT_EQ(fit.covariance.names.size(), 4u);
  EXPECT_EQ(fit.covariance.names[3], "radius");
}

TEST(FitSphereToPoints, TooFewPointsIsReported) {
  const std::vector<Eigen::Vector3d> points = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const SphereFitResult fit = FitSphereToPoints(
      points, {0.01, 0.01, 0.01}, {0, 1, 2},
      Sphere3d{Eigen::Vector3d::Zero(), 1.0}, SphereFitOptions());
  EXPECT_FALSE(fit.usable);
  EXPECT_NE(fit.message.find("too few"), std::string::npos);
}

BallScene WallAndBall() {
  BallScene s;
  s.wall.normal = Eigen::Vector3d(-1, -0.3, 0).normalized();
  s.wall.offset_m = 1.6;  // 1.6 m from the sensor, seen at 17 deg
  s.ball.radius_m = 0.02;
  // The foot of the sensor's perpendicular on the wall, 5 cm up; the
  // ball touches the wall there.
  const Eigen::Vector3d foot =
      -1.6 * s.wall.normal + Eigen::Vector3d(0, 0, 0.05);
  s.ball.centre = foot + 0.02 * s.wall.normal;
  return s;
}

// A ping-pong ball on a wall with 8 mm range noise (4 averaged Hokuyo
// returns): the joint fit recovers the centre within its covariance, and a
// bare wall gives no ball.
TEST(FitBallWithWall, RecoversTheCentreWithHonestSigma) {
  const BallScene scene = WallAndBall();
  const Eigen::Vector3d dir = -scene.wall.normal;
  const double az0 = std::atan2(dir.y(), dir.x());
  double sum_nees = 0.0;
  constexpr int kSeeds = 20;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const auto points = Scan({scene.ball}, {scene.wall}, az0 - 0.06, az0 + 0.06,
                             0.0, 0.065, 0.003, 0.008, seed);
    const std::vector<double> sigmas(points.size(), 0.008);
    Sphere3d start = scene.ball;
    start.centre += 0.006 * Eigen::Vector3d(0, 1, -1).normalized();
    const BallWallFitResult fit =
        FitBallWithWall(points, sigmas, AllIndices(points.size()), start,
                        scene.wall, BallWallFitOptions());
    ASSERT_TRUE(fit.usable) << "seed " << seed << ": " << fit.message;
    EXPECT_GT(fit.delta_chi2, 100.0);
    EXPECT_NEAR(fit.contact_distance_m, 0.02, 0.002);
    const double nees =
        Nees(fit.ball.centre - scene.ball.centre, fit.centre_covariance_m2);
    EXPECT_LT(nees, kChi2Dof3Q999) << "seed " << seed;
    sum_nees += nees;
  }
  EXPECT_LT(sum_nees / kSeeds, kMeanNeesHigh);
}

// The fit alone is no detector: on a bare wall it can still seat a ball on
// the noise (delta chi2 ~ 30 here, as the ball may move 1.5 radii to where
// the noise bulges); the wall-bump detector's z >= 5 comes first. The
// evidence stays far below a real ball's (> 100 above).
constexpr double kMaxBareWallDeltaChi2 = 60.0;

TEST(FitBallWithWall, BareWallGivesLittleEvidence) {
  const BallScene scene = WallAndBall();
  const Eigen::Vector3d dir = -scene.wall.normal;
  const double az0 = std::atan2(dir.y(), dir.x());
  for (int seed = 1; seed <= 5; ++seed) {
    const auto points = Scan({}, {scene.wall}, az0 - 0.06, az0 + 0.06, 0.0,
                             0.065, 0.003, 0.008, 100 + seed);
    const std::vector<double> sigmas(points.size(), 0.008);
    const BallWallFitResult fit =
        FitBallWithWall(points, sigmas, AllIndices(points.size()), scene.ball,
                        scene.wall, BallWallFitOptions());
    EXPECT_LT(fit.delta_chi2, kMaxBareWallDeltaChi2) << "seed " << seed;
  }
}

TEST(SphereFit, OptionsCheck) {
  std::string why;
  EXPECT_TRUE(SphereFitOptions().Check(&why)) << why;
  EXPECT_TRUE(BallWallFitOptions().Check(&why)) << why;
  EXPECT_TRUE(LidarSphereFinderOptions::BallsOnWalls().Check(&why)) << why;
  SphereFitOptions o;
  o.loss = "tukey";
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("loss"), std::string::npos);
  BallWallFitOptions b;
  b.contact_sigma_m = 0;
  EXPECT_FALSE(b.Check(&why));
}

}  // namespace
}  // namespace mmcal
