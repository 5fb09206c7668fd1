// End-to-end tests of the `mmcal calibrate-stereo` program (the binary
// built by tools/, path in MMCAL_BINARY): it is run as a user would run it,
// on image folders written to a fresh temporary directory, and judged by its
// exit code, its messages and the files it leaves in --out. Every bad input
// must exit non-zero with a message naming the offending file or flag and
// what was expected, and leave --out empty (or not create it); a rendered
// stereo capture (datasets/board_renderer.h) must calibrate, write the five
// output files, and recover the true focal length and baseline.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_model.h"
#include "calib/camera/target.h"
#include "calib/core/rigid.h"
#include "datasets/board_renderer.h"
#include "tests/cli_support.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

using testing_cli::Contains;
using testing_cli::kExitBadFlags;
using testing_cli::kExitBadInput;
using testing_cli::kExitSolveRefused;
using testing_cli::RunMmcal;
using testing_cli::RunResult;
// Accuracy the good capture must reach (8 rendered views; the detected
// corners are good to ~0.05 px, so these are loose).
constexpr double kFocalTolerancePx = 2.0;
constexpr double kBaselineToleranceM = 1e-3;
// Size of the blank images of the bad-input cases: small, because
// findChessboardCorners without the fast check is slow on large frames.
constexpr int kBlankWidth = 160;
constexpr int kBlankHeight = 120;

// Runs `mmcal calibrate-stereo args...` and captures its output.
RunResult RunCalibrateStereo(const std::vector<std::string>& args) {
  return RunMmcal("calibrate-stereo", args);
}

// The stereo capture of the good case: a mildly distorting 640 x 360 camera
// pair with a 120 mm baseline.
CameraIntrinsics CaptureCamera() {
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 360;
  camera.params = {460.0, 458.0,  318.7,   181.2, -0.08,
                   0.015, 0.0004, -0.0003, 0.0};
  return camera;
}

// The right camera sits 120 mm to the right of the left one (+x), slightly
// turned: T = (-0.12, 0, 0) m (docs/conventions.md).
Rigid3d TrueRightFromLeft() {
  return Rigid3d::FromAngleAxis(Eigen::Vector3d(0.004, -0.012, 0.003),
                                Eigen::Vector3d(-0.120, 0.0005, -0.001));
}

// 6 x 9 inner corners of 30 mm: rows + cols odd, so the square colours fix
// the corner ids and the left and right images of a view agree on them.
TargetSpec CaptureTarget() { return TargetSpec::Chessboard(6, 9, 0.03); }

