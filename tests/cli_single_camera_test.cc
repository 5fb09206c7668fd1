// `mmcal calibrate-extrinsic-single` run as a user runs it
// (docs/single-camera-extrinsic.md, "Command line"). Bad input, on small files
// written to a fresh temporary directory: a bad --camera string (exit 2 naming
// the flag), an image of another size than --camera's (exit 1 naming the
// image), an unreadable cloud (exit 1 naming the cloud), cloud and image counts
// that differ (exit 1 naming both globs), fewer than 3 scenes and scenes
// without a sphere (exit 3 with the reason); nothing is written in any of them.
// One real run: the SphereCalib example3 captures (../shared/data), camera 1
// with the files regrouped by viewpoint as in
// tests/spherecalib_example3_extrinsic_test.cc (the C1/C2 labels are
// swapped in scenes 2, 3, 4, 6), symlinked into a temporary directory so
// that the globs pair them; the YAML is read back and the leave-one-out
// error is held to that test's tolerances.
// Frames: `lidar` (the clouds'), `camera`. Units: metres, pixels.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "solvers/covariance_yaml.h"
#include "tests/cli_support.h"
#include "tests/shared_data.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using testing_cli::Contains;
using testing_cli::kExitBadFlags;
using testing_cli::kExitBadInput;
using testing_cli::kExitSolveRefused;
using testing_cli::RunMmcal;
using testing_cli::RunResult;

constexpr const char* kCommand = "calibrate-extrinsic-single";
constexpr int kWidth = 160;  // small: the detector scans every pixel
constexpr int kHeight = 120;
constexpr const char* kSmallCamera = "200,200,79.5,59.5,160,120";

class SingleCameraCli : public testing_cli::ScratchDirTest {
 protected:
  void SetUp() override {
    ScratchDirTest::SetUp();
    fs::create_directories(root_ / "scans");
    fs::create_directories(root_ / "images");
    fs::create_directories(root_ / "out");
    out_ = (root_ / "out" / "camera_extrinsic.yaml").string();
  }
  // A 1 m x 1 m wall 2 m ahead of the lidar, 11 x 11 points: no sphere.
  void WriteWallCloud(int k) {
    std::ofstream f(root_ / "scans" / ("L1_S" + std::to_string(k) + ".xyz"));
    for (int i = 0; i <= 10; ++i) {
      for (int j = 0; j <= 10; ++j) {
        f << 2.0 << " " << -0.5 + 0.1 * i << " " << -0.5 + 0.1 * j << "\n";
      }
    }
  }
  void WriteGreyImage(int k, int width, int height) {
    const cv::Mat grey(height, width, CV_8UC3, cv::Scalar(128, 128, 128));
    cv::imwrite(
        (root_ / "images" / ("C1_S" + std::to_string(k) + ".png")).string(),
        grey);
  }
  void WriteScenes(int n) {
    for (int k = 1; k <= n; ++k) {
      WriteWallCloud(k);
      WriteGreyImage(k, kWidth, kHeight);
    }
  }
  std::string CloudGlob() const { return (root_ / "scans/L1_S*.xyz").string(); }
  std::string ImageGlob() const {
    return (root_ / "images/C1_S*.png").string();
  }
  RunResult Run(const std::string& camera = kSmallCamera) {
    return RunMmcal(kCommand, {"--camera", camera, "--clouds", CloudGlob(),
                               "--images", ImageGlob(), "--out", out_});
  }
  // Exit code, every part in the message, and nothing written.
  void Expect(const RunResult& r, int code,
              const std::vector<std::string>& parts) {
    EXPECT_EQ(r.exit_code, code) << r.output;
    for (const std::string& p : parts) {
      EXPECT_TRUE(Contains(r.output, p)) << "no '" << p << "' in\n" << r.output;
    }
    EXPECT_FALSE(fs::exists(out_));
    EXPECT_FALSE(fs::exists(root_ / "out" / "single_camera_overlays"));
  }
  std::string out_;
};

TEST_F(SingleCameraCli, BadCameraStrings) {
  WriteScenes(3);
  for (const char* bad :
       {"200,200,79.5,59.5", "200,x,79.5,59.5,160,120",
        "200,200,79.5,59.5,160.5,120", "-200,200,79.5,59.5,160,120",
        "200,200,79.5,59.5,160,120,0.1", "200,200,79.5,59.5,160,120,",
        // k1 = -2 folds back inside the image: not invertible.
        "200,200,79.5,59.5,160,120,-2,0,0,0"}) {
    SCOPED_TRACE(bad);
    Expect(Run(bad), kExitBadFlags, {"--camera", bad});
  }
}

