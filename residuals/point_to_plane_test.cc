// The axis-offset point-to-plane residual: hand-computed values, agreement
// with calib/lidar/lidar_model.h's PointInCloud, the batch cost against the
// autodiff functor, and both against numeric differences on their manifolds.
#include "residuals/point_to_plane.h"

#include <memory>
#include <random>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/sphere_manifold.h>
#include <gtest/gtest.h>

#include "calib/lidar/lidar_model.h"

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kValueTolerance = 1e-12;
constexpr double kGradientRelativePrecision = 1e-8;
constexpr double kBatchTolerance = 1e-12;

double Evaluate(ceres::CostFunction* cost, const double* axis,
                const double* normal, double offset) {
  const double* params[3] = {axis, normal, &offset};
  double residual = 0;
  EXPECT_TRUE(cost->Evaluate(params, &residual, nullptr));
  return residual;
}

// No tilt, scanner 10 mm along x and -20 mm along z off the axis; r = 2 m
// along the beam alpha = 0, servo at 90 deg: servo point (2.01, 0, -0.02)
// turns to (0.02, 0, 2.01) (x' = cos b x - sin b z, z' = sin b x + cos b z),
// the beam to u = (0, 0, 1), the scanner's centre to (0.02, 0, 0.01).
// Against the plane z = 2 (n = (0, 0, 1), d = -2): distance 0.01 m along the
// beam, sigma 5 mm: residual 2.
TEST(LidarPointToPlaneError, HandComputedOffset) {
  const double axis[4] = {0, 0, 0.01, -0.02};
  const double normal[3] = {0, 0, 1};
  std::unique_ptr<ceres::CostFunction> cost(
      LidarPointToPlaneError::Create(2.0, 0.0, 90 * kDeg, 0.005));
  EXPECT_NEAR(Evaluate(cost.get(), axis, normal, -2.0), 2.0, kValueTolerance);
  // Against the plane x + z = 2 (n = (1, 0, 1) / sqrt 2, d = -sqrt 2), met
  // at 45 deg: the beam from (0.02, 0, 0.01) reaches it at z = 1.98, a range
  // of 1.97 m; the measured 2 m is 30 mm long: residual 6 (the distance is
  // 0.03 / sqrt 2).
  const double normal_xz[3] = {M_SQRT1_2, 0, M_SQRT1_2};
  EXPECT_NEAR(Evaluate(cost.get(), axis, normal_xz, -M_SQRT2), 6.0, 1e-10);
}

// A 90 deg tilt about z turns the beam along x (r = 2) onto y, which the
// servo does not move: p = (0, 2 + ty, 0) whatever beta. Against y = 1.5
// with sigma 0.1 m: residual 5; with the gauge ty = 0.1 m: 6.
TEST(LidarPointToPlaneError, HandComputedTiltAndGauge) {
  const double axis[4] = {0, 90 * kDeg, 0, 0};
  const double normal[3] = {0, 1, 0};
  std::unique_ptr<ceres::CostFunction> cost(
      LidarPointToPlaneError::Create(2.0, 0.0, 37 * kDeg, 0.1));
  EXPECT_NEAR(Evaluate(cost.get(), axis, normal, -1.5), 5.0, 1e-12);
  AxisGauge gauge;
  gauge.translation_y_m = 0.1;
  std::unique_ptr<ceres::CostFunction> with_gauge(
      LidarPointToPlaneError::Create(2.0, 0.0, 37 * kDeg, 0.1, gauge));
  EXPECT_NEAR(Evaluate(with_gauge.get(), axis, normal, -1.5), 6.0, 1e-12);
}

