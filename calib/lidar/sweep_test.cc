// Tests of the .sweep file: byte layout, round trip, and one bad file per
// rejected condition (written to a temporary directory and read back).
#include "calib/lidar/sweep.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "calib/lidar/lidar_model.h"

namespace mmcal {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kBeams = 5;
constexpr size_t kRecord = kSweepScanHeaderBytes + 4 * kBeams;

// Four scans of five beams: two at one stop (repeated scan), one more stop,
// one continuous scan; error codes among the ranges.
Sweep SmallSweep() {
  Sweep sweep;
  const ServoSpec servo;
  const int counts[4][2] = {{-20, -20}, {-20, -20}, {-18, -18}, {-16, -15}};
  const double times[4] = {0.0, 0.1, 0.4, 0.5};
  for (int k = 0; k < 4; ++k) {
    SweepScan s;
    s.timestamp_s = times[k];
    s.servo_counts_start = counts[k][0];
    s.servo_counts_end = counts[k][1];
    s.servo_angle_start_rad = servo.CountsToRad(counts[k][0]);
    s.servo_angle_end_rad = servo.CountsToRad(counts[k][1]);
    s.angle_min_rad = -2.0943951;
    s.angle_increment_rad = 0.00613592315;
    s.ranges_m = {1.234f + k, ErrorCodeRange(kErrorNoEchoMm), 0.5f,
                  ErrorCodeRange(kErrorLowIntensityMm), 5.6f};
    sweep.scans.push_back(s);
  }
  sweep.scans[3].ranges_m[2] = ErrorCodeRange(kErrorTooNearMm);
  return sweep;
}

class SweepFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("mmcal_sweep_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    good_ = SerializeSweep(SmallSweep());
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& bytes) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  }
  // Writes `bytes` and expects ReadSweep to throw an InputError whose
  // message names the file and contains every one of `parts`.
  void ExpectRejected(const std::string& name, const std::string& bytes,
                      const std::vector<std::string>& parts) {
    const std::string path = Write(name, bytes);
    try {
      ReadSweep(path);
      ADD_FAILURE() << name << ": read without error";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_THAT(what, HasSubstr(path));
      for (const std::string& p : parts) EXPECT_THAT(what, HasSubstr(p));
    }
  }
  static void PutF64(std::string* b, size_t at, double v) {
    std::memcpy(&(*b)[at], &v, 8);  // the test host is little-endian
  }
  static void PutU32(std::string* b, size_t at, uint32_t v) {
    std::memcpy(&(*b)[at], &v, 4);
  }
  static void PutF32(std::string* b, size_t at, float v) {
    std::memcpy(&(*b)[at], &v, 4);
  }
  static size_t Scan(int k) { return kSweepHeaderBytes + k * kRecord; }

  fs::path dir_;
  std::string good_;
};

TEST_F(SweepFileTest, Layout) {
  ASSERT_EQ(good_.size(), kSweepHeaderBytes + 4 * kRecord);
  EXPECT_EQ(good_.substr(0, 8), "MMCALSWP");
  uint32_t u;
  double d;
  float f;
  std::memcpy(&u, &good_[8], 4);
  EXPECT_EQ(u, 1u);  // version
  std::memcpy(&u, &good_[12], 4);
  EXPECT_EQ(u, 4u);  // num_scans
  std::memcpy(&u, &good_[16], 4);
  EXPECT_EQ(u, 5u);  // num_beams
  std::memcpy(&u, &good_[20], 4);
  EXPECT_EQ(u, 4096u);
  std::memcpy(&d, &good_[24], 8);
  EXPECT_EQ(d, 0.1);
  std::memcpy(&d, &good_[32], 8);
  EXPECT_EQ(d, 0.02);
  std::memcpy(&d, &good_[40], 8);
  EXPECT_EQ(d, 5.6);
  // Scan 3's header and first range.
  const size_t s3 = Scan(3);
  std::memcpy(&d, &good_[s3], 8);
  EXPECT_EQ(d, 0.5);
  int32_t i;
  std::memcpy(&i, &good_[s3 + 24], 4);
  EXPECT_EQ(i, -16);
  std::memcpy(&i, &good_[s3 + 28], 4);
  EXPECT_EQ(i, -15);
  std::memcpy(&u, &good_[s3 + 48], 4);
  EXPECT_EQ(u, 5u);
  std::memcpy(&f, &good_[s3 + 52], 4);
  EXPECT_EQ(f, 4.234f);
  std::memcpy(&f, &good_[s3 + 52 + 4 * 2], 4);
  EXPECT_EQ(f, 0.019f);  // too-near code kept as sent
}

