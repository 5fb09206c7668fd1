// PLY, PCD and XYZ point-cloud files (calib/point_cloud_io.h,
// docs/evaluation.md "File formats").
#include "calib/point_cloud_io.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <glog/logging.h>

#include "calib/atomic_file.h"
#include "calib/input_error.h"

namespace mmcal {
namespace {

constexpr size_t kMaxHeaderBytes = 65536;
constexpr int64_t kMaxPoints = int64_t{1} << 31;
// A double coordinate beyond this cannot be kept in float32 to better than
// ~8 mm (the float32 spacing at 65536 m is 7.8 mm): such a cloud must be
// shifted to a local origin before it is read.
constexpr double kMaxDoubleCoordinateM = 65536.0;

bool HostIsBigEndian() {
  const uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 0;
}

// Value types of PLY and PCD fields.
enum class ValueType {
  kInt8,
  kUInt8,
  kInt16,
  kUInt16,
  kInt32,
  kUInt32,
  kInt64,
  kUInt64,
  kFloat32,
  kFloat64
};

int SizeOf(ValueType t) {
  switch (t) {
    case ValueType::kInt8:
    case ValueType::kUInt8:
      return 1;
    case ValueType::kInt16:
    case ValueType::kUInt16:
      return 2;
    case ValueType::kInt32:
    case ValueType::kUInt32:
    case ValueType::kFloat32:
      return 4;
    case ValueType::kInt64:
    case ValueType::kUInt64:
    case ValueType::kFloat64:
      return 8;
  }
  return 0;
}

bool IsFloat(ValueType t) {
  return t == ValueType::kFloat32 || t == ValueType::kFloat64;
}

bool PlyTypeFromName(const std::string& name, ValueType* t) {
  static const std::pair<const char*, ValueType> kTable[] = {
      {"char", ValueType::kInt8},      {"int8", ValueType::kInt8},
      {"uchar", ValueType::kUInt8},    {"uint8", ValueType::kUInt8},
      {"short", ValueType::kInt16},    {"int16", ValueType::kInt16},
      {"ushort", ValueType::kUInt16},  {"uint16", ValueType::kUInt16},
      {"int", ValueType::kInt32},      {"int32", ValueType::kInt32},
      {"uint", ValueType::kUInt32},    {"uint32", ValueType::kUInt32},
      {"float", ValueType::kFloat32},  {"float32", ValueType::kFloat32},
      {"double", ValueType::kFloat64}, {"float64", ValueType::kFloat64},
  };
  for (const auto& [n, type] : kTable) {
    if (name == n) {
      *t = type;
      return true;
    }
  }
  return false;
}

// Reads one value of type t from p (file byte order `swap` relative to the
// host) as a double.
double ReadValue(const char* p, ValueType t, bool swap) {
  char b[8];
  const int n = SizeOf(t);
  std::memcpy(b, p, n);
  if (swap) std::reverse(b, b + n);
  switch (t) {
    case ValueType::kInt8: {
      int8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case ValueType::kUInt8: {
      uint8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case ValueType::kInt16: {
      int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case ValueType::kUInt16: {
      uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case ValueType::kInt32: {
      int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case ValueType::kUInt32: {
      uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case ValueType::kInt64: {
      int64_t v;
      std::memcpy(&v, b, 8);
      return static_cast<double>(v);
    }
    case ValueType::kUInt64: {
      uint64_t v;
      std::memcpy(&v, b, 8);
      return static_cast<double>(v);
    }
    case ValueType::kFloat32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case ValueType::kFloat64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
  }
  return 0;
}

uint32_t ReadU32(const char* p, bool swap) {
  char b[4];
  std::memcpy(b, p, 4);
  if (swap) std::reverse(b, b + 4);
  uint32_t v;
  std::memcpy(&v, b, 4);
  return v;
}

// Little-endian stores, whatever the host.
void PutU32LE(uint32_t bits, char* out) {
  for (int k = 0; k < 4; ++k)
    out[k] = static_cast<char>((bits >> (8 * k)) & 0xff);
}
void PutF32LE(float v, char* out) {
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  PutU32LE(bits, out);
}

std::vector<std::string> Tokens(const std::string& line) {
  std::istringstream s(line);
  std::vector<std::string> out;
  for (std::string t; s >> t;) out.push_back(t);
  return out;
}

std::string Quoted(const std::string& s) {
  return "'" + (s.size() > 60 ? s.substr(0, 60) + "..." : s) + "'";
}

std::string Num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

bool ParseCount(const std::string& s, int64_t* n) {
  if (s.empty()) return false;
  int64_t v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || v < 0) return false;
  *n = v;
  return true;
}

// A number token (from_chars does not take a leading '+').
bool ParseDouble(const char* begin, const char* end, double* v) {
  if (begin < end && *begin == '+') ++begin;
  const auto [stop, ec] = std::from_chars(begin, end, *v);
  return ec == std::errc() && stop == end;
}

bool IsReservedName(const std::string& n) {
  static const char* kReserved[] = {"x",     "y",    "z",   "red",
                                    "green", "blue", "rgb", "rgba"};
  for (const char* r : kReserved)
    if (n == r) return true;
  return false;
}

bool IsValidScalarName(const std::string& n) {
  if (n.empty()) return false;
  if (!(std::isalpha(static_cast<unsigned char>(n[0])) || n[0] == '_'))
    return false;
  for (char c : n) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_'))
      return false;
  }
  return !IsReservedName(n);
}

// A file's property name made into a valid, unused scalar name.
std::string SanitizeName(const std::string& raw, std::set<std::string>* used) {
  std::string n = raw;
  for (char& c : n) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) c = '_';
  }
  if (n.empty() || std::isdigit(static_cast<unsigned char>(n[0]))) {
    n = "_" + n;
  }
  if (IsReservedName(n)) n = "file_" + n;
  std::string candidate = n;
  for (int k = 2; used->count(candidate) > 0; ++k) {
    candidate = n + "_" + std::to_string(k);
  }
  used->insert(candidate);
  return candidate;
}

// Where a decoded value goes.
enum class Role { kX, kY, kZ, kRed, kGreen, kBlue, kPackedRgb, kScalar, kSkip };

// The arrays a decoder fills, then compacts (dropped non-finite points).
class CloudBuilder {
 public:
  CloudBuilder(const std::string& file, const std::string& point_label,
               const PointCloudReadOptions& options)
      : file_(file), label_(point_label), options_(options) {}

  void Reserve(int64_t n, bool rgb) {
    cloud_.xyz.resize(n, Eigen::Vector3f::Zero());
    cloud_.rgb_declared = rgb;
    if (rgb) cloud_.rgb.resize(n, {0, 0, 0});
    bad_.assign(n, 0);
  }
  int AddScalar(const std::string& raw_name, ScalarType type) {
    ScalarField f;
    f.name = SanitizeName(raw_name, &used_);
    f.type = type;
    if (type == ScalarType::kFloat32) {
      f.f32.resize(cloud_.xyz.size());
    } else {
      f.u8.resize(cloud_.xyz.size());
    }
    cloud_.scalars.push_back(std::move(f));
    return static_cast<int>(cloud_.scalars.size()) - 1;
  }

  std::string Field(int64_t i, const std::string& name) const {
    return label_ + "[" + std::to_string(i) + "]." + name;
  }

  // A coordinate (k = 0, 1, 2) of point i, `from_double` when the file
  // held it as a double.
  void SetCoordinate(int64_t i, int k, double v, bool from_double,
                     const std::string& name) {
    if (!std::isfinite(v)) {
      if (options_.drop_non_finite_points) {
        bad_[i] = 1;
        return;
      }
      throw InputError(file_, Field(i, name), "a finite coordinate in metres",
                       Num(v));
    }
    if (from_double && std::abs(v) > kMaxDoubleCoordinateM) {
      throw InputError(
          file_, Field(i, name),
          "a coordinate within +-65536 m (points are kept in float32; "
          "shift the cloud to a local origin first)",
          Num(v));
    }
    cloud_.xyz[i][k] = static_cast<float>(v);
  }

  // Colour channel c of point i from a file value of type t (the rules of
  // the header comment).
  void SetColour(int64_t i, int c, double v, ValueType t,
                 const std::string& name) {
    double level;
    if (IsFloat(t)) {
      if (!(v >= 0.0 && v <= 1.0)) {
        throw InputError(file_, Field(i, name),
                         "a colour in [0, 1] (a float colour property)",
                         Num(v));
      }
      level = std::round(v * 255.0);
    } else if (t == ValueType::kUInt16) {
      level = std::round(v / 257.0);
    } else {
      if (!(v >= 0.0 && v <= 255.0)) {
        throw InputError(file_, Field(i, name),
                         "a colour in [0, 255] (an integer colour property)",
                         Num(v));
      }
      level = v;
    }
    cloud_.rgb[i][c] = static_cast<uint8_t>(level);
  }

  void SetPackedRgb(int64_t i, uint32_t bits) {
    cloud_.rgb[i] = {static_cast<uint8_t>((bits >> 16) & 0xff),
                     static_cast<uint8_t>((bits >> 8) & 0xff),
                     static_cast<uint8_t>(bits & 0xff)};
  }

  void SetScalar(int64_t i, int s, double v, const std::string& name) {
    ScalarField& f = cloud_.scalars[s];
    if (f.type == ScalarType::kFloat32) {
      f.f32[i] = static_cast<float>(v);
    } else {
      if (!(v >= 0.0 && v <= 255.0)) {
        throw InputError(file_, Field(i, name), "a value in [0, 255]", Num(v));
      }
      f.u8[i] = static_cast<uint8_t>(v);
    }
  }

  PointCloud Finish(PointCloudFileInfo* info) {
    int64_t dropped = 0;
    for (uint8_t b : bad_) dropped += b;
    if (dropped > 0) {
      size_t out = 0;
      for (size_t i = 0; i < bad_.size(); ++i) {
        if (bad_[i]) continue;
        cloud_.xyz[out] = cloud_.xyz[i];
        if (cloud_.has_rgb()) cloud_.rgb[out] = cloud_.rgb[i];
        for (ScalarField& f : cloud_.scalars) {
          if (f.type == ScalarType::kFloat32) {
            f.f32[out] = f.f32[i];
          } else {
            f.u8[out] = f.u8[i];
          }
        }
        ++out;
      }
      cloud_.xyz.resize(out);
      if (cloud_.has_rgb()) cloud_.rgb.resize(out);
      for (ScalarField& f : cloud_.scalars) {
        f.f32.resize(f.type == ScalarType::kFloat32 ? out : 0);
        f.u8.resize(f.type == ScalarType::kUInt8 ? out : 0);
      }
    }
    if (info != nullptr) info->dropped_non_finite = dropped;
    return std::move(cloud_);
  }

 private:
  std::string file_;
  std::string label_;
  PointCloudReadOptions options_;
  PointCloud cloud_;
  std::vector<uint8_t> bad_;
  std::set<std::string> used_;
};

// ---------------------------------------------------------------- PLY ----

struct PlyTypes {
  ValueType value = ValueType::kFloat32;
  ValueType count = ValueType::kUInt8;  // lists only
};

// The types of every property of an element (header already validated).
std::vector<PlyTypes> ResolveTypes(const PlyElement& e) {
  std::vector<PlyTypes> out(e.properties.size());
  for (size_t k = 0; k < e.properties.size(); ++k) {
    CHECK(PlyTypeFromName(e.properties[k].type, &out[k].value));
    if (e.properties[k].is_list)
      CHECK(PlyTypeFromName(e.properties[k].count_type, &out[k].count));
  }
  return out;
}

std::string ElementItems(const PlyElement& e) {
  return e.name == "vertex" ? "vertices" : "'" + e.name + "' elements";
}

// A token reader over the ASCII data of a PLY.
class AsciiTokens {
 public:
  AsciiTokens(const std::string& bytes, size_t pos)
      : p_(bytes.data() + pos), end_(bytes.data() + bytes.size()) {}
  // Next token, or false at the end.
  bool Next(const char** begin, const char** end) {
    while (p_ < end_ && std::isspace(static_cast<unsigned char>(*p_))) ++p_;
    if (p_ >= end_) return false;
    *begin = p_;
    while (p_ < end_ && !std::isspace(static_cast<unsigned char>(*p_))) ++p_;
    *end = p_;
    return true;
  }
  bool AtEnd() {
    while (p_ < end_ && std::isspace(static_cast<unsigned char>(*p_))) ++p_;
    return p_ >= end_;
  }

 private:
  const char* p_;
  const char* end_;
};

}  // namespace

// ------------------------------------------------------------ PointCloud --

const ScalarField* PointCloud::FindScalar(const std::string& name) const {
  for (const ScalarField& f : scalars)
    if (f.name == name) return &f;
  return nullptr;
}

ScalarField* PointCloud::FindScalar(const std::string& name) {
  for (ScalarField& f : scalars)
    if (f.name == name) return &f;
  return nullptr;
}

ScalarField& PointCloud::AddScalar(const std::string& name, ScalarType type) {
  CHECK(IsValidScalarName(name)) << "invalid scalar name '" << name << "'";
  CHECK(FindScalar(name) == nullptr) << "scalar '" << name << "' exists";
  ScalarField f;
  f.name = name;
  f.type = type;
  if (type == ScalarType::kFloat32) {
    f.f32.assign(size(), 0.0f);
  } else {
    f.u8.assign(size(), 0);
  }
  scalars.push_back(std::move(f));
  return scalars.back();
}

bool PointCloud::Check(std::string* why) const {
  std::ostringstream s;
  if (has_rgb() && rgb.size() != xyz.size()) {
    s << "rgb has " << rgb.size() << " entries for " << xyz.size() << " points";
  }
  std::set<std::string> names;
  for (const ScalarField& f : scalars) {
    if (!s.str().empty()) break;
    if (!IsValidScalarName(f.name)) {
      s << "scalar name '" << f.name << "' is not a valid property name";
    } else if (!names.insert(f.name).second) {
      s << "scalar '" << f.name << "' appears twice";
    } else if (f.size() != xyz.size()) {
      s << "scalar '" << f.name << "' has " << f.size() << " values for "
        << xyz.size() << " points";
    } else if ((f.type == ScalarType::kFloat32 ? f.u8.size() : f.f32.size()) !=
               0) {
      s << "scalar '" << f.name << "' fills the array of the other type";
    }
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

std::vector<Eigen::Vector3d> PointCloud::PointsAsDouble() const {
  std::vector<Eigen::Vector3d> out(xyz.size());
  for (size_t i = 0; i < xyz.size(); ++i) out[i] = xyz[i].cast<double>();
  return out;
}

PointCloud SelectPoints(const PointCloud& cloud,
                        const std::vector<int>& indices) {
  PointCloud out;
  out.rgb_declared = cloud.has_rgb();
  out.xyz.reserve(indices.size());
  if (cloud.has_rgb()) out.rgb.reserve(indices.size());
  for (int i : indices) {
    CHECK(i >= 0 && static_cast<size_t>(i) < cloud.size()) << i;
    out.xyz.push_back(cloud.xyz[i]);
    if (cloud.has_rgb()) out.rgb.push_back(cloud.rgb[i]);
  }
  for (const ScalarField& f : cloud.scalars) {
    ScalarField g;
    g.name = f.name;
    g.type = f.type;
    for (int i : indices) {
      if (f.type == ScalarType::kFloat32) {
        g.f32.push_back(f.f32[i]);
      } else {
        g.u8.push_back(f.u8[i]);
      }
    }
    out.scalars.push_back(std::move(g));
  }
  return out;
}

// ------------------------------------------------------------------ PLY ---

PlyHeader ParsePlyHeader(const std::string& bytes, const std::string& file) {
  size_t pos = 0;
  int line_no = 0;
  auto next_line = [&](std::string* line) {
    const size_t end = bytes.find('\n', pos);
    if (end == std::string::npos || end > kMaxHeaderBytes) return false;
    *line = bytes.substr(pos, end - pos);
    if (!line->empty() && line->back() == '\r') line->pop_back();
    pos = end + 1;
    ++line_no;
    return true;
  };
  std::string line;
  if (!next_line(&line) || line != "ply") {
    throw InputError(file, "magic", "a PLY file (first line 'ply')",
                     line_no == 0 ? "no header line" : Quoted(line));
  }
  PlyHeader h;
  bool ended = false;
  while (next_line(&line)) {
    const std::vector<std::string> t = Tokens(line);
    const std::string where = "header line " + std::to_string(line_no);
    if (t.empty()) continue;
    if (t[0] == "comment" || t[0] == "obj_info") {
      const size_t at = line.find(t[0]) + t[0].size();
      std::string text = line.substr(at);
      if (!text.empty() && text[0] == ' ') text.erase(0, 1);
      h.comments.push_back(text);
      continue;
    }
    if (t[0] == "end_header") {
      ended = true;
      break;
    }
    if (t[0] == "format") {
      if (!h.format.empty() || t.size() != 3 ||
          (t[1] != "ascii" && t[1] != "binary_little_endian" &&
           t[1] != "binary_big_endian") ||
          t[2] != "1.0") {
        throw InputError(file, "format",
                         "one 'format ascii|binary_little_endian|"
                         "binary_big_endian 1.0' line",
                         Quoted(line) + " at " + where);
      }
      h.format = t[1];
      h.version = t[2];
    } else if (t[0] == "element") {
      if (t.size() != 3) {
        throw InputError(file, "element", "'element NAME COUNT'",
                         Quoted(line) + " at " + where);
      }
      PlyElement e;
      e.name = t[1];
      if (!ParseCount(t[2], &e.count) || e.count >= kMaxPoints) {
        throw InputError(file, "element " + e.name, "a count in [0, 2^31)",
                         Quoted(t[2]));
      }
      h.elements.push_back(e);
    } else if (t[0] == "property") {
      if (h.elements.empty()) {
        throw InputError(file, "property", "a property after an element line",
                         Quoted(line) + " at " + where);
      }
      PlyElement& e = h.elements.back();
      const std::string field = "element " + e.name + ".property[" +
                                std::to_string(e.properties.size()) + "]";
      PlyProperty p;
      ValueType ignored;
      bool ok = false;
      if (t.size() == 5 && t[1] == "list") {
        p.is_list = true;
        p.count_type = t[2];
        p.type = t[3];
        p.name = t[4];
        ok = PlyTypeFromName(p.count_type, &ignored) && !IsFloat(ignored) &&
             PlyTypeFromName(p.type, &ignored);
      } else if (t.size() == 3) {
        p.type = t[1];
        p.name = t[2];
        ok = PlyTypeFromName(p.type, &ignored);
      }
      if (!ok) {
        throw InputError(file, field,
                         "'property TYPE NAME' or 'property list COUNT_TYPE "
                         "TYPE NAME' with PLY types (char uchar short ushort "
                         "int uint float double, or int8 ... float64)",
                         Quoted(line) + " at " + where);
      }
      e.properties.push_back(p);
    } else {
      throw InputError(file, "header",
                       "a PLY header line (format, element, property, "
                       "comment, obj_info, end_header)",
                       Quoted(line) + " at " + where);
    }
  }
  if (!ended) {
    throw InputError(file, "end_header",
                     "a header ending with 'end_header' within the first " +
                         std::to_string(kMaxHeaderBytes) + " bytes",
                     "none");
  }
  if (h.format.empty()) {
    throw InputError(file, "format", "a 'format' line", "no format line");
  }
  h.data_offset = pos;
  return h;
}

PointCloud DecodePly(const std::string& bytes, const std::string& file,
                     const PointCloudReadOptions& options,
                     PointCloudFileInfo* info) {
  const PlyHeader h = ParsePlyHeader(bytes, file);
  if (info != nullptr) {
    *info = PointCloudFileInfo();
    info->format = "ply " + h.format;
    info->comments = h.comments;
  }
  int vertex_element = -1;
  for (size_t k = 0; k < h.elements.size(); ++k) {
    if (h.elements[k].name != "vertex") continue;
    if (vertex_element >= 0) {
      throw InputError(file, "element vertex", "one 'element vertex'",
                       "two of them");
    }
    vertex_element = static_cast<int>(k);
  }
  if (vertex_element < 0) {
    throw InputError(file, "element vertex",
                     "an 'element vertex N' with properties x, y, z",
                     "no vertex element");
  }
  const PlyElement& vertex = h.elements[vertex_element];
  const std::vector<PlyTypes> vertex_types = ResolveTypes(vertex);

  // Each vertex property's role.
  std::vector<Role> roles(vertex.properties.size(), Role::kSkip);
  std::vector<int> scalar_of(vertex.properties.size(), -1);
  std::set<std::string> names;
  int seen[6] = {-1, -1, -1, -1, -1, -1};  // x y z red green blue
  for (size_t k = 0; k < vertex.properties.size(); ++k) {
    const PlyProperty& p = vertex.properties[k];
    const std::string field =
        "element vertex.property[" + std::to_string(k) + "]";
    if (!names.insert(p.name).second) {
      throw InputError(file, field, "a property name used once",
                       "a second '" + p.name + "'");
    }
    static const char* kRoleNames[6][2] = {{"x", "x"},
                                           {"y", "y"},
                                           {"z", "z"},
                                           {"red", "diffuse_red"},
                                           {"green", "diffuse_green"},
                                           {"blue", "diffuse_blue"}};
    int role = -1;
    for (int r = 0; r < 6; ++r) {
      if (p.name == kRoleNames[r][0] || p.name == kRoleNames[r][1]) role = r;
    }
    if (role >= 0 && seen[role] >= 0) {
      throw InputError(file, field,
                       "one property for each of x y z red green blue",
                       "a second '" + std::string(kRoleNames[role][0]) + "'");
    }
    if (p.is_list) {
      if (role >= 0) {
        throw InputError(file, field, "a scalar (not list) property " + p.name,
                         "a list");
      }
      if (info != nullptr)
        info->ignored.push_back("vertex list property " + p.name);
      continue;
    }
    if (role >= 0) {
      seen[role] = static_cast<int>(k);
      roles[k] = static_cast<Role>(role);
    } else {
      roles[k] = Role::kScalar;
    }
  }
  for (int r = 0; r < 3; ++r) {
    if (seen[r] < 0) {
      throw InputError(file, "element vertex", "properties x, y and z",
                       std::string("no '") + "xyz"[r] + "'");
    }
  }
  const int colours = (seen[3] >= 0) + (seen[4] >= 0) + (seen[5] >= 0);
  if (colours != 0 && colours != 3) {
    throw InputError(file, "element vertex",
                     "red, green and blue together or none of them",
                     std::to_string(colours) + " of them");
  }
  for (size_t k = 0; k < h.elements.size(); ++k) {
    if (static_cast<int>(k) != vertex_element && info != nullptr) {
      info->ignored.push_back("element " + h.elements[k].name);
    }
  }

  // A lower bound on the data's size, checked before anything is
  // allocated (a corrupt count must not allocate gigabytes): one byte a
  // value in ASCII, the fixed parts and list counts in binary.
  {
    size_t min_bytes = 0;
    bool exact = h.format != "ascii";  // binary without lists: exact size
    std::string what;
    for (size_t k = 0; k < h.elements.size(); ++k) {
      const PlyElement& e = h.elements[k];
      size_t per = 0;
      for (const PlyProperty& p : e.properties) {
        ValueType t;
        CHECK(PlyTypeFromName(p.is_list ? p.count_type : p.type, &t));
        per += h.format == "ascii" ? 1 : SizeOf(t);
        exact = exact && !p.is_list;
      }
      min_bytes += per * static_cast<size_t>(e.count);
      what +=
          (k ? " + " : "") + std::to_string(e.count) + " " + ElementItems(e) +
          (h.format == "ascii"
               ? ""
               : " of " + std::to_string(per) + (exact ? "" : "+") + " bytes");
    }
    const size_t have = bytes.size() - h.data_offset;
    if (have < min_bytes) {
      throw InputError(file, vertex.name + " data",
                       what + " (" + (exact ? "" : "at least ") +
                           std::to_string(min_bytes) +
                           " bytes after the header)",
                       std::to_string(have) + " bytes (file truncated)");
    }
  }
  CloudBuilder builder(file, "vertex", options);
  builder.Reserve(vertex.count, colours == 3);
  for (size_t k = 0; k < vertex.properties.size(); ++k) {
    if (roles[k] != Role::kScalar) continue;
    const ScalarType st = vertex_types[k].value == ValueType::kUInt8
                              ? ScalarType::kUInt8
                              : ScalarType::kFloat32;
    scalar_of[k] = builder.AddScalar(vertex.properties[k].name, st);
  }

  auto store = [&](int64_t i, size_t k, double v) {
    const PlyProperty& p = vertex.properties[k];
    const ValueType t = vertex_types[k].value;
    switch (roles[k]) {
      case Role::kX:
      case Role::kY:
      case Role::kZ:
        builder.SetCoordinate(i, static_cast<int>(roles[k]), v,
                              t == ValueType::kFloat64, p.name);
        break;
      case Role::kRed:
      case Role::kGreen:
      case Role::kBlue:
        builder.SetColour(i, static_cast<int>(roles[k]) - 3, v, t, p.name);
        break;
      case Role::kScalar:
        builder.SetScalar(i, scalar_of[k], v, p.name);
        break;
      default:
        break;
    }
  };

  if (h.format == "ascii") {
    AsciiTokens tokens(bytes, h.data_offset);
    const char* b = nullptr;
    const char* e = nullptr;
    for (size_t el = 0; el < h.elements.size(); ++el) {
      const PlyElement& elem = h.elements[el];
      const bool is_vertex = static_cast<int>(el) == vertex_element;
      auto next = [&](int64_t i, const std::string& name, double* v) {
        if (!tokens.Next(&b, &e)) {
          throw InputError(file, elem.name + " data",
                           std::to_string(elem.count) + " " +
                               ElementItems(elem) + " in ASCII",
                           "the file ends at " + elem.name + "[" +
                               std::to_string(i) + "] (file truncated)");
        }
        if (!ParseDouble(b, e, v)) {
          throw InputError(file,
                           elem.name + "[" + std::to_string(i) + "]." + name,
                           "a number", Quoted(std::string(b, e)));
        }
      };
      for (int64_t i = 0; i < elem.count; ++i) {
        for (size_t k = 0; k < elem.properties.size(); ++k) {
          const PlyProperty& p = elem.properties[k];
          double v = 0;
          if (p.is_list) {
            next(i, p.name, &v);
            if (!(v >= 0 && v == std::floor(v)) || v > 1e9) {
              throw InputError(
                  file, elem.name + "[" + std::to_string(i) + "]." + p.name,
                  "a list length >= 0", Num(v));
            }
            for (int64_t j = 0; j < static_cast<int64_t>(v); ++j) {
              double item;
              next(i, p.name, &item);
            }
            continue;
          }
          next(i, p.name, &v);
          if (is_vertex) store(i, k, v);
        }
      }
    }
    if (!tokens.AtEnd()) {
      const std::string last =
          h.elements.empty() ? "vertex" : h.elements.back().name;
      throw InputError(file, last + " data", "no values after the last element",
                       "more values (trailing data)");
    }
    return builder.Finish(info);
  }

  // Binary.
  const bool swap = (h.format == "binary_big_endian") != HostIsBigEndian();
  const size_t have = bytes.size() - h.data_offset;
  bool all_fixed = true;
  size_t expected = 0;
  std::vector<size_t> record_bytes(h.elements.size(), 0);
  for (size_t el = 0; el < h.elements.size(); ++el) {
    for (const PlyProperty& p : h.elements[el].properties) {
      ValueType t;
      CHECK(PlyTypeFromName(p.type, &t));
      if (p.is_list) all_fixed = false;
      record_bytes[el] += SizeOf(t);
    }
    expected += record_bytes[el] * static_cast<size_t>(h.elements[el].count);
  }
  if (all_fixed && have != expected) {
    // Name the element where the data runs out (or the last one).
    size_t at = 0, el = 0;
    for (; el + 1 < h.elements.size(); ++el) {
      at += record_bytes[el] * h.elements[el].count;
      if (at > have) break;
    }
    const PlyElement& e = h.elements.empty() ? vertex : h.elements[el];
    std::string what;
    for (size_t k = 0; k < h.elements.size(); ++k) {
      what += (k ? " + " : "") + std::to_string(h.elements[k].count) + " " +
              ElementItems(h.elements[k]) + " of " +
              std::to_string(record_bytes[k]) + " bytes";
    }
    throw InputError(
        file, e.name + " data",
        what + " (" + std::to_string(expected) + " bytes after the header)",
        std::to_string(have) + " bytes (" +
            (have < expected ? "file truncated" : "trailing bytes") + ")");
  }
  const char* p = bytes.data() + h.data_offset;
  const char* end = bytes.data() + bytes.size();
  for (size_t el = 0; el < h.elements.size(); ++el) {
    const PlyElement& elem = h.elements[el];
    const bool is_vertex = static_cast<int>(el) == vertex_element;
    const std::vector<PlyTypes> types = ResolveTypes(elem);
    auto need = [&](int64_t i, size_t n) {
      if (static_cast<size_t>(end - p) < n) {
        throw InputError(file, elem.name + " data",
                         std::to_string(elem.count) + " " + ElementItems(elem),
                         "the data ends in " + elem.name + "[" +
                             std::to_string(i) + "] (file truncated)");
      }
    };
    if (!is_vertex && all_fixed) {
      p += record_bytes[el] * elem.count;
      continue;
    }
    for (int64_t i = 0; i < elem.count; ++i) {
      for (size_t k = 0; k < elem.properties.size(); ++k) {
        const PlyProperty& prop = elem.properties[k];
        if (prop.is_list) {
          const int cs = SizeOf(types[k].count);
          need(i, cs);
          const double n = ReadValue(p, types[k].count, swap);
          p += cs;
          if (!(n >= 0)) {
            throw InputError(
                file, elem.name + "[" + std::to_string(i) + "]." + prop.name,
                "a list length >= 0", Num(n));
          }
          const size_t skip = static_cast<size_t>(n) * SizeOf(types[k].value);
          need(i, skip);
          p += skip;
          continue;
        }
        const int s = SizeOf(types[k].value);
        need(i, s);
        if (is_vertex) store(i, k, ReadValue(p, types[k].value, swap));
        p += s;
      }
    }
  }
  if (p != end) {
    const std::string last = h.elements.back().name;
    throw InputError(file, last + " data", "no bytes after the last element",
                     std::to_string(end - p) + " more bytes (trailing bytes)");
  }
  return builder.Finish(info);
}

std::string EncodePly(const PointCloud& cloud, const PlyWriteOptions& options) {
  std::string why;
  CHECK(cloud.Check(&why)) << why;
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\n";
  for (const std::string& c : options.comments) {
    CHECK(c.find('\n') == std::string::npos &&
          c.find('\r') == std::string::npos)
        << "a PLY comment cannot hold a newline";
    header << "comment " << c << "\n";
  }
  header << "element vertex " << cloud.size() << "\n"
         << "property float x\nproperty float y\nproperty float z\n";
  size_t record = 12;
  if (cloud.has_rgb()) {
    header << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    record += 3;
  }
  for (const ScalarField& f : cloud.scalars) {
    const bool u8 = f.type == ScalarType::kUInt8;
    header << "property " << (u8 ? "uchar " : "float ") << f.name << "\n";
    record += u8 ? 1 : 4;
  }
  header << "end_header\n";
  std::string bytes = header.str();
  const size_t head = bytes.size();
  bytes.resize(head + cloud.size() * record);
  char* out = &bytes[head];
  for (size_t i = 0; i < cloud.size(); ++i) {
    for (int k = 0; k < 3; ++k) PutF32LE(cloud.xyz[i][k], out + 4 * k);
    out += 12;
    if (cloud.has_rgb()) {
      for (int k = 0; k < 3; ++k) out[k] = static_cast<char>(cloud.rgb[i][k]);
      out += 3;
    }
    for (const ScalarField& f : cloud.scalars) {
      if (f.type == ScalarType::kUInt8) {
        *out++ = static_cast<char>(f.u8[i]);
      } else {
        PutF32LE(f.f32[i], out);
        out += 4;
      }
    }
  }
  return bytes;
}

// ------------------------------------------------------------------ PCD ---

namespace {

// LZF decompression (the format of liblzf, which PCL's binary_compressed
// uses): a control byte c < 32 starts a literal run of c + 1 bytes; else
// the top three bits are a length (7: one more length byte follows) and
// the low five bits with the next byte an offset back into the output; the
// back reference copies length + 2 bytes from offset + 1 bytes back.
bool LzfDecompress(const unsigned char* in, size_t in_size, unsigned char* out,
                   size_t out_size) {
  const unsigned char* ip = in;
  const unsigned char* const in_end = in + in_size;
  unsigned char* op = out;
  unsigned char* const out_end = out + out_size;
  while (ip < in_end) {
    unsigned int ctrl = *ip++;
    if (ctrl < 32) {
      const size_t n = ctrl + 1;
      if (op + n > out_end || ip + n > in_end) return false;
      std::memcpy(op, ip, n);
      op += n;
      ip += n;
    } else {
      size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= in_end) return false;
        len += *ip++;
      }
      if (ip >= in_end) return false;
      const size_t back = ((ctrl & 0x1f) << 8) + *ip++ + 1;
      len += 2;
      if (back > static_cast<size_t>(op - out) || op + len > out_end)
        return false;
      const unsigned char* ref = op - back;
      for (size_t k = 0; k < len; ++k) *op++ = *ref++;  // may overlap
    }
  }
  return op == out_end;
}

struct PcdField {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  ValueType value = ValueType::kFloat32;
  size_t offset = 0;  // within a point record (binary)
};

bool PcdValueType(char type, int size, ValueType* t) {
  switch (type) {
    case 'F':
      if (size == 4) *t = ValueType::kFloat32;
      if (size == 8) *t = ValueType::kFloat64;
      return size == 4 || size == 8;
    case 'I':
      if (size == 1) *t = ValueType::kInt8;
      if (size == 2) *t = ValueType::kInt16;
      if (size == 4) *t = ValueType::kInt32;
      if (size == 8) *t = ValueType::kInt64;
      return size == 1 || size == 2 || size == 4 || size == 8;
    case 'U':
      if (size == 1) *t = ValueType::kUInt8;
      if (size == 2) *t = ValueType::kUInt16;
      if (size == 4) *t = ValueType::kUInt32;
      if (size == 8) *t = ValueType::kUInt64;
      return size == 1 || size == 2 || size == 4 || size == 8;
    default:
      return false;
  }
}

}  // namespace

PointCloud DecodePcd(const std::string& bytes, const std::string& file,
                     const PointCloudReadOptions& options,
                     PointCloudFileInfo* info) {
  if (info != nullptr) *info = PointCloudFileInfo();
  size_t pos = 0;
  int line_no = 0;
  std::vector<PcdField> fields;
  std::vector<std::string> sizes, types, counts;
  int64_t width = -1, height = 1, points = -1;
  std::string data;
  std::array<double, 7> viewpoint = {0, 0, 0, 1, 0, 0, 0};
  bool have_fields = false;
  while (data.empty()) {
    const size_t end = bytes.find('\n', pos);
    if (end == std::string::npos || end > kMaxHeaderBytes) {
      throw InputError(file, line_no == 0 ? "magic" : "DATA",
                       "a PCD header (VERSION, FIELDS, SIZE, TYPE, COUNT, "
                       "WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA lines) within "
                       "the first " +
                           std::to_string(kMaxHeaderBytes) + " bytes",
                       line_no == 0 ? "no header line" : "no DATA line");
    }
    std::string line = bytes.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = end + 1;
    ++line_no;
    const std::string where = "header line " + std::to_string(line_no);
    if (!line.empty() && line[0] == '#') {
      if (info != nullptr) info->comments.push_back(line.substr(1));
      continue;
    }
    const std::vector<std::string> t = Tokens(line);
    if (t.empty()) continue;
    std::string key = t[0];
    for (char& c : key) c = static_cast<char>(std::toupper(c));
    const std::vector<std::string> rest(t.begin() + 1, t.end());
    auto one_count = [&](int64_t* v, int64_t min) {
      if (rest.size() != 1 || !ParseCount(rest[0], v) || *v < min ||
          *v >= kMaxPoints) {
        throw InputError(file, key,
                         "one integer in [" + std::to_string(min) + ", 2^31)",
                         Quoted(line) + " at " + where);
      }
    };
    if (line_no == 1 && key != "VERSION" && key != "FIELDS" &&
        key != "COLUMNS") {
      throw InputError(file, "magic",
                       "a PCD file (a first line '# .PCD ...' or 'VERSION')",
                       Quoted(line));
    }
    if (key == "VERSION") {
      continue;  // 0.5 ... 0.7 all share the layout read here
    } else if (key == "FIELDS" || key == "COLUMNS") {
      if (rest.empty() || have_fields) {
        throw InputError(file, "FIELDS", "one FIELDS line with names",
                         Quoted(line) + " at " + where);
      }
      have_fields = true;
      for (const std::string& n : rest) {
        PcdField f;
        f.name = n;
        fields.push_back(f);
      }
    } else if (key == "SIZE") {
      sizes = rest;
    } else if (key == "TYPE") {
      types = rest;
    } else if (key == "COUNT") {
      counts = rest;
    } else if (key == "WIDTH") {
      one_count(&width, 0);
    } else if (key == "HEIGHT") {
      one_count(&height, 1);
    } else if (key == "POINTS") {
      one_count(&points, 0);
    } else if (key == "VIEWPOINT") {
      bool ok = rest.size() == 7;
      for (size_t k = 0; ok && k < 7; ++k) {
        ok = ParseDouble(rest[k].data(), rest[k].data() + rest[k].size(),
                         &viewpoint[k]) &&
             std::isfinite(viewpoint[k]);
      }
      if (!ok) {
        throw InputError(file, "VIEWPOINT",
                         "seven numbers tx ty tz qw qx qy qz",
                         Quoted(line) + " at " + where);
      }
    } else if (key == "DATA") {
      if (rest.size() != 1 || (rest[0] != "ascii" && rest[0] != "binary" &&
                               rest[0] != "binary_compressed")) {
        throw InputError(file, "DATA", "ascii, binary or binary_compressed",
                         Quoted(line) + " at " + where);
      }
      data = rest[0];
    } else {
      throw InputError(file, "header",
                       "a PCD header line (VERSION FIELDS SIZE TYPE COUNT "
                       "WIDTH HEIGHT VIEWPOINT POINTS DATA, or # comment)",
                       Quoted(line) + " at " + where);
    }
  }
  if (!have_fields) throw InputError(file, "FIELDS", "a FIELDS line", "none");
  if (width < 0) throw InputError(file, "WIDTH", "a WIDTH line", "none");
  const size_t nf = fields.size();
  auto list_check = [&](const std::vector<std::string>& v, const char* key,
                        bool required) {
    if (v.empty() && !required) return;
    if (v.size() != nf) {
      throw InputError(file, key,
                       std::to_string(nf) + " entries, one per field",
                       std::to_string(v.size()));
    }
  };
  list_check(sizes, "SIZE", true);
  list_check(types, "TYPE", true);
  list_check(counts, "COUNT", false);
  size_t point_bytes = 0;
  for (size_t k = 0; k < nf; ++k) {
    PcdField& f = fields[k];
    int64_t s = 0, c = 1;
    const bool size_ok = ParseCount(sizes[k], &s);
    const bool count_ok =
        counts.empty() || (ParseCount(counts[k], &c) && c >= 1 && c < 65536);
    f.size = static_cast<int>(s);
    f.count = static_cast<int>(c);
    f.type = types[k].size() == 1 ? static_cast<char>(std::toupper(types[k][0]))
                                  : '?';
    if (!size_ok || !PcdValueType(f.type, f.size, &f.value)) {
      throw InputError(file, "TYPE",
                       "for field '" + f.name +
                           "' TYPE F with SIZE 4 or 8, or I / U with SIZE "
                           "1, 2, 4 or 8",
                       "TYPE " + types[k] + " SIZE " + sizes[k]);
    }
    if (!count_ok) {
      throw InputError(file, "COUNT",
                       "for field '" + f.name + "' a count in [1, 65536)",
                       Quoted(counts[k]));
    }
    f.offset = point_bytes;
    point_bytes += static_cast<size_t>(f.size) * f.count;
  }
  if (width * height >= kMaxPoints) {
    throw InputError(file, "WIDTH", "WIDTH * HEIGHT below 2^31",
                     std::to_string(width) + " x " + std::to_string(height));
  }
  if (points < 0) points = width * height;
  if (points != width * height) {
    throw InputError(file, "POINTS",
                     "WIDTH * HEIGHT = " + std::to_string(width * height),
                     std::to_string(points));
  }
  if (info != nullptr) {
    info->format = "pcd " + data;
    info->viewpoint = viewpoint;
  }

  // Roles.
  std::vector<Role> roles(nf, Role::kSkip);
  int seen[3] = {-1, -1, -1};
  int rgb_field = -1;
  std::set<std::string> names;
  for (size_t k = 0; k < nf; ++k) {
    const PcdField& f = fields[k];
    if (f.name == "_") {
      if (info != nullptr) info->ignored.push_back("padding field _");
      continue;
    }
    if (!names.insert(f.name).second) {
      throw InputError(file, "FIELDS", "each field name once",
                       "a second '" + f.name + "'");
    }
    const int xyz = f.name == "x"   ? 0
                    : f.name == "y" ? 1
                    : f.name == "z" ? 2
                                    : -1;
    if (xyz >= 0 || f.name == "rgb" || f.name == "rgba") {
      if (f.count != 1) {
        throw InputError(file, "COUNT", "1 for field '" + f.name + "'",
                         std::to_string(f.count));
      }
    }
    if (xyz >= 0) {
      seen[xyz] = static_cast<int>(k);
      roles[k] = static_cast<Role>(xyz);
    } else if (f.name == "rgb" || f.name == "rgba") {
      if (f.size != 4 || f.type == 'I' || rgb_field >= 0) {
        throw InputError(file, "TYPE",
                         "one packed colour field rgb or rgba of SIZE 4, "
                         "TYPE F or U",
                         "field '" + f.name + "' TYPE " +
                             std::string(1, f.type) + " SIZE " +
                             std::to_string(f.size));
      }
      rgb_field = static_cast<int>(k);
      roles[k] = Role::kPackedRgb;
    } else {
      roles[k] = Role::kScalar;
    }
  }
  for (int r = 0; r < 3; ++r) {
    if (seen[r] < 0) {
      throw InputError(file, "FIELDS", "fields x, y and z",
                       std::string("no '") + "xyz"[r] + "'");
    }
  }

  const size_t have = bytes.size() - pos;
  const size_t expected = point_bytes * static_cast<size_t>(points);
  const bool swap = HostIsBigEndian();  // PCD binary data is little-endian
  size_t values_per_point = 0;
  for (const PcdField& f : fields) values_per_point += f.count;
  // Checked before anything is allocated: binary data has exactly its
  // size, ASCII at least a byte a value, LZF expands at most ~90 times.
  if (data == "binary" && have != expected) {
    throw InputError(
        file, "data",
        std::to_string(points) + " points of " + std::to_string(point_bytes) +
            " bytes (" + std::to_string(expected) + " bytes after the header)",
        std::to_string(have) + " bytes (" +
            (have < expected ? "file truncated" : "trailing bytes") + ")");
  }
  if ((data == "ascii" && have < values_per_point * points) ||
      (data == "binary_compressed" && expected / 100 > have)) {
    throw InputError(file, "data",
                     std::to_string(points) + " points of " +
                         std::to_string(values_per_point) + " values",
                     std::to_string(have) + " bytes (file truncated)");
  }
  CloudBuilder builder(file, "point", options);
  builder.Reserve(points, rgb_field >= 0);
  // scalar index of (field k, component c)
  std::vector<std::vector<int>> scalar_of(nf);
  std::vector<std::vector<std::string>> scalar_name(nf);
  for (size_t k = 0; k < nf; ++k) {
    if (roles[k] != Role::kScalar) continue;
    const PcdField& f = fields[k];
    const ScalarType st = f.value == ValueType::kUInt8 ? ScalarType::kUInt8
                                                       : ScalarType::kFloat32;
    for (int c = 0; c < f.count; ++c) {
      const std::string n =
          f.count == 1 ? f.name : f.name + "_" + std::to_string(c);
      scalar_of[k].push_back(builder.AddScalar(n, st));
      scalar_name[k].push_back(n);
    }
  }
  auto store = [&](int64_t i, size_t k, int c, double v) {
    switch (roles[k]) {
      case Role::kX:
      case Role::kY:
      case Role::kZ:
        builder.SetCoordinate(i, static_cast<int>(roles[k]), v,
                              fields[k].value == ValueType::kFloat64,
                              fields[k].name);
        break;
      case Role::kScalar:
        builder.SetScalar(i, scalar_of[k][c], v, scalar_name[k][c]);
        break;
      default:
        break;
    }
  };

  if (data == "binary" || data == "binary_compressed") {
    std::string unpacked;
    const char* base = bytes.data() + pos;
    bool soa = false;
    if (data == "binary_compressed") {
      if (have < 8) {
        throw InputError(file, "data",
                         "the compressed and uncompressed sizes (8 bytes)",
                         std::to_string(have) + " bytes (file truncated)");
      }
      const uint32_t packed = ReadU32(base, swap);
      const uint32_t unpacked_size = ReadU32(base + 4, swap);
      if (unpacked_size != expected) {
        throw InputError(file, "data",
                         "an uncompressed size of " + std::to_string(expected) +
                             " bytes (POINTS x point size)",
                         std::to_string(unpacked_size));
      }
      if (have - 8 < packed) {
        throw InputError(file, "data",
                         std::to_string(packed) + " compressed bytes",
                         std::to_string(have - 8) + " (file truncated)");
      }
      unpacked.resize(expected);
      if (expected > 0 &&
          !LzfDecompress(reinterpret_cast<const unsigned char*>(base + 8),
                         packed, reinterpret_cast<unsigned char*>(&unpacked[0]),
                         expected)) {
        throw InputError(file, "data", "valid LZF-compressed data",
                         "corrupt compressed data");
      }
      base = unpacked.data();
      soa = true;  // binary_compressed stores each field's values together
    }
    for (size_t k = 0; k < nf; ++k) {
      if (roles[k] == Role::kSkip) continue;
      const PcdField& f = fields[k];
      for (int64_t i = 0; i < points; ++i) {
        for (int c = 0; c < f.count; ++c) {
          const char* p =
              soa ? base + f.offset * points +
                        (static_cast<size_t>(i) * f.count + c) * f.size
                  : base + static_cast<size_t>(i) * point_bytes + f.offset +
                        static_cast<size_t>(c) * f.size;
          if (roles[k] == Role::kPackedRgb) {
            builder.SetPackedRgb(i, ReadU32(p, swap));
          } else {
            store(i, k, c, ReadValue(p, f.value, swap));
          }
        }
      }
    }
    return builder.Finish(info);
  }

  // ASCII: one point a line.
  AsciiTokens tokens(bytes, pos);
  const char* b = nullptr;
  const char* e = nullptr;
  for (int64_t i = 0; i < points; ++i) {
    for (size_t k = 0; k < nf; ++k) {
      const PcdField& f = fields[k];
      for (int c = 0; c < f.count; ++c) {
        const std::string field = "point[" + std::to_string(i) + "]." + f.name;
        if (!tokens.Next(&b, &e)) {
          throw InputError(file, "data",
                           std::to_string(points) + " points of " +
                               std::to_string(values_per_point) + " values",
                           "the file ends at point[" + std::to_string(i) +
                               "] (file truncated)");
        }
        if (roles[k] == Role::kPackedRgb) {
          // PCL writes a packed colour in ASCII as its uint32, others as
          // the float whose bits hold it.
          const std::string tok(b, e);
          uint32_t bits = 0;
          int64_t as_int = 0;
          double as_float = 0;
          if (ParseCount(tok, &as_int) && as_int <= 0xffffffffLL) {
            bits = static_cast<uint32_t>(as_int);
          } else if (ParseDouble(b, e, &as_float)) {
            const float f32 = static_cast<float>(as_float);
            std::memcpy(&bits, &f32, 4);
          } else {
            throw InputError(file, field, "a packed colour", Quoted(tok));
          }
          builder.SetPackedRgb(i, bits);
          continue;
        }
        double v = 0;
        if (!ParseDouble(b, e, &v)) {
          throw InputError(file, field, "a number", Quoted(std::string(b, e)));
        }
        if (roles[k] != Role::kSkip) store(i, k, c, v);
      }
    }
  }
  if (!tokens.AtEnd()) {
    throw InputError(file, "data", std::to_string(points) + " points",
                     "more values (trailing data)");
  }
  return builder.Finish(info);
}

std::string EncodePcd(const PointCloud& cloud) {
  std::string why;
  CHECK(cloud.Check(&why)) << why;
  std::ostringstream fields, sizes, types, counts;
  fields << "FIELDS x y z";
  sizes << "SIZE 4 4 4";
  types << "TYPE F F F";
  counts << "COUNT 1 1 1";
  size_t record = 12;
  if (cloud.has_rgb()) {
    fields << " rgb";
    sizes << " 4";
    types << " F";
    counts << " 1";
    record += 4;
  }
  for (const ScalarField& f : cloud.scalars) {
    const bool u8 = f.type == ScalarType::kUInt8;
    fields << " " << f.name;
    sizes << (u8 ? " 1" : " 4");
    types << (u8 ? " U" : " F");
    counts << " 1";
    record += u8 ? 1 : 4;
  }
  std::ostringstream header;
  header << "# .PCD v0.7 - Point Cloud Data file format\n"
         << "VERSION 0.7\n"
         << fields.str() << "\n"
         << sizes.str() << "\n"
         << types.str() << "\n"
         << counts.str() << "\n"
         << "WIDTH " << cloud.size() << "\n"
         << "HEIGHT 1\n"
         << "VIEWPOINT 0 0 0 1 0 0 0\n"
         << "POINTS " << cloud.size() << "\n"
         << "DATA binary\n";
  std::string bytes = header.str();
  const size_t head = bytes.size();
  bytes.resize(head + cloud.size() * record);
  char* out = &bytes[head];
  for (size_t i = 0; i < cloud.size(); ++i) {
    for (int k = 0; k < 3; ++k) PutF32LE(cloud.xyz[i][k], out + 4 * k);
    out += 12;
    if (cloud.has_rgb()) {
      const auto& c = cloud.rgb[i];
      PutU32LE((uint32_t{c[0]} << 16) | (uint32_t{c[1]} << 8) | c[2], out);
      out += 4;
    }
    for (const ScalarField& f : cloud.scalars) {
      if (f.type == ScalarType::kUInt8) {
        *out++ = static_cast<char>(f.u8[i]);
      } else {
        PutF32LE(f.f32[i], out);
        out += 4;
      }
    }
  }
  return bytes;
}

// ------------------------------------------------------------------ XYZ ---

PointCloud DecodeXyz(const std::string& bytes, const std::string& file,
                     const PointCloudReadOptions& options,
                     PointCloudFileInfo* info) {
  if (info != nullptr) {
    *info = PointCloudFileInfo();
    info->format = "xyz";
  }
  struct Row {
    double v[6];
  };
  std::vector<Row> rows;
  std::vector<int> row_line;
  int columns = 0;
  size_t pos = 0;
  int line_no = 0;
  while (pos < bytes.size()) {
    size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) end = bytes.size();
    const char* b = bytes.data() + pos;
    const char* e = bytes.data() + end;
    pos = end + 1;
    ++line_no;
    while (b < e && std::isspace(static_cast<unsigned char>(*b))) ++b;
    while (e > b && std::isspace(static_cast<unsigned char>(e[-1]))) --e;
    if (b == e || *b == '#' || (e - b >= 2 && b[0] == '/' && b[1] == '/'))
      continue;
    const std::string field = "line " + std::to_string(line_no);
    Row row;
    int n = 0;
    const char* p = b;
    while (p < e) {
      const char* s = p;
      while (p < e && !std::isspace(static_cast<unsigned char>(*p)) &&
             *p != ',')
        ++p;
      if (p > s) {
        if (n >= 6 || !ParseDouble(s, p, &row.v[n])) {
          throw InputError(file, field, "'x y z' or 'x y z r g b' (numbers)",
                           Quoted(std::string(b, e)));
        }
        ++n;
      }
      while (p < e &&
             (std::isspace(static_cast<unsigned char>(*p)) || *p == ','))
        ++p;
    }
    if (n != 3 && n != 6) {
      throw InputError(file, field, "3 values (x y z) or 6 (x y z r g b)",
                       std::to_string(n) + " in " + Quoted(std::string(b, e)));
    }
    if (columns == 0) columns = n;
    if (n != columns) {
      throw InputError(file, field,
                       std::to_string(columns) + " values as on the first line",
                       std::to_string(n));
    }
    if (static_cast<int64_t>(rows.size()) >= kMaxPoints) {
      throw InputError(file, field, "fewer than 2^31 points", "more");
    }
    rows.push_back(row);
    row_line.push_back(line_no);
  }
  CloudBuilder builder(file, "line", options);
  builder.Reserve(static_cast<int64_t>(rows.size()), columns == 6);
  for (size_t i = 0; i < rows.size(); ++i) {
    const std::string field = "line " + std::to_string(row_line[i]);
    for (int k = 0; k < 3; ++k) {
      const double v = rows[i].v[k];
      if (!std::isfinite(v) && !options.drop_non_finite_points) {
        throw InputError(file, field, "finite coordinates in metres", Num(v));
      }
      if (std::abs(v) > kMaxDoubleCoordinateM) {
        throw InputError(
            file, field,
            "coordinates within +-65536 m (points are kept in float32; "
            "shift the cloud to a local origin first)",
            Num(v));
      }
      builder.SetCoordinate(static_cast<int64_t>(i), k, v, false,
                            std::string(1, "xyz"[k]));
    }
    if (columns == 6) {
      for (int k = 0; k < 3; ++k) {
        const double c = rows[i].v[3 + k];
        if (!(c >= 0 && c <= 255 && c == std::floor(c))) {
          throw InputError(file, field, "colours as integers in [0, 255]",
                           Num(c));
        }
        builder.SetColour(static_cast<int64_t>(i), k, c, ValueType::kUInt8,
                          "rgb");
      }
    }
  }
  return builder.Finish(info);
}

// ---------------------------------------------------------------- Files ---

PointCloudFormat FormatFromPath(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  const size_t slash = path.find_last_of('/');
  std::string ext =
      dot == std::string::npos || (slash != std::string::npos && dot < slash)
          ? ""
          : path.substr(dot + 1);
  for (char& c : ext) c = static_cast<char>(std::tolower(c));
  if (ext == "ply") return PointCloudFormat::kPly;
  if (ext == "pcd") return PointCloudFormat::kPcd;
  if (ext == "xyz" || ext == "txt" || ext == "asc")
    return PointCloudFormat::kXyz;
  throw InputError(
      path, "extension",
      "a point cloud file ending in .ply, .pcd, .xyz, .txt or .asc",
      Quoted(ext));
}

void WritePly(const std::string& path, const PointCloud& cloud,
              const PlyWriteOptions& options) {
  WriteFileAtomically(path, EncodePly(cloud, options));
}

void WritePcd(const std::string& path, const PointCloud& cloud) {
  WriteFileAtomically(path, EncodePcd(cloud));
}

void WritePointCloud(const std::string& path, const PointCloud& cloud) {
  switch (FormatFromPath(path)) {
    case PointCloudFormat::kPly:
      WritePly(path, cloud);
      return;
    case PointCloudFormat::kPcd:
      WritePcd(path, cloud);
      return;
    case PointCloudFormat::kXyz:
      throw InputError(path, "extension",
                       ".ply or .pcd (mmcal writes no XYZ files)", "xyz");
  }
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::string bytes((std::istreambuf_iterator<char>(in)),
                    std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path + ": cannot read file");
  return bytes;
}

PointCloud ReadPointCloud(const std::string& path,
                          const PointCloudReadOptions& options,
                          PointCloudFileInfo* info) {
  const PointCloudFormat format = FormatFromPath(path);
  const std::string bytes = ReadFileBytes(path);
  switch (format) {
    case PointCloudFormat::kPly:
      return DecodePly(bytes, path, options, info);
    case PointCloudFormat::kPcd:
      return DecodePcd(bytes, path, options, info);
    case PointCloudFormat::kXyz:
      return DecodeXyz(bytes, path, options, info);
  }
  return PointCloud();
}

}  // namespace mmcal