// The residual is the signed distance of PointInCloud's point, over sigma.
TEST(LidarPointToPlaneError, AgreesWithPointInCloud) {
  AxisGauge gauge;
  gauge.rotation_y_rad = 0.3 * kDeg;
  gauge.translation_y_m = -0.002;
  const std::array<double, 4> axis = {0.8 * kDeg, -1.2 * kDeg, 0.0095, -0.0073};
  const Rigid3d servo_from_lidar = ServoFromLidarFromAxisParams(axis, gauge);
  AxisGauge back;
  const std::array<double, 4> again =
      AxisParamsFromServoFromLidar(servo_from_lidar, &back);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(again[k], axis[k], 1e-15);
  EXPECT_NEAR(back.rotation_y_rad, gauge.rotation_y_rad, 1e-15);
  EXPECT_NEAR(back.translation_y_m, gauge.translation_y_m, 1e-15);
  const Eigen::Vector3d normal = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const double offset = -1.7, sigma = 0.012;
  const double r = 2.3, alpha = 0.7, beta = -0.4;
  const Eigen::Vector3d p = PointInCloud(r, alpha, beta, servo_from_lidar);
  const Eigen::Vector3d u = PointInCloud(1.0, alpha, beta, servo_from_lidar) -
                            PointInCloud(0.0, alpha, beta, servo_from_lidar);
  std::unique_ptr<ceres::CostFunction> cost(
      LidarPointToPlaneError::Create(r, alpha, beta, sigma, gauge));
  EXPECT_NEAR(Evaluate(cost.get(), axis.data(), normal.data(), offset),
              (normal.dot(p) + offset) / normal.dot(u) / sigma, 1e-10);
  // Flipping the plane's sign changes nothing.
  const Eigen::Vector3d flipped = -normal;
  EXPECT_NEAR(Evaluate(cost.get(), axis.data(), flipped.data(), -offset),
              (normal.dot(p) + offset) / normal.dot(u) / sigma, 1e-10);
}

// Random returns whose beams meet the plane `normal` at less than 70 deg
// incidence under the mount `axis` (the solver keeps grazing ones out).
std::vector<PlanePointMeasurement> RandomMeasurements(
    int count, uint64_t seed, const Eigen::Vector3d& normal,
    const std::array<double, 4>& axis) {
  const Rigid3d servo_from_lidar = ServoFromLidarFromAxisParams(axis);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> range(0.5, 4.0), alpha(-2.0, 2.0),
      beta(-1.5, 1.5), sigma(0.005, 0.04);
  std::vector<PlanePointMeasurement> out;
  while (static_cast<int>(out.size()) < count) {
    PlanePointMeasurement m;
    m.range_m = range(rng);
    m.alpha_rad = alpha(rng);
    m.beta_rad = beta(rng);
    m.range_sigma_m = sigma(rng);
    const Eigen::Vector3d u =
        PointInCloud(1.0, m.alpha_rad, m.beta_rad, servo_from_lidar) -
        PointInCloud(0.0, m.alpha_rad, m.beta_rad, servo_from_lidar);
    if (std::abs(normal.dot(u)) > std::cos(70 * kDeg)) out.push_back(m);
  }
  return out;
}

