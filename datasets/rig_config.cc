// Reading and writing the rig file (rig_config.h, docs/dataset-format.md).
#include "datasets/rig_config.h"

#include <cmath>
#include <sstream>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_model.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/text.h"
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

CameraIntrinsics ReadCamera(const YamlMapReader& map) {
  map.RejectUnknownKeys(
      {"image_width", "image_height", "fx", "fy", "cx", "cy", "distortion"});
  CameraIntrinsics camera;
  const std::string side_expected =
      "a positive integer number of pixels (at "
      "most " +
      StreamText(kMaxImageSide) + ")";
  const auto read_side = [&](const std::string& key) {
    const int v = map.Get<int>(key, side_expected);
    if (v < 1 || v > kMaxImageSide) map.Fail(key, side_expected, StreamText(v));
    return v;
  };
  camera.width = read_side("image_width");
  camera.height = read_side("image_height");
  const std::string focal_expected = "a positive focal length in pixels";
  for (const auto& [key, index] :
       {std::pair<const char*, int>{"fx", BrownConradyModel::kFx},
        {"fy", BrownConradyModel::kFy}}) {
    const double v = map.Get<double>(key, focal_expected);
    if (!(v > 0)) map.Fail(key, focal_expected, StreamText(v));
    camera.params[index] = v;
  }
  const auto read_centre = [&](const std::string& key, int size) {
    const std::string expected =
        "a principal point coordinate in pixels inside the image [0, " +
        StreamText(size) + "]";
    const double v = map.Get<double>(key, expected);
    if (v < 0 || v > size) map.Fail(key, expected, StreamText(v));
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
    map.Fail("angle_min_rad", angle_min_expected,
             StreamText(lidar.angle_min_rad));
  }
  const std::string increment_expected =
      "a positive angle between beams in radians";
  lidar.angle_increment_rad =
      map.Get<double>("angle_increment_rad", increment_expected);
  if (!(lidar.angle_increment_rad > 0)) {
    map.Fail("angle_increment_rad", increment_expected,
             StreamText(lidar.angle_increment_rad));
  }
  const std::string beams_expected =
      "an integer number of beams in [2, " + StreamText(kMaxBeams) + "]";
  lidar.num_beams = map.Get<int>("num_beams", beams_expected);
  if (lidar.num_beams < 2 || lidar.num_beams > kMaxBeams) {
    map.Fail("num_beams", beams_expected, StreamText(lidar.num_beams));
  }
  const double fan_rad = (lidar.num_beams - 1) * lidar.angle_increment_rad;
  if (fan_rad > 2 * M_PI + 1e-9) {
    map.Fail("num_beams",
             "(num_beams - 1) * angle_increment_rad <= 2 pi (one mirror turn)",
             StreamText(fan_rad) + " rad");
  }
  std::ostringstream range_min_expected;
  range_min_expected << "a range in metres above " << kMaxErrorCodeM
                     << " (shorter values are Hokuyo error codes)";
  lidar.range_min_m = map.Get<double>("range_min_m", range_min_expected.str());
  if (!(lidar.range_min_m > kMaxErrorCodeM)) {
    map.Fail("range_min_m", range_min_expected.str(),
             StreamText(lidar.range_min_m));
  }
  const std::string range_max_expected =
      "a range in metres above range_min_m (" + StreamText(lidar.range_min_m) +
      ") and at most " + StreamText(kMaxRangeM);
  lidar.range_max_m = map.Get<double>("range_max_m", range_max_expected);
  if (!(lidar.range_max_m > lidar.range_min_m) ||
      lidar.range_max_m > kMaxRangeM) {
    map.Fail("range_max_m", range_max_expected, StreamText(lidar.range_max_m));
  }
  const std::string scan_time_expected =
      "a positive scan period in seconds (at most " +
      StreamText(kMaxScanTimeS) + ")";
  lidar.scan_time_s = map.Get<double>("scan_time_s", scan_time_expected);
  if (!(lidar.scan_time_s > 0) || lidar.scan_time_s > kMaxScanTimeS) {
    map.Fail("scan_time_s", scan_time_expected, StreamText(lidar.scan_time_s));
  }
  return lidar;
}

