#include "calib/bag/messages.h"

#include <limits>

#include <glog/logging.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

constexpr int64_t kMsgNsPerS = 1000000000;

// Writes the fields a Visit function walks. The message is passed by
// non-const reference so that one Visit serves reading and writing; the
// writer never changes it.
class MsgWriter {
 public:
  explicit MsgWriter(Serialization s) : cdr_(s == Serialization::kCdr) {
    if (cdr_) out_.assign("\x00\x01\x00\x00", 4);
    origin_ = out_.size();
  }
  bool cdr() const { return cdr_; }
  std::string Take() { return std::move(out_); }

  void U8(uint8_t& v, const char*) { w_.U8(v); }
  void Bool(bool& v, const char*) { w_.U8(v ? 1 : 0); }
  void U32(uint32_t& v, const char*) { Align(4), w_.U32(v); }
  void I32(int32_t& v, const char*) { Align(4), w_.I32(v); }
  void F32(float& v, const char*) { Align(4), w_.F32(v); }
  void F64(double& v, const char*) { Align(8), w_.F64(v); }
  void String(std::string& v, const char* field) {
    CHECK_LT(v.size(), 0xffffffffu) << field;
    Align(4);
    w_.U32(static_cast<uint32_t>(v.size() + (cdr_ ? 1 : 0)));
    w_.Bytes(v);
    if (cdr_) w_.U8(0);
  }
  void Stamp(int64_t& ns, const char* field) {
    int64_t sec = ns / kMsgNsPerS;
    int64_t nsec = ns % kMsgNsPerS;
    if (nsec < 0) sec -= 1, nsec += kMsgNsPerS;
    const bool fits =
        cdr_ ? sec >= std::numeric_limits<int32_t>::min() &&
                   sec <= std::numeric_limits<int32_t>::max()
             : sec >= 0 && sec <= std::numeric_limits<uint32_t>::max();
    if (!fits) {
      throw InputError("message", field,
                       cdr_ ? "a stamp within ROS 2's int32 seconds"
                            : "a stamp within ROS 1's uint32 seconds",
                       std::to_string(ns) + " ns");
    }
    Align(4);
    w_.U32(static_cast<uint32_t>(sec));
    w_.U32(static_cast<uint32_t>(nsec));
  }
  template <typename T>
  void Seq(std::vector<T>& v, const char* field) {
    Count(v.size(), field);
    for (T& e : v) Elem(e, field);
  }
  void Seq(std::vector<uint8_t>& v, const char* field) {
    Count(v.size(), field);
    w_.Bytes(ByteSpan(v.data(), v.size()));
  }
  template <size_t N>
  void Array(std::array<double, N>& a, const char* field) {
    for (double& e : a) F64(e, field);
  }

 private:
  void Align(size_t n) {
    if (cdr_) w_.Align(n, origin_);
  }
  void Count(size_t n, const char* field) {
    CHECK_LE(n, 0xffffffffu) << field;
    uint32_t count = static_cast<uint32_t>(n);
    U32(count, field);
  }
  void Elem(float& v, const char* f) { F32(v, f); }
  void Elem(double& v, const char* f) { F64(v, f); }
  void Elem(int32_t& v, const char* f) { I32(v, f); }
  void Elem(std::string& v, const char* f) { String(v, f); }

  bool cdr_;
  std::string out_;
  ByteWriter w_{&out_};
  size_t origin_ = 0;
};

// Reads the fields a Visit function walks, checking each against the bytes
// left.
class MsgReader {
 public:
  MsgReader(ByteSpan bytes, Serialization s, const std::string& where)
      : cdr_(s == Serialization::kCdr), r_(bytes, where) {
    if (cdr_) {
      const uint8_t b0 = r_.U8("CDR encapsulation");
      const uint8_t b1 = r_.U8("CDR encapsulation");
      r_.U16("CDR encapsulation options");
      if (b0 != 0x00 || b1 != 0x01) {
        throw InputError(where, "CDR encapsulation",
                         "00 01 (XCDR1 little-endian)",
                         Hex(b0) + " " + Hex(b1));
      }
    }
    origin_ = r_.position();
  }
  bool cdr() const { return cdr_; }

