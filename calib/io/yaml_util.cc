// YAML reading helpers that report errors with file, key path, expectation
// and line; see yaml_util.h.
#include "calib/io/yaml_util.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <system_error>

#include <Eigen/SVD>

#include "calib/core/eigen_solvers.h"
#include "calib/core/input_error.h"
#include "calib/core/input_file.h"

namespace mmcal {

std::string YamlLine(const YAML::Node& node) {
  if (!node.IsDefined()) return "";
  const YAML::Mark mark = node.Mark();
  if (mark.is_null()) return "";
  return " at line " + std::to_string(mark.line + 1);
}

std::string YamlDescribe(const YAML::Node& node) {
  if (!node.IsDefined()) return "nothing";
  if (node.IsNull()) return "an empty value" + YamlLine(node);
  if (node.IsMap()) return "a map" + YamlLine(node);
  if (node.IsSequence()) return "a sequence" + YamlLine(node);
  return "'" + node.Scalar() + "'" + YamlLine(node);
}

namespace {

thread_local std::string last_yaml_file;

// Key text of a map's key for messages: its scalar, or its YAML text.
std::string KeyText(const YAML::Node& key) {
  return key.IsScalar() ? key.Scalar() : YAML::Dump(key);
}

}  // namespace

const std::string& LastYamlFileLoaded() { return last_yaml_file; }

std::string DescribeYamlException(const YAML::Exception& e) {
  std::string where = last_yaml_file.empty() ? "a YAML file" : last_yaml_file;
  if (!e.mark.is_null()) {
    where += ":" + std::to_string(e.mark.line + 1) + ":" +
             std::to_string(e.mark.column + 1);
  }
  std::string hint;
  const std::string msg = e.msg;
  if (msg.find("operator[] call on a scalar") != std::string::npos) {
    hint = " (a single value where a map of fields was expected)";
  } else if (msg.find("bad conversion") != std::string::npos) {
    hint = " (a value of another type than the field needs)";
  } else if (msg.find("invalid node") != std::string::npos) {
    hint = " (a field missing, or of another kind than expected)";
  }
  return where + ": cannot read the YAML: " + msg + hint +
         " (the last YAML file read; the line is where yaml-cpp stopped)";
}

void RejectDuplicateKeys(const std::string& file, const YAML::Node& root) {
  // Iterative depth-first walk (a deep file must not overflow the stack)
  // that keeps only maps and sequences on its stack and counts every node,
  // so that an alias bomb stops early.
  std::vector<std::pair<YAML::Node, std::string>> stack = {{root, ""}};
  size_t visited = 0;
  const auto count = [&](const std::string& path) {
    if (++visited > kYamlMaxNodes) {
      throw InputError(file, path.empty() ? "<document>" : path,
                       "at most " + std::to_string(kYamlMaxNodes) +
                           " nodes (counting each use of an alias)",
                       "more (input too large)");
    }
  };
  const auto visit = [&](const YAML::Node& child, std::string path) {
    count(path);
    if (child.IsMap() || child.IsSequence()) {
      stack.emplace_back(child, std::move(path));
    }
  };
  while (!stack.empty()) {
    // Named copies, not a structured binding: clang before 16 cannot
    // capture a binding in the lambda below (C++17).
    const YAML::Node node = stack.back().first;
    const std::string path = stack.back().second;
    stack.pop_back();
    const auto child_path = [&](const std::string& key) {
      return path.empty() ? key : path + "." + key;
    };
    if (node.IsMap()) {
      std::map<std::string, YAML::Node> keys;
      for (const auto& item : node) {
        const std::string key = KeyText(item.first);
        const auto [it, inserted] = keys.emplace(key, item.first);
        if (!inserted) {
          throw InputError(file, child_path(key), "each key once in a map",
                           "a second '" + key + "'" + YamlLine(item.first) +
                               " (the first" + YamlLine(it->second) + ")");
        }
        visit(item.second, child_path(key));
      }
    } else if (node.IsSequence()) {
      size_t i = 0;
      for (const auto& item : node) {
        visit(item, path + "[" + std::to_string(i++) + "]");
      }
    }
  }
}

YAML::Node LoadYamlFile(const std::string& path, const std::string& what) {
  RequireInputFile(path, what);
  last_yaml_file = path;
  try {
    const YAML::Node root = YAML::LoadFile(path);
    RejectDuplicateKeys(path, root);
    return root;
  } catch (const YAML::ParserException& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) +
                     ": not valid YAML: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ": cannot read " + what + ": " + e.msg);
  }
}

