// Unit tests of the single-camera extrinsic (solvers/single_camera_extrinsic.h)
// on synthetic measurements: a camera 4.5 m behind the lidar looking at 8
// sphere placements 5-7 m away (the SphereCalib example3 layout), lidar
// centres and image centres with seeded noise; the solve, leave-one-out,
// the degenerate and outlier cases, the camera position's covariance, and
// the gym-ball cue on a rendered image.
// Frames: `lidar`, `camera` (x right, y down, z forward). Units: metres, px.
#include "solvers/single_camera_extrinsic.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace mmcal {
namespace {

constexpr double kRadiusM = 0.3;
constexpr double kLidarNoiseM = 0.004;  // per axis, the synthetic centres'
constexpr double kImageNoisePx = 0.3;   // per axis

CameraIntrinsics TestCamera() {
  CameraIntrinsics camera;
  camera.width = 1280;
  camera.height = 1024;
  camera.params = {4500.0, 4500.0, 640.0, 512.0, 0, 0, 0, 0, 0};
  return camera;
}

// The camera 4.5 m behind the lidar (lidar y forward), looking along +y.
Rigid3d TruthCameraFromLidar() {
  // camera z = lidar y, camera x = lidar x, camera y = -lidar z, then a
  // small extra rotation.
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(
          Eigen::AngleAxisd(0.02, Eigen::Vector3d(1, 2, 3).normalized())) *
      Eigen::Quaterniond(r);
  const Eigen::Vector3d camera_in_lidar(0.3, -4.5, 0.6);
  return Rigid3d(q, -(q * camera_in_lidar));
}

std::vector<Eigen::Vector3d> TruthCentresInLidar() {
  return {{1.7, 2.5, 0.0},  {1.5, 2.2, -0.03}, {2.1, 1.3, -0.01},
          {1.7, 0.7, 0.04}, {2.2, 1.4, -0.03}, {1.9, 2.5, -0.08},
          {1.5, 0.9, 0.18}, {1.9, 0.8, 0.17}};
}

// A measurement of a sphere at centre_in_lidar, seen through
// camera_from_lidar, with noise drawn from `rng` (none when rng is null).
SingleCameraMeasurement Measure(const CameraIntrinsics& camera,
                                const Rigid3d& camera_from_lidar,
                                const Eigen::Vector3d& centre_in_lidar,
                                std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  auto noise = [&](double sigma) { return rng ? sigma * normal(*rng) : 0.0; };
  SingleCameraMeasurement m;
  m.lidar.found = true;
  m.lidar.message = "ok";
  m.lidar.centre_in_lidar =
      centre_in_lidar + Eigen::Vector3d(noise(kLidarNoiseM),
                                        noise(kLidarNoiseM),
                                        noise(kLidarNoiseM));
  m.lidar.centre_covariance_m2 =
      kLidarNoiseM * kLidarNoiseM * Eigen::Matrix3d::Identity();
  m.lidar.radius_m = kRadiusM + noise(0.005);
  m.lidar.free_radius_m = m.lidar.radius_m;
  const Eigen::Vector3d c = camera_from_lidar * centre_in_lidar;
  SphereImageFit& fit = m.image.detection.fit;
  fit.usable = true;
  fit.w = SphereConeW(c, kRadiusM);
  fit.direction_in_cam = fit.w.normalized();
  fit.half_angle_rad = std::asin(kRadiusM / c.norm());
  fit.centre_px = *camera.Project(c) +
                  Eigen::Vector2d(noise(kImageNoisePx), noise(kImageNoisePx));
  fit.centre_covariance_px2 =
      kImageNoisePx * kImageNoisePx * Eigen::Matrix2d::Identity();
  m.image.found = true;
  m.image.message = "ok";
  return m;
}

std::vector<SingleCameraMeasurement> MeasureAll(std::mt19937_64* rng) {
  const CameraIntrinsics camera = TestCamera();
  const Rigid3d truth = TruthCameraFromLidar();
  std::vector<SingleCameraMeasurement> measurements;
  const std::vector<Eigen::Vector3d> centres = TruthCentresInLidar();
  for (size_t k = 0; k < centres.size(); ++k) {
    measurements.push_back(Measure(camera, truth, centres[k], rng));
    measurements.back().name = "S" + std::to_string(k + 1);
  }
  return measurements;
}

// The synthetic noise is what the options' floors should model.
SingleCameraOptions TestOptions() {
  SingleCameraOptions options;
  options.image_centre_floor_sigma_px = 0.0;
  options.lidar_centre_floor_sigma_m = 0.0;
  return options;
}

TEST(SingleCameraExtrinsic, NoiseFreeRecoversTruth) {
  constexpr double kExactM = 1e-6, kExactRad = 1e-8, kExactPx = 1e-4;
  const CameraIntrinsics camera = TestCamera();
  const std::vector<SingleCameraMeasurement> measurements = MeasureAll(nullptr);
  const SingleCameraExtrinsicResult r =
      SolveSingleCamera(camera, measurements, TestOptions());
  ASSERT_TRUE(r.usable) << r.message;
  const Rigid3d truth = TruthCameraFromLidar();
  const Eigen::Matrix<double, 6, 1> e =
      LeftTangentError(r.camera_from_lidar, truth);
  EXPECT_LT(e.head<3>().norm(), kExactRad);
  EXPECT_LT(e.tail<3>().norm(), kExactM);
  EXPECT_EQ(r.num_scenes_used, 8);
  EXPECT_NEAR(r.radius_m, kRadiusM, 1e-12);  // median of equal radii
  EXPECT_NEAR(r.image_radius_m, kRadiusM, kExactM);
  EXPECT_LT(r.rms_px, kExactPx);
  // Horn with the true radius is exact too.
  EXPECT_LT(r.horn_rms_m, kExactM);
  const LeaveOneOutResult loo =
      LeaveOneOut(camera, measurements, TestOptions());
  EXPECT_EQ(loo.num_usable, 8);
  EXPECT_LT(loo.max_error_px, kExactPx);
}

TEST(SingleCameraExtrinsic, NoisyWithinThreeSigmaAndLeaveOneOutHonest) {
  // Within 3 reported sigma per coordinate, and the leave-one-out errors
  // within 3.5 predicted sigmas (a 2D error beyond 3.5 sigma: p = 0.2 %).
  constexpr double kSigmas = 3.0;
  constexpr double kLooSigmas = 3.5;
  const CameraIntrinsics camera = TestCamera();
  std::mt19937_64 rng(7);
  const std::vector<SingleCameraMeasurement> measurements = MeasureAll(&rng);
  const SingleCameraExtrinsicResult r =
      SolveSingleCamera(camera, measurements, TestOptions());
  ASSERT_TRUE(r.usable) << r.message;
  const Eigen::Matrix<double, 6, 1> e =
      LeftTangentError(r.camera_from_lidar, TruthCameraFromLidar());
  const Eigen::Matrix<double, 6, 1> sigma = r.covariance.diagonal().cwiseSqrt();
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(sigma[i], 0.0) << i;
    EXPECT_LT(std::abs(e[i]), kSigmas * sigma[i]) << i;
  }
  const Eigen::Vector3d camera_error =
      r.camera_in_lidar - CameraInLidar(TruthCameraFromLidar());
  const Eigen::Vector3d camera_sigma =
      r.camera_in_lidar_covariance_m2.diagonal().cwiseSqrt();
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(camera_error[i]), kSigmas * camera_sigma[i]) << i;
  }
  const LeaveOneOutResult loo =
      LeaveOneOut(camera, measurements, TestOptions());
  ASSERT_EQ(loo.num_usable, 8);
  for (const LeaveOneOutScene& s : loo.scenes) {
    ASSERT_TRUE(s.usable) << s.message;
    EXPECT_GT(s.predicted_sigma_px, 0.0);
    EXPECT_LT(s.error_px, kLooSigmas * s.predicted_sigma_px) << s.name;
  }
  EXPECT_NEAR(loo.max_error_px,
              std::max_element(loo.scenes.begin(), loo.scenes.end(),
                               [](const auto& a, const auto& b) {
                                 return a.error_px < b.error_px;
                               })
                  ->error_px,
              1e-12);
}

