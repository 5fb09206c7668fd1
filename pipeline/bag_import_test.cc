// mmcal import on small bags (pipeline/bag_import.h, bag_sweep.h,
// bag_frames.h; docs/bags.md, "Importing a capture"): the error codes of
// every kind of range, each scan's servo angle interpolated and never
// extrapolated, stops, the still board poses of noisy frames and their
// left/right pairing, the scene pair; a small capture written by mmcal's
// writer in every container imports to the same files, with the counts and
// provenance; bad bags (truncated, no scan topic, the servo over half the
// sweep, images of two sizes, a corrupt lz4 chunk, another beam geometry)
// are InputErrors naming the file, the topic or record and what was
// expected, with nothing written; and a capture python3-rosbag writes with
// the drivers' types and topics (hokuyo_node's +-inf, urg_node's NaN)
// imports (skipped without python3-rosbag).
#include "pipeline/bag_import.h"

#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/bag/messages.h"
#include "calib/core/input_error.h"
#include "calib/lidar/lidar_model.h"

#include <sys/wait.h>

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr int64_t kNsPerS = 1000000000;
constexpr int64_t kT0Ns = 1700000000LL * kNsPerS;

int64_t At(double s) { return kT0Ns + std::llround(s * 1e9); }

template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

// ---------------------------------------------------------------- ranges

TEST(BagSweep, MapRangeGivesEachKindItsErrorCode) {
  RangeMappingCounts c;
  const float inf = std::numeric_limits<float>::infinity();
  const float range_min = 0.02f, range_max = 5.6f;
  EXPECT_EQ(MapRange(std::nanf(""), range_min, range_max, &c), 0.0f);
  EXPECT_EQ(MapRange(inf, range_min, range_max, &c), 0.0f);
  EXPECT_EQ(MapRange(-inf, range_min, range_max, &c), ErrorCodeRange(19));
  EXPECT_EQ(MapRange(-0.5f, range_min, range_max, &c), 0.0f);
  EXPECT_EQ(MapRange(0.001f, range_min, range_max, &c), ErrorCodeRange(1));
  EXPECT_EQ(MapRange(0.019f, range_min, range_max, &c), ErrorCodeRange(19));
  EXPECT_EQ(MapRange(0.0f, range_min, range_max, &c), 0.0f);
  EXPECT_EQ(MapRange(0.0199f, range_min, range_max, &c), ErrorCodeRange(19));
  EXPECT_EQ(MapRange(5.7f, range_min, range_max, &c), 0.0f);
  EXPECT_EQ(MapRange(1.25f, range_min, range_max, &c), 1.25f);
  EXPECT_EQ(MapRange(0.02f, range_min, range_max, &c), 0.02f);
  EXPECT_EQ(MapRange(5.6f, range_min, range_max, &c), 5.6f);
  EXPECT_EQ(c.nan, 1);
  EXPECT_EQ(c.plus_inf, 1);
  EXPECT_EQ(c.minus_inf, 1);
  EXPECT_EQ(c.negative, 1);
  EXPECT_EQ(c.codes, 3);
  EXPECT_EQ(c.short_range, 1);
  EXPECT_EQ(c.above_max, 1);
  EXPECT_EQ(c.valid, 3);
  EXPECT_EQ(c.NotDistances(), 9);
}

// ---------------------------------------------------------------- servo

ScanGeometry SmallGeometry() {
  ScanGeometry g;
  g.angle_min_rad = -1.0;
  g.angle_increment_rad = 0.1;
  g.time_increment_s = 0.01;  // 11 beams: 0.1 s from first to last
  g.scan_time_s = 0.2;
  g.range_min_m = 0.02;
  g.range_max_m = 5.6;
  g.num_beams = 11;
  return g;
}

ScanRecord ScanAt(double t_s, int index) {
  ScanRecord r;
  r.first_beam_ns = At(t_s);
  r.message_index = index;
  r.ranges_m.assign(11, 1.5f);
  return r;
}

SweepSources Sources() {
  SweepSources s;
  s.scan_where = "c.bag: topic '/scan'";
  s.servo_where = "c.bag: topic '/tilt_controller/state'";
  s.time_zero_ns = kT0Ns;
  return s;
}

// 50 Hz samples of beta(t) from t0_s to t1_s.
std::vector<ServoSample> Samples(double t0_s, double t1_s,
                                 const std::function<double(double)>& beta) {
  std::vector<ServoSample> s;
  for (int i = 0; t0_s + 0.02 * i <= t1_s + 1e-9; ++i) {
    const double t = t0_s + 0.02 * i;
    s.push_back({At(t), beta(t)});
  }
  return s;
}

