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

// Clustered errors: G clusters of 10 points at x = 0..9 of y = a x + b +
// d_g x + e, d_g ~ N(0, tau^2) common to cluster g, e ~ N(0, sigma^2). The
// slope's true variance is tau^2 / G + sigma^2 / (G Sxx); over kTrials
// seeded fits the mean cluster-robust variance (ComputeClusterRobust-
// CovarianceReport) matches it and the mean plain one (the variance factor
// times (J^T J)^-1) is 2-3 times too small. Without the common term both
// match. Measured (seed 17): true 6.553e-05, cluster-robust 6.676e-05,
// plain 2.468e-05; without clusters 3.03e-06, 3.053e-06, 3.045e-06.
// Tolerances: 12 % on a mean of 300 variance estimates of relative sd
// about sqrt(2 / G) = 0.22 (s.e. of the mean 1.3 %; the G / (G - 1) factor
// leaves a small-sample bias of a few % with the intercept fitted).
TEST(Covariance, ClusterRobustMatchesTheTrueVarianceOfClusteredErrors) {
  constexpr int kClusters = 40, kPerCluster = 10, kTrials = 300;
  constexpr double kSigma = 0.1, kTau = 0.05;
  constexpr double kMeanTolerance = 0.12;
  // true / plain with clusters: the setup must make the plain one clearly
  // too small (measured 2.65).
  constexpr double kMinPlainShortfall = 2.0;
  const double sxx = 82.5;  // sum (x - 4.5)^2 for x = 0..9
  for (const double tau : {kTau, 0.0}) {
    std::mt19937_64 rng(17);
    std::normal_distribution<double> noise(0.0, kSigma), common(0.0, tau);
    double robust = 0, plain = 0;
    for (int trial = 0; trial < kTrials; ++trial) {
      double a = 0.0, b = 0.0;
      ceres::Problem problem;
      std::vector<std::vector<ceres::ResidualBlockId>> clusters(kClusters);
      for (int g = 0; g < kClusters; ++g) {
        const double d = tau > 0 ? common(rng) : 0.0;
        for (int k = 0; k < kPerCluster; ++k) {
          const double x = k;
          clusters[g].push_back(problem.AddResidualBlock(
              new ceres::AutoDiffCostFunction<LineResidual, 1, 1, 1>(
                  new LineResidual(x, (2.0 + d) * x + 1.0 + noise(rng))),
              nullptr, &a, &b));
        }
      }
      ceres::Solver::Options options;
      options.linear_solver_type = ceres::DENSE_QR;
      ceres::Solver::Summary summary;
      ceres::Solve(options, &problem, &summary);
      double cost = 0.0;
      problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr,
                       nullptr, nullptr);
      const double sigma0_2 = 2 * cost / (kClusters * kPerCluster - 2);
      CovarianceBlock slope;
      slope.block = &a;
      slope.names = {"a"};
      slope.units = {""};
      slope.free_indices = {0};
      const CovarianceReport r = ComputeClusterRobustCovarianceReport(
          &problem, {slope}, clusters, sigma0_2);
      const CovarianceReport p =
          ComputeCovarianceReport(&problem, {slope}, sigma0_2, 1);
      ASSERT_TRUE(r.ok && p.ok) << r.message << p.message;
      robust += r.covariance(0, 0) / kTrials;
      plain += p.covariance(0, 0) / kTrials;
    }
    const double truth =
        tau * tau / kClusters + kSigma * kSigma / (kClusters * sxx);
    std::printf(
        "tau %.3f: slope variance true %.4g, mean cluster-robust %.4g, mean "
        "plain %.4g\n",
        tau, truth, robust, plain);
    EXPECT_NEAR(robust / truth, 1.0, kMeanTolerance);
    if (tau > 0) {
      EXPECT_GT(truth / plain, kMinPlainShortfall);
    } else {
      EXPECT_NEAR(plain / truth, 1.0, kMeanTolerance);
    }
  }
}

