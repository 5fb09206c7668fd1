// Reading, writing and checking the scene file (scene_config.h,
// docs/dataset-format.md "Scene file").
#include "datasets/scene_config.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"
#include "calib/core/text.h"
#include "calib/io/yaml_util.h"
#include "datasets/board_poses.h"

namespace mmcal {
namespace {

constexpr int kSceneFormatVersion = 1;
// A length above this many metres is a unit mistake, not a lab.
constexpr double kMaxLengthM = 100.0;
// Positions and pose translations: every coordinate within this many
// metres of the world origin. The simulated lidar sees at most 1000 m
// (rig_config.cc's range_max_m bound), so nothing beyond can be in view; a
// value there is a unit mistake or a corrupt file (1e300 squared
// overflows the renderers' distances).
constexpr double kMaxCoordinateM = 1000.0;
constexpr double kMaxRangeBiasM = 1.0;
constexpr int kMaxBoardPoses = 1000;
constexpr double kMaxBoardDistanceM = 20.0;
constexpr double kMaxTiltDeg = 80.0;
constexpr double kMaxRollDeg = 180.0;
constexpr double kMaxBoardMarginPx = 100.0;
// Values ValidateSceneGeometry accepts as unit / orthogonal (the loader
// normalises, so only scenes built in code can miss these).
constexpr double kUnitCheckTolerance = 1e-6;
// Surface samples of cylinders (and of boxes tested against cylinders) are
// at most this far apart.
constexpr double kSampleSpacingM = 0.01;
constexpr int kNumRoomRays = 256;

std::string Point(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(3) << "(" << p.x() << ", " << p.y()
    << ", " << p.z() << ") m";
  return s.str();
}

const char* KindKey(PrimitiveKind kind) {
  switch (kind) {
    case PrimitiveKind::kRectangle:
      return "rectangles";
    case PrimitiveKind::kBox:
      return "boxes";
    case PrimitiveKind::kSphere:
      return "spheres";
    case PrimitiveKind::kCylinder:
      return "cylinders";
  }
  return "?";
}

const char* TextureName(Material::Texture texture) {
  switch (texture) {
    case Material::Texture::kSolid:
      return "solid";
    case Material::Texture::kChecker:
      return "checker";
    case Material::Texture::kNoise:
      return "noise";
  }
  return "?";
}

// ---------------------------------------------------------------- reading

std::string LengthExpected() {
  return "a positive length in metres (at most " + StreamText(kMaxLengthM) +
         ")";
}

double ReadLength(const YamlMapReader& map, const std::string& key) {
  const double v = map.Get<double>(key, LengthExpected());
  if (!(v > 0) || v > kMaxLengthM)
    map.Fail(key, LengthExpected(), StreamText(v));
  return v;
}

Eigen::Vector3d ReadLengths(const YamlMapReader& map, const std::string& key) {
  const std::string expected =
      "three positive lengths [x, y, z] in metres (at most " +
      StreamText(kMaxLengthM) + ")";
  const Eigen::Vector3d v = map.GetVector3(key, expected);
  if (!(v.minCoeff() > 0) || v.maxCoeff() > kMaxLengthM) {
    map.Fail(key, expected,
             "[" + StreamText(v.x()) + ", " + StreamText(v.y()) + ", " +
                 StreamText(v.z()) + "]");
  }
  return v;
}

std::string CoordinatesExpected(const std::string& what) {
  return what + " [x, y, z] in metres (world frame), each coordinate in [-" +
         StreamText(kMaxCoordinateM) + ", " + StreamText(kMaxCoordinateM) + "]";
}

std::string VectorText(const Eigen::Vector3d& v) {
  return "[" + StreamText(v.x()) + ", " + StreamText(v.y()) + ", " +
         StreamText(v.z()) + "]";
}

Eigen::Vector3d ReadPosition(const YamlMapReader& map, const std::string& key) {
  const std::string expected = CoordinatesExpected("a position");
  const Eigen::Vector3d v = map.GetVector3(key, expected);
  if (!(v.cwiseAbs().maxCoeff() <= kMaxCoordinateM)) {
    map.Fail(key, expected, VectorText(v));
  }
  return v;
}

// ReadPose with its translation_m bounded as a position.
Rigid3d ReadBoundedScenePose(const YamlMapReader& map) {
  const Rigid3d pose = ReadPose(map);
  if (!(pose.translation.cwiseAbs().maxCoeff() <= kMaxCoordinateM)) {
    map.Fail("translation_m", CoordinatesExpected("a translation"),
             VectorText(pose.translation));
  }
  return pose;
}

Eigen::Vector3d ReadColour(const YamlMapReader& map, const std::string& key) {
  const std::string expected = "a colour [r, g, b] with values in [0, 1]";
  const Eigen::Vector3d v = map.GetVector3(key, expected);
  if (v.minCoeff() < 0 || v.maxCoeff() > 1) {
    map.Fail(key, expected,
             "[" + StreamText(v.x()) + ", " + StreamText(v.y()) + ", " +
                 StreamText(v.z()) + "]");
  }
  return v;
}

class SceneReader {
 public:
  explicit SceneReader(const std::string& path) : path_(path) {}