Rigid3d ReadBoundedPose(const YamlMapReader& parent, const std::string& key,
                        const std::string& what, double max_offset_m) {
  const YamlMapReader map = parent.Map(key, what);
  const Rigid3d pose = ReadPose(map);
  if (pose.translation.norm() > max_offset_m) {
    map.Fail("translation_m",
             "an offset of at most " + StreamText(max_offset_m) +
                 " m (metres, not "
                 "millimetres)",
             "|t| = " + StreamText(pose.translation.norm()) + " m");
  }
  return pose;
}

// A number in [lo, hi], or `fallback` when the key is absent.
double ReadInRange(const YamlMapReader& map, const std::string& key,
                   double fallback, double lo, double hi,
                   const std::string& what) {
  const std::string expected =
      what + " in [" + StreamText(lo) + ", " + StreamText(hi) + "]";
  const double v = map.GetOr<double>(key, fallback, expected);
  if (!(v >= lo && v <= hi)) map.Fail(key, expected, StreamText(v));
  return v;
}

// The optional blocks of `camera_realism` (camera_realism.h); the ranges
// are CameraRealism::Check()'s.
CameraRealism ReadCameraRealism(const YamlMapReader& map) {
  map.RejectUnknownKeys(
      {"lens_blur", "defocus", "sensor", "vignetting", "tone", "jpeg"});
  CameraRealism r;
  if (map.Has("lens_blur")) {
    const YamlMapReader m =
        map.Map("lens_blur", "a map with sigma_centre_px and sigma_corner_px");
    m.RejectUnknownKeys({"sigma_centre_px", "sigma_corner_px"});
    r.blur_sigma_centre_px =
        ReadInRange(m, "sigma_centre_px", r.blur_sigma_centre_px, 0, 8,
                    "a Gaussian sigma in pixels");
    r.blur_sigma_corner_px =
        ReadInRange(m, "sigma_corner_px", r.blur_sigma_centre_px, 0, 8,
                    "a Gaussian sigma in pixels");
  }
  if (map.Has("defocus")) {
    const YamlMapReader m = map.Map(
        "defocus",
        "a map with enabled, focus_distance_m, f_number, pixel_pitch_um");
    m.RejectUnknownKeys(
        {"enabled", "focus_distance_m", "f_number", "pixel_pitch_um"});
    r.defocus = m.GetOr<bool>("enabled", true, "true or false");
    r.focus_distance_m = ReadInRange(m, "focus_distance_m", r.focus_distance_m,
                                     0.05, 1000, "a distance in metres");
    r.f_number = ReadInRange(m, "f_number", r.f_number, 0.5, 32, "an f-number");
    r.pixel_pitch_um = ReadInRange(m, "pixel_pitch_um", r.pixel_pitch_um, 0.5,
                                   50, "a pixel pitch in micrometres");
  }
  if (map.Has("sensor")) {
    const YamlMapReader m = map.Map(
        "sensor", "a map with model, full_well_e, gain_dn_per_e, read_noise_e");
    m.RejectUnknownKeys(
        {"model", "full_well_e", "gain_dn_per_e", "read_noise_e"});
    const std::string model_expected = "'gaussian' or 'photon'";
    const std::string model =
        m.GetOr<std::string>("model", "photon", model_expected);
    if (model != "gaussian" && model != "photon") {
      m.Fail("model", model_expected, "'" + model + "'");
    }
    r.sensor_noise = model == "photon" ? SensorNoiseModel::kPhoton
                                       : SensorNoiseModel::kGaussian;
    r.full_well_e = ReadInRange(m, "full_well_e", r.full_well_e, 100, 1e7,
                                "a full-well capacity in electrons");
    r.gain_dn_per_e = ReadInRange(m, "gain_dn_per_e", r.gain_dn_per_e, 1e-5, 10,
                                  "a gain in grey levels per electron");
    r.read_noise_e = ReadInRange(m, "read_noise_e", r.read_noise_e, 0, 1000,
                                 "a read noise in electrons");
  }
  if (map.Has("vignetting")) {
    const YamlMapReader m =
        map.Map("vignetting", "a map with model and coefficients");
    m.RejectUnknownKeys({"model", "coefficients"});
    const std::string model_expected = "'none', 'cos4' or 'polynomial'";
    const std::string model = m.Get<std::string>("model", model_expected);
    if (model == "none") {
      r.vignetting = VignettingModel::kNone;
    } else if (model == "cos4") {
      r.vignetting = VignettingModel::kCos4;
    } else if (model == "polynomial") {
      r.vignetting = VignettingModel::kPolynomial;
    } else {
      m.Fail("model", model_expected, "'" + model + "'");
    }
    if (m.Has("coefficients") || r.vignetting == VignettingModel::kPolynomial) {
      const std::string expected =
          "[a1] to [a1, a2, a3] of 1 + a1 r^2 + a2 r^4 + a3 r^6, r the "
          "distance from the principal point over its largest value";
      const std::vector<double> a =
          m.GetDoubles("coefficients", 1, 3, expected);
      for (size_t i = 0; i < a.size(); ++i) r.vignetting_coefficients[i] = a[i];
      std::string why;
      if (!r.Check(&why)) m.Fail("coefficients", expected, why);
    }
  }
  if (map.Has("tone")) {
    const YamlMapReader m = map.Map("tone", "a map with gamma");
    m.RejectUnknownKeys({"gamma"});
    r.gamma = ReadInRange(m, "gamma", r.gamma, 0.2, 5,
                          "a tone-curve exponent (1: linear)");
  }
  if (map.Has("jpeg")) {
    const YamlMapReader m = map.Map("jpeg", "a map with quality");
    m.RejectUnknownKeys({"quality"});
    const std::string expected =
        "an integer JPEG quality in [0, 100] (0: no JPEG)";
    r.jpeg_quality = m.Get<int>("quality", expected);
    if (r.jpeg_quality < 0 || r.jpeg_quality > 100) {
      m.Fail("quality", expected, StreamText(r.jpeg_quality));
    }
  }
  std::string why;
  CHECK(r.Check(&why)) << why;  // the reads above check every range
  return r;
}