// The same line fit with its errors' structure given as families
// (ComputeModalCovarianceReport): a slope error common to each cluster
// (its mode: x on the cluster's rows; tau 0.05) and an offset common to
// each cluster that the data do not have. Over 300 trials the mean modal
// slope variance is within kMeanTolerance of the truth, the mean estimated
// tau within kTauTolerance, the noise's sigma within kTauTolerance, and
// the absent offset family is kept out (variance 0) in at least
// kMinAbsentOut of the trials; without the common error the modal variance
// is the plain one's truth.
TEST(Covariance, ModalFamiliesGiveTheTrueVarianceOfStructuredErrors) {
  constexpr int kClusters = 40, kPerCluster = 10, kTrials = 300;
  constexpr double kSigma = 0.1, kTau = 0.05;
  constexpr double kMeanTolerance = 0.12, kTauTolerance = 0.05;
  constexpr double kMinAbsentOut = 0.95;
  const double sxx = 82.5;  // sum (x - 4.5)^2 for x = 0..9
  for (const double tau : {kTau, 0.0}) {
    std::mt19937_64 rng(23);
    std::normal_distribution<double> noise(0.0, kSigma), common(0.0, tau);
    double modal = 0, tau_sum = 0, sigma_sum = 0;
    int absent_out = 0;
    for (int trial = 0; trial < kTrials; ++trial) {
      double a = 0.0, b = 0.0;
      ceres::Problem problem;
      std::vector<ceres::ResidualBlockId> blocks;
      const int n = kClusters * kPerCluster;
      Eigen::MatrixXd slope_modes = Eigen::MatrixXd::Zero(n, kClusters);
      Eigen::MatrixXd offset_modes = Eigen::MatrixXd::Zero(n, kClusters);
      for (int g = 0; g < kClusters; ++g) {
        const double d = tau > 0 ? common(rng) : 0.0;
        for (int k = 0; k < kPerCluster; ++k) {
          const double x = k;
          const int row = static_cast<int>(blocks.size());
          blocks.push_back(problem.AddResidualBlock(
              new ceres::AutoDiffCostFunction<LineResidual, 1, 1, 1>(
                  new LineResidual(x, (2.0 + d) * x + 1.0 + noise(rng))),
              nullptr, &a, &b));
          slope_modes(row, g) = x;
          offset_modes(row, g) = 1.0;
        }
      }
      ceres::Solver::Options options;
      options.linear_solver_type = ceres::DENSE_QR;
      ceres::Solver::Summary summary;
      ceres::Solve(options, &problem, &summary);
      CovarianceBlock slope;
      slope.block = &a;
      slope.names = {"a"};
      slope.units = {""};
      slope.free_indices = {0};
      const ErrorFamily slope_errors{"slope", slope_modes.sparseView()};
      const ErrorFamily offset_errors{"offset", offset_modes.sparseView()};
      std::vector<double> v;
      const CovarianceReport r = ComputeModalCovarianceReport(
          &problem, {slope}, blocks, {slope_errors, offset_errors}, &v);
      ASSERT_TRUE(r.ok) << r.message;
      ASSERT_EQ(v.size(), 3u);
      modal += r.covariance(0, 0) / kTrials;
      sigma_sum += std::sqrt(v[0]) / kTrials;
      tau_sum += std::sqrt(v[1]) / kTrials;
      absent_out += v[2] == 0.0;
    }
    const double truth =
        tau * tau / kClusters + kSigma * kSigma / (kClusters * sxx);
    std::printf(
        "tau %.3f: slope variance true %.4g, mean modal %.4g; tau %.4f, "
        "sigma %.4f; absent family out in %d of %d\n",
        tau, truth, modal, tau_sum, sigma_sum, absent_out, kTrials);
    EXPECT_NEAR(modal / truth, 1.0, kMeanTolerance);
    EXPECT_NEAR(sigma_sum, kSigma, kTauTolerance * kSigma);
    if (tau > 0) {
      EXPECT_NEAR(tau_sum, tau, kTauTolerance * tau);
    }
    EXPECT_GE(absent_out, kMinAbsentOut * kTrials);
  }
}

// Above kMaxDenseTangentSize free parameters the modal covariance is not
// computed (its algebra is dense): a report that is not ok and says why,
// not a crash (the stereo calibration then falls back to the covariance of
// independent corners).
TEST(Covariance, ModalCovarianceOfATooLargeProblemIsReportedNotComputed) {
  const int num_lines = kMaxDenseTangentSize / 2 + 1;
  std::vector<double> a(num_lines, 2.0), b(num_lines, 1.0);
  ceres::Problem problem;
  std::vector<ceres::ResidualBlockId> blocks;
  for (int i = 0; i < num_lines; ++i) {
    for (const double x : {0.0, 1.0, 2.0}) {
      blocks.push_back(problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<LineResidual, 1, 1, 1>(
              new LineResidual(x, 2.0 * x + 1.0)),
          nullptr, &a[i], &b[i]));
    }
  }
  CovarianceBlock slope;
  slope.block = &a[0];
  slope.names = {"a"};
  slope.units = {""};
  slope.free_indices = {0};
  Eigen::SparseMatrix<double> offsets(static_cast<int>(blocks.size()), 1);
  offsets.insert(0, 0) = 1.0;
  std::vector<double> v;
  const CovarianceReport r = ComputeModalCovarianceReport(
      &problem, {slope}, blocks, {{"offset", offsets}}, &v);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("too large"), std::string::npos) << r.message;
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
