// `mmcal import`: bags to a dataset (bag_import.h).
#include "pipeline/bag_import.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>
#include <utility>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/bag/messages.h"
#include "calib/camera/target.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"
#include "calib/io/yaml_util.h"
#include "calib/lidar/lidar_model.h"
#include "datasets/reference_cloud.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

constexpr char kImportTool[] = "mmcal import 0.1.0";
// Camera frames a camera may hold waiting for the other's.
constexpr size_t kMaxPairerQueue = 16;
// Servo samples kept beyond the sweep window, seconds.
constexpr double kServoWindowMarginS = 2.0;

std::string Fixed(double v, int digits) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*f", digits, v);
  return text;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw InputError(path + ": cannot read file");
  return s.str();
}

// One topic a role reads, in one bag.
struct BagTopic {
  std::string type;  // ROS 1 spelling
  Serialization serialization = Serialization::kRos1;
};

// The types each role accepts.
bool RoleAcceptsType(TopicRole role, const std::string& type) {
  switch (role) {
    case TopicRole::kScan:
      return type == "sensor_msgs/LaserScan";
    case TopicRole::kServo:
      return type == "dynamixel_msgs/JointState" ||
             type == "sensor_msgs/JointState" || type == "std_msgs/Float64";
    case TopicRole::kLeft:
    case TopicRole::kRight:
    case TopicRole::kLeftColour:
    case TopicRole::kRightColour:
      return type == "sensor_msgs/Image";
    case TopicRole::kLeftCameraInfo:
    case TopicRole::kRightCameraInfo:
      return type == "sensor_msgs/CameraInfo";
    case TopicRole::kNone:
      break;
  }
  return false;
}

const char* RoleExpectation(TopicRole role) {
  switch (role) {
    case TopicRole::kScan:
      return "a sensor_msgs/LaserScan topic (the lidar; urg_node and "
             "hokuyo_node publish /scan)";
    case TopicRole::kServo:
      return "a dynamixel_msgs/JointState (dynamixel_motor: "
             "/tilt_controller/state), sensor_msgs/JointState "
             "(dynamixel_workbench) or std_msgs/Float64 topic (the servo)";
    default:
      return "a sensor_msgs/Image or sensor_msgs/CameraInfo topic";
  }
}

// An 8-bit image of a message: grey or BGR as asked. Returns an empty Mat
// for an image ImageProblem refuses (the caller reports it).
cv::Mat ImageToMat(const ImageMsg& m, bool colour) {
  const int h = static_cast<int>(m.height_px), w = static_cast<int>(m.width_px);
  uint8_t* data = const_cast<uint8_t*>(m.data.data());
  cv::Mat out;
  if (m.encoding == "mono8") {
    out = cv::Mat(h, w, CV_8UC1, data, m.step_bytes).clone();
  } else if (m.encoding == "mono16") {
    cv::Mat wide = cv::Mat(h, w, CV_16UC1, data, m.step_bytes).clone();
    if (m.is_bigendian) {
      for (int r = 0; r < h; ++r) {
        uint16_t* row = wide.ptr<uint16_t>(r);
        for (int c = 0; c < w; ++c) {
          row[c] = static_cast<uint16_t>((row[c] >> 8) | (row[c] << 8));
        }
      }
    }
    wide.convertTo(out, CV_8U, 1.0 / 256.0);
  } else if (m.encoding == "bgr8") {
    out = cv::Mat(h, w, CV_8UC3, data, m.step_bytes).clone();
  } else if (m.encoding == "rgb8") {
    cv::cvtColor(cv::Mat(h, w, CV_8UC3, data, m.step_bytes), out,
                 cv::COLOR_RGB2BGR);
  } else {
    return cv::Mat();
  }
  if (colour && out.channels() == 1) {
    cv::Mat bgr;
    cv::cvtColor(out, bgr, cv::COLOR_GRAY2BGR);
    return bgr;
  }
  if (!colour && out.channels() == 3) return GreyOf(out);
  return out;
}

void WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", image, bytes)) {
    throw InputError(path + ": cannot encode the PNG image");
  }
  WriteFileAtomically(path, std::string(bytes.begin(), bytes.end()));
}

class Importer {
 public:
  explicit Importer(const BagImportOptions& options)
      : options_(options), config_(options.config) {}
  BagImportSummary Run();

 private:
  void Progress(const std::string& line) const {
    if (options_.progress) options_.progress(line);
  }
  std::string Where(size_t bag, const std::string& topic) const {
    return options_.bags[bag] + ": topic '" + topic + "'";
  }
  double RelativeS(int64_t t_ns) const {
    return (t_ns - bags_start_ns_) * 1e-9;
  }
  void OpenBags();
  void ResolveRoles();
  void ReadInputFiles();
  void ReadMessages();
  void OnMessage(size_t bag, const std::string& topic, int64_t receive_ns,
                 ByteSpan data);
  void OnScan(size_t bag, const std::string& topic, int64_t receive_ns,
              ByteSpan data, int index);
  void OnServo(size_t bag, const std::string& topic, int64_t receive_ns,
               ByteSpan data, int index);
  void OnImage(size_t bag, const std::string& topic, TopicRole role,
               int64_t receive_ns, ByteSpan data, int index);
  void CheckGeometry(const LaserScanMsg& m, const std::string& where,
                     int index);
  void WriteBoardPair(const StereoFrame& pair);
  void FinishDataset(const Sweep& sweep, int64_t sweep_origin_ns,
                     const SweepAssemblyCounts& sweep_counts,
                     BagImportSummary* summary);
  DatasetProvenance Provenance(int64_t sweep_origin_ns,
                               const SweepAssemblyCounts& sweep_counts) const;