BoardPrint ReadBoardPrint(const YamlMapReader& m) {
  m.RejectUnknownKeys({"warp_x_m", "warp_y_m", "scale_error",
                       "position_jitter_m", "jitter_seed", "twist_m",
                       "flex_sigma_m"});
  BoardPrint p;
  p.warp_x_m =
      ReadInRange(m, "warp_x_m", 0.0, -0.05, 0.05, "a deflection in metres");
  p.warp_y_m =
      ReadInRange(m, "warp_y_m", 0.0, -0.05, 0.05, "a deflection in metres");
  p.scale_error = ReadInRange(m, "scale_error", 0.0, -0.05, 0.05,
                              "a relative print scale error");
  p.twist_m =
      ReadInRange(m, "twist_m", 0.0, -0.05, 0.05, "a deflection in metres");
  p.flex_sigma_m = ReadInRange(m, "flex_sigma_m", 0.0, 0.0, 0.01,
                               "a per-view deflection sigma in metres");
  p.position_jitter_m = ReadInRange(m, "position_jitter_m", 0.0, 0.0, 0.002,
                                    "a print position sigma in metres");
  const std::string seed_expected = "an integer seed in [0, 4294967295]";
  const int64_t seed = m.GetOr<int64_t>("jitter_seed", 1, seed_expected);
  if (seed < 0 || seed > 4294967295LL) {
    m.Fail("jitter_seed", seed_expected, StreamText(seed));
  }
  p.jitter_seed = static_cast<uint32_t>(seed);
  return p;
}

const char* SensorName(SensorNoiseModel m) {
  return m == SensorNoiseModel::kPhoton ? "photon" : "gaussian";
}

const char* VignettingName(VignettingModel m) {
  switch (m) {
    case VignettingModel::kCos4:
      return "cos4";
    case VignettingModel::kPolynomial:
      return "polynomial";
    case VignettingModel::kNone:
      break;
  }
  return "none";
}

