// A measurement, not a test of a default (DISABLED_, run by hand): the
// default lab's board captures (configs/scenes/lab_static.yaml,
// configs/rig_paper.yaml, 30 pairs) rendered through the camera realism of
// datasets/camera_realism.h at a few plausible settings, detected as
// `mmcal calibrate-stereo` detects them (oblique search on) and calibrated
// by CalibrateStereo, printing per setting the detection error against the
// true (printed) corners and the calibration's RMS per point, to compare
// with the 0.1-0.3 px of real cameras (docs/dataset-format.md, "Camera
// realism", has the figures). MMCAL_REALISM_RIG=path runs the one setting
// of that rig file's camera_realism and board_print blocks instead.
//
//   build/tests/lab_realism_test --gtest_also_run_disabled_tests
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "calib/camera/target_detector.h"
#include "calib/core/parallel.h"
#include "datasets/board_renderer.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/scene_renderer.h"
#include "solvers/stereo_calibration.h"
#include "tests/default_lab.h"
#include "tests/lab_board_view.h"

namespace mmcal {
namespace {

struct Setting {
  std::string name;
  CameraRealism realism;
  BoardPrint print;
};

// The camera of the MYNT EYE D1000-50 as docs/dataset-format.md documents
// it (3.75 um pixels, f/2.0 assumed, focused at 1.5 m, lens blur 0.7 px
// growing to 1.2 px, photon noise of a 24,500 e well at 4x analog gain,
// 5 e read noise, vignetting to 0.7 at the corners, gamma 2.2, MJPG at
// quality 90).
CameraRealism Optics() {
  CameraRealism r;
  r.blur_sigma_centre_px = 0.7;
  r.blur_sigma_corner_px = 1.2;
  r.defocus = true;
  r.focus_distance_m = 1.5;
  r.f_number = 2.0;
  r.pixel_pitch_um = 3.75;
  r.sensor_noise = SensorNoiseModel::kPhoton;
  r.full_well_e = 24500.0;
  r.gain_dn_per_e = 4 * 255.0 / 24500.0;
  r.read_noise_e = 5.0;
  r.vignetting = VignettingModel::kPolynomial;
  r.vignetting_coefficients = {-0.3, 0.0, 0.0};
  r.gamma = 2.2;
  r.jpeg_quality = 90;
  return r;
}

std::vector<Setting> Settings() {
  if (const char* path = std::getenv("MMCAL_REALISM_RIG")) {
    const RigConfig rig = LoadRig(path);
    return {{path, rig.camera_realism, rig.board_print}};
  }
  std::vector<Setting> out;
  out.push_back({"today (every effect off)", {}, {}});
  out.push_back({"optics + sensor + JPEG", Optics(), {}});
  for (const double warp_m : {0.00025, 0.0005, 0.001}) {
    BoardPrint print;
    print.warp_x_m = print.warp_y_m = warp_m;
    print.scale_error = 0.001;
    char name[96];
    std::snprintf(name, sizeof(name),
                  "optics + sensor + JPEG, board sag %.1f mm, scale +0.1 %%",
                  2e3 * warp_m);
    out.push_back({name, Optics(), print});
  }
  return out;
}

TEST(LabRealism, DISABLED_StereoRmsPerPointOfRealisticCaptures) {
  const DefaultLab lab = LoadDefaultLab();
  const RigConfig& rig = lab.rig;
  const SceneConfig& scene = lab.scene;
  ASSERT_TRUE(scene.boards.has_value());
  const TargetSpec& target = scene.boards->target;
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(scene.world_from_cloud);
  const std::vector<Rigid3d> world_from_board = BoardPosesInWorld(scene, rig);
  const int pairs = static_cast<int>(world_from_board.size());
  const std::vector<LensRays> lenses = {
      LensRays::WithCornerGrid(rig.stereo.left, 2),
      LensRays::WithCornerGrid(rig.stereo.right, 2)};
  DetectorOptions detector;
  detector.chessboard_oblique_search = true;

  for (const Setting& setting : Settings()) {
    const std::vector<Eigen::Vector3d> nominal = target.CornerPointsInBoard();
    std::vector<StereoView> views(pairs);
    std::vector<double> sum_sq(pairs, 0.0);
    std::vector<int> corners(pairs, 0), missing(pairs, 0);
    ParallelFor(pairs, 2, [&](int i) {
      const Rigid3d left_from_board = left_from_world * world_from_board[i];
      views[i].name = "board_" + std::to_string(i);
      for (int side = 0; side < 2; ++side) {
        LabBoardView view = RenderLabBoardView(
            target, lenses[side], rig.stereo, left_from_board, i, side,
            setting.realism, setting.print, detector);
        const Rigid3d& cam_from_board = view.cam_from_board;
        CornerObservations& obs = view.corners;
        missing[i] += obs.empty();
        const CameraIntrinsics& camera = lenses[side].camera();
        for (size_t k = 0; k < obs.size(); ++k) {
          const auto uv = camera.Project(
              cam_from_board * view.printed_in_board[obs.corner_ids[k]]);
          if (!uv) continue;
          sum_sq[i] += (obs.pixels[k] - *uv).squaredNorm();
          ++corners[i];
        }
        (side ? views[i].right : views[i].left) = std::move(obs);
      }
    });
    double total_sq = 0.0;
    int total_corners = 0, total_missing = 0;
    for (int i = 0; i < pairs; ++i) {
      total_sq += sum_sq[i];
      total_corners += corners[i];
      total_missing += missing[i];
    }
    // The calibration models a flat board of the nominal size.
    const StereoCalibrationResult result = CalibrateStereo(
        nominal, views, rig.stereo.left.width, rig.stereo.left.height,
        rig.stereo.right.width, rig.stereo.right.height, {}, {});
    const StereoRig& truth = rig.stereo;
    std::printf(
        "%s: %d corners in %d images (%d without a board), detection RMS "
        "against the printed truth %.4f px; stereo %s, RMS per point %.4f px "
        "(left %.4f, right %.4f), %d corners rejected; fx error %.3f px, "
        "baseline error %.3f mm\n",
        setting.name.c_str(), total_corners, 2 * pairs, total_missing,
        std::sqrt(total_sq / std::max(total_corners, 1)),
        result.summary.usable ? "usable" : "NOT usable",
        result.summary.rms_reproj_px_per_point,
        result.summary.rms_reproj_px_per_point_left,
        result.summary.rms_reproj_px_per_point_right,
        result.summary.num_corners_rejected,
        result.rig.left.fx() - truth.left.fx(),
        1e3 * (result.rig.right_from_left.translation.norm() -
               truth.right_from_left.translation.norm()));
    std::fflush(stdout);
    EXPECT_TRUE(result.summary.usable) << setting.name;
  }
}

// The render cost of each effect alone (CPU time, the least of 5 runs: the
// machine is shared, and CPU time is less disturbed by the other work than
// wall time; one thread for the board image as the simulator renders it,
// two for the scene image), on the lab's first left board image and its
// left scene image.
TEST(LabRealism, DISABLED_RenderCostOfEachEffect) {
  const DefaultLab lab = LoadDefaultLab();
  const RigConfig& rig = lab.rig;
  const SceneConfig& scene = lab.scene;
  ASSERT_TRUE(scene.boards.has_value());
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(scene.world_from_cloud);
  const Rigid3d left_from_board =
      left_from_world * BoardPosesInWorld(scene, rig)[0];
  const LensRays lens = LensRays::WithCornerGrid(rig.stereo.left, 2);
  const CameraRealism all = Optics();
  std::vector<std::pair<std::string, CameraRealism>> effects;
  effects.push_back({"none (today)", {}});
  CameraRealism r;
  r.blur_sigma_centre_px = all.blur_sigma_centre_px;
  r.blur_sigma_corner_px = all.blur_sigma_corner_px;
  effects.push_back({"lens blur", r});
  r = {};
  r.defocus = true;
  effects.push_back({"defocus", r});
  r = {};
  r.sensor_noise = SensorNoiseModel::kPhoton;
  r.gain_dn_per_e = all.gain_dn_per_e;
  effects.push_back({"photon noise", r});
  r = {};
  r.vignetting = all.vignetting;
  r.vignetting_coefficients = all.vignetting_coefficients;
  effects.push_back({"vignetting", r});
  r = {};
  r.gamma = all.gamma;
  effects.push_back({"tone curve", r});
  r = {};
  r.jpeg_quality = all.jpeg_quality;
  effects.push_back({"JPEG", r});
  effects.push_back({"all of them", all});
  const auto least_s = [](const std::function<void()>& f) {
    std::vector<double> s;
    for (int k = 0; k < 5; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      f();
      s.push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
              .count());
    }
    return *std::min_element(s.begin(), s.end());
  };
  for (const auto& [name, realism] : effects) {
    BoardRenderOptions board;
    board.realism = realism;
    const double board_s = least_s([&] {
      RenderBoardImage(scene.boards->target, lens, left_from_board, board);
    });
    BoardRenderOptions warped = board;
    warped.print.warp_x_m = warped.print.warp_y_m = 0.0005;
    const double warped_s = least_s([&] {
      RenderBoardImage(scene.boards->target, lens, left_from_board, warped);
    });
    SceneRenderOptions scene_options;
    scene_options.realism = realism;
    scene_options.num_threads = 2;
    const double scene_s = least_s([&] {
      RenderSceneImage(scene.scene, rig.stereo.left, left_from_world,
                       scene_options);
    });
    std::printf(
        "%-14s CPU: board image %.3f s (with a warped print %.3f s), scene "
        "image %.3f s\n",
        name.c_str(), board_s, warped_s, scene_s);
  }
}

}  // namespace
}  // namespace mmcal