  const BagImportOptions& options_;
  const BagImportConfig& config_;
  std::string staging_;
  std::vector<std::unique_ptr<BagReader>> readers_;
  std::vector<size_t> order_;  // bag indices by their first message
  std::vector<std::map<std::string, BagTopic>> bag_topics_;  // per bag
  std::vector<TopicInfo> all_topics_;                        // merged
  int64_t bags_start_ns_ = 0, bags_end_ns_ = 0;
  uint64_t bag_bytes_ = 0, role_messages_ = 0;
  std::map<TopicRole, std::string> roles_;
  std::map<std::string, std::vector<TopicRole>> topic_roles_;
  bool boards_ = false;        // left and right board topics
  bool scene_colour_ = false;  // the scene from the colour topics
  // Per topic: messages seen (their index in errors).
  std::map<std::string, int> message_index_;
  // The beam geometry of the first scan and where it came from.
  std::optional<ScanGeometry> geometry_;
  std::string geometry_where_;
  // The image size every image must have, and where it came from.
  std::optional<cv::Size> image_size_;
  std::string image_size_where_;
  std::vector<ScanRecord> scans_;
  std::vector<ServoSample> samples_;
  RangeMappingCounts ranges_;
  std::map<std::string, int64_t> counts_;
  std::unique_ptr<StereoPairer> board_pairer_, scene_pairer_;
  std::unique_ptr<StillPairPicker> board_picker_;
  std::unique_ptr<ScenePairPicker> scene_picker_;
  int board_pairs_ = 0;
  uint64_t messages_done_ = 0;
  int next_progress_tenth_ = 1;
};

void Importer::OpenBags() {
  // Each bag's topics (a ROS 1 bag and an MCAP are read through for them);
  // the bags are then read in the order of their first message.
  std::vector<std::pair<int64_t, size_t>> order;
  bool any_message = false;
  for (size_t b = 0; b < options_.bags.size(); ++b) {
    const SteadyTime t0 = Now();
    readers_.push_back(OpenBag(options_.bags[b]));
    std::map<std::string, BagTopic> topics;
    int64_t first = 0;
    for (const TopicInfo& t : readers_.back()->Topics()) {
      BagTopic bt;
      bt.type = Ros1TypeName(t.type);
      bt.serialization =
          t.encoding == "cdr" ? Serialization::kCdr : Serialization::kRos1;
      topics[t.name] = bt;
      all_topics_.push_back(t);
      if (t.message_count == 0) continue;
      if (!any_message || t.first_stamp_ns < bags_start_ns_) {
        bags_start_ns_ = t.first_stamp_ns;
      }
      if (!any_message || t.last_stamp_ns > bags_end_ns_) {
        bags_end_ns_ = t.last_stamp_ns;
      }
      first = first == 0 ? t.first_stamp_ns : std::min(first, t.first_stamp_ns);
      any_message = true;
    }
    bag_topics_.push_back(topics);
    bag_bytes_ += BagBytes(options_.bags[b]);
    order.push_back({first, b});
    Progress("[1/4] topics of " + options_.bags[b] + ": " +
             std::to_string(topics.size()) + " topics (" +
             BagFormatName(readers_.back()->format()) + ") in " +
             Fixed(SecondsSince(t0), 1) + " s");
  }
  std::stable_sort(order.begin(), order.end());
  for (const auto& [first, b] : order) order_.push_back(b);
}

void Importer::ResolveRoles() {
  std::map<TopicRole, std::vector<std::string>> ambiguous;
  roles_ = DefaultRoleTopics(all_topics_, &ambiguous);
  for (const auto& [role, topic] : config_.topics) roles_[role] = topic;
  std::string listing;
  std::map<std::string, std::string> type_of;
  for (const TopicInfo& t : all_topics_) {
    const std::string type = Ros1TypeName(t.type);
    if (type_of.count(t.name) > 0 && type_of[t.name] != type) {
      throw InputError(options_.bags.front(), "topic '" + t.name + "'",
                       "one type in every bag (" + type_of[t.name] + ")", type);
    }
    if (type_of.count(t.name) == 0) {
      listing += (listing.empty() ? "" : ", ") + t.name + " (" + type + ")";
    }
    type_of[t.name] = type;
  }
  if (listing.empty()) listing = "no topics";
  for (const TopicRole role : {TopicRole::kScan, TopicRole::kServo}) {
    if (roles_.count(role) > 0) continue;
    std::string got = "none among the bags' topics: " + listing;
    if (ambiguous.count(role) > 0) {
      got = "several candidates, give topics." +
            std::string(TopicRoleName(role)) + ": " + listing;
    }
    throw InputError(options_.bags.front(),
                     std::string("topics.") + TopicRoleName(role),
                     RoleExpectation(role), got);
  }
  for (const auto& [role, topic] : roles_) {
    const auto it = type_of.find(topic);
    const std::string field = std::string("topics.") + TopicRoleName(role);
    if (it == type_of.end()) {
      throw InputError(options_.bags.front(), field,
                       std::string(RoleExpectation(role)) + " of the bags",
                       "'" + topic + "', in none of them (" + listing + ")");
    }
    if (!RoleAcceptsType(role, it->second)) {
      throw InputError(options_.bags.front(), field, RoleExpectation(role),
                       "'" + topic + "' of type " + it->second);
    }
    topic_roles_[topic].push_back(role);
  }
  const bool left = roles_.count(TopicRole::kLeft) > 0;
  const bool right = roles_.count(TopicRole::kRight) > 0;
  if (left != right) {
    throw InputError(options_.bags.front(),
                     left ? "topics.right" : "topics.left",
                     "the other camera's images too (board pairs need both)",
                     "no such topic");
  }
  boards_ = left && right;
  scene_colour_ = roles_.count(TopicRole::kLeftColour) > 0 &&
                  roles_.count(TopicRole::kRightColour) > 0;
  if (!scene_colour_ && !boards_) {
    throw InputError(options_.bags.front(), "topics.left_colour",
                     "the cameras' images (the scene pair)",
                     "no image topics: " + listing);
  }
  if (!scene_colour_ && !config_.scene.given() && !config_.scene_time_s) {
    throw InputError(options_.bags.front(), "windows.scene",
                     "the scene window or scene_time_s: without colour "
                     "topics the scene pair comes from the board topics",
                     "neither given");
  }
  for (const TopicInfo& t : all_topics_) {
    if (topic_roles_.count(t.name) > 0) role_messages_ += t.message_count;
  }
}

