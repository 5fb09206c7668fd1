// Writing and reading truth.yaml (truth.h, docs/dataset-format.md "Truth
// file").
#include "datasets/truth.h"

#include <sstream>

#include <yaml-cpp/yaml.h>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/text.h"
#include "calib/io/yaml_util.h"

namespace mmcal {
namespace {

const char kPoseExpected[] =
    "a pose map (translation_m and one rotation field)";

Rigid3d ReadPoseField(const YamlMapReader& map, const std::string& key) {
  return ReadPose(map.Map(key, kPoseExpected));
}

double ReadNonNegative(const YamlMapReader& map, const std::string& key,
                       const std::string& expected) {
  const double v = map.Get<double>(key, expected);
  if (v < 0) map.Fail(key, expected, "'" + map.Node(key).Scalar() + "'");
  return v;
}

double ReadPositive(const YamlMapReader& map, const std::string& key,
                    const std::string& expected) {
  const double v = map.Get<double>(key, expected);
  if (!(v > 0)) map.Fail(key, expected, "'" + map.Node(key).Scalar() + "'");
  return v;
}

}  // namespace

std::string SerializeTruth(const DatasetTruth& t) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kTruthFormat;
  out << YAML::Key << "format_version" << YAML::Value << kTruthFormatVersion;
  out << YAML::Key << "seed" << YAML::Value << t.seed;
  out << YAML::Key << "rig" << YAML::Value;
  EmitRig(out, t.rig);
  out << YAML::Key << "world_from_cloud" << YAML::Value;
  EmitPose(out, t.world_from_cloud);
  out << YAML::Key << "ref_from_cloud" << YAML::Value;
  EmitPose(out, t.ref_from_cloud);