TEST_F(SweepFileTest, RoundTripKeepsTheBytes) {
  const Sweep sweep = SmallSweep();
  const std::string path = (dir_ / "a.sweep").string();
  WriteSweep(path, sweep);
  const Sweep read = ReadSweep(path);
  ASSERT_EQ(read.scans.size(), sweep.scans.size());
  EXPECT_EQ(read.servo_counts_per_turn, 4096);
  EXPECT_EQ(read.scan_time_s, 0.1);
  EXPECT_EQ(read.range_min_m, 0.02);
  EXPECT_EQ(read.range_max_m, 5.6);
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    const SweepScan& a = sweep.scans[k];
    const SweepScan& b = read.scans[k];
    EXPECT_EQ(a.timestamp_s, b.timestamp_s);
    EXPECT_EQ(a.servo_counts_start, b.servo_counts_start);
    EXPECT_EQ(a.servo_counts_end, b.servo_counts_end);
    EXPECT_EQ(a.servo_angle_start_rad, b.servo_angle_start_rad);
    EXPECT_EQ(a.servo_angle_end_rad, b.servo_angle_end_rad);
    EXPECT_EQ(a.angle_min_rad, b.angle_min_rad);
    EXPECT_EQ(a.angle_increment_rad, b.angle_increment_rad);
    EXPECT_EQ(a.ranges_m, b.ranges_m);
  }
  // Error codes survive as they were sent and are not distances.
  EXPECT_EQ(read.scans[0].ranges_m[1], 0.0f);
  EXPECT_EQ(read.scans[0].ranges_m[3], 0.001f);
  EXPECT_FALSE(read.IsValidRange(read.scans[0].ranges_m[3]));
  EXPECT_FALSE(read.IsValidRange(read.scans[3].ranges_m[2]));
  EXPECT_TRUE(read.IsValidRange(read.scans[0].ranges_m[2]));
  EXPECT_TRUE(read.IsValidRange(read.scans[0].ranges_m[4]));  // 5.6 m
  // Same bytes after read + write.
  std::ifstream in(path, std::ios::binary);
  const std::string on_disk((std::istreambuf_iterator<char>(in)),
                            std::istreambuf_iterator<char>());
  EXPECT_EQ(on_disk, good_);
  const std::string path2 = (dir_ / "b.sweep").string();
  WriteSweep(path2, read);
  std::ifstream in2(path2, std::ios::binary);
  const std::string again((std::istreambuf_iterator<char>(in2)),
                          std::istreambuf_iterator<char>());
  EXPECT_EQ(again, on_disk);
}

TEST_F(SweepFileTest, ServoAngleAtBeamInterpolates) {
  const Sweep sweep = SmallSweep();
  const SweepScan& s = sweep.scans[3];
  EXPECT_EQ(s.ServoAngleAtBeam(0), s.servo_angle_start_rad);
  EXPECT_DOUBLE_EQ(s.ServoAngleAtBeam(4), s.servo_angle_end_rad);
  EXPECT_DOUBLE_EQ(s.ServoAngleAtBeam(2),
                   0.5 * (s.servo_angle_start_rad + s.servo_angle_end_rad));
  EXPECT_EQ(sweep.scans[0].ServoAngleAtBeam(3),
            sweep.scans[0].servo_angle_start_rad);
}

