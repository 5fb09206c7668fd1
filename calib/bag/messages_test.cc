// Tests of the message (de)serializers: round trips of every type in ROS 1
// and CDR, the exact bytes of small messages (CDR's encapsulation header,
// alignment counted after it, strings with their NUL), and hostile bytes:
// every truncation of every message, counts larger than the bytes left,
// bytes left over, a wrong encapsulation, bad images, random bytes.
#include "calib/bag/messages.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

using ::testing::HasSubstr;

constexpr float kInfF = std::numeric_limits<float>::infinity();
constexpr float kNaNF = std::numeric_limits<float>::quiet_NaN();
const Serialization kBoth[] = {Serialization::kRos1, Serialization::kCdr};

MsgHeader Header(const std::string& frame) {
  MsgHeader h;
  h.seq = 42;
  h.stamp_ns = 1700000000123456789LL;
  h.frame_id = frame;
  return h;
}

LaserScanMsg Scan() {
  LaserScanMsg m;
  m.header = Header("laser");
  m.angle_min_rad = -2.0943951f;
  m.angle_max_rad = 2.0943951f;
  m.angle_increment_rad = 0.00613592315f;
  m.time_increment_s = 1.736e-5f;
  m.scan_time_s = 0.1f;
  m.range_min_m = 0.02f;
  m.range_max_m = 5.6f;
  m.ranges_m = {1.5f, kNaNF, kInfF, -kInfF, 0.25f};
  m.intensities = {1.0f, 2.0f, 3.0f, 4.0f, 5.0f};
  return m;
}

DynamixelJointStateMsg Dynamixel() {
  DynamixelJointStateMsg m;
  m.header = Header("");
  m.name = "tilt_joint";
  m.motor_ids = {7};
  m.motor_temps = {41};
  m.goal_pos_rad = 0.5;
  m.current_pos_rad = 0.4875;
  m.error_rad = -0.0125;
  m.velocity_rad_s = -0.3;
  m.load = 0.125;
  m.is_moving = true;
  return m;
}

JointStateMsg Joints() {
  JointStateMsg m;
  m.header = Header("base");
  m.name = {"tilt_joint", "pan"};
  m.position = {0.25, -1.0};
  m.velocity = {0.5, 0.0};
  return m;
}

ImageMsg Image(const std::string& encoding) {
  ImageMsg m;
  m.header = Header("mynteye_left");
  m.height_px = 3;
  m.width_px = 5;
  m.encoding = encoding;
  m.step_bytes = 5 * ImageBytesPerPixel(encoding) + 1;  // a padded row
  m.data.resize(m.step_bytes * m.height_px);
  for (size_t i = 0; i < m.data.size(); ++i) m.data[i] = (i * 7) & 0xff;
  return m;
}

CameraInfoMsg Info() {
  CameraInfoMsg m;
  m.header = Header("mynteye_left");
  m.height_px = 480;
  m.width_px = 752;
  m.distortion_model = "plumb_bob";
  m.d = {-0.3, 0.1, 0.001, -0.002, 0.0};
  m.k = {700, 0, 376, 0, 701, 240, 0, 0, 1};
  m.r = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.p = {700, 0, 376, -84, 0, 701, 240, 0, 0, 0, 1, 0};
  m.binning_x = 1;
  m.binning_y = 2;
  m.roi = {1, 2, 3, 4, true};
  return m;
}

void ExpectEq(const MsgHeader& a, const MsgHeader& b, Serialization s) {
  EXPECT_EQ(a.seq, s == Serialization::kRos1 ? b.seq : 0u);
  EXPECT_EQ(a.stamp_ns, b.stamp_ns);
  EXPECT_EQ(a.frame_id, b.frame_id);
}

// Floats equal bit for bit (NaN included).
void ExpectSameFloats(const std::vector<float>& a,
                      const std::vector<float>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(std::memcmp(&a[i], &b[i], sizeof(float)), 0) << i;
  }
}

template <class M>
M RoundTrip(const M& m, Serialization s) {
  M out;
  Decode(ByteSpan(Encode(m, s)), s, "test", &out);
  return out;
}

