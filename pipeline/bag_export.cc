// A dataset as a ROS bag with the rig's topics (bag_export.h).
#include "pipeline/bag_export.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <sstream>
#include <vector>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/bag/messages.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"
#include "calib/lidar/lidar_model.h"
#include "calib/lidar/sweep.h"
#include "datasets/dataset_io.h"
#include "datasets/truth.h"
#include "pipeline/bag_info.h"

namespace mmcal {
namespace {

constexpr char kScanTopic[] = "/scan";
constexpr char kDynamixelTopic[] = "/tilt_controller/state";
constexpr char kJointStateTopic[] = "/dynamixel_workbench/joint_states";
constexpr char kJointName[] = "tilt_joint";
constexpr char kLeftMono[] = "/mynteye/left/image_mono";
constexpr char kRightMono[] = "/mynteye/right/image_mono";
constexpr char kLeftColour[] = "/mynteye/left/image_color";
constexpr char kRightColour[] = "/mynteye/right/image_color";
constexpr char kLeftInfo[] = "/mynteye/left/camera_info";
constexpr char kRightInfo[] = "/mynteye/right/camera_info";
// Pixels a moving board frame is slid sideways by, per frame still to go.
constexpr int kMoveShiftPx = 24;
// Seconds between the phases, and of servo samples beyond the sweep.
constexpr double kPhaseGapS = 1.0;
constexpr double kServoMarginS = 0.5;
// Receive time after the stamp (after the last beam for a scan), seconds.
constexpr double kScanLatencyS = 0.005;
constexpr double kServoLatencyS = 0.002;
constexpr double kImageLatencyS = 0.015;

int64_t Ns(double s) { return std::llround(s * 1e9); }

// The servo's angle over time: piecewise linear through knots.
struct Knot {
  double t_s;
  double beta_rad;
};

double AngleAt(const std::vector<Knot>& knots, double t_s) {
  if (t_s <= knots.front().t_s) return knots.front().beta_rad;
  if (t_s >= knots.back().t_s) return knots.back().beta_rad;
  const auto it =
      std::upper_bound(knots.begin(), knots.end(), t_s,
                       [](double t, const Knot& k) { return t < k.t_s; });
  const Knot& b = *it;
  const Knot& a = *(it - 1);
  if (b.t_s == a.t_s) return b.beta_rad;
  return a.beta_rad +
         (t_s - a.t_s) / (b.t_s - a.t_s) * (b.beta_rad - a.beta_rad);
}

// A part of the sweep where the servo holds (a stop) or turns (a run of
// moving scans, on its least-squares line).
struct Segment {
  double start_s = 0, end_s = 0;   // first beam of its first scan, last beam
                                   // of its last
  double beta0_rad = 0, rate = 0;  // beta = beta0 + rate * (t - start_s)
  bool moving = false;
  double At(double t_s) const { return beta0_rad + rate * (t_s - start_s); }
};

// The segments of a sweep whose scan k starts at t0 + timestamp_k.
std::vector<Segment> SweepSegments(const Sweep& sweep, double t0_s) {
  const int n = sweep.NumBeams();
  const double dt =
      sweep.scan_time_s * sweep.scans.front().angle_increment_rad / (2 * M_PI);
  const double first_ts = sweep.scans.front().timestamp_s;
  std::vector<Segment> segments;
  for (size_t k = 0; k < sweep.scans.size();) {
    const SweepScan& s = sweep.scans[k];
    const bool moving = s.servo_angle_start_rad != s.servo_angle_end_rad;
    size_t j = k;
    while (j + 1 < sweep.scans.size()) {
      const SweepScan& next = sweep.scans[j + 1];
      const bool next_moving =
          next.servo_angle_start_rad != next.servo_angle_end_rad;
      if (next_moving != moving) break;
      if (!moving && next.servo_angle_start_rad != s.servo_angle_start_rad) {
        break;
      }
      ++j;
    }
    Segment seg;
    seg.moving = moving;
    seg.start_s = t0_s + s.timestamp_s - first_ts;
    seg.end_s = t0_s + sweep.scans[j].timestamp_s - first_ts + (n - 1) * dt;
    if (!moving) {
      seg.beta0_rad = s.servo_angle_start_rad;
    } else {
      // Least squares beta = a + b (t - start) over both ends of each scan.
      double st = 0, sb = 0, stt = 0, stb = 0;
      int m = 0;
      for (size_t i = k; i <= j; ++i) {
        const double ta = sweep.scans[i].timestamp_s - s.timestamp_s;
        for (const auto& [t, b] :
             {std::pair<double, double>{ta,
                                        sweep.scans[i].servo_angle_start_rad},
              {ta + (n - 1) * dt, sweep.scans[i].servo_angle_end_rad}}) {
          st += t;
          sb += b;
          stt += t * t;
          stb += t * b;
          ++m;
        }
      }
      const double denom = m * stt - st * st;
      seg.rate = denom > 0 ? (m * stb - st * sb) / denom : 0.0;
      seg.beta0_rad = (sb - seg.rate * st) / m;
    }
    segments.push_back(seg);
    k = j + 1;
  }
  return segments;
}

// The knots of the servo's motion over the segments (see bag_export.h).
std::vector<Knot> ServoKnots(const std::vector<Segment>& segments) {
  std::vector<Knot> knots;
  const Segment& first = segments.front();
  knots.push_back(
      {first.start_s - kServoMarginS,
       first.At(first.moving ? first.start_s - kServoMarginS : first.start_s)});
  for (size_t i = 0; i < segments.size(); ++i) {
    const Segment& s = segments[i];
    knots.push_back({s.start_s, s.At(s.start_s)});
    knots.push_back({s.end_s, s.At(s.end_s)});
    if (i + 1 < segments.size()) {
      // Move in the first half of the gap, then settle.
      const Segment& next = segments[i + 1];
      const double mid = 0.5 * (s.end_s + next.start_s);
      knots.push_back({mid, next.At(next.start_s)});
    }
  }
  const Segment& last = segments.back();
  knots.push_back(
      {last.end_s + kServoMarginS,
       last.At(last.moving ? last.end_s + kServoMarginS : last.end_s)});
  return knots;
}

MsgHeader Header(uint32_t seq, int64_t stamp_ns, const char* frame) {
  MsgHeader h;
  h.seq = seq;
  h.stamp_ns = stamp_ns;
  h.frame_id = frame;
  return h;
}

ImageMsg ImageOf(const cv::Mat& image, MsgHeader header) {
  ImageMsg m;
  m.header = std::move(header);
  m.height_px = static_cast<uint32_t>(image.rows);
  m.width_px = static_cast<uint32_t>(image.cols);
  m.encoding = image.channels() == 1 ? "mono8" : "bgr8";
  m.step_bytes = static_cast<uint32_t>(image.cols * image.channels());
  m.data.resize(static_cast<size_t>(m.step_bytes) * m.height_px);
  for (int r = 0; r < image.rows; ++r) {
    std::memcpy(m.data.data() + static_cast<size_t>(r) * m.step_bytes,
                image.ptr(r), m.step_bytes);
  }
  return m;
}

CameraInfoMsg InfoOf(const CameraIntrinsics& c, MsgHeader header) {
  CameraInfoMsg m;
  m.header = std::move(header);
  m.width_px = static_cast<uint32_t>(c.width);
  m.height_px = static_cast<uint32_t>(c.height);
  m.distortion_model = "plumb_bob";
  const std::array<double, 5> d = c.Distortion();
  m.d.assign(d.begin(), d.end());
  m.k = {c.fx(), 0, c.cx(), 0, c.fy(), c.cy(), 0, 0, 1};
  m.r = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.p = {c.fx(), 0, c.cx(), 0, 0, c.fy(), c.cy(), 0, 0, 0, 1, 0};
  return m;
}

cv::Mat ReadImage(const std::string& path, bool colour) {
  cv::Mat image =
      cv::imread(path, colour ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
  if (image.empty() || image.depth() != CV_8U) {
    throw InputError(path, "image",
                     colour ? "an 8-bit colour image" : "an 8-bit grey image",
                     "a file OpenCV cannot read as one");
  }
  return image;
}

class Exporter {
 public:
  explicit Exporter(const BagExportOptions& o) : o_(o) {}
  BagExportSummary Run();

 private:
  void Progress(const std::string& line) const {
    if (o_.progress) o_.progress(line);
  }
  // A time t_s after the start, ns since the epoch.
  int64_t StampNs(double t_s) const { return start_ns_ + Ns(t_s); }
  void AddTopics();
  void Write(const std::string& topic, double receive_s,
             const std::string& bytes) {
    writer_->Write(topic, StampNs(receive_s), ByteSpan(bytes));
    ++summary_.messages[topic];
  }
  void WriteFrame(const cv::Mat& left, const cv::Mat& right, bool colour,
                  double t_s);
  double WriteBoards(double t_s);
  double WriteScene(double t_s);
  void WriteSweepPhase(const Sweep& sweep, double t0_s);
  void WriteServoSample(double true_t_s, double beta_rad, double rate);

  const BagExportOptions& o_;
  int64_t start_ns_ = 0;
  Dataset dataset_;
  Serialization ser_ = Serialization::kRos1;
  bool dynamixel_ = true;
  std::optional<StereoRig> cameras_;  // from truth.yaml
  std::unique_ptr<BagWriter> writer_;
  std::map<std::string, uint32_t> seq_;
  int servo_counts_per_turn_ = 4096;
  BagExportSummary summary_;
};

void Exporter::AddTopics() {
  const auto add = [&](const char* topic, const char* type) {
    writer_->AddTopic(KnownTopicSpec(topic, type, ser_));
  };
  add(kScanTopic, "sensor_msgs/LaserScan");
  if (dynamixel_) {
    add(kDynamixelTopic, "dynamixel_msgs/JointState");
  } else {
    add(kJointStateTopic, "sensor_msgs/JointState");
  }
  if (dataset_.info.board_pairs > 0) {
    add(kLeftMono, "sensor_msgs/Image");
    add(kRightMono, "sensor_msgs/Image");
  }
  add(kLeftColour, "sensor_msgs/Image");
  add(kRightColour, "sensor_msgs/Image");
  if (cameras_) {
    add(kLeftInfo, "sensor_msgs/CameraInfo");
    add(kRightInfo, "sensor_msgs/CameraInfo");
  }
}

void Exporter::WriteFrame(const cv::Mat& left, const cv::Mat& right,
                          bool colour, double t_s) {
  const int64_t stamp = StampNs(t_s);
  const char* topics[2] = {colour ? kLeftColour : kLeftMono,
                           colour ? kRightColour : kRightMono};
  const char* frames[2] = {"mynteye_left_frame", "mynteye_right_frame"};
  const char* infos[2] = {kLeftInfo, kRightInfo};
  for (int side = 0; side < 2; ++side) {
    const ImageMsg m =
        ImageOf(side == 0 ? left : right,
                Header(seq_[topics[side]]++, stamp, frames[side]));
    Write(topics[side], t_s + kImageLatencyS, Encode(m, ser_));
    if (cameras_) {
      const CameraIntrinsics& c = side == 0 ? cameras_->left : cameras_->right;
      Write(infos[side], t_s + kImageLatencyS,
            Encode(InfoOf(c, Header(seq_[infos[side]]++, stamp, frames[side])),
                   ser_));
    }
  }
}

double Exporter::WriteBoards(double t_s) {
  const double period = 1.0 / o_.camera_rate_hz;
  for (int i = 0; i < dataset_.info.board_pairs; ++i) {
    const cv::Mat left = ReadImage(dataset_.board_left_images[i], false);
    const cv::Mat right = ReadImage(dataset_.board_right_images[i], false);
    for (int m = 0; m < o_.move_frames; ++m) {
      // The pose sliding into place: its images moved sideways.
      const double shift = kMoveShiftPx * (o_.move_frames - m);
      const cv::Mat move = (cv::Mat_<double>(2, 3) << 1, 0, shift, 0, 1, 0);
      cv::Mat l, r;
      cv::warpAffine(left, l, move, left.size(), cv::INTER_NEAREST,
                     cv::BORDER_REPLICATE);
      cv::warpAffine(right, r, move, right.size(), cv::INTER_NEAREST,
                     cv::BORDER_REPLICATE);
      WriteFrame(l, r, false, t_s);
      t_s += period;
    }
    for (int h = 0; h < o_.hold_frames; ++h) {
      WriteFrame(left, right, false, t_s);
      t_s += period;
    }
  }
  return t_s;
}

double Exporter::WriteScene(double t_s) {
  const cv::Mat left = ReadImage(dataset_.scene_left_image, true);
  const cv::Mat right = ReadImage(dataset_.scene_right_image, true);
  for (int f = 0; f < o_.scene_frames; ++f) {
    WriteFrame(left, right, true, t_s);
    t_s += 1.0 / o_.camera_rate_hz;
  }
  return t_s;
}

void Exporter::WriteServoSample(double true_t_s, double beta_rad, double rate) {
  const ServoSpec servo{servo_counts_per_turn_};
  const double beta = o_.servo_quantise
                          ? servo.CountsToRad(servo.RadToCounts(beta_rad))
                          : beta_rad;
  const int64_t stamp = StampNs(true_t_s) + Ns(o_.servo_stamp_offset_s);
  const double receive_s = true_t_s + kServoLatencyS;
  if (dynamixel_) {
    DynamixelJointStateMsg m;
    m.header = Header(seq_[kDynamixelTopic]++, stamp, "");
    m.name = kJointName;
    m.motor_ids = {1};
    m.motor_temps = {40};
    m.goal_pos_rad = beta;
    m.current_pos_rad = beta;
    m.velocity_rad_s = rate;
    m.is_moving = rate != 0.0;
    Write(kDynamixelTopic, receive_s, Encode(m, ser_));
  } else {
    JointStateMsg m;
    m.header = Header(seq_[kJointStateTopic]++, stamp, "");
    m.name = {kJointName};
    m.position = {beta};
    m.velocity = {rate};
    Write(kJointStateTopic, receive_s, Encode(m, ser_));
  }
}

void Exporter::WriteSweepPhase(const Sweep& sweep, double t0_s) {
  const std::vector<Knot> knots = ServoKnots(SweepSegments(sweep, t0_s));
  const int n = sweep.NumBeams();
  const double dt =
      sweep.scan_time_s * sweep.scans.front().angle_increment_rad / (2 * M_PI);
  const double first_ts = sweep.scans.front().timestamp_s;
  const double servo_period = 1.0 / o_.servo_rate_hz;
  std::mt19937_64 rng(o_.seed);
  std::uniform_real_distribution<double> jitter(-o_.servo_jitter_s,
                                                o_.servo_jitter_s);
  int64_t sample = 0;
  double next_t = knots.front().t_s + o_.servo_phase_s + jitter(rng);
  const auto write_samples_until = [&](double receive_s) {
    while (next_t <= knots.back().t_s && next_t + kServoLatencyS <= receive_s) {
      const double t = next_t;
      const double rate = (AngleAt(knots, t + 1e-3) - AngleAt(knots, t)) / 1e-3;
      WriteServoSample(t, AngleAt(knots, t), rate);
      ++sample;
      next_t = knots.front().t_s + o_.servo_phase_s + sample * servo_period +
               jitter(rng);
    }
  };
  for (const SweepScan& s : sweep.scans) {
    const double t_s = t0_s + s.timestamp_s - first_ts;
    const double receive_s = t_s + (n - 1) * dt + kScanLatencyS;
    write_samples_until(receive_s);
    LaserScanMsg m;
    m.header = Header(seq_[kScanTopic]++, StampNs(t_s), "laser");
    m.angle_min_rad = static_cast<float>(s.angle_min_rad);
    m.angle_increment_rad = static_cast<float>(s.angle_increment_rad);
    m.angle_max_rad =
        static_cast<float>(s.angle_min_rad + (n - 1) * s.angle_increment_rad);
    m.time_increment_s = static_cast<float>(dt);
    m.scan_time_s = static_cast<float>(sweep.scan_time_s);
    m.range_min_m = static_cast<float>(sweep.range_min_m);
    m.range_max_m = static_cast<float>(sweep.range_max_m);
    m.ranges_m = s.ranges_m;
    for (float& r : m.ranges_m) {
      // urg_node: code 0 as NaN, the other codes as their millimetres.
      if (r == ErrorCodeRange(kErrorNoEchoMm)) {
        r = std::numeric_limits<float>::quiet_NaN();
      }
    }
    Write(kScanTopic, receive_s, Encode(m, ser_));
  }
  write_samples_until(std::numeric_limits<double>::infinity());
}

BagExportSummary Exporter::Run() {
  const SteadyTime start = Now();
  start_ns_ = Ns(o_.start_time_s);
  dataset_ = ReadDatasetLayout(o_.dataset_dir);
  const Sweep sweep = ReadSweep(dataset_.sweep_file);
  servo_counts_per_turn_ = sweep.servo_counts_per_turn;
  if (!dataset_.truth_file.empty()) {
    cameras_ = ReadTruth(dataset_.truth_file).rig.stereo;
  }
  ser_ = o_.bag.MessageSerialization();
  dynamixel_ = o_.servo_message == "dynamixel" ||
               (o_.servo_message == "auto" && ser_ == Serialization::kRos1);
  writer_ = CreateBag(o_.out_path, o_.bag);
  AddTopics();
  double t_s = WriteBoards(0.0);
  Progress("[1/3] board phase: " + std::to_string(dataset_.info.board_pairs) +
           " poses, " + std::to_string(seq_[kLeftMono]) +
           " frames a camera, to " + std::to_string(t_s) + " s");
  t_s = WriteScene(t_s + kPhaseGapS);
  Progress("[2/3] scene: " + std::to_string(o_.scene_frames) + " frames, to " +
           std::to_string(t_s) + " s");
  summary_.sweep_start_s = t_s + kPhaseGapS + kServoMarginS;
  WriteSweepPhase(sweep, summary_.sweep_start_s);
  writer_->Close();
  summary_.bytes = BagBytes(o_.out_path);
  summary_.seconds = SecondsSince(start);
  Progress(
      "[3/3] sweep: " + std::to_string(seq_[kScanTopic]) + " scans, " +
      std::to_string(seq_[dynamixel_ ? kDynamixelTopic : kJointStateTopic]) +
      " servo samples; " + o_.out_path);
  return summary_;
}

}  // namespace

bool BagExportOptions::Check(std::string* why) const {
  std::string bag_why;
  std::ostringstream s;
  if (dataset_dir.empty() || out_path.empty()) {
    s << "a dataset and an output bag";
  } else if (!bag.Check(&bag_why)) {
    s << bag_why;
  } else if (!(start_time_s >= 0 && start_time_s < 4e9)) {
    s << "start_time_s must be in [0, 4e9) s";
  } else if (!(camera_rate_hz > 0 && camera_rate_hz <= 1000)) {
    s << "camera_rate_hz must be in (0, 1000]";
  } else if (move_frames < 0 || move_frames > 100 || hold_frames < 1 ||
             hold_frames > 1000 || scene_frames < 1 || scene_frames > 1000) {
    s << "move_frames in [0, 100], hold_frames and scene_frames in [1, 1000]";
  } else if (!(servo_rate_hz >= 50 && servo_rate_hz <= 10000)) {
    s << "servo_rate_hz must be in [50, 10000]";
  } else if (!(servo_phase_s >= 0 && servo_phase_s < 1 / servo_rate_hz)) {
    s << "servo_phase_s must be in [0, 1 / servo_rate_hz)";
  } else if (!(servo_jitter_s >= 0 && servo_jitter_s < 0.5 / servo_rate_hz)) {
    s << "servo_jitter_s must be in [0, 0.5 / servo_rate_hz)";
  } else if (!(std::abs(servo_stamp_offset_s) <= 10)) {
    s << "servo_stamp_offset_s must be in [-10, 10] s";
  } else if (servo_message != "auto" && servo_message != "dynamixel" &&
             servo_message != "joint_state") {
    s << "servo_message must be auto, dynamixel or joint_state";
  } else if (servo_message == "dynamixel" &&
             bag.MessageSerialization() != Serialization::kRos1) {
    s << "dynamixel_msgs/JointState has no ROS 2 (CDR) form";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

BagExportSummary ExportDatasetAsBag(const BagExportOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  return Exporter(options).Run();
}

}  // namespace mmcal
