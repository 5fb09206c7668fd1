// The board session of the default lab (configs/scenes/lab_static.yaml,
// configs/rig_paper.yaml): the generator's poses (datasets/board_poses.h)
// are inside the room, whole in both images, and found in both cameras by
// the detector as the stereo calibration step runs it (DetectorOptions'
// defaults, no oblique search), rendered as `mmcal simulate` renders them;
// it prints the image coverage (cells of a 4 x 4 and an 8 x 8 grid with a
// detected corner, per camera) and the depth range of the detected corners.
//
// It checks every image's corners against the truth (kMaxImageDetectionRmsPx)
// with the default rig, camera realism and print included
// (configs/rig_paper.yaml).
//
// DISABLED_ measurement (run by hand): every shipped scene with boards, with
// configs/rig_paper_clean.yaml and configs/rig_paper.yaml, its counts, its
// coverage and the stereo calibration of its detected views (RMS per point,
// per-parameter sigmas, error against the truth); MMCAL_OLD_BOARD_POSES=1
// measures the poses of the generator before board_poses.h
// (MakeSyntheticBoardViews, datasets/synthetic_boards.h), for comparison.
//
//   build/tests/lab_boards_test --gtest_also_run_disabled_tests
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/camera/target_detector.h"
#include "calib/core/parallel.h"
#include "datasets/board_poses.h"
#include "datasets/board_renderer.h"
#include "datasets/camera_realism.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/synthetic_boards.h"
#include "solvers/stereo_calibration.h"
#include "tests/lab_board_view.h"

