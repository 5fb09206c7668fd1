// The 200-seed study of the ball-with-wall fit with one scan a stop
// (solvers/sphere_fit.h, docs/sphere-detection-lidar.md): a statistics
// test, built and run in the Release build (LABEL system), where its 400
// fits take seconds instead of a minute under the sanitizers; the fit's
// code runs under them in sphere_fit_test.cc.
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "solvers/sphere_fit.h"
#include "solvers/sphere_fit_test_scene.h"

namespace mmcal {
namespace {

using sphere_fit_testing::AllIndices;
using sphere_fit_testing::BallScene;
using sphere_fit_testing::Nees;
using sphere_fit_testing::Scan;

// The mean of 20 chi-square(3) draws has sigma sqrt(6 / 20) = 0.55: the
// top of a band of 3 sigma around 3 (as in sphere_fit_test.cc).
constexpr double kMeanNeesHigh = 3.0 + 3.0 * 0.55;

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

}  // namespace
}  // namespace mmcal