TEST(SingleCameraExtrinsic, TooFewScenesIsReported) {
  const CameraIntrinsics camera = TestCamera();
  std::vector<SingleCameraMeasurement> measurements = MeasureAll(nullptr);
  for (size_t k = 2; k < measurements.size(); ++k) {
    measurements[k].image.found = false;
    measurements[k].image.message = "no sphere in the image";
  }
  const SingleCameraExtrinsicResult r =
      SolveSingleCamera(camera, measurements, TestOptions());
  EXPECT_FALSE(r.usable);
  EXPECT_NE(r.message.find("at least 3"), std::string::npos) << r.message;
  EXPECT_NE(r.scenes[4].message.find("image"), std::string::npos);
  // Left out by the caller.
  std::vector<bool> use(8, false);
  use[0] = use[1] = true;
  EXPECT_FALSE(
      SolveSingleCamera(camera, MeasureAll(nullptr), TestOptions(), use)
          .usable);
}

TEST(SingleCameraExtrinsic, WrongSphereIsGatedOut) {
  const CameraIntrinsics camera = TestCamera();
  std::vector<SingleCameraMeasurement> measurements = MeasureAll(nullptr);
  // Scene 3's image shows a sphere 1 m from where the lidar saw it.
  measurements[2] =
      Measure(camera, TruthCameraFromLidar(),
              TruthCentresInLidar()[2] + Eigen::Vector3d(1.0, 0, 0), nullptr);
  measurements[2].lidar.centre_in_lidar = TruthCentresInLidar()[2];
  const SingleCameraExtrinsicResult r =
      SolveSingleCamera(camera, measurements, TestOptions());
  ASSERT_TRUE(r.usable) << r.message;
  EXPECT_EQ(r.num_scenes_used, 7);
  EXPECT_FALSE(r.scenes[2].used);
  EXPECT_NE(r.scenes[2].message.find("Horn"), std::string::npos);
  const Eigen::Matrix<double, 6, 1> e =
      LeftTangentError(r.camera_from_lidar, TruthCameraFromLidar());
  EXPECT_LT(e.norm(), 1e-6);
  // Predicted where the lidar centre projects, 1 m (~700 px) off the image.
  EXPECT_GT(r.scenes[2].residual_px.norm(), 100.0);
}