void EmitCameraRealism(YAML::Emitter& out, const CameraRealism& r) {
  out << YAML::BeginMap;
  out << YAML::Key << "lens_blur" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "sigma_centre_px" << YAML::Value
      << r.blur_sigma_centre_px;
  out << YAML::Key << "sigma_corner_px" << YAML::Value
      << r.blur_sigma_corner_px;
  out << YAML::EndMap;
  out << YAML::Key << "defocus" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "enabled" << YAML::Value << r.defocus;
  out << YAML::Key << "focus_distance_m" << YAML::Value << r.focus_distance_m;
  out << YAML::Key << "f_number" << YAML::Value << r.f_number;
  out << YAML::Key << "pixel_pitch_um" << YAML::Value << r.pixel_pitch_um;
  out << YAML::EndMap;
  out << YAML::Key << "sensor" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "model" << YAML::Value << SensorName(r.sensor_noise);
  out << YAML::Key << "full_well_e" << YAML::Value << r.full_well_e;
  out << YAML::Key << "gain_dn_per_e" << YAML::Value << r.gain_dn_per_e;
  out << YAML::Key << "read_noise_e" << YAML::Value << r.read_noise_e;
  out << YAML::EndMap;
  out << YAML::Key << "vignetting" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "model" << YAML::Value << VignettingName(r.vignetting);
  out << YAML::Key << "coefficients" << YAML::Value << YAML::Flow
      << YAML::BeginSeq;
  for (double a : r.vignetting_coefficients) out << a;
  out << YAML::EndSeq << YAML::EndMap;
  out << YAML::Key << "tone" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "gamma" << YAML::Value << r.gamma << YAML::EndMap;
  out << YAML::Key << "jpeg" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "quality" << YAML::Value << r.jpeg_quality
      << YAML::EndMap;
  out << YAML::EndMap;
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
  doc.RejectUnknownKeys({"version", "stereo", "lidar", "servo",
                         "left_from_cloud", "camera_realism", "board_print"});
  const std::string version_expected =
      "format version " + StreamText(kRigFormatVersion);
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
      StreamText(kMaxCountsPerTurn) + "]";
  rig.servo.counts_per_turn =
      servo.Get<int>("counts_per_turn", counts_expected);
  if (rig.servo.counts_per_turn < 2 ||
      rig.servo.counts_per_turn > kMaxCountsPerTurn) {
    servo.Fail("counts_per_turn", counts_expected,
               StreamText(rig.servo.counts_per_turn));
  }
  rig.servo_from_lidar = ReadBoundedPose(
      servo, "servo_from_lidar",
      "a pose map (translation_m and one rotation field)", kMaxMountOffsetM);
  rig.left_from_cloud =
      ReadBoundedPose(doc, "left_from_cloud",
                      "a pose map (translation_m and one rotation field)",
                      kMaxExtrinsicOffsetM);
  if (doc.Has("camera_realism")) {
    rig.camera_realism = ReadCameraRealism(doc.Map(
        "camera_realism",
        "a map of camera effects (lens_blur, defocus, sensor, vignetting, "
        "tone, jpeg)"));
  }
  if (doc.Has("board_print")) {
    rig.board_print = ReadBoardPrint(doc.Map(
        "board_print", "a map with warp_x_m, warp_y_m and scale_error"));
  }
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
  // Only when set, so that a rig without them writes what it wrote before.
  if (!rig.camera_realism.IsDefault()) {
    out << YAML::Key << "camera_realism" << YAML::Value;
    EmitCameraRealism(out, rig.camera_realism);
  }
  if (!rig.board_print.IsDefault()) {
    out << YAML::Key << "board_print" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "warp_x_m" << YAML::Value << rig.board_print.warp_x_m;
    out << YAML::Key << "warp_y_m" << YAML::Value << rig.board_print.warp_y_m;
    out << YAML::Key << "scale_error" << YAML::Value
        << rig.board_print.scale_error;
    out << YAML::Key << "position_jitter_m" << YAML::Value
        << rig.board_print.position_jitter_m;
    out << YAML::Key << "jitter_seed" << YAML::Value
        << rig.board_print.jitter_seed;
    out << YAML::Key << "twist_m" << YAML::Value << rig.board_print.twist_m;
    out << YAML::Key << "flex_sigma_m" << YAML::Value
        << rig.board_print.flex_sigma_m;
    out << YAML::EndMap;
  }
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
