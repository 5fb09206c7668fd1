// extrinsic.yaml records what the estimate was computed from
// (docs/formats.md, "extrinsic.yaml", `measurements`): the pipeline is run
// on the simulated lab (configs/scenes/lab_static.yaml, the paper's rig, 1
// scan a stop, the cloud built under the true axis offset, the true stereo
// pair) and its files rendered by ExtrinsicFiles (pipeline/extrinsic_stage.h).
// Parsed back with yaml-cpp, the block must hold one entry per problem wall
// (lidar and camera) and per problem ball, with the pipeline result's numbers
// exactly (17 digits); the keys before it keep their order, and the file
// and Horn's file still read with ReadExtrinsicYaml; the axis offset's
// share of the covariance (an axis of one-scan sigmas given) is written as
// carried, with the result's 6 x 6 share. Label "system".
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/lidar/lidar_cloud.h"
#include "datasets/dataset_io.h"
#include "datasets/simulate.h"
#include "datasets/truth.h"
#include "pipeline/extrinsic_stage.h"
#include "solvers/extrinsic_report.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

constexpr uint64_t kSeed = 5;
// tilt_x, tilt_z (rad), offset_x, offset_z (m): 0.005 deg and 0.5 mm.
constexpr double kAxisSigmas[kNumAxisParams] = {
    0.005 * M_PI / 180, 0.005 * M_PI / 180, 0.0005, 0.0005};

struct LabRun {
  ExtrinsicPipelineResult pipeline;
  std::string extrinsic_yaml, horn_yaml;  // as ExtrinsicFiles renders them
};

