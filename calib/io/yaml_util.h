// Reading hand-written YAML files with messages a user can act on. Every
// error is an InputError that names the file, the key path of the offending
// field (`spheres[3].radius_m`, `stereo.left.fx`), what was expected, what
// was found and the line it was found on (docs/conventions.md, "Errors").
// LoadYamlFile parses a file; YamlMapReader reads the fields of one map of
// it and hands out readers for the maps and lists below it, each knowing its
// key path; ReadRotation / ReadPose read the rotation and pose forms shared
// by the scene and rig files (docs/dataset-format.md). Used by every YAML
// reader of mmcal (target, scene, rig, dataset, ball distances, truth,
// stereo.yaml, axis.yaml, extrinsic.yaml), so that one piece of code decides
// what a malformed file gives (docs/formats.md, "Rules every YAML reader
// applies").
#pragma once

#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <yaml-cpp/yaml.h>

#include "calib/core/rigid.h"

namespace mmcal {

// " at line N" (1-based) when yaml-cpp knows where the node came from, else
// "".
std::string YamlLine(const YAML::Node& node);

// What a node holds, for the "got ..." half of a message: "a map at line 4",
// "a sequence at line 4", "an empty value at line 4" or "'big' at line 4".
std::string YamlDescribe(const YAML::Node& node);

// Parses the YAML file at `path`; `what` names the file's role in messages
// ("target file", "scene file"). Throws InputError "<path>: cannot open
// <what>: no such file" (or "not a regular file", "not readable"),
// "<path>:<line>: not valid YAML: <reason>" or "<path>: cannot read <what>:
// <reason>".
// Every file it parses is checked by RejectDuplicateKeys.
YAML::Node LoadYamlFile(const std::string& path, const std::string& what);

// Throws InputError "<file>: field '<key path>': expected each key once in
// a map, got a second '<key>' at line N (the first at line M)" for the first
// map of `root` that holds a key twice (yaml-cpp keeps both silently, and a
// reader would see only one of them). A document of more than kYamlMaxNodes
// nodes, counting every expansion of an alias, is refused too (a few lines
// of aliases can stand for billions of nodes).
void RejectDuplicateKeys(const std::string& file, const YAML::Node& root);
inline constexpr size_t kYamlMaxNodes = 4'000'000;

// The file LoadYamlFile read last on this thread ("" before any).
const std::string& LastYamlFileLoaded();

// A yaml-cpp exception a reader did not turn into an InputError itself, in
// words for a user: the YAML file read last, the line and column yaml-cpp
// marks, its reason, and what it usually means ("operator[] call on a
// scalar": a value where a map was expected). Used by the commands'
// boundary (tools/main.cc).
std::string DescribeYamlException(const YAML::Exception& e);

// The numbers of a sequence node at `key_path` (between min_size and
// max_size of them, all finite); throws InputError naming the item at fault.
std::vector<double> YamlDoubles(const std::string& file, const YAML::Node& node,
                                const std::string& key_path, int min_size,
                                int max_size, const std::string& expected);

// Reads the fields of one YAML map. Copies are cheap (yaml-cpp nodes are
// handles). All getters throw InputError(file, key path, expected, got).
class YamlMapReader {
 public:
  // `key_path` is the path of `node` in the file, "" for the document.
  // Throws InputError (field = key_path, or "<document>") unless `node` is a
  // map; `expected` describes the map in that message.
  YamlMapReader(const std::string& file, const YAML::Node& node,
                const std::string& key_path,
                const std::string& expected = "a map");

  const std::string& file() const { return file_; }
  const std::string& key_path() const { return key_path_; }
  const YAML::Node& node() const { return node_; }

  // Key path of a field of this map: "spheres[3].radius_m", or "radius_m"
  // for a field of the document.
  std::string PathOf(const std::string& key) const;
  bool Has(const std::string& key) const;
  // The field's node (undefined when the key is absent).
  YAML::Node Node(const std::string& key) const;

  // Throws for the first key not in `known` (a typo is reported, not
  // silently ignored: expected "one of ...", got "an unknown field at line
  // N") and for a key given twice.
  void RejectUnknownKeys(const std::vector<std::string>& known) const;

