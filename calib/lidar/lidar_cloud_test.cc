// Tests of the sweep-to-cloud step: the returns dropped by reason, static
// averaging with outlier rejection (hand-computed), paper and axis-offset
// geometry against PointInCloud, the servo angle of a continuous sweep, and
// the input checks.
#include "calib/lidar/lidar_cloud.h"

#include <cmath>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

using ::testing::HasSubstr;

constexpr double kDeg = M_PI / 180.0;
constexpr double kExactTolerance = 1e-9;
// Ranges are float32 in a sweep: a range read back is within this of the
// double it was written from.
constexpr double kFloatRangeTolerance = 1e-6;

SweepScan Scan(double t, int counts, const std::vector<float>& ranges) {
  const ServoSpec servo;
  SweepScan s;
  s.timestamp_s = t;
  s.servo_counts_start = s.servo_counts_end = counts;
  s.servo_angle_start_rad = s.servo_angle_end_rad = servo.CountsToRad(counts);
  s.angle_min_rad = -30 * kDeg;
  s.angle_increment_rad = 10 * kDeg;
  s.ranges_m = ranges;
  return s;
}

// Stop A (counts 100): three scans; stop B (counts 102): one scan.
//  beam 0: 1.00, 1.01, 1.02        -> 1.01, n 3
//  beam 1: 2.00, 2.00, 2.30        -> 2.30 rejected (median 2, MAD 0,
//                                     sigma(2) = 20 mm, 4 sigma = 80 mm)
//  beam 2: code 0, 1.5, 1.5        -> 1.5, n 2; one no-echo
//  beam 3: code 1, code 19, 5 mm   -> no point: low intensity, too near, other
//  beam 4: 5.7, 0.0196, 3.0        -> 3.0, n 1; above max, below min
Sweep HandSweep() {
  Sweep sweep;
  sweep.range_min_m = 0.02;
  sweep.range_max_m = 5.6;
  const float c0 = ErrorCodeRange(kErrorNoEchoMm);
  const float c1 = ErrorCodeRange(kErrorLowIntensityMm);
  const float c19 = ErrorCodeRange(kErrorTooNearMm);
  sweep.scans.push_back(Scan(0.0, 100, {1.00f, 2.00f, c0, c1, 5.7f}));
  sweep.scans.push_back(Scan(0.1, 100, {1.01f, 2.00f, 1.5f, c19, 0.0196f}));
  sweep.scans.push_back(Scan(0.2, 100, {1.02f, 2.30f, 1.5f, 0.005f, 3.0f}));
  sweep.scans.push_back(Scan(0.5, 102, {1.10f, c0, 2.5f, 2.6f, 2.7f}));
  return sweep;
}

TEST(BuildLidarCloud, AveragesAStopAndCountsDroppedReturns) {
  CloudOptions options;
  options.paper_mode = true;
  const LidarCloud cloud = BuildLidarCloud(HandSweep(), options);
  EXPECT_EQ(cloud.num_scans, 4);
  EXPECT_EQ(cloud.num_stops, 2);
  EXPECT_EQ(cloud.num_returns, 20);
  EXPECT_EQ(cloud.dropped.no_echo, 2);
  EXPECT_EQ(cloud.dropped.low_intensity, 1);
  EXPECT_EQ(cloud.dropped.too_near, 1);
  EXPECT_EQ(cloud.dropped.other_error_code, 1);
  EXPECT_EQ(cloud.dropped.above_range_max, 1);
  EXPECT_EQ(cloud.dropped.below_range_min, 1);
  EXPECT_EQ(cloud.dropped.invalid_value, 0);
  EXPECT_EQ(cloud.dropped.averaging_rejected, 1);
  EXPECT_EQ(cloud.dropped.NotDistances(), 7);
  // Stop A gives beams 0, 1, 2, 4; stop B beams 0, 2, 3, 4.
  ASSERT_EQ(cloud.points.size(), 8u);
  const double expected_range[4] = {1.01, 2.00, 1.5, 3.0};
  const int expected_n[4] = {3, 2, 2, 1};
  const int expected_beam[4] = {0, 1, 2, 4};
  const RangeNoiseModel noise;
  for (int q = 0; q < 4; ++q) {
    const CloudPoint& p = cloud.points[q];
    EXPECT_EQ(p.beam, expected_beam[q]);
    EXPECT_EQ(p.scan, 0);
    EXPECT_EQ(p.num_averaged, expected_n[q]);
    EXPECT_NEAR(p.range_m, expected_range[q], kFloatRangeTolerance);
    EXPECT_NEAR(p.range_sigma_m,
                noise.Sigma(p.range_m) / std::sqrt(expected_n[q]),
                kExactTolerance);
    EXPECT_NEAR(p.alpha_rad, (-30 + 10 * expected_beam[q]) * kDeg,
                kExactTolerance);
    EXPECT_NEAR(p.beta_rad, ServoSpec().CountsToRad(100), kExactTolerance);
    EXPECT_NEAR(
        (p.p_in_cloud - PointInCloud(p.range_m, p.alpha_rad, p.beta_rad, {}))
            .norm(),
        0.0, kExactTolerance);
  }
  EXPECT_EQ(cloud.points[4].scan, 3);
  EXPECT_EQ(cloud.points[4].num_averaged, 1);
}

