// RenderBoardImage through a strongly distorting lens: DetectTarget finds
// every corner of the rendered chessboard where the true camera model
// projects it (which checks the distortion inversion, the pixel convention
// and the anti-aliasing together), the render is reproducible from its seed,
// pixels beyond a lens's fold get the background, and the options are
// checked. The pinhole and AprilGrid paths are exercised by
// calib/camera/target_detector_test.cc.
#include "datasets/board_renderer.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "calib/camera/target_detector.h"

namespace mmcal {
namespace {

// Accuracy required of the detected corners against camera.Project of the
// true corner position.
constexpr double kDistortedChessboardRmsTolerancePx = 0.1;

// The paper's left camera with the monotonic lens of docs/method.md.
CameraIntrinsics DistortedCamera() {
  CameraIntrinsics camera;
  camera.width = 1280;
  camera.height = 720;
  camera.params = {755.7, 749.4,  671.3,   279.4, -0.25,
                   0.05,  0.0008, -0.0011, 0.0};
  return camera;
}

// The board's centre `distance_m` in front of the camera on the ray through
// image point `centre_uv`, facing the camera and tilted by `tilt_rad` about
// the axis `tilt_axis_in_cam`.
Rigid3d Pose(const TargetSpec& t, const CameraIntrinsics& camera,
             const Eigen::Vector2d& centre_uv, double distance_m,
             double tilt_rad, const Eigen::Vector3d& tilt_axis_in_cam) {
  const auto ray = camera.Unproject(centre_uv);
  EXPECT_TRUE(ray.has_value());
  const Eigen::Vector3d centre_in_cam =
      distance_m * Eigen::Vector3d(ray->x(), ray->y(), 1.0).normalized();
  const Eigen::Vector3d centre_in_board(0.5 * (t.cols - 1) * t.square_size_m,
                                        0.5 * (t.rows - 1) * t.square_size_m,
                                        0.0);
  const Eigen::Quaterniond q(
      Eigen::AngleAxisd(tilt_rad, tilt_axis_in_cam.normalized()));
  return Rigid3d(q, centre_in_cam - q * centre_in_board);
}

TEST(RenderBoardImage, DistortedChessboardIsDetectedAtTheTrueProjection) {
  const CameraIntrinsics camera = DistortedCamera();
  const TargetSpec target = TargetSpec::Chessboard(11, 15, 0.045);
  const Rigid3d cam_from_board =
      Pose(target, camera, {639.5, 359.5}, 1.0, 30.0 * M_PI / 180.0,
           Eigen::Vector3d(1.0, 1.0, 0.0));

  const auto start = std::chrono::steady_clock::now();
  const cv::Mat image = RenderBoardImage(target, camera, cam_from_board);
  const double render_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  std::printf("rendered %dx%d distorted chessboard in %.3f s\n", image.cols,
              image.rows, render_s);
  ASSERT_EQ(image.type(), CV_8UC1);
  ASSERT_EQ(image.cols, camera.width);
  ASSERT_EQ(image.rows, camera.height);

  const CornerObservations obs = DetectTarget(target, image);
  ASSERT_EQ(static_cast<int>(obs.size()), target.NumCorners());
  EXPECT_EQ(std::set<int>(obs.corner_ids.begin(), obs.corner_ids.end()).size(),
            obs.size());
  const std::vector<Eigen::Vector3d> points = target.CornerPointsInBoard();
  double sum2 = 0.0, max_px = 0.0, max_distortion_px = 0.0;
  for (size_t i = 0; i < obs.size(); ++i) {
    const Eigen::Vector3d p_in_cam =
        cam_from_board * points.at(obs.corner_ids[i]);
    const auto uv = camera.Project(p_in_cam);
    ASSERT_TRUE(uv.has_value());
    const double e = (obs.pixels[i] - *uv).norm();
    sum2 += e * e;
    max_px = std::max(max_px, e);
    // How far the lens moved this corner from its pinhole projection.
    const Eigen::Vector3d pinhole = camera.K() * (p_in_cam / p_in_cam.z());
    max_distortion_px =
        std::max(max_distortion_px, (pinhole.head<2>() - *uv).norm());
  }
  const double rms_px = std::sqrt(sum2 / obs.size());
  std::printf(
      "distorted chessboard 15x11: rms %.4f px, max %.4f px (the lens moves "
      "corners by up to %.1f px)\n",
      rms_px, max_px, max_distortion_px);
  EXPECT_LT(rms_px, kDistortedChessboardRmsTolerancePx);
  // The test means something only if the distortion is far above the
  // tolerance: a renderer that ignored it would fail.
  EXPECT_GT(max_distortion_px, 10.0);
}

TEST(RenderBoardImage, SameSeedSameBytes) {
  CameraIntrinsics camera = DistortedCamera();
  camera.width = 320;
  camera.height = 240;
  camera.params[2] = 159.5;
  camera.params[3] = 119.5;
  camera.params[0] = camera.params[1] = 300.0;
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.03);
  const Rigid3d pose =
      Pose(target, camera, {159.5, 119.5}, 0.6, 0.4, {0.3, 1.0, 0.0});
  BoardRenderOptions options;
  options.seed = 7;
  const cv::Mat a = RenderBoardImage(target, camera, pose, options);
  const cv::Mat b = RenderBoardImage(target, camera, pose, options);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  options.seed = 8;
  const cv::Mat c = RenderBoardImage(target, camera, pose, options);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
  // Without noise the seed does not matter.
  options.noise_sigma = 0.0;
  const cv::Mat d = RenderBoardImage(target, camera, pose, options);
  options.seed = 9;
  EXPECT_EQ(cv::norm(d, RenderBoardImage(target, camera, pose, options),
                     cv::NORM_INF),
            0.0);
}

// The paper's camera, whose own radial terms fold back inside the image,
// at a quarter of its resolution (same rays, fewer pixels, so the tests stay
// quick under the sanitizers), with tangential terms p1, p2.
CameraIntrinsics PaperCameraAtAQuarter(double p1, double p2) {
  CameraIntrinsics camera;
  camera.width = 320;
  camera.height = 180;
  camera.params = {755.7332 / 4,
                   749.3707 / 4,
                   (671.2745 + 0.5) / 4 - 0.5,
                   (279.3662 + 0.5) / 4 - 0.5,
                   -0.4739,
                   0.0894,
                   p1,
                   p2,
                   0.0};
  return camera;
}

// The paper's own radial terms fold back inside the image: its corner
// pixels have no ray and show the background, not a wrapped-around board.
TEST(RenderBoardImage, PixelsBeyondTheFoldAreBackground) {
  const CameraIntrinsics camera = PaperCameraAtAQuarter(0.0, 0.0);
  ASSERT_FALSE(camera.Unproject(Eigen::Vector2d(0.0, 179.0)).has_value());
  // A board far larger than the view, seen face-on; the principal point
  // looks at the inside of a square.
  const TargetSpec target = TargetSpec::Chessboard(40, 60, 0.05);
  const Rigid3d pose(Eigen::Quaterniond::Identity(),
                     Eigen::Vector3d(-1.51, -1.01, 0.8));
  BoardRenderOptions options;
  options.noise_sigma = 0.0;
  const cv::Mat image = RenderBoardImage(target, camera, pose, options);
  EXPECT_EQ(image.at<uint8_t>(179, 0), options.background);
  EXPECT_EQ(image.at<uint8_t>(179, 319), options.background);
  const int centre = image.at<uint8_t>(70, 167);
  EXPECT_TRUE(centre == options.black || centre == options.white) << centre;
  // Inside the fold every pixel sees the board: black, white or a mix.
  EXPECT_NE(image.at<uint8_t>(90, 160), options.background);
}

// The simulator renders every view of a camera through one LensRays with
// its corner grid computed up front: the images must be the bytes the
// per-image lens gives, through a folding lens too (corners beyond the fold
// stored as no ray).
TEST(RenderBoardImage, CornerGridGivesTheSameBytes) {
  const CameraIntrinsics camera = PaperCameraAtAQuarter(0.0005, -0.0007);
  ASSERT_FALSE(camera.Unproject(Eigen::Vector2d(0.0, 179.0)).has_value());
  const LensRays grid = LensRays::WithCornerGrid(camera, 2);
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.03);
  BoardRenderOptions options;
  options.seed = 11;
  int views_with_board = 0;
  for (const double tilt : {0.0, 0.5, -0.8}) {
    const Rigid3d pose =
        Pose(target, camera, {150.0, 95.0}, 0.5, tilt, {0.3, 1.0, 0.0});
    const cv::Mat direct = RenderBoardImage(target, camera, pose, options);
    const cv::Mat through_grid = RenderBoardImage(target, grid, pose, options);
    ASSERT_EQ(direct.size(), through_grid.size());
    EXPECT_EQ(cv::norm(direct, through_grid, cv::NORM_INF), 0.0) << tilt;
    double lo = 0, hi = 0;
    cv::minMaxLoc(direct, &lo, &hi);
    views_with_board += (hi - lo > 100.0);  // black and white squares seen
  }
  EXPECT_EQ(views_with_board, 3);
}

