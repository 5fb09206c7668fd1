// Single-camera lidar extrinsic from many scenes of one sphere: see the
// header for the problem, frames and units.
#include "solvers/single_camera_extrinsic.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Geometry>
#include <glog/logging.h>

#include "calib/core/horn.h"
#include "calib/core/stats.h"

namespace mmcal {
namespace {

// exp of a rotation vector as a quaternion.
Eigen::Quaterniond ExpRotation(const Eigen::Vector3d& r) {
  const double angle = r.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, r / angle));
}

// camera_from_lidar moved by the left tangent (r, dt): R' = Exp(r) R,
// t' = t + dt (docs/conventions.md).
Rigid3d Perturb(const Rigid3d& camera_from_lidar,
                const Eigen::Matrix<double, 6, 1>& delta) {
  return Rigid3d(ExpRotation(delta.head<3>()) * camera_from_lidar.rotation,
                 camera_from_lidar.translation + delta.tail<3>());
}

// The camera-frame centre of the sphere an image fit saw, for a radius.
Eigen::Vector3d CentreInCamera(const ImageSphereMeasurement& image,
                               double radius_m) {
  return image.detection.fit.CentreForRadius(radius_m);
}

double ImageCentreSigmaPx(const ImageSphereMeasurement& image,
                          double floor_px) {
  const Eigen::Matrix2d& c = image.detection.fit.centre_covariance_px2;
  const double fit_var = std::max(0.0, 0.5 * c.trace());
  return std::sqrt(fit_var + floor_px * floor_px);
}

Eigen::Matrix3d LidarCentreCovariance(const LidarSphereMeasurement& lidar,
                                      double floor_m) {
  return lidar.centre_covariance_m2 +
         floor_m * floor_m * Eigen::Matrix3d::Identity();
}

// The sphere's radius a lidar measurement saw: its free radius when the
// fit held the radius (and the free one is known), else the fitted one.
double LidarSceneRadius(const LidarSphereMeasurement& lidar) {
  return lidar.radius_held && lidar.free_radius_m > 0 ? lidar.free_radius_m
                                                      : lidar.radius_m;
}

// Fills each scene's name, lidar radius and measured centre; returns the
// scenes that enter the solve (the caller's `use`, the sphere found in both
// the cloud and the image) and sets the others' messages.
std::vector<int> SelectScenes(
    const std::vector<SingleCameraMeasurement>& measurements,
    const std::vector<bool>& use, SingleCameraExtrinsicResult* result) {
  std::vector<int> used;
  for (int k = 0; k < static_cast<int>(measurements.size()); ++k) {
    const SingleCameraMeasurement& m = measurements[k];
    SingleCameraSceneResult& s = result->scenes[k];
    s.name = m.name;
    s.lidar_radius_m = LidarSceneRadius(m.lidar);
    if (m.image.found) s.measured_px = m.image.detection.fit.centre_px;
    if (!use.empty() && !use[k]) {
      s.message = "left out by the caller";
    } else if (!m.lidar.found) {
      s.message = "lidar: " + m.lidar.message;
    } else if (!m.image.found) {
      s.message = "image: " + m.image.message;
    } else {
      used.push_back(k);
    }
  }
  return used;
}

// The radius of the initial value: given, or the median of the lidar's.
double InitialRadius(const std::vector<SingleCameraMeasurement>& measurements,
                     const std::vector<int>& used,
                     const SingleCameraOptions& options) {
  if (options.radius_m > 0) return options.radius_m;
  std::vector<double> radii;
  for (int k : used) radii.push_back(LidarSceneRadius(measurements[k].lidar));
  return Median(radii);
}

// Horn's closed form on the used scenes' centres (the camera-frame ones for
// result->radius_m), dropping the worst scene from *used while its residual
// exceeds the gate (a sphere that is not the same in both sensors); the
// initial value and the residuals into *result. False (with
// result->message) when Horn fails.
bool HornInitialValue(const std::vector<SingleCameraMeasurement>& measurements,
                      const SingleCameraOptions& options,
                      std::vector<int>* used,
                      SingleCameraExtrinsicResult* result) {
  HornResult horn;
  for (;;) {
    std::vector<Eigen::Vector3d> in_lidar, in_camera;
    for (int k : *used) {
      in_lidar.push_back(measurements[k].lidar.centre_in_lidar);
      in_camera.push_back(
          CentreInCamera(measurements[k].image, result->radius_m));
    }
    horn = AbsoluteOrientation(in_lidar, in_camera);
    if (!horn.ok) {
      result->message = "Horn's closed form: " + horn.message;
      return false;
    }
    const auto worst =
        std::max_element(horn.residuals.begin(), horn.residuals.end());
    if (options.max_horn_residual_m <= 0 ||
        *worst <= options.max_horn_residual_m || used->size() <= 3) {
      break;
    }
    const int k = (*used)[worst - horn.residuals.begin()];
    std::ostringstream s;
    s << "left out: Horn residual " << *worst << " m > "
      << options.max_horn_residual_m << " m";
    result->scenes[k].message = s.str();
    result->scenes[k].horn_residual_m = *worst;
    used->erase(used->begin() + (worst - horn.residuals.begin()));
  }
  result->horn_camera_from_lidar = horn.b_from_a;
  result->horn_rms_m = horn.rms;
  for (size_t i = 0; i < used->size(); ++i) {
    result->scenes[(*used)[i]].horn_residual_m = horn.residuals[i];
  }
  return true;
}

