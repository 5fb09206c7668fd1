// `mmcal colorize` and `mmcal evaluate` run as a user runs them: bad
// input gets a clear message naming the file and the
// field, a non-zero exit code and no output file; one good run of each
// shows the inputs themselves are sound.
//
// The inputs are written to a fresh temporary directory: a small lidar
// cloud (binary PLY, cloud frame, metres) of a room corner seen by the left
// camera (a back wall 2 m ahead, a floor and a side wall), a 320 x 240 left
// image (two flat colours, left and right half), an OpenCV stereo YAML of
// that size (pinhole, no distortion), an extrinsic.yaml (format
// mmcal-extrinsic, version 1) with a chosen left_from_cloud (p_in_left =
// left_from_cloud * p_in_cloud) and a covariance block that is not ok (sigma
// written as NaN), and a reference cloud of the same surfaces sampled more
// densely, in the cloud frame (ICP starts from the identity, at the truth).
// Three planes, not one: one plane cannot fix a rigid transform and the
// registration would be refused as degenerate.
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_io.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/core/rigid.h"
#include "solvers/extrinsic_report.h"
#include "solvers/stereo_report.h"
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

constexpr int kWidth = 320;
constexpr int kHeight = 240;
constexpr double kFocalPx = 300.0;
constexpr double kCxPx = 159.5;
constexpr double kCyPx = 119.5;

// The scene in the left camera frame (x right, y down, z ahead), metres.
constexpr double kWallZ = 2.0;    // back wall
constexpr double kFloorY = 0.45;  // floor (y down)
constexpr double kSideX = -0.7;   // side wall on the left
constexpr double kNearZ = 1.5;    // floor and side wall start here
constexpr double kCloudStepM = 0.025;
constexpr double kReferenceStepM = 0.01;

// Image halves, BGR as OpenCV stores them.
const cv::Vec3b kLeftHalfBgr(40, 160, 220);
const cv::Vec3b kRightHalfBgr(200, 60, 30);

// The good colorize run: the back wall's points behind the side wall
// (x < kSideX) must be flagged occluded; of the others (visible), this share
// at least coloured. Measured 0.970: the rest is the floor near the back
// wall, where the grazing view changes the depth across the 7 x 7-pixel
// window by more than the occlusion tolerance (false occlusions, by the
// design of the depth-buffer test), and one floor corner off the kept
// region.
constexpr double kMinVisibleColouredShare = 0.95;
// The good evaluate run: share of the cloud's points evaluated (the
// coloured ones; measured 0.937).
constexpr double kMinEvaluatedShare = 0.9;
// Bilinear sampling of a flat half gives its colour exactly; 1 level for
// rounding.
constexpr int kColourToleranceLevels = 1;
// Pixels this far from the boundary between the halves are flat.
constexpr double kHalfMarginPx = 3.0;
// The cloud is a subset of the reference's surfaces, noise-free: the
// point-to-plane RMSE comes from the creases, where the plane of the 12
// nearest voxel centroids straddles two walls, and from ICP's small pull
// off the truth (measured 0.73 mm, p50 0.14 mm, max 9.7 mm).
constexpr double kIdenticalSceneRmseTolerance = 2e-3;  // m
// ICP starts at the truth (the identity) and must stay near it (measured
// 0.6 mm and 0.011 deg: the creases' tilted planes pull it a little).
constexpr double kIdentityTranslationTolerance = 1e-3;  // m
constexpr double kIdentityRotationToleranceRad = 1e-3;

Rigid3d LeftFromCloud() {
  return Rigid3d::FromAngleAxis(Eigen::Vector3d(0.02, -0.03, 0.01),
                                Eigen::Vector3d(0.05, -0.10, 0.02));
}

StereoRig SmallRig() {
  StereoRig rig;
  for (CameraIntrinsics* c : {&rig.left, &rig.right}) {
    c->width = kWidth;
    c->height = kHeight;
    c->params = {kFocalPx, kFocalPx, kCxPx, kCyPx, 0, 0, 0, 0, 0};
  }
  rig.right_from_left.translation = Eigen::Vector3d(-0.12, 0, 0);
  return rig;
}