LabRun MakeRun() {
  LabRun run;
  const fs::path dir =
      fs::temp_directory_path() /
      ("mmcal_extrinsic_file_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  SimulateOptions o;
  const std::string root = MMCAL_SOURCE_DIR;
  o.scene_path = root + "/configs/scenes/lab_static.yaml";
  o.rig_path = root + "/configs/rig_paper.yaml";
  o.out_dir = (dir / "dataset").string();
  o.seed = kSeed;
  o.max_board_views = 0;
  o.reference_cloud = false;
  SimulateDataset(o);
  const Dataset dataset = ReadDatasetLayout(o.out_dir);
  const DatasetTruth truth = ReadTruth(dataset.truth_file);
  CloudOptions cloud_options;
  cloud_options.servo_from_lidar = truth.rig.servo_from_lidar;
  const LidarCloud cloud =
      BuildLidarCloud(ReadSweep(dataset.sweep_file), cloud_options);
  const cv::Mat left = cv::imread(dataset.scene_left_image, cv::IMREAD_COLOR);
  const cv::Mat right = cv::imread(dataset.scene_right_image, cv::IMREAD_COLOR);
  const BallTape tape = ReadBallDistances(dataset.ball_distances_file);
  const StereoRig& rig = truth.rig.stereo;
  ExtrinsicStageOptions stage;
  stage.ball_radius_m = truth.ball_radius_m;
  const ExtrinsicPipelineOptions options = ResolvePipelineOptions(stage);
  const ImageBalls image = DetectImageBalls(left, right, rig, options);
  // The true axis with the sigmas of a one-scan calibration in a wider
  // room (kAxisSigmas), so that the axis's share is carried and written.
  Eigen::Matrix4d axis_covariance = Eigen::Matrix4d::Zero();
  for (int k = 0; k < kNumAxisParams; ++k) {
    axis_covariance(k, k) = kAxisSigmas[k] * kAxisSigmas[k];
  }
  AxisGauge gauge;
  const CloudAxis axis = CloudAxisOf(
      cloud, AxisParamsFromServoFromLidar(truth.rig.servo_from_lidar, &gauge),
      gauge, axis_covariance);
  run.pipeline =
      RunExtrinsicStage(cloud, image, left, right, rig, tape, options, &axis);
  if (run.pipeline.ok) {
    const auto files = ExtrinsicFiles(
        run.pipeline, left, right, rig, {o.out_dir, "stereo.yaml", "axis.yaml"},
        (dir / "extrinsic.yaml").string(), (dir / "overlays").string(),
        (dir / "horn.yaml").string());
    for (const auto& [path, bytes] : files) {
      if (path == (dir / "extrinsic.yaml").string()) run.extrinsic_yaml = bytes;
      if (path == (dir / "horn.yaml").string()) run.horn_yaml = bytes;
    }
  }
  fs::remove_all(dir);
  return run;
}

std::vector<double> Numbers(const YAML::Node& node) {
  std::vector<double> v;
  for (const YAML::Node& x : node) v.push_back(x.as<double>());
  return v;
}

void ExpectVector(const YAML::Node& node, const Eigen::VectorXd& expected,
                  const std::string& what) {
  ASSERT_TRUE(node.IsSequence()) << what;
  const std::vector<double> v = Numbers(node);
  ASSERT_EQ(v.size(), static_cast<size_t>(expected.size())) << what;
  for (size_t i = 0; i < v.size(); ++i) EXPECT_EQ(v[i], expected(i)) << what;
}

void ExpectMatrix3(const YAML::Node& node, const Eigen::Matrix3d& expected,
                   const std::string& what) {
  ASSERT_TRUE(node.IsSequence() && node.size() == 3) << what;
  for (int i = 0; i < 3; ++i) {
    ExpectVector(node[i], expected.row(i).transpose(),
                 what + " row " + std::to_string(i));
  }
}

// The plane fit's keys in `frame` (PlaneMeasurement's fields say "left").
void ExpectPlaneFit(const YAML::Node& node, const PlaneMeasurement& fit,
                    const std::string& frame, const std::string& what) {
  ExpectVector(node["centroid_in_" + frame + "_m"], fit.centroid_in_left,
               what + " centroid");
  ExpectVector(node["tangent_1_in_" + frame], fit.tangent_1, what + " t1");
  ExpectVector(node["tangent_2_in_" + frame], fit.tangent_2, what + " t2");
  ExpectMatrix3(node["tangent_covariance"], fit.covariance,
                what + " covariance");
  EXPECT_EQ(node["num_inliers"].as<int>(), fit.num_inliers) << what;
}

std::string WriteTemp(const std::string& name, const std::string& text) {
  const fs::path path = fs::temp_directory_path() /
                        (name + "_" + std::to_string(::getpid()) + ".yaml");
  std::ofstream(path) << text;
  return path.string();
}

// The existing keys in their order, then the block.
void CheckKeyOrder(const LabRun& run) {
  const YAML::Node root = YAML::Load(run.extrinsic_yaml);
  std::vector<std::string> keys;
  for (const auto& kv : root) keys.push_back(kv.first.as<std::string>());
  const std::vector<std::string> expected = {
      "format",          "format_version",   "left_from_cloud",
      "cloud_from_left", "balls_in_cloud_m", "uncertainty",
      "solve",           "stages",           "inputs",
      "measurements"};
  EXPECT_EQ(keys, expected);
}

// One entry per problem wall and ball, with the result's numbers.
void CheckMeasurements(const LabRun& run) {
  const ExtrinsicPipelineResult& r = run.pipeline;
  ASSERT_FALSE(r.problem.walls.empty());
  ASSERT_EQ(r.camera_planes.size(), r.problem.walls.size());
  const YAML::Node m = YAML::Load(run.extrinsic_yaml)["measurements"];
  ASSERT_TRUE(m.IsMap());
  EXPECT_TRUE(m["plane_tangent"].IsScalar());

  const YAML::Node lidar_walls = m["lidar_walls"];
  ASSERT_EQ(lidar_walls.size(), r.problem.walls.size());
  for (size_t w = 0; w < r.problem.walls.size(); ++w) {
    const std::string what = "lidar wall " + std::to_string(w);
    const YAML::Node n = lidar_walls[w];
    const PlaneMeasurement& refit = r.lidar_walls[w];
    EXPECT_EQ(n["wall"].as<int>(), static_cast<int>(w));
    ASSERT_EQ(n["ok"].as<bool>(), refit.ok) << what;
    ExpectVector(n["normal_in_cloud"], r.problem.walls[w].normal_in_cloud,
                 what + " normal");
    EXPECT_EQ(n["offset_m"].as<double>(), r.problem.walls[w].offset_m);
    if (!refit.ok) continue;
    ExpectPlaneFit(n, refit, "cloud", what);
    EXPECT_EQ(n["rms_m"].as<double>(), refit.rms_m) << what;
  }

  const YAML::Node camera_walls = m["camera_walls"];
  ASSERT_EQ(camera_walls.size(), r.camera_planes.size());
  int correspondences = 0;
  for (size_t w = 0; w < r.camera_planes.size(); ++w) {
    const std::string what = "camera wall " + std::to_string(w);
    const YAML::Node n = camera_walls[w];
    const PlaneMeasurement& plane = r.camera_planes[w];
    EXPECT_EQ(n["wall"].as<int>(), static_cast<int>(w));
    ASSERT_EQ(n["ok"].as<bool>(), plane.ok) << what;
    EXPECT_EQ(n["message"].as<std::string>(), plane.message) << what;
    if (!plane.ok) continue;
    ExpectVector(n["normal_in_left"], plane.normal_in_left, what + " normal");
    EXPECT_EQ(n["offset_m"].as<double>(), plane.offset_m) << what;
    ExpectPlaneFit(n, plane, "left", what);
    if (plane.method == PlaneMethod::kPhotometric) {
      EXPECT_EQ(n["method"].as<std::string>(), "photometric");
      EXPECT_EQ(n["photometric_rms_grey"].as<double>(), plane.photometric_rms);
      EXPECT_EQ(n["gain"].as<double>(), plane.gain);
      EXPECT_EQ(n["bias_grey"].as<double>(), plane.bias);
      EXPECT_EQ(n["gain_field"].as<std::vector<double>>(), plane.gain_field);
      ExpectVector(n["vignetting_ratio"], plane.vignetting_ratio,
                   what + " vignetting ratio");
    } else {
      EXPECT_EQ(n["method"].as<std::string>(), "stereo_points");
      EXPECT_EQ(n["rms_m"].as<double>(), plane.rms_m);
    }
    for (const ExtrinsicCameraPlane& cp : r.problem.camera_planes) {
      if (cp.wall != static_cast<int>(w)) continue;
      ++correspondences;
      ExpectMatrix3(n["correspondence_covariance"], cp.covariance,
                    what + " correspondence");
    }
  }
  EXPECT_EQ(correspondences, static_cast<int>(r.problem.camera_planes.size()));
  EXPECT_GT(correspondences, 0);

  // The axis's share, carried and written as the result holds it.
  ASSERT_TRUE(r.axis_propagated) << r.axis_message;
  const YAML::Node axis = m["axis_uncertainty"];
  ASSERT_TRUE(axis.IsMap());
  EXPECT_TRUE(axis["carried"].as<bool>());
  EXPECT_EQ(axis["message"].as<std::string>(), "ok");
  const std::vector<double> share = Numbers(axis["share_covariance"]);
  ASSERT_EQ(share.size(), 36u);
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      EXPECT_EQ(share[6 * i + j], r.axis_covariance(i, j)) << i << "," << j;
    }
  }
  // 0.5 mm of axis offset moves the extrinsic by a visible fraction of it.
  EXPECT_GT(r.axis_covariance.diagonal().tail<3>().maxCoeff(),
            std::pow(0.1 * kAxisSigmas[2], 2));

  const YAML::Node balls = m["balls"];
  ASSERT_GE(r.problem.balls.size(), 3u);
  ASSERT_EQ(balls.size(), r.problem.balls.size());
  for (size_t j = 0; j < r.problem.balls.size(); ++j) {
    const std::string what = "ball " + std::to_string(j);
    const ExtrinsicBall& ball = r.problem.balls[j];
    const YAML::Node n = balls[j];
    EXPECT_EQ(n["index"].as<int>(), static_cast<int>(j));
    EXPECT_EQ(n["name"].as<std::string>(), ball.name);
    EXPECT_EQ(n["ball_id"].as<int>(), r.sources[j].ball_id);
    ExpectVector(n["centre_in_cloud_m"], ball.centre_in_cloud,
                 what + " lidar centre");
    ExpectMatrix3(n["covariance_m2"], ball.centre_covariance_m2,
                  what + " covariance");
    EXPECT_EQ(n["num_lidar_points"].as<int>(),
              static_cast<int>(ball.points_in_cloud.size()));
    ASSERT_TRUE(ball.centre_left_px.has_value()) << what;
    ExpectVector(n["centre_left_px"], *ball.centre_left_px, what + " left");
    EXPECT_EQ(n["centre_left_sigma_px"].as<double>(),
              ball.centre_left_sigma_px);
    ASSERT_EQ(static_cast<bool>(n["centre_right_px"]),
              ball.centre_right_px.has_value())
        << what;
    if (ball.centre_right_px) {
      ExpectVector(n["centre_right_px"], *ball.centre_right_px,
                   what + " right");
      EXPECT_EQ(n["centre_right_sigma_px"].as<double>(),
                ball.centre_right_sigma_px);
    }
    EXPECT_EQ(n["horn_residual_m"].as<double>(), r.matching.pairs[j].residual);
    ExpectVector(n["estimated_centre_in_cloud_m"], r.result.balls_in_cloud[j],
                 what + " estimate");
  }
}