TEST(BagSweep, StopsTakeTheirSamplesMeanAndMovingScansInterpolate) {
  // Stop at 0.1 rad to 0.5 s, a move to 0.2 rad by 0.6 s, a stop to 1.5 s,
  // then a turn at 1 rad/s from 2.0 s.
  const auto beta = [](double t) {
    if (t <= 0.5) return 0.1;
    if (t <= 0.6) return 0.1 + (t - 0.5);
    if (t <= 2.0) return 0.2;
    return 0.2 + (t - 2.0);
  };
  std::vector<ScanRecord> scans = {ScanAt(0.1, 0), ScanAt(0.3, 1),
                                   ScanAt(0.8, 2), ScanAt(1.0, 3),
                                   ScanAt(1.2, 4), ScanAt(2.33, 5)};
  std::swap(scans[0], scans[3]);  // any order
  SweepAssemblyOptions o;
  SweepAssemblyCounts c;
  int64_t origin = 0;
  const Sweep sweep = AssembleSweep(scans, Samples(0.0, 3.0, beta),
                                    SmallGeometry(), o, Sources(), &origin, &c);
  EXPECT_EQ(origin, At(0.1));
  ASSERT_EQ(sweep.scans.size(), 6u);
  EXPECT_EQ(c.stops, 2);
  EXPECT_EQ(c.stop_scans, 5);
  EXPECT_EQ(c.moving_scans, 1);
  for (int k = 0; k < 5; ++k) {
    const SweepScan& s = sweep.scans[k];
    EXPECT_EQ(s.servo_angle_start_rad, k < 2 ? 0.1 : 0.2) << k;
    EXPECT_EQ(s.servo_angle_end_rad, s.servo_angle_start_rad) << k;
    EXPECT_EQ(s.servo_counts_start, s.servo_counts_end) << k;
  }
  const SweepScan& moving = sweep.scans[5];
  EXPECT_NEAR(moving.servo_angle_start_rad, 0.2 + 0.33, 1e-9);
  EXPECT_NEAR(moving.servo_angle_end_rad, 0.2 + 0.43, 1e-9);
  EXPECT_EQ(moving.servo_counts_start, std::lround(0.53 * 4096 / (2 * M_PI)));
  EXPECT_NEAR(sweep.scans[1].timestamp_s, 0.2, 1e-9);
  // The mirror's period from time_increment: 0.01 s * 2 pi / 0.1 rad.
  EXPECT_NEAR(sweep.scan_time_s, 0.2 * M_PI, 1e-12);
  EXPECT_EQ(sweep.scans[0].angle_min_rad, -1.0);
}

TEST(BagSweep, TheSweepModeDecidesTheScansTakenWhileMoving) {
  // A stop to 1 s, then a turn at 1 rad/s; readings in whole counts.
  const ServoSpec servo;
  const auto beta = [&](double t) {
    return servo.CountsToRad(servo.RadToCounts(t <= 1.0 ? 0.1 : t - 0.9));
  };
  std::vector<ScanRecord> scans = {ScanAt(0.2, 0), ScanAt(0.4, 1),
                                   ScanAt(1.5, 2), ScanAt(1.7, 3)};
  const std::vector<ServoSample> samples = Samples(0.0, 2.0, beta);
  int64_t origin = 0;
  SweepAssemblyCounts c;
  SweepAssemblyOptions o;
  o.min_coverage = 0.5;
  AssembleSweep(scans, samples, SmallGeometry(), o, Sources(), &origin, &c);
  EXPECT_EQ(c.stop_scans, 2);
  EXPECT_EQ(c.moving_scans, 2);
  o.mode = SweepMode::kStopAndGo;
  const Sweep stops =
      AssembleSweep(scans, samples, SmallGeometry(), o, Sources(), &origin, &c);
  EXPECT_EQ(stops.scans.size(), 2u);
  EXPECT_EQ(c.dropped_moving, 2);
  o.mode = SweepMode::kContinuous;
  AssembleSweep(scans, samples, SmallGeometry(), o, Sources(), &origin, &c);
  EXPECT_EQ(c.stops, 0);
  EXPECT_EQ(c.moving_scans, 4);
  SweepMode mode;
  EXPECT_TRUE(SweepModeFromName("stop_and_go", &mode));
  EXPECT_EQ(mode, SweepMode::kStopAndGo);
  EXPECT_FALSE(SweepModeFromName("stepped", &mode));
}

TEST(BagSweep, NeverExtrapolatesAndCountsWhatItDrops) {
  // Samples from 1.0 to 2.0 s, none between 1.6 and 1.8 s.
  std::vector<ServoSample> samples =
      Samples(1.0, 2.0, [](double t) { return 0.5 * t; });
  samples.erase(std::remove_if(samples.begin(), samples.end(),
                               [](const ServoSample& s) {
                                 return s.time_ns > At(1.61) &&
                                        s.time_ns < At(1.79);
                               }),
                samples.end());
  const std::vector<ScanRecord> scans = {ScanAt(0.95, 0), ScanAt(1.2, 1),
                                         ScanAt(1.65, 2), ScanAt(1.95, 3),
                                         ScanAt(1.2, 4)};
  SweepAssemblyOptions o;
  o.min_coverage = 0.2;
  SweepAssemblyCounts c;
  int64_t origin = 0;
  const Sweep sweep =
      AssembleSweep(scans, samples, SmallGeometry(), o, Sources(), &origin, &c);
  EXPECT_EQ(c.scans_in, 5);
  EXPECT_EQ(c.dropped_duplicate_time, 1);
  EXPECT_EQ(c.dropped_before_servo, 1);
  EXPECT_EQ(c.dropped_in_servo_gap, 1);
  EXPECT_EQ(c.dropped_after_servo, 1);
  EXPECT_EQ(c.scans_kept, 1);
  ASSERT_EQ(sweep.scans.size(), 1u);
  EXPECT_NEAR(sweep.scans[0].servo_angle_start_rad, 0.6, 1e-9);
  EXPECT_NEAR(sweep.scans[0].servo_angle_end_rad, 0.65, 1e-9);
}