YamlMapReader::YamlMapReader(const std::string& file, const YAML::Node& node,
                             const std::string& key_path,
                             const std::string& expected)
    : file_(file), node_(node), key_path_(key_path) {
  // An absent field's node is invalid in yaml-cpp (IsMap would throw).
  if (!node_.IsDefined()) {
    throw InputError(file_, key_path_.empty() ? "<document>" : key_path_,
                     expected, "nothing (field missing)");
  }
  if (!node_.IsMap()) {
    throw InputError(file_, key_path_.empty() ? "<document>" : key_path_,
                     expected, YamlDescribe(node_));
  }
}

std::string YamlMapReader::PathOf(const std::string& key) const {
  return key_path_.empty() ? key : key_path_ + "." + key;
}

bool YamlMapReader::Has(const std::string& key) const {
  return node_[key].IsDefined();
}

YAML::Node YamlMapReader::Node(const std::string& key) const {
  return node_[key];
}

void YamlMapReader::RejectUnknownKeys(
    const std::vector<std::string>& known) const {
  std::set<std::string> seen;
  for (const auto& item : node_) {
    const std::string key = item.first.Scalar();
    bool is_known = false;
    for (const std::string& k : known) is_known |= key == k;
    if (!is_known) {
      std::string list;
      for (size_t i = 0; i < known.size(); ++i) {
        list += (i == 0 ? "" : ", ") + known[i];
      }
      throw InputError(file_, PathOf(key), "one of " + list,
                       "an unknown field" + YamlLine(item.first));
    }
    if (!seen.insert(key).second) {
      throw InputError(file_, PathOf(key), "each field once",
                       "a second '" + key + "'" + YamlLine(item.first));
    }
  }
}

YAML::Node YamlMapReader::Scalar(const std::string& key,
                                 const std::string& expected) const {
  const YAML::Node node = node_[key];
  if (!node.IsDefined()) Missing(key, expected);
  if (!node.IsScalar()) {
    throw InputError(file_, PathOf(key), expected, YamlDescribe(node));
  }
  return node;
}

std::vector<double> YamlDoubles(const std::string& file, const YAML::Node& node,
                                const std::string& key_path, int min_size,
                                int max_size, const std::string& expected) {
  if (!node.IsSequence() || static_cast<int>(node.size()) < min_size ||
      static_cast<int>(node.size()) > max_size) {
    std::string got = YamlDescribe(node);
    if (node.IsSequence()) {
      got = "a sequence of " + std::to_string(node.size()) + YamlLine(node);
    }
    throw InputError(file, key_path, expected, got);
  }
  std::vector<double> values;
  for (size_t i = 0; i < node.size(); ++i) {
    const YAML::Node item = node[i];
    const std::string item_path = key_path + "[" + std::to_string(i) + "]";
    double v = 0.0;
    bool ok = item.IsScalar();
    if (ok) {
      try {
        v = item.as<double>();
      } catch (const YAML::Exception&) {
        ok = false;
      }
    }
    if (!ok || !std::isfinite(v)) {
      throw InputError(file, item_path, expected, YamlDescribe(item));
    }
    values.push_back(v);
  }
  return values;
}