// The corner's surfaces in the left frame on a grid of `step_m`, moved into
// the cloud frame.
PointCloud CornerCloud(double step_m) {
  const Rigid3d cloud_from_left = Inverse(LeftFromCloud());
  std::vector<Eigen::Vector3d> in_left;
  const auto steps = [step_m](double from, double to) {
    return static_cast<int>(std::floor((to - from) / step_m + 1e-9)) + 1;
  };
  for (int i = 0; i < steps(-0.8, 0.8); ++i)
    for (int j = 0; j < steps(-0.5, kFloorY); ++j)
      in_left.emplace_back(-0.8 + i * step_m, -0.5 + j * step_m, kWallZ);
  for (int i = 0; i < steps(kSideX, 0.8); ++i)
    for (int k = 0; k < steps(kNearZ, kWallZ) - 1; ++k)
      in_left.emplace_back(kSideX + i * step_m, kFloorY, kNearZ + k * step_m);
  for (int j = 0; j < steps(-0.5, kFloorY) - 1; ++j)
    for (int k = 0; k < steps(kNearZ, kWallZ) - 1; ++k)
      in_left.emplace_back(kSideX, -0.5 + j * step_m, kNearZ + k * step_m);
  PointCloud cloud;
  for (const Eigen::Vector3d& p : in_left) {
    cloud.xyz.push_back((cloud_from_left * p).cast<float>());
  }
  return cloud;
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// Replaces the first `from` in the file by `to` (the text must be there).
void EditFile(const fs::path& path, const std::string& from,
              const std::string& to) {
  std::string text = ReadBytes(path);
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << "no '" << from << "' in " << path;
  text.replace(at, from.size(), to);
  WriteBytes(path, text);
}

class ColourCli : public testing_cli::ScratchDirTest {
 protected:
  void SetUp() override {
    ScratchDirTest::SetUp();
    cloud_ = (root_ / "cloud.ply").string();
    WritePointCloud(cloud_, CornerCloud(kCloudStepM));
    image_ = (root_ / "left.png").string();
    WriteImage(image_, kWidth, kHeight);
    stereo_ = (root_ / "opencv_stereo.yaml").string();
    WriteOpenCvStereoYaml(SmallRig(), stereo_);
    extrinsic_ = (root_ / "extrinsic.yaml").string();
    ExtrinsicCalibrationResult result;
    result.left_from_cloud = LeftFromCloud();
    result.summary.usable = true;
    result.summary.message = "ok";
    // summary.covariance: a default CovarianceReport (not ok).
    std::ofstream(extrinsic_) << ExtrinsicCalibrationYaml(result, {}, {});
    reference_ = (root_ / "reference.ply").string();
    WritePointCloud(reference_, CornerCloud(kReferenceStepM));
    out_ = (root_ / "out" / "coloured.ply").string();
    report_ = (root_ / "out" / "report.yaml").string();
    fs::create_directories(root_ / "out");
  }
  static void WriteImage(const std::string& path, int width, int height) {
    cv::Mat image(height, width, CV_8UC3, kLeftHalfBgr);
    image.colRange(width / 2, width).setTo(kRightHalfBgr);
    ASSERT_TRUE(cv::imwrite(path, image));
  }
  RunResult Colorize(const std::string& cloud, const std::string& image,
                     const std::string& extrinsic) {
    return RunMmcal("colorize", {"--cloud", cloud, "--image", image, "--stereo",
                                 stereo_, "--extrinsic", extrinsic, "--out",
                                 out_, "--threads", "1"});
  }
  RunResult Colorize() { return Colorize(cloud_, image_, extrinsic_); }
  RunResult Evaluate(const std::string& cloud, const std::string& reference) {
    return RunMmcal("evaluate", {"--cloud", cloud, "--reference", reference,
                                 "--out", report_, "--threads", "1"});
  }
  // Exit code, every part in the message, and neither output written.
  void Expect(const RunResult& r, int code,
              const std::vector<std::string>& parts) {
    EXPECT_EQ(r.exit_code, code) << r.output;
    for (const std::string& p : parts) {
      EXPECT_TRUE(Contains(r.output, p)) << "no '" << p << "' in\n" << r.output;
    }
    EXPECT_FALSE(fs::exists(out_)) << out_;
    EXPECT_FALSE(fs::exists(report_)) << report_;
  }
  // A PLY with 0 vertices (the layout of the good cloud).
  std::string WriteEmptyCloud() {
    const std::string path = (root_ / "empty.ply").string();
    WritePointCloud(path, PointCloud());
    return path;
  }
  // The good cloud without its last bytes.
  std::string WriteTruncatedCloud(const std::string& from) {
    const std::string path = (root_ / "truncated.ply").string();
    const std::string bytes = ReadBytes(from);
    EXPECT_GT(bytes.size(), 100u);
    WriteBytes(path, bytes.substr(0, bytes.size() - 100));
    return path;
  }
  // The good cloud with a PLY version no reader knows.
  std::string WriteBadHeaderCloud(const std::string& from) {
    const std::string path = (root_ / "bad_header.ply").string();
    fs::copy_file(from, path);
    EditFile(path, "format binary_little_endian 1.0",
             "format binary_little_endian 2.0");
    return path;
  }
  std::string cloud_, image_, stereo_, extrinsic_, reference_, out_, report_;
};

// ---- colorize ----

TEST_F(ColourCli, ColorizeImageOfAnotherSizeThanTheCalibration) {
  const std::string big = (root_ / "big.png").string();
  WriteImage(big, 2 * kWidth, 2 * kHeight);
  Expect(Colorize(cloud_, big, extrinsic_), kExitBadInput,
         {big, "image size", "320 x 240", "640 x 480", stereo_});
}

TEST_F(ColourCli, ColorizeExtrinsicOfAnotherVersion) {
  EditFile(extrinsic_, "format_version: 1", "format_version: 2");
  Expect(Colorize(), kExitBadInput,
         {extrinsic_, "format_version", "expected 1", "got 2"});
}

TEST_F(ColourCli, ColorizeFileOfAnotherFormat) {
  EditFile(extrinsic_, "format: mmcal-extrinsic", "format: mmcal-axis");
  Expect(Colorize(), kExitBadInput,
         {extrinsic_, "'format'", "mmcal-extrinsic", "mmcal-axis"});
}

TEST_F(ColourCli, ColorizeEmptyCloud) {
  const std::string empty = WriteEmptyCloud();
  Expect(Colorize(empty, image_, extrinsic_), kExitBadInput,
         {empty, "'points'", "at least one point", "an empty cloud"});
}

TEST_F(ColourCli, ColorizeTruncatedCloud) {
  const std::string truncated = WriteTruncatedCloud(cloud_);
  Expect(Colorize(truncated, image_, extrinsic_), kExitBadInput,
         {truncated, "'vertex data'", "file truncated"});
}

TEST_F(ColourCli, ColorizeCloudWithABadHeader) {
  const std::string bad = WriteBadHeaderCloud(cloud_);
  Expect(Colorize(bad, image_, extrinsic_), kExitBadInput,
         {bad, "'format'", "binary_little_endian 2.0"});
}

TEST_F(ColourCli, ColorizeMissingFlagAndReadOnlyOutputFormat) {
  Expect(RunMmcal("colorize", {"--cloud", cloud_, "--image", image_, "--stereo",
                               stereo_, "--out", out_}),
         kExitBadFlags, {"--extrinsic"});
  const std::string xyz = (root_ / "out" / "coloured.xyz").string();
  const RunResult r =
      RunMmcal("colorize", {"--cloud", cloud_, "--image", image_, "--stereo",
                            stereo_, "--extrinsic", extrinsic_, "--out", xyz});
  Expect(r, kExitBadInput, {xyz, "'extension'", ".ply or .pcd"});
  EXPECT_FALSE(fs::exists(xyz));
}

// An extrinsic that puts the whole cloud behind the camera (turned by
// 180 deg about y): nothing can be coloured, nothing is written.
TEST_F(ColourCli, ColorizeExtrinsicOfAnotherCloudIsRefused) {
  ExtrinsicCalibrationResult result;
  result.left_from_cloud = Rigid3d::FromAngleAxis(Eigen::Vector3d(0, M_PI, 0),
                                                  Eigen::Vector3d::Zero()) *
                           LeftFromCloud();
  std::ofstream(extrinsic_) << ExtrinsicCalibrationYaml(result, {}, {});
  Expect(Colorize(), kExitSolveRefused,
         {"no point of", cloud_, "could be coloured", "Nothing written"});
}

TEST_F(ColourCli, ColorizeGoodRun) {
  const RunResult r = Colorize();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "wrote " + out_)) << r.output;
  const PointCloud coloured = ReadPointCloud(out_);
  const PointCloud input = ReadPointCloud(cloud_);
  ASSERT_EQ(coloured.size(), input.size());
  ASSERT_TRUE(coloured.has_rgb());
  ASSERT_EQ(coloured.rgb.size(), coloured.size());
  const ScalarField* flag = coloured.FindScalar("flag");
  ASSERT_NE(flag, nullptr);
  ASSERT_EQ(flag->type, ScalarType::kUInt8);
  const ScalarField* sigma = coloured.FindScalar("sigma");
  ASSERT_NE(sigma, nullptr);

  const Rigid3d left_from_cloud = LeftFromCloud();
  size_t num_visible = 0, num_coloured = 0, num_hidden = 0, num_checked = 0;
  for (size_t i = 0; i < coloured.size(); ++i) {
    // Positions pass through unchanged, bit for bit.
    ASSERT_EQ(coloured.xyz[i], input.xyz[i]) << i;
    // No covariance in the extrinsic: sigma NaN everywhere.
    EXPECT_TRUE(std::isnan(sigma->f32[i])) << i;
    const Eigen::Vector3d p_in_left =
        left_from_cloud * coloured.xyz[i].cast<double>();
    const bool hidden = std::abs(p_in_left.z() - kWallZ) < 1e-4 &&
                        p_in_left.x() < kSideX - 1e-4;
    if (hidden) {
      ++num_hidden;
      EXPECT_EQ(flag->u8[i], 3)
          << "back-wall point " << i << " at " << p_in_left.transpose()
          << " is behind the side wall";
      continue;
    }
    ++num_visible;
    if (flag->u8[i] != 0) continue;
    ++num_coloured;
    const double u = kFocalPx * p_in_left.x() / p_in_left.z() + kCxPx;
    const double boundary = kWidth / 2 - 0.5;  // between the halves' pixels
    if (std::abs(u - boundary) < kHalfMarginPx) continue;
    const cv::Vec3b bgr = u < boundary ? kLeftHalfBgr : kRightHalfBgr;
    ++num_checked;
    for (int c = 0; c < 3; ++c) {
      ASSERT_LE(std::abs(int(coloured.rgb[i][c]) - int(bgr[2 - c])),
                kColourToleranceLevels)
          << "point " << i << " channel " << c << " at u " << u;
    }
  }
  EXPECT_GT(num_hidden, 0u);
  EXPECT_GE(num_coloured, kMinVisibleColouredShare * num_visible)
      << num_coloured << " of " << num_visible << " visible\n"
      << r.output;
  EXPECT_GT(num_checked, num_coloured / 2);
}