// The batch cost equals the autodiff functor point by point, values and
// Jacobians.
TEST(LidarPlanePointsCost, MatchesTheAutodiffFunctor) {
  AxisGauge gauge;
  gauge.rotation_y_rad = 0.01;
  gauge.translation_y_m = 0.003;
  const double axis[4] = {0.014, -0.021, 0.0095, -0.0073};
  const Eigen::Vector3d normal = Eigen::Vector3d(-0.6, 0.2, 0.77).normalized();
  const std::vector<PlanePointMeasurement> points =
      RandomMeasurements(50, 5, normal, {axis[0], axis[1], axis[2], axis[3]});
  const LidarPlanePointsCost batch(points, gauge);
  const double offset = 2.1;
  const double* params[3] = {axis, normal.data(), &offset};
  std::vector<double> res(points.size()), ja(4 * points.size()),
      jn(3 * points.size()), jd(points.size());
  double* jacobians[3] = {ja.data(), jn.data(), jd.data()};
  ASSERT_TRUE(batch.Evaluate(params, res.data(), jacobians));
  for (size_t k = 0; k < points.size(); ++k) {
    std::unique_ptr<ceres::CostFunction> one(LidarPointToPlaneError::Create(
        points[k].range_m, points[k].alpha_rad, points[k].beta_rad,
        points[k].range_sigma_m, gauge));
    double r1, a1[4], n1[3], d1[1];
    double* j1[3] = {a1, n1, d1};
    ASSERT_TRUE(one->Evaluate(params, &r1, j1));
    EXPECT_NEAR(res[k], r1, kBatchTolerance * std::max(1.0, std::abs(r1)));
    for (int i = 0; i < 4; ++i)
      EXPECT_NEAR(ja[4 * k + i], a1[i], 1e-9 * std::max(1.0, std::abs(a1[i])))
          << "point " << k << " axis " << i;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(jn[3 * k + i], n1[i], 1e-9);
    EXPECT_NEAR(jd[k], d1[0], 1e-12);
  }
  // Zero tilt takes the series branch of the left Jacobian.
  const double flat[4] = {0, 0, 0.01, 0.0};
  const LidarPlanePointsCost no_gauge(points, AxisGauge());
  const double* flat_params[3] = {flat, normal.data(), &offset};
  ASSERT_TRUE(no_gauge.Evaluate(flat_params, res.data(), jacobians));
  std::unique_ptr<ceres::CostFunction> one(LidarPointToPlaneError::Create(
      points[0].range_m, points[0].alpha_rad, points[0].beta_rad,
      points[0].range_sigma_m));
  double r1, a1[4], n1[3], d1[1];
  double* j1[3] = {a1, n1, d1};
  ASSERT_TRUE(one->Evaluate(flat_params, &r1, j1));
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(ja[i], a1[i], 1e-9);
}