// The Ceres problem of the used scenes (solvers/extrinsic_calibration.h):
// one ball a scene, the camera as the left camera, the lidar's centres as
// the lidar measurements, from `camera_from_lidar_initial`.
ExtrinsicProblem ScenesAsBalls(
    const CameraIntrinsics& camera,
    const std::vector<SingleCameraMeasurement>& measurements,
    const std::vector<int>& used, double radius_m,
    const Rigid3d& camera_from_lidar_initial,
    const SingleCameraOptions& options) {
  ExtrinsicProblem problem;
  problem.stereo.left = camera;
  problem.stereo.right = camera;  // unused (use_right_image = false)
  problem.ball_radius_m = radius_m;
  problem.left_from_cloud_initial = camera_from_lidar_initial;
  for (int k : used) {
    const SingleCameraMeasurement& m = measurements[k];
    ExtrinsicBall ball;
    ball.name = m.name;
    ball.centre_left_px = m.image.detection.fit.centre_px;
    ball.centre_left_sigma_px =
        ImageCentreSigmaPx(m.image, options.image_centre_floor_sigma_px);
    ball.centre_in_cloud = m.lidar.centre_in_lidar;
    ball.centre_covariance_m2 =
        LidarCentreCovariance(m.lidar, options.lidar_centre_floor_sigma_m);
    problem.balls.push_back(ball);
  }
  return problem;
}

// One image, the lidar's centres, no walls, tapes or camera planes.
ExtrinsicCalibrationConfig SingleCameraConfig() {
  ExtrinsicCalibrationConfig config;
  config.use_right_image = false;
  config.lidar = LidarResiduals::kCentre;
  config.use_walls = false;
  config.use_tapes = false;
  config.use_camera_planes = false;
  return config;
}

// Per scene: the prediction from the lidar centre (a used scene's solved
// centre, another's measured one), the residual and the image radius; the
// RMS and the median image radius over the scenes used.
void SummariseScenes(const CameraIntrinsics& camera,
                     const std::vector<SingleCameraMeasurement>& measurements,
                     const std::vector<int>& used,
                     const ExtrinsicCalibrationResult& solved,
                     SingleCameraExtrinsicResult* result) {
  double sum_sq = 0;
  std::vector<double> image_radii;
  for (int k = 0; k < static_cast<int>(measurements.size()); ++k) {
    const SingleCameraMeasurement& m = measurements[k];
    SingleCameraSceneResult& s = result->scenes[k];
    const auto it = std::find(used.begin(), used.end(), k);
    s.used = it != used.end();
    if (s.used) s.message = "ok";
    if (!m.lidar.found) continue;
    const Eigen::Vector3d centre_in_lidar =
        s.used ? solved.balls_in_cloud[it - used.begin()]
               : m.lidar.centre_in_lidar;
    const Eigen::Vector3d c = result->camera_from_lidar * centre_in_lidar;
    s.distance_m = c.norm();
    const auto uv = camera.Project(c);
    if (uv) s.predicted_px = *uv;
    if (!m.image.found) continue;
    s.residual_px = s.predicted_px - s.measured_px;
    s.image_radius_m =
        c.norm() * std::sin(m.image.detection.fit.half_angle_rad);
    if (s.used) {
      sum_sq += s.residual_px.squaredNorm();
      image_radii.push_back(s.image_radius_m);
    }
  }
  result->rms_px = std::sqrt(sum_sq / used.size());
  result->image_radius_m = Median(image_radii);
}

}  // namespace

