#include "solvers/stereo_report.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/input_error.h"
#include "datasets/synthetic_boards.h"

namespace mmcal {
namespace {

constexpr double kRoundTripTolerance = 1e-15;  // relative; 17 digits written

class StereoReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("mmcal_stereo_report_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    SyntheticBoardOptions sim;
    sim.num_views = 6;
    sim.seed = 3;
    const auto board = ChessboardCorners(6, 8, 0.05);
    const SyntheticBoardData data =
        MakeSyntheticBoardViews(PaperStereoRig(), board, sim);
    result_ = CalibrateStereo(board, data.views, 1280, 720, 1280, 720, {}, {});
    ASSERT_TRUE(result_.summary.usable) << result_.summary.message;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  std::filesystem::path dir_;
  StereoCalibrationResult result_;
};

TEST_F(StereoReportTest, YamlRoundTripsTheRig) {
  const std::string path =
      Write("stereo.yaml", StereoCalibrationYaml(result_, {}));
  const StereoRig back = ReadStereoCalibrationYaml(path);
  for (int i = 0; i < 9; ++i) {
    EXPECT_NEAR(
        back.left.params[i], result_.rig.left.params[i],
        kRoundTripTolerance * (1 + std::abs(result_.rig.left.params[i])));
    EXPECT_NEAR(
        back.right.params[i], result_.rig.right.params[i],
        kRoundTripTolerance * (1 + std::abs(result_.rig.right.params[i])));
  }
  EXPECT_EQ(back.left.width, 1280);
  EXPECT_EQ(back.right.height, 720);
  EXPECT_LT(LeftTangentError(back.right_from_left, result_.rig.right_from_left)
                .norm(),
            1e-14);
  // The covariance is there, with one name and sigma per free parameter.
  const YAML::Node root = YAML::LoadFile(path);
  const size_t n = root["uncertainty"]["names"].size();
  // 8 + 8 intrinsics, 6 for right_from_left, 2 for the board warp (the
  // default estimates it).
  EXPECT_EQ(n, 24u);
  EXPECT_EQ(root["uncertainty"]["names"][22].as<std::string>(), "board_warp_x");
  EXPECT_EQ(root["uncertainty"]["names"][23].as<std::string>(), "board_warp_y");
  EXPECT_EQ(root["uncertainty"]["sigma"].size(), n);
  EXPECT_EQ(root["uncertainty"]["covariance_row_major"].size(), n * n);
  EXPECT_EQ(root["board_warp"]["warp_x_m"].as<double>(),
            result_.board_warp_m.x());
  EXPECT_EQ(root["board_warp"]["centre_deflection_m"].as<double>(),
            result_.board_warp_m.sum());
}

TEST_F(StereoReportTest, WrongVersionFormatOrMissingKeyNamesTheKey) {
  std::string text = StereoCalibrationYaml(result_, {});
  auto expect_error = [&](const std::string& name, const std::string& body,
                          const std::string& key) {
    const std::string path = Write(name, body);
    try {
      ReadStereoCalibrationYaml(path);
      ADD_FAILURE() << "no error for " << name;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find(key), std::string::npos) << what;
    }
  };
  std::string v2 = text;
  v2.replace(v2.find("format_version: 1"), 17, "format_version: 2");
  expect_error("v2.yaml", v2, "format_version");
  std::string other = text;
  other.replace(other.find("format: mmcal-stereo"), 20, "format: mmcal-lidar");
  expect_error("other.yaml", other, "format");
  std::string no_right = text;
  no_right.replace(no_right.find("  right:"), 8, "  rightx:");
  expect_error("noright.yaml", no_right, "cameras.right");
  expect_error("missing.yaml.absent", "", "(file)");
  std::filesystem::remove(dir_ / "missing.yaml.absent");
  try {
    ReadStereoCalibrationYaml((dir_ / "does_not_exist.yaml").string());
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("does_not_exist.yaml"),
              std::string::npos);
  }
}

// A lens that folds back inside the image (k1 = -5), which
// calibrate-stereo itself would refuse to write, is refused by the reader
// too, naming the camera's intrinsics (found by the hostile-input corpus:
// colorize used it as given).
TEST_F(StereoReportTest, LensThatFoldsBackIsRefused) {
  StereoCalibrationResult folded = result_;
  folded.rig.right.params[BrownConradyModel::kK1] = -5.0;
  const std::string path =
      Write("folded.yaml", StereoCalibrationYaml(folded, {}));
  try {
    ReadStereoCalibrationYaml(path);
    ADD_FAILURE() << "a folding lens read";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("cameras.right.intrinsics"), std::string::npos) << what;
    EXPECT_NE(what.find("folds back"), std::string::npos) << what;
  }
}

TEST_F(StereoReportTest, PrintedReportHasValuesWithSigmas) {
  const std::string report = FormatStereoReport(result_);
  EXPECT_NE(report.find("omega (rx)"), std::string::npos);
  EXPECT_NE(report.find("+-"), std::string::npos);
  EXPECT_NE(report.find("per coordinate"), std::string::npos);
  EXPECT_NE(report.find("(fixed)"), std::string::npos);  // k3
}

}  // namespace
}  // namespace mmcal