namespace mmcal {
namespace {

const std::filesystem::path kConfigs =
    std::filesystem::path(MMCAL_SOURCE_DIR) / "configs";

// Acceptance on the default lab: at most one of the 30 views may be missed
// by a camera; no pose may meet the room.
constexpr int kMinViewsFoundByBoth = 29;
// The generator's own claim, checked from the truth: every pose's printed
// area inside both images by its margin and within its tilt.
constexpr int kMaxPosesWithAViewProblem = 0;
// Cells of a 4 x 4 and an 8 x 8 grid of each image holding a detected
// corner (measured: all of the 4 x 4, 94 / 91 % of the 8 x 8 left / right;
// the printed area's white margin and margin_px keep the outer corners 2
// squares and more from the border, and the table hides the lower right
// from far boards): all but one 4 x 4 cell and 85 % of the 8 x 8.
constexpr double kMinCoverage4x4 = 15.0 / 16;
constexpr double kMinCoverage8x8 = 0.85;
constexpr int kThreads = 2;

// Corner accuracy at the lab's noise: every image's detected corners
// against the true projections of the printed corners
// (PrintedCornerPointsInBoard through the true lens), RMS per point under
// this, for every view and camera of the default lab with
// configs/rig_paper.yaml (measured: docs/targets.md, "Accuracy per view at
// the lab's noise").
constexpr double kMaxImageDetectionRmsPx = 0.1;

// One image's detected corners against the truth.
struct ImageAccuracy {
  std::string image;          // "board_7 left"
  double view_angle_deg = 0;  // BoardViewAngleDeg: 0 faces the camera
  int corners = 0;
  double rms_px = 0, max_px = 0;
};

ImageAccuracy MeasureImage(const std::string& image,
                           const std::vector<Eigen::Vector3d>& printed,
                           const TargetSpec& target,
                           const CameraIntrinsics& camera,
                           const LabBoardView& view) {
  ImageAccuracy a;
  a.image = image;
  a.view_angle_deg = BoardViewAngleDeg(target, view.cam_from_board);
  double sum_sq = 0;
  for (size_t k = 0; k < view.corners.size(); ++k) {
    const auto uv = camera.Project(view.cam_from_board *
                                   printed[view.corners.corner_ids[k]]);
    if (!uv) continue;
    const double e = (view.corners.pixels[k] - *uv).norm();
    sum_sq += e * e;
    a.max_px = std::max(a.max_px, e);
    ++a.corners;
  }
  a.rms_px = a.corners > 0 ? std::sqrt(sum_sq / a.corners) : 0.0;
  return a;
}

// The worst images by RMS and the most foreshortened ones, a line each.
void PrintAccuracy(std::vector<ImageAccuracy> images, size_t count) {
  auto line = [](const ImageAccuracy& a) {
    std::printf(
        "    %s: %.1f deg from the line of sight, %d corners, RMS "
        "%.4f px, max %.4f px\n",
        a.image.c_str(), a.view_angle_deg, a.corners, a.rms_px, a.max_px);
  };
  count = std::min(count, images.size());
  std::sort(images.begin(), images.end(),
            [](const ImageAccuracy& a, const ImageAccuracy& b) {
              return a.rms_px > b.rms_px;
            });
  std::printf("  detection against the printed truth, worst images:\n");
  for (size_t k = 0; k < count; ++k) line(images[k]);
  std::sort(images.begin(), images.end(),
            [](const ImageAccuracy& a, const ImageAccuracy& b) {
              return a.view_angle_deg > b.view_angle_deg;
            });
  std::printf("  most foreshortened images:\n");
  for (size_t k = 0; k < count; ++k) line(images[k]);
  std::fflush(stdout);
}

struct SessionFigures {
  int views = 0;
  int found_left = 0, found_right = 0, found_both = 0;
  int poses_meeting_room = 0;
  std::vector<std::string> room_findings;
  std::vector<std::string> missed;  // "board_19 right: <why>"
  double coverage4[2] = {0, 0}, coverage8[2] = {0, 0};
  std::string empty4[2], empty8[2];           // the cells without a corner
  double min_depth_m = 1e9, max_depth_m = 0;  // detected corners, left z
  double min_distance_m = 1e9, max_distance_m = 0;  // board centres
  double max_view_angle_deg = 0;
  std::vector<StereoView> detected;
  std::vector<ImageAccuracy> accuracy;  // per image: view i, side at 2 i + side
  double seconds = 0;
};

std::vector<Rigid3d> OldGeneratorPoses(const SceneConfig& config,
                                       const RigConfig& rig) {
  const BoardPoseGenerator& g = *config.boards->generator;
  SyntheticBoardOptions options;
  options.num_views = g.count;
  options.min_distance_m = g.min_distance_m;
  options.max_distance_m = g.max_distance_m;
  options.max_tilt_deg = g.max_tilt_deg;
  options.max_roll_deg = g.max_roll_deg;
  options.corner_noise_px = 0.0;
  options.seed = g.seed;
  const SyntheticBoardData data = MakeSyntheticBoardViews(
      rig.stereo, config.boards->target.CornerPointsInBoard(), options);
  const Rigid3d world_from_left =
      config.world_from_cloud * Inverse(rig.left_from_cloud);
  std::vector<Rigid3d> out;
  for (const Rigid3d& left_from_board : data.left_from_board)
    out.push_back(world_from_left * left_from_board);
  return out;
}

// The share of a grid x grid division of the image with a detected corner;
// *empty (when not null) lists the cells without one as "(col,row)".
double Coverage(const StereoRig& stereo, const std::vector<StereoView>& views,
                bool right, int grid, std::string* empty = nullptr) {
  const CameraIntrinsics& camera = right ? stereo.right : stereo.left;
  std::vector<bool> hit(grid * grid, false);
  for (const StereoView& view : views) {
    const CornerObservations& obs = right ? view.right : view.left;
    for (const Eigen::Vector2d& uv : obs.pixels) {
      const int c = std::clamp(int(uv.x() / camera.width * grid), 0, grid - 1);
      const int r = std::clamp(int(uv.y() / camera.height * grid), 0, grid - 1);
      hit[r * grid + c] = true;
    }
  }
  for (int k = 0; empty && k < grid * grid; ++k) {
    if (!hit[k]) {
      *empty += " (" + std::to_string(k % grid) + "," +
                std::to_string(k / grid) + ")";
    }
  }
  return double(std::count(hit.begin(), hit.end(), true)) / (grid * grid);
}

// Renders the board pairs as SimulateDataset does (the rig's realism and
// print, one seed an image) and detects them with `detector`.
SessionFigures MeasureSession(const SceneConfig& config, const RigConfig& rig,
                              const std::vector<Rigid3d>& world_from_board,
                              const DetectorOptions& detector) {
  const auto start = std::chrono::steady_clock::now();
  const TargetSpec& target = config.boards->target;
  const std::vector<Eigen::Vector3d> corners = target.CornerPointsInBoard();
  Eigen::Vector3d centre_in_board = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& c : corners)
    centre_in_board += c / corners.size();
  SessionFigures f;
  f.views = static_cast<int>(world_from_board.size());
  f.room_findings = ValidateBoardPoses(config.scene, target, world_from_board);
  for (size_t i = 0; i < world_from_board.size(); ++i) {
    f.poses_meeting_room +=
        !ValidateBoardPoses(config.scene, target, {world_from_board[i]})
             .empty();
  }
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(config.world_from_cloud);
  const std::vector<LensRays> lenses = {
      LensRays::WithCornerGrid(rig.stereo.left, kThreads),
      LensRays::WithCornerGrid(rig.stereo.right, kThreads)};
  std::vector<StereoView> views(f.views);
  std::vector<std::string> why(2 * f.views);
  f.accuracy.resize(2 * f.views);
  ParallelFor(f.views, kThreads, [&](int i) {
    const Rigid3d left_from_board = left_from_world * world_from_board[i];
    views[i].name = "board_" + std::to_string(i);
    for (int side = 0; side < 2; ++side) {
      LabBoardView view = RenderLabBoardView(
          target, lenses[side], rig.stereo, left_from_board, i, side,
          rig.camera_realism, rig.board_print, detector);
      const Rigid3d& cam_from_board = view.cam_from_board;
      f.accuracy[2 * i + side] = MeasureImage(
          views[i].name + (side ? " right" : " left"), view.printed_in_board,
          target, lenses[side].camera(), view);
      CornerObservations& obs = view.corners;
      if (obs.size() != corners.size()) {
        const std::string problem = BoardViewProblem(
            target, lenses[side].camera(), cam_from_board, 0.0, 90.0);
        why[2 * i + side] =
            views[i].name + (side ? " right" : " left") + ": " +
            std::to_string(obs.size()) + " corners found; " +
            (problem.empty() ? "whole in the image" : problem) + ", seen at " +
            std::to_string(BoardViewAngleDeg(target, cam_from_board)) +
            " deg from the line of sight";
      }
      (side ? views[i].right : views[i].left) = std::move(obs);
    }
  });
  for (int i = 0; i < f.views; ++i) {
    const Rigid3d left_from_board = left_from_world * world_from_board[i];
    for (int side = 0; side < 2; ++side) {
      if (!why[2 * i + side].empty()) f.missed.push_back(why[2 * i + side]);
      f.max_view_angle_deg =
          std::max(f.max_view_angle_deg,
                   BoardViewAngleDeg(target, side ? rig.stereo.right_from_left *
                                                        left_from_board
                                                  : left_from_board));
    }
    const bool l = !views[i].left.empty(), r = !views[i].right.empty();
    f.found_left += l;
    f.found_right += r;
    f.found_both += l && r;
    const double d = (left_from_board * centre_in_board).norm();
    f.min_distance_m = std::min(f.min_distance_m, d);
    f.max_distance_m = std::max(f.max_distance_m, d);
    for (int id : views[i].left.corner_ids) {
      const double z = (left_from_board * corners[id]).z();
      f.min_depth_m = std::min(f.min_depth_m, z);
      f.max_depth_m = std::max(f.max_depth_m, z);
    }
  }
  for (int side = 0; side < 2; ++side) {
    f.coverage4[side] = Coverage(rig.stereo, views, side, 4, &f.empty4[side]);
    f.coverage8[side] = Coverage(rig.stereo, views, side, 8, &f.empty8[side]);
  }
  f.detected = std::move(views);
  f.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  return f;
}

void Print(const std::string& name, const SessionFigures& f) {
  std::printf(
      "%s: %d views; found by both %d, left %d, right %d; %d poses meet the "
      "room (%zu findings); coverage 4x4 %.3f / %.3f, 8x8 %.3f / %.3f "
      "(left / right); detected corners at depths %.3f-%.3f m, board "
      "centres %.3f-%.3f m from the left camera; largest view angle %.1f "
      "deg; %.1f s\n",
      name.c_str(), f.views, f.found_both, f.found_left, f.found_right,
      f.poses_meeting_room, f.room_findings.size(), f.coverage4[0],
      f.coverage4[1], f.coverage8[0], f.coverage8[1], f.min_depth_m,
      f.max_depth_m, f.min_distance_m, f.max_distance_m, f.max_view_angle_deg,
      f.seconds);
  for (int side = 0; side < 2; ++side) {
    if (!f.empty4[side].empty()) {
      std::printf("  4x4 cells (col,row) without a corner, %s:%s\n",
                  side ? "right" : "left", f.empty4[side].c_str());
    }
    if (!f.empty8[side].empty()) {
      std::printf("  8x8 cells (col,row) without a corner, %s:%s\n",
                  side ? "right" : "left", f.empty8[side].c_str());
    }
  }
  for (const std::string& m : f.missed) std::printf("  missed %s\n", m.c_str());
  PrintAccuracy(f.accuracy, 3);
}

TEST(LabBoards, DefaultLabPosesInsideTheRoomAndFoundByBothCameras) {
  const RigConfig rig = LoadRig((kConfigs / "rig_paper.yaml").string());
  const SceneConfig scene =
      LoadSceneConfig((kConfigs / "scenes" / "lab_static.yaml").string(), rig);
  ASSERT_TRUE(scene.boards && scene.boards->generator);
  const std::vector<Rigid3d> world_from_board = BoardPosesInWorld(scene, rig);
  ASSERT_EQ(static_cast<int>(world_from_board.size()),
            scene.boards->generator->count);
  EXPECT_EQ(world_from_board.size(), 30u);
  const BoardPoseGenerator& g = *scene.boards->generator;
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(scene.world_from_cloud);
  int poses_with_problem = 0;
  for (size_t i = 0; i < world_from_board.size(); ++i) {
    const Rigid3d left_from_board = left_from_world * world_from_board[i];
    for (int side = 0; side < 2; ++side) {
      const std::string problem = BoardViewProblem(
          scene.boards->target, side ? rig.stereo.right : rig.stereo.left,
          side ? rig.stereo.right_from_left * left_from_board : left_from_board,
          g.margin_px, g.max_tilt_deg);
      poses_with_problem += !problem.empty();
      EXPECT_EQ(problem, "") << "pose " << i << (side ? " right" : " left");
    }
  }
  EXPECT_LE(poses_with_problem, kMaxPosesWithAViewProblem);

  const SessionFigures f =
      MeasureSession(scene, rig, world_from_board, DetectorOptions());
  Print("lab_static + rig_paper", f);
  EXPECT_TRUE(f.room_findings.empty())
      << f.room_findings.size()
      << " findings, the first: " << f.room_findings.front();
  EXPECT_GE(f.found_both, kMinViewsFoundByBoth);
  for (int side = 0; side < 2; ++side) {
    EXPECT_GE(f.coverage4[side], kMinCoverage4x4) << (side ? "right" : "left");
    EXPECT_GE(f.coverage8[side], kMinCoverage8x8) << (side ? "right" : "left");
  }
  double worst_rms_px = 0;
  for (const ImageAccuracy& a : f.accuracy) {
    EXPECT_LT(a.rms_px, kMaxImageDetectionRmsPx) << a.image;
    worst_rms_px = std::max(worst_rms_px, a.rms_px);
  }
  RecordProperty("views_found_by_both", f.found_both);
  RecordProperty("worst_image_detection_rms_px", std::to_string(worst_rms_px));
}

void PrintCalibration(const StereoRig& truth,
                      const std::vector<Eigen::Vector3d>& corners,
                      const std::vector<StereoView>& views) {
  const StereoCalibrationResult result =
      CalibrateStereo(corners, views, truth.left.width, truth.left.height,
                      truth.right.width, truth.right.height, {}, {});
  const StereoRig& est = result.rig;
  std::printf(
      "  stereo %s: RMS %.4f px per point, %d views both; errors fx %.3f / "
      "%.3f, fy %.3f / %.3f, cx %.3f / %.3f, cy %.3f / %.3f px, k1 %.5f / "
      "%.5f, baseline %.4f mm, rotation %.4f deg\n",
      result.summary.usable ? "usable" : "NOT usable",
      result.summary.rms_reproj_px_per_point, result.summary.num_views_both,
      est.left.fx() - truth.left.fx(), est.right.fx() - truth.right.fx(),
      est.left.fy() - truth.left.fy(), est.right.fy() - truth.right.fy(),
      est.left.cx() - truth.left.cx(), est.right.cx() - truth.right.cx(),
      est.left.cy() - truth.left.cy(), est.right.cy() - truth.right.cy(),
      est.left.params[4] - truth.left.params[4],
      est.right.params[4] - truth.right.params[4],
      1e3 * (est.right_from_left.translation.norm() -
             truth.right_from_left.translation.norm()),
      RotationAngleBetween(est.right_from_left.rotation,
                           truth.right_from_left.rotation) *
          180 / M_PI);
  const CovarianceReport& cov = result.summary.covariance;
  if (cov.ok) {
    const Eigen::VectorXd sigmas = cov.Sigmas();
    std::printf("  sigmas:");
    for (size_t k = 0; k < cov.names.size(); ++k) {
      std::printf(" %s %.4g%s", cov.names[k].c_str(), sigmas[k],
                  cov.units[k] == "m" ? " m" : "");
    }
    std::printf("\n");
  }
  std::fflush(stdout);
}

TEST(LabBoards, DISABLED_EveryScene) {
  const bool old = std::getenv("MMCAL_OLD_BOARD_POSES") != nullptr;
  for (const char* rig_name : {"rig_paper_clean.yaml", "rig_paper.yaml"}) {
    const RigConfig rig = LoadRig((kConfigs / rig_name).string());
    for (const auto& entry :
         std::filesystem::directory_iterator(kConfigs / "scenes")) {
      const SceneConfig scene = LoadSceneConfig(entry.path().string(), rig);
      if (!scene.boards || !scene.boards->generator) continue;
      const std::vector<Rigid3d> poses =
          old ? OldGeneratorPoses(scene, rig) : BoardPosesInWorld(scene, rig);
      const std::vector<Eigen::Vector3d> corners =
          scene.boards->target.CornerPointsInBoard();
      for (const bool oblique : {false, true}) {
        DetectorOptions detector;
        detector.chessboard_oblique_search = oblique;
        const SessionFigures f = MeasureSession(scene, rig, poses, detector);
        Print(entry.path().filename().string() + " + " + rig_name +
                  (old ? " (old poses)" : "") +
                  (oblique ? ", oblique search" : ""),
              f);
        PrintCalibration(rig.stereo, corners, f.detected);
      }
    }
  }
}

}  // namespace
}  // namespace mmcal
