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
#include <map>
#include <memory>
#include <optional>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "calib/camera/stereo_planes.h"
#include "calib/core/chi_square.h"
#include "calib/core/eigen_solvers.h"
#include "calib/lidar/lidar_cloud.h"
#include "datasets/colour_truth.h"
#include "datasets/dataset_io.h"
#include "datasets/rig_config.h"
#include "datasets/scene.h"
#include "datasets/scene_config.h"
#include "datasets/simulate.h"
#include "datasets/truth.h"
#include "pipeline/extrinsic_stage.h"
#include "solvers/axis_calibration.h"
#include "solvers/axis_report.h"
#include "solvers/extrinsic_pipeline.h"
#include "tests/realism_effects.h"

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
  AxisCalibrationResult axis;  // mmcal's calibration of the sweep
  // Whether `cloud` is built under `axis` (its uncertainty is then carried),
  // or under the true axis (nothing to carry).
  bool cloud_under_axis = true;
};

// The scene and the scans a stop of a lab: the default lab
// (lab_static, 4 scans a stop) unless given.
// A study's changes to the axis calibration's options (docs/testing.md,
// MMCAL_STUDY_AXIS_*; diagnoses only): unset fields keep the defaults.
struct AxisStudyOverrides {
  std::optional<double> ball_radius_m;  // else the truth's radius
  std::optional<int> max_points;
  std::optional<uint64_t> seed;
  std::optional<bool> exclude_junctions;
  std::optional<double> assign_max_gap_m;
  std::optional<double> k_sigma;  // the window and the outlier cut
  bool print_report = false;
  void Apply(AxisCalibrationOptions* o) const {
    if (ball_radius_m) o->ball_radius_m = *ball_radius_m;
    if (max_points) o->max_points = *max_points;
    if (seed) o->seed = *seed;
    if (exclude_junctions) o->exclude_junctions = *exclude_junctions;
    if (assign_max_gap_m) o->assign_max_gap_m = *assign_max_gap_m;
    if (k_sigma) o->assign_k_sigma = o->outlier_k_sigma = *k_sigma;
  }
};

struct LabSetup {
  std::string scene = "lab_static";  // configs/scenes/<scene>.yaml
  int scans_per_stop = kScansPerStop;
  bool true_axis = false;       // the cloud under the true axis, not mmcal's
  bool no_range_noise = false;  // the lidar without range noise
  bool axis_without_balls = false;  // the axis calibrated without the balls
  // > 0: the axis calibrated on the room's rectangles alone, without the
  // returns within this distance of another rectangle's plane (diagnosis).
  double axis_clean_m = 0.0;
  // Not empty: the camera realism of tests/realism_effects.h's Effects()
  // (e.g. "all-jpeg") instead of the rig file's (a diagnosis).
  std::string effects;
  AxisStudyOverrides axis;
};

// One number a scene primitive, -1 for none.
int SurfaceKey(const std::optional<Hit>& hit) {
  return hit ? static_cast<int>(hit->kind) * 1000 + hit->index : -1;
}

// The lab's room surfaces are axis-aligned in the world frame: the one
// nearest a measured normal (cloud frame), in the cloud frame.
Eigen::Vector3d NearestRoomNormal(const DatasetTruth& truth,
                                  const Eigen::Vector3d& normal_in_cloud) {
  const Rigid3d cloud_from_world = Inverse(truth.world_from_cloud);
  Eigen::Vector3d best = Eigen::Vector3d::Zero();
  for (int axis = 0; axis < 3; ++axis) {
    for (const double sign : {-1.0, 1.0}) {
      const Eigen::Vector3d n =
          cloud_from_world.rotation * (sign * Eigen::Vector3d::Unit(axis));
      if (n.dot(normal_in_cloud) > best.dot(normal_in_cloud)) best = n;
    }
  }
  return best;
}

Scene LoadLabScene(const LabSetup& setup) {
  return LoadScene(std::string(MMCAL_SOURCE_DIR) + "/configs/scenes/" +
                   setup.scene + ".yaml");
}

// The true plane n . p + d = 0 (cloud frame) of a measured wall: the room
// rectangle whose normal is nearest the measured one and whose plane is
// nearest `point_in_cloud` (a point of the measured wall). nullopt when no
// rectangle is parallel.
std::optional<std::pair<Eigen::Vector3d, double>> TrueWallInCloud(
    const Scene& scene, const DatasetTruth& truth,
    const Eigen::Vector3d& normal_in_cloud,
    const Eigen::Vector3d& point_in_cloud) {
  const Rigid3d cloud_from_world = Inverse(truth.world_from_cloud);
  const Eigen::Vector3d n_true = NearestRoomNormal(truth, normal_in_cloud);
  std::optional<std::pair<Eigen::Vector3d, double>> best;
  for (const Rectangle& rect : scene.rectangles) {
    const Eigen::Vector3d n_rect = cloud_from_world.rotation * rect.Normal();
    if (std::abs(n_rect.dot(n_true)) < 0.999) continue;
    const double d = -n_true.dot(cloud_from_world * rect.centre_in_world);
    if (!best || std::abs(n_true.dot(point_in_cloud) + d) <
                     std::abs(n_true.dot(point_in_cloud) + best->second)) {
      best = std::make_pair(n_true, d);
    }
  }
  return best;
}

