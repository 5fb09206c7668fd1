#include "solvers/covariance.h"

#include <random>

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
#include <gtest/gtest.h>

#include "calib/core/rigid.h"

namespace mmcal {
namespace {

constexpr double kAgreement = 1e-8;  // relative, between the two algorithms

// r_i = y_i - (a x_i + b): straight-line fit with slope a reported and the
// intercept b a nuisance parameter.
struct LineResidual {
  LineResidual(double x, double y) : x(x), y(y) {}
  template <typename T>
  bool operator()(const T* a, const T* b, T* r) const {
    r[0] = T(y) - (a[0] * T(x) + b[0]);
    return true;
  }
  double x, y;
};

// Hand-computable: var(a) = sigma^2 / sum (x - mean x)^2.
TEST(Covariance, LineFitSlopeMatchesTheTextbookFormula) {
  double a = 0.5, b = -1.0;
  ceres::Problem problem;
  const std::vector<double> xs = {0, 1, 2, 3, 4};  // mean 2, Sxx = 10
  for (double x : xs) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<LineResidual, 1, 1, 1>(
            new LineResidual(x, 2 * x + 1)),
        nullptr, &a, &b);
  }
  CovarianceBlock slope;
  slope.block = &a;
  slope.names = {"a"};
  slope.units = {""};
  slope.free_indices = {0};
  const double sigma2 = 0.25;
  for (auto algorithm : {CovarianceAlgorithm::kDenseNormal,
                         CovarianceAlgorithm::kCeresSparseQr}) {
    const CovarianceReport r =
        ComputeCovarianceReport(&problem, {slope}, sigma2, 1, algorithm);
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_NEAR(r.covariance(0, 0), sigma2 / 10.0, 1e-12);
    EXPECT_DOUBLE_EQ(r.values(0), 0.5);
  }
}

// Both parameters enter only as a + b: the report names them.
struct SumResidual {
  template <typename T>
  bool operator()(const T* a, const T* b, T* r) const {
    r[0] = a[0] + b[0] - T(1);
    return true;
  }
};

TEST(Covariance, RankDeficiencyNamesTheUnobservableParameters) {
  double a = 0.3, b = 0.7;
  ceres::Problem problem;
  for (int i = 0; i < 3; ++i) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<SumResidual, 1, 1, 1>(new SumResidual),
        nullptr, &a, &b);
  }
  CovarianceBlock ba{&a, false, {"a"}, {""}, {0}, ""};
  CovarianceBlock bb{&b, false, {"b"}, {""}, {0}, ""};
  for (auto algorithm : {CovarianceAlgorithm::kDenseNormal,
                         CovarianceAlgorithm::kCeresSparseQr}) {
    const CovarianceReport r =
        ComputeCovarianceReport(&problem, {ba, bb}, 1.0, 1, algorithm);
    EXPECT_FALSE(r.ok);
    ASSERT_EQ(r.unobservable.size(), 1u);
    EXPECT_NE(r.unobservable[0].find("a + b"), std::string::npos)
        << r.unobservable[0];
  }
}

// Points seen from a pose: the pose covariance from both algorithms agrees,
// and the quaternion block comes out in the full-angle tangent (twice
// Ceres's half-angle sigma).
struct PointResidual {
  explicit PointResidual(const Eigen::Vector3d& p_in_a,
                         const Eigen::Vector3d& p_in_b)
      : p_in_a(p_in_a), p_in_b(p_in_b) {}
  template <typename T>
  bool operator()(const T* b_from_a, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(b_from_a);
    const Eigen::Matrix<T, 3, 1> t(b_from_a[4], b_from_a[5], b_from_a[6]);
    const Eigen::Matrix<T, 3, 1> pred = q * p_in_a.cast<T>() + t;
    for (int k = 0; k < 3; ++k) r[k] = pred[k] - T(p_in_b[k]);
    return true;
  }
  Eigen::Vector3d p_in_a, p_in_b;
};

TEST(Covariance, PoseBlockAlgorithmsAgreeAndUseTheFullAngleTangent) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0.0, 1.0);
  const Rigid3d truth = Rigid3d::FromAngleAxis(Eigen::Vector3d(0.1, 0.2, -0.3),
                                               Eigen::Vector3d(1, 2, 3));
  auto pose = truth.ToParams();
  ceres::Problem problem;
  for (int i = 0; i < 30; ++i) {
    const Eigen::Vector3d p(g(rng), g(rng), g(rng));
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<PointResidual, 3, 7>(
            new PointResidual(p, truth * p)),
        nullptr, pose.data());
  }
  problem.SetManifold(pose.data(),
                      new ceres::ProductManifold<ceres::EigenQuaternionManifold,
                                                 ceres::EuclideanManifold<3>>);
  CovarianceBlock b;
  b.block = pose.data();
  b.is_pose = true;
  b.pose_prefix = "b_from_a_";
  const CovarianceReport dense = ComputeCovarianceReport(
      &problem, {b}, 1.0, 1, CovarianceAlgorithm::kDenseNormal);
  const CovarianceReport qr = ComputeCovarianceReport(
      &problem, {b}, 1.0, 1, CovarianceAlgorithm::kCeresSparseQr);
  ASSERT_TRUE(dense.ok && qr.ok);
  EXPECT_LT((dense.covariance - qr.covariance).norm(),
            kAgreement * qr.covariance.norm());
  EXPECT_EQ(dense.names[0], "b_from_a_rx");
  // Translation sigma of a pure 3D-point fit: rotation-decoupled about the
  // centroid; for unit-variance points the translation variance ~ 1/30.
  // The rotation variance about any axis is about 1 / (30 * 2) (sum of two
  // unit variances per axis). With Ceres's half-angle tangent it would be a
  // quarter of that: check the full-angle scale.
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(dense.covariance(k, k), 0.5 / 60.0);
    EXPECT_LT(dense.covariance(k, k), 2.0 / 60.0);
  }
}

}  // namespace
}  // namespace mmcal
