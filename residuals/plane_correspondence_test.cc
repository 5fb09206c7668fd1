#include "residuals/plane_correspondence.h"

#include <cmath>
#include <memory>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
#include <gtest/gtest.h>

#include "calib/core/rigid.h"

namespace mmcal {
namespace {

constexpr double kValueTolerance = 1e-12;
constexpr double kGradientRelativePrecision = 1e-8;

// Identity extrinsic; the lidar's wall z = 2 (n_c = (0, 0, -1), d_c = 2,
// facing the origin). The camera measured the normal (0, 0, -1) too (basis
// t1 = (0, 1, 0), t2 = (1, 0, 0), see below): the predicted normal's
// components on it are zero. Its centroid (0.1, 0.2, 2.03) lies 3 cm behind the
// predicted plane: n . c + d = -2.03 + 2 = -0.03. With covariance diag(s1^2,
// s2^2, 0.01^2) the residuals are (0, 0, -3).
TEST(PlaneCorrespondenceError, HandComputedOffset) {
  const double left_from_cloud[7] = {0, 0, 0, 1, 0, 0, 0};
  const Eigen::Matrix3d covariance =
      Eigen::Vector3d(1e-6, 4e-6, 1e-4).asDiagonal();
  std::unique_ptr<ceres::CostFunction> cost(PlaneCorrespondenceError::Create(
      Eigen::Vector3d(0, 0, -1), 2.0, Eigen::Vector3d(0, 0, -1),
      Eigen::Vector3d(0.1, 0.2, 2.03), covariance));
  const double* params[1] = {left_from_cloud};
  double residuals[3];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 0.0, kValueTolerance);
  EXPECT_NEAR(residuals[1], 0.0, kValueTolerance);
  EXPECT_NEAR(residuals[2], -3.0, kValueTolerance);
}

// The extrinsic turns the cloud by 0.01 rad about the left x axis and moves
// it by t = (0, 0, 0.5): the lidar's plane z = 2 (n_c = (0, 0, -1)) becomes
// n = R n_c = (0, sin 0.01, -cos 0.01) and d = 2 - n . t = 2 + 0.5 cos 0.01.
// PlaneTangentBasis((0, 0, -1)): the least-aligned axis is x (ties go to
// the lower index), t1 = unit(x cross n) = (0, 1, 0), t2 = n x t1 =
// (1, 0, 0). So the raw residual is (sin 0.01, 0, n . c + d) with c =
// (0, 0, 2.5): -2.5 cos 0.01 + 2 + 0.5 cos 0.01 = 2 - 2 cos 0.01. Whitened
// by sigmas (0.001, 0.002, 0.004).
TEST(PlaneCorrespondenceError, HandComputedRotationAndTranslation) {
  const Rigid3d left_from_cloud = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.01, 0, 0), Eigen::Vector3d(0, 0, 0.5));
  const auto params_array = left_from_cloud.ToParams();
  const Eigen::Matrix3d covariance =
      Eigen::Vector3d(1e-6, 4e-6, 16e-6).asDiagonal();
  std::unique_ptr<ceres::CostFunction> cost(PlaneCorrespondenceError::Create(
      Eigen::Vector3d(0, 0, -1), 2.0, Eigen::Vector3d(0, 0, -1),
      Eigen::Vector3d(0, 0, 2.5), covariance));
  const double* params[1] = {params_array.data()};
  double residuals[3];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], std::sin(0.01) / 0.001, 1e-9);
  EXPECT_NEAR(residuals[1], 0.0, 1e-9);
  EXPECT_NEAR(residuals[2], (2 - 2 * std::cos(0.01)) / 0.004, 1e-9);
}