  SceneConfig Read(const YAML::Node& root) {
    const YamlMapReader doc(path_, root, "",
                            "a map of scene fields (materials, rectangles, "
                            "boxes, spheres, cylinders, rig, boards)");
    doc.RejectUnknownKeys({"version", "materials", "rectangles", "boxes",
                           "spheres", "cylinders", "rig", "boards"});
    const std::string version_expected =
        "format version " + StreamText(kSceneFormatVersion);
    if (doc.Has("version") &&
        doc.Get<int>("version", version_expected) != kSceneFormatVersion) {
      doc.Fail("version", version_expected, doc.Node("version").Scalar());
    }
    SceneConfig config;
    Scene& scene = config.scene;
    const std::vector<YamlMapReader> materials =
        doc.MapList("materials", /*required=*/true, "a list of materials",
                    "a material map (name, texture, rgb, ...)");
    if (materials.empty()) {
      doc.Fail("materials", "at least one material", "an empty list");
    }
    for (const YamlMapReader& m : materials) {
      scene.materials.push_back(ReadMaterial(m));
    }
    for (const YamlMapReader& m :
         List(doc, "rectangles",
              "a rectangle map (centre_m, u_axis, v_axis, "
              "half_u_m, half_v_m, material)")) {
      scene.rectangles.push_back(ReadRectangle(m));
    }
    for (const YamlMapReader& m :
         List(doc, "boxes",
              "a box map (centre_m, half_extents_m, material "
              "and optionally a rotation)")) {
      scene.boxes.push_back(ReadBox(m));
    }
    for (const YamlMapReader& m :
         List(doc, "spheres", "a sphere map (centre_m, radius_m, material)")) {
      scene.spheres.push_back(ReadSphere(m));
    }
    for (const YamlMapReader& m :
         List(doc, "cylinders",
              "a cylinder map (base_m, axis, radius_m, "
              "height_m, material)")) {
      scene.cylinders.push_back(ReadCylinder(m));
    }
    const YamlMapReader rig = doc.Map("rig", "a map with world_from_cloud");
    rig.RejectUnknownKeys({"world_from_cloud"});
    config.world_from_cloud = ReadBoundedScenePose(
        rig.Map("world_from_cloud",
                "a pose map (translation_m and one rotation "
                "field) placing the cloud frame in the world"));
    if (doc.Has("boards")) {
      config.boards = ReadBoards(doc.Map(
          "boards",
          "a map with target and either world_from_board or generator"));
    }
    return config;
  }

  // "spheres[3] (line 57)": how findings name a primitive of this file.
  std::string PrimitiveName(PrimitiveKind kind, int index) const {
    std::string name =
        std::string(KindKey(kind)) + "[" + StreamText(index) + "]";
    const auto it = lines_.find({kind, index});
    if (it != lines_.end() && it->second > 0) {
      name += " (line " + StreamText(it->second) + ")";
    }
    return name;
  }

 private:
  std::vector<YamlMapReader> List(const YamlMapReader& doc,
                                  const std::string& key,
                                  const std::string& item) {
    return doc.MapList(key, /*required=*/false, "a list of " + key, item);
  }

  void Remember(PrimitiveKind kind, int index, const YamlMapReader& map) {
    const YAML::Mark mark = map.node().Mark();
    lines_[{kind, index}] = mark.is_null() ? 0 : mark.line + 1;
  }

  Material ReadMaterial(const YamlMapReader& map) {
    map.RejectUnknownKeys({"name", "texture", "rgb", "rgb2", "texture_scale_m",
                           "range_bias_m", "lidar_dark"});
    Material m;
    const std::string name_expected =
        "a material name, non-empty and unique in the file";
    m.name = map.Get<std::string>("name", name_expected);
    if (m.name.empty()) map.Fail("name", name_expected, "''");
    for (size_t i = 0; i < material_names_.size(); ++i) {
      if (material_names_[i] == m.name) {
        map.Fail("name", name_expected,
                 "'" + m.name + "', already the name of materials[" +
                     StreamText(i) + "]");
      }
    }
    material_names_.push_back(m.name);
    const std::string texture_expected = "solid, checker or noise";
    const std::string texture =
        map.GetOr<std::string>("texture", "solid", texture_expected);
    if (texture == "solid") {
      m.texture = Material::Texture::kSolid;
    } else if (texture == "checker") {
      m.texture = Material::Texture::kChecker;
    } else if (texture == "noise") {
      m.texture = Material::Texture::kNoise;
    } else {
      map.Fail("texture", texture_expected, "'" + texture + "'");
    }
    m.rgb = ReadColour(map, "rgb");
    if (map.Has("rgb2")) m.rgb2 = ReadColour(map, "rgb2");
    if (map.Has("texture_scale_m")) {
      m.texture_scale_m = ReadLength(map, "texture_scale_m");
    }
    const std::string bias_expected =
        "a range bias in metres, |bias| <= " + StreamText(kMaxRangeBiasM);
    m.range_bias_m = map.GetOr<double>("range_bias_m", 0.0, bias_expected);
    if (std::abs(m.range_bias_m) > kMaxRangeBiasM) {
      map.Fail("range_bias_m", bias_expected, StreamText(m.range_bias_m));
    }
    m.lidar_dark =
        map.GetOr<bool>("lidar_dark", false, "true or false (a boolean)");
    return m;
  }

  int ReadMaterialRef(const YamlMapReader& map) const {
    std::string names;
    for (size_t i = 0; i < material_names_.size(); ++i) {
      names += (i == 0 ? "" : ", ") + material_names_[i];
    }
    const std::string expected =
        "the name of a material listed under materials (" + names + ")";
    const std::string name = map.Get<std::string>("material", expected);
    for (size_t i = 0; i < material_names_.size(); ++i) {
      if (material_names_[i] == name) return static_cast<int>(i);
    }
    map.Fail("material", expected, "'" + name + "', an unknown material");
  }

  Rectangle ReadRectangle(const YamlMapReader& map) {
    map.RejectUnknownKeys(
        {"centre_m", "u_axis", "v_axis", "half_u_m", "half_v_m", "material"});
    Remember(PrimitiveKind::kRectangle, num_rectangles_++, map);
    Rectangle r;
    r.centre_in_world = ReadPosition(map, "centre_m");
    r.u_axis = ReadUnitVector(map, "u_axis");
    r.v_axis = ReadUnitVector(map, "v_axis");
    const double dot = r.u_axis.dot(r.v_axis);
    if (std::abs(dot) > kYamlUnitTolerance) {
      std::ostringstream expected;
      expected << "a unit vector orthogonal to u_axis (|u_axis . v_axis| <= "
               << kYamlUnitTolerance << ")";
      map.Fail("v_axis", expected.str(),
               "u_axis . v_axis = " + StreamText(dot));
    }
    r.v_axis = (r.v_axis - dot * r.u_axis).normalized();
    r.half_u_m = ReadLength(map, "half_u_m");
    r.half_v_m = ReadLength(map, "half_v_m");
    r.material = ReadMaterialRef(map);
    return r;
  }

  Box ReadBox(const YamlMapReader& map) {
    std::vector<std::string> known = {"centre_m", "half_extents_m", "material"};
    for (const std::string& k : YamlRotationKeys()) known.push_back(k);
    map.RejectUnknownKeys(known);
    Remember(PrimitiveKind::kBox, num_boxes_++, map);
    Box b;
    const Eigen::Vector3d centre = ReadPosition(map, "centre_m");
    const Eigen::Quaterniond rotation = ReadRotation(map, /*required=*/false);
    b.world_from_box = Rigid3d(rotation, centre);
    b.half_extents_m = ReadLengths(map, "half_extents_m");
    b.material = ReadMaterialRef(map);
    return b;
  }

