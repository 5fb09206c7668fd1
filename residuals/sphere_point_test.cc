#include "residuals/sphere_point.h"

#include <memory>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/manifold.h>
#include <ceres/sphere_manifold.h>
#include <gtest/gtest.h>

namespace mmcal {
namespace {

constexpr double kValueTolerance = 1e-12;  // whitened, dimensionless
constexpr double kGradientRelativePrecision = 1e-8;

// The checker's numeric derivatives (Ridders) start from a step of 1 % of
// the parameter: 16 mm for a centre 1.6 m away, as large as the 20 mm ball
// itself, and the extrapolation does not recover. Start at 0.01 %.
ceres::NumericDiffOptions SmallSteps() {
  ceres::NumericDiffOptions options;
  options.ridders_relative_initial_step_size = 1e-4;
  return options;
}

// Centre (1, 2, 3), radius 0.5, point (1, 2, 4): distance 1, so the point is
// 0.5 m outside; with sigma 0.1 m the residual is 5.
TEST(SpherePointResidual, HandComputedValue) {
  const double centre[3] = {1, 2, 3};
  const double radius[1] = {0.5};
  std::unique_ptr<ceres::CostFunction> cost(
      SpherePointResidual::Create(Eigen::Vector3d(1, 2, 4), 0.1));
  const double* params[2] = {centre, radius};
  double residual;
  ASSERT_TRUE(cost->Evaluate(params, &residual, nullptr));
  EXPECT_NEAR(residual, 5.0, kValueTolerance);
  // Inside: (0.6, 2, 3) is 0.4 from the centre, 0.1 inside: -1.
  std::unique_ptr<ceres::CostFunction> inside(
      SpherePointResidual::Create(Eigen::Vector3d(0.6, 2, 3), 0.1));
  ASSERT_TRUE(inside->Evaluate(params, &residual, nullptr));
  EXPECT_NEAR(residual, -1.0, kValueTolerance);
}

TEST(SpherePointResidual, PointAtTheCentreFailsTheEvaluation) {
  const double centre[3] = {1, 2, 3};
  const double radius[1] = {0.5};
  std::unique_ptr<ceres::CostFunction> cost(
      SpherePointResidual::Create(Eigen::Vector3d(1, 2, 3), 0.1));
  const double* params[2] = {centre, radius};
  double residual;
  EXPECT_FALSE(cost->Evaluate(params, &residual, nullptr));
}

// Plane z = 1 (n = (0, 0, 1), d = -1); the point (5, 6, 3) is 2 m in front;
// sigma 0.5 m gives 4.
TEST(PlanePointResidual, HandComputedValue) {
  const double normal[3] = {0, 0, 1};
  const double offset[1] = {-1};
  std::unique_ptr<ceres::CostFunction> cost(
      PlanePointResidual::Create(Eigen::Vector3d(5, 6, 3), 0.5));
  const double* params[2] = {normal, offset};
  double residual;
  ASSERT_TRUE(cost->Evaluate(params, &residual, nullptr));
  EXPECT_NEAR(residual, 4.0, kValueTolerance);
}

// A 20 mm ball whose centre is 50 mm in front of the plane z = 0 floats
// 30 mm off it: with sigma 10 mm the prior's residual is 3; touching, 0.
TEST(SphereOnPlanePrior, HandComputedValue) {
  double centre[3] = {0.3, -0.2, 0.05};
  const double radius[1] = {0.02};
  const double normal[3] = {0, 0, 1};
  const double offset[1] = {0};
  std::unique_ptr<ceres::CostFunction> cost(SphereOnPlanePrior::Create(0.01));
  const double* params[4] = {centre, radius, normal, offset};
  double residual;
  ASSERT_TRUE(cost->Evaluate(params, &residual, nullptr));
  EXPECT_NEAR(residual, 3.0, kValueTolerance);
  centre[2] = 0.02;
  ASSERT_TRUE(cost->Evaluate(params, &residual, nullptr));
  EXPECT_NEAR(residual, 0.0, kValueTolerance);
}

TEST(SpherePointResidual, GradientCheck) {
  const double centre[3] = {1.6, -0.3, 0.2};
  const double radius[1] = {0.02};
  std::unique_ptr<ceres::CostFunction> cost(
      SpherePointResidual::Create(Eigen::Vector3d(1.585, -0.31, 0.21), 0.017));
  ceres::GradientChecker checker(
      cost.get(),
      static_cast<const std::vector<const ceres::Manifold*>*>(nullptr),
      SmallSteps());
  ceres::GradientChecker::ProbeResults results;
  const double* params[2] = {centre, radius};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

// The normal on its manifold, as the ball-with-wall fit uses it.
TEST(PlanePointResidual, GradientCheckOnTheSphereManifold) {
  const Eigen::Vector3d n = Eigen::Vector3d(-0.7, -0.71, 0.02).normalized();
  const double normal[3] = {n.x(), n.y(), n.z()};
  const double offset[1] = {1.4};
  std::unique_ptr<ceres::CostFunction> cost(
      PlanePointResidual::Create(Eigen::Vector3d(1.0, 0.95, 0.3), 0.015));
  ceres::SphereManifold<3> sphere;
  ceres::EuclideanManifold<1> line;
  const std::vector<const ceres::Manifold*> manifolds = {&sphere, &line};
  ceres::GradientChecker checker(cost.get(), &manifolds, SmallSteps());
  ceres::GradientChecker::ProbeResults results;
  const double* params[2] = {normal, offset};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

TEST(SphereOnPlanePrior, GradientCheck) {
  const Eigen::Vector3d n = Eigen::Vector3d(-0.7, 0.71, -0.01).normalized();
  const double normal[3] = {n.x(), n.y(), n.z()};
  const double offset[1] = {1.399};
  const double centre[3] = {1.41, 0.54, 0.33};
  const double radius[1] = {0.021};
  std::unique_ptr<ceres::CostFunction> cost(SphereOnPlanePrior::Create(0.001));
  ceres::EuclideanManifold<3> space;
  ceres::EuclideanManifold<1> line;
  ceres::SphereManifold<3> sphere;
  const std::vector<const ceres::Manifold*> manifolds = {&space, &line, &sphere,
                                                         &line};
  ceres::GradientChecker checker(cost.get(), &manifolds, SmallSteps());
  ceres::GradientChecker::ProbeResults results;
  const double* params[4] = {centre, radius, normal, offset};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

}  // namespace
}  // namespace mmcal
