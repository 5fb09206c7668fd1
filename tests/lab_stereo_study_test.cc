// DISABLED_ measurement (run by hand): the stereo calibration's honesty on
// the board session of the default lab over seeded captures. For each seed
// the 30 held poses (datasets/board_poses.h) are rendered with the rig's
// camera realism and board print (each view's own flex,
// tests/lab_board_view.h), detected as the stereo stage detects them, and
// calibrated with the default options and the target's print scale sigma
// (as the stereo stage calibrates); the errors against the rig's truth
// give the NEES of right_from_left (6 dof), of each camera's (fx, fy, cx,
// cy) and of each camera's (k1, k2, p1, p2), and the baseline's error over
// its sigma. It prints every seed and the means beside the chi-square 95 %
// band of a mean over that many seeds.
//
//   MMCAL_STUDY_SEEDS=30 MMCAL_STUDY_RIG=configs/rig_paper.yaml
//     build/tests/lab_stereo_study_test --gtest_also_run_disabled_tests
//
// MMCAL_STUDY_VIEW_ROBUST=0 turns StereoCalibrationOptions::
// view_robust_covariance off; MMCAL_STUDY_FIRST_SEED (default 1).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/core/chi_square.h"
#include "calib/core/parallel.h"
#include "datasets/board_poses.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "solvers/stereo_calibration.h"
#include "tests/lab_board_view.h"

namespace mmcal {
namespace {

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : fallback;
}

double Nees(const Eigen::VectorXd& e, const Eigen::MatrixXd& c) {
  return e.dot(c.ldlt().solve(e));
}

TEST(LabStereoStudy, DISABLED_SeedStudy) {
  const std::filesystem::path root(MMCAL_SOURCE_DIR);
  const char* rig_env = std::getenv("MMCAL_STUDY_RIG");
  const RigConfig rig =
      LoadRig(rig_env ? std::string(rig_env)
                      : (root / "configs/rig_paper.yaml").string());
  const SceneConfig scene =
      LoadSceneConfig((root / "configs/scenes/lab_static.yaml").string());
  ASSERT_TRUE(scene.boards.has_value());
  const TargetSpec& target = scene.boards->target;
  const std::vector<Rigid3d> world_from_board = BoardPosesInWorld(scene, rig);
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(scene.world_from_cloud);
  const std::vector<LensRays> lenses = {
      LensRays::WithCornerGrid(rig.stereo.left, 2),
      LensRays::WithCornerGrid(rig.stereo.right, 2)};
  const int seeds = EnvInt("MMCAL_STUDY_SEEDS", 30);
  const int first = EnvInt("MMCAL_STUDY_FIRST_SEED", 1);
  StereoCalibrationOptions options;
  options.view_robust_covariance = EnvInt("MMCAL_STUDY_VIEW_ROBUST", 1) != 0;
  // As the stereo stage: the target's print scale sigma (docs/targets.md).
  StereoCalibrationConfig config;
  config.board_scale_sigma = target.scale_sigma;
  const int n = static_cast<int>(world_from_board.size());
  double sum_rig = 0, sum_k[2] = {0, 0}, sum_d[2] = {0, 0}, sum_b2 = 0;
  int solved = 0;
  std::printf(
      "seed  RMS px  flex mm  NEES rig(6)  K left/right(4)  dist "
      "left/right(4)  baseline err/sigma  fx err/sigma\n");
  for (int seed = first; seed < first + seeds; ++seed) {
    std::vector<StereoView> views(n);
    ParallelFor(n, 2, [&](int i) {
      views[i].name = "board_" + std::to_string(i);
      for (int side = 0; side < 2; ++side) {
        LabBoardView view = RenderLabBoardView(
            target, lenses[side], rig.stereo,
            left_from_world * world_from_board[i], i, side, rig.camera_realism,
            rig.board_print, DetectorOptions(), static_cast<uint64_t>(seed));
        (side ? views[i].right : views[i].left) = std::move(view.corners);
      }
    });
    const StereoCalibrationResult r = CalibrateStereo(
        target.CornerPointsInBoard(), views, rig.stereo.left.width,
        rig.stereo.left.height, rig.stereo.right.width, rig.stereo.right.height,
        config, options);
    if (!r.summary.usable || !r.summary.covariance.ok) {
      std::printf("%4d  not usable: %s\n", seed, r.summary.message.c_str());
      continue;
    }
    ++solved;
    const CovarianceReport& cov = r.summary.covariance;
    const int r0 = cov.IndexOf("right_from_left_rx");
    const Eigen::Matrix<double, 6, 1> e_rig =
        LeftTangentError(r.rig.right_from_left, rig.stereo.right_from_left);
    const double nees_rig = Nees(e_rig, cov.covariance.block<6, 6>(r0, r0));
    double nees_k[2], nees_d[2];
    for (int side = 0; side < 2; ++side) {
      const CameraIntrinsics& est = side ? r.rig.right : r.rig.left;
      const CameraIntrinsics& tru = side ? rig.stereo.right : rig.stereo.left;
      const std::string prefix = side ? "right_" : "left_";
      for (int part = 0; part < 2; ++part) {
        const int i0 = cov.IndexOf(prefix + (part ? "k1" : "fx"));
        Eigen::Vector4d e;
        for (int k = 0; k < 4; ++k)
          e(k) = est.params[4 * part + k] - tru.params[4 * part + k];
        (part ? nees_d : nees_k)[side] =
            Nees(e, cov.covariance.block<4, 4>(i0, i0));
      }
    }
    const Eigen::Vector3d t = r.rig.right_from_left.translation;
    const Eigen::Vector3d u = t.normalized();
    const double b_sigma =
        std::sqrt(u.dot(cov.covariance.block<3, 3>(r0 + 3, r0 + 3) * u));
    const double b_z =
        (t.norm() - rig.stereo.right_from_left.translation.norm()) / b_sigma;
    const int fx = cov.IndexOf("left_fx");
    const double fx_z = (r.rig.left.fx() - rig.stereo.left.fx()) /
                        std::sqrt(cov.covariance(fx, fx));
    sum_rig += nees_rig;
    sum_b2 += b_z * b_z;
    for (int side = 0; side < 2; ++side) {
      sum_k[side] += nees_k[side];
      sum_d[side] += nees_d[side];
    }
    std::printf(
        "%4d  %.4f  %6.2f  %10.2f  %6.2f / %6.2f  %6.2f / %6.2f  %+8.2f  "
        "%+8.2f\n",
        seed, r.summary.rms_reproj_px_per_point,
        1e3 * r.summary.shared_errors.board_flex_sigma_m, nees_rig, nees_k[0],
        nees_k[1], nees_d[0], nees_d[1], b_z, fx_z);
    std::fflush(stdout);
  }
  ASSERT_GT(solved, 1);
  const auto band6 = MeanNeesBand95(solved, 6);
  const auto band4 = MeanNeesBand95(solved, 4);
  const auto band1 = MeanNeesBand95(solved, 1);
  std::printf(
      "mean over %d seeds: NEES rig %.2f (band %.2f..%.2f); K left %.2f, "
      "right %.2f; distortion left %.2f, right %.2f (band %.2f..%.2f); "
      "baseline (err/sigma)^2 %.2f (band %.2f..%.2f)\n",
      solved, sum_rig / solved, band6.first, band6.second, sum_k[0] / solved,
      sum_k[1] / solved, sum_d[0] / solved, sum_d[1] / solved, band4.first,
      band4.second, sum_b2 / solved, band1.first, band1.second);
}

}  // namespace
}  // namespace mmcal