// An mmcal stereo.yaml whose uncertainty block says only `ok: false` (a tool
// that computed no covariance): colorize accepts it, as calibrate-extrinsic
// does, and takes each point's sigma from the extrinsic's covariance alone.
TEST_F(ColourCli, ColorizeStereoFileWithOnlyANotOkUncertainty) {
  StereoCalibrationResult stereo;
  stereo.rig = SmallRig();
  stereo.summary.usable = true;
  std::string text = StereoCalibrationYaml(stereo, {});
  const size_t at = text.find("uncertainty:");
  const size_t end = text.find("\nsolve:", at);
  ASSERT_NE(at, std::string::npos);
  ASSERT_NE(end, std::string::npos);
  text.replace(at, end - at, "uncertainty:\n  ok: false");
  stereo_ = (root_ / "stereo.yaml").string();
  WriteBytes(stereo_, text);
  ExtrinsicCalibrationResult extrinsic;
  extrinsic.left_from_cloud = LeftFromCloud();
  extrinsic.summary.usable = true;
  CovarianceReport& cov = extrinsic.summary.covariance;
  cov.ok = true;
  cov.message = "ok";
  for (const char* n : {"rx", "ry", "rz", "tx", "ty", "tz"}) {
    cov.names.push_back(std::string("left_from_cloud_") + n);
    cov.units.push_back(n[0] == 'r' ? "rad" : "m");
  }
  cov.values = Eigen::VectorXd::Zero(6);
  cov.covariance = 1e-8 * Eigen::MatrixXd::Identity(6, 6);
  const std::string with_covariance = (root_ / "extrinsic_cov.yaml").string();
  std::ofstream(with_covariance) << ExtrinsicCalibrationYaml(extrinsic, {}, {});
  const RunResult r = Colorize(cloud_, image_, with_covariance);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "sigma from left_from_cloud only"))
      << r.output;
  const PointCloud coloured = ReadPointCloud(out_);
  const ScalarField* flag = coloured.FindScalar("flag");
  const ScalarField* sigma = coloured.FindScalar("sigma");
  ASSERT_NE(flag, nullptr);
  ASSERT_NE(sigma, nullptr);
  size_t with_sigma = 0;
  for (size_t i = 0; i < coloured.size(); ++i) {
    if (flag->u8[i] == 0) with_sigma += std::isfinite(sigma->f32[i]) ? 1 : 0;
  }
  EXPECT_GT(with_sigma, 0u);
}

