#include "residuals/sphere_centre_projection.h"

#include <memory>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
#include <gtest/gtest.h>

namespace mmcal {
namespace {

using Model = BrownConradyModel;

constexpr double kValueTolerance = 1e-10;
constexpr double kGradientRelativePrecision = 1e-8;

CameraIntrinsics Pinhole() {
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 400, 320, 240, 0, 0, 0, 0, 0};
  return camera;
}

// Identity extrinsic, ball at (0.1, -0.05, 2) in the cloud = left frame:
// u = 500 * 0.05 + 320 = 345, v = 400 * (-0.025) + 240 = 230. Observed at
// (344, 232) with sigma 0.5 px: residuals (1 / 0.5, -2 / 0.5) = (2, -4).
TEST(SphereCentreProjectionError, HandComputedValueLeft) {
  const double left_from_cloud[7] = {0, 0, 0, 1, 0, 0, 0};
  const double ball[3] = {0.1, -0.05, 2.0};
  std::unique_ptr<ceres::CostFunction> cost(
      SphereCentreProjectionError<Model>::Create(
          Pinhole(), Rigid3d(), Eigen::Vector2d(344, 232), 0.5));
  const double* params[2] = {left_from_cloud, ball};
  double residuals[2];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 2.0, kValueTolerance);
  EXPECT_NEAR(residuals[1], -4.0, kValueTolerance);
}

// The right camera 0.12 m to the left camera's +x (right_from_left
// translation -0.12), and left_from_cloud shifting by +1 m in z: the ball at
// (0.1, -0.05, 1) in the cloud is (-0.02, -0.05, 2) in the right camera, so
// u = 500 * (-0.01) + 320 = 315, v = 230.
TEST(SphereCentreProjectionError, HandComputedValueRight) {
  const double left_from_cloud[7] = {0, 0, 0, 1, 0, 0, 1.0};
  const double ball[3] = {0.1, -0.05, 1.0};
  const Rigid3d right_from_left = Rigid3d::FromAngleAxis(
      Eigen::Vector3d::Zero(), Eigen::Vector3d(-0.12, 0, 0));
  std::unique_ptr<ceres::CostFunction> cost(
      SphereCentreProjectionError<Model>::Create(
          Pinhole(), right_from_left, Eigen::Vector2d(315, 230), 1.0));
  const double* params[2] = {left_from_cloud, ball};
  double residuals[2];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 0.0, kValueTolerance);
  EXPECT_NEAR(residuals[1], 0.0, kValueTolerance);
}

TEST(SphereCentreProjectionError, BehindTheCameraFailsTheEvaluation) {
  const double left_from_cloud[7] = {0, 0, 0, 1, 0, 0, 0};
  const double ball[3] = {0.0, 0.0, -2.0};
  std::unique_ptr<ceres::CostFunction> cost(
      SphereCentreProjectionError<Model>::Create(Pinhole(), Rigid3d(),
                                                 Eigen::Vector2d(0, 0), 1.0));
  const double* params[2] = {left_from_cloud, ball};
  double residuals[2];
  EXPECT_FALSE(cost->Evaluate(params, residuals, nullptr));
}

TEST(SphereCentreProjectionError, GradientCheck) {
  CameraIntrinsics camera;
  camera.width = 1280;
  camera.height = 720;
  camera.params = {755.7, 749.4, 671.3, 279.4, -0.25, 0.05, 0.0008, -0.0011, 0};
  const Rigid3d right_from_left =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.0079, 0.0276, -0.0196),
                             Eigen::Vector3d(-0.12, -0.0003, -0.0008));
  const auto left_from_cloud =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(1.2, -1.1, 1.3),
                             Eigen::Vector3d(0.06, 0.1, -0.03))
          .ToParams();
  const double ball[3] = {1.6, 0.4, 0.3};
  std::unique_ptr<ceres::CostFunction> cost(
      SphereCentreProjectionError<Model>::Create(
          camera, right_from_left, Eigen::Vector2d(600, 300), 0.2));
  ceres::ProductManifold<ceres::EigenQuaternionManifold,
                         ceres::EuclideanManifold<3>>
      pose_manifold;
  ceres::EuclideanManifold<3> point_manifold;
  const std::vector<const ceres::Manifold*> manifolds = {&pose_manifold,
                                                         &point_manifold};
  ceres::GradientChecker checker(cost.get(), &manifolds,
                                 ceres::NumericDiffOptions());
  ceres::GradientChecker::ProbeResults results;
  const double* params[2] = {left_from_cloud.data(), ball};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

}  // namespace
}  // namespace mmcal