TEST(BagSweep, TooLittleServoCoverageNamesTheServoTopic) {
  std::vector<ScanRecord> scans;
  for (int k = 0; k < 20; ++k) scans.push_back(ScanAt(0.2 * k, k));
  const std::string message = ErrorOf([&] {
    int64_t origin;
    SweepAssemblyCounts c;
    AssembleSweep(scans, Samples(0.0, 2.0, [](double t) { return t; }),
                  SmallGeometry(), SweepAssemblyOptions(), Sources(), &origin,
                  &c);
  });
  EXPECT_THAT(message, AllOf(HasSubstr("c.bag: topic '/tilt_controller/state'"),
                             HasSubstr("'servo samples'"),
                             HasSubstr("95 % of the sweep's 20 scans"),
                             HasSubstr("never extrapolated"),
                             HasSubstr("samples from 0.000 s to 2.000 s"),
                             HasSubstr("around 10 scans")));
}

TEST(BagSweep, AServoThatTurnsBackIsRefused) {
  std::vector<ScanRecord> scans;
  for (int k = 0; k < 10; ++k) scans.push_back(ScanAt(0.2 + 0.2 * k, k));
  const std::string message = ErrorOf([&] {
    int64_t origin;
    SweepAssemblyCounts c;
    AssembleSweep(
        scans, Samples(0.0, 3.0, [](double t) { return -std::abs(t - 1); }),
        SmallGeometry(), SweepAssemblyOptions(), Sources(), &origin, &c);
  });
  EXPECT_THAT(message, AllOf(HasSubstr("'servo angle'"),
                             HasSubstr("monotonic over the sweep window"),
                             HasSubstr("windows.sweep"),
                             HasSubstr("a reversal at the scan of message")));
}

// ---------------------------------------------------------------- frames

CameraFrame Frame(double t_s, int index, cv::Mat image = cv::Mat()) {
  return CameraFrame{At(t_s), index, image};
}

TEST(BagFrames, PairsByStampWithinTheTolerance) {
  std::vector<std::pair<int, int>> pairs;
  StereoPairer pairer(5000000, 16, [&](StereoFrame&& p) {
    pairs.push_back({p.left.message_index, p.right.message_index});
  });
  // Left at 0, 100, 200, 300 ms; right at 2, 99, 260, 301 ms, in the order
  // a bag holds them.
  pairer.Push(true, Frame(0.000, 0));
  pairer.Push(false, Frame(0.002, 0));
  pairer.Push(false, Frame(0.099, 1));
  pairer.Push(true, Frame(0.100, 1));
  pairer.Push(true, Frame(0.200, 2));
  pairer.Push(false, Frame(0.260, 2));
  pairer.Push(true, Frame(0.300, 3));
  pairer.Push(false, Frame(0.301, 3));
  pairer.Flush();
  EXPECT_THAT(pairs, ::testing::ElementsAre(std::pair<int, int>{0, 0},
                                            std::pair<int, int>{1, 1},
                                            std::pair<int, int>{3, 3}));
  EXPECT_EQ(pairer.unpaired(), 2);
}

// A 64 x 48 grey frame: a 16 x 16 checker of 4 px squares at x0 on a grey
// background, with Gaussian noise of `noise` grey levels (0: none).
cv::Mat Checker(int x0, double noise, uint64_t seed) {
  cv::Mat image(48, 64, CV_8UC1, cv::Scalar(128));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      double v = 128;
      if (x >= x0 && x < x0 + 16 && y >= 12 && y < 28) {
        v = ((x - x0) / 4 + (y - 12) / 4) % 2 ? 230 : 30;
      }
      v += noise * n(rng);
      image.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(std::lround(v));
    }
  }
  return image;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::mean(d)[0];
}