  Sphere ReadSphere(const YamlMapReader& map) {
    map.RejectUnknownKeys({"centre_m", "radius_m", "material"});
    Remember(PrimitiveKind::kSphere, num_spheres_++, map);
    Sphere s;
    s.centre_in_world = ReadPosition(map, "centre_m");
    s.radius_m = ReadLength(map, "radius_m");
    s.material = ReadMaterialRef(map);
    return s;
  }

  Cylinder ReadCylinder(const YamlMapReader& map) {
    map.RejectUnknownKeys(
        {"base_m", "axis", "radius_m", "height_m", "material"});
    Remember(PrimitiveKind::kCylinder, num_cylinders_++, map);
    Cylinder c;
    c.base_in_world = ReadPosition(map, "base_m");
    c.axis = ReadUnitVector(map, "axis");
    c.radius_m = ReadLength(map, "radius_m");
    c.height_m = ReadLength(map, "height_m");
    c.material = ReadMaterialRef(map);
    return c;
  }

  BoardPoses ReadBoards(const YamlMapReader& map) {
    map.RejectUnknownKeys({"target", "world_from_board", "generator"});
    BoardPoses boards;
    const std::string target_expected =
        "the path of a valid target file (docs/targets.md), relative to this "
        "file's directory";
    const std::string target = map.Get<std::string>("target", target_expected);
    std::filesystem::path target_path(target);
    if (target_path.is_relative()) {
      target_path = std::filesystem::path(path_).parent_path() / target_path;
    }
    boards.target_path = target_path.lexically_normal().string();
    try {
      boards.target = LoadTargetSpec(boards.target_path);
    } catch (const InputError& e) {
      map.Fail("target", target_expected,
               "'" + target + "' (" + e.what() + ")");
    }
    const bool has_list = map.Has("world_from_board");
    const bool has_generator = map.Has("generator");
    if (has_list == has_generator) {
      map.FailSelf(
          "exactly one of world_from_board (a list of poses) or "
          "generator",
          has_list ? "both" : "neither");
    }
    if (has_list) {
      const std::vector<YamlMapReader> poses = map.MapList(
          "world_from_board", /*required=*/true, "a list of pose maps",
          "a pose map (translation_m and one rotation field)");
      if (poses.empty() || static_cast<int>(poses.size()) > kMaxBoardPoses) {
        map.Fail("world_from_board",
                 "between 1 and " + StreamText(kMaxBoardPoses) + " poses",
                 StreamText(poses.size()) + " poses");
      }
      for (const YamlMapReader& pose : poses) {
        boards.world_from_board.push_back(ReadBoundedScenePose(pose));
      }
      return boards;
    }
    const YamlMapReader g =
        map.Map("generator",
                "a map (count, distance_m, max_tilt_deg, max_roll_deg, "
                "margin_px, seed)");
    g.RejectUnknownKeys({"count", "distance_m", "max_tilt_deg", "max_roll_deg",
                         "margin_px", "seed"});
    BoardPoseGenerator gen;
    const std::string count_expected =
        "an integer number of poses in [1, " + StreamText(kMaxBoardPoses) + "]";
    gen.count = g.Get<int>("count", count_expected);
    if (gen.count < 1 || gen.count > kMaxBoardPoses) {
      g.Fail("count", count_expected, StreamText(gen.count));
    }
    const std::string distance_expected =
        "[min, max] distances in metres from the left camera, 0 < min <= "
        "max <= " +
        StreamText(kMaxBoardDistanceM);
    const std::vector<double> d =
        g.GetDoubles("distance_m", 2, 2, distance_expected);
    if (!(d[0] > 0 && d[0] <= d[1] && d[1] <= kMaxBoardDistanceM)) {
      g.Fail("distance_m", distance_expected,
             "[" + StreamText(d[0]) + ", " + StreamText(d[1]) + "]");
    }
    gen.min_distance_m = d[0];
    gen.max_distance_m = d[1];
    const auto read_angle = [&](const std::string& key, double max_deg,
                                double fallback) {
      const std::string expected =
          "an angle in [0, " + StreamText(max_deg) + "] degrees";
      const double v = g.GetOr<double>(key, fallback, expected);
      if (v < 0 || v > max_deg) g.Fail(key, expected, StreamText(v));
      return v;
    };
    gen.max_tilt_deg =
        read_angle("max_tilt_deg", kMaxTiltDeg, gen.max_tilt_deg);
    gen.max_roll_deg =
        read_angle("max_roll_deg", kMaxRollDeg, gen.max_roll_deg);
    const std::string margin_expected =
        "pixels in [0, " + StreamText(kMaxBoardMarginPx) + "]";
    gen.margin_px =
        g.GetOr<double>("margin_px", gen.margin_px, margin_expected);
    if (!(gen.margin_px >= 0 && gen.margin_px <= kMaxBoardMarginPx)) {
      g.Fail("margin_px", margin_expected, StreamText(gen.margin_px));
    }
    const std::string seed_expected = "a non-negative integer seed";
    const int64_t seed = g.Get<int64_t>("seed", seed_expected);
    if (seed < 0) g.Fail("seed", seed_expected, StreamText(seed));
    gen.seed = static_cast<uint64_t>(seed);
    boards.generator = gen;
    return boards;
  }

