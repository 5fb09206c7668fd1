#include "calib/core/rigid.h"

#include <cmath>
#include <vector>

#include <Eigen/Eigenvalues>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"

namespace mmcal {

Eigen::Matrix4d Rigid3d::ToMatrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Eigen::Matrix<double, 3, 4> Rigid3d::ToMatrix3x4() const {
  return ToMatrix().topRows<3>();
}

std::array<double, 7> Rigid3d::ToParams() const {
  return {rotation.x(),    rotation.y(),    rotation.z(),   rotation.w(),
          translation.x(), translation.y(), translation.z()};
}

Rigid3d Rigid3d::FromParams(const double* p) {
  return Rigid3d(Eigen::Quaterniond(p[3], p[0], p[1], p[2]),
                 Eigen::Vector3d(p[4], p[5], p[6]));
}

Rigid3d Rigid3d::FromMatrix(const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  return Rigid3d(Eigen::Quaterniond(r), m.topRightCorner<3, 1>());
}

Rigid3d Rigid3d::FromAngleAxis(const Eigen::Vector3d& w,
                               const Eigen::Vector3d& t) {
  const double angle = w.norm();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  if (angle > 0.0) q = Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle));
  return Rigid3d(q, t);
}

Rigid3d Inverse(const Rigid3d& b_from_a) {
  const Eigen::Quaterniond a_from_b_rotation = b_from_a.rotation.conjugate();
  return Rigid3d(a_from_b_rotation,
                 -(a_from_b_rotation * b_from_a.translation));
}

double RotationAngleBetween(const Eigen::Quaterniond& a,
                            const Eigen::Quaterniond& b) {
  return QuaternionToRotationVector(a.conjugate() * b).norm();
}

Eigen::Vector3d QuaternionToRotationVector(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const double sin_half = q.vec().norm();
  if (sin_half < 1e-12) return 2.0 * q.vec();
  const double angle = 2.0 * std::atan2(sin_half, q.w());
  return q.vec() * (angle / sin_half);
}

Eigen::Matrix<double, 6, 1> LeftTangentError(const Rigid3d& estimate,
                                             const Rigid3d& truth) {
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = QuaternionToRotationVector(estimate.rotation *
                                           truth.rotation.conjugate());
  e.tail<3>() = estimate.translation - truth.translation;
  return e;
}

Eigen::Quaterniond AverageQuaternions(
    const std::vector<Eigen::Quaterniond,
                      Eigen::aligned_allocator<Eigen::Quaterniond>>& qs) {
  CHECK(!qs.empty());
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  for (const auto& q : qs) {
    const Eigen::Vector4d v = q.normalized().coeffs();
    m += v * v.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver =
      SymmetricEigen<Eigen::Matrix4d>(m);
  const Eigen::Vector4d top = solver.eigenvectors().col(3);
  Eigen::Quaterniond mean(top(3), top(0), top(1), top(2));
  return mean.normalized();
}

}  // namespace mmcal