  // A present, non-empty scalar field; otherwise throws ("nothing (field
  // missing) in the map at line N", "an empty value", "a map", ...).
  YAML::Node Scalar(const std::string& key, const std::string& expected) const;
  // A scalar converted to T (int, double, bool, std::string, ...); a value
  // yaml-cpp cannot convert (radius_m: "big", rows: 6.5) throws with the
  // value and its line. Doubles must be finite.
  template <typename T>
  T Get(const std::string& key, const std::string& expected) const {
    const YAML::Node node = Scalar(key, expected);
    T value;
    try {
      value = node.as<T>();
    } catch (const YAML::Exception&) {
      Fail(key, expected, "'" + node.Scalar() + "'");
    }
    if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(value)) Fail(key, expected, "'" + node.Scalar() + "'");
    }
    return value;
  }
  // The same, or `fallback` when the key is absent.
  template <typename T>
  T GetOr(const std::string& key, const T& fallback,
          const std::string& expected) const {
    return Has(key) ? Get<T>(key, expected) : fallback;
  }
  // A sequence of between min_size and max_size finite numbers.
  std::vector<double> GetDoubles(const std::string& key, int min_size,
                                 int max_size,
                                 const std::string& expected) const;
  // A sequence of exactly three finite numbers.
  Eigen::Vector3d GetVector3(const std::string& key,
                             const std::string& expected) const;

  // A field that is itself a map.
  YamlMapReader Map(const std::string& key, const std::string& expected) const;
  // A field that is a sequence (possibly empty); throws when it is absent.
  YAML::Node Sequence(const std::string& key,
                      const std::string& expected) const;
  // A sequence of maps, one reader each with key path "key[i]"; an absent
  // key gives an empty list unless `required`.
  std::vector<YamlMapReader> MapList(const std::string& key, bool required,
                                     const std::string& expected_list,
                                     const std::string& expected_item) const;

  // Throws InputError(file, PathOf(key), expected, got + " at line N"), the
  // line of the field, or of this map when the field is absent.
  [[noreturn]] void Fail(const std::string& key, const std::string& expected,
                         const std::string& got) const;
  // The same about this map as a whole (field = key_path()).
  [[noreturn]] void FailSelf(const std::string& expected,
                             const std::string& got) const;

 private:
  [[noreturn]] void Missing(const std::string& key,
                            const std::string& expected) const;

  std::string file_;
  YAML::Node node_;
  std::string key_path_;
};

// Rotations and poses in files (docs/dataset-format.md, "Poses"). A rotation
// is given by exactly one of these fields of the map that holds it:
//   rotation_vector_rad: [rx, ry, rz]      axis * angle, radians, |r| <= 1000
//   quaternion_xyzw: [qx, qy, qz, qw]      |q| within kYamlUnitTolerance of 1
//   rotation_matrix: [[r00, r01, r02], [r10, ...], [r20, ...]]   rows;
//                     max |R R^T - I| <= kYamlRotationMatrixTolerance,
//                     det > 0
//   yaw_deg: angle                          about +z, degrees
// Near-unit quaternions and near-orthonormal matrices are normalised.
inline constexpr double kYamlUnitTolerance = 1e-3;
inline constexpr double kYamlRotationMatrixTolerance = 1e-4;
// The rotation fields ReadRotation knows, for RejectUnknownKeys lists.
const std::vector<std::string>& YamlRotationKeys();

// The rotation given in `map`. When none of the fields is present: identity
// if !required, else InputError. Two of them given is an InputError.
Eigen::Quaterniond ReadRotation(const YamlMapReader& map, bool required);

// The rotation of a pose map in a calibration file mmcal wrote (stereo.yaml,
// extrinsic.yaml), where several forms may be given for other readers:
// every one of rotation_vector_rad, quaternion_xyzw and rotation_matrix
// that is present is read, at least one must be, and
//   - the quaternion's norm is within kCalibrationRotationTolerance of 1,
//   - the matrix has max |R R^T - I| and |det R - 1| within it,
//   - all the given forms are the same rotation within it (radians).
// Files are written with 17 digits, so a file mmcal wrote passes by far.
inline constexpr double kCalibrationRotationTolerance = 1e-6;
Eigen::Quaterniond ReadCalibrationRotation(const YamlMapReader& map);

// A pose map: `translation_m: [x, y, z]` (metres) and one rotation field;
// no other fields. Maps b_from_a: p_in_b = R p_in_a + t.
Rigid3d ReadPose(const YamlMapReader& map);

// A unit vector field (e.g. an axis): three numbers whose norm is within
// kYamlUnitTolerance of 1, returned normalised.
Eigen::Vector3d ReadUnitVector(const YamlMapReader& map,
                               const std::string& key);

// Writers for the same forms: a flow sequence of the vector's values, and a
// pose map {rotation_vector_rad, translation_m}. Set the emitter's double
// precision to 17 for exact round trips.
void EmitVector(YAML::Emitter& out, const Eigen::Vector3d& v);
// The redundant forms a pose map may add for other readers (ReadPose takes
// either rotation key alone): quaternion_xyzw after rotation_vector_rad,
// then rotation_matrix (3 rows).
struct PoseKeys {
  bool quaternion = false;
  bool rotation_matrix = false;
};
void EmitPose(YAML::Emitter& out, const Rigid3d& b_from_a,
              const PoseKeys& keys = {});
// The same keys into a map the caller has begun (and may add to).
void EmitPoseKeys(YAML::Emitter& out, const Rigid3d& b_from_a,
                  const PoseKeys& keys = {});

}  // namespace mmcal
