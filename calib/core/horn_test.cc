#include "calib/core/horn.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace mmcal {
namespace {

// Noise-free data are recovered to rounding (a few hundred ulps of metres).
constexpr double kExactRotationRad = 1e-10;
constexpr double kExactTranslationM = 1e-10;
constexpr double kExactScale = 1e-12;
// Horn's quaternion and Umeyama's SVD minimise the same least squares, so on
// noisy data they agree to the eigen-solvers' accuracy, far below the noise.
constexpr double kAgreeRotationRad = 1e-9;
constexpr double kAgreeTranslationM = 1e-9;
constexpr double kNoiseM = 0.01;

Eigen::Quaterniond RandomRotation(std::mt19937_64* rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(*rng), g(*rng), g(*rng), g(*rng));
  return q.normalized();
}

std::vector<Eigen::Vector3d> RandomPoints(int n, double extent_m,
                                          std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-extent_m, extent_m);
  std::vector<Eigen::Vector3d> p(n);
  for (auto& x : p) x = Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  return p;
}

Eigen::Matrix3Xd ToMatrix(const std::vector<Eigen::Vector3d>& p) {
  Eigen::Matrix3Xd m(3, p.size());
  for (size_t i = 0; i < p.size(); ++i) m.col(i) = p[i];
  return m;
}

// 90 deg about z: (1,0,0) -> (0,1,0), (0,1,0) -> (-1,0,0), then +(1,2,3).
TEST(Horn, HandComputedQuarterTurn) {
  const std::vector<Eigen::Vector3d> a = {
      {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, 0}};
  std::vector<Eigen::Vector3d> b;
  for (const auto& p : a)
    b.push_back(Eigen::Vector3d(-p.y(), p.x(), p.z()) +
                Eigen::Vector3d(1, 2, 3));
  const HornResult r = AbsoluteOrientation(a, b);
  ASSERT_TRUE(r.ok) << r.message;
  const Eigen::Quaterniond expected(
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  EXPECT_NEAR(RotationAngleBetween(r.b_from_a.rotation, expected), 0,
              kExactRotationRad);
  EXPECT_NEAR((r.b_from_a.translation - Eigen::Vector3d(1, 2, 3)).norm(), 0,
              kExactTranslationM);
  EXPECT_NEAR(r.rms, 0, kExactTranslationM);
  EXPECT_DOUBLE_EQ(r.scale, 1.0);
}

// N of Horn's paper for M = identity (a = b): trace on the (w) diagonal, so
// the identity quaternion is the top eigenvector with eigenvalue 3.
TEST(Horn, HornMatrixOfIdentity) {
  const Eigen::Matrix4d n = HornMatrix(Eigen::Matrix3d::Identity());
  Eigen::Matrix4d expected = Eigen::Matrix4d::Zero();
  expected.diagonal() << 3, -1, -1, -1;
  EXPECT_NEAR((n - expected).norm(), 0, 1e-15);
}

TEST(Horn, ExactRecoveryWithoutNoise) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = 3 + trial % 10;
    const Rigid3d b_from_a(RandomRotation(&rng),
                           Eigen::Vector3d(0.3 * trial, -2.0, 1.5));
    const std::vector<Eigen::Vector3d> a = RandomPoints(n, 1.0, &rng);
    std::vector<Eigen::Vector3d> b;
    for (const auto& p : a) b.push_back(b_from_a * p);
    const HornResult r = AbsoluteOrientation(a, b);
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_NEAR(RotationAngleBetween(r.b_from_a.rotation, b_from_a.rotation), 0,
                kExactRotationRad)
        << "trial " << trial;
    EXPECT_NEAR((r.b_from_a.translation - b_from_a.translation).norm(), 0,
                kExactTranslationM);
    EXPECT_LT(r.rms, kExactTranslationM);
  }
}

TEST(Horn, ExactRecoveryOfScale) {
  std::mt19937_64 rng(11);
  HornOptions options;
  options.estimate_scale = true;
  for (int trial = 0; trial < 20; ++trial) {
    const double scale = 0.5 + 0.1 * trial;
    const Rigid3d b_from_a(RandomRotation(&rng), Eigen::Vector3d(1, -1, 4));
    const std::vector<Eigen::Vector3d> a = RandomPoints(6, 2.0, &rng);
    std::vector<Eigen::Vector3d> b;
    for (const auto& p : a)
      b.push_back(scale * (b_from_a.rotation * p) + b_from_a.translation);
    const HornResult r = AbsoluteOrientation(a, b, options);
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_NEAR(r.scale, scale, kExactScale);
    EXPECT_NEAR(RotationAngleBetween(r.b_from_a.rotation, b_from_a.rotation), 0,
                kExactRotationRad);
    EXPECT_NEAR((r.b_from_a.translation - b_from_a.translation).norm(), 0,
                kExactTranslationM);
  }
}

