// Rigid transforms named by the frames they connect.
//
// A Rigid3d called `b_from_a` maps a point expressed in frame a into frame b:
//   p_in_b = b_from_a.rotation * p_in_a + b_from_a.translation.
// Composition reads right to left: c_from_a = c_from_b * b_from_a, and
// Inverse(b_from_a) returns a_from_b. Parameter blocks store a pose as seven
// doubles [qx qy qz qw tx ty tz] (Eigen's quaternion order), see
// docs/conventions.md.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mmcal {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& q, const Eigen::Vector3d& t)
      : rotation(q.normalized()), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& p_in_a) const {
    return rotation * p_in_a + translation;
  }
  Rigid3d operator*(const Rigid3d& b_from_a) const {
    return Rigid3d(rotation * b_from_a.rotation,
                   rotation * b_from_a.translation + translation);
  }
  Eigen::Matrix4d ToMatrix() const;
  Eigen::Matrix<double, 3, 4> ToMatrix3x4() const;

  // Seven-parameter block [qx qy qz qw tx ty tz].
  std::array<double, 7> ToParams() const;
  static Rigid3d FromParams(const double* params);
  static Rigid3d FromMatrix(const Eigen::Matrix4d& b_from_a);
  // Rotation vector (axis * angle, radians) and translation.
  static Rigid3d FromAngleAxis(const Eigen::Vector3d& rotation_vector_rad,
                               const Eigen::Vector3d& translation);
};

Rigid3d Inverse(const Rigid3d& b_from_a);

// Rotation angle of a_from_b^-1 * a_from_c, radians, in [0, pi].
double RotationAngleBetween(const Eigen::Quaterniond& a,
                            const Eigen::Quaterniond& b);

// The tangent error used for covariance checks: delta such that
//   estimate = Exp(delta) * truth   (left, full-angle rotation vector, rad)
// followed by estimate.translation - truth.translation (m). Six values.
Eigen::Matrix<double, 6, 1> LeftTangentError(const Rigid3d& estimate,
                                             const Rigid3d& truth);

// Rotation vector (axis * angle, radians) of a unit quaternion, angle in [0,
// pi].
Eigen::Vector3d QuaternionToRotationVector(const Eigen::Quaterniond& q);

// Average of rotations by the eigenvector of the summed outer products
// (Markley et al. 2007); the sign ambiguity of quaternions is handled.
Eigen::Quaterniond AverageQuaternions(
    const std::vector<Eigen::Quaterniond,
                      Eigen::aligned_allocator<Eigen::Quaterniond>>& qs);

}  // namespace mmcal