TEST(BuildLidarCloud, WithoutAveragingEveryReturnIsAPoint) {
  CloudOptions options;
  options.paper_mode = true;
  options.average_repeated_scans = false;
  const LidarCloud cloud = BuildLidarCloud(HandSweep(), options);
  EXPECT_EQ(cloud.num_stops, 2);
  EXPECT_EQ(cloud.dropped.averaging_rejected, 0);
  EXPECT_EQ(cloud.dropped.NotDistances(), 7);
  ASSERT_EQ(cloud.points.size(), 13u);  // 20 returns - 7 not distances
  for (const CloudPoint& p : cloud.points) EXPECT_EQ(p.num_averaged, 1);
  EXPECT_EQ(cloud.points[0].scan, 0);
  EXPECT_EQ(cloud.points[4].scan, 1);  // scan 0 has 2 distances
}

// The ranges are float: a return of exactly range_min_m or range_max_m, as
// the sensor reports it, is a distance (0.02f is below the double 0.02), and
// the float just outside either limit is not.
TEST(BuildLidarCloud, RangesAtTheLimitsStoredAsFloatAreDistances) {
  Sweep sweep;
  sweep.range_min_m = 0.02;
  sweep.range_max_m = 5.6;
  const float at_min = static_cast<float>(sweep.range_min_m);
  const float at_max = static_cast<float>(sweep.range_max_m);
  ASSERT_LT(static_cast<double>(at_min), sweep.range_min_m);
  sweep.scans.push_back(Scan(0.0, 100,
                             {at_min, at_max, std::nextafter(at_min, 0.0f),
                              std::nextafter(at_max, 10.0f), 1.0f}));
  CloudOptions options;
  options.paper_mode = true;
  const LidarCloud cloud = BuildLidarCloud(sweep, options);
  EXPECT_EQ(cloud.points.size(), 3u);
  EXPECT_EQ(cloud.dropped.below_range_min, 1);
  EXPECT_EQ(cloud.dropped.above_range_max, 1);
  EXPECT_TRUE(sweep.IsValidRange(at_min));
  EXPECT_TRUE(sweep.IsValidRange(at_max));
}

TEST(BuildLidarCloud, AxisOffsetModelAndReprojection) {
  const Rigid3d servo_from_lidar =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.8 * kDeg, 0, -1.2 * kDeg),
                             Eigen::Vector3d(0.0095, 0, -0.0073));
  CloudOptions options;
  options.servo_from_lidar = servo_from_lidar;
  const LidarCloud cloud = BuildLidarCloud(HandSweep(), options);
  EXPECT_FALSE(cloud.paper_mode);
  for (const CloudPoint& p : cloud.points) {
    EXPECT_NEAR((p.p_in_cloud - PointInCloud(p.range_m, p.alpha_rad, p.beta_rad,
                                             servo_from_lidar))
                    .norm(),
                0.0, kExactTolerance);
  }
  // Paper mode, then moved to the offset model: the same points.
  options.paper_mode = true;
  LidarCloud paper = BuildLidarCloud(HandSweep(), options);
  EXPECT_TRUE(paper.paper_mode);
  // The offset moves points by about the offset (12 mm) and more.
  EXPECT_GT((paper.points[0].p_in_cloud - cloud.points[0].p_in_cloud).norm(),
            0.005);
  ReprojectCloud(servo_from_lidar, &paper);
  ASSERT_EQ(paper.points.size(), cloud.points.size());
  for (size_t q = 0; q < paper.points.size(); ++q) {
    EXPECT_NEAR(
        (paper.points[q].p_in_cloud - cloud.points[q].p_in_cloud).norm(), 0.0,
        kExactTolerance);
  }
}