std::vector<double> YamlMapReader::GetDoubles(
    const std::string& key, int min_size, int max_size,
    const std::string& expected) const {
  const YAML::Node node = node_[key];
  if (!node.IsDefined()) Missing(key, expected);
  return YamlDoubles(file_, node, PathOf(key), min_size, max_size, expected);
}

Eigen::Vector3d YamlMapReader::GetVector3(const std::string& key,
                                          const std::string& expected) const {
  const std::vector<double> v = GetDoubles(key, 3, 3, expected);
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

YamlMapReader YamlMapReader::Map(const std::string& key,
                                 const std::string& expected) const {
  const YAML::Node node = node_[key];
  if (!node.IsDefined()) Missing(key, expected);
  return YamlMapReader(file_, node, PathOf(key), expected);
}

YAML::Node YamlMapReader::Sequence(const std::string& key,
                                   const std::string& expected) const {
  const YAML::Node node = node_[key];
  if (!node.IsDefined()) Missing(key, expected);
  if (!node.IsSequence()) {
    throw InputError(file_, PathOf(key), expected, YamlDescribe(node));
  }
  return node;
}

std::vector<YamlMapReader> YamlMapReader::MapList(
    const std::string& key, bool required, const std::string& expected_list,
    const std::string& expected_item) const {
  std::vector<YamlMapReader> out;
  if (!required && !Has(key)) return out;
  const YAML::Node list = Sequence(key, expected_list);
  for (size_t i = 0; i < list.size(); ++i) {
    out.emplace_back(file_, list[i],
                     PathOf(key) + "[" + std::to_string(i) + "]",
                     expected_item);
  }
  return out;
}

void YamlMapReader::Fail(const std::string& key, const std::string& expected,
                         const std::string& got) const {
  const YAML::Node node = node_[key];
  throw InputError(file_, PathOf(key), expected,
                   got + YamlLine(node.IsDefined() ? node : node_));
}

void YamlMapReader::FailSelf(const std::string& expected,
                             const std::string& got) const {
  throw InputError(file_, key_path_.empty() ? "<document>" : key_path_,
                   expected, got + YamlLine(node_));
}

void YamlMapReader::Missing(const std::string& key,
                            const std::string& expected) const {
  const std::string where =
      key_path_.empty() ? "" : " in the map" + YamlLine(node_);
  throw InputError(file_, PathOf(key), expected,
                   "nothing (field missing)" + where);
}

const std::vector<std::string>& YamlRotationKeys() {
  static const std::vector<std::string> keys = {
      "rotation_vector_rad", "quaternion_xyzw", "rotation_matrix", "yaw_deg"};
  return keys;
}

namespace {

constexpr const char* kMatrixExpected =
    "a rotation matrix as three rows [[r00, r01, r02], [r10, r11, r12], "
    "[r20, r21, r22]]";

// The 3 x 3 matrix of three rows of three finite numbers at `key`.
Eigen::Matrix3d ReadMatrixRows(const YamlMapReader& map,
                               const std::string& key) {
  const YAML::Node rows = map.Sequence(key, kMatrixExpected);
  if (rows.size() != 3) {
    map.Fail(key, kMatrixExpected,
             "a sequence of " + std::to_string(rows.size()) + " rows");
  }
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i) {
    const std::vector<double> row = YamlDoubles(
        map.file(), rows[i], map.PathOf(key) + "[" + std::to_string(i) + "]", 3,
        3, "a row of three numbers");
    for (int j = 0; j < 3; ++j) m(i, j) = row[j];
  }
  return m;
}

std::string Number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// A rotation vector's angle beyond this is no rotation a file means (they
// are below pi), and from about 1e154 rad its norm overflows to infinity.
constexpr double kMaxRotationVectorNormRad = 1000.0;

// The rotation of the rotation vector at `key`.
Eigen::Quaterniond ReadRotationVector(const YamlMapReader& map,
                                      const std::string& key) {
  const std::string expected =
      "a rotation vector [rx, ry, rz] (axis * angle, radians, |r| <= " +
      Number(kMaxRotationVectorNormRad) + ")";
  const Eigen::Vector3d r = map.GetVector3(key, expected);
  if (!(r.stableNorm() <= kMaxRotationVectorNormRad)) {
    map.Fail(key, expected, "|r| = " + Number(r.stableNorm()) + " rad");
  }
  return Rigid3d::FromAngleAxis(r, Eigen::Vector3d::Zero()).rotation;
}

}  // namespace