SphereImageOptions GymBallImageOptions() {
  // Measured on example3 (HSV of the 1.5 px-blurred images): the ball's lit
  // upper half has hue 65-180 deg and S 0-0.35 (the highlight S ~ 0, hue
  // arbitrary), its shaded lower half hue 50-58 deg and S 0.40-0.48, like
  // the beige floor (hue 45-60, S 0.40-0.45); the bricks have hue 25-40 and
  // S 0.55-0.70. No single box separates the whole ball: "gym_ball" takes
  // hue 45-200 (the whole ball, merged with the floor when the chair's seat
  // does not separate them), "gym_ball_lit" hue 62-360-20 wrapping through
  // 0 (the lit cap with its highlight, never the floor). The candidate
  // circle only seeds the edge search; the outline is fitted on edge points.
  SphereImageOptions o;
  SphereCue whole;
  whole.name = "gym_ball";
  whole.hue_min_deg = 45.0;
  whole.hue_max_deg = 200.0;
  whole.saturation_max = 0.5;
  whole.value_min = 0.1;
  whole.blur_sigma_px = 1.5;
  SphereCue lit = whole;
  lit.name = "gym_ball_lit";
  lit.hue_min_deg = 62.0;
  lit.hue_max_deg = 20.0;
  o.cues = {whole, lit};
  o.min_radius_px = 80.0;
  o.max_radius_px = 400.0;
  o.mask_open_px = 3;
  o.mask_close_px = 6;
  // The lit cap alone covers ~40 % of the disc and of its outline.
  o.min_fill = 0.3;
  o.min_arc_fraction = 0.3;
  return o;
}

LidarSphereFinderOptions SingleCameraOptions::DefaultLidar() {
  RangeNoiseModel noise;  // a multi-beam lidar: ~1 cm at these ranges
  noise.near_sigma_m = 0.01;
  noise.near_limit_m = 1000.0;
  return LidarSphereFinderOptions::FreeSpheres(0.15, 0.5, noise);
}