TEST(LidarPointToPlaneError, GradientCheck) {
  std::unique_ptr<ceres::CostFunction> cost(
      LidarPointToPlaneError::Create(2.7, -1.1, 0.6, 0.02));
  const double axis[4] = {0.014, -0.021, 0.0095, -0.0073};
  const Eigen::Vector3d normal = Eigen::Vector3d(0.4, 0.6, -0.7).normalized();
  const double offset = 1.3;
  ceres::EuclideanManifold<4> axis_manifold;
  ceres::SphereManifold<3> normal_manifold;
  ceres::EuclideanManifold<1> offset_manifold;
  const std::vector<const ceres::Manifold*> manifolds = {
      &axis_manifold, &normal_manifold, &offset_manifold};
  ceres::GradientChecker checker(cost.get(), &manifolds,
                                 ceres::NumericDiffOptions());
  ceres::GradientChecker::ProbeResults results;
  const double* params[3] = {axis, normal.data(), &offset};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

TEST(LidarPlanePointsCost, GradientCheck) {
  const double axis[4] = {0.3, -0.2, 0.05, 0.02};  // large tilts too
  const Eigen::Vector3d normal = Eigen::Vector3d(0.1, -0.9, 0.4).normalized();
  const LidarPlanePointsCost batch(
      RandomMeasurements(20, 9, normal, {axis[0], axis[1], axis[2], axis[3]}),
      AxisGauge());
  const double offset = -0.8;
  ceres::GradientChecker checker(
      &batch, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr),
      ceres::NumericDiffOptions());
  ceres::GradientChecker::ProbeResults results;
  const double* params[3] = {axis, normal.data(), &offset};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

// (axis - prior) / sigma: tilt 0.01 rad over a prior of 0 with sigma 0.1:
// 0.1; offset 0.02 m over 0.01 with sigma 0.05: 0.2.
TEST(AxisPriorError, HandComputedValueAndGradient) {
  std::unique_ptr<ceres::CostFunction> cost(AxisPriorError::Create(
      {0.0, 0.001, 0.01, -0.01}, {0.1, 0.1, 0.05, 0.05}));
  const double axis[4] = {0.01, 0.001, 0.02, -0.02};
  const double* params[1] = {axis};
  double r[4];
  ASSERT_TRUE(cost->Evaluate(params, r, nullptr));
  EXPECT_NEAR(r[0], 0.1, kValueTolerance);
  EXPECT_NEAR(r[1], 0.0, kValueTolerance);
  EXPECT_NEAR(r[2], 0.2, kValueTolerance);
  EXPECT_NEAR(r[3], -0.2, kValueTolerance);
  ceres::GradientChecker checker(
      cost.get(),
      static_cast<const std::vector<const ceres::Manifold*>*>(nullptr),
      ceres::NumericDiffOptions());
  ceres::GradientChecker::ProbeResults results;
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

// psi(r)^2 is Ceres's rho(r^2) for both kernels, and psi' its derivative.
TEST(PointRobustifier, SquaresToCeresLosses) {
  for (auto [kernel, loss] :
       {std::pair<PointRobustifier::Kernel, ceres::LossFunction*>{
            PointRobustifier::Kernel::kHuber, new ceres::HuberLoss(2.0)},
        {PointRobustifier::Kernel::kCauchy, new ceres::CauchyLoss(2.0)}}) {
    std::unique_ptr<ceres::LossFunction> owned(loss);
    PointRobustifier robust;
    robust.kernel = kernel;
    robust.scale = 2.0;
    for (double r : {-7.0, -2.5, -1.0, 0.0, 1e-12, 0.3, 1.9, 2.0, 2.1, 9.0}) {
      double psi, dpsi, rho[3];
      robust.Apply(r, &psi, &dpsi);
      owned->Evaluate(r * r, rho);
      EXPECT_NEAR(psi * psi, rho[0], 1e-12 * std::max(1.0, rho[0])) << r;
      EXPECT_EQ(psi < 0, r < 0) << r;
      constexpr double h = 1e-6;
      double lo, hi, unused;
      robust.Apply(r - h, &lo, &unused);
      robust.Apply(r + h, &hi, &unused);
      EXPECT_NEAR(dpsi, (hi - lo) / (2 * h), 1e-6) << r;
    }
  }
}

// With the Huber kernel the batch's residuals are psi of the plain ones,
// and its Jacobians pass the numeric check with points beyond the kink.
TEST(LidarPlanePointsCost, HuberKernel) {
  const std::vector<PlanePointMeasurement> points =
      RandomMeasurements(20, 9, Eigen::Vector3d(0.1, -0.9, 0.4).normalized(),
                         {0.01, -0.02, 0.05, 0.02});
  PointRobustifier huber;
  huber.kernel = PointRobustifier::Kernel::kHuber;
  huber.scale = 1.0;
  const LidarPlanePointsCost plain(points, AxisGauge());
  const LidarPlanePointsCost robust(points, AxisGauge(), huber);
  const double axis[4] = {0.01, -0.02, 0.05, 0.02};
  const Eigen::Vector3d normal = Eigen::Vector3d(0.1, -0.9, 0.4).normalized();
  const double offset = -0.8;
  const double* params[3] = {axis, normal.data(), &offset};
  std::vector<double> r_plain(points.size()), r_robust(points.size());
  ASSERT_TRUE(plain.Evaluate(params, r_plain.data(), nullptr));
  ASSERT_TRUE(robust.Evaluate(params, r_robust.data(), nullptr));
  int beyond = 0;
  for (size_t k = 0; k < points.size(); ++k) {
    double psi, dpsi;
    huber.Apply(r_plain[k], &psi, &dpsi);
    EXPECT_NEAR(r_robust[k], psi, 1e-12);
    beyond += std::abs(r_plain[k]) > huber.scale;
  }
  EXPECT_GT(beyond, 5);  // the check below covers the outer branch
  // GradientChecker differentiates by Ridders' method over the whole
  // residual vector from a first step of 1 % of each parameter, which takes
  // some residual across the kink at |r| = a and spoils the column for all;
  // start from a small step instead.
  ceres::NumericDiffOptions numeric;
  numeric.ridders_relative_initial_step_size = 1e-5;
  ceres::GradientChecker checker(
      &robust, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr),
      numeric);
  ceres::GradientChecker::ProbeResults results;
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

}  // namespace
}  // namespace mmcal
