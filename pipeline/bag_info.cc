// Topics of a bag and their roles (bag_info.h).
#include "pipeline/bag_info.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// A servo logged slower than this cannot follow a continuous sweep
// (docs/bags.md, "Importing a capture").
constexpr double kMinServoRateHz = 50.0;

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(c));
  return s;
}

bool Has(const std::string& s, const char* part) {
  return s.find(part) != std::string::npos;
}

// Why an image or camera_info topic that names a camera gets no role ("" if
// it gets one).
std::string ImageNoRoleReason(const std::string& name) {
  if (Has(name, "depth") || Has(name, "disparity")) return "depth/disparity";
  if (Has(name, "rect")) {
    return "rectified: mmcal calibrates the raw images (image_mono, "
           "image_color)";
  }
  return "";
}

TopicRole CameraRole(const std::string& name, bool image) {
  const bool left = Has(name, "left"), right = Has(name, "right");
  if (left == right) return TopicRole::kNone;
  if (!image) {
    return left ? TopicRole::kLeftCameraInfo : TopicRole::kRightCameraInfo;
  }
  const bool colour =
      Has(name, "color") || Has(name, "colour") || Has(name, "rgb");
  if (colour) return left ? TopicRole::kLeftColour : TopicRole::kRightColour;
  return left ? TopicRole::kLeft : TopicRole::kRight;
}

std::string Seconds(double s) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.3f", s);
  return text;
}

}  // namespace

const char* TopicRoleName(TopicRole role) {
  switch (role) {
    case TopicRole::kNone:
      return "";
    case TopicRole::kScan:
      return "scan";
    case TopicRole::kServo:
      return "servo";
    case TopicRole::kLeft:
      return "left";
    case TopicRole::kRight:
      return "right";
    case TopicRole::kLeftColour:
      return "left_colour";
    case TopicRole::kRightColour:
      return "right_colour";
    case TopicRole::kLeftCameraInfo:
      return "left_camera_info";
    case TopicRole::kRightCameraInfo:
      return "right_camera_info";
  }
  return "";
}

const std::vector<TopicRole>& AllTopicRoles() {
  static const std::vector<TopicRole> roles = {
      TopicRole::kScan,           TopicRole::kServo,
      TopicRole::kLeft,           TopicRole::kRight,
      TopicRole::kLeftColour,     TopicRole::kRightColour,
      TopicRole::kLeftCameraInfo, TopicRole::kRightCameraInfo};
  return roles;
}

TopicRole TopicRoleFromName(const std::string& name) {
  for (const TopicRole role : AllTopicRoles()) {
    if (name == TopicRoleName(role)) return role;
  }
  return TopicRole::kNone;
}

const char* UsualTopicOf(TopicRole role) {
  switch (role) {
    case TopicRole::kScan:
      return "/scan";
    case TopicRole::kServo:
      return "/tilt_controller/state";
    case TopicRole::kLeft:
      return "/mynteye/left/image_mono";
    case TopicRole::kRight:
      return "/mynteye/right/image_mono";
    case TopicRole::kLeftColour:
      return "/mynteye/left/image_color";
    case TopicRole::kRightColour:
      return "/mynteye/right/image_color";
    case TopicRole::kLeftCameraInfo:
      return "/mynteye/left/camera_info";
    case TopicRole::kRightCameraInfo:
      return "/mynteye/right/camera_info";
    case TopicRole::kNone:
      break;
  }
  return "";
}

std::string Ros1TypeName(const std::string& type) {
  const size_t msg = type.find("/msg/");
  if (msg == std::string::npos) return type;
  return type.substr(0, msg) + type.substr(msg + 4);
}

TopicRole GuessTopicRole(const std::string& topic, const std::string& type) {
  const std::string t = Ros1TypeName(type);
  const std::string name = Lower(topic);
  if (t == "sensor_msgs/LaserScan") return TopicRole::kScan;
  if (t == "dynamixel_msgs/JointState" || t == "sensor_msgs/JointState") {
    return TopicRole::kServo;
  }
  if (t == "std_msgs/Float64") {
    return Has(name, "tilt") || Has(name, "angle") || Has(name, "servo")
               ? TopicRole::kServo
               : TopicRole::kNone;
  }
  const bool image = t == "sensor_msgs/Image";
  if (image || t == "sensor_msgs/CameraInfo") {
    if (!ImageNoRoleReason(name).empty()) return TopicRole::kNone;
    return CameraRole(name, image);
  }
  return TopicRole::kNone;
}