// ---- evaluate ----

TEST_F(ColourCli, EvaluateReferenceInMillimetres) {
  PointCloud mm = CornerCloud(kReferenceStepM);
  for (Eigen::Vector3f& p : mm.xyz) p *= 1000.0f;
  const std::string reference_mm = (root_ / "reference_mm.ply").string();
  WritePointCloud(reference_mm, mm);
  Expect(Evaluate(cloud_, reference_mm), kExitBadInput,
         {reference_mm, "'units'", "metres", "millimetres"});
}

TEST_F(ColourCli, EvaluateEmptyCloud) {
  const std::string empty = WriteEmptyCloud();
  Expect(Evaluate(empty, reference_), kExitBadInput,
         {empty, "'points'", "at least one point", "an empty cloud"});
}

TEST_F(ColourCli, EvaluateEmptyReference) {
  const std::string empty = WriteEmptyCloud();
  Expect(Evaluate(cloud_, empty), kExitBadInput,
         {empty, "'points'", "at least one point", "an empty cloud"});
}

TEST_F(ColourCli, EvaluateCorruptReference) {
  const std::string truncated = WriteTruncatedCloud(reference_);
  Expect(Evaluate(cloud_, truncated), kExitBadInput,
         {truncated, "'vertex data'", "file truncated"});
  const std::string bad = WriteBadHeaderCloud(reference_);
  Expect(Evaluate(cloud_, bad), kExitBadInput,
         {bad, "'format'", "binary_little_endian 2.0"});
}