// Planar sets (e.g. balls on one wall) are not degenerate.
TEST(Horn, ExactRecoveryFromThreePlanarPoints) {
  const std::vector<Eigen::Vector3d> a = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const Rigid3d b_from_a = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(2.5, -0.4, 0.9), Eigen::Vector3d(0.1, 0.2, 0.3));
  std::vector<Eigen::Vector3d> b;
  for (const auto& p : a) b.push_back(b_from_a * p);
  const HornResult r = AbsoluteOrientation(a, b);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_NEAR(RotationAngleBetween(r.b_from_a.rotation, b_from_a.rotation), 0,
              kExactRotationRad);
  EXPECT_NEAR(r.third_singular_ratio, 0, 1e-12);
}

// Half-turns: q has w = 0, the case where formulas through (1 + trace) fail.
TEST(Horn, ExactRecoveryOfHalfTurn) {
  std::mt19937_64 rng(3);
  const Rigid3d b_from_a = Rigid3d::FromAngleAxis(
      M_PI * Eigen::Vector3d(1, 2, -1).normalized(), Eigen::Vector3d(0, 0, 1));
  const std::vector<Eigen::Vector3d> a = RandomPoints(5, 1.0, &rng);
  std::vector<Eigen::Vector3d> b;
  for (const auto& p : a) b.push_back(b_from_a * p);
  const HornResult r = AbsoluteOrientation(a, b);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_NEAR(RotationAngleBetween(r.b_from_a.rotation, b_from_a.rotation), 0,
              kExactRotationRad);
}

TEST(Horn, AgreesWithUmeyamaOnNoisySets) {
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> noise(0.0, kNoiseM);
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 3 + trial % 12;
    const Rigid3d b_from_a(RandomRotation(&rng), Eigen::Vector3d(-3, 0.5, 2));
    const std::vector<Eigen::Vector3d> a = RandomPoints(n, 1.5, &rng);
    std::vector<Eigen::Vector3d> b;
    for (const auto& p : a)
      b.push_back(b_from_a * p +
                  Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    const HornResult r = AbsoluteOrientation(a, b);
    ASSERT_TRUE(r.ok) << r.message;
    const Eigen::Matrix4d u = Eigen::umeyama(ToMatrix(a), ToMatrix(b), false);
    const Rigid3d umeyama = Rigid3d::FromMatrix(u);
    EXPECT_NEAR(RotationAngleBetween(r.b_from_a.rotation, umeyama.rotation), 0,
                kAgreeRotationRad)
        << "trial " << trial;
    EXPECT_NEAR((r.b_from_a.translation - umeyama.translation).norm(), 0,
                kAgreeTranslationM);
    // The reported RMS is that of the residuals at the estimate.
    double sum2 = 0.0;
    for (int i = 0; i < n; ++i) sum2 += (b[i] - umeyama * a[i]).squaredNorm();
    EXPECT_NEAR(r.rms, std::sqrt(sum2 / n), 1e-9);
  }
}

// With scale the rotation is still Umeyama's; the scale is Horn's symmetric
// one, sqrt(sum |b'|^2 / sum |a'|^2), and inverting the problem inverts it
// (Umeyama's asymmetric scale does not have that property).
TEST(Horn, SymmetricScaleOnNoisySets) {
  std::mt19937_64 rng(99);
  std::normal_distribution<double> noise(0.0, kNoiseM);
  HornOptions options;
  options.estimate_scale = true;
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 4 + trial % 6;
    const double scale = 1.3;
    const Rigid3d b_from_a(RandomRotation(&rng), Eigen::Vector3d(1, 2, 3));
    const std::vector<Eigen::Vector3d> a = RandomPoints(n, 1.0, &rng);
    std::vector<Eigen::Vector3d> b;
    for (const auto& p : a)
      b.push_back(scale * (b_from_a.rotation * p) + b_from_a.translation +
                  Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    const HornResult r = AbsoluteOrientation(a, b, options);
    ASSERT_TRUE(r.ok) << r.message;
    const Eigen::Matrix4d u = Eigen::umeyama(ToMatrix(a), ToMatrix(b), true);
    const Eigen::Matrix3d u_rotation =
        u.topLeftCorner<3, 3>() /
        std::cbrt(u.topLeftCorner<3, 3>().determinant());
    EXPECT_NEAR(RotationAngleBetween(r.b_from_a.rotation,
                                     Eigen::Quaterniond(u_rotation)),
                0, kAgreeRotationRad);
    Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) {
      ca += a[i] / n;
      cb += b[i] / n;
    }
    double sa = 0, sb = 0;
    for (int i = 0; i < n; ++i) {
      sa += (a[i] - ca).squaredNorm();
      sb += (b[i] - cb).squaredNorm();
    }
    EXPECT_NEAR(r.scale, std::sqrt(sb / sa), 1e-12);
    const HornResult back = AbsoluteOrientation(b, a, options);
    ASSERT_TRUE(back.ok);
    EXPECT_NEAR(back.scale * r.scale, 1.0, 1e-12);
    EXPECT_NEAR(RotationAngleBetween(back.b_from_a.rotation,
                                     r.b_from_a.rotation.conjugate()),
                0, kAgreeRotationRad);
  }
}

