// The lidar-camera extrinsic on the synthetic lab, end to end
// (docs/extrinsic-calibration.md, "Figures on the synthetic lab"): the
// default lab (configs/scenes/lab_static.yaml: 8 balls of
// radius 20 mm on the corner walls at 1-2.5 m; configs/rig_paper.yaml) is
// simulated with Hokuyo noise and 4 scans a stop; the axis offset is
// calibrated by mmcal (solvers/axis_calibration.h) and the cloud built under
// it; the balls are found in the cloud and in the rendered scene pair,
// matched without labels, Horn initialises, and the full problem is solved
// (solvers/extrinsic_pipeline.h). The stereo pair is the true one (its own
// calibration is tested elsewhere; `mmcal demo` chains the calibrated one).
//
// Asserted: translation within kMaxTranslationErrorM and rotation within
// kMaxRotationErrorRad of the truth, and each of the 6 components within
// kMaxSigmas reported sigmas. Printed beside it: Horn alone, the balls-only
// refinement, the per-ball lidar centre errors and the Horn alignment RMS
// (the paper reports 26.5 mm for its manual alignment). Label "system".
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "calib/lidar/lidar_cloud.h"
#include "datasets/dataset_io.h"
#include "datasets/simulate.h"
#include "datasets/truth.h"
#include "solvers/axis_calibration.h"
#include "solvers/extrinsic_pipeline.h"
#include "tests/chi_square.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

constexpr double kDeg = M_PI / 180.0;
// The extrinsic's targets (docs/method.md, "Targets").
constexpr double kMaxTranslationErrorM = 0.003;
constexpr double kMaxRotationErrorRad = 0.1 * kDeg;
constexpr double kMaxSigmas = 3.0;
constexpr uint64_t kSeed = 11;
constexpr int kScansPerStop = 4;

struct Lab {
  fs::path dir;
  DatasetTruth truth;
  Sweep sweep;
  LidarCloud cloud;
  cv::Mat left, right;
  BallTape tape;
};

Lab* MakeLab(uint64_t seed) {
  {
    auto* l = new Lab;
    l->dir = fs::temp_directory_path() /
             ("mmcal_extrinsic_lab_" + std::to_string(::getpid()) + "_" +
              std::to_string(seed));
    fs::remove_all(l->dir);
    SimulateOptions o;
    const std::string root = MMCAL_SOURCE_DIR;
    o.scene_path = root + "/configs/scenes/lab_static.yaml";
    o.rig_path = root + "/configs/rig_paper.yaml";
    o.out_dir = l->dir.string();
    o.seed = seed;
    o.max_board_views = 0;
    o.reference_cloud = false;
    o.lidar.scans_per_stop = kScansPerStop;
    SimulateDataset(o);
    const Dataset dataset = ReadDatasetLayout(o.out_dir);
    l->truth = ReadTruth(dataset.truth_file);
    l->sweep = ReadSweep(dataset.sweep_file);
    const Sweep& sweep = l->sweep;
    const AxisCalibrationResult axis =
        CalibrateAxisFromSweep(sweep, CloudOptions(), AxisCalibrationConfig(),
                               AxisCalibrationOptions());
    CHECK(axis.summary.usable) << axis.summary.message;
    CloudOptions cloud_options;
    cloud_options.servo_from_lidar = axis.servo_from_lidar;
    l->cloud = BuildLidarCloud(sweep, cloud_options);
    l->left = cv::imread(dataset.scene_left_image, cv::IMREAD_COLOR);
    l->right = cv::imread(dataset.scene_right_image, cv::IMREAD_COLOR);
    const BallTape d = ReadBallDistances(dataset.ball_distances_file);
    l->tape.num_balls = d.num_balls;
    for (const TapeDistance& b : d.distances) {
      l->tape.distances.push_back(
          {b.ball_i, b.ball_j, b.distance_m, b.sigma_m});
    }
    fs::remove_all(l->dir);
    return l;
  }
}