// View i of the good capture: the board's centre between the cameras,
// 0.45 to 1.0 m away, tilted about x and y (degrees) and rolled.
Rigid3d LeftFromBoard(const TargetSpec& t, int i) {
  struct View {
    double distance_m, tilt_x_deg, tilt_y_deg, roll_deg, dx_m, dy_m;
  };
  constexpr View kViews[] = {
      {0.45, 0, 0, 0, 0.0, 0.0},        {0.50, 30, 0, 5, 0.01, -0.01},
      {0.55, -30, 0, -5, -0.01, 0.01},  {0.60, 0, 35, 10, 0.0, 0.02},
      {0.70, 0, -35, -10, 0.02, 0.0},   {0.80, 25, 25, 0, -0.03, 0.02},
      {0.90, -25, 25, 15, 0.03, -0.02}, {1.00, 20, -30, -15, 0.0, 0.03},
  };
  const View& v = kViews[i % 8];
  constexpr double kDeg = M_PI / 180.0;
  const Eigen::Quaterniond q =
      Eigen::AngleAxisd(v.tilt_x_deg * kDeg, Eigen::Vector3d::UnitX()) *
      Eigen::AngleAxisd(v.tilt_y_deg * kDeg, Eigen::Vector3d::UnitY()) *
      Eigen::AngleAxisd(v.roll_deg * kDeg, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d centre_in_board(0.5 * (t.cols - 1) * t.square_size_m,
                                        0.5 * (t.rows - 1) * t.square_size_m,
                                        0.0);
  const Eigen::Vector3d centre_in_left(0.06 + v.dx_m, v.dy_m, v.distance_m);
  return Rigid3d(q, centre_in_left - q * centre_in_board);
}

// True when the board, its white margin included, lies inside the image.
bool BoardInside(const TargetSpec& t, const CameraIntrinsics& camera,
                 const Rigid3d& cam_from_board) {
  constexpr double kMarginPx = 3.0;
  const double s = t.square_size_m;
  for (const double x : {-2 * s, (t.cols + 1) * s}) {
    for (const double y : {-2 * s, (t.rows + 1) * s}) {
      const auto uv = camera.Project(cam_from_board * Eigen::Vector3d(x, y, 0));
      if (!uv || uv->x() < kMarginPx || uv->y() < kMarginPx ||
          uv->x() > camera.width - 1 - kMarginPx ||
          uv->y() > camera.height - 1 - kMarginPx) {
        return false;
      }
    }
  }
  return true;
}

// One test's scratch directory, removed afterwards.
class CalibrateStereoCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::temp_directory_path() /
            ("mmcal_cli_test_" + std::string(info->name()) + "_" +
             std::to_string(::getpid()));
    fs::remove_all(root_);
    ASSERT_TRUE(fs::create_directories(root_));
    left_ = root_ / "left";
    right_ = root_ / "right";
    out_ = root_ / "out";
    target_yaml_ = root_ / "target.yaml";
    SaveTargetSpec(CaptureTarget(), target_yaml_.string());
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }

  // Writes `count` pairs of the good capture to left/ and right/.
  void WriteRenderedPairs(int count) {
    const TargetSpec target = CaptureTarget();
    const CameraIntrinsics camera = CaptureCamera();
    fs::create_directories(left_);
    fs::create_directories(right_);
    for (int i = 0; i < count; ++i) {
      const Rigid3d left_from_board = LeftFromBoard(target, i);
      const Rigid3d right_from_board = TrueRightFromLeft() * left_from_board;
      ASSERT_TRUE(BoardInside(target, camera, left_from_board)) << "view " << i;
      ASSERT_TRUE(BoardInside(target, camera, right_from_board))
          << "view " << i;
      BoardRenderOptions options;
      options.seed = 100 + 2 * i;
      WriteImage(left_ / Name(i),
                 RenderBoardImage(target, camera, left_from_board, options));
      options.seed = 101 + 2 * i;
      WriteImage(right_ / Name(i),
                 RenderBoardImage(target, camera, right_from_board, options));
    }
  }

  // Uniform grey images with no board in them.
  static void WriteBlank(const fs::path& dir, int count,
                         int width = kBlankWidth, int height = kBlankHeight,
                         int first = 0) {
    fs::create_directories(dir);
    for (int i = first; i < first + count; ++i) {
      WriteImage(dir / Name(i),
                 cv::Mat(height, width, CV_8UC1, cv::Scalar(128)));
    }
  }

  static std::string Name(int i) {
    char name[32];
    std::snprintf(name, sizeof(name), "%03d.png", i);
    return name;
  }

  static void WriteImage(const fs::path& path, const cv::Mat& image) {
    ASSERT_TRUE(cv::imwrite(path.string(), image)) << path;
  }

  static void WriteText(const fs::path& path, const std::string& text) {
    std::ofstream f(path, std::ios::binary);
    f << text;
    ASSERT_TRUE(f.good()) << path;
  }

  RunResult Run() const {
    return RunCalibrateStereo({"--left", left_.string(), "--right",
                               right_.string(), "--target",
                               target_yaml_.string(), "--out", out_.string()});
  }

  // The contract of every failure: the exit code, a message naming each of
  // `names` (file, flag, what was expected), and nothing in --out.
  void ExpectRefused(const RunResult& r, int exit_code,
                     const std::vector<std::string>& names) const {
    EXPECT_EQ(r.exit_code, exit_code) << r.output;
    for (const std::string& name : names) {
      EXPECT_TRUE(Contains(r.output, name))
          << "the message should name '" << name << "':\n"
          << r.output;
    }
    EXPECT_TRUE(!fs::exists(out_) || fs::is_empty(out_))
        << out_ << " should be empty or absent";
  }

  fs::path root_, left_, right_, out_, target_yaml_;
};