TEST_F(ColourCli, EvaluateErrorPngWithoutCamera) {
  const std::string png = (root_ / "out" / "error.png").string();
  Expect(RunMmcal("evaluate", {"--cloud", cloud_, "--reference", reference_,
                               "--out", report_, "--error_png", png}),
         kExitBadFlags, {"--error_png", "--stereo", "--extrinsic"});
  EXPECT_FALSE(fs::exists(png));
}

// colorize, then evaluate its output (coloured points only) against the
// reference of the same surfaces.
TEST_F(ColourCli, EvaluateGoodRun) {
  const RunResult c = Colorize();
  ASSERT_EQ(c.exit_code, 0) << c.output;
  const RunResult r = Evaluate(out_, reference_);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "wrote " + report_)) << r.output;
  ASSERT_TRUE(fs::exists(report_));
  const YAML::Node report = YAML::LoadFile(report_);
  EXPECT_EQ(report["format"].as<std::string>(), "mmcal-evaluation");
  EXPECT_EQ(report["format_version"].as<int>(), 1);
  EXPECT_EQ(report["inputs"]["points_evaluated"].as<std::string>(),
            "coloured (flag 0)");
  EXPECT_EQ(report["registration"]["status"].as<std::string>(), "converged")
      << r.output;
  const int64_t points = report["points"].as<int64_t>();
  EXPECT_EQ(points, static_cast<int64_t>(ReadPointCloud(cloud_).size()));
  EXPECT_GE(report["evaluated"].as<double>(), kMinEvaluatedShare * points);
  EXPECT_EQ(report["outliers"].as<int64_t>(), 0);
  const double rmse_m = report["point_to_plane"]["rmse_m"].as<double>();
  EXPECT_LT(rmse_m, kIdenticalSceneRmseTolerance) << r.output;
  const YAML::Node t = report["ref_from_cloud"]["translation_m"];
  const YAML::Node w = report["ref_from_cloud"]["rotation_vector_rad"];
  ASSERT_TRUE(t.IsSequence() && t.size() == 3 && w.IsSequence() &&
              w.size() == 3)
      << report["ref_from_cloud"];
  const Eigen::Vector3d t_m(t[0].as<double>(), t[1].as<double>(),
                            t[2].as<double>());
  const Eigen::Vector3d w_rad(w[0].as<double>(), w[1].as<double>(),
                              w[2].as<double>());
  EXPECT_LT(t_m.norm(), kIdentityTranslationTolerance) << r.output;
  EXPECT_LT(w_rad.norm(), kIdentityRotationToleranceRad) << r.output;
}

}  // namespace
}  // namespace mmcal