TEST(BagFrames, StillRunsOfANoisyBoardAreFoundAndItsMovesAreNot) {
  // Poses at x0 = 6, 20, 34, 48; each moves in (shifted 8 px) for one frame,
  // then is held 4, 3, 2 (too short) and 3 frames; noise 1.5 grey levels.
  const int x0[4] = {6, 20, 34, 44};
  const int holds[4] = {4, 3, 2, 3};
  std::vector<int> found;
  StillOptions options;
  StillPairPicker picker(options, [&](const StereoFrame& p) {
    int best = -1;
    for (int k = 0; k < 4; ++k) {
      if (MeanAbsDiff(p.left.image, Checker(x0[k], 0, 0)) < 3 &&
          MeanAbsDiff(p.right.image, Checker(x0[k] - 3, 0, 0)) < 3) {
        best = k;
      }
    }
    found.push_back(best);
  });
  double t = 0;
  uint64_t seed = 1;
  for (int k = 0; k < 4; ++k) {
    for (int f = -1; f < holds[k]; ++f) {
      const int shift = f < 0 ? 8 : 0;
      StereoFrame pair;
      pair.left = Frame(t, 0, Checker(x0[k] + shift, 1.5, seed++));
      pair.right = Frame(t, 0, Checker(x0[k] - 3 + shift, 1.5, seed++));
      picker.Push(std::move(pair));
      t += 0.1;
    }
  }
  picker.Flush();
  EXPECT_THAT(found, ::testing::ElementsAre(0, 1, 3));
  EXPECT_EQ(picker.counts().still_runs, 3);
  EXPECT_EQ(picker.counts().short_runs, 1);
  EXPECT_EQ(picker.counts().pairs_seen, 16);

  // Noise alone is within the threshold; a 1 px move of the board is not.
  const cv::Mat a = Checker(20, 1.5, 101), b = Checker(20, 1.5, 102);
  const cv::Mat moved = Checker(21, 1.5, 103);
  const FrameMotion still = CompareFrames(a, 1.5, b, 1.5, options);
  const FrameMotion move = CompareFrames(a, 1.5, moved, 1.5, options);
  EXPECT_TRUE(still.still) << still.motion_grey << " " << still.threshold_grey;
  EXPECT_FALSE(move.still) << move.motion_grey << " " << move.threshold_grey;
}

TEST(BagFrames, TheScenePairIsTheStillestOrTheNearestToItsTime) {
  StillOptions options;
  const auto feed = [&](ScenePairPicker* picker) {
    // A moving frame, two still ones, a moving one.
    const int x0[5] = {10, 30, 30, 30, 40};
    for (int k = 0; k < 5; ++k) {
      StereoFrame p;
      p.left = Frame(0.1 * k, k, Checker(x0[k], 1.0, 10 + k));
      p.right = Frame(0.1 * k, k, Checker(x0[k], 1.0, 20 + k));
      picker->Push(std::move(p));
    }
  };
  ScenePairPicker stillest(options, std::nullopt);
  feed(&stillest);
  ASSERT_TRUE(stillest.has_pair());
  EXPECT_GE(stillest.pair().left.message_index, 2);
  EXPECT_LE(stillest.pair().left.message_index, 3);
  EXPECT_TRUE(stillest.motion().still);
  ScenePairPicker nearest(options, At(0.38));
  feed(&nearest);
  EXPECT_EQ(nearest.pair().left.message_index, 4);
  EXPECT_EQ(nearest.pairs_seen(), 5);
}

// ---------------------------------------------------------------- bags

// A small capture of the rig: three board poses (each moving in for a
// frame, then held three, at 10 Hz, noisy), three still scene frames in
// colour, and a stop-and-go sweep of 5 stops of 2 scans of 21 beams with
// the servo at 50 Hz. Every scan has each kind of invalid range.
struct MiniCapture {
  BagWriteOptions bag;
  bool scan = true;
  double servo_cover = 1.0;  // share of the sweep the servo samples cover
  int odd_image = -1;        // a right image of another size, by frame
  float angle_increment_rad = 0.1f;
  int odd_geometry_scan = -1;  // a scan with another angle_increment
};

constexpr int kMiniPoses = 3;
constexpr int kMiniStops = 5;
constexpr int kMiniScansPerStop = 2;
constexpr int kMiniBeams = 21;
constexpr double kMiniSweepStartS = 3.0;
constexpr double kMiniStopPeriodS = 0.6;  // 2 scans 0.15 s apart + settling

double MiniStopAngle(int j) { return -0.2 + 0.1 * j; }
double MiniScanTime(int j, int r) {
  return kMiniSweepStartS + kMiniStopPeriodS * j + 0.15 * r;
}
// The servo: at stop j from its first scan to 0.3 s after it (its last scan
// ends at 0.25 s), then moving for 0.15 s and settled 0.15 s before the
// next stop's first scan.
double MiniBeta(double t) {
  const int j = std::clamp(
      static_cast<int>(std::floor((t - kMiniSweepStartS) / kMiniStopPeriodS)),
      -1, kMiniStops - 1);
  if (j < 0) return MiniStopAngle(0);
  const double into = t - MiniScanTime(j, 0);
  if (j + 1 >= kMiniStops || into <= 0.3) return MiniStopAngle(j);
  const double w = std::min(1.0, (into - 0.3) / 0.15);
  return MiniStopAngle(j) + w * (MiniStopAngle(j + 1) - MiniStopAngle(j));
}

// The ranges of scan k: beam 0 NaN, 1 +inf, 2 -inf, 3 a 1 mm code, 4 a
// 19 mm code, 5 short (19.9 mm), 6 beyond range_max, 7 negative, the rest
// distances.
std::vector<float> MiniRanges(int k) {
  std::vector<float> r;
  for (int i = 0; i < kMiniBeams; ++i) r.push_back(1.0f + 0.01f * i + 0.1f * k);
  const float inf = std::numeric_limits<float>::infinity();
  r[0] = std::nanf("");
  r[1] = inf;
  r[2] = -inf;
  r[3] = 0.001f;
  r[4] = 0.019f;
  r[5] = 0.0199f;
  r[6] = 6.0f;
  r[7] = -1.0f;
  return r;
}