TEST_F(SingleCameraCli, MissingRequiredFlag) {
  WriteScenes(3);
  const RunResult r = RunMmcal(kCommand, {"--camera", kSmallCamera, "--clouds",
                                          CloudGlob(), "--out", out_});
  Expect(r, kExitBadFlags, {"--images"});
}

TEST_F(SingleCameraCli, ImageOfAnotherSizeThanTheCamera) {
  WriteScenes(3);
  WriteGreyImage(2, 2 * kWidth, 2 * kHeight);
  Expect(Run(), kExitBadInput, {"C1_S2.png", "320x240", "160x120", "--camera"});
}

TEST_F(SingleCameraCli, UnreadableCloud) {
  WriteScenes(3);
  std::ofstream(root_ / "scans" / "L1_S3.xyz") << "1 2 3\nnot a point\n";
  Expect(Run(), kExitBadInput, {"L1_S3.xyz"});
}

TEST_F(SingleCameraCli, CloudAndImageCountsDiffer) {
  WriteScenes(3);
  WriteWallCloud(4);
  Expect(Run(), kExitBadInput,
         {"--clouds " + CloudGlob(), "4", "--images " + ImageGlob(), "3"});
}

TEST_F(SingleCameraCli, GlobMatchingNothing) {
  WriteScenes(3);
  const RunResult r =
      RunMmcal(kCommand, {"--camera", kSmallCamera, "--clouds",
                          (root_ / "scans/none_*.xyz").string(), "--images",
                          ImageGlob(), "--out", out_});
  Expect(r, kExitBadInput, {"--clouds", "none_*.xyz"});
}

TEST_F(SingleCameraCli, FewerThanThreeScenes) {
  WriteScenes(2);
  Expect(Run(), kExitSolveRefused, {"2 scene(s)", "at least 3"});
}

TEST_F(SingleCameraCli, NoSphereInAnyScene) {
  WriteScenes(3);
  Expect(Run(), kExitSolveRefused, {"not usable", "degenerate", "at least 3"});
}

// ---- The real run -----------------------------------------------------------

// Tolerances of tests/spherecalib_example3_extrinsic_test.cc (measured there
// for camera 1: mean 4.89 px, max 9.41 px).
constexpr double kMaxLooMeanErrorPx = 8.0;
constexpr double kMaxLooMaxErrorPx = 15.0;
// The 8-scene fit's image RMS (measured 0.23 px) and the radius "around
// 0.3 m" (the lidar median, 0.2988 m), as there.
constexpr double kMaxFitRmsPx = 1.0;
constexpr double kMinRadiusM = 0.28;
constexpr double kMaxRadiusM = 0.32;
constexpr double kUnitQuaternionTolerance = 1e-9;

std::string Example3Dir() {
  return testing_data::SharedDataDir() + "/spherecalib_example3";
}

// The file of camera 1 (the viewpoint of C1_S1) in scene k = 1..8: the
// labels are swapped in scenes 2, 3, 4 and 6 (kFileLabel of
// tests/spherecalib_example3_extrinsic_test.cc).
constexpr int kCamera1FileLabel[8] = {1, 2, 2, 2, 1, 2, 1, 1};

// camera 1 of the README, MATLAB principal point minus 1.
constexpr const char* kExample3Camera1 =
    "4531.30997046,4528.79588913,657.85523905,618.00512588,1280,1024";

