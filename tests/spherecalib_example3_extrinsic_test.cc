// Single-camera extrinsics (docs/single-camera-extrinsic.md) on the real
// SphereCalib example3 captures (../shared/data/README.md): a gym ball of
// radius "about 0.3 m" in 8 scenes, one multi-beam lidar, two cameras C1 and C2
// (pinhole, MATLAB principal points, 1 px subtracted for mmcal's pixel-centre
// convention, docs/conventions.md). No ground truth: each camera is judged
// by leave-one-scene-out prediction (calibrate on 7, predict the held-out
// sphere's image centre from its lidar centre) and the two cameras by the
// consistency of their lidar-frame positions and of the radius.
// Frames: `lidar` (the clouds'), each camera's own. Units: metres, pixels.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "solvers/single_camera_extrinsic.h"
#include "tests/shared_data.h"

namespace mmcal {
namespace {

// Tolerances, justified in docs/single-camera-extrinsic.md from the
// measured figures (printed below; numbers as of the first run).
// Leave-one-out image-centre error. The prediction's own 1-sigma (the
// 7-scene extrinsic's covariance and the held-out lidar centre's floored
// covariance) is 4.0-5.6 px per axis, i.e. a mean |error| of ~6 px is
// expected; measured mean 4.9 (camera 1) and 4.6 px (camera 2), max 9.4
// and 7.3 px. Bounds: 8 px mean, 15 px max (about 3 sigma), and no scene
// beyond kMaxLooSigmas of its own predicted sigma (measured at most 2.0).
constexpr double kMaxLooMeanErrorPx = 8.0;
constexpr double kMaxLooMaxErrorPx = 15.0;
constexpr double kMaxLooSigmas = 3.5;
// The 8-scene fit: RMS of the image centres (measured 0.23 px for both;
// the image floor sigma is 1 px) and the variance factor (measured 0.57).
constexpr double kMaxFitRmsPx = 1.0;
constexpr double kMaxVarianceFactor = 2.0;
// Radius "around 0.3 m" (the median of the free lidar fits: 0.2988 m).
constexpr double kMinRadiusM = 0.28;
constexpr double kMaxRadiusM = 0.32;
// The radius the images imply through the solved extrinsic (|C| sin of the
// cone's half-angle) is an independent measurement: measured 0.3175 and
// 0.3180 m, i.e. 6 % above the lidar's 0.2988 m, in every scene (image
// radii 0.315-0.323 m, lidar 0.282-0.305 m). A scale disagreement between
// the given focal lengths and the lidar's metric ranges, or a lidar radius
// biased low; not resolved here. Bound: within 2.5 cm of each other.
constexpr double kMaxImageRadiusDifferenceM = 0.025;
// The two cameras: measured 361 mm apart (+-~45 mm per axis from each
// camera's covariance), optical axes 3.3 deg apart. Plausible for two
// cameras beside each other: 5 cm to 1 m, axes within 10 deg.
constexpr double kMinCameraDistanceM = 0.05;
constexpr double kMaxCameraDistanceM = 1.0;
constexpr double kMaxAxisAngleDeg = 10.0;

using testing_data::ReadXyzDoubles;

std::string DataDir() {
  return testing_data::SharedDataDir() + "/spherecalib_example3";
}

// The stored files do NOT keep one camera per label: the background (the
// brick wall above the ball, phase correlation of rows 0-299) shows two
// fixed viewpoints 145 px apart, and C1_S2, C1_S3, C1_S4, C1_S6 are seen
// from the viewpoint of C2_S1, C2_S5, C2_S7, C2_S8 and vice versa (the
// other 8 files share C1_S1's, correlation peak 0.31-0.58 against
// 0.01-0.17 across). Calibrating per label mixes two cameras (measured:
// leave-one-out 22.5 and 28.8 px mean, 51 and 59 px max; see the second
// test). Here camera 1 is the
// viewpoint of C1_S1 and camera 2 the other; which intrinsics belong to
// which viewpoint cannot be told from the data (f differs by 0.4 %, u0 by
// 45 px, absorbed by a 0.6 deg rotation), so C1's go with C1_S1's.
constexpr int kFileLabel[2][8] = {{1, 2, 2, 2, 1, 2, 1, 1},
                                  {2, 1, 1, 1, 2, 1, 2, 2}};

CameraIntrinsics Camera(int c) {
  CameraIntrinsics camera;
  camera.width = 1280;
  camera.height = 1024;
  // README.md, MATLAB principal point minus 1.
  if (c == 1) {
    camera.params = {4531.30997046,
                     4528.79588913,
                     658.85523905 - 1,
                     619.00512588 - 1,
                     0,
                     0,
                     0,
                     0,
                     0};
  } else {
    camera.params = {4548.39599417,
                     4544.40781968,
                     704.21566631 - 1,
                     610.2315252 - 1,
                     0,
                     0,
                     0,
                     0,
                     0};
  }
  return camera;
}

TEST(SphereCalibExample3Extrinsic, LeaveOneSceneOutBothCameras) {
  MMCAL_SKIP_WITHOUT_SHARED_DATA("spherecalib_example3");
  const auto start = std::chrono::steady_clock::now();
  const SingleCameraOptions options;
  constexpr int kScenes = 8;
  std::vector<LidarSphereMeasurement> lidar(kScenes);
  std::vector<std::vector<Eigen::Vector3d>> clouds(kScenes);
  for (int k = 0; k < kScenes; ++k) {
    const std::string path =
        DataDir() + "/scans/L1_S" + std::to_string(k + 1) + ".xyz";
    clouds[k] = ReadXyzDoubles(path);
    ASSERT_GT(clouds[k].size(), 10000u) << path;
    lidar[k] = MeasureLidarSphere(clouds[k], options);
    ASSERT_TRUE(lidar[k].found) << path << ": " << lidar[k].message;
  }
  const std::vector<LidarSphereMeasurement> lidar_free = lidar;
  if (options.refit_with_common_radius) {
    RefitLidarWithCommonRadius(clouds, options, &lidar);
  }
  for (int k = 0; k < kScenes; ++k) {
    const Eigen::Vector3d shift =
        lidar[k].centre_in_lidar - lidar_free[k].centre_in_lidar;
    std::printf(
        "lidar S%d: centre (%.4f %.4f %.4f) m, free radius %.4f +- %.4f m, "
        "held %.4f m: centre moved %.1f mm (%.1f mm along the lidar ray), "
        "%d points, 1-sigma (%.1f %.1f %.1f) mm\n",
        k + 1, lidar[k].centre_in_lidar.x(), lidar[k].centre_in_lidar.y(),
        lidar[k].centre_in_lidar.z(), lidar_free[k].radius_m,
        lidar_free[k].radius_sigma_m, lidar[k].radius_m, 1e3 * shift.norm(),
        1e3 * shift.dot(lidar_free[k].centre_in_lidar.normalized()),
        lidar[k].num_points,
        1e3 * std::sqrt(lidar[k].centre_covariance_m2(0, 0)),
        1e3 * std::sqrt(lidar[k].centre_covariance_m2(1, 1)),
        1e3 * std::sqrt(lidar[k].centre_covariance_m2(2, 2)));
  }

  Rigid3d camera_from_lidar[2];
  for (int c = 1; c <= 2; ++c) {
    const CameraIntrinsics camera = Camera(c);
    std::vector<SingleCameraMeasurement> measurements(kScenes);
    for (int k = 0; k < kScenes; ++k) {
      // The file of physical camera c in scene k (see kFileLabel).
      const int label = kFileLabel[c - 1][k];
      const std::string path = DataDir() + "/images/C" + std::to_string(label) +
                               "_S" + std::to_string(k + 1) + ".png";
      const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
      ASSERT_FALSE(image.empty()) << path;
      measurements[k].name = "S" + std::to_string(k + 1);
      measurements[k].lidar = lidar[k];
      measurements[k].image = MeasureImageSphere(image, camera, options);
      ASSERT_TRUE(measurements[k].image.found)
          << path << ": " << measurements[k].image.message;
      const SphereImageFit& fit = measurements[k].image.detection.fit;
      std::printf(
          "C%d S%d: centre (%.2f %.2f) px +- (%.3f %.3f), ellipse centre "
          "(%.2f %.2f), semi-axes %.1f %.1f px, RMS %.2f px, %d inliers, "
          "cue %s\n",
          c, k + 1, fit.centre_px.x(), fit.centre_px.y(),
          fit.CentreSigmaPx().x(), fit.CentreSigmaPx().y(),
          fit.ellipse_centre_px.x(), fit.ellipse_centre_px.y(),
          fit.ellipse_undistorted.semi_major_px,
          fit.ellipse_undistorted.semi_minor_px, fit.ellipse_rms_px,
          fit.num_inliers, measurements[k].image.detection.cue_name.c_str());
    }

    const SingleCameraExtrinsicResult all =
        SolveSingleCamera(camera, measurements, options);
    ASSERT_TRUE(all.usable) << all.message;
    EXPECT_EQ(all.num_scenes_used, kScenes);
    camera_from_lidar[c - 1] = all.camera_from_lidar;
    const Eigen::Vector3d sigma_m =
        all.camera_in_lidar_covariance_m2.diagonal().cwiseSqrt();
    const Eigen::Matrix<double, 6, 1> pose_sigma =
        all.covariance.diagonal().cwiseSqrt();
    std::printf(
        "C%d, 8 scenes: camera in lidar (%.4f %.4f %.4f) m +- (%.1f %.1f "
        "%.1f) mm; rotation 1-sigma (%.3f %.3f %.3f) deg; RMS %.2f px; Horn "
        "RMS %.1f mm; radius %.4f m (lidar median), %.4f m (image median); "
        "variance factor %.2f\n",
        c, all.camera_in_lidar.x(), all.camera_in_lidar.y(),
        all.camera_in_lidar.z(), 1e3 * sigma_m.x(), 1e3 * sigma_m.y(),
        1e3 * sigma_m.z(), pose_sigma[0] * 180 / M_PI,
        pose_sigma[1] * 180 / M_PI, pose_sigma[2] * 180 / M_PI, all.rms_px,
        1e3 * all.horn_rms_m, all.radius_m, all.image_radius_m,
        all.summary.variance_factor);
    for (const SingleCameraSceneResult& s : all.scenes) {
      std::printf(
          "  %s: residual (%+.2f %+.2f) px, Horn %.1f mm, distance %.3f m, "
          "radius lidar %.4f image %.4f m\n",
          s.name.c_str(), s.residual_px.x(), s.residual_px.y(),
          1e3 * s.horn_residual_m, s.distance_m, s.lidar_radius_m,
          s.image_radius_m);
    }
    EXPECT_LT(all.rms_px, kMaxFitRmsPx);
    EXPECT_LT(all.summary.variance_factor, kMaxVarianceFactor);
    EXPECT_GT(all.radius_m, kMinRadiusM);
    EXPECT_LT(all.radius_m, kMaxRadiusM);
    EXPECT_NEAR(all.image_radius_m, all.radius_m, kMaxImageRadiusDifferenceM);

    const LeaveOneOutResult loo = LeaveOneOut(camera, measurements, options);
    ASSERT_EQ(loo.num_usable, kScenes);
    for (const LeaveOneOutScene& s : loo.scenes) {
      std::printf(
          "  C%d LOO %s: predicted (%.2f %.2f) measured (%.2f %.2f) px, "
          "error %.2f px (predicted 1-sigma %.2f px), radius %.4f m\n",
          c, s.name.c_str(), s.predicted_px.x(), s.predicted_px.y(),
          s.measured_px.x(), s.measured_px.y(), s.error_px,
          s.predicted_sigma_px, s.radius_m);
      EXPECT_LT(s.error_px, kMaxLooSigmas * s.predicted_sigma_px)
          << "C" << c << " " << s.name;
    }
    std::printf("C%d LOO: mean %.2f px, max %.2f px, RMS %.2f px\n", c,
                loo.mean_error_px, loo.max_error_px, loo.rms_error_px);
    EXPECT_LT(loo.mean_error_px, kMaxLooMeanErrorPx) << "C" << c;
    EXPECT_LT(loo.max_error_px, kMaxLooMaxErrorPx) << "C" << c;
  }

  // The all-in-one call gives the same camera 1.
  {
    std::vector<SingleCameraScene> scenes(kScenes);
    for (int k = 0; k < kScenes; ++k) {
      scenes[k].name = "S" + std::to_string(k + 1);
      scenes[k].points_in_lidar = clouds[k];
      scenes[k].image = cv::imread(DataDir() + "/images/C" +
                                       std::to_string(kFileLabel[0][k]) + "_S" +
                                       std::to_string(k + 1) + ".png",
                                   cv::IMREAD_COLOR);
    }
    const SingleCameraExtrinsicResult one =
        CalibrateSingleCamera(Camera(1), scenes, options);
    ASSERT_TRUE(one.usable) << one.message;
    constexpr double kSameM = 1e-9;
    EXPECT_LT(
        LeftTangentError(one.camera_from_lidar, camera_from_lidar[0]).norm(),
        kSameM);
  }

  const Eigen::Vector3d c1 = CameraInLidar(camera_from_lidar[0]);
  const Eigen::Vector3d c2 = CameraInLidar(camera_from_lidar[1]);
  const double distance_m = (c1 - c2).norm();
  const Eigen::Vector3d axis1 =
      camera_from_lidar[0].rotation.inverse() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d axis2 =
      camera_from_lidar[1].rotation.inverse() * Eigen::Vector3d::UnitZ();
  const double axis_deg =
      std::acos(std::min(1.0, axis1.dot(axis2))) * 180 / M_PI;
  const Rigid3d c2_from_c1 =
      camera_from_lidar[1] * Inverse(camera_from_lidar[0]);
  std::printf(
      "C1 at (%.4f %.4f %.4f), C2 at (%.4f %.4f %.4f) m in the lidar frame: "
      "%.1f mm apart; optical axes %.2f deg apart; C2_from_C1 t = (%.4f %.4f "
      "%.4f) m\n",
      c1.x(), c1.y(), c1.z(), c2.x(), c2.y(), c2.z(), 1e3 * distance_m,
      axis_deg, c2_from_c1.translation.x(), c2_from_c1.translation.y(),
      c2_from_c1.translation.z());
  EXPECT_GT(distance_m, kMinCameraDistanceM);
  EXPECT_LT(distance_m, kMaxCameraDistanceM);
  EXPECT_LT(axis_deg, kMaxAxisAngleDeg);
  const double elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  std::printf("run time %.1f s\n", elapsed_s);
}

// The files as labelled (C<c>_S<k> for camera c in every scene): each
// label's set mixes the two viewpoints (kFileLabel), and leave-one-out
// shows it. Measured: C1 mean 22.5 px, max 51.0 px; C2 mean 28.8, max
// 59.1 px (per scene the two labels' errors often point opposite ways). The
// test asserts the labels are worse than the regrouped cameras by a wide
// margin: if the data set is ever corrected, this fails and kFileLabel
// must become the identity.
TEST(SphereCalibExample3Extrinsic, AsLabelledFilesMixTwoViewpoints) {
  MMCAL_SKIP_WITHOUT_SHARED_DATA("spherecalib_example3");
  constexpr double kMinMixedMeanErrorPx = 2 * kMaxLooMeanErrorPx;
  SingleCameraOptions options;
  constexpr int kScenes = 8;
  std::vector<LidarSphereMeasurement> lidar(kScenes);
  std::vector<std::vector<Eigen::Vector3d>> clouds(kScenes);
  for (int k = 0; k < kScenes; ++k) {
    clouds[k] = ReadXyzDoubles(DataDir() + "/scans/L1_S" +
                               std::to_string(k + 1) + ".xyz");
    lidar[k] = MeasureLidarSphere(clouds[k], options);
    ASSERT_TRUE(lidar[k].found) << lidar[k].message;
  }
  RefitLidarWithCommonRadius(clouds, options, &lidar);
  for (int c = 1; c <= 2; ++c) {
    const CameraIntrinsics camera = Camera(c);
    std::vector<SingleCameraMeasurement> measurements(kScenes);
    for (int k = 0; k < kScenes; ++k) {
      const std::string path = DataDir() + "/images/C" + std::to_string(c) +
                               "_S" + std::to_string(k + 1) + ".png";
      measurements[k].name = "S" + std::to_string(k + 1);
      measurements[k].lidar = lidar[k];
      measurements[k].image = MeasureImageSphere(
          cv::imread(path, cv::IMREAD_COLOR), camera, options);
      ASSERT_TRUE(measurements[k].image.found) << path;
    }
    const LeaveOneOutResult loo = LeaveOneOut(camera, measurements, options);
    ASSERT_EQ(loo.num_usable, kScenes);
    std::printf("as labelled, C%d LOO:", c);
    for (const LeaveOneOutScene& s : loo.scenes) {
      std::printf(" %s %.1f", s.name.c_str(), s.error_px);
    }
    std::printf(" px; mean %.2f px, max %.2f px\n", loo.mean_error_px,
                loo.max_error_px);
    EXPECT_GT(loo.mean_error_px, kMinMixedMeanErrorPx) << "C" << c;
  }
}

}  // namespace
}  // namespace mmcal