TEST_F(CalibrateStereoCli, MissingFolder) {
  WriteBlank(right_, 3);
  left_ = root_ / "no_such_folder";
  ExpectRefused(Run(), kExitBadInput,
                {"--left", left_.string(), "no such directory"});
}

TEST_F(CalibrateStereoCli, FolderWithoutImages) {
  WriteBlank(left_, 3);
  fs::create_directories(right_);
  WriteText(right_ / "notes.txt", "not an image\n");
  ExpectRefused(Run(), kExitBadInput,
                {"--right", right_.string(), "no images found", ".png"});
}

TEST_F(CalibrateStereoCli, LeftAndRightImageCountsDiffer) {
  WriteBlank(left_, 3);
  WriteBlank(right_, 2);
  ExpectRefused(Run(), kExitBadInput,
                {left_.string(), "has 3 images", right_.string(), "has 2",
                 "expected one right image per left image"});
}

TEST_F(CalibrateStereoCli, OneLeftImageOfAnotherSize) {
  WriteBlank(left_, 2);
  WriteBlank(left_, 1, 200, 100, /*first=*/2);
  WriteBlank(right_, 3);
  ExpectRefused(Run(), kExitBadInput,
                {(left_ / "002.png").string(), "200x100", "expected 160x120"});
}

// The exports rectify both cameras at one image size.
TEST_F(CalibrateStereoCli, RightImagesOfAnotherSizeThanTheLeft) {
  WriteBlank(left_, 3);
  WriteBlank(right_, 3, 200, 100);
  ExpectRefused(Run(), kExitBadInput,
                {(right_ / "000.png").string(), "200x100", "expected 160x120"});
}

TEST_F(CalibrateStereoCli, TargetYamlMissingAField) {
  WriteBlank(left_, 3);
  WriteBlank(right_, 3);
  WriteText(target_yaml_, "type: chessboard\nrows: 6\nsquare_size_m: 0.03\n");
  ExpectRefused(Run(), kExitBadInput, {target_yaml_.string(), "'cols'"});
}

TEST_F(CalibrateStereoCli, TargetInNoView) {
  WriteBlank(left_, 3);
  WriteBlank(right_, 3);
  ExpectRefused(Run(), kExitBadInput,
                {target_yaml_.string(), "chessboard 6x9", "found in none"});
}

TEST_F(CalibrateStereoCli, UnreadableImage) {
  WriteBlank(left_, 2);
  WriteBlank(right_, 1);
  WriteText(right_ / "x.png", "\x89PNG garbage, not an image");
  ExpectRefused(
      Run(), kExitBadInput,
      {(right_ / "x.png").string(), "cannot read the image", "expected a PNG"});
}

// A BMP header that claims 100000 x 100000 pixels: OpenCV throws rather than
// returning no image.
TEST_F(CalibrateStereoCli, ImageHeaderClaimingTooManyPixels) {
  WriteBlank(left_, 2);
  WriteBlank(right_, 1);
  std::string bmp = "BM";
  const auto put32 = [&bmp](uint32_t v) {
    for (int k = 0; k < 4; ++k) bmp += static_cast<char>((v >> (8 * k)) & 0xff);
  };
  const auto put16 = [&bmp](uint16_t v) {
    bmp += static_cast<char>(v & 0xff);
    bmp += static_cast<char>(v >> 8);
  };
  put32(54);                             // file size
  put32(0);                              // reserved
  put32(54);                             // pixel data offset
  put32(40);                             // BITMAPINFOHEADER size
  put32(100000);                         // width
  put32(100000);                         // height
  put16(1);                              // planes
  put16(24);                             // bits per pixel
  for (int k = 0; k < 6; ++k) put32(0);  // no compression, sizes, palette
  WriteText(right_ / "huge.bmp", bmp);
  ExpectRefused(
      Run(), kExitBadInput,
      {(right_ / "huge.bmp").string(), "cannot read the image", "2^30 pixels"});
}