void Importer::ReadInputFiles() {
  if (boards_) {
    if (options_.target_file.empty()) {
      throw InputError(
          "--target: the board target (docs/targets.md) is "
          "needed to import the board pairs of " +
          roles_.at(TopicRole::kLeft));
    }
    LoadTargetSpec(options_.target_file);
  }
  ReadBallDistances(options_.ball_distances_file);
  if (!options_.reference_cloud_file.empty()) {
    ReadReferenceCloud(options_.reference_cloud_file);
  }
}

void Importer::ReadMessages() {
  const SteadyTime t0 = Now();
  const int64_t tolerance_ns = std::llround(config_.pair_tolerance_s * 1e9);
  if (boards_) {
    board_picker_ = std::make_unique<StillPairPicker>(
        config_.still, [this](const StereoFrame& p) { WriteBoardPair(p); });
    board_pairer_ = std::make_unique<StereoPairer>(
        tolerance_ns, kMaxPairerQueue,
        [this](StereoFrame&& p) { board_picker_->Push(std::move(p)); });
  }
  std::optional<int64_t> at_ns;
  if (config_.scene_time_s) {
    at_ns = bags_start_ns_ + std::llround(*config_.scene_time_s * 1e9);
  }
  scene_picker_ = std::make_unique<ScenePairPicker>(config_.still, at_ns);
  scene_pairer_ = std::make_unique<StereoPairer>(
      tolerance_ns, kMaxPairerQueue,
      [this](StereoFrame&& p) { scene_picker_->Push(std::move(p)); });
  for (const size_t b : order_) {
    std::vector<std::string> topics;
    for (const auto& [topic, roles] : topic_roles_) {
      if (bag_topics_[b].count(topic) > 0) topics.push_back(topic);
    }
    if (topics.empty()) continue;
    readers_[b]->ForEachMessage(
        topics, [&](const std::string& topic, int64_t receive_ns,
                    ByteSpan data) { OnMessage(b, topic, receive_ns, data); });
  }
  if (boards_) {
    board_pairer_->Flush();
    board_picker_->Flush();
  }
  scene_pairer_->Flush();
  const double seconds = SecondsSince(t0);
  Progress("[2/4] messages: " + std::to_string(messages_done_) + " read, " +
           std::to_string(scans_.size()) + " scans in the sweep window, " +
           std::to_string(samples_.size()) + " servo samples, " +
           std::to_string(board_pairs_) + " still board poses, " +
           std::to_string(scene_picker_->pairs_seen()) +
           " scene pairs seen, in " + Fixed(seconds, 1) + " s (" +
           Fixed(seconds > 0 ? bag_bytes_ / 1e6 / seconds : 0.0, 1) + " MB/s)");
}

void Importer::OnMessage(size_t bag, const std::string& topic,
                         int64_t receive_ns, ByteSpan data) {
  const int index = message_index_[topic]++;
  for (const TopicRole role : topic_roles_.at(topic)) {
    switch (role) {
      case TopicRole::kScan:
        OnScan(bag, topic, receive_ns, data, index);
        break;
      case TopicRole::kServo:
        OnServo(bag, topic, receive_ns, data, index);
        break;
      case TopicRole::kLeftCameraInfo:
      case TopicRole::kRightCameraInfo:
        ++counts_["camera_info_messages"];
        break;
      default:
        OnImage(bag, topic, role, receive_ns, data, index);
    }
  }
  ++messages_done_;
  if (role_messages_ > 0 && next_progress_tenth_ < 10 &&
      messages_done_ * 10 >= role_messages_ * next_progress_tenth_) {
    Progress("      " + std::to_string(10 * next_progress_tenth_) +
             " % of the messages");
    ++next_progress_tenth_;
  }
}