  std::string path_;
  std::vector<std::string> material_names_;
  std::map<std::pair<PrimitiveKind, int>, int> lines_;
  int num_rectangles_ = 0;
  int num_boxes_ = 0;
  int num_spheres_ = 0;
  int num_cylinders_ = 0;
};

SceneConfig LoadAndCheck(const std::string& path, const RigConfig* rig) {
  const YAML::Node root = LoadYamlFile(path, "scene file");
  SceneReader reader(path);
  SceneConfig config = reader.Read(root);
  SceneGeometryOptions options;
  options.primitive_name = [&reader](PrimitiveKind kind, int index) {
    return reader.PrimitiveName(kind, index);
  };
  std::vector<Eigen::Vector3d> sensors;
  if (rig != nullptr) {
    for (const SensorCentre& s :
         SensorCentresInWorld(*rig, config.world_from_cloud)) {
      sensors.push_back(s.p_in_world);
      options.sensor_names.push_back(s.name);
    }
  } else {
    sensors.push_back(config.world_from_cloud.translation);
    options.sensor_names.push_back(
        "the cloud origin (rig.world_from_cloud.translation_m)");
  }
  const std::vector<std::string> findings =
      ValidateSceneGeometry(config.scene, sensors, options);
  if (!findings.empty()) {
    std::string message = path + ": impossible scene geometry (" +
                          StreamText(findings.size()) +
                          (findings.size() == 1 ? " problem" : " problems") +
                          "; see docs/dataset-format.md, \"Scene file\"):";
    for (const std::string& f : findings) message += "\n  - " + f;
    throw InputError(message);
  }
  return config;
}

// ---------------------------------------------------------------- geometry

// An oriented box; a rectangle is one with zero thickness along its normal.
struct Obb {
  Eigen::Vector3d centre;
  Eigen::Matrix3d axes;  // columns: unit axes
  Eigen::Vector3d half;
};

Obb ObbOf(const Box& b) {
  return {b.world_from_box.translation,
          b.world_from_box.rotation.toRotationMatrix(), b.half_extents_m};
}

Obb ObbOf(const Rectangle& r) {
  Eigen::Matrix3d axes;
  axes << r.u_axis, r.v_axis, r.Normal().normalized();
  return {r.centre_in_world, axes, Eigen::Vector3d(r.half_u_m, r.half_v_m, 0)};
}

// How far the two must move apart along the best separating axis (the 15
// axes of the separating-axis theorem); <= 0 when they touch or are apart.
double PenetrationDepth(const Obb& a, const Obb& b) {
  std::vector<Eigen::Vector3d> axes;
  for (int i = 0; i < 3; ++i) {
    axes.push_back(a.axes.col(i));
    axes.push_back(b.axes.col(i));
  }
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const Eigen::Vector3d c = a.axes.col(i).cross(b.axes.col(j));
      if (c.norm() > 1e-9) axes.push_back(c.normalized());
    }
  }
  double depth = kInf;
  const Eigen::Vector3d between = b.centre - a.centre;
  for (const Eigen::Vector3d& l : axes) {
    double ra = 0, rb = 0;
    for (int i = 0; i < 3; ++i) {
      ra += a.half(i) * std::abs(a.axes.col(i).dot(l));
      rb += b.half(i) * std::abs(b.axes.col(i).dot(l));
    }
    depth = std::min(depth, ra + rb - std::abs(between.dot(l)));
  }
  return depth;
}

int Steps(double length_m) {
  return std::max(1, static_cast<int>(std::ceil(length_m / kSampleSpacingM)));
}

// Points on a cylinder's side and caps, at most kSampleSpacingM apart.
std::vector<Eigen::Vector3d> SampleCylinder(const Cylinder& c) {
  const Eigen::Vector3d a = c.axis.normalized();
  const Eigen::Vector3d e1 = a.unitOrthogonal();
  const Eigen::Vector3d e2 = a.cross(e1);
  const int around = std::max(16, Steps(2 * M_PI * c.radius_m));
  const int along = Steps(c.height_m);
  const int rings = Steps(c.radius_m);
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < around; ++k) {
    const double phi = 2 * M_PI * k / around;
    const Eigen::Vector3d radial = std::cos(phi) * e1 + std::sin(phi) * e2;
    for (int h = 0; h <= along; ++h) {
      points.push_back(c.base_in_world + c.height_m * h / along * a +
                       c.radius_m * radial);
    }
    for (int r = 0; r < rings; ++r) {
      for (double h : {0.0, c.height_m}) {
        points.push_back(c.base_in_world + h * a +
                         c.radius_m * r / rings * radial);
      }
    }
  }
  return points;
}

// Points on a box's six faces, at most kSampleSpacingM apart (at most 200
// a side).
std::vector<Eigen::Vector3d> SampleBox(const Box& b) {
  std::vector<Eigen::Vector3d> points;
  const Eigen::Vector3d& h = b.half_extents_m;
  for (int axis = 0; axis < 3; ++axis) {
    const int i = (axis + 1) % 3, j = (axis + 2) % 3;
    const int ni = std::min(200, Steps(2 * h(i)));
    const int nj = std::min(200, Steps(2 * h(j)));
    for (double side : {-1.0, 1.0}) {
      for (int p = 0; p <= ni; ++p) {
        for (int q = 0; q <= nj; ++q) {
          Eigen::Vector3d local;
          local(axis) = side * h(axis);
          local(i) = -h(i) + 2 * h(i) * p / ni;
          local(j) = -h(j) + 2 * h(j) * q / nj;
          points.push_back(b.world_from_box * local);
        }
      }
    }
  }
  return points;
}

// Deepest point of `points` inside a solid given by its signed distance
// (negative inside): how deep it is, 0 when none is inside.
template <typename Distance>
double DeepestInside(const std::vector<Eigen::Vector3d>& points,
                     const Distance& distance) {
  double depth = 0;
  for (const Eigen::Vector3d& p : points) depth = std::max(depth, -distance(p));
  return depth;
}

// How far a cylinder pokes through a rectangle: the cylinder must straddle
// the rectangle's plane inside its outline; the smaller of its two reaches.
double CylinderThroughRectangle(const std::vector<Eigen::Vector3d>& points,
                                const Rectangle& r) {
  const Eigen::Vector3d n = r.Normal().normalized();
  double front = 0, back = 0;
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d q = p - r.centre_in_world;
    if (std::abs(q.dot(r.u_axis)) > r.half_u_m ||
        std::abs(q.dot(r.v_axis)) > r.half_v_m) {
      continue;
    }
    front = std::max(front, q.dot(n));
    back = std::max(back, -q.dot(n));
  }
  return std::min(front, back);
}

// Evenly spread unit directions (a Fibonacci sphere).
const std::vector<Eigen::Vector3d>& RoomRays() {
  static const std::vector<Eigen::Vector3d> rays = [] {
    std::vector<Eigen::Vector3d> out;
    const double golden = M_PI * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < kNumRoomRays; ++i) {
      const double z = 1.0 - (2.0 * i + 1.0) / kNumRoomRays;
      const double r = std::sqrt(1.0 - z * z);
      out.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
    }
    return out;
  }();
  return rays;
}

