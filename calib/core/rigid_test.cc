#include "calib/core/rigid.h"

#include <cmath>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

constexpr double kTol = 1e-12;

TEST(Rigid3d, ComposeAndInverseHandComputed) {
  // b_from_a: 90 deg about z, then +1 m in x.
  const Rigid3d b_from_a = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0, 0, M_PI / 2), Eigen::Vector3d(1, 0, 0));
  const Eigen::Vector3d p_in_a(1, 0, 0);
  const Eigen::Vector3d p_in_b = b_from_a * p_in_a;  // (0,1,0) + (1,0,0)
  EXPECT_NEAR((p_in_b - Eigen::Vector3d(1, 1, 0)).norm(), 0, kTol);
  const Rigid3d a_from_b = Inverse(b_from_a);
  EXPECT_NEAR((a_from_b * p_in_b - p_in_a).norm(), 0, kTol);
  const Rigid3d identity = a_from_b * b_from_a;
  EXPECT_NEAR(identity.translation.norm(), 0, kTol);
  EXPECT_NEAR(
      RotationAngleBetween(identity.rotation, Eigen::Quaterniond::Identity()),
      0, 1e-7);
}

TEST(Rigid3d, ParamsRoundTripInEigenOrder) {
  const Rigid3d t = Rigid3d::FromAngleAxis(Eigen::Vector3d(0.1, -0.2, 0.3),
                                           Eigen::Vector3d(4, 5, 6));
  const auto p = t.ToParams();
  EXPECT_DOUBLE_EQ(p[3], t.rotation.w());  // [qx qy qz qw tx ty tz]
  EXPECT_DOUBLE_EQ(p[4], 4);
  const Rigid3d back = Rigid3d::FromParams(p.data());
  EXPECT_NEAR(LeftTangentError(back, t).norm(), 0, kTol);
}

TEST(Rigid3d, LeftTangentErrorIsFullAngle) {
  const Rigid3d truth = Rigid3d::FromAngleAxis(Eigen::Vector3d(0.3, 0, 0),
                                               Eigen::Vector3d(0, 0, 0));
  const Eigen::Vector3d delta(0, 0.01, 0);
  Rigid3d est = truth;
  est.rotation =
      Rigid3d::FromAngleAxis(delta, Eigen::Vector3d::Zero()).rotation *
      truth.rotation;
  est.translation = Eigen::Vector3d(0.001, 0, 0);
  const auto e = LeftTangentError(est, truth);
  EXPECT_NEAR((e.head<3>() - delta).norm(), 0, 1e-12);
  EXPECT_NEAR(e(3), 0.001, kTol);
}

TEST(Rigid3d, AverageQuaternionsHandlesSignFlip) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()));
  Eigen::Quaterniond minus_q = q;
  minus_q.coeffs() = -q.coeffs();
  const Eigen::Quaterniond mean = AverageQuaternions({q, minus_q, q});
  EXPECT_NEAR(RotationAngleBetween(mean, q), 0, 1e-7);
}

}  // namespace
}  // namespace mmcal