void Importer::CheckGeometry(const LaserScanMsg& m, const std::string& where,
                             int index) {
  ScanGeometry g;
  g.angle_min_rad = m.angle_min_rad;
  g.angle_increment_rad = m.angle_increment_rad;
  g.time_increment_s = m.time_increment_s;
  g.scan_time_s = m.scan_time_s;
  g.range_min_m = m.range_min_m;
  g.range_max_m = m.range_max_m;
  g.num_beams = static_cast<int>(m.ranges_m.size());
  const std::string here = where + " message " + std::to_string(index);
  if (!geometry_) {
    if (g.num_beams < 2 || !(g.angle_increment_rad > 0) ||
        !std::isfinite(g.angle_min_rad) ||
        !std::isfinite(g.angle_increment_rad)) {
      throw InputError(here, "angle_increment, ranges",
                       "a scan of at least 2 beams with a finite angle_min "
                       "and an angle_increment > 0",
                       std::to_string(g.num_beams) + " beams, increment " +
                           std::to_string(g.angle_increment_rad) + " rad");
    }
    if (!(g.time_increment_s >= 0) || !(g.scan_time_s >= 0) ||
        (g.time_increment_s == 0 && g.scan_time_s == 0)) {
      throw InputError(here, "time_increment, scan_time",
                       "a time_increment (between beams) or a scan_time > 0 "
                       "s",
                       std::to_string(g.time_increment_s) + " and " +
                           std::to_string(g.scan_time_s) + " s");
    }
    if (!(g.range_max_m > kMinSweepRangeM) || !std::isfinite(g.range_max_m)) {
      throw InputError(here, "range_max", "a finite range_max above 20 mm",
                       std::to_string(g.range_max_m) + " m");
    }
    geometry_ = g;
    geometry_where_ = here;
    return;
  }
  const ScanGeometry& f = *geometry_;
  const std::pair<const char*, bool> same[] = {
      {"ranges (count)", g.num_beams == f.num_beams},
      {"angle_min", g.angle_min_rad == f.angle_min_rad},
      {"angle_increment", g.angle_increment_rad == f.angle_increment_rad},
      {"time_increment", g.time_increment_s == f.time_increment_s},
      {"scan_time", g.scan_time_s == f.scan_time_s},
      {"range_min", g.range_min_m == f.range_min_m},
      {"range_max", g.range_max_m == f.range_max_m}};
  for (const auto& [field, equal] : same) {
    if (equal) continue;
    std::ostringstream expected, got;
    expected.precision(9);
    got.precision(9);
    expected << "the beam geometry of " << geometry_where_ << " in every scan ("
             << f.num_beams << " ranges from angle_min " << f.angle_min_rad
             << " rad by " << f.angle_increment_rad << " rad, time_increment "
             << f.time_increment_s << " s, scan_time " << f.scan_time_s
             << " s, ranges " << f.range_min_m << " to " << f.range_max_m
             << " m)";
    got << g.num_beams << " ranges from " << g.angle_min_rad << " rad by "
        << g.angle_increment_rad << " rad, time_increment "
        << g.time_increment_s << " s, scan_time " << g.scan_time_s
        << " s, ranges " << g.range_min_m << " to " << g.range_max_m << " m";
    throw InputError(here, field, expected.str(), got.str());
  }
}

void Importer::OnScan(size_t bag, const std::string& topic, int64_t receive_ns,
                      ByteSpan data, int index) {
  const std::string where = Where(bag, topic);
  LaserScanMsg m;
  Decode(data, bag_topics_[bag].at(topic).serialization,
         where + " message " + std::to_string(index), &m);
  ++counts_["scan_messages"];
  const int64_t t_ns =
      config_.time_source == "header" ? m.header.stamp_ns : receive_ns;
  if (!config_.sweep.Contains(RelativeS(t_ns))) {
    ++counts_["scans_outside_sweep_window"];
    return;
  }
  CheckGeometry(m, where, index);
  const float range_min = std::max(kMinSweepRangeM, m.range_min_m);
  ScanRecord record;
  record.first_beam_ns = t_ns;
  record.message_index = index;
  record.ranges_m.reserve(m.ranges_m.size());
  for (const float r : m.ranges_m) {
    record.ranges_m.push_back(MapRange(r, range_min, m.range_max_m, &ranges_));
  }
  scans_.push_back(std::move(record));
}

void Importer::OnServo(size_t bag, const std::string& topic, int64_t receive_ns,
                       ByteSpan data, int index) {
  const BagTopic& bt = bag_topics_[bag].at(topic);
  const std::string here =
      Where(bag, topic) + " message " + std::to_string(index);
  const std::string& joint = config_.servo.joint;
  ++counts_["servo_messages"];
  double value = 0.0;
  int64_t t_ns = receive_ns;
  if (bt.type == "dynamixel_msgs/JointState") {
    DynamixelJointStateMsg m;
    Decode(data, bt.serialization, here, &m);
    if (!joint.empty() && m.name != joint) {
      throw InputError(here, "name", "the joint '" + joint + "' (servo.joint)",
                       "'" + m.name + "'");
    }
    value = m.current_pos_rad;
    if (config_.time_source == "header") t_ns = m.header.stamp_ns;
  } else if (bt.type == "sensor_msgs/JointState") {
    JointStateMsg m;
    Decode(data, bt.serialization, here, &m);
    size_t i = 0;
    if (!joint.empty() || m.name.size() > 1) {
      i = std::find(m.name.begin(), m.name.end(), joint) - m.name.begin();
      if (i == m.name.size()) {
        std::string names;
        for (const std::string& n : m.name) names += " '" + n + "'";
        throw InputError(here, "name",
                         joint.empty()
                             ? "one joint, or servo.joint naming one"
                             : "the joint '" + joint + "' (servo.joint)",
                         "the joints" + names);
      }
    }
    if (i >= m.position.size()) {
      ++counts_["servo_messages_without_position"];
      return;
    }
    value = m.position[i];
    if (config_.time_source == "header") t_ns = m.header.stamp_ns;
  } else {
    Float64Msg m;
    Decode(data, bt.serialization, here, &m);
    value = m.data;  // no header: the receive time
  }
  t_ns -= std::llround(config_.servo.stamp_offset_s * 1e9);
  const double t_s = RelativeS(t_ns);
  if (t_s < config_.sweep.start_s - kServoWindowMarginS ||
      t_s > config_.sweep.end_s + kServoWindowMarginS) {
    return;
  }
  if (!std::isfinite(value)) {
    ++counts_["servo_non_finite"];
    return;
  }
  samples_.push_back({t_ns, config_.servo.BetaRad(value)});
}

