#include "solvers/sphere_fit.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

// Chi-square(3) 99.9 % quantile: a single centre error beyond this many
// squared sigmas means the covariance lies.
constexpr double kChi2Dof3Q999 = 16.27;
// The mean of 20 chi-square(3) draws has sigma sqrt(6 / 20) = 0.55: a band
// of 3 sigma around 3.
constexpr double kMeanNeesLow = 3.0 - 3.0 * 0.55;
constexpr double kMeanNeesHigh = 3.0 + 3.0 * 0.55;

// Ray-cast points from a sensor at the origin: first hit of a sphere and a
// plane, Gaussian range noise along each ray.
std::vector<Eigen::Vector3d> Scan(const std::vector<Sphere3d>& spheres,
                                  const std::vector<Plane3d>& planes,
                                  double az_min, double az_max, double el_min,
                                  double el_max, double step_rad,
                                  double sigma_m, uint64_t seed,
                                  double el_step_rad = 0.0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, sigma_m);
  std::vector<Eigen::Vector3d> out;
  const double el_step = el_step_rad > 0.0 ? el_step_rad : step_rad;
  for (double el = el_min; el <= el_max; el += el_step) {
    for (double az = az_min; az <= az_max; az += step_rad) {
      const Eigen::Vector3d u(std::cos(el) * std::cos(az),
                              std::cos(el) * std::sin(az), std::sin(el));
      double t = std::numeric_limits<double>::infinity();
      for (const Sphere3d& s : spheres) {
        const double b = u.dot(s.centre);
        const double disc =
            b * b - s.centre.squaredNorm() + s.radius_m * s.radius_m;
        if (disc >= 0 && b - std::sqrt(disc) > 0)
          t = std::min(t, b - std::sqrt(disc));
      }
      for (const Plane3d& p : planes) {
        const double denom = p.normal.dot(u);
        if (std::abs(denom) < 1e-9) continue;
        const double tp = -p.offset_m / denom;
        if (tp > 0) t = std::min(t, tp);
      }
      if (!std::isfinite(t)) continue;
      out.push_back((t + g(rng)) * u);
    }
  }
  return out;
}

std::vector<int> AllIndices(size_t n) {
  std::vector<int> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<int>(i);
  return v;
}

double Nees(const Eigen::Vector3d& error, const Eigen::Matrix3d& cov) {
  return error.dot(cov.inverse() * error);
}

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

struct BallScene {
  Plane3d wall;
  Sphere3d ball;
};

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

// One scan a stop of a URG-04LX (range sigma 1 % of the range, 12 mm at
// 1.22 m, comparable to the 20 mm ball) on a ball resting on a wall seen
// obliquely, on the rotating Hokuyo's beam grid (0.352 deg between beams
// along the scan, 0.176 deg servo steps; where the grid falls on the ball
// drawn per seed), kSeeds seeds: with range
// residuals (the default) every fit is usable, each component of the
// centre's mean error is within kMaxBiasStandardErrors of its standard
// error, and the mean NEES is not above its band (the covariance is
// conservative here, docs/sphere-detection-lidar.md); with distances
// (range_residuals = false) the pull towards the sensor is there, beyond
// that many standard errors along the wall.
constexpr double kMaxBiasStandardErrors = 3.0;

TEST(FitBallWithWall, UnbiasedWithOneScanAStopOnAnObliqueWall) {
  BallScene scene;
  scene.wall.normal = Eigen::Vector3d(-1, -1, 0).normalized();
  scene.wall.offset_m = 1.2;  // the wall's foot 1.2 m away, seen at 45 deg
  scene.ball.radius_m = 0.02;
  // Half a metre along the wall from the foot of the sensor's
  // perpendicular, 10 cm up: the line of sight meets the wall at 25 deg.
  const Eigen::Vector3d on_wall = -1.2 * scene.wall.normal +
                                  0.5 * Eigen::Vector3d(-1, 1, 0).normalized() +
                                  Eigen::Vector3d(0, 0, 0.1);
  scene.ball.centre = on_wall + 0.02 * scene.wall.normal;
  const double range_m = scene.ball.centre.norm();
  const double sigma_m = 0.01 * range_m;
  const Eigen::Vector3d dir = scene.ball.centre.normalized();
  const double az0 = std::atan2(dir.y(), dir.x());
  const double el0 = std::asin(dir.z());
  constexpr int kSeeds = 200;
  for (const bool range_residuals : {false, true}) {
    BallWallFitOptions options;
    options.range_residuals = range_residuals;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
    double sum_nees = 0.0, sum_vf = 0.0;
    int n = 0;
    for (int seed = 1; seed <= kSeeds; ++seed) {
      // Where the beam grid falls on the ball differs from ball to ball
      // (and capture to capture): a phase drawn per seed.
      std::mt19937_64 phase_rng(5000 + seed);
      std::uniform_real_distribution<double> phase(0.0, 1.0);
      const double az_phase = 0.00307 * phase(phase_rng);
      const double el_phase = 0.00614 * phase(phase_rng);
      const auto points =
          Scan({scene.ball}, {scene.wall}, az0 - 0.06 + az_phase, az0 + 0.06,
               el0 - 0.06 + el_phase, el0 + 0.06, 0.00307, sigma_m, 1000 + seed,
               0.00614);
      const std::vector<double> sigmas(points.size(), sigma_m);
      // Started 6 mm off, as a detector's candidate is.
      Sphere3d start = scene.ball;
      start.centre += 0.006 * Eigen::Vector3d(0, 1, -1).normalized();
      const BallWallFitResult fit =
          FitBallWithWall(points, sigmas, AllIndices(points.size()), start,
                          scene.wall, options);
      if (!fit.usable) continue;
      const Eigen::Vector3d e = fit.ball.centre - scene.ball.centre;
      sum_nees += Nees(e, fit.centre_covariance_m2);
      sum_vf += fit.variance_factor;
      sum += e;
      sum2 += e * e.transpose();
      ++n;
    }
    const Eigen::Vector3d mean = sum / n;
    const Eigen::Matrix3d cov = sum2 / n - mean * mean.transpose();
    const Eigen::Vector3d towards_sensor_in_wall =
        (-dir - (-dir).dot(scene.wall.normal) * scene.wall.normal).normalized();
    std::printf(
        "usable %d of %d; mean error (%.2f %.2f %.2f) mm, along the wall "
        "towards the sensor %.2f mm, spread (%.2f %.2f %.2f) mm, mean "
        "NEES %.2f, variance factor %.2f\n",
        n, kSeeds, 1e3 * mean.x(), 1e3 * mean.y(), 1e3 * mean.z(),
        1e3 * mean.dot(towards_sensor_in_wall), 1e3 * std::sqrt(cov(0, 0)),
        1e3 * std::sqrt(cov(1, 1)), 1e3 * std::sqrt(cov(2, 2)), sum_nees / n,
        sum_vf / n);
    const double along_se =
        std::sqrt(towards_sensor_in_wall.dot(cov * towards_sensor_in_wall) / n);
    if (range_residuals) {
      EXPECT_EQ(n, kSeeds);
      for (int k = 0; k < 3; ++k) {
        EXPECT_LE(std::abs(mean(k)),
                  kMaxBiasStandardErrors * std::sqrt(cov(k, k) / n))
            << "component " << k;
      }
      EXPECT_LT(sum_nees / n, kMeanNeesHigh);
    } else {
      EXPECT_GT(mean.dot(towards_sensor_in_wall),
                kMaxBiasStandardErrors * along_se);
    }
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