struct Message {
  int64_t receive_ns;
  std::string topic;
  std::string bytes;
};

MsgHeader Header(uint32_t seq, int64_t stamp_ns, const char* frame) {
  MsgHeader h;
  h.seq = seq;
  h.stamp_ns = stamp_ns;
  h.frame_id = frame;
  return h;
}

ImageMsg ImageOf(const cv::Mat& image, const MsgHeader& header) {
  ImageMsg m;
  m.header = header;
  m.height_px = image.rows;
  m.width_px = image.cols;
  m.encoding = image.channels() == 1 ? "mono8" : "bgr8";
  m.step_bytes = image.cols * image.channels();
  m.data.assign(image.data, image.data + image.total() * image.elemSize());
  return m;
}

void AddImages(const MiniCapture& c, Serialization ser,
               std::vector<Message>* out) {
  int frame = 0;
  double t = 0.0;
  for (int p = 0; p < kMiniPoses; ++p) {
    for (int f = -1; f < 3; ++f, ++frame, t += 0.1) {
      const int x0 = 6 + 14 * p + (f < 0 ? 8 : 0);
      cv::Mat right = Checker(x0 - 3, 1.5, 2 * frame + 1);
      if (frame == c.odd_image) right = cv::Mat(24, 32, CV_8UC1, 128);
      const MsgHeader h = Header(frame, At(t), "cam");
      out->push_back({At(t + 0.01), "/mynteye/left/image_mono",
                      Encode(ImageOf(Checker(x0, 1.5, 2 * frame), h), ser)});
      out->push_back({At(t + 0.01), "/mynteye/right/image_mono",
                      Encode(ImageOf(right, h), ser)});
    }
  }
  for (int f = 0; f < 3; ++f) {
    const double ts = 2.0 + 0.1 * f;
    cv::Mat left, right;
    cv::cvtColor(Checker(20, 0, 0), left, cv::COLOR_GRAY2BGR);
    cv::cvtColor(Checker(16, 0, 0), right, cv::COLOR_GRAY2BGR);
    const MsgHeader h = Header(f, At(ts), "cam");
    out->push_back({At(ts + 0.01), "/mynteye/left/image_color",
                    Encode(ImageOf(left, h), ser)});
    out->push_back({At(ts + 0.01), "/mynteye/right/image_color",
                    Encode(ImageOf(right, h), ser)});
  }
}

void AddSweep(const MiniCapture& c, Serialization ser,
              std::vector<Message>* out) {
  int k = 0;
  for (int j = 0; j < kMiniStops && c.scan; ++j) {
    for (int r = 0; r < kMiniScansPerStop; ++r, ++k) {
      LaserScanMsg m;
      const double t = MiniScanTime(j, r);
      m.header = Header(k, At(t), "laser");
      m.angle_min_rad = -1.0f;
      m.angle_increment_rad =
          k == c.odd_geometry_scan ? 0.05f : c.angle_increment_rad;
      m.angle_max_rad = m.angle_min_rad + 20 * m.angle_increment_rad;
      m.time_increment_s = 0.005f;
      m.scan_time_s = 0.15f;
      m.range_min_m = 0.02f;
      m.range_max_m = 5.6f;
      m.ranges_m = MiniRanges(k);
      out->push_back({At(t + 0.105), "/scan", Encode(m, ser)});
    }
  }
  const double t0 = kMiniSweepStartS - 0.2;
  const double t1 = MiniScanTime(kMiniStops - 1, 1) + 0.3;
  for (int i = 0; t0 + 0.02 * i <= t0 + c.servo_cover * (t1 - t0); ++i) {
    const double t = t0 + 0.02 * i;
    const MsgHeader h = Header(i, At(t), "");
    if (ser == Serialization::kRos1) {
      DynamixelJointStateMsg m;
      m.header = h;
      m.name = "tilt_joint";
      m.current_pos_rad = m.goal_pos_rad = MiniBeta(t);
      out->push_back({At(t + 0.002), "/tilt_controller/state", Encode(m, ser)});
    } else {
      JointStateMsg m;
      m.header = h;
      m.name = {"pan_joint", "tilt_joint"};
      m.position = {0.5, MiniBeta(t)};
      out->push_back(
          {At(t + 0.002), "/dynamixel_workbench/joint_states", Encode(m, ser)});
    }
  }
}

void WriteMiniCapture(const std::string& path, const MiniCapture& c) {
  const Serialization ser = c.bag.MessageSerialization();
  std::vector<Message> messages;
  AddImages(c, ser, &messages);
  AddSweep(c, ser, &messages);
  std::stable_sort(messages.begin(), messages.end(),
                   [](const Message& a, const Message& b) {
                     return a.receive_ns < b.receive_ns;
                   });
  std::unique_ptr<BagWriter> w = CreateBag(path, c.bag);
  std::set<std::string> added;
  for (const Message& m : messages) {
    if (added.insert(m.topic).second) {
      const char* type = "sensor_msgs/Image";
      if (m.topic == "/scan") type = "sensor_msgs/LaserScan";
      if (m.topic == "/tilt_controller/state")
        type = "dynamixel_msgs/JointState";
      if (m.topic == "/dynamixel_workbench/joint_states") {
        type = "sensor_msgs/JointState";
      }
      w->AddTopic(KnownTopicSpec(m.topic, type, ser));
    }
    w->Write(m.topic, m.receive_ns, ByteSpan(m.bytes));
  }
  w->Close();
}

