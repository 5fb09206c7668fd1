// The renderer agrees with the camera model (docs/method.md, "Targets"):
// the board captures of the default lab (configs/scenes/lab_static.yaml,
// configs/rig_paper.yaml), rendered through the TRUE lenses, give detected
// corners at the true projections (RMS under 0.1 px), and the stereo
// calibration of those images recovers the truth within the stereo
// tolerances (docs/stereo-calibration.md). The detector runs with its oblique
// search on, as it did for the earlier poses (9 of their 60 images needed it,
// docs/targets.md); the held poses (datasets/board_poses.h, at most 40 deg
// from the line of sight, whole in both images) need it for none.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "calib/camera/target_detector.h"
#include "datasets/board_renderer.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "solvers/stereo_calibration.h"
#include "tests/default_lab.h"

namespace mmcal {
namespace {

constexpr double kDetectionRmsTolerancePx = 0.1;
// Every one of the 60 images shows the board's whole printed area (4 px from
// the border or more) and is found.
constexpr int kMaxImagesWithoutBoard = 0;
// Corners the detector's own checks may drop (DetectionReport): none are
// on the clean renders; allow 1 %.
constexpr double kMaxRejectedCornerFraction = 0.01;
constexpr double kFocalTolerancePx = 0.5;
constexpr double kPrincipalPointTolerancePx = 1.0;
constexpr double kBaselineToleranceM = 0.2e-3;
constexpr double kRotationToleranceDeg = 0.02;
// The rejection on clean renders (outlier_floor_px, docs/stereo-calibration.md,
// "Rejection floor"): no corner rejected (131 of 3240 without the floor,
// whose sigma0 of 0.0045 px per coordinate puts the k-sigma threshold at
// 0.018 px); a corner moved by kGrossOutlierPx in each of kMovedCorners
// images is rejected, and nothing else.
constexpr int kMaxCleanCornersRejected = 0;
constexpr double kGrossOutlierPx = 3.0;
constexpr int kMovedCorners = 4;

TEST(LabStereo, RenderedBoardCapturesCalibrateTheTrueRig) {
  const DefaultLab lab = LoadDefaultLab();
  const RigConfig& rig = lab.rig;
  const SceneConfig& scene = lab.scene;
  ASSERT_TRUE(scene.boards.has_value());
  const TargetSpec& target = scene.boards->target;
  const std::vector<Eigen::Vector3d> corners = target.CornerPointsInBoard();
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(scene.world_from_cloud);
  const std::vector<Rigid3d> world_from_board = BoardPosesInWorld(scene, rig);
  ASSERT_GE(world_from_board.size(), 25u);

  DetectorOptions detector;
  detector.chessboard_oblique_search = true;
  std::vector<StereoView> views;
  std::vector<std::pair<double, std::string>> worst_views;
  double sum_sq_px = 0.0, max_error_px = 0.0;
  int n_corners = 0, images_without_board = 0, oblique_images = 0,
      rejected_corners = 0;
  for (size_t i = 0; i < world_from_board.size(); ++i) {
    const Rigid3d left_from_board = left_from_world * world_from_board[i];
    StereoView view;
    view.name = "board_" + std::to_string(i);
    for (int side = 0; side < 2; ++side) {
      const CameraIntrinsics& camera =
          side ? rig.stereo.right : rig.stereo.left;
      const Rigid3d cam_from_board =
          side ? rig.stereo.right_from_left * left_from_board : left_from_board;
      BoardRenderOptions render;
      render.seed = static_cast<uint32_t>(2 * i + side + 1);
      const cv::Mat image =
          RenderBoardImage(target, camera, cam_from_board, render);
      DetectionReport report;
      CornerObservations obs = DetectTarget(target, image, detector, &report);
      images_without_board += obs.empty();
      oblique_images += report.oblique_search_used;
      rejected_corners += report.RejectedCorners();
      double view_sq = 0;
      for (size_t k = 0; k < obs.size(); ++k) {
        const auto uv0 =
            camera.Project(cam_from_board * corners[obs.corner_ids[k]]);
        view_sq += (obs.pixels[k] - *uv0).squaredNorm();
      }
      if (!obs.empty()) {
        worst_views.emplace_back(std::sqrt(view_sq / obs.size()),
                                 view.name + (side ? "/right" : "/left"));
      }
      for (size_t k = 0; k < obs.size(); ++k) {
        const auto uv =
            camera.Project(cam_from_board * corners[obs.corner_ids[k]]);
        ASSERT_TRUE(uv.has_value());
        sum_sq_px += (obs.pixels[k] - *uv).squaredNorm();
        max_error_px = std::max(max_error_px, (obs.pixels[k] - *uv).norm());
        ++n_corners;
      }
      (side ? view.right : view.left) = std::move(obs);
    }
    views.push_back(std::move(view));
  }
  ASSERT_GT(n_corners, 0);
  const double rms_px = std::sqrt(sum_sq_px / n_corners);
  std::printf(
      "lab board captures: %zu pairs, %d corners detected, RMS against "
      "the true projections %.4f px, max %.4f px; %d images without a "
      "board, %d found by the oblique search, %d corners dropped by the "
      "detector's checks\n",
      views.size(), n_corners, rms_px, max_error_px, images_without_board,
      oblique_images, rejected_corners);
  std::sort(worst_views.rbegin(), worst_views.rend());
  for (size_t k = 0; k < std::min<size_t>(3, worst_views.size()); ++k) {
    std::printf("  worst view %s: RMS %.3f px\n", worst_views[k].second.c_str(),
                worst_views[k].first);
  }
  // Measured 0.0160 px (0.017 px on the earlier poses; 0.134 px with the
  // earlier cornerSubPix refinement, 9 images without a board); the worst views
  // are the most foreshortened ones and those whose edges run within ~1 deg of
  // a pixel axis, where the renderer's regular 4 x 4 sampling quantises edge
  // positions to 1/4 px.
  EXPECT_LT(rms_px, kDetectionRmsTolerancePx);
  EXPECT_LE(images_without_board, kMaxImagesWithoutBoard);
  EXPECT_LE(rejected_corners,
            kMaxRejectedCornerFraction * (n_corners + rejected_corners));
  RecordProperty("detection_rms_px", std::to_string(rms_px));
  RecordProperty("detection_rms_tolerance_px",
                 std::to_string(kDetectionRmsTolerancePx));
  RecordProperty("detector_rejected_corners", rejected_corners);

  const StereoCalibrationResult result = CalibrateStereo(
      corners, views, rig.stereo.left.width, rig.stereo.left.height,
      rig.stereo.right.width, rig.stereo.right.height, {}, {});
  ASSERT_TRUE(result.summary.usable) << result.summary.message;
  EXPECT_LE(result.summary.num_corners_rejected, kMaxCleanCornersRejected);
  RecordProperty("clean_corners_rejected", result.summary.num_corners_rejected);
  const StereoRig& truth = rig.stereo;
  for (auto [est, tru] : {std::pair{&result.rig.left, &truth.left},
                          std::pair{&result.rig.right, &truth.right}}) {
    EXPECT_NEAR(est->fx(), tru->fx(), kFocalTolerancePx);
    EXPECT_NEAR(est->fy(), tru->fy(), kFocalTolerancePx);
    EXPECT_NEAR(est->cx(), tru->cx(), kPrincipalPointTolerancePx);
    EXPECT_NEAR(est->cy(), tru->cy(), kPrincipalPointTolerancePx);
  }
  const double baseline_error_m =
      result.rig.right_from_left.translation.norm() -
      truth.right_from_left.translation.norm();
  const double rotation_error_deg =
      RotationAngleBetween(result.rig.right_from_left.rotation,
                           truth.right_from_left.rotation) *
      180.0 / M_PI;
  EXPECT_LT(std::abs(baseline_error_m), kBaselineToleranceM);
  EXPECT_LT(rotation_error_deg, kRotationToleranceDeg);
  std::printf(
      "calibrated from the rendered images: fx errors %.3f / %.3f px, "
      "fy errors %.3f / %.3f px, cx errors %.3f / %.3f px, cy errors "
      "%.3f / %.3f px (left / right), baseline error %.4f mm, rotation "
      "error %.4f deg, RMS %.4f px per point\n",
      result.rig.left.fx() - truth.left.fx(),
      result.rig.right.fx() - truth.right.fx(),
      result.rig.left.fy() - truth.left.fy(),
      result.rig.right.fy() - truth.right.fy(),
      result.rig.left.cx() - truth.left.cx(),
      result.rig.right.cx() - truth.right.cx(),
      result.rig.left.cy() - truth.left.cy(),
      result.rig.right.cy() - truth.right.cy(), 1e3 * baseline_error_m,
      rotation_error_deg, result.summary.rms_reproj_px_per_point);

  // Gross outliers among the clean corners: one corner of kMovedCorners
  // images (left and right alternately, spread over the views and the
  // board) moved by kGrossOutlierPx along a diagonal.
  std::vector<StereoView> moved_views = views;
  std::set<std::tuple<int, bool, int>> moved;
  for (int m = 0; m < kMovedCorners; ++m) {
    const int v = (7 * m + 3) % static_cast<int>(views.size());
    const bool right = m % 2 == 1;
    CornerObservations& obs =
        right ? moved_views[v].right : moved_views[v].left;
    ASSERT_FALSE(obs.empty());
    const int k = (13 * m + 5) % static_cast<int>(obs.size());
    obs.pixels[k] += kGrossOutlierPx * Eigen::Vector2d(1, -1).normalized();
    moved.insert({v, right, k});
  }
  StereoCalibrationOptions solver;
  solver.compute_covariance = false;
  const StereoCalibrationResult with_outliers = CalibrateStereo(
      corners, moved_views, rig.stereo.left.width, rig.stereo.left.height,
      rig.stereo.right.width, rig.stereo.right.height, {}, solver);
  ASSERT_TRUE(with_outliers.summary.usable) << with_outliers.summary.message;
  std::set<std::tuple<int, bool, int>> rejected;
  for (const RejectedCorner& r : with_outliers.summary.rejected)
    rejected.insert({r.view, r.right, r.index});
  EXPECT_EQ(rejected, moved);
  std::printf("%zu corners moved by %.0f px: %zu rejected, %zu of them moved\n",
              moved.size(), kGrossOutlierPx, rejected.size(),
              static_cast<size_t>(std::count_if(
                  rejected.begin(), rejected.end(),
                  [&](const auto& r) { return moved.count(r) > 0; })));
}

}  // namespace
}  // namespace mmcal
