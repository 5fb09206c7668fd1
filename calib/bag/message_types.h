// The message types mmcal's bags carry (docs/bags.md, "Messages"): their ROS 1
// and ROS 2 names, the ROS 1 md5sum and the definitions a writer stores with
// them (a ROS 1 connection header's message_definition, an MCAP schema).
// The ROS 1 definitions are the text that rosbag writes for these types (the
// .msg file and its dependencies, comments included); their md5sums are the
// ones rosbag computes (calib/bag/rosbag_python_test.cc checks both against
// python3-rosbag). The ROS 2 definitions are the .msg files of Humble without
// their comments, in the ros2msg layout (docs/bags.md).
#pragma once

#include <string>
#include <vector>

namespace mmcal {

// How a message's bytes are laid out: ROS 1 serialization or CDR (XCDR1,
// little-endian, with its 4-byte encapsulation header).
enum class Serialization { kRos1, kCdr };

// "ros1" or "cdr", the encoding names of MCAP and rosbag2.
const char* SerializationName(Serialization serialization);

struct MessageTypeInfo {
  const char* ros1_name;        // "sensor_msgs/LaserScan"
  const char* ros2_name;        // "sensor_msgs/msg/LaserScan"; "" if none
  const char* ros1_md5sum;      // what rosbag computes from the definition
  const char* ros1_definition;  // the message_definition rosbag writes
  const char* ros2_definition;  // ros2msg schema text; "" if none
};

// std_msgs/Header, std_msgs/Float64, sensor_msgs/LaserScan,
// sensor_msgs/JointState, dynamixel_msgs/JointState (ROS 1 only),
// sensor_msgs/Image, sensor_msgs/CameraInfo.
const std::vector<MessageTypeInfo>& KnownMessageTypes();

// The type named `name` in either spelling ("sensor_msgs/LaserScan",
// "sensor_msgs/msg/LaserScan"); nullptr when it is not one of the above.
const MessageTypeInfo* FindMessageType(const std::string& name);

// The name a bag of `serialization` uses for the type: the ROS 1 name, or
// the ROS 2 name for CDR ("" when the type has none).
std::string TypeNameFor(const MessageTypeInfo& type,
                        Serialization serialization);

}  // namespace mmcal
