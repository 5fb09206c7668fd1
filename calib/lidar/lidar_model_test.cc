// Tests of the rotating-lidar model: eq. 2 by hand-computed values, the
// servo offset, the noise model and the encoder.
#include "calib/lidar/lidar_model.h"

#include <cmath>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(LidarModel, IdentityOffsetIsPaperEquation2) {
  const Rigid3d identity;
  // r = 2, alpha = 30 deg, beta = 45 deg:
  //   X = 2 cos30 cos45 = 1.2247448714, Y = 2 sin30 = 1,
  //   Z = 2 cos30 sin45 = 1.2247448714.
  Eigen::Vector3d p = PointInCloud(2.0, 30 * kDeg, 45 * kDeg, identity);
  EXPECT_NEAR(p.x(), 1.2247448714, 1e-9);
  EXPECT_NEAR(p.y(), 1.0, 1e-12);
  EXPECT_NEAR(p.z(), 1.2247448714, 1e-9);
  // r = 1.5, alpha = -60 deg, beta = -20 deg: cos(-60) = 0.5,
  //   X = 0.75 cos20 = 0.7047694656, Y = 1.5 sin(-60) = -1.2990381057,
  //   Z = 0.75 sin(-20) = -0.2565151075.
  p = PointInCloud(1.5, -60 * kDeg, -20 * kDeg, identity);
  EXPECT_NEAR(p.x(), 0.7047694656, 1e-9);
  EXPECT_NEAR(p.y(), -1.2990381057, 1e-9);
  EXPECT_NEAR(p.z(), -0.2565151075, 1e-9);
  // beta = 90 deg turns the beam along x (alpha = 0) onto +z.
  p = PointInCloud(3.0, 0.0, 90 * kDeg, identity);
  EXPECT_NEAR((p - Eigen::Vector3d(0, 0, 3)).norm(), 0, 1e-12);
  // The axis is y: a beam along y (alpha = 90 deg) does not move with beta.
  p = PointInCloud(1.0, 90 * kDeg, 33 * kDeg, identity);
  EXPECT_NEAR((p - Eigen::Vector3d(0, 1, 0)).norm(), 0, 1e-12);
}

TEST(LidarModel, OffsetFromTheAxis) {
  // Scanner 12 mm along x and 5 mm along y from the axis, no tilt. At
  // beta = 90 deg a beam along x of range 1 m: servo point (1.012, 0.005, 0)
  // turns to (0, 0.005, 1.012).
  const Rigid3d servo_from_lidar(Eigen::Quaterniond::Identity(),
                                 Eigen::Vector3d(0.012, 0.005, 0.0));
  const Eigen::Vector3d p = PointInCloud(1.0, 0.0, 90 * kDeg, servo_from_lidar);
  EXPECT_NEAR((p - Eigen::Vector3d(0, 0.005, 1.012)).norm(), 0, 1e-12);
  // PointInCloud agrees with the pose CloudFromLidar for a tilted scanner.
  const Rigid3d tilted =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(1 * kDeg, -1 * kDeg, 0.5 * kDeg),
                             Eigen::Vector3d(0.012, -0.004, 0.010));
  const double r = 2.3, alpha = 0.7, beta = -0.4;
  const Eigen::Vector3d q = PointInCloud(r, alpha, beta, tilted);
  const Eigen::Vector3d q2 =
      CloudFromLidar(beta, tilted) * (r * BeamDirectionInLidar(alpha));
  EXPECT_NEAR((q - q2).norm(), 0, 1e-12);
  // The servo rotation is AngleAxis(-beta, y).
  EXPECT_NEAR(
      (ServoRotation(0.3).toRotationMatrix() -
       Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitY()).toRotationMatrix())
          .norm(),
      0, 1e-15);
}

TEST(LidarModel, RangeNoise) {
  const RangeNoiseModel noise;
  EXPECT_DOUBLE_EQ(noise.Sigma(0.3), 0.010);
  EXPECT_DOUBLE_EQ(noise.Sigma(0.999), 0.010);
  EXPECT_DOUBLE_EQ(noise.Sigma(1.0), 0.010);  // continuous at 1 m
  EXPECT_DOUBLE_EQ(noise.Sigma(2.0), 0.020);
  EXPECT_DOUBLE_EQ(noise.Sigma(4.0), 0.040);
  std::string why;
  EXPECT_TRUE(noise.Check(&why)) << why;
  RangeNoiseModel bad;
  bad.near_sigma_m = -1;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("near_sigma_m"), std::string::npos);
}

TEST(LidarModel, Encoder) {
  const ServoSpec servo;
  EXPECT_DOUBLE_EQ(servo.CountsToRad(1024), M_PI / 2);
  EXPECT_DOUBLE_EQ(servo.CountsToRad(-2048), -M_PI);
  EXPECT_NEAR(servo.CountsToRad(1), 0.087890625 * kDeg, 1e-15);
  EXPECT_EQ(servo.RadToCounts(M_PI / 2), 1024);
  EXPECT_EQ(servo.RadToCounts(-M_PI / 2), -1024);
  EXPECT_EQ(servo.RadToCounts(servo.CountsToRad(1) * 0.4), 0);
  EXPECT_EQ(servo.RadToCounts(servo.CountsToRad(1) * 0.6), 1);
  EXPECT_EQ(servo.RadToCounts(-servo.CountsToRad(1) * 0.6), -1);
  for (int c = -3000; c <= 3000; c += 7)
    EXPECT_EQ(servo.RadToCounts(servo.CountsToRad(c)), c);
  std::string why;
  EXPECT_TRUE(servo.Check(&why)) << why;
  ServoSpec bad;
  bad.counts_per_turn = 0;
  EXPECT_FALSE(bad.Check(&why));
}

TEST(LidarModel, HokuyoSpec) {
  const LidarSpec spec;
  std::string why;
  EXPECT_TRUE(spec.Check(&why)) << why;
  EXPECT_NEAR(spec.angle_increment_rad / kDeg, 0.3515625, 1e-8);
  // 683 beams: -120 deg to +119.77 deg.
  EXPECT_NEAR(spec.BeamAngle(0) / kDeg, -120.0, 1e-6);
  EXPECT_NEAR(spec.BeamAngle(682) / kDeg, -120.0 + 682 * 0.3515625, 1e-6);
  // The mirror turns 2 pi in 100 ms: 97.66 us a beam.
  EXPECT_NEAR(spec.BeamTime(), 0.1 / 1024, 1e-12);
  // Error codes stay below range_min.
  EXPECT_LT(ErrorCodeRange(kErrorTooNearMm), spec.range_min_m);
  EXPECT_FLOAT_EQ(ErrorCodeRange(kErrorLowIntensityMm), 0.001f);
  LidarSpec bad = spec;
  bad.range_min_m = 0.010;  // would make error code 19 mm a distance
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("range_min_m"), std::string::npos);
  bad = spec;
  bad.num_beams = 0;
  EXPECT_FALSE(bad.Check(&why));
  bad = spec;
  bad.angle_increment_rad = 0;
  EXPECT_FALSE(bad.Check(&why));
  bad = spec;
  bad.range_max_m = 0.01;
  EXPECT_FALSE(bad.Check(&why));
}

}  // namespace
}  // namespace mmcal