void Importer::OnImage(size_t bag, const std::string& topic, TopicRole role,
                       int64_t receive_ns, ByteSpan data, int index) {
  const std::string here =
      Where(bag, topic) + " message " + std::to_string(index);
  ImageMsg m;
  Decode(data, bag_topics_[bag].at(topic).serialization, here, &m);
  const std::string problem = ImageProblem(m);
  if (!problem.empty()) {
    throw InputError(here, "image", "a mono8, mono16, bgr8 or rgb8 image",
                     problem);
  }
  const cv::Size size(static_cast<int>(m.width_px),
                      static_cast<int>(m.height_px));
  if (!image_size_) {
    image_size_ = size;
    image_size_where_ = here;
  } else if (size != *image_size_) {
    throw InputError(
        here, "image size",
        std::to_string(image_size_->width) + "x" +
            std::to_string(image_size_->height) + " like " + image_size_where_ +
            " (every image of both cameras has one size: the stereo "
            "calibration and the scene pair share it)",
        std::to_string(size.width) + "x" + std::to_string(size.height));
  }
  const int64_t t_ns =
      config_.time_source == "header" ? m.header.stamp_ns : receive_ns;
  const double t_s = RelativeS(t_ns);
  const bool board_topic =
      role == TopicRole::kLeft || role == TopicRole::kRight;
  const bool left = role == TopicRole::kLeft || role == TopicRole::kLeftColour;
  if (boards_ && board_topic && config_.boards.Contains(t_s)) {
    ++counts_["board_frames"];
    board_pairer_->Push(left, CameraFrame{t_ns, index, ImageToMat(m, false)});
  }
  const bool scene_topic = scene_colour_ ? !board_topic : board_topic;
  if (scene_topic && config_.scene.Contains(t_s)) {
    ++counts_["scene_frames"];
    scene_pairer_->Push(left, CameraFrame{t_ns, index, ImageToMat(m, true)});
  }
}

void Importer::WriteBoardPair(const StereoFrame& pair) {
  if (board_pairs_ >= config_.max_board_pairs) {
    throw InputError(options_.bags.front(), "boards.max_pairs",
                     "at most " + std::to_string(config_.max_board_pairs) +
                         " still board poses in the board window",
                     "more (the window may hold other still scenes: give "
                     "windows.boards)");
  }
  const std::string name = BoardImageName(board_pairs_);
  WritePng(staging_ + "/" + kDatasetBoardsLeftDir + "/" + name,
           pair.left.image);
  WritePng(staging_ + "/" + kDatasetBoardsRightDir + "/" + name,
           pair.right.image);
  ++board_pairs_;
}

DatasetProvenance Importer::Provenance(int64_t sweep_origin_ns,
                                       const SweepAssemblyCounts& sweep) const {
  DatasetProvenance p;
  p.tool = kImportTool;
  for (size_t b = 0; b < options_.bags.size(); ++b) {
    p.bags.push_back({options_.bags[b], BagFormatName(readers_[b]->format()),
                      BagBytes(options_.bags[b])});
  }
  p.bags_start_ns = bags_start_ns_;
  p.sweep_time_origin_ns = sweep_origin_ns;
  p.time_source = config_.time_source;
  for (const auto& [role, topic] : roles_)
    p.topics[TopicRoleName(role)] = topic;
  const ServoConversion& s = config_.servo;
  std::string servo_type;
  for (const auto& topics : bag_topics_) {
    const auto it = topics.find(roles_.at(TopicRole::kServo));
    if (it != topics.end()) servo_type = it->second.type;
  }
  p.servo = {{"type", servo_type},
             {"joint", s.joint},
             {"sign", Fixed(s.sign, 0)},
             {"zero", Fixed(s.zero, 9)},
             {"units", s.units},
             {"counts_per_turn", std::to_string(s.counts_per_turn)},
             {"stamp_offset_s", Fixed(s.stamp_offset_s, 9)},
             {"sweep_mode", s.sweep_mode},
             {"max_gap_s", Fixed(s.max_gap_s, 6)},
             {"stop_tolerance_counts", Fixed(s.stop_tolerance_counts, 6)}};
  const double end_s = RelativeS(bags_end_ns_);
  const auto micro = [](double s) { return std::round(s * 1e6) / 1e6; };
  const auto clip = [&](const TimeWindow& w) {
    return std::pair<double, double>(micro(std::max(w.start_s, 0.0)),
                                     micro(std::min(w.end_s, end_s)));
  };
  if (boards_) p.windows_s["boards"] = clip(config_.boards);
  p.windows_s["scene"] = clip(config_.scene);
  p.windows_s["sweep"] = clip(config_.sweep);
  p.scene_time_s = micro(RelativeS(scene_picker_->pair().TimeNs()));
  p.counts = counts_;
  const std::pair<const char*, int64_t> more[] = {
      {"scans_in_sweep_window", sweep.scans_in},
      {"scans_dropped_duplicate_time", sweep.dropped_duplicate_time},
      {"scans_dropped_before_servo", sweep.dropped_before_servo},
      {"scans_dropped_after_servo", sweep.dropped_after_servo},
      {"scans_dropped_in_servo_gap", sweep.dropped_in_servo_gap},
      {"scans_dropped_moving", sweep.dropped_moving},
      {"scans_kept", sweep.scans_kept},
      {"stops", sweep.stops},
      {"stop_scans", sweep.stop_scans},
      {"moving_scans", sweep.moving_scans},
      {"servo_samples", sweep.servo_samples},
      {"servo_duplicate_times", sweep.servo_duplicate_times},
      {"ranges_valid", ranges_.valid},
      {"ranges_nan", ranges_.nan},
      {"ranges_plus_inf", ranges_.plus_inf},
      {"ranges_minus_inf", ranges_.minus_inf},
      {"ranges_negative", ranges_.negative},
      {"ranges_codes", ranges_.codes},
      {"ranges_short", ranges_.short_range},
      {"ranges_above_max", ranges_.above_max},
      {"board_pairs", board_pairs_},
      {"board_stereo_pairs", board_pairer_ ? board_pairer_->pairs() : 0},
      {"board_unpaired_frames", board_pairer_ ? board_pairer_->unpaired() : 0},
      {"board_short_still_runs",
       board_picker_ ? board_picker_->counts().short_runs : 0},
      {"scene_stereo_pairs", scene_pairer_->pairs()},
      {"scene_unpaired_frames", scene_pairer_->unpaired()}};
  for (const auto& [name, n] : more) p.counts[name] = n;
  return p;
}