// The first rectangle whose back a ray from p meets before anything else,
// or -1: a point that sees a rectangle's back is behind it (outside the
// room).
int BackFacingRectangle(const Scene& scene, const Eigen::Vector3d& p) {
  for (const Eigen::Vector3d& d : RoomRays()) {
    const std::optional<Hit> hit = Intersect(scene, p, d);
    if (hit && hit->kind == PrimitiveKind::kRectangle &&
        scene.rectangles[hit->index].Normal().dot(d) > 0) {
      return hit->index;
    }
  }
  return -1;
}

std::string PrimitiveLabel(const SceneGeometryOptions& options,
                           PrimitiveKind kind, int i) {
  if (options.primitive_name) return options.primitive_name(kind, i);
  return std::string(KindKey(kind)) + "[" + StreamText(i) + "]";
}

class GeometryChecker {
 public:
  GeometryChecker(const Scene& scene, const SceneGeometryOptions& options)
      : scene_(scene), options_(options), tol_(options.contact_tolerance_m) {}

  std::vector<std::string> Run(const std::vector<Eigen::Vector3d>& sensors) {
    CheckValues();
    if (!findings_.empty()) return findings_;  // geometry needs sane values
    CheckSpheres();
    CheckBoxes();
    CheckCylinders();
    CheckSolidsInRoom();
    CheckSensors(sensors);
    return findings_;
  }

 private:
  std::string Name(PrimitiveKind kind, int i) const {
    return PrimitiveLabel(options_, kind, i);
  }
  std::string SensorName(size_t i) const {
    return i < options_.sensor_names.size() ? options_.sensor_names[i]
                                            : "sensor " + StreamText(i);
  }
  void Add(const std::string& finding) { findings_.push_back(finding); }

  void CheckValues() {
    const int num_materials = static_cast<int>(scene_.materials.size());
    const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
    const auto unit = [](const Eigen::Vector3d& v) {
      return v.allFinite() && std::abs(v.norm() - 1) <= kUnitCheckTolerance;
    };
    const auto material = [&](PrimitiveKind kind, int i, int m) {
      if (m < 0 || m >= num_materials) {
        Add(Name(kind, i) + ": material index " + StreamText(m) +
            " is not one of the scene's " + StreamText(num_materials) +
            " materials");
      }
    };
    for (int i = 0; i < num_materials; ++i) {
      if (!positive(scene_.materials[i].texture_scale_m)) {
        Add("materials[" + StreamText(i) +
            "]: texture_scale_m must be positive");
      }
    }
    for (size_t i = 0; i < scene_.rectangles.size(); ++i) {
      const Rectangle& r = scene_.rectangles[i];
      const PrimitiveKind k = PrimitiveKind::kRectangle;
      material(k, i, r.material);
      if (!positive(r.half_u_m) || !positive(r.half_v_m)) {
        Add(Name(k, i) + ": half_u_m and half_v_m must be positive");
      }
      if (!unit(r.u_axis) || !unit(r.v_axis) ||
          std::abs(r.u_axis.dot(r.v_axis)) > kUnitCheckTolerance ||
          !r.centre_in_world.allFinite()) {
        Add(Name(k, i) + ": u_axis and v_axis must be orthogonal unit vectors");
      }
    }
    for (size_t i = 0; i < scene_.boxes.size(); ++i) {
      const Box& b = scene_.boxes[i];
      material(PrimitiveKind::kBox, i, b.material);
      if (!positive(b.half_extents_m.minCoeff()) ||
          !b.half_extents_m.allFinite() ||
          !b.world_from_box.translation.allFinite()) {
        Add(Name(PrimitiveKind::kBox, i) + ": half_extents_m must be positive");
      }
    }
    for (size_t i = 0; i < scene_.spheres.size(); ++i) {
      const Sphere& s = scene_.spheres[i];
      material(PrimitiveKind::kSphere, i, s.material);
      if (!positive(s.radius_m) || !s.centre_in_world.allFinite()) {
        Add(Name(PrimitiveKind::kSphere, i) + ": radius_m must be positive");
      }
    }
    for (size_t i = 0; i < scene_.cylinders.size(); ++i) {
      const Cylinder& c = scene_.cylinders[i];
      const PrimitiveKind k = PrimitiveKind::kCylinder;
      material(k, i, c.material);
      if (!positive(c.radius_m) || !positive(c.height_m) ||
          !c.base_in_world.allFinite()) {
        Add(Name(k, i) + ": radius_m and height_m must be positive");
      }
      if (!unit(c.axis)) Add(Name(k, i) + ": axis must be a unit vector");
    }
  }

  void CheckSpheres() {
    const PrimitiveKind kS = PrimitiveKind::kSphere;
    std::vector<double> nearest_gap(scene_.spheres.size(), kInf);
    for (size_t i = 0; i < scene_.spheres.size(); ++i) {
      const Sphere& s = scene_.spheres[i];
      const Eigen::Vector3d& c = s.centre_in_world;
      const double r = s.radius_m;
      const std::string me = Name(kS, i);
      for (size_t k = 0; k < scene_.rectangles.size(); ++k) {
        const Rectangle& rect = scene_.rectangles[k];
        const Eigen::Vector3d q = c - rect.centre_in_world;
        const double dn = q.dot(rect.Normal().normalized());
        const bool over = std::abs(q.dot(rect.u_axis)) <= rect.half_u_m &&
                          std::abs(q.dot(rect.v_axis)) <= rect.half_v_m;
        const double d = DistanceToRectangle(rect, c);
        nearest_gap[i] = std::min(nearest_gap[i], d - r);
        const std::string other = Name(PrimitiveKind::kRectangle, k);
        if (over && dn < 0 && -dn <= r + tol_) {
          Add(me + ": centre " + (MillimetreText(-dn, 1) + " mm") +
              " behind the surface of " + other +
              " (a ball must sit on the front of its wall, the side "
              "u_axis x v_axis points to, centre one radius off it)");
        } else if (d < r - tol_) {
          Add(me + ": sunk " + (MillimetreText(r - d, 1) + " mm") + " into " +
              other + " (centre " + (MillimetreText(d, 1) + " mm") +
              " from its surface, radius " + (MillimetreText(r, 1) + " mm") +
              "; a ball may penetrate its wall by at most " +
              (MillimetreText(tol_, 1) + " mm") + ")");
        }
      }
      for (size_t k = 0; k < scene_.boxes.size(); ++k) {
        const double d = DistanceToBox(scene_.boxes[k], c);
        nearest_gap[i] = std::min(nearest_gap[i], d - r);
        SolidContact(me, r, d, Name(PrimitiveKind::kBox, k));
      }
      for (size_t k = 0; k < scene_.cylinders.size(); ++k) {
        const double d = DistanceToCylinder(scene_.cylinders[k], c);
        nearest_gap[i] = std::min(nearest_gap[i], d - r);
        SolidContact(me, r, d, Name(PrimitiveKind::kCylinder, k));
      }
      for (size_t j = i + 1; j < scene_.spheres.size(); ++j) {
        const Sphere& t = scene_.spheres[j];
        const double gap =
            (c - t.centre_in_world).norm() - s.radius_m - t.radius_m;
        nearest_gap[i] = std::min(nearest_gap[i], gap);
        nearest_gap[j] = std::min(nearest_gap[j], gap);
        if (gap < -tol_) {
          Add(me + " and " + Name(kS, j) + " overlap by " +
              (MillimetreText(-gap, 1) + " mm"));
        }
      }
    }
    for (size_t i = 0; i < scene_.spheres.size(); ++i) {
      if (nearest_gap[i] > tol_) {
        Add(Name(kS, i) + ": touches no surface (" +
            (std::isfinite(nearest_gap[i])
                 ? "the nearest is " +
                       (MillimetreText(nearest_gap[i], 1) + " mm") + " away"
                 : std::string("there is no other surface")) +
            "; a ball must rest on a wall, the floor or an object, within " +
            (MillimetreText(tol_, 1) + " mm") + ")");
      }
    }
  }