// Horn's file holds the balls alone.
void CheckHornFile(const LabRun& run) {
  const ExtrinsicPipelineResult& r = run.pipeline;
  const YAML::Node m = YAML::Load(run.horn_yaml)["measurements"];
  ASSERT_TRUE(m.IsMap());
  EXPECT_FALSE(m["lidar_walls"]);
  EXPECT_FALSE(m["camera_walls"]);
  ASSERT_EQ(m["balls"].size(), r.problem.balls.size());
  for (size_t j = 0; j < r.problem.balls.size(); ++j) {
    const YAML::Node n = m["balls"][j];
    ExpectVector(n["centre_in_cloud_m"], r.problem.balls[j].centre_in_cloud,
                 "ball " + std::to_string(j));
    EXPECT_EQ(n["horn_residual_m"].as<double>(), r.matching.pairs[j].residual);
    EXPECT_FALSE(n["estimated_centre_in_cloud_m"]);  // Horn estimates none
  }
  // The file of a result alone (the paper-mode comparison's) has no block.
  const std::string alone = ExtrinsicCalibrationYaml(
      HornOnlyResult(r.stages.horn), r.stages, ExtrinsicInputs());
  EXPECT_FALSE(YAML::Load(alone)["measurements"]);
}

// Both files still read with ReadExtrinsicYaml.
void CheckReadBack(const LabRun& run) {
  const std::string path = WriteTemp("mmcal_extrinsic", run.extrinsic_yaml);
  const ExtrinsicFile file = ReadExtrinsicYaml(path);
  fs::remove(path);
  const Rigid3d& estimate = run.pipeline.result.left_from_cloud;
  EXPECT_LT(file.left_from_cloud.rotation.angularDistance(estimate.rotation),
            1e-12);
  EXPECT_EQ(file.left_from_cloud.translation, estimate.translation);
  EXPECT_TRUE(file.covariance.ok);
  EXPECT_EQ(file.covariance.names,
            run.pipeline.result.summary.covariance.names);

  const std::string horn_path = WriteTemp("mmcal_horn", run.horn_yaml);
  const ExtrinsicFile horn = ReadExtrinsicYaml(horn_path);
  fs::remove(horn_path);
  EXPECT_LT(horn.left_from_cloud.rotation.angularDistance(
                run.pipeline.stages.horn.rotation),
            1e-12);
  EXPECT_FALSE(horn.covariance.ok);
}

// One test: ctest runs each TEST in its own process, and the simulation and
// the pipeline are the cost.
TEST(ExtrinsicFile, RecordsTheMeasurementsAndStillReadsBack) {
  const LabRun run = MakeRun();
  ASSERT_TRUE(run.pipeline.ok)
      << run.pipeline.stage << ": " << run.pipeline.message;
  {
    SCOPED_TRACE("key order");
    CheckKeyOrder(run);
  }
  {
    SCOPED_TRACE("measurements");
    CheckMeasurements(run);
  }
  {
    SCOPED_TRACE("Horn's file");
    CheckHornFile(run);
  }
  {
    SCOPED_TRACE("read back");
    CheckReadBack(run);
  }
}

}  // namespace
}  // namespace mmcal