Eigen::Quaterniond ReadCalibrationRotation(const YamlMapReader& map) {
  const double tol = kCalibrationRotationTolerance;
  const std::string within = " within " + Number(tol);
  std::vector<std::pair<std::string, Eigen::Quaterniond>> forms;
  if (map.Has("rotation_vector_rad")) {
    forms.emplace_back("rotation_vector_rad",
                       ReadRotationVector(map, "rotation_vector_rad"));
  }
  if (map.Has("quaternion_xyzw")) {
    const std::string expected =
        "a unit quaternion [qx, qy, qz, qw] (norm" + within + " of 1)";
    const std::vector<double> q =
        map.GetDoubles("quaternion_xyzw", 4, 4, expected);
    const Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
    if (!(std::abs(quat.norm() - 1.0) <= tol)) {
      map.Fail("quaternion_xyzw", expected,
               "a quaternion of norm " + Number(quat.norm()));
    }
    forms.emplace_back("quaternion_xyzw", quat.normalized());
  }
  if (map.Has("rotation_matrix")) {
    const Eigen::Matrix3d m = ReadMatrixRows(map, "rotation_matrix");
    const double orthogonality =
        (m * m.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    const double det = m.determinant();
    if (!(orthogonality <= tol) || !(std::abs(det - 1.0) <= tol)) {
      map.Fail("rotation_matrix",
               std::string(kMatrixExpected) +
                   " (max |R R^T - I| and |det - 1|" + within + ")",
               "max |R R^T - I| = " + Number(orthogonality) +
                   ", det = " + Number(det));
    }
    forms.emplace_back("rotation_matrix", Eigen::Quaterniond(m).normalized());
  }
  if (forms.empty()) {
    map.FailSelf(
        "a rotation (rotation_vector_rad, quaternion_xyzw or "
        "rotation_matrix)",
        "none of them");
  }
  for (size_t i = 1; i < forms.size(); ++i) {
    const double angle_rad = forms[0].second.angularDistance(forms[i].second);
    if (!(angle_rad <= tol)) {
      map.Fail(forms[i].first,
               "the same rotation as " + forms[0].first + " (within " +
                   Number(tol) + " rad)",
               "a rotation " + Number(angle_rad) + " rad away from it");
    }
  }
  return forms[0].second;
}

Eigen::Quaterniond ReadRotation(const YamlMapReader& map, bool required) {
  std::vector<std::string> given;
  for (const std::string& key : YamlRotationKeys()) {
    if (map.Has(key)) given.push_back(key);
  }
  const std::string one_of =
      "one of rotation_vector_rad, quaternion_xyzw, rotation_matrix or "
      "yaw_deg";
  if (given.empty()) {
    if (!required) return Eigen::Quaterniond::Identity();
    map.FailSelf("a rotation (" + one_of + ")", "none of them");
  }
  if (given.size() > 1) {
    map.Fail(given[1], "only " + one_of,
             "both " + given[0] + " and " + given[1]);
  }
  const std::string& key = given[0];
  if (key == "rotation_vector_rad") {
    return ReadRotationVector(map, key);
  }
  if (key == "yaw_deg") {
    const double yaw_deg = map.Get<double>(key, "an angle about +z in degrees");
    return Eigen::Quaterniond(
        Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
  }
  if (key == "quaternion_xyzw") {
    const std::string expected = "a unit quaternion [qx, qy, qz, qw]";
    const std::vector<double> q = map.GetDoubles(key, 4, 4, expected);
    const Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
    if (std::abs(quat.norm() - 1.0) > kYamlUnitTolerance) {
      std::ostringstream want, got;
      want << expected << " (norm within " << kYamlUnitTolerance << " of 1)";
      got << "a quaternion of norm " << quat.norm();
      map.Fail(key, want.str(), got.str());
    }
    return quat.normalized();
  }
  // rotation_matrix
  const std::string expected = kMatrixExpected;
  const Eigen::Matrix3d m = ReadMatrixRows(map, key);
  const double orthogonality =
      (m * m.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality > kYamlRotationMatrixTolerance || m.determinant() <= 0) {
    std::ostringstream got;
    got << "max |R R^T - I| = " << orthogonality
        << ", det = " << m.determinant();
    std::ostringstream want;
    want << expected << " (max |R R^T - I| <= " << kYamlRotationMatrixTolerance
         << ", det > 0)";
    map.Fail(key, want.str(), got.str());
  }
  // Nearest rotation (polar decomposition by SVD).
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd =
      JacobiSvd<Eigen::Matrix3d>(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return Eigen::Quaterniond(svd.matrixU() * svd.matrixV().transpose())
      .normalized();
}

Rigid3d ReadPose(const YamlMapReader& map) {
  std::vector<std::string> known = YamlRotationKeys();
  known.push_back("translation_m");
  map.RejectUnknownKeys(known);
  const Eigen::Quaterniond rotation = ReadRotation(map, /*required=*/true);
  const Eigen::Vector3d translation =
      map.GetVector3("translation_m", "a translation [x, y, z] in metres");
  return Rigid3d(rotation, translation);
}

Eigen::Vector3d ReadUnitVector(const YamlMapReader& map,
                               const std::string& key) {
  std::ostringstream expected;
  expected << "a unit vector [x, y, z] (norm within " << kYamlUnitTolerance
           << " of 1)";
  const Eigen::Vector3d v = map.GetVector3(key, expected.str());
  if (std::abs(v.norm() - 1.0) > kYamlUnitTolerance) {
    std::ostringstream got;
    got << "a vector of norm " << v.norm();
    map.Fail(key, expected.str(), got.str());
  }
  return v.normalized();
}

void EmitVector(YAML::Emitter& out, const Eigen::Vector3d& v) {
  out << YAML::Flow << YAML::BeginSeq << v.x() << v.y() << v.z()
      << YAML::EndSeq;
}

void EmitPoseKeys(YAML::Emitter& out, const Rigid3d& b_from_a,
                  const PoseKeys& keys) {
  out << YAML::Key << "rotation_vector_rad" << YAML::Value;
  EmitVector(out, QuaternionToRotationVector(b_from_a.rotation));
  if (keys.quaternion) {
    const Eigen::Quaterniond& q = b_from_a.rotation;
    out << YAML::Key << "quaternion_xyzw" << YAML::Value << YAML::Flow
        << YAML::BeginSeq << q.x() << q.y() << q.z() << q.w() << YAML::EndSeq;
  }
  if (keys.rotation_matrix) {
    const Eigen::Matrix3d r = b_from_a.rotation.toRotationMatrix();
    out << YAML::Key << "rotation_matrix" << YAML::Value << YAML::BeginSeq;
    for (int i = 0; i < 3; ++i) EmitVector(out, r.row(i).transpose());
    out << YAML::EndSeq;
  }
  out << YAML::Key << "translation_m" << YAML::Value;
  EmitVector(out, b_from_a.translation);
}

void EmitPose(YAML::Emitter& out, const Rigid3d& b_from_a,
              const PoseKeys& keys) {
  out << YAML::BeginMap;
  EmitPoseKeys(out, b_from_a, keys);
  out << YAML::EndMap;
}

}  // namespace mmcal
