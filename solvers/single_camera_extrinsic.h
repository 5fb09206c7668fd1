// Single-camera lidar extrinsic from many scenes of one sphere
// (docs/single-camera-extrinsic.md; SphereCalib-style captures: one large ball
// moved to N places, each place seen by the lidar and by one camera).
//
// Problem: find camera_from_lidar (p_in_camera = R p_in_lidar + t) from N
// scenes, each giving the sphere's centre in the lidar frame (a free-radius
// sphere fit of the cloud, solvers/sphere_fit.h, then by default refitted
// with the radius held at the scenes' median: a free radius trades off
// against the centre's depth) and the EXACT image of the
// centre (the sphere cone of calib/spheres/sphere_image.h, not the ellipse's
// centre). The N scenes are N balls of one Ceres problem
// (solvers/extrinsic_calibration.h, LidarResiduals::kCentre, no walls, tapes
// or second image): unknowns camera_from_lidar and the N centres (lidar
// frame); energy sum |(project(camera_from_lidar c_k) - u_k) / s_k|^2 + sum
// (c_k - l_k)^T S_k^-1 (c_k - l_k), robust then trivial loss. This is a PnP
// on the lidar centres, so the radius does not enter the solve; it enters
// the initial value only: Horn's closed form (calib/core/horn.h) on the lidar
// centres against the camera-frame centres r w_k / sqrt(w_k.w_k - 1) with r
// the median of the lidar's per-scene radii. With the solved extrinsic the
// image also gives the radius (|C| sin(half-angle), C the lidar centre in
// the camera frame): an independent check reported per scene.
//
// Uncertainty: the lidar's per-point noise model is optimistic on a real
// multi-beam lidar (range biases differ per ring and are correlated over a
// ring), and the image fit's covariance only carries the edge points'
// scatter, not the shadowed or occluded part of a real ball's outline. Both
// get a floor added in quadrature (lidar_centre_floor_sigma_m,
// image_centre_floor_sigma_px), and the extrinsic's covariance is scaled by
// max(1, sigma0^2) (CalibrateExtrinsic).
//
// Leave-one-out: for each scene, solve on the others and predict the
// held-out sphere's image centre from its lidar centre; the error in px is
// the figure of merit on real data without ground truth.
//
// Frames: `lidar` (the cloud's frame), `camera` (x right, y down, z
// forward). Units: metres, pixels (centres at integer coordinates,
// docs/conventions.md: a MATLAB principal point is 1 px larger), radians.
// Expected failures (no sphere in a cloud or an image, fewer than 3 usable
// scenes, collinear centres, a solve that does not converge) come back as
// usable = false with the reason.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"
#include "calib/spheres/sphere_image.h"
#include "solvers/extrinsic_calibration.h"
#include "solvers/sphere_fit.h"