const Lab& TheLab() {
  static const Lab* lab = MakeLab(kSeed);
  return *lab;
}

ExtrinsicPipelineResult RunOnCloud(const Lab& lab, const LidarCloud& cloud) {
  std::vector<Eigen::Vector3d> points;
  std::vector<double> sigmas;
  for (const CloudPoint& p : cloud.points) {
    points.push_back(p.p_in_cloud);
    sigmas.push_back(p.range_sigma_m);
  }
  const ExtrinsicPipelineOptions options =
      ExtrinsicPipelineOptions::PingPongBalls(lab.truth.ball_radius_m);
  return RunExtrinsicPipeline(points, sigmas, lab.left, lab.right,
                              lab.truth.rig.stereo, &lab.tape, options);
}

ExtrinsicPipelineResult RunLab(const Lab& lab) {
  return RunOnCloud(lab, lab.cloud);
}

// The 6-vector error in the covariance's tangent (solvers/covariance.h):
// the rotation vector of estimate * truth^-1, then the translation.
Eigen::Matrix<double, 6, 1> TangentError(const Rigid3d& estimate,
                                         const Rigid3d& truth) {
  const Eigen::AngleAxisd aa((estimate * Inverse(truth)).rotation);
  Eigen::Matrix<double, 6, 1> e;
  e << aa.angle() * aa.axis(), estimate.translation - truth.translation;
  return e;
}

// Rotation angle (rad) and translation distance (m) of a from b.
std::pair<double, double> Error(const Rigid3d& a, const Rigid3d& b) {
  const Rigid3d d = a * Inverse(b);
  return {Eigen::AngleAxisd(d.rotation).angle(),
          (a.translation - b.translation).norm()};
}

void PrintStage(const char* label, const Rigid3d& estimate,
                const Rigid3d& truth) {
  const auto [angle, distance] = Error(estimate, truth);
  std::printf("  %-22s rotation error %.4f deg, translation error %.2f mm\n",
              label, angle / kDeg, 1e3 * distance);
}