  // A sphere of radius r whose centre is at signed distance d from a solid.
  void SolidContact(const std::string& me, double r, double d,
                    const std::string& other) {
    if (d < 0) {
      Add(me + ": centre inside " + other + " (" +
          (MillimetreText(-d, 1) + " mm") +
          " below its "
          "surface)");
    } else if (d < r - tol_) {
      Add(me + ": sunk " + (MillimetreText(r - d, 1) + " mm") + " into " +
          other + " (centre " + (MillimetreText(d, 1) + " mm") +
          " from its surface, radius " + (MillimetreText(r, 1) + " mm") + ")");
    }
  }

  void CheckBoxes() {
    for (size_t i = 0; i < scene_.boxes.size(); ++i) {
      const Obb a = ObbOf(scene_.boxes[i]);
      for (size_t j = i + 1; j < scene_.boxes.size(); ++j) {
        const double depth = PenetrationDepth(a, ObbOf(scene_.boxes[j]));
        if (depth > tol_) {
          Add(Name(PrimitiveKind::kBox, i) + " and " +
              Name(PrimitiveKind::kBox, j) + " overlap by " +
              (MillimetreText(depth, 1) + " mm") +
              " (solids may touch, not interpenetrate)");
        }
      }
      for (size_t k = 0; k < scene_.rectangles.size(); ++k) {
        const double depth = PenetrationDepth(a, ObbOf(scene_.rectangles[k]));
        if (depth > tol_) {
          Add(Name(PrimitiveKind::kBox, i) + " passes " +
              (MillimetreText(depth, 1) + " mm") + " through " +
              Name(PrimitiveKind::kRectangle, k));
        }
      }
    }
  }

  void CheckCylinders() {
    const PrimitiveKind kC = PrimitiveKind::kCylinder;
    for (size_t i = 0; i < scene_.cylinders.size(); ++i) {
      const Cylinder& c = scene_.cylinders[i];
      const std::vector<Eigen::Vector3d> points = SampleCylinder(c);
      const auto inside_c = [&c](const Eigen::Vector3d& p) {
        return DistanceToCylinder(c, p);
      };
      for (size_t k = 0; k < scene_.boxes.size(); ++k) {
        const Box& b = scene_.boxes[k];
        const double depth = std::max(
            DeepestInside(
                points,
                [&b](const Eigen::Vector3d& p) { return DistanceToBox(b, p); }),
            DeepestInside(SampleBox(b), inside_c));
        if (depth > tol_) {
          Add(Name(kC, i) + " and " + Name(PrimitiveKind::kBox, k) +
              " overlap by " + (MillimetreText(depth, 1) + " mm") + " or more");
        }
      }
      for (size_t k = 0; k < scene_.rectangles.size(); ++k) {
        const double depth =
            CylinderThroughRectangle(points, scene_.rectangles[k]);
        if (depth > tol_) {
          Add(Name(kC, i) + " passes " + (MillimetreText(depth, 1) + " mm") +
              " through " + Name(PrimitiveKind::kRectangle, k));
        }
      }
      for (size_t j = i + 1; j < scene_.cylinders.size(); ++j) {
        const Cylinder& d = scene_.cylinders[j];
        const double depth =
            std::max(DeepestInside(points,
                                   [&d](const Eigen::Vector3d& p) {
                                     return DistanceToCylinder(d, p);
                                   }),
                     DeepestInside(SampleCylinder(d), inside_c));
        if (depth > tol_) {
          Add(Name(kC, i) + " and " + Name(kC, j) + " overlap by " +
              (MillimetreText(depth, 1) + " mm") + " or more");
        }
      }
    }
  }

  // Every solid's centre must see only fronts of rectangles (with the solid
  // itself taken out of the scene, so its own surface does not hide them).
  void CheckSolidsInRoom() {
    if (scene_.rectangles.empty()) return;
    const auto report = [&](PrimitiveKind kind, int i, const Scene& without,
                            const Eigen::Vector3d& centre) {
      const int back = BackFacingRectangle(without, centre);
      if (back >= 0) {
        Add(Name(kind, i) + ": centre " + Point(centre) +
            " is outside the room (behind " +
            Name(PrimitiveKind::kRectangle, back) + ", whose back it sees)");
      }
    };
    for (size_t i = 0; i < scene_.spheres.size(); ++i) {
      Scene without = scene_;
      without.spheres.erase(without.spheres.begin() + i);
      report(PrimitiveKind::kSphere, i, without,
             scene_.spheres[i].centre_in_world);
    }
    for (size_t i = 0; i < scene_.boxes.size(); ++i) {
      Scene without = scene_;
      without.boxes.erase(without.boxes.begin() + i);
      report(PrimitiveKind::kBox, i, without,
             scene_.boxes[i].world_from_box.translation);
    }
    for (size_t i = 0; i < scene_.cylinders.size(); ++i) {
      const Cylinder& c = scene_.cylinders[i];
      Scene without = scene_;
      without.cylinders.erase(without.cylinders.begin() + i);
      report(PrimitiveKind::kCylinder, i, without,
             c.base_in_world + 0.5 * c.height_m * c.axis);
    }
  }

