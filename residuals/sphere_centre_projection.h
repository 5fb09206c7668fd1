// Image residual of a sphere's centre (the lidar-camera extrinsic,
// docs/extrinsic-calibration.md). A ball j whose centre is ball_in_cloud_j is
// seen by camera c (left or right) at the image point z_cj of its centre (the
// exact image of the centre, recovered from the ball's outline by
// calib/spheres/sphere_image.h; not the outline's ellipse centre). The energy
// is
//   sum_cj || (pi(K_c, c_from_left * left_from_cloud * ball_in_cloud_j)
//              - z_cj) / sigma_cj ||^2
// whitened by the measurement's standard deviation sigma_cj (pixels), so
// the residual is dimensionless. The camera's intrinsics and c_from_left
// (identity for the left camera, right_from_left for the right one) come
// from the stereo calibration and are held constant here.
//
// The ball centres are parameterised in the cloud frame, not in the left
// one (`ball_in_left_j`): the optimum is the same (a change of
// variables by the unknown left_from_cloud), and in the cloud frame the
// lidar's point and wall residuals do not depend on the extrinsic at all.
#pragma once

#include <array>

#include <Eigen/Core>
#include <ceres/autodiff_cost_function.h>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"
#include "residuals/pose.h"

namespace mmcal {

// Parameter blocks: left_from_cloud [7: qx qy qz qw tx ty tz],
//                   ball_in_cloud [3].
// Residuals: 2 (u, v), (predicted - observed) / sigma_px.
template <typename CameraModel>
struct SphereCentreProjectionError {
  SphereCentreProjectionError(const CameraIntrinsics& camera,
                              const Rigid3d& cam_from_left,
                              const Eigen::Vector2d& observed_px,
                              double sigma_px)
      : observed_px(observed_px), inverse_sigma(1.0 / sigma_px) {
    for (int i = 0; i < CameraModel::kNumParams; ++i) {
      intrinsics[i] = camera.params[i];
    }
    const auto pose = cam_from_left.ToParams();
    for (int i = 0; i < 7; ++i) cam_from_left_params[i] = pose[i];
  }

  template <typename T>
  bool operator()(const T* left_from_cloud, const T* ball_in_cloud,
                  T* residuals) const {
    T ball_in_left[3];
    TransformPoint(left_from_cloud, ball_in_cloud, ball_in_left);
    T cam_from_left[7];
    for (int i = 0; i < 7; ++i) cam_from_left[i] = T(cam_from_left_params[i]);
    T ball_in_cam[3];
    TransformPoint(cam_from_left, ball_in_left, ball_in_cam);
    T params[CameraModel::kNumParams];
    for (int i = 0; i < CameraModel::kNumParams; ++i) {
      params[i] = T(intrinsics[i]);
    }
    T uv[2];
    if (!CameraModel::Project(params, ball_in_cam, uv)) return false;
    residuals[0] = (uv[0] - T(observed_px.x())) * T(inverse_sigma);
    residuals[1] = (uv[1] - T(observed_px.y())) * T(inverse_sigma);
    return true;
  }

  static ceres::CostFunction* Create(const CameraIntrinsics& camera,
                                     const Rigid3d& cam_from_left,
                                     const Eigen::Vector2d& observed_px,
                                     double sigma_px) {
    return new ceres::AutoDiffCostFunction<SphereCentreProjectionError, 2, 7,
                                           3>(new SphereCentreProjectionError(
        camera, cam_from_left, observed_px, sigma_px));
  }

  std::array<double, CameraModel::kNumParams> intrinsics{};
  std::array<double, 7> cam_from_left_params{};
  Eigen::Vector2d observed_px;
  double inverse_sigma;
};

}  // namespace mmcal