TEST_F(SingleCameraCli, SphereCalibExample3Camera1) {
  MMCAL_SKIP_WITHOUT_SHARED_DATA("spherecalib_example3");
  const std::string data = Example3Dir();
  ASSERT_TRUE(fs::exists(data + "/scans/L1_S1.xyz")) << data;
  constexpr int kScenes = 8;
  for (int k = 1; k <= kScenes; ++k) {
    const std::string s = std::to_string(k);
    fs::create_symlink(data + "/scans/L1_S" + s + ".xyz",
                       root_ / "scans" / ("L1_S" + s + ".xyz"));
    fs::create_symlink(data + "/images/C" +
                           std::to_string(kCamera1FileLabel[k - 1]) + "_S" + s +
                           ".png",
                       root_ / "images" / ("cam1_S" + s + ".png"));
  }
  const auto start = std::chrono::steady_clock::now();
  const RunResult r =
      RunMmcal(kCommand, {"--camera", kExample3Camera1, "--clouds", CloudGlob(),
                          "--images", (root_ / "images/cam1_S*.png").string(),
                          "--out", out_, "--leave_one_out"});
  const double elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  std::printf("%s\nrun time %.1f s\n", r.output.c_str(), elapsed_s);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "leave-one-scene-out"));

  const YAML::Node doc = YAML::LoadFile(out_);
  EXPECT_EQ(doc["format"].as<std::string>(), "mmcal-single-camera-extrinsic");
  EXPECT_EQ(doc["format_version"].as<int>(), 1);
  const std::vector<double> q =
      doc["camera_from_lidar"]["quaternion_xyzw"].as<std::vector<double>>();
  ASSERT_EQ(q.size(), 4u);
  EXPECT_NEAR(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]),
              1.0, kUnitQuaternionTolerance);
  EXPECT_EQ(doc["camera_from_lidar"]["rotation_vector_rad"]
                .as<std::vector<double>>()
                .size(),
            3u);
  EXPECT_EQ(doc["camera_from_lidar"]["translation_m"]
                .as<std::vector<double>>()
                .size(),
            3u);
  const CovarianceReport cov = ReadCovarianceReport(
      doc["uncertainty"], out_, "uncertainty", "variance_factor");
  EXPECT_TRUE(cov.ok) << cov.message;
  ASSERT_EQ(cov.covariance.rows(), 6);
  EXPECT_EQ(cov.IndexOf("camera_from_lidar_rx"), 0);
  EXPECT_EQ(cov.IndexOf("camera_from_lidar_tz"), 5);
  for (int i = 0; i < 6; ++i) EXPECT_GT(cov.covariance(i, i), 0.0) << i;
  EXPECT_EQ(doc["camera_in_lidar_m"].as<std::vector<double>>().size(), 3u);
  EXPECT_EQ(doc["camera_in_lidar_covariance_m2_row_major"]
                .as<std::vector<double>>()
                .size(),
            9u);
  const double radius_m = doc["radius_m"].as<double>();
  EXPECT_GT(radius_m, kMinRadiusM);
  EXPECT_LT(radius_m, kMaxRadiusM);
  EXPECT_EQ(doc["solve"]["num_scenes_used"].as<int>(), kScenes);
  EXPECT_LT(doc["solve"]["rms_px"].as<double>(), kMaxFitRmsPx);

  const YAML::Node scenes = doc["scenes"];
  ASSERT_EQ(scenes.size(), static_cast<size_t>(kScenes));
  for (int k = 0; k < kScenes; ++k) {
    const YAML::Node s = scenes[k];
    // Paired in order: scene k holds cloud L1_S<k> and image cam1_S<k>.
    EXPECT_EQ(s["name"].as<std::string>(), "cam1_S" + std::to_string(k + 1));
    EXPECT_EQ(fs::path(s["cloud"].as<std::string>()).filename().string(),
              "L1_S" + std::to_string(k + 1) + ".xyz");
    EXPECT_TRUE(s["used"].as<bool>()) << k;
    EXPECT_EQ(s["residual_px"].as<std::vector<double>>().size(), 2u);
    const cv::Mat overlay =
        cv::imread(s["overlay"].as<std::string>(), cv::IMREAD_COLOR);
    EXPECT_EQ(overlay.cols, 1280) << s["overlay"].as<std::string>();
    EXPECT_EQ(overlay.rows, 1024);
  }

  const YAML::Node loo = doc["leave_one_out"];
  ASSERT_TRUE(loo.IsMap());
  EXPECT_EQ(loo["num_usable"].as<int>(), kScenes);
  ASSERT_EQ(loo["scenes"].size(), static_cast<size_t>(kScenes));
  double sum_px = 0.0;
  for (const YAML::Node& s : loo["scenes"])
    sum_px += s["error_px"].as<double>();
  const double mean_px = loo["mean_error_px"].as<double>();
  constexpr double kSameMeanPx = 1e-9;
  EXPECT_NEAR(mean_px, sum_px / kScenes, kSameMeanPx);
  std::printf("leave-one-out mean %.2f px, max %.2f px\n", mean_px,
              loo["max_error_px"].as<double>());
  EXPECT_LT(mean_px, kMaxLooMeanErrorPx);
  EXPECT_LT(loo["max_error_px"].as<double>(), kMaxLooMaxErrorPx);
}

}  // namespace
}  // namespace mmcal
