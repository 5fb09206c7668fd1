// Test-only: the messages of a rotating-lidar + stereo rig's recording, with
// values that float32 and decimal text hold exactly, so that an independent
// writer (scripts/rosbag_fixture.py writes the same ones with python3-rosbag)
// and mmcal agree bit for bit; and a check that a bag holds them.
#pragma once

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "calib/bag/bag.h"
#include "calib/bag/messages.h"

namespace mmcal {
namespace rig_test {

constexpr int64_t kNsPerS = 1000000000;
constexpr int64_t kFirstS = 1700000000;

// A fixture with a fresh directory per test (named by `prefix`, the
// process and the test), removed afterwards.
class ScratchDirTest : public ::testing::Test {
 protected:
  explicit ScratchDirTest(std::string prefix) : prefix_(std::move(prefix)) {}
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           (prefix_ + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const {
    return (dir_ / name).string();
  }

  std::filesystem::path dir_;

 private:
  std::string prefix_;
};

// The topics, in the order they are written for each index.
struct RigTopic {
  const char* name;
  const char* ros1_type;
  int64_t stamp_offset_ns;     // of the message's header stamp after the second
  const char* image_encoding;  // images only
};

inline const std::vector<RigTopic>& Topics() {
  static const std::vector<RigTopic> topics = {
      {"/scan", "sensor_msgs/LaserScan", 123456789, ""},
      {"/tilt_controller/state", "dynamixel_msgs/JointState", 500000000, ""},
      {"/mynteye/left/image_mono", "sensor_msgs/Image", 250000000, "mono8"},
      {"/mynteye/left/image_mono16", "sensor_msgs/Image", 250000000, "mono16"},
      {"/mynteye/left/image_color", "sensor_msgs/Image", 250000000, "bgr8"},
      {"/mynteye/right/image_rgb", "sensor_msgs/Image", 260000000, "rgb8"},
      {"/mynteye/left/camera_info", "sensor_msgs/CameraInfo", 250000000, ""},
      {"/joint_states", "sensor_msgs/JointState", 750000000, ""},
      {"/tilt_angle", "std_msgs/Float64", 0, ""},
  };
  return topics;
}

inline MsgHeader HeaderOf(const RigTopic& t, int i, const char* frame) {
  MsgHeader h;
  h.seq = static_cast<uint32_t>(i);
  h.stamp_ns = (kFirstS + i) * kNsPerS + t.stamp_offset_ns;
  h.frame_id = frame;
  return h;
}

// The receive time: 10 ms after the header stamp.
inline int64_t ReceiveNs(const RigTopic& t, int i) {
  return (kFirstS + i) * kNsPerS + t.stamp_offset_ns + 10000000;
}

inline LaserScanMsg Scan(int i) {
  LaserScanMsg m;
  m.header = HeaderOf(Topics()[0], i, "laser");
  m.angle_min_rad = -2.09375f;
  m.angle_max_rad = 2.09375f;
  m.angle_increment_rad = 0.005859375f;
  m.time_increment_s = 1.52587890625e-05f;
  m.scan_time_s = 0.03125f;
  m.range_min_m = 0.015625f;
  m.range_max_m = 5.5f;
  const float inf = std::numeric_limits<float>::infinity();
  m.ranges_m = {1.25f + i, std::numeric_limits<float>::quiet_NaN(),
                inf,       -inf,
                0.5f,      5.59375f};
  if (i % 2 == 1) m.intensities = {100, 200, 300, 400, 500, 600};
  return m;
}

inline DynamixelJointStateMsg Tilt(int i) {
  DynamixelJointStateMsg m;
  m.header = HeaderOf(Topics()[1], i, "");
  m.name = "tilt_joint";
  m.motor_ids = {7};
  m.motor_temps = {38 + i};
  m.goal_pos_rad = -0.25 + 0.5 * i;
  m.current_pos_rad = m.goal_pos_rad + 0.0625;
  m.error_rad = 0.0625;
  m.velocity_rad_s = 0.1 * (i + 1);
  m.load = -0.03125 * i;
  m.is_moving = i % 2 == 1;
  return m;
}

inline ImageMsg Image(const RigTopic& t, int i) {
  ImageMsg m;
  m.header = HeaderOf(t, i, "mynteye_left");
  m.height_px = 4;
  m.width_px = 6;
  m.encoding = t.image_encoding;
  m.step_bytes = 6 * ImageBytesPerPixel(m.encoding);
  m.data.resize(m.step_bytes * m.height_px);
  for (size_t k = 0; k < m.data.size(); ++k) m.data[k] = (k + 10 * i) & 0xff;
  return m;
}

inline CameraInfoMsg Info(int i) {
  CameraInfoMsg m;
  m.header = HeaderOf(Topics()[6], i, "mynteye_left");
  m.height_px = 480;
  m.width_px = 752;
  m.distortion_model = "plumb_bob";
  m.d = {-0.3, 0.1, 0.001, -0.002, 0.0};
  m.k = {700.5, 0, 376.25, 0, 701.5, 240.75, 0, 0, 1};
  m.r = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.p = {700.5, 0, 376.25, 0, 0, 701.5, 240.75, 0, 0, 0, 1, 0};
  return m;
}

inline JointStateMsg Joints(int i) {
  JointStateMsg m;
  m.header = HeaderOf(Topics()[7], i, "");
  m.name = {"tilt_joint"};
  m.position = {0.1 * i};
  m.velocity = {0.2};
  return m;
}

inline Float64Msg Angle(int i) {
  Float64Msg m;
  m.data = 0.5 * i - 1.0;
  return m;
}

// Message `i` of topic `t`, serialized.
inline std::string Encoded(const RigTopic& t, int i, Serialization s) {
  const std::string type = t.ros1_type;
  if (type == "sensor_msgs/LaserScan") return Encode(Scan(i), s);
  if (type == "dynamixel_msgs/JointState") return Encode(Tilt(i), s);
  if (type == "sensor_msgs/Image") return Encode(Image(t, i), s);
  if (type == "sensor_msgs/CameraInfo") return Encode(Info(i), s);
  if (type == "sensor_msgs/JointState") return Encode(Joints(i), s);
  return Encode(Angle(i), s);
}

// The topics a bag of `s` can hold (no dynamixel_msgs in ROS 2).
inline std::vector<RigTopic> TopicsFor(Serialization s) {
  std::vector<RigTopic> out;
  for (const RigTopic& t : Topics()) {
    if (s == Serialization::kCdr &&
        std::string(t.ros1_type) == "dynamixel_msgs/JointState") {
      continue;
    }
    out.push_back(t);
  }
  return out;
}

// Writes `n` messages on every topic to `path`.
inline void WriteRig(const std::string& path, const BagWriteOptions& options,
                     int n) {
  const Serialization s = options.MessageSerialization();
  std::unique_ptr<BagWriter> writer = CreateBag(path, options);
  for (const RigTopic& t : TopicsFor(s)) {
    writer->AddTopic(KnownTopicSpec(t.name, t.ros1_type, s));
  }
  for (int i = 0; i < n; ++i) {
    for (const RigTopic& t : TopicsFor(s)) {
      const std::string bytes = Encoded(t, i, s);
      writer->Write(t.name, ReceiveNs(t, i), ByteSpan(bytes));
    }
  }
  writer->Close();
}

// Checks that `bag` holds WriteRig's `n` messages a topic: the topics' types,
// encodings, counts and times, and every message's bytes decoded equal to
// what was written (NaN ranges included, bit for bit).
inline void ExpectRig(BagReader* bag, Serialization s, int n) {
  const std::vector<RigTopic> topics = TopicsFor(s);
  const std::vector<TopicInfo> infos = bag->Topics();
  ASSERT_EQ(infos.size(), topics.size());
  for (const RigTopic& t : topics) {
    const TopicInfo* info = nullptr;
    for (const TopicInfo& ti : infos) {
      if (ti.name == t.name) info = &ti;
    }
    ASSERT_NE(info, nullptr) << t.name;
    const MessageTypeInfo* type = FindMessageType(t.ros1_type);
    EXPECT_EQ(info->type, TypeNameFor(*type, s)) << t.name;
    EXPECT_EQ(info->encoding, SerializationName(s)) << t.name;
    EXPECT_EQ(info->message_count, static_cast<uint64_t>(n)) << t.name;
    EXPECT_EQ(info->first_stamp_ns, ReceiveNs(t, 0)) << t.name;
    EXPECT_EQ(info->last_stamp_ns, ReceiveNs(t, n - 1)) << t.name;
    if (s == Serialization::kRos1 && bag->format() == BagFormat::kRos1) {
      EXPECT_EQ(info->md5sum, type->ros1_md5sum) << t.name;
      EXPECT_EQ(info->definition, type->ros1_definition) << t.name;
    }
  }
  std::map<std::string, int> seen;
  int total = 0;
  bag->ForEachMessage(
      {}, [&](const std::string& topic, int64_t t_ns, ByteSpan data) {
        const RigTopic* t = nullptr;
        for (const RigTopic& rt : topics) {
          if (topic == rt.name) t = &rt;
        }
        ASSERT_NE(t, nullptr) << topic;
        const int i = seen[topic]++;
        ++total;
        EXPECT_EQ(t_ns, ReceiveNs(*t, i)) << topic << " " << i;
        // Decoded and encoded again: equal bytes mean equal fields (and NaN's
        // bits), the decoder having accepted every byte.
        const std::string expected = Encoded(*t, i, s);
        const std::string type = t->ros1_type;
        std::string again;
        const std::string where = topic + " " + std::to_string(i);
        if (type == "sensor_msgs/LaserScan") {
          LaserScanMsg m;
          Decode(data, s, where, &m);
          again = Encode(m, s);
        } else if (type == "dynamixel_msgs/JointState") {
          DynamixelJointStateMsg m;
          Decode(data, s, where, &m);
          again = Encode(m, s);
        } else if (type == "sensor_msgs/Image") {
          ImageMsg m;
          Decode(data, s, where, &m);
          again = Encode(m, s);
        } else if (type == "sensor_msgs/CameraInfo") {
          CameraInfoMsg m;
          Decode(data, s, where, &m);
          again = Encode(m, s);
        } else if (type == "sensor_msgs/JointState") {
          JointStateMsg m;
          Decode(data, s, where, &m);
          again = Encode(m, s);
        } else {
          Float64Msg m;
          Decode(data, s, where, &m);
          again = Encode(m, s);
        }
        EXPECT_EQ(again, expected) << where;
        EXPECT_EQ(data.ToString(), expected) << where;
      });
  EXPECT_EQ(total, n * static_cast<int>(topics.size()));
}

}  // namespace rig_test
}  // namespace mmcal