TEST(ExtrinsicLab, RecoversLeftFromCloud) {
  const Lab& lab = TheLab();
  const ExtrinsicPipelineResult r = RunLab(lab);
  std::printf(
      "lidar %zu balls, left %zu, right %zu, stereo %zu, pairs %zu, "
      "walls %zu, camera planes %zu; times lidar %.1f s, images "
      "%.1f s, planes %.1f s, solve %.1f s\n",
      r.lidar.spheres.size(), r.left.detections.size(),
      r.right.detections.size(), r.stereo.matches.size(),
      r.matching.pairs.size(), r.problem.walls.size(),
      r.problem.camera_planes.size(), r.lidar_time_s, r.image_time_s,
      r.planes_time_s, r.solve_time_s);
  ASSERT_TRUE(r.ok) << r.stage << ": " << r.message;
  const Rigid3d& truth = lab.truth.rig.left_from_cloud;
  PrintStage("Horn only", r.stages.horn, truth);
  std::printf("  Horn alignment RMS %.2f mm (the paper: 26.5 mm)\n",
              1e3 * r.stages.horn_rms_m);
  if (r.stages.balls_only_valid) {
    PrintStage("balls only", r.stages.balls_only, truth);
  }
  PrintStage("full", r.result.left_from_cloud, truth);
  for (size_t b = 0; b < r.problem.balls.size(); ++b) {
    const int id = r.sources[b].ball_id;
    if (id < 0) continue;
    const Eigen::Vector3d lidar_error = r.problem.balls[b].centre_in_cloud -
                                        lab.truth.balls[id].centre_in_cloud;
    const Eigen::Vector3d sigma =
        r.problem.balls[b].centre_covariance_m2.diagonal().cwiseSqrt();
    std::printf(
        "  ball %d: lidar centre error (%+.1f %+.1f %+.1f) mm, "
        "1-sigma (%.1f %.1f %.1f) mm\n",
        id, 1e3 * lidar_error.x(), 1e3 * lidar_error.y(), 1e3 * lidar_error.z(),
        1e3 * sigma.x(), 1e3 * sigma.y(), 1e3 * sigma.z());
  }
  // Each wall: the lidar's and the stereo camera's normal against the
  // scene's (the lab's walls are axis-aligned in the world frame).
  const Rigid3d cloud_from_world = Inverse(lab.truth.world_from_cloud);
  for (size_t w = 0; w < r.problem.walls.size(); ++w) {
    const Eigen::Vector3d lidar_n = r.problem.walls[w].normal_in_cloud;
    Eigen::Vector3d best = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& axis :
         {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
          Eigen::Vector3d::UnitZ()}) {
      for (const double sign : {-1.0, 1.0}) {
        const Eigen::Vector3d n = cloud_from_world.rotation * (sign * axis);
        if (n.dot(lidar_n) > best.dot(lidar_n)) best = n;
      }
    }
    const double lidar_error =
        std::acos(std::min(1.0, best.dot(lidar_n))) / kDeg;
    std::printf("  wall %zu: lidar normal error %.4f deg", w, lidar_error);
    for (const ExtrinsicCameraPlane& cp : r.problem.camera_planes) {
      if (cp.wall != static_cast<int>(w)) continue;
      const Eigen::Vector3d true_in_left = truth.rotation * best;
      std::printf(
          ", stereo normal error %.4f deg (1-sigma %.4f deg)",
          std::acos(std::min(1.0, true_in_left.dot(cp.normal_in_left))) / kDeg,
          std::sqrt(std::max(cp.covariance(0, 0), cp.covariance(1, 1))) / kDeg);
    }
    std::printf("\n");
  }
  const auto [angle, distance] = Error(r.result.left_from_cloud, truth);
  EXPECT_LE(angle, kMaxRotationErrorRad);
  EXPECT_LE(distance, kMaxTranslationErrorM);
  // Each component in the covariance's tangent (solvers/covariance.h: the
  // rotation vector of estimate * truth^-1, then the translation).
  ASSERT_TRUE(r.result.summary.covariance.ok)
      << r.result.summary.covariance.message;
  const int i0 = r.result.summary.covariance.IndexOf("left_from_cloud_rx");
  ASSERT_GE(i0, 0);
  const Eigen::VectorXd sig =
      r.result.summary.covariance.Sigmas().segment<6>(i0);
  const Eigen::Matrix<double, 6, 1> e =
      TangentError(r.result.left_from_cloud, truth);
  const Eigen::Vector3d rotation_error = e.head<3>();
  const Eigen::Vector3d translation_error = e.tail<3>();
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(std::abs(rotation_error(k)), kMaxSigmas * sig(k)) << "r" << k;
    EXPECT_LE(std::abs(translation_error(k)), kMaxSigmas * sig(3 + k))
        << "t" << k;
  }
  std::printf(
      "  1-sigma: rotation (%.4f %.4f %.4f) deg, translation (%.2f "
      "%.2f %.2f) mm\n",
      sig(0) / kDeg, sig(1) / kDeg, sig(2) / kDeg, 1e3 * sig(3), 1e3 * sig(4),
      1e3 * sig(5));
}