TEST_F(SweepFileTest, Truncated) {
  ExpectRejected("empty.sweep", "", {"'header'", "truncated"});
  ExpectRejected("half_header.sweep", good_.substr(0, 20),
                 {"'header'", "truncated"});
  ExpectRejected("no_scans_left.sweep", good_.substr(0, kSweepHeaderBytes),
                 {"'scans[0]'", "truncated"});
  ExpectRejected("in_scan_header.sweep", good_.substr(0, Scan(2) + 30),
                 {"'scans[2]'", "truncated"});
  ExpectRejected("in_ranges.sweep", good_.substr(0, Scan(1) + 52 + 8),
                 {"'scans[1].ranges_m'", "truncated", "2 ranges"});
  ExpectRejected("last_byte.sweep", good_.substr(0, good_.size() - 1),
                 {"'scans[3].ranges_m'", "truncated"});
  ExpectRejected("trailing.sweep", good_ + "x",
                 {"'num_scans'", "1 trailing bytes"});
}

TEST_F(SweepFileTest, BadMagicAndVersion) {
  std::string b = good_;
  b[3] = 'X';
  ExpectRejected("magic.sweep", b, {"'magic'", "MMCALSWP"});
  b = good_;
  PutU32(&b, 8, 2);
  ExpectRejected("version.sweep", b,
                 {"'version'", "format version 1", "got 2"});
}

TEST_F(SweepFileTest, NonFiniteServoAnglesAndTimestamps) {
  std::string b = good_;
  PutF64(&b, Scan(2) + 8, kNaN);
  ExpectRejected("nan_start.sweep", b,
                 {"'scans[2].servo_angle_start_rad'", "finite"});
  b = good_;
  PutF64(&b, Scan(1) + 16, kInf);
  ExpectRejected("inf_end.sweep", b,
                 {"'scans[1].servo_angle_end_rad'", "finite", "inf"});
  b = good_;
  PutF64(&b, Scan(3), kNaN);
  ExpectRejected("nan_time.sweep", b, {"'scans[3].timestamp_s'", "finite"});
  b = good_;
  PutF64(&b, Scan(0), -kInf);
  ExpectRejected("inf_time.sweep", b, {"'scans[0].timestamp_s'", "finite"});
  b = good_;
  PutF64(&b, Scan(1) + 32, kNaN);
  ExpectRejected("nan_angle_min.sweep", b, {"'scans[1].angle_min_rad'"});
  b = good_;
  PutF64(&b, Scan(2) + 40, 0.0);
  ExpectRejected("zero_increment.sweep", b,
                 {"'scans[2].angle_increment_rad'", "> 0"});
}

TEST_F(SweepFileTest, NonMonotonicTimestamps) {
  std::string b = good_;
  PutF64(&b, Scan(2), 0.1);  // equal to scan 1's
  ExpectRejected("equal_time.sweep", b,
                 {"'scans[2].timestamp_s'", "strictly increasing", "got 0.1"});
  b = good_;
  PutF64(&b, Scan(3), 0.05);
  ExpectRejected("earlier_time.sweep", b,
                 {"'scans[3].timestamp_s'", "strictly increasing"});
}

TEST_F(SweepFileTest, RangeCountDisagreesWithHeader) {
  std::string b = good_;
  PutU32(&b, Scan(1) + 48, 6);
  ExpectRejected(
      "count.sweep", b,
      {"'scans[1].num_ranges'", "5 ranges (the header's num_beams)", "got 6"});
}

TEST_F(SweepFileTest, EmptyScansAndSweeps) {
  std::string b = good_;
  PutU32(&b, Scan(2) + 48, 0);
  ExpectRejected("empty_scan.sweep", b, {"'scans[2].num_ranges'", "empty"});
  // A header declaring zero beams (and a scan of zero ranges).
  b = good_.substr(0, kSweepHeaderBytes + kSweepScanHeaderBytes);
  PutU32(&b, 12, 1);
  PutU32(&b, 16, 0);
  PutU32(&b, Scan(0) + 48, 0);
  ExpectRejected("zero_beams.sweep", b, {"'num_beams'", "empty"});
  b = good_.substr(0, kSweepHeaderBytes);
  PutU32(&b, 12, 0);
  ExpectRejected("zero_scans.sweep", b, {"'num_scans'", "at least one scan"});
}

