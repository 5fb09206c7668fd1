// The messages a rotating-lidar + stereo-camera rig records, as plain
// structs, and their ROS 1 and CDR (de)serializers (docs/bags.md,
// "Messages"). ROS 1 serialization: little-endian, no alignment, a string is
// a uint32 length and its bytes, a variable-length array a uint32 count and
// its elements. CDR (XCDR1 little-endian, what ROS 2 Humble writes): a
// 4-byte encapsulation header (00 01 00 00), then each primitive aligned to
// its own size (8 for float64) counted from the end of that header; a string
// is a uint32 length that counts its terminating NUL, the bytes and the NUL.
//
// Decode takes `where` for its messages ("scan.bag: topic '/scan' message
// 3"); bad bytes (too few, a count larger than the bytes left, bytes left
// over, an unsupported image encoding) throw InputError naming it and the
// field. Stamps are nanoseconds since the epoch; ROS 1's time (uint32
// seconds, uint32 nanoseconds) and ROS 2's (int32 seconds, uint32
// nanoseconds) are converted at the border.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "calib/bag/byte_io.h"
#include "calib/bag/message_types.h"

namespace mmcal {

// std_msgs/Header. ROS 2's has no seq (written as nothing, read as 0).
struct MsgHeader {
  uint32_t seq = 0;
  int64_t stamp_ns = 0;
  std::string frame_id;
};

// sensor_msgs/LaserScan. Invalid returns are NaN or +-inf in ranges_m, as
// the drivers write them.
struct LaserScanMsg {
  MsgHeader header;
  float angle_min_rad = 0.0f;
  float angle_max_rad = 0.0f;
  float angle_increment_rad = 0.0f;
  float time_increment_s = 0.0f;  // between two returns of the scan
  float scan_time_s = 0.0f;       // between two scans
  float range_min_m = 0.0f;
  float range_max_m = 0.0f;
  std::vector<float> ranges_m;
  std::vector<float> intensities;  // device units; may be empty
};

// sensor_msgs/JointState: position in rad (or m), velocity in rad/s (or
// m/s), effort in N m (or N); each array empty or as long as the names.
struct JointStateMsg {
  MsgHeader header;
  std::vector<std::string> name;
  std::vector<double> position;
  std::vector<double> velocity;
  std::vector<double> effort;
};

// dynamixel_msgs/JointState (ROS 1 only), as dynamixel_controllers
// publishes it on /<controller>/state; angles in rad.
struct DynamixelJointStateMsg {
  MsgHeader header;
  std::string name;
  std::vector<int32_t> motor_ids;
  std::vector<int32_t> motor_temps;  // degrees Celsius, as motor_ids
  double goal_pos_rad = 0.0;
  double current_pos_rad = 0.0;
  double error_rad = 0.0;  // current minus goal
  double velocity_rad_s = 0.0;
  double load = 0.0;  // ratio of the applied torque to the maximum
  bool is_moving = false;
};

// std_msgs/Float64.
struct Float64Msg {
  double data = 0.0;
};

// sensor_msgs/Image with encoding mono8, mono16, bgr8 or rgb8; data holds
// height_px rows of step_bytes.
struct ImageMsg {
  MsgHeader header;
  uint32_t height_px = 0;
  uint32_t width_px = 0;
  std::string encoding;
  uint8_t is_bigendian = 0;
  uint32_t step_bytes = 0;
  std::vector<uint8_t> data;
};

// sensor_msgs/RegionOfInterest.
struct RegionOfInterestMsg {
  uint32_t x_offset_px = 0;
  uint32_t y_offset_px = 0;
  uint32_t height_px = 0;
  uint32_t width_px = 0;
  bool do_rectify = false;
};

// sensor_msgs/CameraInfo (ROS 1's D, K, R, P are ROS 2's d, k, r, p).
struct CameraInfoMsg {
  MsgHeader header;
  uint32_t height_px = 0;
  uint32_t width_px = 0;
  std::string distortion_model;  // "plumb_bob", "rational_polynomial", ...
  std::vector<double> d;
  std::array<double, 9> k{};   // 3x3 row-major
  std::array<double, 9> r{};   // 3x3 row-major
  std::array<double, 12> p{};  // 3x4 row-major
  uint32_t binning_x = 0;
  uint32_t binning_y = 0;
  RegionOfInterestMsg roi;
};

// The type of each struct (for TopicSpec and for checking a topic's type).
const MessageTypeInfo& TypeOf(const MsgHeader&);
const MessageTypeInfo& TypeOf(const LaserScanMsg&);
const MessageTypeInfo& TypeOf(const JointStateMsg&);
const MessageTypeInfo& TypeOf(const DynamixelJointStateMsg&);
const MessageTypeInfo& TypeOf(const Float64Msg&);
const MessageTypeInfo& TypeOf(const ImageMsg&);
const MessageTypeInfo& TypeOf(const CameraInfoMsg&);

// The message's bytes. Throws InputError for a value the serialization
// cannot hold (a stamp before 1970 or after 2106 in ROS 1, after 2038 in
// ROS 2; an image whose data is not height_px * step_bytes).
// DynamixelJointStateMsg has no CDR form (CHECK).
std::string Encode(const MsgHeader& m, Serialization s);
std::string Encode(const LaserScanMsg& m, Serialization s);
std::string Encode(const JointStateMsg& m, Serialization s);
std::string Encode(const DynamixelJointStateMsg& m, Serialization s);
std::string Encode(const Float64Msg& m, Serialization s);
std::string Encode(const ImageMsg& m, Serialization s);
std::string Encode(const CameraInfoMsg& m, Serialization s);

// Reads the whole of `bytes` into *m (CDR may end in up to 7 bytes of
// padding; ROS 1 must end exactly).
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            MsgHeader* m);
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            LaserScanMsg* m);
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            JointStateMsg* m);
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            DynamixelJointStateMsg* m);
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            Float64Msg* m);
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            ImageMsg* m);
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            CameraInfoMsg* m);

// Bytes per pixel of a supported image encoding (mono8 1, mono16 2, bgr8 and
// rgb8 3); 0 for any other.
int ImageBytesPerPixel(const std::string& encoding);

// Why `m` is not a well-formed image ("" when it is): an unsupported
// encoding, a step shorter than a row, data that is not height * step.
std::string ImageProblem(const ImageMsg& m);

}  // namespace mmcal