std::map<TopicRole, std::string> DefaultRoleTopics(
    const std::vector<TopicInfo>& topics,
    std::map<TopicRole, std::vector<std::string>>* ambiguous) {
  std::map<TopicRole, std::vector<std::string>> candidates;
  for (const TopicInfo& t : topics) {
    const TopicRole role = GuessTopicRole(t.name, t.type);
    if (role != TopicRole::kNone) candidates[role].push_back(t.name);
  }
  std::map<TopicRole, std::string> chosen;
  for (const auto& [role, names] : candidates) {
    if (names.size() == 1) {
      chosen[role] = names.front();
      continue;
    }
    const auto usual =
        std::find(names.begin(), names.end(), std::string(UsualTopicOf(role)));
    if (usual != names.end()) {
      chosen[role] = *usual;
    } else if (ambiguous != nullptr) {
      (*ambiguous)[role] = names;
    }
  }
  // A dynamixel_motor state topic is the servo before any JointState.
  if (chosen.count(TopicRole::kServo) == 0 && ambiguous != nullptr &&
      ambiguous->count(TopicRole::kServo) > 0) {
    std::vector<std::string> dynamixel;
    for (const TopicInfo& t : topics) {
      if (Ros1TypeName(t.type) == "dynamixel_msgs/JointState") {
        dynamixel.push_back(t.name);
      }
    }
    if (dynamixel.size() == 1) {
      chosen[TopicRole::kServo] = dynamixel.front();
      ambiguous->erase(TopicRole::kServo);
    }
  }
  return chosen;
}

uint64_t BagBytes(const std::string& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) {
    const uintmax_t size = fs::file_size(path, ec);
    return ec ? 0 : static_cast<uint64_t>(size);
  }
  uint64_t total = 0;
  for (const auto& entry : fs::recursive_directory_iterator(path, ec)) {
    if (entry.is_regular_file(ec)) total += entry.file_size(ec);
  }
  return total;
}

BagSummary SummarizeBag(const std::string& path) {
  std::unique_ptr<BagReader> bag = OpenBag(path);
  BagSummary s;
  s.path = path;
  s.format = bag->format();
  s.bytes = BagBytes(path);
  bool any = false;
  for (const TopicInfo& t : bag->Topics()) {
    BagTopicSummary ts;
    ts.info = t;
    ts.role = GuessTopicRole(t.name, t.type);
    if (t.message_count > 1 && t.last_stamp_ns > t.first_stamp_ns) {
      ts.rate_hz = (t.message_count - 1) * 1e9 /
                   static_cast<double>(t.last_stamp_ns - t.first_stamp_ns);
    }
    const std::string type = Ros1TypeName(t.type);
    if (type == "sensor_msgs/Image" || type == "sensor_msgs/CameraInfo") {
      ts.note = ImageNoRoleReason(Lower(t.name));
    }
    if (ts.role == TopicRole::kServo && ts.rate_hz > 0 &&
        ts.rate_hz < kMinServoRateHz) {
      ts.note = "logged below 50 Hz: a continuous sweep's angles need more";
    }
    if (t.message_count > 0) {
      s.start_ns =
          any ? std::min(s.start_ns, t.first_stamp_ns) : t.first_stamp_ns;
      s.end_ns = any ? std::max(s.end_ns, t.last_stamp_ns) : t.last_stamp_ns;
      any = true;
    }
    s.messages += t.message_count;
    s.topics.push_back(ts);
  }
  return s;
}

std::string FormatBagSummary(const BagSummary& s) {
  std::ostringstream out;
  out << s.path << ": " << BagFormatName(s.format) << ", "
      << Seconds(s.bytes / 1e6) << " MB, " << s.messages << " messages over "
      << Seconds((s.end_ns - s.start_ns) * 1e-9) << " s (receive times "
      << s.start_ns << " to " << s.end_ns << " ns)\n";
  char line[512];
  std::snprintf(line, sizeof(line), "  %-38s %-28s %8s %9s %10s %10s  %s\n",
                "topic", "type", "count", "rate Hz", "first s", "last s",
                "role");
  out << line;
  std::vector<TopicInfo> infos;
  for (const BagTopicSummary& t : s.topics) {
    infos.push_back(t.info);
    const bool empty = t.info.message_count == 0;
    std::snprintf(
        line, sizeof(line), "  %-38s %-28s %8llu %9.2f %10s %10s  %s%s%s\n",
        t.info.name.c_str(), t.info.type.c_str(),
        static_cast<unsigned long long>(t.info.message_count), t.rate_hz,
        empty ? "-"
              : Seconds((t.info.first_stamp_ns - s.start_ns) * 1e-9).c_str(),
        empty ? "-"
              : Seconds((t.info.last_stamp_ns - s.start_ns) * 1e-9).c_str(),
        t.role == TopicRole::kNone ? "-" : TopicRoleName(t.role),
        t.note.empty() ? "" : "  (",
        t.note.empty() ? "" : (t.note + ")").c_str());
    out << line;
  }
  std::map<TopicRole, std::vector<std::string>> ambiguous;
  const std::map<TopicRole, std::string> chosen =
      DefaultRoleTopics(infos, &ambiguous);
  out << "roles mmcal import would take:";
  for (const TopicRole role : AllTopicRoles()) {
    const auto it = chosen.find(role);
    out << "\n  " << TopicRoleName(role) << ": ";
    if (it != chosen.end()) {
      out << it->second;
    } else if (ambiguous.count(role) > 0) {
      out << "several candidates (give topics." << TopicRoleName(role) << "):";
      for (const std::string& n : ambiguous.at(role)) out << " " << n;
    } else {
      out << "none";
    }
  }
  out << "\n";
  return out.str();
}

}  // namespace mmcal