BagWriteOptions Bag(BagFormat format, const char* compression) {
  BagWriteOptions o;
  o.format = format;
  o.compression = compression;
  o.chunk_bytes = 20000;  // several chunks
  return o;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class BagImport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("mmcal_bag_import_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    BallTape tape;
    tape.num_balls = 3;
    tape.distances = {{0, 1, 0.5, 0.001}, {0, 2, 0.6, 0.001}};
    WriteBallDistances(Path("tape.yaml"), tape);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const {
    return (dir_ / name).string();
  }
  BagImportOptions Options(const std::string& bag, const std::string& out) {
    BagImportOptions o;
    o.bags = {bag};
    o.out_dir = Path(out);
    o.target_file = std::string(MMCAL_SOURCE_DIR) +
                    "/configs/targets/chessboard_9x6_40mm.yaml";
    o.ball_distances_file = Path("tape.yaml");
    return o;
  }
  // Only the bag files are left in the folder (nothing written, no
  // staging directory).
  void ExpectNothingWritten() const {
    for (const auto& entry : fs::directory_iterator(dir_)) {
      const std::string name = entry.path().filename().string();
      EXPECT_TRUE(name == "tape.yaml" || name.rfind("c.", 0) == 0 ||
                  name == "c_sqlite")
          << name;
    }
  }
  fs::path dir_;
};

TEST_F(BagImport, AMiniCaptureImportsTheSameFromEveryContainer) {
  struct Case {
    BagFormat format;
    const char* compression;
    Serialization mcap;
    const char* name;
  } cases[] = {
      {BagFormat::kRos1, "none", Serialization::kRos1, "c.bag"},
      {BagFormat::kRos1, "lz4", Serialization::kRos1, "c.lz4.bag"},
      {BagFormat::kMcap, "zstd", Serialization::kCdr, "c.mcap"},
      {BagFormat::kMcap, "", Serialization::kRos1, "c.ros1.mcap"},
      {BagFormat::kRosbag2Sqlite, "", Serialization::kCdr, "c_sqlite"}};
  std::string sweep_bytes, board_bytes, scene_bytes;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    MiniCapture capture;
    capture.bag = Bag(c.format, c.compression);
    capture.bag.mcap_serialization = c.mcap;
    WriteMiniCapture(Path(c.name), capture);
    BagImportOptions o = Options(Path(c.name), std::string("out_") + c.name);
    o.config.servo.joint =
        capture.bag.MessageSerialization() == Serialization::kCdr ? "tilt_joint"
                                                                  : "";
    const BagImportSummary s = ImportBags(o);
    ASSERT_TRUE(s.usable) << s.message;
    EXPECT_EQ(s.board_pairs, kMiniPoses);
    EXPECT_EQ(s.sweep_scans, kMiniStops * kMiniScansPerStop);
    EXPECT_NEAR(s.scene_time_s, 2.1, 0.11);
    const std::map<std::string, int64_t>& n = s.provenance.counts;
    EXPECT_EQ(n.at("stops"), kMiniStops);
    EXPECT_EQ(n.at("moving_scans"), 0);
    EXPECT_EQ(n.at("ranges_nan"), 10);
    EXPECT_EQ(n.at("ranges_plus_inf"), 10);
    EXPECT_EQ(n.at("ranges_minus_inf"), 10);
    EXPECT_EQ(n.at("ranges_codes"), 20);
    EXPECT_EQ(n.at("ranges_short"), 10);
    EXPECT_EQ(n.at("ranges_above_max"), 10);
    EXPECT_EQ(n.at("ranges_negative"), 10);
    EXPECT_EQ(n.at("ranges_valid"), 130);
    EXPECT_EQ(n.at("board_unpaired_frames"), 0);

    // The dataset reads back; the sweep's angles are the stops'.
    const Dataset d = ReadDatasetLayout(o.out_dir);
    EXPECT_EQ(d.info.board_pairs, kMiniPoses);
    EXPECT_FALSE(d.info.truth);
    ASSERT_TRUE(d.info.provenance.has_value());
    EXPECT_EQ(d.info.provenance->topics.at("scan"), "/scan");
    EXPECT_EQ(d.info.provenance->bags.at(0).format, BagFormatName(c.format));
    EXPECT_THAT(ReadAll(d.dataset_file), HasSubstr("format_version: 2"));
    const Sweep sweep = ReadSweep(d.sweep_file);
    ASSERT_EQ(sweep.scans.size(), 10u);
    for (int k = 0; k < 10; ++k) {
      const SweepScan& scan = sweep.scans[k];
      EXPECT_EQ(scan.servo_angle_start_rad, MiniStopAngle(k / 2)) << k;
      EXPECT_EQ(scan.servo_angle_end_rad, MiniStopAngle(k / 2)) << k;
      EXPECT_NEAR(scan.timestamp_s, MiniScanTime(k / 2, k % 2) - 3.0, 1e-9);
      const std::vector<float> sent = MiniRanges(k);
      const float expected[8] = {0.0f,   0.0f,   0.019f, 0.001f,
                                 0.019f, 0.019f, 0.0f,   0.0f};
      for (int i = 0; i < kMiniBeams; ++i) {
        EXPECT_EQ(scan.ranges_m[i], i < 8 ? expected[i] : sent[i]) << k << i;
      }
    }
    EXPECT_NEAR(sweep.scan_time_s, 0.005 * 2 * M_PI / 0.1, 1e-6);
    // The same files whatever the container.
    const std::string board = ReadAll(d.board_left_images[1]);
    const std::string scene = ReadAll(d.scene_right_image);
    const std::string swept = ReadAll(d.sweep_file);
    if (sweep_bytes.empty()) {
      sweep_bytes = swept;
      board_bytes = board;
      scene_bytes = scene;
    }
    EXPECT_EQ(swept, sweep_bytes);
    EXPECT_EQ(board, board_bytes);
    EXPECT_EQ(scene, scene_bytes);
    EXPECT_EQ(ReadAll(d.target_file), ReadAll(o.target_file));
  }
}

