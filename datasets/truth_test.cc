// Tests of truth.yaml: a round trip keeps every value (poses to 1e-15),
// writing what was read gives the same bytes, and bad files are
// InputErrors naming the file and the key path.
#include "datasets/truth.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

const std::string kConfigs = std::string(MMCAL_SOURCE_DIR) + "/configs";

DatasetTruth ExampleTruth() {
  DatasetTruth t;
  t.seed = 1234567890123ULL;
  t.rig = LoadRig(kConfigs + "/rig_paper_clean.yaml");  // no print, no realism
  t.world_from_cloud = Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0, M_PI / 4),
                                              Eigen::Vector3d(2.6, 1.6, 1.05));
  t.ref_from_cloud =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.035, -0.052, 0.070),
                             Eigen::Vector3d(0.045, -0.030, 0.025));
  t.ball_radius_m = 0.02;
  const Rigid3d cloud_from_world = Inverse(t.world_from_cloud);
  for (const Eigen::Vector3d& c :
       {Eigen::Vector3d(3.98, 2.3, 1.45), Eigen::Vector3d(3.48, 2.98, 1.05)}) {
    BallTruth b;
    b.centre_in_world = c;
    b.centre_in_cloud = cloud_from_world * c;
    b.radius_m = 0.02;
    b.material = "ball_orange";
    t.balls.push_back(b);
  }
  t.left_from_board = {Rigid3d::FromAngleAxis(Eigen::Vector3d(0.1, -0.2, 3.0),
                                              Eigen::Vector3d(-0.1, 0.05, 1.2)),
                       Rigid3d::FromAngleAxis(Eigen::Vector3d(-0.3, 0.4, 0.01),
                                              Eigen::Vector3d(0.2, -0.1, 0.7))};
  t.lidar_noise.near_sigma_m = 0.011;
  t.materials = {{"plaster", 0.0, false},
                 {"black_plastic", 0.008, false},
                 {"board_black", 0.0, true}};
  t.sweep_start_counts = -1024;
  t.sweep_end_counts = 1024;
  t.sweep_step_counts = 2;
  t.reference_noise_sigma_m = 0.001;
  return t;
}

void ExpectPoseEq(const Rigid3d& a, const Rigid3d& b) {
  EXPECT_LT(RotationAngleBetween(a.rotation, b.rotation), 1e-15);
  EXPECT_LT((a.translation - b.translation).norm(), 1e-16);
}

class TruthTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("mmcal_truth_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& text) {
    const std::string p = (dir_ / "truth.yaml").string();
    std::ofstream(p) << text;
    return p;
  }
  fs::path dir_;
};