// Integer weights equal repeating the points.
TEST(Horn, WeightsEqualRepeatedPoints) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, kNoiseM);
  const Rigid3d b_from_a(RandomRotation(&rng), Eigen::Vector3d(0, 1, 0));
  const std::vector<Eigen::Vector3d> a = RandomPoints(7, 1.0, &rng);
  std::vector<Eigen::Vector3d> b;
  for (const auto& p : a)
    b.push_back(b_from_a * p +
                Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  const std::vector<double> weights = {1, 3, 2, 1, 4, 1, 2};
  std::vector<Eigen::Vector3d> a_rep, b_rep;
  for (size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < weights[i]; ++k) {
      a_rep.push_back(a[i]);
      b_rep.push_back(b[i]);
    }
  }
  const HornResult weighted =
      AbsoluteOrientation(a, b, HornOptions(), &weights);
  const HornResult repeated = AbsoluteOrientation(a_rep, b_rep);
  ASSERT_TRUE(weighted.ok && repeated.ok);
  EXPECT_NEAR(RotationAngleBetween(weighted.b_from_a.rotation,
                                   repeated.b_from_a.rotation),
              0, kAgreeRotationRad);
  EXPECT_NEAR(
      (weighted.b_from_a.translation - repeated.b_from_a.translation).norm(), 0,
      kAgreeTranslationM);
  EXPECT_NEAR(weighted.weighted_rms, repeated.rms, 1e-12);
  // A zero weight drops a gross outlier.
  std::vector<Eigen::Vector3d> b_bad = b;
  b_bad[2] += Eigen::Vector3d(5, 0, 0);
  std::vector<double> drop(7, 1.0);
  drop[2] = 0.0;
  const HornResult dropped =
      AbsoluteOrientation(a, b_bad, HornOptions(), &drop);
  const HornResult clean = AbsoluteOrientation(a, b);
  std::vector<Eigen::Vector3d> a6 = a, b6 = b;
  a6.erase(a6.begin() + 2);
  b6.erase(b6.begin() + 2);
  const HornResult six = AbsoluteOrientation(a6, b6);
  ASSERT_TRUE(dropped.ok && clean.ok && six.ok);
  EXPECT_NEAR(
      RotationAngleBetween(dropped.b_from_a.rotation, six.b_from_a.rotation), 0,
      kAgreeRotationRad);
  EXPECT_GT(dropped.residuals[2], 4.0);  // the outlier shows in its residual
}

TEST(Horn, FewerThanThreePointsIsReported) {
  const std::vector<Eigen::Vector3d> a = {{0, 0, 0}, {1, 0, 0}};
  const HornResult r = AbsoluteOrientation(a, a);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("at least 3"), std::string::npos) << r.message;
  const HornResult empty = AbsoluteOrientation({}, {});
  EXPECT_FALSE(empty.ok);
}

TEST(Horn, CollinearPointsAreReported) {
  const std::vector<Eigen::Vector3d> a = {
      {0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {-1.5, -1.5, -1.5}};
  const HornResult r = AbsoluteOrientation(a, a);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("collinear"), std::string::npos) << r.message;
  // Collinear on the b side only is reported too.
  const std::vector<Eigen::Vector3d> a2 = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<Eigen::Vector3d> b2 = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  const HornResult r2 = AbsoluteOrientation(a2, b2);
  EXPECT_FALSE(r2.ok);
  EXPECT_NE(r2.message.find("second (b)"), std::string::npos) << r2.message;
}

TEST(Horn, CoincidentPointsAreReported) {
  const std::vector<Eigen::Vector3d> a(4, Eigen::Vector3d(1, 2, 3));
  const HornResult r = AbsoluteOrientation(a, a);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("coincident"), std::string::npos) << r.message;
}

TEST(Horn, BadWeightsAndPointsAreReported) {
  const std::vector<Eigen::Vector3d> a = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  std::vector<double> w = {1, -1, 1};
  EXPECT_FALSE(AbsoluteOrientation(a, a, HornOptions(), &w).ok);
  w = {1, 0, 1};  // two points of positive weight
  const HornResult two = AbsoluteOrientation(a, a, HornOptions(), &w);
  EXPECT_FALSE(two.ok);
  EXPECT_NE(two.message.find("positive weight"), std::string::npos);
  w = {1, NAN, 1};
  EXPECT_FALSE(AbsoluteOrientation(a, a, HornOptions(), &w).ok);
  std::vector<Eigen::Vector3d> b = a;
  b[1].x() = NAN;
  EXPECT_FALSE(AbsoluteOrientation(a, b).ok);
}

}  // namespace
}  // namespace mmcal