namespace mmcal {

// One scene: the lidar cloud and the camera's image of the same sphere.
struct SingleCameraScene {
  std::string name;                              // for reports ("S3")
  std::vector<Eigen::Vector3d> points_in_lidar;  // metres
  cv::Mat image;                                 // BGR (CV_8UC3) or grey
};

// Image options for a large grey gym ball (the SphereCalib example3
// captures: a silver-grey ball, imaged green-grey, 150-260 px in radius,
// before red brick, a beige floor and a dark chair): a mask of low
// saturation and hue away from the bricks' red (docs/single-camera-extrinsic.md
// has the colours measured).
SphereImageOptions GymBallImageOptions();

struct SingleCameraOptions {
  // Lidar: free-radius spheres of 0.15-0.5 m, 1 cm range noise.
  LidarSphereFinderOptions lidar = DefaultLidar();
  // Image: the cue and fit options (radius_m is ignored: the radius used is
  // set below).
  SphereImageOptions image = GymBallImageOptions();
  // Sphere radius for the initial value and the camera-frame centres: 0
  // estimates it as the median of the lidar radii of the scenes used.
  double radius_m = 0.0;
  // Added in quadrature to the image centre's sigma (px, per axis).
  double image_centre_floor_sigma_px = 1.0;
  // Added in quadrature to the lidar centre's sigma (m, per axis).
  double lidar_centre_floor_sigma_m = 0.005;
  // Refit the lidar spheres with the median radius (CalibrateSingleCamera;
  // see RefitLidarWithCommonRadius).
  bool refit_with_common_radius = true;
  // A scene whose Horn residual (lidar centre against the camera-frame
  // centre of the initial fit) exceeds this is left out of the solve (a
  // wrong sphere in one sensor), m. 0: no gate.
  double max_horn_residual_m = 0.5;
  ExtrinsicCalibrationOptions solver;  // loss, iterations, covariance
  static LidarSphereFinderOptions DefaultLidar();
  bool Check(std::string* why) const;
};

// The sphere in one scene's cloud (the best candidate: most points).
struct LidarSphereMeasurement {
  bool found = false;
  std::string message;  // "ok" or why not
  Eigen::Vector3d centre_in_lidar = Eigen::Vector3d::Zero();
  Eigen::Matrix3d centre_covariance_m2 = Eigen::Matrix3d::Zero();  // fit's
  double radius_m = 0.0;        // of this fit (the known one when held)
  double radius_sigma_m = 0.0;  // 0 when held
  // The radius of the free-radius fit of this cloud (the radius estimate
  // the scenes' median is taken over).
  double free_radius_m = 0.0;
  bool radius_held = false;  // refitted with a known radius
  int num_points = 0;
  double rms_whitened = 0.0;
  std::vector<int> points;  // indices into the cloud
};

// The sphere in one image (the detection with the most inliers).
struct ImageSphereMeasurement {
  bool found = false;
  std::string message;  // "ok" or why not
  SphereDetection detection;
};

struct SingleCameraMeasurement {
  std::string name;
  LidarSphereMeasurement lidar;
  ImageSphereMeasurement image;
  bool Usable() const { return lidar.found && image.found; }
};

// The sphere of one cloud with its radius free (known_radius_m = 0) or held
// at known_radius_m (then free_radius_m is left 0 for the caller to fill).
LidarSphereMeasurement MeasureLidarSphere(
    const std::vector<Eigen::Vector3d>& points_in_lidar,
    const SingleCameraOptions& options, double known_radius_m = 0.0);
// Refits every found sphere with the radius held at the median of the
// free-radius fits (or options.radius_m when > 0), keeping free_radius_m: a
// free radius trades off against the centre's depth (a radius 1 cm too
// small puts the centre ~1 cm too near along the view), so one radius for
// all scenes removes that per-scene error. `clouds[k]` is measurement k's
// cloud; a scene whose refit fails keeps its free fit.
void RefitLidarWithCommonRadius(
    const std::vector<std::vector<Eigen::Vector3d>>& clouds,
    const SingleCameraOptions& options,
    std::vector<LidarSphereMeasurement>* measurements);
// CHECK-fails on an image whose size is not the camera's (callers check
// user input first).
ImageSphereMeasurement MeasureImageSphere(const cv::Mat& image,
                                          const CameraIntrinsics& camera,
                                          const SingleCameraOptions& options);

// Per scene after a solve.
struct SingleCameraSceneResult {
  std::string name;
  bool used = false;    // in the solve
  std::string message;  // why not used, or "ok"
  Eigen::Vector2d measured_px = Eigen::Vector2d::Zero();   // image centre
  Eigen::Vector2d predicted_px = Eigen::Vector2d::Zero();  // lidar centre
  // predicted - measured, px, with the solved extrinsic (its own scene is
  // in the solve: this is a residual, not a prediction error).
  Eigen::Vector2d residual_px = Eigen::Vector2d::Zero();
  // |lidar centre - camera-frame centre from the image and the radius used|
  // after Horn, m.
  double horn_residual_m = 0.0;
  double lidar_radius_m = 0.0;
  // The radius the image implies with the solved extrinsic: |C| sin(half-
  // angle), C the lidar centre in the camera frame, m.
  double image_radius_m = 0.0;
  double distance_m = 0.0;  // |C|
};

struct SingleCameraExtrinsicResult {
  bool usable = false;  // false: see message
  std::string message;
  Rigid3d camera_from_lidar;
  Rigid3d horn_camera_from_lidar;  // the initial value
  // Of (rx, ry, rz [rad], tx, ty, tz [m]) in the left tangent of
  // docs/conventions.md.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  // The camera's optical centre in the lidar frame and its covariance (m^2).
  Eigen::Vector3d camera_in_lidar = Eigen::Vector3d::Zero();
  Eigen::Matrix3d camera_in_lidar_covariance_m2 = Eigen::Matrix3d::Zero();
  double radius_m = 0.0;        // used for the initial value
  double image_radius_m = 0.0;  // median of the scenes' image radii
  int num_scenes_used = 0;
  double rms_px = 0.0;  // per point, over the scenes used
  double horn_rms_m = 0.0;
  std::vector<SingleCameraSceneResult> scenes;  // input order
  ExtrinsicCalibrationSummary summary;          // of the Ceres solve
};

// Solves from measurements; `use` (empty: all) leaves scenes out (a
// scene not used is still predicted). CHECK-fails on invalid options or a
// `use` of the wrong size.
SingleCameraExtrinsicResult SolveSingleCamera(
    const CameraIntrinsics& camera,
    const std::vector<SingleCameraMeasurement>& measurements,
    const SingleCameraOptions& options, const std::vector<bool>& use = {});

// Measures every scene and solves.
SingleCameraExtrinsicResult CalibrateSingleCamera(
    const CameraIntrinsics& camera,
    const std::vector<SingleCameraScene>& scenes,
    const SingleCameraOptions& options);

// The held-out scene's prediction.
struct LeaveOneOutScene {
  std::string name;
  bool usable = false;  // the scene was measurable and the 7-scene solve too
  std::string message;
  Eigen::Vector2d measured_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d predicted_px = Eigen::Vector2d::Zero();
  double error_px = 0.0;  // |predicted - measured|
  // 1-sigma of the prediction from the extrinsic's covariance and the held-
  // out lidar centre's (floored) covariance, px (sqrt of the 2x2 trace / 2).
  double predicted_sigma_px = 0.0;
  Rigid3d camera_from_lidar;  // of the solve without this scene
  double radius_m = 0.0;      // estimated without this scene
};

struct LeaveOneOutResult {
  std::vector<LeaveOneOutScene> scenes;  // input order
  int num_usable = 0;
  double mean_error_px = 0.0;  // over the usable scenes
  double max_error_px = 0.0;
  double rms_error_px = 0.0;
};

// For every usable scene: solve on the others (the radius estimated on
// them too) and predict it.
LeaveOneOutResult LeaveOneOut(
    const CameraIntrinsics& camera,
    const std::vector<SingleCameraMeasurement>& measurements,
    const SingleCameraOptions& options);

// The optical centre in the lidar frame, -R^T t, and its covariance from
// the 6x6 covariance of camera_from_lidar (left tangent).
Eigen::Vector3d CameraInLidar(const Rigid3d& camera_from_lidar);
Eigen::Matrix3d CameraInLidarCovariance(
    const Rigid3d& camera_from_lidar,
    const Eigen::Matrix<double, 6, 6>& covariance);

}  // namespace mmcal
