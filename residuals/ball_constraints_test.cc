#include "residuals/ball_constraints.h"

#include <memory>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/manifold.h>
#include <gtest/gtest.h>

namespace mmcal {
namespace {

constexpr double kValueTolerance = 1e-12;
constexpr double kGradientRelativePrecision = 1e-8;

// Balls at (0, 0, 0) and (0.3, 0.4, 0): 0.5 m apart; taped 0.498 m with
// sigma 1 mm: residual (0.5 - 0.498) / 0.001 = 2.
TEST(TapeDistanceError, HandComputedValue) {
  const double a[3] = {0, 0, 0};
  const double b[3] = {0.3, 0.4, 0};
  std::unique_ptr<ceres::CostFunction> cost(
      TapeDistanceError::Create(0.498, 0.001));
  const double* params[2] = {a, b};
  double residual;
  ASSERT_TRUE(cost->Evaluate(params, &residual, nullptr));
  EXPECT_NEAR(residual, 2.0, 1e-9);
}

// Covariance diag(1, 4, 9) mm^2: an offset of (1, 2, 3) mm whitens to
// (1, 1, 1).
TEST(BallCentreMeasurementError, HandComputedValue) {
  const double ball[3] = {1.001, 2.002, 3.003};
  const Eigen::Matrix3d covariance =
      Eigen::Vector3d(1e-6, 4e-6, 9e-6).asDiagonal();
  std::unique_ptr<ceres::CostFunction> cost(
      BallCentreMeasurementError::Create(Eigen::Vector3d(1, 2, 3), covariance));
  const double* params[1] = {ball};
  double residuals[3];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 1.0, 1e-9);
  EXPECT_NEAR(residuals[1], 1.0, 1e-9);
  EXPECT_NEAR(residuals[2], 1.0, 1e-9);
}

// The whitened residual's squared norm is the Mahalanobis distance for a
// correlated covariance too.
TEST(BallCentreMeasurementError, WhitensACorrelatedCovariance) {
  Eigen::Matrix3d covariance;
  covariance << 4e-6, 1e-6, 0, 1e-6, 3e-6, -1e-6, 0, -1e-6, 2e-6;
  const Eigen::Vector3d measured(0.5, -0.2, 1.4);
  const Eigen::Vector3d delta(0.002, -0.001, 0.0015);
  const Eigen::Vector3d ball = measured + delta;
  std::unique_ptr<ceres::CostFunction> cost(
      BallCentreMeasurementError::Create(measured, covariance));
  const double* params[1] = {ball.data()};
  Eigen::Vector3d residuals;
  ASSERT_TRUE(cost->Evaluate(params, residuals.data(), nullptr));
  EXPECT_NEAR(residuals.squaredNorm(), delta.dot(covariance.inverse() * delta),
              1e-9);
}

TEST(BallConstraints, GradientCheck) {
  const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
  {
    std::unique_ptr<ceres::CostFunction> cost(
        TapeDistanceError::Create(0.4, 0.001));
    ceres::GradientChecker checker(cost.get(), no_manifolds,
                                   ceres::NumericDiffOptions());
    ceres::GradientChecker::ProbeResults results;
    const double a[3] = {1.1, -0.2, 0.3};
    const double b[3] = {1.4, 0.1, 0.65};
    const double* params[2] = {a, b};
    EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
        << results.error_log;
  }
}

}  // namespace
}  // namespace mmcal