TEST_F(SweepFileTest, NegativeAndNonFiniteRanges) {
  std::string b = good_;
  PutF32(&b, Scan(3) + 52 + 4 * 4, -0.5f);
  ExpectRejected("negative.sweep", b,
                 {"'scans[3].ranges_m[4]'", ">= 0", "got -0.5"});
  b = good_;
  PutF32(&b, Scan(0) + 52, std::numeric_limits<float>::quiet_NaN());
  ExpectRejected("nan_range.sweep", b, {"'scans[0].ranges_m[0]'"});
}

TEST_F(SweepFileTest, BadSensorConstants) {
  std::string b = good_;
  PutU32(&b, 20, 0);
  ExpectRejected("counts.sweep", b, {"'servo_counts_per_turn'"});
  b = good_;
  PutF64(&b, 24, kNaN);
  ExpectRejected("scan_time.sweep", b, {"'scan_time_s'"});
  b = good_;
  PutF64(&b, 40, 0.01);
  ExpectRejected("range_max.sweep", b, {"'range_max_m'"});
}

TEST_F(SweepFileTest, WriterRejectsWhatTheReaderWould) {
  const std::string path = (dir_ / "never.sweep").string();
  Sweep sweep = SmallSweep();
  sweep.scans[2].ranges_m.pop_back();
  try {
    WriteSweep(path, sweep);
    ADD_FAILURE() << "written";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path));
    EXPECT_THAT(e.what(), HasSubstr("'scans[2].num_ranges'"));
  }
  EXPECT_FALSE(fs::exists(path));
  sweep = SmallSweep();
  sweep.scans[1].timestamp_s = 0.0;
  EXPECT_THROW(WriteSweep(path, sweep), InputError);
  sweep = SmallSweep();
  sweep.scans.clear();
  EXPECT_THROW(SerializeSweep(sweep), InputError);
  EXPECT_FALSE(fs::exists(path));
  EXPECT_THROW(ReadSweep((dir_ / "missing.sweep").string()), InputError);
}

TEST_F(SweepFileTest, MillionPointsLoadFast) {
  // 1464 scans x 683 beams = 1.0 M ranges, 4.1 MB.
  Sweep sweep;
  for (int k = 0; k < 1464; ++k) {
    SweepScan s;
    s.timestamp_s = 0.1 * k;
    s.servo_angle_start_rad = s.servo_angle_end_rad = -1.5 + 0.002 * k;
    s.angle_min_rad = -2.0943951;
    s.angle_increment_rad = 0.00613592315;
    s.ranges_m.resize(683);
    for (int i = 0; i < 683; ++i)
      s.ranges_m[i] = 0.02f + 0.001f * ((k + i) % 5000);
    sweep.scans.push_back(std::move(s));
  }
  const std::string path = (dir_ / "big.sweep").string();
  auto t0 = std::chrono::steady_clock::now();
  WriteSweep(path, sweep);
  auto t1 = std::chrono::steady_clock::now();
  const Sweep read = ReadSweep(path);
  auto t2 = std::chrono::steady_clock::now();
  EXPECT_EQ(read.scans.size(), 1464u);
  EXPECT_EQ(read.scans.back().ranges_m, sweep.scans.back().ranges_m);
  std::printf("1.0 M-range sweep (%ld bytes): write %.1f ms, read %.1f ms\n",
              static_cast<long>(fs::file_size(path)),
              std::chrono::duration<double, std::milli>(t1 - t0).count(),
              std::chrono::duration<double, std::milli>(t2 - t1).count());
}

}  // namespace
}  // namespace mmcal