// A continuous sweep: the servo turns 2 counts a scan period; the recorded
// readings are rounded to counts. The line fit over neighbouring scans
// recovers the true angle far better than the scan's own two readings.
TEST(ScanServoAngles, ContinuousSweepFitAveragesEncoderRounding) {
  const ServoSpec servo;
  const double count_rad = servo.CountsToRad(1);
  const int n = 683;
  const double inc = 2 * M_PI / 1024;
  Sweep sweep;
  sweep.scan_time_s = 0.1;
  const double dt = sweep.scan_time_s * inc / (2 * M_PI);
  const double rate = 2 * count_rad / sweep.scan_time_s;  // rad/s
  const double beta_start = -0.5 + 0.3 * count_rad;
  auto truth = [&](double t) { return beta_start + rate * t; };
  for (int k = 0; k < 40; ++k) {
    SweepScan s;
    s.timestamp_s = 0.1 * k;
    s.servo_counts_start = servo.RadToCounts(truth(s.timestamp_s));
    s.servo_counts_end = servo.RadToCounts(truth(s.timestamp_s + (n - 1) * dt));
    s.servo_angle_start_rad = servo.CountsToRad(s.servo_counts_start);
    s.servo_angle_end_rad = servo.CountsToRad(s.servo_counts_end);
    s.angle_min_rad = -341 * inc;
    s.angle_increment_rad = inc;
    s.ranges_m.assign(n, 2.0f);
    sweep.scans.push_back(s);
  }
  ASSERT_NO_THROW(ValidateSweepForCloud(sweep, "x"));
  double worst_fit = 0, worst_ends = 0;
  const std::vector<ScanServoAngle> fit = ScanServoAngles(sweep, 5);
  const std::vector<ScanServoAngle> ends = ScanServoAngles(sweep, 0);
  for (int k = 0; k < 40; ++k) {
    for (int i = 0; i < n; i += 50) {
      const double t = sweep.scans[k].timestamp_s + i * dt;
      worst_fit = std::max(worst_fit, std::abs(fit[k].AtBeam(i) - truth(t)));
      worst_ends = std::max(worst_ends, std::abs(ends[k].AtBeam(i) - truth(t)));
      EXPECT_NEAR(ends[k].AtBeam(i), sweep.scans[k].ServoAngleAtBeam(i),
                  kExactTolerance);
    }
  }
  // Rounding: up to half a count at the readings; the fit over up to 22
  // readings is within a fifth of a count.
  constexpr double kFitToleranceCounts = 0.2;
  EXPECT_LT(worst_fit / count_rad, kFitToleranceCounts);
  EXPECT_GT(worst_ends / count_rad, 0.3);
  EXPECT_LE(worst_ends / count_rad, 0.5 + 1e-9);
  // Every beam of a continuous scan is its own point at its own angle.
  CloudOptions options;
  options.paper_mode = true;
  const LidarCloud cloud = BuildLidarCloud(sweep, options);
  EXPECT_EQ(cloud.num_moving_scans, 40);
  EXPECT_EQ(cloud.num_stops, 40);
  ASSERT_EQ(cloud.points.size(), 40u * n);
  EXPECT_NEAR(cloud.points[n + 7].beta_rad, fit[1].AtBeam(7), kExactTolerance);
}

void ExpectRejected(const Sweep& sweep, const std::vector<std::string>& parts) {
  try {
    BuildLidarCloud(sweep, CloudOptions(), "lab.sweep");
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("lab.sweep"));
    for (const std::string& p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
  }
}

TEST(BuildLidarCloud, RejectsBadInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ExpectRejected(Sweep(), {"num_scans"});
  Sweep s = HandSweep();
  s.scans[2].servo_angle_start_rad = nan;
  ExpectRejected(s, {"scans[2].servo_angle_start_rad", "finite"});
  s = HandSweep();
  s.scans[1].servo_angle_end_rad = nan;
  ExpectRejected(s, {"scans[1].servo_angle_end_rad"});
  // Up to 103 at scan 2, then back to 102: not monotonic.
  s = HandSweep();
  s.scans[2] = Scan(0.2, 103, s.scans[2].ranges_m);
  ExpectRejected(s, {"scans[3].servo_angle_start_rad", "monotonic"});
  // A scan back in time.
  s = HandSweep();
  s.scans[2].timestamp_s = 0.05;
  ExpectRejected(s, {"scans[2].timestamp_s", "strictly increasing"});
  s = HandSweep();
  s.scans[1].timestamp_s = nan;
  ExpectRejected(s, {"scans[1].timestamp_s"});
  // A range count that disagrees with scan 0's.
  s = HandSweep();
  s.scans[3].ranges_m.pop_back();
  ExpectRejected(s, {"scans[3].num_ranges", "5 ranges"});
  s = HandSweep();
  for (auto& scan : s.scans) scan.ranges_m.clear();
  ExpectRejected(s, {"empty scan"});
  // A decreasing sweep is fine.
  s = HandSweep();
  s.scans[3] = Scan(0.5, 98, s.scans[3].ranges_m);
  for (int k = 0; k < 3; ++k)
    s.scans[k] = Scan(0.1 * k, 100, s.scans[k].ranges_m);
  s.scans[0] = Scan(0.0, 104, s.scans[0].ranges_m);
  s.scans[1] = Scan(0.1, 104, s.scans[1].ranges_m);
  EXPECT_NO_THROW(BuildLidarCloud(s, CloudOptions(), "x"));
}

TEST(CloudOptions, CheckRejectsBadValues) {
  std::string why;
  EXPECT_TRUE(CloudOptions().Check(&why)) << why;
  CloudOptions o;
  o.outlier_k = 0;
  EXPECT_FALSE(o.Check(&why));
  o = CloudOptions();
  o.servo_fit_half_window = -1;
  EXPECT_FALSE(o.Check(&why));
}

}  // namespace
}  // namespace mmcal