TEST_F(BagImport, BadBagsNameTheFileTheTopicAndWhatWasExpected) {
  const auto import_error = [&](const MiniCapture& c, const std::string& name,
                                const std::function<void(std::string*)>& edit) {
    WriteMiniCapture(Path(name), c);
    if (edit) {
      std::string bytes = ReadAll(Path(name));
      edit(&bytes);
      std::ofstream(Path(name), std::ios::binary) << bytes;
    }
    return ErrorOf([&] { ImportBags(Options(Path(name), "out")); });
  };
  MiniCapture plain;
  plain.bag = Bag(BagFormat::kRos1, "none");

  // A truncated bag: the cut's record and offset.
  std::string m = import_error(
      plain, "c.cut.bag", [](std::string* b) { b->resize(b->size() / 2); });
  EXPECT_THAT(m, AllOf(HasSubstr(Path("c.cut.bag")), HasSubstr("at offset"),
                       HasSubstr("truncated")));

  // No scan topic.
  MiniCapture no_scan = plain;
  no_scan.scan = false;
  m = import_error(no_scan, "c.noscan.bag", nullptr);
  EXPECT_THAT(m,
              AllOf(HasSubstr(Path("c.noscan.bag")), HasSubstr("'topics.scan'"),
                    HasSubstr("sensor_msgs/LaserScan"),
                    HasSubstr("/tilt_controller/state (dynamixel_msgs")));

  // The servo over the first half of the sweep only.
  MiniCapture half = plain;
  half.servo_cover = 0.5;
  m = import_error(half, "c.half.bag", nullptr);
  EXPECT_THAT(
      m,
      AllOf(HasSubstr(Path("c.half.bag") + ": topic '/tilt_controller/state'"),
            HasSubstr("'servo samples'"), HasSubstr("of the sweep's 10 scans"),
            HasSubstr("never extrapolated")));

  // A right image of another size.
  MiniCapture sizes = plain;
  sizes.odd_image = 5;
  m = import_error(sizes, "c.sizes.bag", nullptr);
  EXPECT_THAT(m, AllOf(HasSubstr(Path("c.sizes.bag") +
                                 ": topic '/mynteye/right/image_mono' "
                                 "message 5"),
                       HasSubstr("'image size'"), HasSubstr("64x48 like"),
                       HasSubstr("got 32x24")));

  // A scan of another beam geometry.
  MiniCapture geometry = plain;
  geometry.odd_geometry_scan = 4;
  m = import_error(geometry, "c.geometry.bag", nullptr);
  EXPECT_THAT(
      m,
      AllOf(HasSubstr(Path("c.geometry.bag") + ": topic '/scan' message 4"),
            HasSubstr("'angle_increment'"), HasSubstr("the beam geometry of")));

  // A corrupt lz4 chunk: bytes in the middle of the first chunk's data.
  MiniCapture lz4 = plain;
  lz4.bag = Bag(BagFormat::kRos1, "lz4");
  m = import_error(lz4, "c.corrupt.bag", [](std::string* b) {
    const size_t chunk = 13 + 4104;
    uint32_t header;
    std::memcpy(&header, b->data() + chunk, 4);
    const size_t data = chunk + 4 + header + 4;
    uint32_t length;
    std::memcpy(&length, b->data() + data - 4, 4);
    for (size_t k = 0; k < 4; ++k) {
      (*b)[data + length / 2 + k] =
          static_cast<char>(~(*b)[data + length / 2 + k]);
    }
  });
  EXPECT_THAT(m, AllOf(HasSubstr(Path("c.corrupt.bag")),
                       HasSubstr("chunk record at offset 4117"),
                       HasSubstr("'lz4 data'")));
  ExpectNothingWritten();
}