bool SingleCameraOptions::Check(std::string* why) const {
  std::ostringstream s;
  std::string sub;
  if (!lidar.Check(&sub)) {
    s << "lidar: " << sub;
  } else if (!image.Check(&sub)) {
    s << "image: " << sub;
  } else if (!solver.Check(&sub)) {
    s << "solver: " << sub;
  } else if (!(std::isfinite(radius_m) && radius_m >= 0.0)) {
    s << "radius_m must be >= 0 (0: estimated)";
  } else if (!(std::isfinite(image_centre_floor_sigma_px) &&
               image_centre_floor_sigma_px >= 0.0)) {
    s << "image_centre_floor_sigma_px must be >= 0";
  } else if (!(std::isfinite(lidar_centre_floor_sigma_m) &&
               lidar_centre_floor_sigma_m >= 0.0)) {
    s << "lidar_centre_floor_sigma_m must be >= 0";
  } else if (!(std::isfinite(max_horn_residual_m) &&
               max_horn_residual_m >= 0.0)) {
    s << "max_horn_residual_m must be >= 0 (0: no gate)";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

LidarSphereMeasurement MeasureLidarSphere(
    const std::vector<Eigen::Vector3d>& points_in_lidar,
    const SingleCameraOptions& options, double known_radius_m) {
  CHECK(std::isfinite(known_radius_m) && known_radius_m >= 0.0);
  LidarSphereMeasurement m;
  if (points_in_lidar.empty()) {
    m.message = "empty cloud";
    return m;
  }
  LidarSphereFinderOptions lidar = options.lidar;
  if (known_radius_m > 0) {
    lidar.detection.radius_m = known_radius_m;
    lidar.sphere_fit.estimate_radius = false;
  }
  const LidarSphereResult r = FindLidarSpheres(points_in_lidar, {}, lidar);
  if (r.spheres.empty()) {
    std::ostringstream s;
    s << "no sphere in the cloud (" << r.num_candidates << " candidate(s)";
    if (!r.rejections.empty()) s << "; first rejection: " << r.rejections[0];
    s << ")";
    m.message = s.str();
    return m;
  }
  const LidarSphere& best = r.spheres.front();  // most points first
  m.found = true;
  m.message = "ok";
  m.centre_in_lidar = best.sphere.centre;
  m.centre_covariance_m2 = best.centre_covariance_m2;
  m.radius_m = best.sphere.radius_m;
  m.radius_sigma_m = best.radius_sigma_m;
  m.radius_held = known_radius_m > 0;
  m.free_radius_m = m.radius_held ? 0.0 : m.radius_m;
  m.num_points = static_cast<int>(best.points.size());
  m.rms_whitened = best.rms_whitened;
  m.points = best.points;
  return m;
}

void RefitLidarWithCommonRadius(
    const std::vector<std::vector<Eigen::Vector3d>>& clouds,
    const SingleCameraOptions& options,
    std::vector<LidarSphereMeasurement>* measurements) {
  CHECK(measurements != nullptr);
  CHECK_EQ(clouds.size(), measurements->size());
  std::vector<double> radii;
  for (const LidarSphereMeasurement& m : *measurements) {
    if (m.found) radii.push_back(m.free_radius_m);
  }
  if (radii.empty()) return;
  const double radius_m =
      options.radius_m > 0 ? options.radius_m : Median(radii);
  for (size_t k = 0; k < clouds.size(); ++k) {
    LidarSphereMeasurement& m = (*measurements)[k];
    if (!m.found) continue;
    LidarSphereMeasurement held =
        MeasureLidarSphere(clouds[k], options, radius_m);
    if (!held.found) continue;
    held.free_radius_m = m.free_radius_m;
    m = held;
  }
}

ImageSphereMeasurement MeasureImageSphere(const cv::Mat& image,
                                          const CameraIntrinsics& camera,
                                          const SingleCameraOptions& options) {
  ImageSphereMeasurement m;
  SphereImageOptions image_options = options.image;
  image_options.radius_m = 0.0;  // the radius is applied by the solver
  const SphereDetectionResult r = DetectSpheres(image, camera, image_options);
  int best = -1;
  for (size_t i = 0; i < r.detections.size(); ++i) {
    if (!r.detections[i].fit.usable) continue;
    if (best < 0 ||
        r.detections[i].fit.num_inliers > r.detections[best].fit.num_inliers) {
      best = static_cast<int>(i);
    }
  }
  if (best < 0) {
    std::ostringstream s;
    s << "no sphere in the image (" << r.num_candidates << " candidate(s)";
    if (!r.rejected.empty()) s << "; first rejection: " << r.rejected[0];
    s << ")";
    m.message = s.str();
    return m;
  }
  m.found = true;
  m.message = "ok";
  m.detection = r.detections[best];
  return m;
}

Eigen::Vector3d CameraInLidar(const Rigid3d& camera_from_lidar) {
  return Inverse(camera_from_lidar).translation;
}

Eigen::Matrix3d CameraInLidarCovariance(
    const Rigid3d& camera_from_lidar,
    const Eigen::Matrix<double, 6, 6>& covariance) {
  // Central differences in the left tangent (exact enough: the map is
  // smooth and the step tiny against its curvature).
  constexpr double kStep = 1e-6;
  Eigen::Matrix<double, 3, 6> jacobian;
  for (int i = 0; i < 6; ++i) {
    Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
    d[i] = kStep;
    jacobian.col(i) = (CameraInLidar(Perturb(camera_from_lidar, d)) -
                       CameraInLidar(Perturb(camera_from_lidar, -d))) /
                      (2 * kStep);
  }
  return jacobian * covariance * jacobian.transpose();
}

SingleCameraExtrinsicResult SolveSingleCamera(
    const CameraIntrinsics& camera,
    const std::vector<SingleCameraMeasurement>& measurements,
    const SingleCameraOptions& options, const std::vector<bool>& use) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(use.empty() || use.size() == measurements.size());
  SingleCameraExtrinsicResult result;
  result.scenes.resize(measurements.size());
  std::vector<int> used = SelectScenes(measurements, use, &result);
  if (used.size() < 3) {
    std::ostringstream s;
    s << "degenerate: " << used.size()
      << " scene(s) with the sphere found in both the cloud and the image; "
         "the extrinsic needs at least 3";
    result.message = s.str();
    return result;
  }

  // The initial value, then the Ceres solve.
  result.radius_m = InitialRadius(measurements, used, options);
  if (!HornInitialValue(measurements, options, &used, &result)) return result;
  const ExtrinsicCalibrationResult solved = CalibrateExtrinsic(
      ScenesAsBalls(camera, measurements, used, result.radius_m,
                    result.horn_camera_from_lidar, options),
      SingleCameraConfig(), options.solver);
  result.summary = solved.summary;
  result.camera_from_lidar = solved.left_from_cloud;
  result.num_scenes_used = static_cast<int>(used.size());
  if (!solved.summary.usable) {
    result.message = "solve: " + solved.summary.message;
    return result;
  }

  // Summarise: the covariance, the camera in the lidar frame, the scenes.
  if (options.solver.compute_covariance) {
    const int i0 = solved.summary.covariance.IndexOf("left_from_cloud_rx");
    CHECK_GE(i0, 0);
    result.covariance =
        solved.summary.covariance.covariance.block<6, 6>(i0, i0);
  }
  result.camera_in_lidar = CameraInLidar(result.camera_from_lidar);
  result.camera_in_lidar_covariance_m2 =
      CameraInLidarCovariance(result.camera_from_lidar, result.covariance);
  SummariseScenes(camera, measurements, used, solved, &result);
  result.usable = true;
  result.message = "ok";
  return result;
}

SingleCameraExtrinsicResult CalibrateSingleCamera(
    const CameraIntrinsics& camera,
    const std::vector<SingleCameraScene>& scenes,
    const SingleCameraOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  std::vector<LidarSphereMeasurement> lidar;
  std::vector<std::vector<Eigen::Vector3d>> clouds;
  for (const SingleCameraScene& scene : scenes) {
    lidar.push_back(MeasureLidarSphere(scene.points_in_lidar, options));
    clouds.push_back(scene.points_in_lidar);
  }
  if (options.refit_with_common_radius) {
    RefitLidarWithCommonRadius(clouds, options, &lidar);
  }
  std::vector<SingleCameraMeasurement> measurements;
  for (size_t k = 0; k < scenes.size(); ++k) {
    SingleCameraMeasurement m;
    m.name = scenes[k].name;
    m.lidar = lidar[k];
    m.image = MeasureImageSphere(scenes[k].image, camera, options);
    measurements.push_back(std::move(m));
  }
  return SolveSingleCamera(camera, measurements, options);
}

LeaveOneOutResult LeaveOneOut(
    const CameraIntrinsics& camera,
    const std::vector<SingleCameraMeasurement>& measurements,
    const SingleCameraOptions& options) {
  const int n = static_cast<int>(measurements.size());
  LeaveOneOutResult result;
  double sum = 0, sum_sq = 0;
  for (int k = 0; k < n; ++k) {
    const SingleCameraMeasurement& m = measurements[k];
    LeaveOneOutScene s;
    s.name = m.name;
    if (!m.Usable()) {
      s.message = !m.lidar.found ? "lidar: " + m.lidar.message
                                 : "image: " + m.image.message;
      result.scenes.push_back(s);
      continue;
    }
    std::vector<bool> use(n, true);
    use[k] = false;
    const SingleCameraExtrinsicResult solved =
        SolveSingleCamera(camera, measurements, options, use);
    if (!solved.usable) {
      s.message = "the solve without this scene: " + solved.message;
      result.scenes.push_back(s);
      continue;
    }
    s.camera_from_lidar = solved.camera_from_lidar;
    s.radius_m = solved.radius_m;
    s.measured_px = m.image.detection.fit.centre_px;
    const Eigen::Vector3d& l = m.lidar.centre_in_lidar;
    const auto uv = camera.Project(solved.camera_from_lidar * l);
    if (!uv) {
      s.message = "the held-out centre is behind the camera";
      result.scenes.push_back(s);
      continue;
    }
    s.predicted_px = *uv;
    s.error_px = (s.predicted_px - s.measured_px).norm();
    // Prediction covariance: the extrinsic's and the held-out lidar
    // centre's (floored), by central differences.
    constexpr double kStepRad = 1e-7, kStepM = 1e-6;
    Eigen::Matrix<double, 2, 6> j_pose;
    for (int i = 0; i < 6; ++i) {
      Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
      d[i] = i < 3 ? kStepRad : kStepM;
      const auto a = camera.Project(Perturb(solved.camera_from_lidar, d) * l);
      const auto b = camera.Project(Perturb(solved.camera_from_lidar, -d) * l);
      CHECK(a && b);
      j_pose.col(i) = (*a - *b) / (2 * d[i]);
    }
    Eigen::Matrix<double, 2, 3> j_centre;
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[i] = kStepM;
      const auto a = camera.Project(solved.camera_from_lidar * (l + d));
      const auto b = camera.Project(solved.camera_from_lidar * (l - d));
      CHECK(a && b);
      j_centre.col(i) = (*a - *b) / (2 * kStepM);
    }
    const Eigen::Matrix2d cov =
        j_pose * solved.covariance * j_pose.transpose() +
        j_centre *
            LidarCentreCovariance(m.lidar, options.lidar_centre_floor_sigma_m) *
            j_centre.transpose();
    s.predicted_sigma_px = std::sqrt(0.5 * cov.trace());
    s.usable = true;
    s.message = "ok";
    ++result.num_usable;
    sum += s.error_px;
    sum_sq += s.error_px * s.error_px;
    result.max_error_px = std::max(result.max_error_px, s.error_px);
    result.scenes.push_back(s);
  }
  if (result.num_usable > 0) {
    result.mean_error_px = sum / result.num_usable;
    result.rms_error_px = std::sqrt(sum_sq / result.num_usable);
  }
  return result;
}

}  // namespace mmcal