TEST_F(CalibrateStereoCli, BadFlagValue) {
  WriteBlank(left_, 3);
  WriteBlank(right_, 3);
  RunResult r = RunCalibrateStereo(
      {"--left", left_.string(), "--right", right_.string(), "--target",
       target_yaml_.string(), "--out", out_.string(), "--threads", "two"});
  ExpectRefused(r, kExitBadFlags, {"--threads", "expected an integer", "two"});
  r = RunCalibrateStereo({"--left", left_.string(), "--right", right_.string(),
                          "--target", target_yaml_.string()});
  ExpectRefused(r, kExitBadFlags, {"--out", "required"});
}

// Two good pairs: detection succeeds but the solve is refused.
TEST_F(CalibrateStereoCli, FewerThanThreeUsableViews) {
  ASSERT_NO_FATAL_FAILURE(WriteRenderedPairs(2));
  const RunResult r = Run();
  ExpectRefused(r, kExitSolveRefused,
                {"too few usable views", "left 2", "need 3", "no output"});
  // Refused before solving: no report of a non-existent estimate.
  EXPECT_FALSE(Contains(r.output, "nan")) << r.output;
}

// A pair whose right image shows no board: the image, the camera and the
// consequence are named on stderr (the detector cannot tell why).
TEST_F(CalibrateStereoCli, ImageWithoutTheBoardIsNamed) {
  ASSERT_NO_FATAL_FAILURE(WriteRenderedPairs(4));
  const CameraIntrinsics camera = CaptureCamera();
  ASSERT_NO_FATAL_FAILURE(
      WriteBlank(right_, 1, camera.width, camera.height, /*first=*/1));
  const RunResult r = Run();
  EXPECT_TRUE(Contains(r.output, (right_ / Name(1)).string() +
                                     ": the target was not found in the "
                                     "right camera's image"))
      << r.output;
  EXPECT_TRUE(Contains(r.output, "the detector found no chessboard"))
      << r.output;
  EXPECT_TRUE(Contains(r.output, "the pair is used by the left camera only"))
      << r.output;
  EXPECT_FALSE(Contains(r.output, Name(0) + ": the target")) << r.output;
}

// A white blot next to a corner of pair 0's right image (a glint, a
// finger; as in calib/camera/target_detector_test.cc): the detector finds
// the board and its checks drop the blotted corner. The stage names the
// image, how many corners of how many it lost and why; with
// --min_corners_per_view 54 (every corner of the 6 x 9 board) the image is
// then not used, and the line says so and what becomes of the pair.
TEST_F(CalibrateStereoCli, ImageThinnedByTheDetectorsChecksIsNamed) {
  constexpr int kPairs = 4;
  ASSERT_NO_FATAL_FAILURE(WriteRenderedPairs(kPairs));
  const TargetSpec target = CaptureTarget();
  const CameraIntrinsics camera = CaptureCamera();
  const Rigid3d right_from_board =
      TrueRightFromLeft() * LeftFromBoard(target, 0);
  constexpr int kBlotted = 22;
  const std::vector<Eigen::Vector3d> points = target.CornerPointsInBoard();
  const auto a = camera.Project(right_from_board * points[kBlotted]);
  const auto b = camera.Project(right_from_board * points[kBlotted + 1]);
  ASSERT_TRUE(a && b);
  const fs::path blotted = right_ / Name(0);
  cv::Mat image = cv::imread(blotted.string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty());
  const Eigen::Vector2d centre = *a + 0.2 * (*b - *a);
  cv::circle(image, cv::Point(int(centre.x()), int(centre.y())),
             int(0.3 * (*b - *a).norm()), cv::Scalar(215), cv::FILLED,
             cv::LINE_AA);
  WriteImage(blotted, image);

  RunResult r = Run();
  EXPECT_EQ(r.exit_code, 0) << r.output;
  const std::string named =
      blotted.string() + ": the detector's checks dropped ";
  EXPECT_TRUE(Contains(r.output, named)) << r.output;
  EXPECT_TRUE(Contains(r.output, " of 54 corners in the right camera's image"))
      << r.output;
  EXPECT_TRUE(Contains(r.output, "the image is used")) << r.output;
  EXPECT_FALSE(Contains(r.output, "not used")) << r.output;
  for (int i = 1; i < kPairs; ++i) {
    EXPECT_FALSE(Contains(r.output, (right_ / Name(i)).string() + ":"))
        << r.output;
  }
  EXPECT_FALSE(Contains(r.output, left_.string() + "/")) << r.output;

  fs::remove_all(out_);
  r = RunCalibrateStereo({"--left", left_.string(), "--right", right_.string(),
                          "--target", target_yaml_.string(), "--out",
                          out_.string(), "--min_corners_per_view", "54"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, named)) << r.output;
  EXPECT_TRUE(Contains(r.output,
                       "fewer than the 54 a view needs (min_corners_per_view): "
                       "the image is not used; the pair is used by the left "
                       "camera only"))
      << r.output;
}