void Importer::FinishDataset(const Sweep& sweep, int64_t sweep_origin_ns,
                             const SweepAssemblyCounts& sweep_counts,
                             BagImportSummary* summary) {
  const SteadyTime t0 = Now();
  EnsureDirectory(staging_ + "/lidar");
  WriteSweep(staging_ + "/" + kDatasetSweepFile, sweep);
  EnsureDirectory(staging_ + "/scene");
  WritePng(staging_ + "/" + kDatasetSceneLeftImage,
           scene_picker_->pair().left.image);
  WritePng(staging_ + "/" + kDatasetSceneRightImage,
           scene_picker_->pair().right.image);
  if (board_pairs_ > 0) {
    WriteFileAtomically(staging_ + "/" + kDatasetTargetFile,
                        ReadBytes(options_.target_file));
  }
  WriteFileAtomically(staging_ + "/" + kDatasetBallDistancesFile,
                      ReadBytes(options_.ball_distances_file));
  DatasetInfo info;
  info.board_pairs = board_pairs_;
  if (!options_.reference_cloud_file.empty()) {
    EnsureDirectory(staging_ + "/reference");
    fs::copy_file(options_.reference_cloud_file,
                  staging_ + "/" + kDatasetReferenceCloudFile);
    info.reference_cloud = true;
  }
  info.provenance = Provenance(sweep_origin_ns, sweep_counts);
  WriteFileAtomically(staging_ + "/" + kDatasetFile,
                      SerializeDatasetInfo(info));
  MoveDatasetIntoPlace(staging_, options_.out_dir);
  summary->provenance = *info.provenance;
  Progress("[4/4] dataset: " + std::to_string(board_pairs_) +
           " board pairs, the scene pair, " +
           std::to_string(sweep.scans.size()) + " scans; " + options_.out_dir +
           " in " + Fixed(SecondsSince(t0), 1) + " s");
}

