// Templated helpers shared by the residual families: applying a seven-double
// pose block [qx qy qz qw tx ty tz] (docs/conventions.md) to a point.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mmcal {

// p_in_b = b_from_a * p_in_a for a pose block b_from_a. The quaternion is
// kept unit by its manifold (ceres::EigenQuaternionManifold).
template <typename T>
void TransformPoint(const T* b_from_a, const T* p_in_a, T* p_in_b) {
  const Eigen::Map<const Eigen::Quaternion<T>> rotation(b_from_a);
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(b_from_a + 4);
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p(p_in_a);
  Eigen::Map<Eigen::Matrix<T, 3, 1>> out(p_in_b);
  out = rotation * p + translation;
}

}  // namespace mmcal