TEST(SingleCameraExtrinsic, CameraInLidarCovarianceMatchesFirstOrder) {
  // c = -R^T t; with R' = Exp(r) R and t' = t + dt (left tangent),
  // dc = -R^T [t]x r - R^T dt.
  constexpr double kTolerance = 1e-9;
  const Rigid3d camera_from_lidar = TruthCameraFromLidar();
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Random();
  const Eigen::Matrix<double, 6, 6> covariance = a * a.transpose() * 1e-4;
  const Eigen::Matrix3d rt =
      camera_from_lidar.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d t = camera_from_lidar.translation;
  Eigen::Matrix3d t_cross;
  t_cross << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Eigen::Matrix<double, 3, 6> j;
  j << -rt * t_cross, -rt;
  const Eigen::Matrix3d expected = j * covariance * j.transpose();
  const Eigen::Matrix3d got =
      CameraInLidarCovariance(camera_from_lidar, covariance);
  EXPECT_LT((got - expected).norm(), kTolerance * (1.0 + expected.norm()));
  EXPECT_LT((CameraInLidar(camera_from_lidar) - Eigen::Vector3d(0.3, -4.5, 0.6))
                .norm(),
            1e-12);
}

TEST(SingleCameraExtrinsic, OptionsCheck) {
  SingleCameraOptions options;
  std::string why;
  EXPECT_TRUE(options.Check(&why)) << why;
  options.radius_m = -1;
  EXPECT_FALSE(options.Check(&why));
  EXPECT_NE(why.find("radius_m"), std::string::npos);
  options = SingleCameraOptions();
  options.lidar_centre_floor_sigma_m = std::nan("");
  EXPECT_FALSE(options.Check(&why));
}

TEST(SingleCameraExtrinsic, GymBallCueFindsARenderedBall) {
  // A grey ball (S ~0.1, hue ~100 deg) before brick red on a 640 x 512
  // image, the outline the exact sphere cone (SphereOutlinePx), anti-
  // aliased. The centre image point within kCentrePx of the true one.
  constexpr double kCentrePx = 0.3;
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 512;
  camera.params = {2000.0, 2000.0, 319.5, 255.5, 0, 0, 0, 0, 0};
  const Eigen::Vector3d centre_in_cam(0.5, 0.2, 5.0);  // ~120 px in radius
  const Eigen::Vector3d w = SphereConeW(centre_in_cam, kRadiusM);
  const std::vector<Eigen::Vector2d> outline = SphereOutlinePx(camera, w, 720);
  cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(40, 60, 150));
  constexpr int kShift = 4;  // sub-pixel vertices
  std::vector<cv::Point> polygon;
  for (const Eigen::Vector2d& p : outline) {
    polygon.emplace_back(static_cast<int>(std::lround(p.x() * (1 << kShift))),
                         static_cast<int>(std::lround(p.y() * (1 << kShift))));
  }
  cv::fillPoly(image, std::vector<std::vector<cv::Point>>{polygon},
               cv::Scalar(150, 170, 155), cv::LINE_AA, kShift);
  const ImageSphereMeasurement m =
      MeasureImageSphere(image, camera, SingleCameraOptions());
  ASSERT_TRUE(m.found) << m.message;
  const Eigen::Vector2d truth = *camera.Project(centre_in_cam);
  EXPECT_LT((m.detection.fit.centre_px - truth).norm(), kCentrePx)
      << m.detection.fit.centre_px.transpose() << " vs " << truth.transpose();
}

}  // namespace
}  // namespace mmcal
