// Reading and writing the rig file (rig_config.h, docs/dataset-format.md).
#include "datasets/rig_config.h"

#include <cmath>
#include <sstream>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_model.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/io/yaml_util.h"

namespace mmcal {
namespace {

constexpr int kRigFormatVersion = 1;
constexpr int kMaxImageSide = 100000;
constexpr int kMaxBeams = 100000;
constexpr double kMaxRangeM = 1000.0;
constexpr double kMaxScanTimeS = 60.0;
constexpr int kMaxCountsPerTurn = 1 << 24;
// A scanner more than this far from its servo axis, or a camera more than
// this far from the cloud origin, is a unit mistake rather than a rig.
constexpr double kMaxMountOffsetM = 1.0;
constexpr double kMaxExtrinsicOffsetM = 10.0;

template <typename T>
std::string Text(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

CameraIntrinsics ReadCamera(const YamlMapReader& map) {
  map.RejectUnknownKeys(
      {"image_width", "image_height", "fx", "fy", "cx", "cy", "distortion"});
  CameraIntrinsics camera;
  const std::string side_expected =
      "a positive integer number of pixels (at "
      "most " +
      Text(kMaxImageSide) + ")";
  const auto read_side = [&](const std::string& key) {
    const int v = map.Get<int>(key, side_expected);
    if (v < 1 || v > kMaxImageSide) map.Fail(key, side_expected, Text(v));
    return v;
  };
  camera.width = read_side("image_width");
  camera.height = read_side("image_height");
  const std::string focal_expected = "a positive focal length in pixels";
  for (const auto& [key, index] :
       {std::pair<const char*, int>{"fx", BrownConradyModel::kFx},
        {"fy", BrownConradyModel::kFy}}) {
    const double v = map.Get<double>(key, focal_expected);
    if (!(v > 0)) map.Fail(key, focal_expected, Text(v));
    camera.params[index] = v;
  }
  const auto read_centre = [&](const std::string& key, int size) {
    const std::string expected =
        "a principal point coordinate in pixels inside the image [0, " +
        Text(size) + "]";
    const double v = map.Get<double>(key, expected);
    if (v < 0 || v > size) map.Fail(key, expected, Text(v));
    return v;
  };
  camera.params[BrownConradyModel::kCx] = read_centre("cx", camera.width);
  camera.params[BrownConradyModel::kCy] = read_centre("cy", camera.height);
  const std::vector<double> d = map.GetDoubles(
      "distortion", 4, 5,
      "[k1, k2, p1, p2] or [k1, k2, p1, p2, k3] (OpenCV plumb_bob order)");
  camera.params[BrownConradyModel::kK1] = d[0];
  camera.params[BrownConradyModel::kK2] = d[1];
  camera.params[BrownConradyModel::kP1] = d[2];
  camera.params[BrownConradyModel::kP2] = d[3];
  camera.params[BrownConradyModel::kK3] = d.size() == 5 ? d[4] : 0.0;
  const LensMonotonicity lens = CheckMonotonicity(camera);
  if (!lens.monotonic_over_image) {
    map.Fail("distortion",
             "a lens whose distortion is invertible over the whole image "
             "(docs/conventions.md, \"Camera model\")",
             "a lens that folds back: " + lens.message);
  }
  return camera;
}

LidarSpec ReadLidar(const YamlMapReader& map) {
  map.RejectUnknownKeys({"angle_min_rad", "angle_increment_rad", "num_beams",
                         "range_min_m", "range_max_m", "scan_time_s"});
  LidarSpec lidar;
  const std::string angle_min_expected = "an angle in [-pi, pi] radians";
  lidar.angle_min_rad = map.Get<double>("angle_min_rad", angle_min_expected);
  if (std::abs(lidar.angle_min_rad) > M_PI) {
    map.Fail("angle_min_rad", angle_min_expected, Text(lidar.angle_min_rad));
  }
  const std::string increment_expected =
      "a positive angle between beams in radians";
  lidar.angle_increment_rad =
      map.Get<double>("angle_increment_rad", increment_expected);
  if (!(lidar.angle_increment_rad > 0)) {
    map.Fail("angle_increment_rad", increment_expected,
             Text(lidar.angle_increment_rad));
  }
  const std::string beams_expected =
      "an integer number of beams in [2, " + Text(kMaxBeams) + "]";
  lidar.num_beams = map.Get<int>("num_beams", beams_expected);
  if (lidar.num_beams < 2 || lidar.num_beams > kMaxBeams) {
    map.Fail("num_beams", beams_expected, Text(lidar.num_beams));
  }
  const double fan_rad = (lidar.num_beams - 1) * lidar.angle_increment_rad;
  if (fan_rad > 2 * M_PI + 1e-9) {
    map.Fail("num_beams",
             "(num_beams - 1) * angle_increment_rad <= 2 pi (one mirror turn)",
             Text(fan_rad) + " rad");
  }
  std::ostringstream range_min_expected;
  range_min_expected << "a range in metres above " << kMaxErrorCodeM
                     << " (shorter values are Hokuyo error codes)";
  lidar.range_min_m = map.Get<double>("range_min_m", range_min_expected.str());
  if (!(lidar.range_min_m > kMaxErrorCodeM)) {
    map.Fail("range_min_m", range_min_expected.str(), Text(lidar.range_min_m));
  }
  const std::string range_max_expected =
      "a range in metres above range_min_m (" + Text(lidar.range_min_m) +
      ") and at most " + Text(kMaxRangeM);
  lidar.range_max_m = map.Get<double>("range_max_m", range_max_expected);
  if (!(lidar.range_max_m > lidar.range_min_m) ||
      lidar.range_max_m > kMaxRangeM) {
    map.Fail("range_max_m", range_max_expected, Text(lidar.range_max_m));
  }
  const std::string scan_time_expected =
      "a positive scan period in seconds (at most " + Text(kMaxScanTimeS) + ")";
  lidar.scan_time_s = map.Get<double>("scan_time_s", scan_time_expected);
  if (!(lidar.scan_time_s > 0) || lidar.scan_time_s > kMaxScanTimeS) {
    map.Fail("scan_time_s", scan_time_expected, Text(lidar.scan_time_s));
  }
  return lidar;
}

Rigid3d ReadBoundedPose(const YamlMapReader& parent, const std::string& key,
                        const std::string& what, double max_offset_m) {
  const YamlMapReader map = parent.Map(key, what);
  const Rigid3d pose = ReadPose(map);
  if (pose.translation.norm() > max_offset_m) {
    map.Fail("translation_m",
             "an offset of at most " + Text(max_offset_m) +
                 " m (metres, not "
                 "millimetres)",
             "|t| = " + Text(pose.translation.norm()) + " m");
  }
  return pose;
}

void EmitCamera(YAML::Emitter& out, const CameraIntrinsics& camera) {
  out << YAML::BeginMap;
  out << YAML::Key << "image_width" << YAML::Value << camera.width;
  out << YAML::Key << "image_height" << YAML::Value << camera.height;
  out << YAML::Key << "fx" << YAML::Value << camera.fx();
  out << YAML::Key << "fy" << YAML::Value << camera.fy();
  out << YAML::Key << "cx" << YAML::Value << camera.cx();
  out << YAML::Key << "cy" << YAML::Value << camera.cy();
  out << YAML::Key << "distortion" << YAML::Value << YAML::Flow
      << YAML::BeginSeq;
  for (int i = BrownConradyModel::kK1; i <= BrownConradyModel::kK3; ++i) {
    out << camera.params[i];
  }
  out << YAML::EndSeq << YAML::EndMap;
}

}  // namespace

RigConfig LoadRig(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "rig file");
  return ReadRig(YamlMapReader(path, root, "",
                               "a map of rig fields (stereo, lidar, servo, "
                               "left_from_cloud)"));
}

RigConfig ReadRig(const YamlMapReader& doc) {
  doc.RejectUnknownKeys(
      {"version", "stereo", "lidar", "servo", "left_from_cloud"});
  const std::string version_expected =
      "format version " + Text(kRigFormatVersion);
  if (doc.Has("version") &&
      doc.Get<int>("version", version_expected) != kRigFormatVersion) {
    doc.Fail("version", version_expected, doc.Node("version").Scalar());
  }

  RigConfig rig;
  const YamlMapReader stereo =
      doc.Map("stereo", "a map with left, right and right_from_left");
  stereo.RejectUnknownKeys({"left", "right", "right_from_left"});
  const std::string camera_expected =
      "a camera map (image_width, image_height, fx, fy, cx, cy, distortion)";
  rig.stereo.left = ReadCamera(stereo.Map("left", camera_expected));
  rig.stereo.right = ReadCamera(stereo.Map("right", camera_expected));
  rig.stereo.right_from_left =
      ReadBoundedPose(stereo, "right_from_left",
                      "a pose map (translation_m and one rotation field)",
                      kMaxExtrinsicOffsetM);

  rig.lidar = ReadLidar(
      doc.Map("lidar",
              "a map of scanner fields (angle_min_rad, angle_increment_rad, "
              "num_beams, range_min_m, range_max_m, scan_time_s)"));

  const YamlMapReader servo =
      doc.Map("servo", "a map with counts_per_turn and servo_from_lidar");
  servo.RejectUnknownKeys({"counts_per_turn", "servo_from_lidar"});
  const std::string counts_expected =
      "an integer number of encoder counts a turn in [2, " +
      Text(kMaxCountsPerTurn) + "]";
  rig.servo.counts_per_turn =
      servo.Get<int>("counts_per_turn", counts_expected);
  if (rig.servo.counts_per_turn < 2 ||
      rig.servo.counts_per_turn > kMaxCountsPerTurn) {
    servo.Fail("counts_per_turn", counts_expected,
               Text(rig.servo.counts_per_turn));
  }
  rig.servo_from_lidar = ReadBoundedPose(
      servo, "servo_from_lidar",
      "a pose map (translation_m and one rotation field)", kMaxMountOffsetM);
  rig.left_from_cloud =
      ReadBoundedPose(doc, "left_from_cloud",
                      "a pose map (translation_m and one rotation field)",
                      kMaxExtrinsicOffsetM);
  return rig;
}

void EmitRig(YAML::Emitter& out, const RigConfig& rig) {
  out << YAML::BeginMap;
  out << YAML::Key << "version" << YAML::Value << kRigFormatVersion;
  out << YAML::Key << "stereo" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "left" << YAML::Value;
  EmitCamera(out, rig.stereo.left);
  out << YAML::Key << "right" << YAML::Value;
  EmitCamera(out, rig.stereo.right);
  out << YAML::Key << "right_from_left" << YAML::Value;
  EmitPose(out, rig.stereo.right_from_left);
  out << YAML::EndMap;
  out << YAML::Key << "lidar" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "angle_min_rad" << YAML::Value << rig.lidar.angle_min_rad;
  out << YAML::Key << "angle_increment_rad" << YAML::Value
      << rig.lidar.angle_increment_rad;
  out << YAML::Key << "num_beams" << YAML::Value << rig.lidar.num_beams;
  out << YAML::Key << "range_min_m" << YAML::Value << rig.lidar.range_min_m;
  out << YAML::Key << "range_max_m" << YAML::Value << rig.lidar.range_max_m;
  out << YAML::Key << "scan_time_s" << YAML::Value << rig.lidar.scan_time_s;
  out << YAML::EndMap;
  out << YAML::Key << "servo" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "counts_per_turn" << YAML::Value
      << rig.servo.counts_per_turn;
  out << YAML::Key << "servo_from_lidar" << YAML::Value;
  EmitPose(out, rig.servo_from_lidar);
  out << YAML::EndMap;
  out << YAML::Key << "left_from_cloud" << YAML::Value;
  EmitPose(out, rig.left_from_cloud);
  out << YAML::EndMap;
}

void SaveRig(const RigConfig& rig, const std::string& path) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  EmitRig(out, rig);
  WriteFileAtomically(path, std::string(out.c_str()) + "\n");
}

std::vector<SensorCentre> SensorCentresInWorld(
    const RigConfig& rig, const Rigid3d& world_from_cloud) {
  std::vector<SensorCentre> out;
  out.push_back({"left camera",
                 world_from_cloud * Inverse(rig.left_from_cloud).translation});
  out.push_back({"right camera",
                 world_from_cloud * Inverse(rig.RightFromCloud()).translation});
  out.push_back({"servo axis (cloud origin)", world_from_cloud.translation});
  for (int k = 0; k < 8; ++k) {
    const double beta_rad = k * M_PI / 4;
    // Rservo(beta) = AngleAxis(-beta, y), as ServoRotation in lidar_model.h
    // (inlined so this file needs only the header).
    const Eigen::Vector3d p_in_cloud =
        Eigen::AngleAxisd(-beta_rad, Eigen::Vector3d::UnitY()) *
        rig.servo_from_lidar.translation;
    out.push_back({"lidar at servo " + std::to_string(45 * k) + " deg",
                   world_from_cloud * p_in_cloud});
  }
  return out;
}

}  // namespace mmcal