  void U8(uint8_t& v, const char* f) { v = r_.U8(f); }
  void Bool(bool& v, const char* f) { v = r_.U8(f) != 0; }
  void U32(uint32_t& v, const char* f) { Align(4, f), v = r_.U32(f); }
  void I32(int32_t& v, const char* f) { Align(4, f), v = r_.I32(f); }
  void F32(float& v, const char* f) { Align(4, f), v = r_.F32(f); }
  void F64(double& v, const char* f) { Align(8, f), v = r_.F64(f); }
  void String(std::string& v, const char* f) {
    Align(4, f);
    const uint32_t n = r_.U32(f);
    const ByteSpan bytes = r_.Bytes(n, f);
    // CDR counts the terminating NUL; be lenient with a writer that omits it.
    size_t length = bytes.size;
    if (cdr_ && length > 0 && bytes.data[length - 1] == 0) --length;
    v.assign(reinterpret_cast<const char*>(bytes.data), length);
  }
  void Stamp(int64_t& ns, const char* f) {
    Align(4, f);
    const uint32_t sec = r_.U32(f);
    const uint32_t nsec = r_.U32(f);
    const int64_t s = cdr_ ? static_cast<int64_t>(static_cast<int32_t>(sec))
                           : static_cast<int64_t>(sec);
    ns = s * kMsgNsPerS + static_cast<int64_t>(nsec);
  }
  template <typename T>
  void Seq(std::vector<T>& v, const char* field) {
    const uint32_t n = Count(MinBytes(T()), field);
    v.resize(n);
    for (T& e : v) Elem(e, field);
  }
  void Seq(std::vector<uint8_t>& v, const char* field) {
    const uint32_t n = Count(1, field);
    const ByteSpan bytes = r_.Bytes(n, field);
    v.assign(bytes.data, bytes.data + bytes.size);
  }
  template <size_t N>
  void Array(std::array<double, N>& a, const char* field) {
    for (double& e : a) F64(e, field);
  }
  // Every byte read (CDR: up to 7 bytes of padding may be left).
  void Finish() {
    const size_t allowed = cdr_ ? 7 : 0;
    if (r_.remaining() > allowed) {
      r_.Fail("end of message", "no bytes after the last field",
              std::to_string(r_.remaining()) + " bytes left");
    }
  }
  [[noreturn]] void Fail(const std::string& field, const std::string& expected,
                         const std::string& got) const {
    r_.Fail(field, expected, got);
  }

 private:
  static std::string Hex(uint8_t b) {
    static const char* digits = "0123456789abcdef";
    return std::string{digits[b >> 4], digits[b & 15]};
  }
  void Align(size_t n, const char* f) {
    if (cdr_) r_.Align(n, origin_, f);
  }
  // A count, checked against the bytes left before anything is allocated.
  uint32_t Count(size_t element_bytes, const char* field) {
    uint32_t n = 0;
    U32(n, field);
    r_.RequireElements(n, element_bytes, field);
    return n;
  }
  static size_t MinBytes(float) { return 4; }
  static size_t MinBytes(double) { return 8; }
  static size_t MinBytes(int32_t) { return 4; }
  static size_t MinBytes(const std::string&) { return 4; }
  void Elem(float& v, const char* f) { F32(v, f); }
  void Elem(double& v, const char* f) { F64(v, f); }
  void Elem(int32_t& v, const char* f) { I32(v, f); }
  void Elem(std::string& v, const char* f) { String(v, f); }

  bool cdr_;
  ByteReader r_;
  size_t origin_ = 0;
};

template <class IO>
void VisitHeader(IO& io, MsgHeader& h) {
  if (!io.cdr()) io.U32(h.seq, "header.seq");
  io.Stamp(h.stamp_ns, "header.stamp");
  io.String(h.frame_id, "header.frame_id");
}