TEST(BagMessages, LaserScanRoundTripsWithNaNAndInfinities) {
  for (Serialization s : kBoth) {
    const LaserScanMsg m = Scan();
    const LaserScanMsg out = RoundTrip(m, s);
    ExpectEq(out.header, m.header, s);
    EXPECT_EQ(out.angle_min_rad, m.angle_min_rad);
    EXPECT_EQ(out.angle_max_rad, m.angle_max_rad);
    EXPECT_EQ(out.angle_increment_rad, m.angle_increment_rad);
    EXPECT_EQ(out.time_increment_s, m.time_increment_s);
    EXPECT_EQ(out.scan_time_s, m.scan_time_s);
    EXPECT_EQ(out.range_min_m, m.range_min_m);
    EXPECT_EQ(out.range_max_m, m.range_max_m);
    ExpectSameFloats(out.ranges_m, m.ranges_m);
    EXPECT_TRUE(std::isnan(out.ranges_m[1]));
    EXPECT_EQ(out.ranges_m[2], kInfF);
    EXPECT_EQ(out.ranges_m[3], -kInfF);
    ExpectSameFloats(out.intensities, m.intensities);
  }
}

TEST(BagMessages, EveryOtherTypeRoundTrips) {
  for (Serialization s : kBoth) {
    const JointStateMsg j = RoundTrip(Joints(), s);
    ExpectEq(j.header, Joints().header, s);
    EXPECT_EQ(j.name, Joints().name);
    EXPECT_EQ(j.position, Joints().position);
    EXPECT_EQ(j.velocity, Joints().velocity);
    EXPECT_TRUE(j.effort.empty());

    Float64Msg f;
    f.data = -1.0 / 3.0;
    EXPECT_EQ(RoundTrip(f, s).data, f.data);

    for (const char* encoding : {"mono8", "mono16", "bgr8", "rgb8"}) {
      const ImageMsg im = Image(encoding);
      const ImageMsg out = RoundTrip(im, s);
      ExpectEq(out.header, im.header, s);
      EXPECT_EQ(out.height_px, im.height_px);
      EXPECT_EQ(out.width_px, im.width_px);
      EXPECT_EQ(out.encoding, im.encoding);
      EXPECT_EQ(out.step_bytes, im.step_bytes);
      EXPECT_EQ(out.data, im.data);
    }

    const CameraInfoMsg c = RoundTrip(Info(), s);
    ExpectEq(c.header, Info().header, s);
    EXPECT_EQ(c.height_px, 480u);
    EXPECT_EQ(c.width_px, 752u);
    EXPECT_EQ(c.distortion_model, "plumb_bob");
    EXPECT_EQ(c.d, Info().d);
    EXPECT_EQ(c.k, Info().k);
    EXPECT_EQ(c.r, Info().r);
    EXPECT_EQ(c.p, Info().p);
    EXPECT_EQ(c.binning_x, 1u);
    EXPECT_EQ(c.binning_y, 2u);
    EXPECT_EQ(c.roi.x_offset_px, 1u);
    EXPECT_EQ(c.roi.width_px, 4u);
    EXPECT_TRUE(c.roi.do_rectify);

    const MsgHeader h = RoundTrip(Header("x"), s);
    ExpectEq(h, Header("x"), s);
  }
  const DynamixelJointStateMsg d = RoundTrip(Dynamixel(), Serialization::kRos1);
  EXPECT_EQ(d.header.seq, 42u);
  EXPECT_EQ(d.name, "tilt_joint");
  EXPECT_EQ(d.motor_ids, std::vector<int32_t>{7});
  EXPECT_EQ(d.motor_temps, std::vector<int32_t>{41});
  EXPECT_EQ(d.goal_pos_rad, 0.5);
  EXPECT_EQ(d.current_pos_rad, 0.4875);
  EXPECT_EQ(d.error_rad, -0.0125);
  EXPECT_EQ(d.velocity_rad_s, -0.3);
  EXPECT_EQ(d.load, 0.125);
  EXPECT_TRUE(d.is_moving);
}

std::vector<uint8_t> Bytes(const std::string& s) {
  return std::vector<uint8_t>(s.begin(), s.end());
}

TEST(BagMessages, Float64AndHeaderBytes) {
  Float64Msg f;
  f.data = 1.0;  // 3ff0000000000000
  EXPECT_EQ(Bytes(Encode(f, Serialization::kRos1)),
            (std::vector<uint8_t>{0, 0, 0, 0, 0, 0, 0xf0, 0x3f}));
  EXPECT_EQ(Bytes(Encode(f, Serialization::kCdr)),
            (std::vector<uint8_t>{0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0xf0, 0x3f}));
  MsgHeader h;
  h.seq = 3;
  h.stamp_ns = 5 * 1000000000LL + 6;
  h.frame_id = "ab";
  // ROS 1: seq, sec, nsec, length 2, "ab".
  EXPECT_EQ(Bytes(Encode(h, Serialization::kRos1)),
            (std::vector<uint8_t>{3, 0, 0, 0, 5, 0, 0, 0, 6, 0, 0, 0, 2, 0, 0,
                                  0, 'a', 'b'}));
  // CDR: header, sec, nanosec, length 3 (with the NUL), "ab\0"; no seq.
  EXPECT_EQ(Bytes(Encode(h, Serialization::kCdr)),
            (std::vector<uint8_t>{0, 1, 0, 0, 5, 0, 0, 0, 6, 0, 0, 0, 3, 0, 0,
                                  0, 'a', 'b', 0}));
}