BagImportSummary Importer::Run() {
  const SteadyTime start = Now();
  RequireDatasetOutputDirectory(options_.out_dir);
  OpenBags();
  ResolveRoles();
  ReadInputFiles();
  BagImportSummary summary;
  staging_ = MakeDatasetStagingDirectory(options_.out_dir);
  try {
    if (boards_) {
      EnsureDirectory(staging_ + "/" + kDatasetBoardsLeftDir);
      EnsureDirectory(staging_ + "/" + kDatasetBoardsRightDir);
    }
    ReadMessages();
    if (boards_ && board_pairs_ == 0) {
      summary.usable = false;
      summary.message =
          "no still board pose in the board window of " +
          roles_.at(TopicRole::kLeft) + " and " + roles_.at(TopicRole::kRight) +
          ": " + std::to_string(board_pairer_->pairs()) + " stereo pairs, " +
          std::to_string(board_picker_->counts().short_runs) +
          " still runs shorter than " +
          std::to_string(config_.still.min_still_frames) + " frames";
    } else if (!scene_picker_->has_pair()) {
      summary.usable = false;
      summary.message = "no stereo pair in the scene window";
    }
    summary.bag_bytes = bag_bytes_;
    if (!summary.usable) {
      std::error_code ec;
      fs::remove_all(staging_, ec);
      return summary;
    }
    const SteadyTime t0 = Now();
    SweepSources sources;
    sources.scan_where =
        options_.bags.front() + ": topic '" + roles_.at(TopicRole::kScan) + "'";
    sources.servo_where = options_.bags.front() + ": topic '" +
                          roles_.at(TopicRole::kServo) + "'";
    sources.time_zero_ns = bags_start_ns_;
    if (!geometry_) {
      throw InputError(sources.scan_where, "scans",
                       "LaserScan messages in the sweep window "
                       "(windows.sweep)",
                       "none of its " +
                           std::to_string(counts_["scan_messages"]) +
                           " messages");
    }
    SweepAssemblyOptions assembly;
    SweepModeFromName(config_.servo.sweep_mode, &assembly.mode);
    assembly.counts_per_turn = config_.servo.counts_per_turn;
    assembly.max_gap_s = config_.servo.max_gap_s;
    assembly.stop_tolerance_rad = config_.servo.stop_tolerance_counts * 2 *
                                  M_PI / config_.servo.counts_per_turn;
    assembly.min_coverage = config_.servo.min_coverage;
    int64_t sweep_origin_ns = 0;
    SweepAssemblyCounts sweep_counts;
    const Sweep sweep =
        AssembleSweep(std::move(scans_), std::move(samples_), *geometry_,
                      assembly, sources, &sweep_origin_ns, &sweep_counts);
    Progress("[3/4] sweep: " + std::to_string(sweep.scans.size()) + " of " +
             std::to_string(sweep_counts.scans_in) + " scans (" +
             std::to_string(sweep_counts.stops) + " stops, " +
             std::to_string(sweep_counts.moving_scans) + " moving scans), " +
             std::to_string(ranges_.NotDistances()) +
             " ranges mapped to error codes, in " + Fixed(SecondsSince(t0), 1) +
             " s");
    FinishDataset(sweep, sweep_origin_ns, sweep_counts, &summary);
    summary.board_pairs = board_pairs_;
    summary.sweep_scans = static_cast<int>(sweep.scans.size());
    summary.scene_time_s = summary.provenance.scene_time_s;
  } catch (...) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
    throw;
  }
  summary.bag_bytes = bag_bytes_;
  summary.seconds = SecondsSince(start);
  return summary;
}

}  // namespace

double ServoConversion::BetaRad(double value) const {
  double v = value - zero;
  if (units == "deg") {
    v *= M_PI / 180.0;
  } else if (units == "counts") {
    v *= 2 * M_PI / counts_per_turn;
  }
  return sign * v;
}