Lab* MakeLab(uint64_t seed, const LabSetup& setup = {}) {
  {
    auto* l = new Lab;
    l->dir = fs::temp_directory_path() /
             ("mmcal_extrinsic_lab_" + std::to_string(::getpid()) + "_" +
              std::to_string(seed));
    fs::remove_all(l->dir);
    SimulateOptions o;
    const std::string root = MMCAL_SOURCE_DIR;
    o.scene_path = root + "/configs/scenes/" + setup.scene + ".yaml";
    o.rig_path = root + "/configs/rig_paper.yaml";
    if (!setup.effects.empty()) {
      RigConfig rig = LoadRig(o.rig_path);
      rig.camera_realism = Effects(setup.effects);
      o.rig_path = l->dir.string() + "_rig.yaml";  // removed once simulated
      SaveRig(rig, o.rig_path);
    }
    o.out_dir = l->dir.string();
    o.seed = seed;
    o.max_board_views = 0;
    o.reference_cloud = false;
    o.lidar.scans_per_stop = setup.scans_per_stop;
    o.lidar.add_noise = !setup.no_range_noise;
    SimulateDataset(o);
    if (!setup.effects.empty()) fs::remove(o.rig_path);
    const Dataset dataset = ReadDatasetLayout(o.out_dir);
    l->truth = ReadTruth(dataset.truth_file);
    l->sweep = ReadSweep(dataset.sweep_file);
    Sweep sweep_for_axis = l->sweep;
    if (setup.axis_clean_m > 0 || setup.axis_without_balls) {
      // Diagnosis only: returns cast from the scene become "no echo" for
      // the axis calibration: the balls' (axis_without_balls), or all but
      // the room's rectangles' away from their junctions (axis_clean_m).
      const Scene scene = LoadScene(o.scene_path);
      const auto drop = [&](const std::optional<Hit>& hit) {
        if (setup.axis_without_balls && hit &&
            hit->kind == PrimitiveKind::kSphere)
          return true;
        if (!(setup.axis_clean_m > 0)) return false;
        if (!hit || hit->kind != PrimitiveKind::kRectangle) return true;
        for (size_t k = 0; k < scene.rectangles.size(); ++k) {
          if (static_cast<int>(k) == hit->index) continue;
          const Rectangle& rect = scene.rectangles[k];
          if (std::abs(rect.Normal().dot(hit->point_in_world -
                                         rect.centre_in_world)) <=
              setup.axis_clean_m)
            return true;
        }
        return false;
      };
      for (SweepScan& scan : sweep_for_axis.scans) {
        for (size_t b = 0; b < scan.ranges_m.size(); ++b) {
          const int i = static_cast<int>(b);
          if (drop(TrueReturnHit(scene, l->truth, scan.BeamAngle(i),
                                 scan.ServoAngleAtBeam(i))))
            scan.ranges_m[b] = ErrorCodeRange(kErrorNoEchoMm);
        }
      }
    }
    const Sweep& sweep = l->sweep;
    AxisCalibrationOptions axis_options;
    axis_options.ball_radius_m = l->truth.ball_radius_m;
    setup.axis.Apply(&axis_options);
    const AxisCalibrationResult axis = CalibrateAxisFromSweep(
        sweep_for_axis, CloudOptions(), AxisCalibrationConfig(), axis_options);
    CHECK(axis.summary.usable) << axis.summary.message;
    if (setup.axis.print_report)
      std::printf("%s", FormatAxisReport(axis).c_str());
    l->axis = axis;
    CloudOptions cloud_options;
    cloud_options.servo_from_lidar = axis.servo_from_lidar;
    if (setup.true_axis) {
      cloud_options.servo_from_lidar = l->truth.rig.servo_from_lidar;
      l->cloud_under_axis = false;
    }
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

// The pipeline on `cloud`, with the axis calibration's uncertainty carried
// into the extrinsic's covariance when `axis` is given (CloudAxisOf,
// pipeline/extrinsic_stage.h).
ExtrinsicPipelineResult RunOnCloud(const Lab& lab, const LidarCloud& cloud,
                                   const AxisCalibrationResult* axis) {
  std::vector<Eigen::Vector3d> points;
  std::vector<double> sigmas;
  CloudPointsAndSigmas(cloud, &points, &sigmas);
  std::optional<CloudAxis> cloud_axis;
  if (axis != nullptr) cloud_axis = CloudAxisOf(cloud, *axis);
  ExtrinsicPipelineOptions options =
      ExtrinsicPipelineOptions::PingPongBalls(lab.truth.ball_radius_m);
  // Studies only (docs/testing.md): the stereo planes' variance factor.
  if (const char* v = std::getenv("MMCAL_STUDY_CAMERA_PLANE_FACTOR"))
    options.camera_plane_variance_factor = std::atof(v);
  // ... and the walls' brightness model as it was before the vignetting
  // ratio (one gain; docs/stereo-planes.md, "The brightness model").
  if (std::getenv("MMCAL_STUDY_ONE_GAIN") != nullptr) {
    options.planes.photometric.vignetting_ratio = false;
    options.planes.photometric.gain_field_degree = 0;
  }
  return RunExtrinsicPipeline(points, sigmas, lab.left, lab.right,
                              lab.truth.rig.stereo, &lab.tape, options,
                              cloud_axis ? &*cloud_axis : nullptr);
}

ExtrinsicPipelineResult RunLab(const Lab& lab) {
  return RunOnCloud(lab, lab.cloud, lab.cloud_under_axis ? &lab.axis : nullptr);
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
  for (size_t w = 0; w < r.problem.walls.size(); ++w) {
    const Eigen::Vector3d lidar_n = r.problem.walls[w].normal_in_cloud;
    const Eigen::Vector3d best = NearestRoomNormal(lab.truth, lidar_n);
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
  // Each component in the covariance's tangent (LeftTangentError,
  // calib/core/rigid.h: the rotation vector of estimate * truth^-1, then
  // the translation).
  ASSERT_TRUE(r.result.summary.covariance.ok)
      << r.result.summary.covariance.message;
  const int i0 = r.result.summary.covariance.IndexOf("left_from_cloud_rx");
  ASSERT_GE(i0, 0);
  const Eigen::VectorXd sig =
      r.result.summary.covariance.Sigmas().segment<6>(i0);
  const Eigen::Matrix<double, 6, 1> e =
      LeftTangentError(r.result.left_from_cloud, truth);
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

// The axis offset's share of the covariance (CarryAxisUncertainty) rests
// on first-order moves of the lidar's balls and walls under the axis; the
// whole pipeline re-run on clouds rebuilt under the axis moved along its
// least certain direction (kAxisTestSteps sigmas each way, well above the
// solver's tolerances, still linear) must move the extrinsic as that
// share's response says, within kAxisResponseTolerance of its size. The
// re-run refits every ball, and a refit jumps by up to 0.3 mm when one of
// its rays crosses the ball's silhouette (the first-hit objective, measured
// on balls 6 and 7 with 10-sigma steps, 0.65 mm moves); 30 sigmas (about
// 2 mm) keep the response above those jumps. The per-ball lines compare
// each refit's move with its points' mean move (what the share uses).
constexpr double kAxisTestSteps = 30.0;
constexpr double kAxisResponseTolerance = 0.25;

TEST(ExtrinsicLab, AxisShareMatchesTheWholePipelineRerun) {
  const Lab& lab = TheLab();
  const ExtrinsicPipelineResult r = RunLab(lab);
  ASSERT_TRUE(r.ok) << r.message;
  ASSERT_TRUE(r.axis_propagated) << r.axis_message;
  // The axis covariance's eigenvalues come ascending: the last step is
  // along its least certain direction.
  const int k_max = kNumAxisParams - 1;
  const Eigen::Vector4d step = r.axis_steps.col(k_max);
  Rigid3d moved[2];
  std::vector<Eigen::Vector3d> ball_moves[2], point_moves[2];
  for (int side = 0; side < 2; ++side) {
    std::array<double, kNumAxisParams> params = lab.axis.params;
    for (int j = 0; j < kNumAxisParams; ++j) {
      params[j] += (side == 0 ? 1 : -1) * kAxisTestSteps * step(j);
    }
    CloudOptions cloud_options;
    cloud_options.servo_from_lidar =
        ServoFromLidarFromAxisParams(params, lab.axis.gauge);
    const LidarCloud moved_cloud = BuildLidarCloud(lab.sweep, cloud_options);
    const ExtrinsicPipelineResult m = RunOnCloud(lab, moved_cloud, nullptr);
    ASSERT_TRUE(m.ok) << m.message;
    moved[side] = m.result.left_from_cloud;
    // Each ball's refitted centre's move against its points' mean move.
    for (size_t b = 0; b < r.problem.balls.size(); ++b) {
      // The moved run's ball nearest this one (the order may differ).
      const Eigen::Vector3d& c = r.problem.balls[b].centre_in_cloud;
      Eigen::Vector3d nearest = c;
      double best = 1e9;
      for (const ExtrinsicBall& mb : m.problem.balls) {
        if ((mb.centre_in_cloud - c).norm() < best) {
          best = (mb.centre_in_cloud - c).norm();
          nearest = mb.centre_in_cloud;
        }
      }
      ball_moves[side].push_back(nearest - c);
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      const std::vector<int>& idx = r.lidar.spheres[r.sources[b].lidar].points;
      for (const int i : idx)
        mean +=
            moved_cloud.points[i].p_in_cloud - lab.cloud.points[i].p_in_cloud;
      point_moves[side].push_back(mean / std::max<size_t>(1, idx.size()));
    }
  }
  for (size_t b = 0; b < ball_moves[0].size() && b < ball_moves[1].size();
       ++b) {
    const Eigen::Vector3d fit =
        0.5e3 / kAxisTestSteps * (ball_moves[0][b] - ball_moves[1][b]);
    const Eigen::Vector3d mean =
        0.5e3 / kAxisTestSteps * (point_moves[0][b] - point_moves[1][b]);
    std::printf(
        "ball %zu per axis sigma: refit centre moves (%+.4f %+.4f "
        "%+.4f) mm, its points' mean (%+.4f %+.4f %+.4f) mm\n",
        b, fit.x(), fit.y(), fit.z(), mean.x(), mean.y(), mean.z());
  }
  const Eigen::Matrix<double, 6, 1> rerun =
      0.5 / kAxisTestSteps * LeftTangentError(moved[0], moved[1]);
  const Eigen::Matrix<double, 6, 1> predicted = r.axis_response.col(k_max);
  std::printf(
      "axis step (tilt_x %.5f deg, tilt_z %.5f deg, offset_x %.3f mm, "
      "offset_z %.3f mm): extrinsic response predicted r (%.5f %.5f %.5f) "
      "deg t (%.3f %.3f %.3f) mm, whole rerun r (%.5f %.5f %.5f) deg t "
      "(%.3f %.3f %.3f) mm\n",
      step(0) / kDeg, step(1) / kDeg, 1e3 * step(2), 1e3 * step(3),
      predicted(0) / kDeg, predicted(1) / kDeg, predicted(2) / kDeg,
      1e3 * predicted(3), 1e3 * predicted(4), 1e3 * predicted(5),
      rerun(0) / kDeg, rerun(1) / kDeg, rerun(2) / kDeg, 1e3 * rerun(3),
      1e3 * rerun(4), 1e3 * rerun(5));
  // Rotation and translation compared apart (their units differ).
  EXPECT_LE((rerun.head<3>() - predicted.head<3>()).norm(),
            kAxisResponseTolerance * predicted.head<3>().norm());
  EXPECT_LE((rerun.tail<3>() - predicted.tail<3>()).norm(),
            kAxisResponseTolerance * predicted.tail<3>().norm());
}

// The stereo pair's share (CarryStereoUncertainty) rests on first-order
// moves: the balls' image points cast through the moved pair and each
// camera plane moved by PlaneSensitivityToStereoCalibration. The lab's
// pair is the true one (no covariance), so a typical board calibration's
// is assumed (docs/stereo-planes.md: 0.1 px on each focal length and
// principal point, 0.01 deg of stereo rotation per axis, 10 um on each
// baseline component); the whole pipeline re-run with the pair moved by
// kStereoTestSteps of its steps each way (balls re-detected, walls
// re-measured by dense stereo) along the direction of the largest
// translation response must move the extrinsic as the share says, within
// kStereoResponseTolerance of its size.
constexpr double kStereoTestSteps = 10.0;
constexpr double kStereoResponseTolerance = 0.25;

TEST(ExtrinsicLab, StereoShareMatchesTheWholePipelineRerun) {
  const Lab& lab = TheLab();
  const std::vector<std::string> names = PlaneRigSensitivity::Names();
  Eigen::MatrixXd covariance =
      Eigen::MatrixXd::Zero(kStereoCalibrationSize, kStereoCalibrationSize);
  for (int k = 0; k < kStereoCalibrationSize; ++k) {
    const int within = k < 18 ? k % 9 : -1;
    const double sigma = within >= 0 ? (within < 4 ? 0.1 : 0.0)
                         : k < 21    ? 0.01 * kDeg
                                     : 10e-6;
    covariance(k, k) = sigma * sigma;
  }
  std::vector<Eigen::Vector3d> points;
  std::vector<double> sigmas;
  CloudPointsAndSigmas(lab.cloud, &points, &sigmas);
  const ExtrinsicPipelineOptions options =
      ExtrinsicPipelineOptions::PingPongBalls(lab.truth.ball_radius_m);
  const ExtrinsicPipelineResult r = RunExtrinsicPipeline(
      points, sigmas, lab.left, lab.right, lab.truth.rig.stereo, &lab.tape,
      options, nullptr, &covariance);
  ASSERT_TRUE(r.ok) << r.message;
  ASSERT_TRUE(r.stereo_propagated) << r.stereo_message;
  ASSERT_GT(r.stereo_response.cols(), 0);
  int k_max = 0;
  for (int k = 0; k < r.stereo_response.cols(); ++k) {
    if (r.stereo_response.col(k).tail<3>().norm() >
        r.stereo_response.col(k_max).tail<3>().norm()) {
      k_max = k;
    }
  }
  const Eigen::Matrix<double, kStereoCalibrationSize, 1> step =
      r.stereo_steps.col(k_max);
  Rigid3d moved[2];
  for (int side = 0; side < 2; ++side) {
    const StereoRig rig = PerturbedStereoRig(
        lab.truth.rig.stereo, (side == 0 ? 1 : -1) * kStereoTestSteps * step);
    const ExtrinsicPipelineResult m =
        RunExtrinsicPipeline(points, sigmas, lab.left, lab.right, rig,
                             &lab.tape, options, nullptr, nullptr);
    ASSERT_TRUE(m.ok) << m.message;
    moved[side] = m.result.left_from_cloud;
  }
  const Eigen::Matrix<double, 6, 1> rerun =
      0.5 / kStereoTestSteps * LeftTangentError(moved[0], moved[1]);
  const Eigen::Matrix<double, 6, 1> predicted = r.stereo_response.col(k_max);
  const Eigen::Matrix<double, 6, 1> share_sigma =
      r.stereo_covariance.diagonal().cwiseSqrt();
  std::printf(
      "stereo share's 1-sigma: rotation (%.5f %.5f %.5f) deg, translation "
      "(%.3f %.3f %.3f) mm over %d directions; along the largest: "
      "predicted r (%.5f %.5f %.5f) deg t (%.3f %.3f %.3f) mm, whole rerun r "
      "(%.5f %.5f %.5f) deg t (%.3f %.3f %.3f) mm\n",
      share_sigma(0) / kDeg, share_sigma(1) / kDeg, share_sigma(2) / kDeg,
      1e3 * share_sigma(3), 1e3 * share_sigma(4), 1e3 * share_sigma(5),
      static_cast<int>(r.stereo_response.cols()), predicted(0) / kDeg,
      predicted(1) / kDeg, predicted(2) / kDeg, 1e3 * predicted(3),
      1e3 * predicted(4), 1e3 * predicted(5), rerun(0) / kDeg, rerun(1) / kDeg,
      rerun(2) / kDeg, 1e3 * rerun(3), 1e3 * rerun(4), 1e3 * rerun(5));
  EXPECT_LE((rerun.head<3>() - predicted.head<3>()).norm(),
            kStereoResponseTolerance * predicted.head<3>().norm());
  EXPECT_LE((rerun.tail<3>() - predicted.tail<3>()).norm(),
            kStereoResponseTolerance * predicted.tail<3>().norm());
}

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
      RunOnCloud(lab, BuildLidarCloud(flipped, cloud_options), nullptr);
  std::printf("flipped servo sign: stage '%s': %s\n", r.stage.c_str(),
              r.message.c_str());
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "matching");
  EXPECT_NE(r.message.find("servo angles have the wrong sign"),
            std::string::npos)
      << r.message;
}

// The axis calibration's model error on a scene unlike the default lab:
// configs/scenes/lab_wide.yaml (rig pitched 22 deg down, the ceiling seen
// only near its corners and not segmented, a table against the north wall),
// one scan a stop, the lidar WITHOUT range noise, so what is left is bias.
// Before the flatness rule (AxisCalibrationOptions::leave_out_uneven) the
// ceiling's returns near its junctions with the north and west walls, in
// those walls' windows, put offset_x 0.54 mm, offset_z 0.30 mm and the
// tilts 0.005 deg off; with it, 0.00 mm, 0.06 mm and 0.0007 deg (seed 100).
// Tolerances: half the axis's 1-sigma at one scan a stop with noise
// (0.17-0.22 mm and 0.003-0.004 deg on this scene), so that the bias is
// negligible beside what the covariance reports.
TEST(ExtrinsicLab, AxisWithoutRangeNoiseIsUnbiasedOnTheWideLab) {
  LabSetup setup;
  setup.scene = "lab_wide";
  setup.scans_per_stop = 1;
  setup.no_range_noise = true;
  std::unique_ptr<Lab> lab(MakeLab(100, setup));
  ASSERT_TRUE(lab->axis.summary.usable) << lab->axis.summary.message;
  const std::array<double, kNumAxisParams> truth =
      AxisParamsFromServoFromLidar(lab->truth.rig.servo_from_lidar);
  constexpr double kMaxTiltErrorRad = 0.002 * kDeg;
  constexpr double kMaxOffsetErrorM = 0.1e-3;
  const char* names[kNumAxisParams] = {"tilt_x", "tilt_z", "offset_x",
                                       "offset_z"};
  for (int j = 0; j < kNumAxisParams; ++j) {
    const double error = lab->axis.params[j] - truth[j];
    std::printf("%s error %+.3g (%s)\n", names[j],
                j < 2 ? error / kDeg : 1e3 * error, j < 2 ? "deg" : "mm");
    EXPECT_LT(std::abs(error), j < 2 ? kMaxTiltErrorRad : kMaxOffsetErrorM)
        << names[j];
  }
  EXPECT_GT(lab->axis.summary.num_points_uneven, 0);
}

// The room's other planes (ExtrinsicPipelineOptions::
// min_ball_free_wall_returns): on configs/scenes/lab_wide.yaml the balls
// lie on the west wall and the floor, whose common direction (their corner
// line) only the balls' lidar centres fixed, 2-4 mm a seed at 2.5 m with
// one scan a stop: seed 101 was 5.85 mm off along it. The north wall, which
// both sensors see and no ball touches, now enters as a plane
// correspondence. Asserted on seed 101: the problem has a ball-free plane
// with a stereo measurement, both its measurements within kMaxSigmas of
// the true wall (normal angle, offset at the centroid; the stereo sigmas
// times the solve's camera_plane_variance_factor), the translation
// within the target and within kMaxSigmas of its sigma along the corner
// line, and that sigma less than kMaxSigmaRatio of the one without the
// plane (the information the plane adds: the corner line is then fixed by
// the three planes' offsets, 0.07-0.2 mm each, not by six ball centres).
TEST(ExtrinsicLab, TheRoomsThirdPlaneFixesTheCornerLineOnTheWideLab) {
  constexpr double kMaxSigmaRatio = 0.5;
  LabSetup setup;
  setup.scene = "lab_wide";
  setup.scans_per_stop = 1;
  std::unique_ptr<Lab> lab(MakeLab(101, setup));
  ASSERT_TRUE(lab->axis.summary.usable) << lab->axis.summary.message;
  const Scene scene = LoadLabScene(setup);
  std::vector<Eigen::Vector3d> points;
  std::vector<double> sigmas;
  CloudPointsAndSigmas(lab->cloud, &points, &sigmas);
  const std::optional<CloudAxis> cloud_axis =
      CloudAxisOf(lab->cloud, lab->axis);
  ASSERT_TRUE(cloud_axis.has_value());
  ExtrinsicPipelineOptions options =
      ExtrinsicPipelineOptions::PingPongBalls(lab->truth.ball_radius_m);
  const Rigid3d& truth = lab->truth.rig.left_from_cloud;
  // The corner line in the left frame and the translation's sigma along it.
  const auto along_line = [&](const ExtrinsicPipelineResult& r,
                              const Eigen::Vector3d& line_in_left) {
    const CovarianceReport& c = r.result.summary.covariance;
    const int i0 = c.IndexOf("left_from_cloud_tx");
    const Eigen::Matrix3d ct = c.covariance.block<3, 3>(i0, i0);
    const Eigen::Matrix<double, 6, 1> e =
        LeftTangentError(r.result.left_from_cloud, truth);
    return std::make_pair(line_in_left.dot(e.tail<3>()),
                          std::sqrt(line_in_left.dot(ct * line_in_left)));
  };
  const ExtrinsicPipelineResult r = RunExtrinsicPipeline(
      points, sigmas, lab->left, lab->right, lab->truth.rig.stereo, &lab->tape,
      options, &*cloud_axis);
  ASSERT_TRUE(r.ok) << r.stage << ": " << r.message;
  ASSERT_TRUE(r.result.summary.covariance.ok);
  int free_wall = -1;
  std::vector<Eigen::Vector3d> carrying_normals;
  for (size_t w = 0; w < r.problem.walls.size(); ++w) {
    const int balls = static_cast<int>(
        std::count(r.result.summary.ball_wall.begin(),
                   r.result.summary.ball_wall.end(), static_cast<int>(w)));
    if (balls == 0) free_wall = static_cast<int>(w);
    if (balls > 0)
      carrying_normals.push_back(r.problem.walls[w].normal_in_cloud);
  }
  ASSERT_GE(free_wall, 0) << "no ball-free plane in the problem";
  ASSERT_EQ(carrying_normals.size(), 2u);
  const Eigen::Vector3d line_in_left =
      truth.rotation *
      carrying_normals[0].cross(carrying_normals[1]).normalized();
  // The ball-free plane's two measurements against the true wall.
  const PlaneMeasurement& lidar = r.lidar_walls[free_wall];
  const PlaneMeasurement& stereo = r.camera_planes[free_wall];
  ASSERT_TRUE(lidar.ok) << lidar.message;
  ASSERT_TRUE(stereo.ok) << stereo.message;
  const auto true_wall = TrueWallInCloud(
      scene, lab->truth, r.problem.walls[free_wall].normal_in_cloud,
      lidar.centroid_in_left);
  ASSERT_TRUE(true_wall.has_value());
  const Eigen::Vector3d n_left = truth.rotation * true_wall->first;
  const double d_left = true_wall->second - n_left.dot(truth.translation);
  const double lidar_angle = std::acos(std::min(
      1.0, r.problem.walls[free_wall].normal_in_cloud.dot(true_wall->first)));
  const double lidar_offset =
      true_wall->first.dot(lidar.centroid_in_left) + true_wall->second;
  const double stereo_angle =
      std::acos(std::min(1.0, std::abs(stereo.normal_in_left.dot(n_left))));
  const double stereo_offset =
      std::abs(n_left.dot(stereo.centroid_in_left) + d_left);
  std::printf(
      "ball-free wall %d: lidar %.4f deg, %+.3f mm (sigmas %.4f deg, %.3f "
      "mm); stereo %.4f deg, %.3f mm (sigmas %.4f deg, %.3f mm)\n",
      free_wall, lidar_angle / kDeg, 1e3 * lidar_offset,
      lidar.angle_sigma_rad / kDeg, 1e3 * lidar.offset_sigma_m,
      stereo_angle / kDeg, 1e3 * stereo_offset, stereo.angle_sigma_rad / kDeg,
      1e3 * stereo.offset_sigma_m);
  EXPECT_LE(lidar_angle, kMaxSigmas * lidar.angle_sigma_rad);
  EXPECT_LE(std::abs(lidar_offset), kMaxSigmas * lidar.offset_sigma_m);
  // The stereo sigmas as the solve takes them (camera_plane_variance_factor).
  const double stereo_scale = std::sqrt(options.camera_plane_variance_factor);
  EXPECT_LE(stereo_angle, kMaxSigmas * stereo_scale * stereo.angle_sigma_rad);
  EXPECT_LE(stereo_offset, kMaxSigmas * stereo_scale * stereo.offset_sigma_m);
  // The extrinsic with and without it.
  options.min_ball_free_wall_returns = 0;
  const ExtrinsicPipelineResult without = RunExtrinsicPipeline(
      points, sigmas, lab->left, lab->right, lab->truth.rig.stereo, &lab->tape,
      options, &*cloud_axis);
  ASSERT_TRUE(without.ok) << without.stage << ": " << without.message;
  ASSERT_TRUE(without.result.summary.covariance.ok);
  const auto [error, sigma] = along_line(r, line_in_left);
  const auto [error_without, sigma_without] = along_line(without, line_in_left);
  const double distance =
      (r.result.left_from_cloud.translation - truth.translation).norm();
  std::printf(
      "along the corner line: %+.2f mm (sigma %.2f mm) with the plane, "
      "%+.2f mm (sigma %.2f mm) without; translation error %.2f mm, "
      "%.2f mm without\n",
      1e3 * error, 1e3 * sigma, 1e3 * error_without, 1e3 * sigma_without,
      1e3 * distance,
      1e3 * (without.result.left_from_cloud.translation - truth.translation)
                .norm());
  EXPECT_LE(distance, kMaxTranslationErrorM);
  EXPECT_LE(std::abs(error), kMaxSigmas * sigma);
  EXPECT_LT(sigma, kMaxSigmaRatio * sigma_without);
}

// Covariance honesty: the mean NEES (6 dof) over seeds, inside the
// chi-square 95 % band (docs/extrinsic-calibration.md, "Figures across
// scenes"), each seed a whole new simulation (images, sweep, tape), axis
// calibration and pipeline: 5-30 s a seed, so not part of the suite. Also
// asserted: every seed within the extrinsic's targets, and the roll (the
// rotation about the left camera's optical axis) unbiased, its mean within
// kRollMeanStandardErrors standard errors of 0. Run with
//   MMCAL_STUDY_SCENE=lab_near MMCAL_STUDY_SCANS=1 MMCAL_STUDY_SEEDS=30
//   ./tests/extrinsic_lab_test --gtest_also_run_disabled_tests
//   --gtest_filter='*SeedStudy*'   (one command line)
// (scene: configs/scenes/<name>.yaml, default lab_static; scans a stop,
// default 4; seeds 100, 101, ... unless MMCAL_STUDY_FIRST_SEED;
// MMCAL_STUDY_TRUE_AXIS=1 builds the cloud under the true axis,
// MMCAL_STUDY_EFFECTS=all-jpeg renders the camera with those effects of
// tests/realism_effects.h instead of the rig file's,
// MMCAL_STUDY_NO_RANGE_NOISE=1 simulates the lidar without range noise,
// MMCAL_STUDY_AXIS_WITHOUT_BALLS=1 calibrates the axis without the balls'
// returns, found from the scene: a diagnosis).
constexpr double kRollMeanStandardErrors = 1.0;

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v != nullptr ? std::atoi(v) : fallback;
}

// A study's lab and seeds from the MMCAL_STUDY_* variables (docs/testing.md).
struct StudyArgs {
  LabSetup setup;
  int seeds = 30;
  int first_seed = 100;
};

StudyArgs StudyFromEnv(int default_seeds) {
  StudyArgs a;
  if (const char* scene = std::getenv("MMCAL_STUDY_SCENE")) {
    a.setup.scene = scene;
  }
  a.setup.scans_per_stop = EnvInt("MMCAL_STUDY_SCANS", kScansPerStop);
  a.setup.true_axis = EnvInt("MMCAL_STUDY_TRUE_AXIS", 0) != 0;
  a.setup.no_range_noise = EnvInt("MMCAL_STUDY_NO_RANGE_NOISE", 0) != 0;
  a.setup.axis_without_balls = EnvInt("MMCAL_STUDY_AXIS_WITHOUT_BALLS", 0) != 0;
  if (const char* v = std::getenv("MMCAL_STUDY_AXIS_CLEAN_M"))
    a.setup.axis_clean_m = std::atof(v);
  if (const char* v = std::getenv("MMCAL_STUDY_EFFECTS")) a.setup.effects = v;
  AxisStudyOverrides& axis = a.setup.axis;
  if (const char* v = std::getenv("MMCAL_STUDY_AXIS_BALL_RADIUS"))
    axis.ball_radius_m = std::atof(v);
  if (const char* v = std::getenv("MMCAL_STUDY_AXIS_MAX_POINTS"))
    axis.max_points = std::atoi(v);
  if (const char* v = std::getenv("MMCAL_STUDY_AXIS_SEED"))
    axis.seed = std::strtoull(v, nullptr, 10);
  if (const char* v = std::getenv("MMCAL_STUDY_AXIS_JUNCTIONS"))
    axis.exclude_junctions = std::atoi(v) != 0;
  if (const char* v = std::getenv("MMCAL_STUDY_AXIS_GAP"))
    axis.assign_max_gap_m = std::atof(v);
  if (const char* v = std::getenv("MMCAL_STUDY_AXIS_K"))
    axis.k_sigma = std::atof(v);
  axis.print_report = std::getenv("MMCAL_STUDY_PRINT_AXIS") != nullptr;
  a.seeds = EnvInt("MMCAL_STUDY_SEEDS", default_seeds);
  a.first_seed = EnvInt("MMCAL_STUDY_FIRST_SEED", 100);
  return a;
}

// Each point of lab.cloud by the surface its true beam meets (SurfaceKey)
// and its range error r - r_true (NaN where it meets none).
struct TrueReturns {
  std::vector<int> surface;
  std::vector<double> error_m;
};

TrueReturns CastTrueReturns(const Scene& scene, const Lab& lab) {
  TrueReturns t;
  t.surface.assign(lab.cloud.points.size(), -1);
  t.error_m.assign(lab.cloud.points.size(), NAN);
  for (size_t i = 0; i < lab.cloud.points.size(); ++i) {
    const CloudPoint& q = lab.cloud.points[i];
    const auto hit = TrueReturnHit(scene, lab.truth, q.alpha_rad, q.beta_rad);
    t.surface[i] = SurfaceKey(hit);
    if (hit) t.error_m[i] = q.range_m - hit->t;
  }
  return t;
}

// The surface most of points[indices] lie on.
int MostCommonSurface(const std::vector<int>& indices,
                      const std::vector<int>& surface) {
  std::map<int, int> count;
  for (const int i : indices) ++count[surface[i]];
  int most = -1, best = 0;
  for (const auto& [key, c] : count) {
    if (c > best) best = c, most = key;
  }
  return most;
}

// The error along the covariance's eigenvectors (radians and metres
// together: a rotation of 1 rad weighs as 1 m), best determined first:
// which direction carries an excess.
void PrintErrorDirections(const Eigen::Matrix<double, 6, 1>& e,
                          const Eigen::Matrix<double, 6, 6>& c) {
  const auto eig = SymmetricEigen<Eigen::Matrix<double, 6, 6>>(c);
  std::printf("  error / sigma along the covariance's eigenvectors:");
  for (int j = 0; j < 6; ++j) {
    const Eigen::Matrix<double, 6, 1> v = eig.eigenvectors().col(j);
    std::printf(" %+.2f [sigma %.3g; v %+.2f %+.2f %+.2f %+.2f %+.2f %+.2f]",
                v.dot(e) / std::sqrt(eig.eigenvalues()(j)),
                std::sqrt(eig.eigenvalues()(j)), v(0), v(1), v(2), v(3), v(4),
                v(5));
  }
  std::printf("\n");
}

// Each wall as the lidar and the stereo pair measured it, against the true
// plane: the room rectangle whose normal is nearest the lidar's and whose
// plane is nearest the refit's centroid (offset in the cloud frame, n . p +
// d = 0 with n towards the sensor).
void PrintWallErrors(const Scene& scene, const Lab& lab,
                     const ExtrinsicPipelineResult& r) {
  const Rigid3d& truth = lab.truth.rig.left_from_cloud;
  for (size_t w = 0; w < r.problem.walls.size(); ++w) {
    const Eigen::Vector3d& n = r.problem.walls[w].normal_in_cloud;
    const auto true_wall =
        TrueWallInCloud(scene, lab.truth, n, r.lidar_walls[w].centroid_in_left);
    if (!true_wall) continue;
    const Eigen::Vector3d& n_true = true_wall->first;
    const double d_true = true_wall->second;
    const bool carries_ball =
        std::count(r.result.summary.ball_wall.begin(),
                   r.result.summary.ball_wall.end(), static_cast<int>(w)) > 0;
    const PlaneMeasurement& lidar = r.lidar_walls[w];
    std::printf(
        "  wall %zu%s: lidar normal error %.4f deg, offset error "
        "%+.3f mm (1-sigma %.4f deg, %.3f mm)",
        w, carries_ball ? "" : " (no ball)",
        std::acos(std::min(1.0, n.dot(n_true))) / kDeg,
        1e3 * (n_true.dot(lidar.centroid_in_left) + d_true),
        lidar.angle_sigma_rad / kDeg, 1e3 * lidar.offset_sigma_m);
    if (w < r.camera_planes.size() && r.camera_planes[w].ok) {
      const PlaneMeasurement& stereo = r.camera_planes[w];
      const Eigen::Vector3d n_left = truth.rotation * n_true;
      const double d_left = d_true - n_left.dot(truth.translation);
      std::printf(
          "; stereo normal error %.4f deg, offset error %+.3f mm (1-sigma "
          "%.4f deg, %.3f mm)",
          std::acos(
              std::min(1.0, std::abs(stereo.normal_in_left.dot(n_left)))) /
              kDeg,
          1e3 * (n_left.dot(stereo.centroid_in_left) + d_left) *
              (stereo.normal_in_left.dot(n_left) < 0 ? -1.0 : 1.0),
          stereo.angle_sigma_rad / kDeg, 1e3 * stereo.offset_sigma_m);
      // The normal's error as a rotation, its component about the left
      // camera's optical axis (z): what a wall contributes to the roll.
      const Eigen::Vector3d stereo_n = stereo.normal_in_left.dot(n_left) < 0
                                           ? -stereo.normal_in_left
                                           : stereo.normal_in_left;
      const Eigen::Vector3d lidar_n_left = truth.rotation * n;
      std::printf("; about the optical axis lidar %+.4f, stereo %+.4f deg",
                  std::asin(n_left.cross(lidar_n_left).z()) / kDeg,
                  std::asin(n_left.cross(stereo_n).z()) / kDeg);
    }
    std::printf("\n");
  }
}

// Where an error comes from: each ball's lidar centre against the truth
// (mm, cloud frame; along the normal of the wall it rests on, towards the
// sensor) and its left image centre against the true centre's projection
// (px).
void PrintBallErrors(const Lab& lab, const ExtrinsicPipelineResult& r) {
  const Rigid3d& truth = lab.truth.rig.left_from_cloud;
  for (size_t b = 0; b < r.problem.balls.size(); ++b) {
    const int id = r.sources[b].ball_id;
    if (id < 0) continue;
    const Eigen::Vector3d true_centre = lab.truth.balls[id].centre_in_cloud;
    const Eigen::Vector3d lidar_error =
        r.problem.balls[b].centre_in_cloud - true_centre;
    const auto true_px = lab.truth.rig.stereo.left.Project(truth * true_centre);
    Eigen::Vector2d image_error = Eigen::Vector2d::Constant(NAN);
    if (true_px && r.problem.balls[b].centre_left_px) {
      image_error = *r.problem.balls[b].centre_left_px - *true_px;
    }
    const LidarSphere& found = r.lidar.spheres[r.sources[b].lidar];
    const double along_normal =
        found.wall >= 0 ? lidar_error.dot(found.wall_plane.normal) : NAN;
    std::printf(
        "  ball %d: lidar centre error (%+.1f %+.1f %+.1f) mm (along its "
        "wall's normal %+.1f mm, 1-sigma %.1f mm), left image centre "
        "error (%+.3f %+.3f) px\n",
        id, 1e3 * lidar_error.x(), 1e3 * lidar_error.y(), 1e3 * lidar_error.z(),
        1e3 * along_normal,
        1e3 * std::sqrt(std::max(0.0, found.wall >= 0
                                          ? found.wall_plane.normal.dot(
                                                found.centre_covariance_m2 *
                                                found.wall_plane.normal)
                                          : 0.0)),
        image_error.x(), image_error.y());
  }
}

TEST(ExtrinsicLab, DISABLED_SeedStudy) {
  const StudyArgs args = StudyFromEnv(30);
  const LabSetup& setup = args.setup;
  const int seeds = args.seeds;
  const int first_seed = args.first_seed;
  std::printf("scene %s, %d scans a stop, seeds %d..%d\n", setup.scene.c_str(),
              setup.scans_per_stop, first_seed, first_seed + seeds - 1);
  const Scene scene = LoadLabScene(setup);
  double nees_sum = 0, nees_conditional_sum = 0, axis_nees_sum = 0;
  int n = 0, failed = 0, beyond_targets = 0;
  double worst_angle = 0, worst_distance = 0;
  Eigen::Matrix<double, 6, 1> error_sum = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> error_sum2 = Eigen::Matrix<double, 6, 1>::Zero();
  for (int k = 0; k < seeds; ++k) {
    const uint64_t seed = first_seed + k;
    std::unique_ptr<Lab> lab(MakeLab(seed, setup));
    const ExtrinsicPipelineResult r = RunLab(*lab);
    if (!r.ok || !r.result.summary.covariance.ok) {
      std::printf("seed %llu: %s: %s\n", static_cast<unsigned long long>(seed),
                  r.stage.c_str(), r.message.c_str());
      for (const std::string& why : r.lidar.rejections) {
        std::printf("  lidar candidate rejected: %s\n", why.c_str());
      }
      ++failed;
      continue;
    }
    const Rigid3d& truth = lab->truth.rig.left_from_cloud;
    const Eigen::Matrix<double, 6, 1> e =
        LeftTangentError(r.result.left_from_cloud, truth);
    const int i0 = r.result.summary.covariance.IndexOf("left_from_cloud_rx");
    const Eigen::Matrix<double, 6, 6> c =
        r.result.summary.covariance.covariance.block<6, 6>(i0, i0);
    const double nees = e.dot(c.ldlt().solve(e));
    const Eigen::Matrix<double, 6, 6> c_conditional = c - r.axis_covariance;
    const double nees_conditional = e.dot(c_conditional.ldlt().solve(e));
    const auto [angle, distance] = Error(r.result.left_from_cloud, truth);
    worst_angle = std::max(worst_angle, angle);
    worst_distance = std::max(worst_distance, distance);
    beyond_targets +=
        angle > kMaxRotationErrorRad || distance > kMaxTranslationErrorM;
    const Eigen::Matrix<double, 6, 1> sig = c.diagonal().cwiseSqrt();
    // The axis calibration against the truth (4 dof), whose covariance the
    // extrinsic's now carries.
    const std::array<double, kNumAxisParams> true_axis =
        AxisParamsFromServoFromLidar(lab->truth.rig.servo_from_lidar);
    Eigen::Vector4d axis_error;
    for (int j = 0; j < kNumAxisParams; ++j) {
      axis_error(j) = lab->axis.params[j] - true_axis[j];
    }
    const Eigen::Matrix4d axis_c = lab->axis.summary.covariance.covariance;
    const double axis_nees = axis_error.dot(axis_c.ldlt().solve(axis_error));
    axis_nees_sum += axis_nees;
    std::printf(
        "seed %llu: rotation %.4f deg, translation %.2f mm, NEES %.2f "
        "(conditional on the axis %.2f; the axis's own NEES %.2f); "
        "error/sigma r (%+.1f %+.1f %+.1f) "
        "t (%+.1f %+.1f %+.1f); roll %+.4f deg; balls lidar %zu left %zu "
        "right %zu used %zu, planes %zu\n",
        static_cast<unsigned long long>(seed), angle / kDeg, 1e3 * distance,
        nees, nees_conditional, axis_nees, e(0) / sig(0), e(1) / sig(1),
        e(2) / sig(2), e(3) / sig(3), e(4) / sig(4), e(5) / sig(5), e(2) / kDeg,
        r.lidar.spheres.size(), r.left.detections.size(),
        r.right.detections.size(), r.problem.balls.size(),
        r.problem.camera_planes.size());
    std::printf(
        "  axis error / sigma: tilt_x %+.1f, tilt_z %+.1f, offset_x %+.1f, "
        "offset_z %+.1f (sigmas %.4f deg, %.4f deg, %.3f mm, %.3f mm); "
        "%zu balls on its planes, %d returns left out near them\n",
        axis_error(0) / std::sqrt(axis_c(0, 0)),
        axis_error(1) / std::sqrt(axis_c(1, 1)),
        axis_error(2) / std::sqrt(axis_c(2, 2)),
        axis_error(3) / std::sqrt(axis_c(3, 3)), std::sqrt(axis_c(0, 0)) / kDeg,
        std::sqrt(axis_c(1, 1)) / kDeg, 1e3 * std::sqrt(axis_c(2, 2)),
        1e3 * std::sqrt(axis_c(3, 3)),
        lab->axis.summary.ball_centres_in_cloud.size(),
        lab->axis.summary.num_points_near_balls);
    PrintErrorDirections(e, c);
    PrintWallErrors(scene, *lab, r);
    PrintBallErrors(*lab, r);
    nees_sum += nees;
    nees_conditional_sum += nees_conditional;
    error_sum += e;
    error_sum2 += e.cwiseProduct(e);
    ++n;
  }
  ASSERT_GT(n, 1);
  const auto [lo, hi] = MeanNeesBand95(n, 6);
  const Eigen::Matrix<double, 6, 1> mean = error_sum / n;
  const Eigen::Matrix<double, 6, 1> standard_error =
      ((error_sum2 / n - mean.cwiseProduct(mean)) * n / (n - 1.0) / n)
          .cwiseSqrt();
  std::printf(
      "scene %s, %d scans a stop: mean NEES over %d seeds: %.3f (95 %% band "
      "%.3f..%.3f; conditional on the axis %.3f; the axis's own, 4 dof, "
      "%.3f); %d failed, %d beyond the "
      "targets; worst rotation %.4f deg, translation %.2f mm\n"
      "  mean error (s.e.): r (%+.4f (%.4f), %+.4f (%.4f), %+.4f (%.4f)) deg, "
      "t (%+.2f (%.2f), %+.2f (%.2f), %+.2f (%.2f)) mm\n",
      setup.scene.c_str(), setup.scans_per_stop, n, nees_sum / n, lo, hi,
      nees_conditional_sum / n, axis_nees_sum / n, failed, beyond_targets,
      worst_angle / kDeg, 1e3 * worst_distance, mean(0) / kDeg,
      standard_error(0) / kDeg, mean(1) / kDeg, standard_error(1) / kDeg,
      mean(2) / kDeg, standard_error(2) / kDeg, 1e3 * mean(3),
      1e3 * standard_error(3), 1e3 * mean(4), 1e3 * standard_error(4),
      1e3 * mean(5), 1e3 * standard_error(5));
  EXPECT_EQ(failed, 0);
  EXPECT_EQ(beyond_targets, 0);
  EXPECT_GE(nees_sum / n, lo);
  EXPECT_LE(nees_sum / n, hi);
  EXPECT_LE(std::abs(mean(2)), kRollMeanStandardErrors * standard_error(2));
}

// Scratch study of the lidar walls' selection (not run by default): on
// the cloud under the true axis, each return's true surface and range are
// cast from the scene; for each problem wall, its segmented inliers by
// true surface, and the mean range error r - r_true of the returns of the
// wall's true surface that are among them and of those that are not. A
// pull of the refit towards the sensor with unbiased noise means the
// inliers keep the short returns and lose the long ones, or take returns of
// other surfaces in front of the wall. Same variables as the seed study.
TEST(ExtrinsicLab, DISABLED_WallSelectionStudy) {
  StudyArgs args = StudyFromEnv(3);
  args.setup.true_axis = true;
  const int first_seed = args.first_seed;
  const Scene scene = LoadLabScene(args.setup);
  for (int k = 0; k < args.seeds; ++k) {
    std::unique_ptr<Lab> lab(MakeLab(first_seed + k, args.setup));
    const ExtrinsicPipelineResult r = RunLab(*lab);
    ASSERT_TRUE(r.ok) << r.message;
    const size_t n = lab->cloud.points.size();
    const TrueReturns truth = CastTrueReturns(scene, *lab);
    const std::vector<int>& surface = truth.surface;
    const std::vector<double>& error = truth.error_m;
    std::vector<Eigen::Vector3d> points;
    std::vector<double> sigmas;
    CloudPointsAndSigmas(lab->cloud, &points, &sigmas);
    const ExtrinsicPipelineOptions options =
        ExtrinsicPipelineOptions::PingPongBalls(lab->truth.ball_radius_m);
    if (const char* probe = std::getenv("MMCAL_STUDY_PROBE")) {
      Eigen::Vector3d c;
      std::sscanf(probe, "%lf %lf %lf", &c.x(), &c.y(), &c.z());
      double sum = 0, sum_a = 0, sum_b = 0;
      int count = 0;
      std::map<int, int> kinds;
      for (size_t i = 0; i < n; ++i) {
        if ((points[i] - c).norm() > 0.1) continue;
        ++kinds[surface[i]];
        if (!std::isfinite(error[i])) continue;
        sum += error[i];
        sum_a += lab->cloud.points[i].alpha_rad;
        sum_b += lab->cloud.points[i].beta_rad;
        ++count;
      }
      std::printf(
          "probe: %d returns, mean r - r_true %+.3f mm, mean alpha "
          "%.1f deg, beta %.1f deg;",
          count, 1e3 * sum / std::max(1, count),
          sum_a / std::max(1, count) / kDeg, sum_b / std::max(1, count) / kDeg);
      for (const auto& [k, v] : kinds) std::printf(" surface %d x%d", k, v);
      std::printf("\n");
    }
    for (const SegmentedPlane& p : r.lidar.planes) {
      std::printf(
          "  segmented plane: normal (%+.3f %+.3f %+.3f), offset %.3f "
          "m, %zu inliers\n",
          p.plane.normal.x(), p.plane.normal.y(), p.plane.normal.z(),
          p.plane.offset_m, p.inliers.size());
    }
    for (size_t w = 0; w < r.wall_planes.size(); ++w) {
      const std::vector<int>& inliers =
          r.lidar.planes[r.wall_planes[w]].inliers;
      const int wall_surface = MostCommonSurface(inliers, surface);
      // The refit's returns (WallRefitReturns, the pipeline's own).
      std::vector<char> in(n, 0), candidate(n, 0);
      for (const int i : inliers) in[i] = 1;
      for (const int i : WallRefitReturns(points, sigmas, r.lidar,
                                          r.wall_planes[w], options)) {
        candidate[i] = 1;
      }
      double cand_sum = 0;
      int cand_n = 0, cand_other = 0;
      // The other surfaces among the candidates: count, world position sum
      // and height above the wall (m), per surface.
      std::map<int, std::pair<int, Eigen::Vector4d>> others;
      const Plane3d& wall_plane = r.lidar.planes[r.wall_planes[w]].plane;
      for (size_t i = 0; i < n; ++i) {
        if (!candidate[i]) continue;
        if (surface[i] == wall_surface) {
          cand_sum += error[i];
          ++cand_n;
        } else {
          ++cand_other;
          auto& o = others[surface[i]];
          if (o.first == 0) o.second.setZero();
          ++o.first;
          o.second.head<3>() +=
              lab->truth.world_from_cloud * lab->cloud.points[i].p_in_cloud;
          o.second(3) += wall_plane.SignedDistance(points[i]);
        }
      }
      for (const auto& [key, o] : others) {
        if (o.first < 20) continue;
        const Eigen::Vector4d m = o.second / o.first;
        std::printf(
            "  wall %zu candidates of surface %d: %d at world (%.2f %.2f "
            "%.2f), mean height %+.1f mm\n",
            w, key, o.first, m(0), m(1), m(2), 1e3 * m(3));
      }
      // The left-out returns of the surface by their distance to the
      // nearest other segmented plane (infinite): within 0.15 m (an edge)
      // or not.
      double far_sum = 0;
      int far_n = 0;
      for (size_t i = 0; i < n; ++i) {
        if (surface[i] != wall_surface || in[i]) continue;
        double nearest = 1e9;
        for (size_t q = 0; q < r.lidar.planes.size(); ++q) {
          if (static_cast<int>(q) == r.wall_planes[w]) continue;
          nearest = std::min(
              nearest,
              std::abs(r.lidar.planes[q].plane.SignedDistance(points[i])));
        }
        if (nearest > 0.15) {
          far_sum += error[i];
          ++far_n;
        }
      }
      std::printf(
          "seed %d wall %zu: refit candidates %d of its surface (mean r - "
          "r_true %+.3f mm) and %d of others; left out far from other "
          "planes: %d (mean %+.2f mm)\n",
          first_seed + k, w, cand_n, 1e3 * cand_sum / std::max(1, cand_n),
          cand_other, far_n, 1e3 * far_sum / std::max(1, far_n));
      double in_sum = 0, out_sum = 0, other_h = 0;
      int in_n = 0, out_n = 0, other_n = 0;
      const Plane3d& plane = r.lidar.planes[r.wall_planes[w]].plane;
      for (size_t i = 0; i < n; ++i) {
        if (surface[i] == wall_surface) {
          if (in[i]) {
            in_sum += error[i];
            ++in_n;
          } else {
            out_sum += error[i];
            ++out_n;
          }
        } else if (in[i]) {
          other_h += plane.SignedDistance(lab->cloud.points[i].p_in_cloud);
          ++other_n;
        }
      }
      std::printf(
          "seed %d wall %zu: %d inliers of its surface (mean r - r_true "
          "%+.3f mm), %d of its surface left out (mean %+.2f mm), %d "
          "inliers of other surfaces (mean height %+.1f mm)\n",
          first_seed + k, w, in_n, 1e3 * in_sum / std::max(1, in_n), out_n,
          1e3 * out_sum / std::max(1, out_n), other_n,
          1e3 * other_h / std::max(1, other_n));
    }
  }
}

// Scratch study of the axis calibration's selection (not run by default):
// for each plane of the final solve, the mean range error r - r_true of its
// points whose true surface (cast from the scene under the true axis) is
// the plane's, and how many points of other surfaces it holds. Same
// variables as the seed study.
TEST(ExtrinsicLab, DISABLED_AxisSelectionStudy) {
  const StudyArgs args = StudyFromEnv(2);
  const int first_seed = args.first_seed;
  const Scene scene = LoadLabScene(args.setup);
  for (int k = 0; k < args.seeds; ++k) {
    std::unique_ptr<Lab> lab(MakeLab(first_seed + k, args.setup));
    // The axis calibration's cloud has lab.cloud's returns in its order.
    const TrueReturns truth = CastTrueReturns(scene, *lab);
    const AxisCalibrationResult& axis = lab->axis;
    for (size_t j = 0; j < axis.plane_point_indices.size(); ++j) {
      const std::vector<int>& members = axis.plane_point_indices[j];
      const int own = MostCommonSurface(members, truth.surface);
      double sum = 0;
      int n = 0;
      std::map<int, int> balls;  // sphere index -> its returns here
      for (const int i : members) {
        if (truth.surface[i] == own) sum += truth.error_m[i], ++n;
        const int kind = truth.surface[i] / 1000;
        if (truth.surface[i] >= 0 &&
            kind == static_cast<int>(PrimitiveKind::kSphere))
          ++balls[truth.surface[i] % 1000];
      }
      std::string on_balls;
      for (const auto& [ball, count] : balls)
        on_balls += " " + std::to_string(ball) + ":" + std::to_string(count);
      // The other surfaces' returns: count and mean distance (mm, towards
      // the sensor positive) from the final plane, per surface key.
      std::map<int, std::pair<int, double>> others;
      std::map<int, Eigen::Vector3d> others_sum;
      const Plane3d& plane = axis.summary.planes[j].plane;
      const double side =
          plane.SignedDistance(Eigen::Vector3d::Zero()) > 0 ? 1.0 : -1.0;
      for (const int i : members) {
        if (truth.surface[i] == own) continue;
        auto& o = others[truth.surface[i]];
        ++o.first;
        o.second +=
            side * plane.SignedDistance(lab->cloud.points[i].p_in_cloud);
        if (!others_sum.count(truth.surface[i]))
          others_sum[truth.surface[i]] = Eigen::Vector3d::Zero();
        others_sum[truth.surface[i]] +=
            lab->truth.world_from_cloud * lab->cloud.points[i].p_in_cloud;
      }
      for (const auto& [key, o] : others) {
        const Eigen::Vector3d c = others_sum[key] / o.first;
        char where[96];
        std::snprintf(where, sizeof(where), " (world %.2f %.2f %.2f)", c.x(),
                      c.y(), c.z());
        on_balls += "; surface " + std::to_string(key) + " x" +
                    std::to_string(o.first) + " at " +
                    std::to_string(1e3 * o.second / o.first) + " mm" + where;
      }
      std::printf(
          "seed %d axis plane %zu: %d points of its surface, mean r - r_true "
          "%+.3f mm; %zu of other surfaces; of balls (ball:returns)%s\n",
          first_seed + k, j, n, 1e3 * sum / std::max(1, n), members.size() - n,
          on_balls.c_str());
    }
  }
}
}  // namespace
}  // namespace mmcal