TEST(BagMessages, CdrAlignsFromTheEndOfTheEncapsulationHeader) {
  JointStateMsg m;
  m.header.stamp_ns = 1000000002;  // 1 s, 2 ns
  m.header.frame_id = "abcde";
  m.position = {1.5};
  const std::string b = Encode(m, Serialization::kCdr);
  // Payload offsets (after the 4-byte header): sec 0, nanosec 4, length 8,
  // "abcde\0" 12..17, 2 bytes of padding, name count 20, position count 24,
  // 4 bytes of padding to the float64 at 32, velocity count 40, effort 44.
  ASSERT_EQ(b.size(), 4u + 48u);
  const auto at = [&](size_t payload_offset) {
    return static_cast<uint8_t>(b[4 + payload_offset]);
  };
  EXPECT_EQ(at(8), 6);  // "abcde" + NUL
  EXPECT_EQ(at(17), 0);
  EXPECT_EQ(at(18), 0);
  EXPECT_EQ(at(19), 0);
  EXPECT_EQ(at(20), 0);  // no names
  EXPECT_EQ(at(24), 1);  // one position
  for (size_t i = 28; i < 32; ++i) EXPECT_EQ(at(i), 0) << i;
  double v;
  std::memcpy(&v, b.data() + 4 + 32, 8);
  EXPECT_EQ(v, 1.5);
  // ROS 1 has no alignment: seq 4, time 8, length 4 + 5, counts, 8 bytes.
  EXPECT_EQ(Encode(m, Serialization::kRos1).size(), 4u + 8 + 9 + 4 + 4 + 8 + 8);
}

// Every prefix of a message's bytes is rejected as too short, never read
// past its end.
template <class M>
void ExpectEveryTruncationRejected(const M& m, Serialization s) {
  const std::string bytes = Encode(m, s);
  // CDR may legitimately end in padding: cut at least 8 bytes.
  const size_t keep_max = bytes.size() - (s == Serialization::kCdr ? 8 : 1);
  for (size_t n = 0; n <= keep_max; ++n) {
    M out;
    EXPECT_THROW(
        Decode(ByteSpan(reinterpret_cast<const uint8_t*>(bytes.data()), n), s,
               "cut.bag: topic '/t'", &out),
        InputError)
        << n << " of " << bytes.size();
  }
}

TEST(BagMessages, EveryTruncationIsAnInputError) {
  for (Serialization s : kBoth) {
    ExpectEveryTruncationRejected(Scan(), s);
    ExpectEveryTruncationRejected(Joints(), s);
    ExpectEveryTruncationRejected(Image("bgr8"), s);
    ExpectEveryTruncationRejected(Info(), s);
    ExpectEveryTruncationRejected(Header("abc"), s);
  }
  ExpectEveryTruncationRejected(Dynamixel(), Serialization::kRos1);
}

TEST(BagMessages, CountLargerThanTheBytesLeftNamesTheField) {
  std::string b = Encode(Scan(), Serialization::kRos1);
  // seq 4, time 8, frame_id 4 + 5, seven floats: the ranges count at 49.
  const size_t count_at = 4 + 8 + 4 + 5 + 7 * 4;
  ASSERT_EQ(static_cast<uint8_t>(b[count_at]), 5);
  b[count_at + 3] = 0x7f;  // 2^31 - 1 + ... elements
  LaserScanMsg out;
  try {
    Decode(ByteSpan(b), Serialization::kRos1, "scan.bag: topic '/scan'", &out);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("scan.bag: topic '/scan'"));
    EXPECT_THAT(e.what(), HasSubstr("field 'ranges at offset 53'"));
    EXPECT_THAT(e.what(), HasSubstr("elements of 4 bytes"));
  }
  // A string whose length runs past the end.
  std::string h = Encode(Header("laser"), Serialization::kRos1);
  h[12] = static_cast<char>(0xff);
  MsgHeader header;
  EXPECT_THROW(Decode(ByteSpan(h), Serialization::kRos1, "x", &header),
               InputError);
}

