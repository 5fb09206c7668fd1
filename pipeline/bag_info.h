// What a ROS bag holds, for `mmcal bag-info` and `mmcal import`
// (docs/bags.md, "Importing a capture"): every topic with its type, count,
// rate and time span, and the role it could play in a capture of the rig,
// told from its message type and the usual topic names of the drivers:
//
//   scan         sensor_msgs/LaserScan (urg_node, hokuyo_node: /scan)
//   servo        dynamixel_msgs/JointState (dynamixel_motor:
//                /tilt_controller/state), sensor_msgs/JointState
//                (dynamixel_workbench: /dynamixel_workbench/joint_states,
//                /joint_states), or a std_msgs/Float64 whose name says
//                tilt, angle or servo
//   left, right  sensor_msgs/Image of each camera, grey or raw
//                (/mynteye/left/image_mono, /mynteye/right/image_mono)
//   left_colour, right_colour   sensor_msgs/Image in colour
//                (/mynteye/left/image_color, bgr8)
//   left_camera_info, right_camera_info   sensor_msgs/CameraInfo
//
// Rectified images (image_rect), depth and disparity get no role: the
// calibration needs the raw images.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "calib/bag/bag.h"

namespace mmcal {

enum class TopicRole {
  kNone,
  kScan,
  kServo,
  kLeft,
  kRight,
  kLeftColour,
  kRightColour,
  kLeftCameraInfo,
  kRightCameraInfo,
};

// "scan", "servo", "left", "right", "left_colour", "right_colour",
// "left_camera_info", "right_camera_info"; "" for kNone.
const char* TopicRoleName(TopicRole role);
// The role named `name` (as above); kNone for any other name.
TopicRole TopicRoleFromName(const std::string& name);
// Every role but kNone, in the order above.
const std::vector<TopicRole>& AllTopicRoles();

// The role a topic could play (above), from its type (either spelling,
// "sensor_msgs/LaserScan" or "sensor_msgs/msg/LaserScan") and its name;
// kNone when it plays none.
TopicRole GuessTopicRole(const std::string& topic, const std::string& type);
// The usual topic of a role (urg_node, dynamixel_motor, the MYNT EYE
// wrapper): preferred when several topics could play it.
const char* UsualTopicOf(TopicRole role);

// The topic each role takes when none is given: its only candidate, or
// among several the usual one. The roles with several candidates and no
// usual one are left out and listed in *ambiguous (may be null).
std::map<TopicRole, std::string> DefaultRoleTopics(
    const std::vector<TopicInfo>& topics,
    std::map<TopicRole, std::vector<std::string>>* ambiguous);

// The ROS 1 spelling of a type name ("sensor_msgs/msg/Image" ->
// "sensor_msgs/Image").
std::string Ros1TypeName(const std::string& type);

struct BagTopicSummary {
  TopicInfo info;
  double rate_hz = 0.0;  // (count - 1) / (last - first) of receive times
  TopicRole role = TopicRole::kNone;
  std::string note;  // why a likely topic gets no role, or a warning
};

struct BagSummary {
  std::string path;
  BagFormat format = BagFormat::kRos1;
  uint64_t bytes = 0;     // the file's size (a directory: its files')
  int64_t start_ns = 0;   // the earliest receive time of any message
  int64_t end_ns = 0;     // the latest
  uint64_t messages = 0;  // of every topic
  std::vector<BagTopicSummary> topics;
};

// Opens the bag and lists its topics (BagReader::Topics, which reads a ROS 1
// bag or an MCAP through). Throws InputError for a bag that cannot be read.
BagSummary SummarizeBag(const std::string& path);

// Bytes of a bag: a file's size, or the sum over a directory's files.
uint64_t BagBytes(const std::string& path);

// The table `mmcal bag-info` prints: the bag, its format, size, span and
// message count, then a line a topic (name, type, count, rate, first and
// last time after the bag's start, role), then the topic each role would
// take in `mmcal import` and the warnings.
std::string FormatBagSummary(const BagSummary& summary);

}  // namespace mmcal