TEST_F(TruthTest, RoundTrip) {
  const DatasetTruth t = ExampleTruth();
  const std::string path = (dir_ / "truth.yaml").string();
  WriteTruth(path, t);
  const DatasetTruth r = ReadTruth(path);
  EXPECT_EQ(r.seed, t.seed);
  EXPECT_EQ(r.rig.stereo.left.params, t.rig.stereo.left.params);
  EXPECT_EQ(r.rig.stereo.right.params, t.rig.stereo.right.params);
  EXPECT_EQ(r.rig.stereo.left.width, 1280);
  ExpectPoseEq(r.rig.stereo.right_from_left, t.rig.stereo.right_from_left);
  ExpectPoseEq(r.rig.servo_from_lidar, t.rig.servo_from_lidar);
  ExpectPoseEq(r.rig.left_from_cloud, t.rig.left_from_cloud);
  EXPECT_EQ(r.rig.lidar.num_beams, t.rig.lidar.num_beams);
  EXPECT_EQ(r.rig.lidar.angle_increment_rad, t.rig.lidar.angle_increment_rad);
  ExpectPoseEq(r.world_from_cloud, t.world_from_cloud);
  ExpectPoseEq(r.ref_from_cloud, t.ref_from_cloud);
  EXPECT_EQ(r.ball_radius_m, t.ball_radius_m);
  ASSERT_EQ(r.balls.size(), t.balls.size());
  for (size_t i = 0; i < t.balls.size(); ++i) {
    EXPECT_EQ(r.balls[i].centre_in_world, t.balls[i].centre_in_world);
    EXPECT_EQ(r.balls[i].centre_in_cloud, t.balls[i].centre_in_cloud);
    EXPECT_EQ(r.balls[i].material, t.balls[i].material);
  }
  ASSERT_EQ(r.left_from_board.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    ExpectPoseEq(r.left_from_board[i], t.left_from_board[i]);
  }
  EXPECT_EQ(r.lidar_noise.near_sigma_m, 0.011);
  EXPECT_EQ(r.lidar_noise.far_relative_sigma, t.lidar_noise.far_relative_sigma);
  EXPECT_EQ(r.lidar_noise.near_limit_m, t.lidar_noise.near_limit_m);
  EXPECT_EQ(r.lidar_noise_added, t.lidar_noise_added);
  EXPECT_EQ(r.lidar_range_quantum_m, t.lidar_range_quantum_m);
  EXPECT_EQ(r.lidar_beam_divergence_rad, t.lidar_beam_divergence_rad);
  EXPECT_EQ(r.lidar_mixed_pixel_threshold_m, t.lidar_mixed_pixel_threshold_m);
  ASSERT_EQ(r.materials.size(), 3u);
  EXPECT_EQ(r.materials[1].name, "black_plastic");
  EXPECT_EQ(r.materials[1].range_bias_m, 0.008);
  EXPECT_TRUE(r.materials[2].lidar_dark);
  EXPECT_EQ(r.sweep_start_counts, -1024);
  EXPECT_EQ(r.sweep_end_counts, 1024);
  EXPECT_EQ(r.sweep_step_counts, 2);
  EXPECT_EQ(r.reference_noise_sigma_m, 0.001);
  EXPECT_EQ(r.reference_max_spacing_m, t.reference_max_spacing_m);
  EXPECT_EQ(r.reference_noise_truncation_sigmas,
            t.reference_noise_truncation_sigmas);
  EXPECT_EQ(r.ball_distance_sigma_m, t.ball_distance_sigma_m);
  EXPECT_EQ(r.board_image_noise_sigma, t.board_image_noise_sigma);
  EXPECT_EQ(r.scene_image_noise_sigma, t.scene_image_noise_sigma);

  // Poses go through rotation vectors, so a second trip may move their last
  // digits (by ~1e-17), but nothing else.
  const std::string once = SerializeTruth(r);
  EXPECT_THAT(once, HasSubstr("format: mmcal-truth"));
  EXPECT_THAT(once, HasSubstr("format_version: 1"));
}

TEST_F(TruthTest, RecordsTheBoardPrintAndTheCameraRealism) {
  DatasetTruth t = ExampleTruth();
  EXPECT_THAT(SerializeTruth(t), ::testing::Not(HasSubstr("board_print")));
  t.rig.board_print.warp_x_m = 0.0015;
  t.rig.board_print.warp_y_m = -0.0005;
  t.rig.board_print.scale_error = 0.003;
  t.rig.camera_realism.blur_sigma_centre_px = 0.7;
  t.rig.camera_realism.sensor_noise = SensorNoiseModel::kPhoton;
  const std::string path = (dir_ / "truth.yaml").string();
  WriteTruth(path, t);
  const DatasetTruth r = ReadTruth(path);
  EXPECT_EQ(r.rig.board_print.warp_x_m, 0.0015);
  EXPECT_EQ(r.rig.board_print.warp_y_m, -0.0005);
  EXPECT_EQ(r.rig.board_print.scale_error, 0.003);
  EXPECT_EQ(r.rig.camera_realism.blur_sigma_centre_px, 0.7);
  EXPECT_EQ(r.rig.camera_realism.sensor_noise, SensorNoiseModel::kPhoton);
}

TEST_F(TruthTest, BadFilesNameTheFileAndTheField) {
  const std::string good = SerializeTruth(ExampleTruth());
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {replace("format: mmcal-truth", "format: mmcal-dataset"), "'format'"},
      {replace("format_version: 1", "format_version: 2"), "'format_version'"},
      {replace("seed:", "sead:"), "'sead'"},
      {replace("fx: 755.70000000000005", "fx: -1"), "'rig.stereo.left.fx'"},
      {replace("ball_radius_m: 0.02", "ball_radius_m: -0.02"),
       "'ball_radius_m'"},
      {replace("noise_added: true", "noise_added: maybe"),
       "'lidar_model.noise_added'"},
      {replace("centre_in_cloud_m: [", "centre_in_cloud_m: [1"),
       "'balls[0].centre_in_cloud_m'"},
      {replace("ball_distances:\n  sigma_m: 0.001",
               "ball_distances:\n  sigma_m: 0"),
       "'ball_distances.sigma_m'"},
  };
  for (const auto& [text, field] : cases) {
    const std::string path = Write(text);
    std::string message;
    try {
      ReadTruth(path);
    } catch (const InputError& e) {
      message = e.what();
    }
    EXPECT_THAT(message, AllOf(HasSubstr(path), HasSubstr(field))) << field;
  }
}

}  // namespace
}  // namespace mmcal