  out << YAML::Key << "ball_radius_m" << YAML::Value << t.ball_radius_m;
  out << YAML::Key << "balls" << YAML::Value << YAML::BeginSeq;
  for (const BallTruth& b : t.balls) {
    out << YAML::BeginMap;
    out << YAML::Key << "material" << YAML::Value << b.material;
    out << YAML::Key << "radius_m" << YAML::Value << b.radius_m;
    out << YAML::Key << "centre_in_world_m" << YAML::Value;
    EmitVector(out, b.centre_in_world);
    out << YAML::Key << "centre_in_cloud_m" << YAML::Value;
    EmitVector(out, b.centre_in_cloud);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;

  out << YAML::Key << "left_from_board" << YAML::Value << YAML::BeginSeq;
  for (const Rigid3d& pose : t.left_from_board) EmitPose(out, pose);
  out << YAML::EndSeq;

  out << YAML::Key << "lidar_model" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "noise" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "near_sigma_m" << YAML::Value
      << t.lidar_noise.near_sigma_m;
  out << YAML::Key << "far_relative_sigma" << YAML::Value
      << t.lidar_noise.far_relative_sigma;
  out << YAML::Key << "near_limit_m" << YAML::Value
      << t.lidar_noise.near_limit_m;
  out << YAML::EndMap;
  out << YAML::Key << "noise_added" << YAML::Value << t.lidar_noise_added;
  out << YAML::Key << "range_quantum_m" << YAML::Value
      << t.lidar_range_quantum_m;
  out << YAML::Key << "beam_divergence_rad" << YAML::Value
      << t.lidar_beam_divergence_rad;
  out << YAML::Key << "mixed_pixel_threshold_m" << YAML::Value
      << t.lidar_mixed_pixel_threshold_m;
  out << YAML::Key << "materials" << YAML::Value << YAML::BeginSeq;
  for (const LidarMaterialTruth& m : t.materials) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << m.name;
    out << YAML::Key << "range_bias_m" << YAML::Value << m.range_bias_m;
    out << YAML::Key << "lidar_dark" << YAML::Value << m.lidar_dark;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::EndMap;

  out << YAML::Key << "lidar_sweep" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "start_counts" << YAML::Value << t.sweep_start_counts;
  out << YAML::Key << "end_counts" << YAML::Value << t.sweep_end_counts;
  out << YAML::Key << "step_counts" << YAML::Value << t.sweep_step_counts;
  out << YAML::Key << "scans_per_stop" << YAML::Value << t.sweep_scans_per_stop;
  out << YAML::Key << "continuous" << YAML::Value << t.sweep_continuous;
  out << YAML::EndMap;

  out << YAML::Key << "reference_cloud" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "noise_sigma_m" << YAML::Value
      << t.reference_noise_sigma_m;
  out << YAML::Key << "noise_truncation_sigmas" << YAML::Value
      << t.reference_noise_truncation_sigmas;
  out << YAML::Key << "max_spacing_m" << YAML::Value
      << t.reference_max_spacing_m;
  out << YAML::EndMap;
  out << YAML::Key << "ball_distances" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "sigma_m" << YAML::Value << t.ball_distance_sigma_m;
  out << YAML::EndMap;
  out << YAML::Key << "images" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "board_noise_sigma" << YAML::Value
      << t.board_image_noise_sigma;
  out << YAML::Key << "scene_noise_sigma" << YAML::Value
      << t.scene_image_noise_sigma;
  out << YAML::EndMap;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void WriteTruth(const std::string& path, const DatasetTruth& truth) {
  WriteFileAtomically(path, SerializeTruth(truth));
}

DatasetTruth ReadTruth(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "truth file");
  const YamlMapReader doc(path, root, "",
                          "a map of true parameters (format: mmcal-truth)");
  doc.RejectUnknownKeys({"format", "format_version", "seed", "rig",
                         "world_from_cloud", "ref_from_cloud", "ball_radius_m",
                         "balls", "left_from_board", "lidar_model",
                         "lidar_sweep", "reference_cloud", "ball_distances",
                         "images"});
  const std::string format_expected = std::string("'") + kTruthFormat + "'";
  const std::string format = doc.Get<std::string>("format", format_expected);
  if (format != kTruthFormat) {
    doc.Fail("format", format_expected, "'" + format + "'");
  }
  const std::string version_expected =
      "format version " + StreamText(kTruthFormatVersion, 17);
  if (doc.Get<int>("format_version", version_expected) != kTruthFormatVersion) {
    doc.Fail("format_version", version_expected,
             doc.Node("format_version").Scalar());
  }
  DatasetTruth t;
  t.seed = doc.Get<uint64_t>("seed", "a non-negative integer seed");
  t.rig = ReadRig(doc.Map("rig", "the true rig, a map in the rig file's form"));
  t.world_from_cloud = ReadPoseField(doc, "world_from_cloud");
  t.ref_from_cloud = ReadPoseField(doc, "ref_from_cloud");
  t.ball_radius_m =
      ReadPositive(doc, "ball_radius_m", "a positive radius in metres");
  const Rigid3d cloud_from_world = Inverse(t.world_from_cloud);
  for (const YamlMapReader& b :
       doc.MapList("balls", /*required=*/true, "a list of balls",
                   "a ball map (material, radius_m, centre_in_world_m, "
                   "centre_in_cloud_m)")) {
    b.RejectUnknownKeys(
        {"material", "radius_m", "centre_in_world_m", "centre_in_cloud_m"});
    BallTruth ball;
    ball.material = b.Get<std::string>("material", "a material name");
    ball.radius_m = ReadPositive(b, "radius_m", "a positive radius in metres");
    ball.centre_in_world =
        b.GetVector3("centre_in_world_m", "[x, y, z] in metres");
    ball.centre_in_cloud =
        b.GetVector3("centre_in_cloud_m", "[x, y, z] in metres");
    const Eigen::Vector3d expected = cloud_from_world * ball.centre_in_world;
    if ((expected - ball.centre_in_cloud).norm() > 1e-9) {
      b.Fail("centre_in_cloud_m",
             "the centre in world mapped by Inverse(world_from_cloud), [" +
                 StreamText(expected.x(), 17) + ", " +
                 StreamText(expected.y(), 17) + ", " +
                 StreamText(expected.z(), 17) + "] (within 1e-9 m)",
             "a point " +
                 StreamText((expected - ball.centre_in_cloud).norm(), 17) +
                 " m away");
    }
    t.balls.push_back(ball);
  }
  const YAML::Node boards =
      doc.Sequence("left_from_board", "a list of board poses (may be empty)");
  for (size_t i = 0; i < boards.size(); ++i) {
    t.left_from_board.push_back(ReadPose(YamlMapReader(
        path, boards[i],
        doc.PathOf("left_from_board") + "[" + StreamText(i, 17) + "]",
        kPoseExpected)));
  }

  const YamlMapReader lidar =
      doc.Map("lidar_model", "a map of the lidar model");
  lidar.RejectUnknownKeys({"noise", "noise_added", "range_quantum_m",
                           "beam_divergence_rad", "mixed_pixel_threshold_m",
                           "materials"});
  const YamlMapReader noise = lidar.Map(
      "noise", "a map with near_sigma_m, far_relative_sigma, near_limit_m");
  noise.RejectUnknownKeys(
      {"near_sigma_m", "far_relative_sigma", "near_limit_m"});
  t.lidar_noise.near_sigma_m = ReadNonNegative(
      noise, "near_sigma_m", "a non-negative standard deviation in metres");
  t.lidar_noise.far_relative_sigma = ReadNonNegative(
      noise, "far_relative_sigma", "a non-negative share of the range");
  t.lidar_noise.near_limit_m =
      ReadNonNegative(noise, "near_limit_m", "a non-negative range in metres");
  t.lidar_noise_added = lidar.Get<bool>("noise_added", "true or false");
  t.lidar_range_quantum_m = ReadNonNegative(
      lidar, "range_quantum_m", "a non-negative step in metres (0: none)");
  t.lidar_beam_divergence_rad = ReadNonNegative(
      lidar, "beam_divergence_rad", "a non-negative angle in radians");
  t.lidar_mixed_pixel_threshold_m = ReadNonNegative(
      lidar, "mixed_pixel_threshold_m", "a non-negative length in metres");
  for (const YamlMapReader& m :
       lidar.MapList("materials", /*required=*/true, "a list of materials",
                     "a map {name, range_bias_m, lidar_dark}")) {
    m.RejectUnknownKeys({"name", "range_bias_m", "lidar_dark"});
    LidarMaterialTruth material;
    material.name = m.Get<std::string>("name", "a material name");
    material.range_bias_m =
        m.Get<double>("range_bias_m", "a range bias in metres");
    material.lidar_dark = m.Get<bool>("lidar_dark", "true or false");
    t.materials.push_back(material);
  }

  const YamlMapReader sweep = doc.Map("lidar_sweep", "the servo schedule");
  sweep.RejectUnknownKeys({"start_counts", "end_counts", "step_counts",
                           "scans_per_stop", "continuous"});
  t.sweep_start_counts = sweep.Get<int>("start_counts", "encoder counts");
  t.sweep_end_counts = sweep.Get<int>("end_counts", "encoder counts");
  t.sweep_step_counts = sweep.Get<int>("step_counts", "encoder counts");
  t.sweep_scans_per_stop = sweep.Get<int>("scans_per_stop", "a scan count");
  t.sweep_continuous = sweep.Get<bool>("continuous", "true or false");

  const YamlMapReader reference =
      doc.Map("reference_cloud",
              "a map with noise_sigma_m, noise_truncation_sigmas and "
              "max_spacing_m");
  reference.RejectUnknownKeys(
      {"noise_sigma_m", "noise_truncation_sigmas", "max_spacing_m"});
  t.reference_noise_sigma_m = ReadNonNegative(
      reference, "noise_sigma_m", "a non-negative standard deviation in m");
  t.reference_max_spacing_m =
      ReadPositive(reference, "max_spacing_m", "a positive spacing in metres");
  const YamlMapReader tape = doc.Map("ball_distances", "a map with sigma_m");
  tape.RejectUnknownKeys({"sigma_m"});
  t.ball_distance_sigma_m =
      ReadPositive(tape, "sigma_m", "a positive standard deviation in metres");
  const YamlMapReader images =
      doc.Map("images", "a map with board_noise_sigma and scene_noise_sigma");
  images.RejectUnknownKeys({"board_noise_sigma", "scene_noise_sigma"});
  t.board_image_noise_sigma = ReadNonNegative(
      images, "board_noise_sigma", "a non-negative sigma in grey levels");
  t.scene_image_noise_sigma = ReadNonNegative(
      images, "scene_noise_sigma", "a non-negative sigma in grey levels");
  return t;
}

}  // namespace mmcal
