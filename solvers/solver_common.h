// Pieces every problem builder in solvers/ shares: the pose manifold of a
// seven-double pose block [qx qy qz qw tx ty tz] and the robust losses by
// name.
#pragma once

#include <string>

#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>

namespace mmcal {

// Rotation on Ceres's quaternion manifold (left, half-angle tangent; see
// solvers/covariance.h), translation Euclidean.
using PoseManifold = ceres::ProductManifold<ceres::EigenQuaternionManifold,
                                            ceres::EuclideanManifold<3>>;

// The robust losses options may name.
inline bool IsKnownLoss(const std::string& name) {
  return name == "trivial" || name == "huber" || name == "cauchy";
}

// A new loss for a residual block (the problem takes ownership); nullptr for
// "trivial" (plain least squares). `scale` is where the loss departs from
// the quadratic, in the residual's unit.
inline ceres::LossFunction* MakeLoss(const std::string& name, double scale) {
  if (name == "huber") return new ceres::HuberLoss(scale);
  if (name == "cauchy") return new ceres::CauchyLoss(scale);
  return nullptr;
}

}  // namespace mmcal