TEST_F(CalibrateStereoCli, RenderedCaptureCalibrates) {
  constexpr int kPairs = 8;
  ASSERT_NO_FATAL_FAILURE(WriteRenderedPairs(kPairs));
  const RunResult r = Run();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "[8/8]")) << r.output;

  const std::vector<std::string> expected = {
      "camchain.yaml",      "corner_residuals.csv", "left.yaml",
      "opencv_stereo.yaml", "right.yaml",           "stereo.yaml"};
  std::vector<std::string> written;
  for (const auto& entry : fs::directory_iterator(out_)) {
    written.push_back(entry.path().filename().string());
  }
  std::sort(written.begin(), written.end());
  EXPECT_EQ(written, expected);  // and no temporaries left behind
  // corner_residuals.csv: the header, then one line per corner of the
  // solve, used or rejected.
  {
    std::ifstream csv(out_ / "corner_residuals.csv");
    std::string line;
    ASSERT_TRUE(std::getline(csv, line));
    EXPECT_EQ(line, "view,camera,corner_id,u_px,v_px,du_px,dv_px,inlier");
    int lines = 0;
    while (std::getline(csv, line)) ++lines;
    const YAML::Node solve =
        YAML::LoadFile((out_ / "stereo.yaml").string())["solve"];
    EXPECT_EQ(lines, solve["num_corners_used"].as<int>() +
                         solve["num_corners_rejected"].as<int>());
  }

  cv::FileStorage storage((out_ / "opencv_stereo.yaml").string(),
                          cv::FileStorage::READ);
  ASSERT_TRUE(storage.isOpened());
  cv::Mat K1, D1, T;
  storage["K1"] >> K1;
  storage["D1"] >> D1;
  storage["T"] >> T;
  ASSERT_EQ(K1.rows, 3);
  ASSERT_EQ(K1.cols, 3);
  ASSERT_EQ(D1.total(), 5u);
  ASSERT_EQ(T.total(), 3u);
  const CameraIntrinsics truth = CaptureCamera();
  const double baseline_m = cv::norm(T);
  const double true_baseline_m = TrueRightFromLeft().translation.norm();
  std::printf(
      "recovered fx %.3f (true %.3f), fy %.3f (true %.3f) px, k1 %.4f (true "
      "%.4f), baseline %.3f (true %.3f) mm\n",
      K1.at<double>(0, 0), truth.fx(), K1.at<double>(1, 1), truth.fy(),
      D1.at<double>(0), truth.params[4], 1e3 * baseline_m,
      1e3 * true_baseline_m);
  EXPECT_NEAR(K1.at<double>(0, 0), truth.fx(), kFocalTolerancePx);
  EXPECT_NEAR(K1.at<double>(1, 1), truth.fy(), kFocalTolerancePx);
  EXPECT_NEAR(baseline_m, true_baseline_m, kBaselineToleranceM);
}

}  // namespace
}  // namespace mmcal