// Covariance honesty: the mean NEES (6 dof) over seeds, inside the
// chi-square 95 % band (docs/extrinsic-calibration.md), each seed a
// whole new simulation (images, sweep, tape), axis calibration and
// pipeline: about 30 s a seed, so not part of the suite. Run with
//   MMCAL_STUDY_SEEDS=30 ./tests/extrinsic_lab_test \
//     --gtest_also_run_disabled_tests --gtest_filter='*SeedStudy*'
// The same sweep with every servo angle's sign flipped, taken through the
// user's steps (calibrate the axis on it, build the cloud, the extrinsic):
// the axis stage cannot tell (a mirrored room is as planar), so the
// extrinsic stage must refuse it and name the sign.
TEST(ExtrinsicLab, FlippedServoSignIsRefusedNamingTheSign) {
  const Lab& lab = TheLab();
  Sweep flipped = lab.sweep;
  for (SweepScan& scan : flipped.scans) {
    scan.servo_counts_start = -scan.servo_counts_start;
    scan.servo_counts_end = -scan.servo_counts_end;
    scan.servo_angle_start_rad = -scan.servo_angle_start_rad;
    scan.servo_angle_end_rad = -scan.servo_angle_end_rad;
  }
  const AxisCalibrationResult axis =
      CalibrateAxisFromSweep(flipped, CloudOptions(), AxisCalibrationConfig(),
                             AxisCalibrationOptions());
  ASSERT_TRUE(axis.summary.usable) << axis.summary.message;
  CloudOptions cloud_options;
  cloud_options.servo_from_lidar = axis.servo_from_lidar;
  const ExtrinsicPipelineResult r =
      RunOnCloud(lab, BuildLidarCloud(flipped, cloud_options));
  std::printf("flipped servo sign: stage '%s': %s\n", r.stage.c_str(),
              r.message.c_str());
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "matching");
  EXPECT_NE(r.message.find("servo angles have the wrong sign"),
            std::string::npos)
      << r.message;
}

TEST(ExtrinsicLab, DISABLED_SeedStudy) {
  const char* env = std::getenv("MMCAL_STUDY_SEEDS");
  const int seeds = env ? std::atoi(env) : 30;
  double nees_sum = 0;
  int n = 0, failed = 0;
  double worst_angle = 0, worst_distance = 0;
  for (int k = 0; k < seeds; ++k) {
    const uint64_t seed = 100 + k;
    std::unique_ptr<Lab> lab(MakeLab(seed));
    const ExtrinsicPipelineResult r = RunLab(*lab);
    if (!r.ok || !r.result.summary.covariance.ok) {
      std::printf("seed %llu: %s: %s\n", static_cast<unsigned long long>(seed),
                  r.stage.c_str(), r.message.c_str());
      ++failed;
      continue;
    }
    const Rigid3d& truth = lab->truth.rig.left_from_cloud;
    const Eigen::Matrix<double, 6, 1> e =
        TangentError(r.result.left_from_cloud, truth);
    const int i0 = r.result.summary.covariance.IndexOf("left_from_cloud_rx");
    const Eigen::Matrix<double, 6, 6> c =
        r.result.summary.covariance.covariance.block<6, 6>(i0, i0);
    const double nees = e.dot(c.ldlt().solve(e));
    const auto [angle, distance] = Error(r.result.left_from_cloud, truth);
    worst_angle = std::max(worst_angle, angle);
    worst_distance = std::max(worst_distance, distance);
    std::printf(
        "seed %llu: rotation %.4f deg, translation %.2f mm, NEES "
        "%.2f, balls lidar %zu left %zu right %zu, planes %zu\n",
        static_cast<unsigned long long>(seed), angle / kDeg, 1e3 * distance,
        nees, r.lidar.spheres.size(), r.left.detections.size(),
        r.right.detections.size(), r.problem.camera_planes.size());
    nees_sum += nees;
    ++n;
  }
  ASSERT_GT(n, 0);
  const auto [lo, hi] = MeanNeesBand95(n, 6);
  std::printf(
      "mean NEES over %d seeds: %.3f (95 %% band %.3f..%.3f); %d "
      "failed; worst rotation %.4f deg, translation %.2f mm\n",
      n, nees_sum / n, lo, hi, failed, worst_angle / kDeg,
      1e3 * worst_distance);
  EXPECT_EQ(failed, 0);
  EXPECT_GE(nees_sum / n, lo);
  EXPECT_LE(nees_sum / n, hi);
}

}  // namespace
}  // namespace mmcal
