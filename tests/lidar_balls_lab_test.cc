// The 8 ping-pong balls of the synthetic lab (configs/scenes/lab_static.yaml,
// radius 20 mm on two plaster walls 1.5-1.9 m from the rig) found in a
// simulated Hokuyo sweep and fitted with the ball-with-wall model
// (solvers/sphere_fit.h), against the truth.
//
// The sweep: 180 deg at 2 encoder counts, the TRUE servo_from_lidar of
// configs/rig_paper.yaml (so the cloud is as good as the axis calibration
// can make it), scans_per_stop = 4 (static mode, averaged beam by beam by
// calib/lidar/lidar_cloud.h: range sigma / 2) and 1. Truth: each scene sphere's
// centre mapped by Inverse(world_from_cloud) (what truth.yaml's BallTruth
// centre_in_cloud holds). Frame: cloud; units: metres, printed in mm.
//
// Why these tolerances. The Hokuyo's sigma is 15-19 mm a return at these
// ranges; a ball shows 12-26 returns on it after averaging. Over 8 seeds
// (DISABLED_SeedStudy below; figures in docs/sphere-detection-lidar.md) the
// 4-scan fits find 64 of 64 balls, no false ones, with a 3-D RMS error of
// 4.5 mm and a mean NEES of 2.75 (3 expected; 95 % band for 64 balls
// 2.41-3.65), no axis error beyond 3 reported sigma: the covariance is
// honest, so each ball is asserted within kMaxMahalanobis of its reported
// covariance and within kMaxErrorM4, the 3-D error a 3-sigma miss of the
// worst-determined ball (per-axis sigma up to 3.9 mm in the wall) would
// reach. One scan a stop is too little for the detector to see every ball
// (z-scores 5-9 against a threshold of 5; 54 of 64 found over 8 seeds, 4-8
// a seed): its figures are printed and only what holds for the fixed seed
// (no false ball, the found ones consistent with their covariance, at
// least kMinFoundScan1 found) is asserted.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/lidar/lidar_cloud.h"
#include "datasets/lidar_simulator.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "solvers/sphere_fit.h"