template <class IO>
void Visit(IO& io, MsgHeader& m) {
  VisitHeader(io, m);
}

template <class IO>
void Visit(IO& io, LaserScanMsg& m) {
  VisitHeader(io, m.header);
  io.F32(m.angle_min_rad, "angle_min");
  io.F32(m.angle_max_rad, "angle_max");
  io.F32(m.angle_increment_rad, "angle_increment");
  io.F32(m.time_increment_s, "time_increment");
  io.F32(m.scan_time_s, "scan_time");
  io.F32(m.range_min_m, "range_min");
  io.F32(m.range_max_m, "range_max");
  io.Seq(m.ranges_m, "ranges");
  io.Seq(m.intensities, "intensities");
}

template <class IO>
void Visit(IO& io, JointStateMsg& m) {
  VisitHeader(io, m.header);
  io.Seq(m.name, "name");
  io.Seq(m.position, "position");
  io.Seq(m.velocity, "velocity");
  io.Seq(m.effort, "effort");
}

template <class IO>
void Visit(IO& io, DynamixelJointStateMsg& m) {
  VisitHeader(io, m.header);
  io.String(m.name, "name");
  io.Seq(m.motor_ids, "motor_ids");
  io.Seq(m.motor_temps, "motor_temps");
  io.F64(m.goal_pos_rad, "goal_pos");
  io.F64(m.current_pos_rad, "current_pos");
  io.F64(m.error_rad, "error");
  io.F64(m.velocity_rad_s, "velocity");
  io.F64(m.load, "load");
  io.Bool(m.is_moving, "is_moving");
}

template <class IO>
void Visit(IO& io, Float64Msg& m) {
  io.F64(m.data, "data");
}

template <class IO>
void Visit(IO& io, ImageMsg& m) {
  VisitHeader(io, m.header);
  io.U32(m.height_px, "height");
  io.U32(m.width_px, "width");
  io.String(m.encoding, "encoding");
  io.U8(m.is_bigendian, "is_bigendian");
  io.U32(m.step_bytes, "step");
  io.Seq(m.data, "data");
}

template <class IO>
void Visit(IO& io, RegionOfInterestMsg& m) {
  io.U32(m.x_offset_px, "roi.x_offset");
  io.U32(m.y_offset_px, "roi.y_offset");
  io.U32(m.height_px, "roi.height");
  io.U32(m.width_px, "roi.width");
  io.Bool(m.do_rectify, "roi.do_rectify");
}

template <class IO>
void Visit(IO& io, CameraInfoMsg& m) {
  const bool ros1 = !io.cdr();
  VisitHeader(io, m.header);
  io.U32(m.height_px, "height");
  io.U32(m.width_px, "width");
  io.String(m.distortion_model, "distortion_model");
  io.Seq(m.d, ros1 ? "D" : "d");
  io.Array(m.k, ros1 ? "K" : "k");
  io.Array(m.r, ros1 ? "R" : "r");
  io.Array(m.p, ros1 ? "P" : "p");
  io.U32(m.binning_x, "binning_x");
  io.U32(m.binning_y, "binning_y");
  Visit(io, m.roi);
}

template <class M>
std::string EncodeAny(const M& m, Serialization s) {
  MsgWriter writer(s);
  Visit(writer, const_cast<M&>(m));
  return writer.Take();
}

template <class M>
void DecodeAny(ByteSpan bytes, Serialization s, const std::string& where,
               M* m) {
  MsgReader reader(bytes, s, where);
  Visit(reader, *m);
  reader.Finish();
}

const MessageTypeInfo& TypeNamed(const char* ros1_name) {
  const MessageTypeInfo* type = FindMessageType(ros1_name);
  CHECK(type != nullptr) << ros1_name;
  return *type;
}

}  // namespace