  void CheckSensors(const std::vector<Eigen::Vector3d>& sensors) {
    for (size_t i = 0; i < sensors.size(); ++i) {
      const Eigen::Vector3d& p = sensors[i];
      const std::string me = SensorName(i) + " at " + Point(p);
      if (!p.allFinite()) {
        Add(me + ": not a finite position");
        continue;
      }
      bool inside = false;
      const auto inside_of = [&](double d, PrimitiveKind kind, int k) {
        if (d < 0) {
          Add(me + " is inside " + Name(kind, k) + " (" +
              (MillimetreText(-d, 1) + " mm") + " below its surface)");
          inside = true;
        }
      };
      for (size_t k = 0; k < scene_.boxes.size(); ++k) {
        inside_of(DistanceToBox(scene_.boxes[k], p), PrimitiveKind::kBox, k);
      }
      for (size_t k = 0; k < scene_.spheres.size(); ++k) {
        inside_of(DistanceToSphere(scene_.spheres[k], p),
                  PrimitiveKind::kSphere, k);
      }
      for (size_t k = 0; k < scene_.cylinders.size(); ++k) {
        inside_of(DistanceToCylinder(scene_.cylinders[k], p),
                  PrimitiveKind::kCylinder, k);
      }
      if (inside) continue;
      const int back = BackFacingRectangle(scene_, p);
      if (back >= 0) {
        Add(me + " is outside the room (behind " +
            Name(PrimitiveKind::kRectangle, back) + ", whose back it sees)");
      }
    }
  }

  const Scene& scene_;
  const SceneGeometryOptions& options_;
  const double tol_;
  std::vector<std::string> findings_;
};

// The printed area of a board at world_from_board (a rectangle in the
// board's z = 0 plane): the corner grid plus the white margin
// board_renderer prints around it.
Rectangle BoardOutline(const TargetSpec& target,
                       const Rigid3d& world_from_board) {
  const BoardPrintedArea area = PrintedAreaOf(target);
  const Eigen::Vector2d lo = area.min_in_board_m, hi = area.max_in_board_m;
  Rectangle outline;
  const Eigen::Matrix3d r = world_from_board.rotation.toRotationMatrix();
  const Eigen::Vector2d centre = 0.5 * (lo + hi);
  outline.centre_in_world =
      world_from_board * Eigen::Vector3d(centre.x(), centre.y(), 0.0);
  outline.u_axis = r.col(0);
  outline.v_axis = r.col(1);
  outline.half_u_m = 0.5 * (hi.x() - lo.x());
  outline.half_v_m = 0.5 * (hi.y() - lo.y());
  return outline;
}

// ---------------------------------------------------------------- writing

void EmitMaterialRef(YAML::Emitter& out, const Scene& scene, int material) {
  CHECK(material >= 0 && material < static_cast<int>(scene.materials.size()))
      << "material index " << material;
  out << YAML::Key << "material" << YAML::Value
      << scene.materials[material].name;
}

void EmitColour(YAML::Emitter& out, const Eigen::Vector3d& rgb) {
  EmitVector(out, rgb);
}

}  // namespace

SceneConfig LoadSceneConfig(const std::string& path) {
  return LoadAndCheck(path, nullptr);
}

SceneConfig LoadSceneConfig(const std::string& path, const RigConfig& rig) {
  return LoadAndCheck(path, &rig);
}

Scene LoadScene(const std::string& path) { return LoadSceneConfig(path).scene; }

std::vector<std::string> ValidateSceneGeometry(
    const Scene& scene,
    const std::vector<Eigen::Vector3d>& sensor_positions_in_world,
    const SceneGeometryOptions& options) {
  return GeometryChecker(scene, options).Run(sensor_positions_in_world);
}