namespace mmcal {
namespace {

constexpr int kNumBalls = 8;
constexpr double kMatchRadiusM = 0.03;  // a detection belongs to a ball
// Mahalanobis distance sqrt(NEES) of a ball's centre error: chi-square(3)
// exceeds 4.03^2 with probability 0.1 %.
constexpr double kMaxMahalanobis = 4.03;
constexpr double kMaxErrorM4 = 0.012;  // 4 scans a stop, 3-D
constexpr int kMinFoundScan1 = 6;      // 1 scan a stop (seed 1: 8)
constexpr uint64_t kSeed = 1;

struct BallResult {
  bool found = false;
  Eigen::Vector3d error_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  double nees = 0.0;
  const LidarSphere* sphere = nullptr;
};

class LidarBallsLab : public ::testing::Test {
 protected:
  void Run(int scans_per_stop, uint64_t seed, std::vector<BallResult>* balls,
           int* false_balls, LidarSphereResult* result) {
    const std::string root = MMCAL_SOURCE_DIR;
    const RigConfig rig = LoadRig(root + "/configs/rig_paper.yaml");
    const SceneConfig scene =
        LoadSceneConfig(root + "/configs/scenes/lab_static.yaml");
    ASSERT_EQ(static_cast<int>(scene.scene.spheres.size()), kNumBalls);
    LidarSimOptions sim;
    sim.lidar = rig.lidar;
    sim.servo = rig.servo;
    sim.sweep_start_rad = -M_PI / 2;
    sim.sweep_end_rad = M_PI / 2;
    sim.step_counts = 2;
    sim.scans_per_stop = scans_per_stop;
    sim.seed = seed;
    sim.num_threads = 2;
    const Sweep sweep = SimulateSweep(scene.scene, scene.world_from_cloud,
                                      rig.servo_from_lidar, sim);
    CloudOptions cloud_options;
    cloud_options.servo_from_lidar = rig.servo_from_lidar;
    cloud_options.noise = sim.noise;
    const LidarCloud cloud = BuildLidarCloud(sweep, cloud_options);
    const std::vector<Eigen::Vector3d> points = cloud.Positions();
    const std::vector<double> sigmas = cloud.RangeSigmas();
    const LidarSphereFinderOptions options =
        LidarSphereFinderOptions::BallsOnWalls(0.02);
    *result = FindLidarSpheres(points, sigmas, options);
    std::printf(
        "scans_per_stop %d: %zu points, %zu planes, %d candidates, %zu "
        "balls; detection %.1f s, total %.1f s\n",
        scans_per_stop, points.size(), result->planes.size(),
        result->num_candidates, result->spheres.size(),
        result->time_detection_s, result->time_total_s);
    const Rigid3d cloud_from_world = Inverse(scene.world_from_cloud);
    balls->assign(kNumBalls, BallResult());
    *false_balls = 0;
    for (const LidarSphere& s : result->spheres) {
      int best = -1;
      double best_d = kMatchRadiusM;
      for (int j = 0; j < kNumBalls; ++j) {
        const double d =
            (s.sphere.centre -
             cloud_from_world * scene.scene.spheres[j].centre_in_world)
                .norm();
        if (d < best_d) {
          best = j;
          best_d = d;
        }
      }
      if (best < 0 || (*balls)[best].found) {
        ++*false_balls;
        std::printf("  false ball at (%.3f %.3f %.3f), delta chi2 %.0f\n",
                    s.sphere.centre.x(), s.sphere.centre.y(),
                    s.sphere.centre.z(), s.score);
        continue;
      }
      BallResult& b = (*balls)[best];
      b.found = true;
      b.sphere = &s;
      b.error_m = s.sphere.centre -
                  cloud_from_world * scene.scene.spheres[best].centre_in_world;
      b.covariance = s.centre_covariance_m2;
      b.nees = b.error_m.dot(b.covariance.inverse() * b.error_m);
    }
    double sum_e2 = 0.0, sum_nees = 0.0;
    int found = 0;
    for (int j = 0; j < kNumBalls; ++j) {
      const BallResult& b = (*balls)[j];
      if (!b.found) {
        std::printf("  ball %d: not found\n", j);
        continue;
      }
      // The error along the wall normal and in the wall (horizontal,
      // vertical), and the reported sigma along each.
      const Eigen::Vector3d n = b.sphere->wall_plane.normal;
      const Eigen::Vector3d h = n.cross(Eigen::Vector3d::UnitZ()).normalized();
      const Eigen::Vector3d v = n.cross(h);
      auto sigma_along = [&](const Eigen::Vector3d& d) {
        return std::sqrt(d.dot(b.covariance * d));
      };
      std::printf(
          "  ball %d: error %5.1f mm (normal %5.1f, horizontal %5.1f, "
          "vertical %5.1f), 1-sigma (%.1f, %.1f, %.1f) mm, Mahalanobis %.2f, "
          "%zu points, delta chi2 %.0f, variance factor %.2f\n",
          j, 1e3 * b.error_m.norm(), 1e3 * b.error_m.dot(n),
          1e3 * b.error_m.dot(h), 1e3 * b.error_m.dot(v), 1e3 * sigma_along(n),
          1e3 * sigma_along(h), 1e3 * sigma_along(v), std::sqrt(b.nees),
          b.sphere->points.size(), b.sphere->score, b.sphere->variance_factor);
      sum_e2 += b.error_m.squaredNorm();
      sum_nees += b.nees;
      ++found;
    }
    if (found > 0)
      std::printf(
          "  %d of %d found, %d false; 3-D RMS error %.1f mm, mean NEES "
          "%.2f (3 expected)\n",
          found, kNumBalls, *false_balls, 1e3 * std::sqrt(sum_e2 / found),
          sum_nees / found);
  }
};

TEST_F(LidarBallsLab, FourScansAStopFindsEveryBall) {
  std::vector<BallResult> balls;
  int false_balls = 0;
  LidarSphereResult result;
  Run(4, kSeed, &balls, &false_balls, &result);
  EXPECT_EQ(false_balls, 0);
  for (int j = 0; j < kNumBalls; ++j) {
    ASSERT_TRUE(balls[j].found) << "ball " << j;
    EXPECT_LT(balls[j].error_m.norm(), kMaxErrorM4) << "ball " << j;
    EXPECT_LT(std::sqrt(balls[j].nees), kMaxMahalanobis) << "ball " << j;
    // Every ball rests on one of the two corner walls.
    EXPECT_GE(balls[j].sphere->wall, 0);
    EXPECT_NEAR(balls[j].sphere->contact_distance_m, 0.02, 0.003);
  }
}

TEST_F(LidarBallsLab, OneScanAStop) {
  std::vector<BallResult> balls;
  int false_balls = 0;
  LidarSphereResult result;
  Run(1, kSeed, &balls, &false_balls, &result);
  EXPECT_EQ(false_balls, 0);
  int found = 0;
  for (int j = 0; j < kNumBalls; ++j) {
    if (!balls[j].found) continue;
    ++found;
    EXPECT_LT(std::sqrt(balls[j].nees), kMaxMahalanobis) << "ball " << j;
  }
  EXPECT_GE(found, kMinFoundScan1);
}

// Scratch study over seeds (not run by default: ~15 s a seed). Run with
//   lidar_balls_lab_test --gtest_also_run_disabled_tests
//     --gtest_filter='*SeedStudy*'
// MMCAL_STUDY_SEEDS (default 8) and MMCAL_STUDY_SCANS (default 4) set it up.
TEST_F(LidarBallsLab, DISABLED_SeedStudy) {
  const char* seeds_env = std::getenv("MMCAL_STUDY_SEEDS");
  const char* scans_env = std::getenv("MMCAL_STUDY_SCANS");
  const int num_seeds = seeds_env ? std::atoi(seeds_env) : 8;
  const int scans = scans_env ? std::atoi(scans_env) : 4;
  double sum_nees = 0.0, sum_e2 = 0.0;
  double sum_ratio2[3] = {0.0, 0.0, 0.0};
  int found = 0, missed = 0, false_total = 0, over3 = 0, axes_over3 = 0;
  for (int seed = 1; seed <= num_seeds; ++seed) {
    std::vector<BallResult> balls;
    int false_balls = 0;
    LidarSphereResult result;
    Run(scans, static_cast<uint64_t>(seed), &balls, &false_balls, &result);
    false_total += false_balls;
    for (const BallResult& b : balls) {
      if (!b.found) {
        ++missed;
        continue;
      }
      ++found;
      sum_nees += b.nees;
      sum_e2 += b.error_m.squaredNorm();
      if (std::sqrt(b.nees) > 3.0) ++over3;
      const Eigen::Vector3d n = b.sphere->wall_plane.normal;
      const Eigen::Vector3d h = n.cross(Eigen::Vector3d::UnitZ()).normalized();
      const Eigen::Vector3d v = n.cross(h);
      const Eigen::Vector3d axes[3] = {n, h, v};
      for (int a = 0; a < 3; ++a) {
        const double ratio = b.error_m.dot(axes[a]) /
                             std::sqrt(axes[a].dot(b.covariance * axes[a]));
        sum_ratio2[a] += ratio * ratio;
        if (std::abs(ratio) > 3.0) ++axes_over3;
      }
    }
  }
  std::printf(
      "study: %d seeds, %d scans a stop: %d found, %d missed, %d false; 3-D "
      "RMS error %.1f mm, mean NEES %.2f (3 expected), %d balls with "
      "Mahalanobis > 3, %d axis errors > 3 sigma; RMS error/sigma (normal, "
      "horizontal, vertical) %.2f %.2f %.2f\n",
      num_seeds, scans, found, missed, false_total,
      1e3 * std::sqrt(sum_e2 / std::max(found, 1)),
      sum_nees / std::max(found, 1), over3, axes_over3,
      std::sqrt(sum_ratio2[0] / std::max(found, 1)),
      std::sqrt(sum_ratio2[1] / std::max(found, 1)),
      std::sqrt(sum_ratio2[2] / std::max(found, 1)));
}

}  // namespace
}  // namespace mmcal