TEST_F(BagImport, AnOutputThatIsNotADatasetIsRefusedBeforeReading) {
  MiniCapture c;
  c.bag = Bag(BagFormat::kRos1, "none");
  WriteMiniCapture(Path("c.bag"), c);
  fs::create_directories(Path("busy"));
  std::ofstream(Path("busy/notes.txt")) << "mine\n";
  EXPECT_THAT(ErrorOf([&] { ImportBags(Options(Path("c.bag"), "busy")); }),
              HasSubstr("it holds files and no dataset.yaml"));
  EXPECT_TRUE(fs::exists(Path("busy/notes.txt")));
}

// A capture written by python3-rosbag (scripts/rosbag_fixture.py capture)
// with the drivers' types and topics: urg_node's NaN and 19 mm codes,
// hokuyo_node's +inf, -inf and NaN, dynamixel_motor's
// dynamixel_msgs/JointState; the numbers are the script's CAPTURE_*.
TEST_F(BagImport, ACaptureRosbagWritesImports) {
  const std::string python = "/usr/bin/python3";
  if (::access(python.c_str(), X_OK) != 0) GTEST_SKIP() << python;
  for (const char* driver : {"urg", "hokuyo"}) {
    SCOPED_TRACE(driver);
    const std::string bag = Path(std::string("c.") + driver + ".bag");
    const std::string command = python + " " + MMCAL_SOURCE_DIR +
                                "/scripts/rosbag_fixture.py capture " + bag +
                                " " + driver + " > " + Path("script.log") +
                                " 2>&1";
    const int status = std::system(command.c_str());
    ASSERT_TRUE(WIFEXITED(status));
    if (WEXITSTATUS(status) == 77) {
      GTEST_SKIP() << "python3-rosbag: " << ReadAll(Path("script.log"));
    }
    ASSERT_EQ(WEXITSTATUS(status), 0) << ReadAll(Path("script.log"));
    fs::remove(Path("script.log"));
    const BagImportOptions o = Options(bag, std::string("out_") + driver);
    const BagImportSummary s = ImportBags(o);
    ASSERT_TRUE(s.usable) << s.message;
    EXPECT_EQ(s.board_pairs, 3);
    EXPECT_EQ(s.sweep_scans, 10);
    const std::map<std::string, int64_t>& n = s.provenance.counts;
    EXPECT_EQ(n.at("stops"), 5);
    EXPECT_EQ(n.at("camera_info_messages"), 3);
    const bool urg = std::string(driver) == "urg";
    EXPECT_EQ(n.at("ranges_nan"), 140);
    EXPECT_EQ(n.at("ranges_codes"), urg ? 140 : 0);
    EXPECT_EQ(n.at("ranges_plus_inf"), urg ? 0 : 140);
    EXPECT_EQ(n.at("ranges_minus_inf"), urg ? 0 : 140);
    EXPECT_EQ(n.at("ranges_valid"), urg ? 10 * (682 - 28) : 10 * (682 - 42));
    EXPECT_EQ(s.provenance.topics.at("servo"), "/tilt_controller/state");
    EXPECT_EQ(s.provenance.servo.at("type"), "dynamixel_msgs/JointState");
    const Dataset d = ReadDatasetLayout(o.out_dir);
    const Sweep sweep = ReadSweep(d.sweep_file);
    ASSERT_EQ(sweep.scans.size(), 10u);
    const double two_pi = 2 * M_PI;
    for (size_t k = 0; k < sweep.scans.size(); ++k) {
      const SweepScan& scan = sweep.scans[k];
      ASSERT_EQ(scan.ranges_m.size(), 682u);
      EXPECT_EQ(scan.angle_min_rad, static_cast<float>(-340 * two_pi / 1024));
      EXPECT_EQ(scan.angle_increment_rad, static_cast<float>(two_pi / 1024));
      EXPECT_EQ(scan.servo_angle_start_rad, -0.2 + 0.1 * (k / 2)) << k;
      EXPECT_EQ(scan.servo_angle_end_rad, scan.servo_angle_start_rad);
      EXPECT_EQ(scan.ranges_m[0], 0.0f);                // NaN or +inf: no echo
      EXPECT_EQ(scan.ranges_m[1], ErrorCodeRange(19));  // 19 mm or -inf
      EXPECT_NEAR(scan.ranges_m[2], urg ? 1.502 + 0.01 * k : 0.0, 1e-6);
    }
    // The mirror's period from time_increment (0.1 s / 1024 a step).
    EXPECT_NEAR(sweep.scan_time_s, 0.1, 1e-6);
    cv::Mat board = cv::imread(d.board_left_images[2], cv::IMREAD_UNCHANGED);
    ASSERT_EQ(board.type(), CV_8UC1);
    EXPECT_EQ(MeanAbsDiff(board, Checker(34, 0, 0)), 0.0);
    cv::Mat scene = cv::imread(d.scene_left_image, cv::IMREAD_UNCHANGED);
    ASSERT_EQ(scene.type(), CV_8UC3);
  }
}

}  // namespace
}  // namespace mmcal