// A full covariance whitens by L^-1 (L L^T = C): the squared norm of the
// residual is the Mahalanobis distance r^T C^-1 r of the raw residual.
TEST(PlaneCorrespondenceError, WhiteningIsTheMahalanobisDistance) {
  const Rigid3d left_from_cloud = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.02, -0.01, 0.03), Eigen::Vector3d(0.05, -0.1, 0.2));
  const auto p = left_from_cloud.ToParams();
  const Eigen::Vector3d n_c = Eigen::Vector3d(-0.7, 0.1, -0.7).normalized();
  const double d_c = 3.0;
  const Eigen::Vector3d n_l = Eigen::Vector3d(-0.68, 0.12, -0.72).normalized();
  const Eigen::Vector3d c_l(0.4, -0.2, 2.6);
  Eigen::Matrix3d a;
  a << 2, 0.3, 0.1, 0.3, 1, -0.2, 0.1, -0.2, 3;
  const Eigen::Matrix3d covariance = 1e-6 * a * a.transpose();
  std::unique_ptr<ceres::CostFunction> cost(
      PlaneCorrespondenceError::Create(n_c, d_c, n_l, c_l, covariance));
  const double* params[1] = {p.data()};
  Eigen::Vector3d residuals;
  ASSERT_TRUE(cost->Evaluate(params, residuals.data(), nullptr));
  const Eigen::Vector3d n = left_from_cloud.rotation * n_c;
  const double d = d_c - n.dot(left_from_cloud.translation);
  Eigen::Vector3d t1, t2;
  PlaneTangentBasis(n_l, &t1, &t2);
  const Eigen::Vector3d raw(t1.dot(n), t2.dot(n), n.dot(c_l) + d);
  EXPECT_NEAR(residuals.squaredNorm(), raw.dot(covariance.ldlt().solve(raw)),
              1e-9 * raw.dot(covariance.ldlt().solve(raw)));
}

// From a stereo measurement struct: the same residual.
TEST(PlaneCorrespondenceError, CreateFromMeasurement) {
  PlaneMeasurement m;
  m.ok = true;
  m.normal_in_left = Eigen::Vector3d(0, 0, -1);
  m.centroid_in_left = Eigen::Vector3d(0.1, 0.2, 2.03);
  m.covariance = Eigen::Vector3d(1e-6, 4e-6, 1e-4).asDiagonal();
  std::unique_ptr<ceres::CostFunction> cost(
      PlaneCorrespondenceError::Create(Eigen::Vector3d(0, 0, -1), 2.0, m));
  const double left_from_cloud[7] = {0, 0, 0, 1, 0, 0, 0};
  const double* params[1] = {left_from_cloud};
  double residuals[3];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[2], -3.0, kValueTolerance);
}

TEST(PlaneCorrespondenceError, GradientCheck) {
  const Rigid3d left_from_cloud = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(-1.2, 0.4, 1.1), Eigen::Vector3d(0.06, 0.1, -0.03));
  auto p = left_from_cloud.ToParams();
  const Eigen::Vector3d n_c = Eigen::Vector3d(-0.7, -0.7, 0.05).normalized();
  // Measured 0.02 rad off the prediction, so that no residual is near zero
  // (the checker compares the Jet and double evaluations relatively).
  const Eigen::Vector3d n_l =
      Eigen::AngleAxisd(0.02, Eigen::Vector3d(0.3, 0.5, 0.8).normalized()) *
      (left_from_cloud.rotation * n_c);
  Eigen::Matrix3d covariance;
  covariance << 4e-8, 1e-9, 2e-10, 1e-9, 9e-8, -1e-10, 2e-10, -1e-10, 1e-7;
  std::unique_ptr<ceres::CostFunction> cost(PlaneCorrespondenceError::Create(
      n_c, 2.7, n_l, Eigen::Vector3d(0.3, -0.1, 2.2), covariance));
  ceres::ProductManifold<ceres::EigenQuaternionManifold,
                         ceres::EuclideanManifold<3>>
      se3{ceres::EigenQuaternionManifold{}, ceres::EuclideanManifold<3>{}};
  const std::vector<const ceres::Manifold*> manifolds = {&se3};
  ceres::NumericDiffOptions numeric;
  ceres::GradientChecker checker(cost.get(), &manifolds, numeric);
  ceres::GradientChecker::ProbeResults results;
  const double* params[1] = {p.data()};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
  // And without manifolds (the ambient 7-vector Jacobian).
  ceres::GradientChecker plain(
      cost.get(),
      static_cast<const std::vector<const ceres::Manifold*>*>(nullptr),
      numeric);
  ceres::GradientChecker::ProbeResults plain_results;
  EXPECT_TRUE(plain.Probe(params, kGradientRelativePrecision, &plain_results))
      << plain_results.error_log;
}

}  // namespace
}  // namespace mmcal