TEST(BagMessages, LeftoverBytesWrongEncapsulationAndBadImagesAreErrors) {
  std::string b = Encode(Scan(), Serialization::kRos1) + "x";
  LaserScanMsg scan;
  try {
    Decode(ByteSpan(b), Serialization::kRos1, "a.bag", &scan);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("1 bytes left"));
  }
  std::string cdr = Encode(Scan(), Serialization::kCdr);
  cdr[1] = 0x00;  // big-endian CDR
  try {
    Decode(ByteSpan(cdr), Serialization::kCdr, "a.db3", &scan);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("CDR encapsulation"));
    EXPECT_THAT(e.what(), HasSubstr("got 00 00"));
  }
  ImageMsg bad = Image("mono8");
  bad.data.pop_back();
  EXPECT_THROW(Encode(bad, Serialization::kRos1), InputError);
  bad = Image("mono8");
  bad.encoding = "yuv422";
  EXPECT_THAT(ImageProblem(bad), HasSubstr("yuv422"));
  EXPECT_THROW(Encode(bad, Serialization::kCdr), InputError);
  // An image whose data does not fill height * step, read from bytes.
  ImageMsg out;
  std::string taller = Encode(Image("mono16"), Serialization::kRos1);
  const size_t height_at = 4 + 8 + 4 + 12;  // after the header
  taller[height_at] = 4;
  try {
    Decode(ByteSpan(taller), Serialization::kRos1, "cam.bag", &out);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("4 rows"));
  }
}

TEST(BagMessages, StampsOutsideTheSerializationAreErrors) {
  MsgHeader h;
  h.stamp_ns = -1500000000;  // 1969: fine in ROS 2, not in ROS 1
  EXPECT_THROW(Encode(h, Serialization::kRos1), InputError);
  EXPECT_EQ(RoundTrip(h, Serialization::kCdr).stamp_ns, -1500000000);
  h.stamp_ns = (int64_t{1} << 32) * 1000000000LL;  // 2106
  EXPECT_THROW(Encode(h, Serialization::kRos1), InputError);
  EXPECT_THROW(Encode(h, Serialization::kCdr), InputError);
  DynamixelJointStateMsg d;
  EXPECT_THROW(Decode(ByteSpan(Encode(d, Serialization::kRos1)),
                      Serialization::kCdr, "x", &d),
               InputError);
}

// Random bytes: each decoder returns or throws InputError, never reads out
// of bounds (ASan) or allocates from a wild count.
TEST(BagMessages, RandomBytesNeverCrash) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 3000; ++trial) {
    std::string b(rng() % 200, '\0');
    for (char& c : b) c = static_cast<char>(rng() & 0xff);
    if (trial % 2 == 0 && b.size() >= 4) b.replace(0, 4, "\x00\x01\x00\x00", 4);
    const Serialization s = kBoth[trial % 2];
    const ByteSpan span(b);
    LaserScanMsg l;
    JointStateMsg j;
    ImageMsg im;
    CameraInfoMsg ci;
    DynamixelJointStateMsg d;
    try {
      Decode(span, s, "fuzz", &l);
    } catch (const InputError&) {
    }
    try {
      Decode(span, s, "fuzz", &j);
    } catch (const InputError&) {
    }
    try {
      Decode(span, s, "fuzz", &im);
    } catch (const InputError&) {
    }
    try {
      Decode(span, s, "fuzz", &ci);
    } catch (const InputError&) {
    }
    try {
      Decode(span, s, "fuzz", &d);
    } catch (const InputError&) {
    }
  }
}

TEST(BagMessages, KnownTypesHaveBothNamesAndRos1Definitions) {
  ASSERT_EQ(KnownMessageTypes().size(), 7u);
  const MessageTypeInfo* scan = FindMessageType("sensor_msgs/msg/LaserScan");
  ASSERT_NE(scan, nullptr);
  EXPECT_EQ(scan, FindMessageType("sensor_msgs/LaserScan"));
  EXPECT_STREQ(scan->ros1_md5sum, "90c7ef2dc6895d81024acba2ac42f369");
  EXPECT_THAT(scan->ros1_definition, HasSubstr("MSG: std_msgs/Header"));
  EXPECT_THAT(scan->ros2_definition, HasSubstr("MSG: builtin_interfaces/Time"));
  EXPECT_EQ(&TypeOf(DynamixelJointStateMsg()),
            FindMessageType("dynamixel_msgs/JointState"));
  EXPECT_STREQ(TypeOf(DynamixelJointStateMsg()).ros2_name, "");
  EXPECT_EQ(FindMessageType("sensor_msgs/PointCloud2"), nullptr);
  EXPECT_EQ(FindMessageType(""), nullptr);
}

}  // namespace
}  // namespace mmcal