const MessageTypeInfo& TypeOf(const MsgHeader&) {
  return TypeNamed("std_msgs/Header");
}
const MessageTypeInfo& TypeOf(const LaserScanMsg&) {
  return TypeNamed("sensor_msgs/LaserScan");
}
const MessageTypeInfo& TypeOf(const JointStateMsg&) {
  return TypeNamed("sensor_msgs/JointState");
}
const MessageTypeInfo& TypeOf(const DynamixelJointStateMsg&) {
  return TypeNamed("dynamixel_msgs/JointState");
}
const MessageTypeInfo& TypeOf(const Float64Msg&) {
  return TypeNamed("std_msgs/Float64");
}
const MessageTypeInfo& TypeOf(const ImageMsg&) {
  return TypeNamed("sensor_msgs/Image");
}
const MessageTypeInfo& TypeOf(const CameraInfoMsg&) {
  return TypeNamed("sensor_msgs/CameraInfo");
}

std::string Encode(const MsgHeader& m, Serialization s) {
  return EncodeAny(m, s);
}
std::string Encode(const LaserScanMsg& m, Serialization s) {
  return EncodeAny(m, s);
}
std::string Encode(const JointStateMsg& m, Serialization s) {
  return EncodeAny(m, s);
}
std::string Encode(const DynamixelJointStateMsg& m, Serialization s) {
  CHECK(s == Serialization::kRos1)
      << "dynamixel_msgs/JointState exists in ROS 1 only";
  return EncodeAny(m, s);
}
std::string Encode(const Float64Msg& m, Serialization s) {
  return EncodeAny(m, s);
}
std::string Encode(const ImageMsg& m, Serialization s) {
  const std::string problem = ImageProblem(m);
  if (!problem.empty()) throw InputError("sensor_msgs/Image: " + problem);
  return EncodeAny(m, s);
}
std::string Encode(const CameraInfoMsg& m, Serialization s) {
  return EncodeAny(m, s);
}

void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            MsgHeader* m) {
  DecodeAny(bytes, s, where, m);
}
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            LaserScanMsg* m) {
  DecodeAny(bytes, s, where, m);
}
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            JointStateMsg* m) {
  DecodeAny(bytes, s, where, m);
}
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            DynamixelJointStateMsg* m) {
  if (s != Serialization::kRos1) {
    throw InputError(where, "serialization",
                     "ros1 (dynamixel_msgs/JointState has no ROS 2 form)",
                     SerializationName(s));
  }
  DecodeAny(bytes, s, where, m);
}
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            Float64Msg* m) {
  DecodeAny(bytes, s, where, m);
}
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            ImageMsg* m) {
  DecodeAny(bytes, s, where, m);
  const std::string problem = ImageProblem(*m);
  if (!problem.empty()) {
    throw InputError(where, "data", "a mono8, mono16, bgr8 or rgb8 image",
                     problem);
  }
}
void Decode(ByteSpan bytes, Serialization s, const std::string& where,
            CameraInfoMsg* m) {
  DecodeAny(bytes, s, where, m);
}

int ImageBytesPerPixel(const std::string& encoding) {
  if (encoding == "mono8") return 1;
  if (encoding == "mono16") return 2;
  if (encoding == "bgr8" || encoding == "rgb8") return 3;
  return 0;
}

std::string ImageProblem(const ImageMsg& m) {
  const int bpp = ImageBytesPerPixel(m.encoding);
  if (bpp == 0) {
    return "encoding '" + m.encoding +
           "' (expected mono8, mono16, bgr8 or rgb8)";
  }
  const uint64_t row = static_cast<uint64_t>(m.width_px) * bpp;
  if (m.step_bytes < row) {
    return "step " + std::to_string(m.step_bytes) + " shorter than a row of " +
           std::to_string(m.width_px) + " " + m.encoding + " pixels (" +
           std::to_string(row) + " bytes)";
  }
  const uint64_t size = static_cast<uint64_t>(m.step_bytes) * m.height_px;
  if (m.data.size() != size) {
    return std::to_string(m.data.size()) + " data bytes for " +
           std::to_string(m.height_px) + " rows of " +
           std::to_string(m.step_bytes) + " (expected " + std::to_string(size) +
           ")";
  }
  return "";
}

}  // namespace mmcal
