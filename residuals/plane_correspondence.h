// A wall plane seen by both sensors (docs/extrinsic-calibration.md):
// the lidar measures the plane n_c . p + d_c = 0 in the cloud frame (unit
// n_c), the stereo camera measures it in the left frame
// (calib/camera/stereo_planes.h: unit normal n_l, the inliers' centroid c_l and
// the covariance C of the measurement). Through the extrinsic left_from_cloud
// (R, t) the lidar's plane predicts, in the left frame,
//   n = R n_c,   d = d_c - n . t
// (from n_c . R^T (p - t) + d_c = 0), and the energy is
//   || L^-1 (t1 . n,  t2 . n,  n . c_l + d) ||^2,   L L^T = C,
// with (t1, t2) = PlaneTangentBasis(n_l): the predicted normal's two
// components across the measured one (rad; zero when they agree) and the
// signed distance of the measured centroid to the predicted plane (m). C is
// the covariance of exactly this vector at the true plane (the stereo
// measurement's covariance), so the residual is whitened and dimensionless.
// A plane measurement pins two rotation angles and one translation
// component: two non-parallel walls leave only the translation along their
// intersection line free, which the balls determine.
//
// Both normals must face the same way (into the room): n_l . R n_c > 0
// near the solution; the stereo fit orients n_l like its prior, which is
// the lidar's plane through the initial extrinsic.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <ceres/autodiff_cost_function.h>

#include "calib/camera/stereo_planes.h"

namespace mmcal {

// Parameter blocks: left_from_cloud [7: qx qy qz qw tx ty tz].
// Residuals: 3, L^-1 (t1 . n, t2 . n, n . c_l + d).
struct PlaneCorrespondenceError {
  PlaneCorrespondenceError(const Eigen::Vector3d& normal_in_cloud,
                           double offset_in_cloud_m,
                           const Eigen::Vector3d& normal_in_left,
                           const Eigen::Vector3d& centroid_in_left,
                           const Eigen::Matrix3d& covariance)
      : normal_in_cloud(normal_in_cloud.normalized()),
        offset_in_cloud_m(offset_in_cloud_m / normal_in_cloud.norm()),
        centroid_in_left(centroid_in_left) {
    PlaneTangentBasis(normal_in_left.normalized(), &tangent_1, &tangent_2);
    const Eigen::LLT<Eigen::Matrix3d> llt(covariance);
    inverse_sqrt = llt.matrixL().solve(Eigen::Matrix3d::Identity());
  }

  template <typename T>
  bool operator()(const T* left_from_cloud, T* residuals) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(left_from_cloud);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(left_from_cloud +
                                                               4);
    const Eigen::Matrix<T, 3, 1> n = rotation * normal_in_cloud.cast<T>();
    const T d = T(offset_in_cloud_m) - n.dot(translation);
    const T raw[3] = {n.dot(tangent_1.cast<T>()), n.dot(tangent_2.cast<T>()),
                      n.dot(centroid_in_left.cast<T>()) + d};
    for (int r = 0; r < 3; ++r) {
      residuals[r] = T(inverse_sqrt(r, 0)) * raw[0] +
                     T(inverse_sqrt(r, 1)) * raw[1] +
                     T(inverse_sqrt(r, 2)) * raw[2];
    }
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& normal_in_cloud,
                                     double offset_in_cloud_m,
                                     const Eigen::Vector3d& normal_in_left,
                                     const Eigen::Vector3d& centroid_in_left,
                                     const Eigen::Matrix3d& covariance) {
    return new ceres::AutoDiffCostFunction<PlaneCorrespondenceError, 3, 7>(
        new PlaneCorrespondenceError(normal_in_cloud, offset_in_cloud_m,
                                     normal_in_left, centroid_in_left,
                                     covariance));
  }

  // From a stereo measurement (calib/camera/stereo_planes.h), which must be ok.
  static ceres::CostFunction* Create(const Eigen::Vector3d& normal_in_cloud,
                                     double offset_in_cloud_m,
                                     const PlaneMeasurement& measured) {
    CHECK(measured.ok) << "plane '" << measured.name
                       << "': " << measured.message;
    return Create(normal_in_cloud, offset_in_cloud_m, measured.normal_in_left,
                  measured.centroid_in_left, measured.covariance);
  }

  Eigen::Vector3d normal_in_cloud;  // unit
  double offset_in_cloud_m;
  Eigen::Vector3d centroid_in_left;
  Eigen::Vector3d tangent_1, tangent_2;  // PlaneTangentBasis(n_l)
  Eigen::Matrix3d inverse_sqrt;          // L^-1
};

}  // namespace mmcal