void SaveScene(const SceneConfig& config, const std::string& path) {
  const Scene& scene = config.scene;
  for (size_t i = 0; i < scene.materials.size(); ++i) {
    CHECK(!scene.materials[i].name.empty()) << "material " << i << " unnamed";
    for (size_t j = 0; j < i; ++j) {
      CHECK(scene.materials[i].name != scene.materials[j].name)
          << "two materials named " << scene.materials[i].name;
    }
  }
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "version" << YAML::Value << kSceneFormatVersion;
  out << YAML::Key << "materials" << YAML::Value << YAML::BeginSeq;
  for (const Material& m : scene.materials) {
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << m.name;
    out << YAML::Key << "texture" << YAML::Value << TextureName(m.texture);
    out << YAML::Key << "rgb" << YAML::Value;
    EmitColour(out, m.rgb);
    out << YAML::Key << "rgb2" << YAML::Value;
    EmitColour(out, m.rgb2);
    out << YAML::Key << "texture_scale_m" << YAML::Value << m.texture_scale_m;
    out << YAML::Key << "range_bias_m" << YAML::Value << m.range_bias_m;
    out << YAML::Key << "lidar_dark" << YAML::Value << m.lidar_dark;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "rectangles" << YAML::Value << YAML::BeginSeq;
  for (const Rectangle& r : scene.rectangles) {
    out << YAML::BeginMap;
    out << YAML::Key << "centre_m" << YAML::Value;
    EmitVector(out, r.centre_in_world);
    out << YAML::Key << "u_axis" << YAML::Value;
    EmitVector(out, r.u_axis);
    out << YAML::Key << "v_axis" << YAML::Value;
    EmitVector(out, r.v_axis);
    out << YAML::Key << "half_u_m" << YAML::Value << r.half_u_m;
    out << YAML::Key << "half_v_m" << YAML::Value << r.half_v_m;
    EmitMaterialRef(out, scene, r.material);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "boxes" << YAML::Value << YAML::BeginSeq;
  for (const Box& b : scene.boxes) {
    out << YAML::BeginMap;
    out << YAML::Key << "centre_m" << YAML::Value;
    EmitVector(out, b.world_from_box.translation);
    out << YAML::Key << "rotation_vector_rad" << YAML::Value;
    EmitVector(out, QuaternionToRotationVector(b.world_from_box.rotation));
    out << YAML::Key << "half_extents_m" << YAML::Value;
    EmitVector(out, b.half_extents_m);
    EmitMaterialRef(out, scene, b.material);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "spheres" << YAML::Value << YAML::BeginSeq;
  for (const Sphere& s : scene.spheres) {
    out << YAML::BeginMap;
    out << YAML::Key << "centre_m" << YAML::Value;
    EmitVector(out, s.centre_in_world);
    out << YAML::Key << "radius_m" << YAML::Value << s.radius_m;
    EmitMaterialRef(out, scene, s.material);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "cylinders" << YAML::Value << YAML::BeginSeq;
  for (const Cylinder& c : scene.cylinders) {
    out << YAML::BeginMap;
    out << YAML::Key << "base_m" << YAML::Value;
    EmitVector(out, c.base_in_world);
    out << YAML::Key << "axis" << YAML::Value;
    EmitVector(out, c.axis);
    out << YAML::Key << "radius_m" << YAML::Value << c.radius_m;
    out << YAML::Key << "height_m" << YAML::Value << c.height_m;
    EmitMaterialRef(out, scene, c.material);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "rig" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "world_from_cloud" << YAML::Value;
  EmitPose(out, config.world_from_cloud);
  out << YAML::EndMap;
  if (config.boards) {
    const BoardPoses& boards = *config.boards;
    CHECK(!boards.target_path.empty()) << "boards without a target file";
    const std::filesystem::path dir =
        std::filesystem::absolute(std::filesystem::path(path)).parent_path();
    std::error_code ec;
    std::filesystem::path target = std::filesystem::proximate(
        std::filesystem::absolute(boards.target_path), dir, ec);
    if (ec) target = std::filesystem::absolute(boards.target_path);
    out << YAML::Key << "boards" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "target" << YAML::Value << target.string();
    if (boards.generator) {
      const BoardPoseGenerator& g = *boards.generator;
      out << YAML::Key << "generator" << YAML::Value << YAML::BeginMap;
      out << YAML::Key << "count" << YAML::Value << g.count;
      out << YAML::Key << "distance_m" << YAML::Value << YAML::Flow
          << YAML::BeginSeq << g.min_distance_m << g.max_distance_m
          << YAML::EndSeq;
      out << YAML::Key << "max_tilt_deg" << YAML::Value << g.max_tilt_deg;
      out << YAML::Key << "max_roll_deg" << YAML::Value << g.max_roll_deg;
      out << YAML::Key << "margin_px" << YAML::Value << g.margin_px;
      out << YAML::Key << "seed" << YAML::Value << g.seed;
      out << YAML::EndMap;
    } else {
      out << YAML::Key << "world_from_board" << YAML::Value << YAML::BeginSeq;
      for (const Rigid3d& pose : boards.world_from_board) EmitPose(out, pose);
      out << YAML::EndSeq;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  WriteFileAtomically(path, std::string(out.c_str()) + "\n");
}

bool BoardPoseGenerator::Check(std::string* why) const {
  std::ostringstream s;
  if (count < 1)
    s << "count must be >= 1";
  else if (!(min_distance_m > 0 && max_distance_m >= min_distance_m))
    s << "need 0 < min_distance_m <= max_distance_m";
  else if (!(max_tilt_deg >= 0 && max_tilt_deg <= kMaxTiltDeg))
    s << "max_tilt_deg must be in [0, " << kMaxTiltDeg << "]";
  else if (!(max_roll_deg >= 0 && max_roll_deg <= kMaxRollDeg))
    s << "max_roll_deg must be in [0, " << kMaxRollDeg << "]";
  else if (!(margin_px >= 0 && margin_px <= kMaxBoardMarginPx))
    s << "margin_px must be in [0, " << kMaxBoardMarginPx << "]";
  if (why) *why = s.str();
  return s.str().empty();
}

std::vector<std::string> ValidateBoardPoses(
    const Scene& scene, const TargetSpec& target,
    const std::vector<Rigid3d>& world_from_board,
    const SceneGeometryOptions& options) {
  std::vector<std::string> findings;
  const double tol = options.contact_tolerance_m;
  for (size_t i = 0; i < world_from_board.size(); ++i) {
    const Rectangle board = BoardOutline(target, world_from_board[i]);
    const Obb board_obb = ObbOf(board);
    const std::string me = "board pose " + StreamText(i) + " (centre " +
                           Point(board.centre_in_world) + ")";
    const auto report = [&](double depth, PrimitiveKind kind, int k) {
      if (depth > tol) {
        findings.push_back(me + " passes " +
                           (MillimetreText(depth, 1) + " mm") + " through " +
                           PrimitiveLabel(options, kind, k));
      }
    };
    for (size_t k = 0; k < scene.rectangles.size(); ++k) {
      report(PenetrationDepth(board_obb, ObbOf(scene.rectangles[k])),
             PrimitiveKind::kRectangle, k);
    }
    for (size_t k = 0; k < scene.boxes.size(); ++k) {
      report(PenetrationDepth(board_obb, ObbOf(scene.boxes[k])),
             PrimitiveKind::kBox, k);
    }
    for (size_t k = 0; k < scene.spheres.size(); ++k) {
      const Sphere& s = scene.spheres[k];
      report(s.radius_m - DistanceToRectangle(board, s.centre_in_world),
             PrimitiveKind::kSphere, k);
    }
    for (size_t k = 0; k < scene.cylinders.size(); ++k) {
      report(
          CylinderThroughRectangle(SampleCylinder(scene.cylinders[k]), board),
          PrimitiveKind::kCylinder, k);
    }
    if (!scene.rectangles.empty()) {
      const int back = BackFacingRectangle(scene, board.centre_in_world);
      if (back >= 0) {
        findings.push_back(
            me + " is outside the room (behind " +
            PrimitiveLabel(options, PrimitiveKind::kRectangle, back) +
            ", whose back it sees)");
      }
    }
  }
  return findings;
}

std::vector<Rigid3d> BoardPosesInWorld(const SceneConfig& config,
                                       const RigConfig& rig) {
  if (!config.boards) return {};
  const BoardPoses& boards = *config.boards;
  if (!boards.generator) return boards.world_from_board;
  const Rigid3d world_from_left =
      config.world_from_cloud * Inverse(rig.left_from_cloud);
  return MakeHeldBoardPoses(config.scene, boards.target, rig.stereo,
                            world_from_left, *boards.generator);
}

}  // namespace mmcal