bool ServoConversion::Check(std::string* why) const {
  std::ostringstream s;
  if (sign != 1.0 && sign != -1.0) {
    s << "servo.sign must be 1 or -1";
  } else if (!std::isfinite(zero)) {
    s << "servo.zero must be finite";
  } else if (units != "rad" && units != "deg" && units != "counts") {
    s << "servo.units must be rad, deg or counts";
  } else if (SweepMode mode; !SweepModeFromName(sweep_mode, &mode)) {
    s << "servo.sweep_mode must be auto, stop_and_go or continuous";
  } else if (counts_per_turn < 1 || counts_per_turn > (1 << 24)) {
    s << "servo.counts_per_turn must be in [1, 16777216]";
  } else if (!(std::abs(stamp_offset_s) <= 10)) {
    s << "servo.stamp_offset_s must be within [-10, 10] s";
  } else if (!(max_gap_s > 0 && max_gap_s <= 10)) {
    s << "servo.max_gap_s must be in (0, 10] s";
  } else if (!(stop_tolerance_counts >= 0 && stop_tolerance_counts <= 1000)) {
    s << "servo.stop_tolerance_counts must be in [0, 1000]";
  } else if (!(min_coverage > 0 && min_coverage <= 1)) {
    s << "servo.min_coverage must be in (0, 1]";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

bool BagImportConfig::Check(std::string* why) const {
  std::string servo_why, still_why;
  std::ostringstream s;
  const auto bad_window = [](const TimeWindow& w) {
    return std::isnan(w.start_s) || std::isnan(w.end_s) || w.start_s > w.end_s;
  };
  if (!servo.Check(&servo_why)) {
    s << servo_why;
  } else if (time_source != "header" && time_source != "receive") {
    s << "time_source must be header or receive";
  } else if (bad_window(boards) || bad_window(scene) || bad_window(sweep)) {
    s << "a window must be [start_s, end_s] with start_s <= end_s";
  } else if (scene_time_s && !std::isfinite(*scene_time_s)) {
    s << "scene_time_s must be finite";
  } else if (!(pair_tolerance_s > 0 && pair_tolerance_s <= 1)) {
    s << "boards.pair_tolerance_s must be in (0, 1] s";
  } else if (!still.Check(&still_why)) {
    s << "boards." << still_why;
  } else if (max_board_pairs < 1 || max_board_pairs > 100000) {
    s << "boards.max_pairs must be in [1, 100000]";
  }
  for (const auto& [role, topic] : topics) {
    if (role == TopicRole::kNone || topic.empty()) {
      s << "a topic role must name a topic";
      break;
    }
  }
  if (why) *why = s.str();
  return s.str().empty();
}

bool BagImportOptions::Check(std::string* why) const {
  std::string config_why;
  std::ostringstream s;
  if (bags.empty()) {
    s << "at least one bag";
  } else if (out_dir.empty()) {
    s << "an output directory";
  } else if (ball_distances_file.empty()) {
    s << "the ball distances file";
  } else if (!config.Check(&config_why)) {
    s << config_why;
  }
  if (why) *why = s.str();
  return s.str().empty();
}

namespace {

TimeWindow ReadWindow(const YamlMapReader& windows, const std::string& key) {
  const std::string expected =
      "[start_s, end_s], seconds after the bags' start, start_s <= end_s";
  const std::vector<double> w = windows.GetDoubles(key, 2, 2, expected);
  if (w[0] > w[1]) {
    windows.Fail(key, expected,
                 "[" + Fixed(w[0], 3) + ", " + Fixed(w[1], 3) + "]");
  }
  TimeWindow window;
  window.start_s = w[0];
  window.end_s = w[1];
  return window;
}

void ReadServoKeys(const YamlMapReader& servo, ServoConversion* s) {
  servo.RejectUnknownKeys({"joint", "sign", "zero", "units", "counts_per_turn",
                           "stamp_offset_s", "sweep_mode", "max_gap_s",
                           "stop_tolerance_counts", "min_coverage"});
  s->joint = servo.GetOr<std::string>("joint", s->joint, "a joint name");
  s->sign = servo.GetOr<double>("sign", s->sign, "1 or -1");
  s->zero = servo.GetOr<double>("zero", s->zero,
                                "the reading at servo angle 0, in units");
  s->units = servo.GetOr<std::string>("units", s->units, "rad, deg or counts");
  s->counts_per_turn = servo.GetOr<int>("counts_per_turn", s->counts_per_turn,
                                        "encoder counts a turn");
  s->stamp_offset_s = servo.GetOr<double>(
      "stamp_offset_s", s->stamp_offset_s,
      "seconds the servo's stamps are ahead of the lidar's");
  s->sweep_mode = servo.GetOr<std::string>("sweep_mode", s->sweep_mode,
                                           "auto, stop_and_go or continuous");
  s->max_gap_s = servo.GetOr<double>("max_gap_s", s->max_gap_s,
                                     "seconds between two servo samples");
  s->stop_tolerance_counts = servo.GetOr<double>(
      "stop_tolerance_counts", s->stop_tolerance_counts, "encoder counts");
  s->min_coverage = servo.GetOr<double>("min_coverage", s->min_coverage,
                                        "a share of the scans in (0, 1]");
}

void ReadBoardKeys(const YamlMapReader& boards, BagImportConfig* c) {
  boards.RejectUnknownKeys({"pair_tolerance_s", "still_threshold_grey",
                            "noise_margin", "min_still_frames",
                            "max_frame_gap_s", "max_pairs"});
  c->pair_tolerance_s =
      boards.GetOr<double>("pair_tolerance_s", c->pair_tolerance_s, "seconds");
  c->still.threshold_grey = boards.GetOr<double>(
      "still_threshold_grey", c->still.threshold_grey, "grey levels");
  c->still.noise_margin = boards.GetOr<double>(
      "noise_margin", c->still.noise_margin, "a factor >= 0");
  c->still.min_still_frames = boards.GetOr<int>(
      "min_still_frames", c->still.min_still_frames, "frames, >= 2");
  c->still.max_frame_gap_s = boards.GetOr<double>(
      "max_frame_gap_s", c->still.max_frame_gap_s, "seconds");
  c->max_board_pairs =
      boards.GetOr<int>("max_pairs", c->max_board_pairs, "a count");
}

}  // namespace

void LoadBagImportConfig(const std::string& path, BagImportConfig* c) {
  const YAML::Node root = LoadYamlFile(path, "import file");
  const YamlMapReader doc(path, root, "",
                          "a map of import settings (topics, servo, "
                          "time_source, windows, scene_time_s, boards)");
  doc.RejectUnknownKeys(
      {"topics", "servo", "time_source", "windows", "scene_time_s", "boards"});
  if (doc.Has("topics")) {
    const YamlMapReader topics = doc.Map("topics", "a map of role: topic");
    std::string roles;
    for (const TopicRole role : AllTopicRoles()) {
      roles += std::string(roles.empty() ? "" : ", ") + TopicRoleName(role);
    }
    for (const auto& item : topics.node()) {
      const std::string key = item.first.as<std::string>();
      const TopicRole role = TopicRoleFromName(key);
      if (role == TopicRole::kNone) {
        topics.Fail(key, "a role: one of " + roles, "an unknown role");
      }
      c->topics[role] = topics.Get<std::string>(key, "a topic name");
    }
  }
  if (doc.Has("servo")) {
    ReadServoKeys(doc.Map("servo", "a map of the servo's settings"), &c->servo);
  }
  c->time_source = doc.GetOr<std::string>("time_source", c->time_source,
                                          "header or receive");
  if (doc.Has("windows")) {
    const YamlMapReader windows =
        doc.Map("windows", "a map of boards, scene and sweep windows");
    windows.RejectUnknownKeys({"boards", "scene", "sweep"});
    if (windows.Has("boards")) c->boards = ReadWindow(windows, "boards");
    if (windows.Has("scene")) c->scene = ReadWindow(windows, "scene");
    if (windows.Has("sweep")) c->sweep = ReadWindow(windows, "sweep");
  }
  if (doc.Has("scene_time_s")) {
    c->scene_time_s = doc.Get<double>(
        "scene_time_s", "the scene pair's time, seconds after the bags' start");
  }
  if (doc.Has("boards")) {
    ReadBoardKeys(doc.Map("boards", "a map of the board picking settings"), c);
  }
  std::string why;
  if (!c->Check(&why)) {
    throw InputError(path, "settings", "import settings in range", why);
  }
}

BagImportSummary ImportBags(const BagImportOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  return Importer(options).Run();
}

}  // namespace mmcal