TEST(BoardRenderOptions, Check) {
  std::string why;
  EXPECT_TRUE(BoardRenderOptions{}.Check(&why)) << why;
  BoardRenderOptions o;
  o.supersampling = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("supersampling"), std::string::npos);
  o = BoardRenderOptions{};
  o.white = 300;
  EXPECT_FALSE(o.Check(&why));
  o = BoardRenderOptions{};
  o.noise_sigma = -1;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("noise_sigma"), std::string::npos);
  o = BoardRenderOptions{};
  o.first_tag_id = 587;
  EXPECT_FALSE(o.Check(nullptr));
}

// The print's jitter skipped away from the pattern's edges: at points drawn
// over the board and its surround (1 in 4 within 2 bounds of a lattice
// line, where the box test must fall through), the grey is the one the
// inversion of the jitter gives, for a chessboard and an AprilGrid, at the
// lab's 0.05 mm and at 0.5 mm.
TEST(PrintedAlbedo, SkippingTheInversionGivesTheSameGrey) {
  constexpr int kPoints = 200000;
  for (const TargetSpec& target : {TargetSpec::Chessboard(7, 9, 0.04),
                                   TargetSpec::AprilGrid(6, 6, 0.088, 0.3)}) {
    for (const double jitter_m : {0.00005, 0.0005}) {
      BoardRenderOptions options;
      options.print.position_jitter_m = jitter_m;
      options.print.scale_error = 0.001;
      options.print.jitter_seed = 3;
      const PrintedAlbedo albedo(target, options);
      const double pitch = target.type == TargetType::kChessboard
                               ? target.square_size_m
                               : target.tag_size_m / 8.0;
      std::mt19937 rng(11);
      std::uniform_real_distribution<double> over(-0.1, 0.7);
      std::uniform_int_distribution<int> line(-4, 90);
      std::uniform_real_distribution<double> near(-2.0, 2.0);
      int differ = 0;
      const double b = options.print.JitterBoundM();
      for (int k = 0; k < kPoints; ++k) {
        double x = over(rng), y = over(rng);
        if (k % 4 == 0) x = line(rng) * pitch + near(rng) * b;
        const double grey = albedo(x, y);
        differ += grey != albedo.ByInversion(x, y);
      }
      EXPECT_EQ(differ, 0) << TargetTypeName(target.type) << " jitter "
                           << jitter_m;
    }
  }
}

}  // namespace
}  // namespace mmcal
