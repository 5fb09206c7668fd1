// Geometric constraints between the balls of the lidar-camera extrinsic
// (docs/extrinsic-calibration.md, "The problem"), on ball centres in the cloud
// frame (metres):
//
// - TapeDistanceError: the tape-measured distance d_ab between two ball
//   centres, (|ball_a - ball_b| - d_ab) / sigma_ab. A tape measurement is
//   far more precise than anything else in the problem (sigma ~ 1 mm against
//   several mm for a lidar ball centre), which makes it a hard residual in
//   practice; its final value is reported after the solve.
// - BallCentreMeasurementError: a ball centre measured in the cloud frame
//   by the lidar fit (calib/spheres/sphere_cloud.h, the ball fitted with its
//   wall) with covariance C: L^-1 (ball - measured), L L^T = C. It carries what
//   the ball's lidar points say about the centre, wall mixing included, in
//   three residuals.
//
// All are whitened, so their residuals are dimensionless.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <ceres/autodiff_cost_function.h>
#include <ceres/jet.h>

namespace mmcal {

// Parameter blocks: ball_a_in_cloud [3], ball_b_in_cloud [3].
// Residuals: 1, (|a - b| - distance_m) / sigma_m.
struct TapeDistanceError {
  TapeDistanceError(double distance_m, double sigma_m)
      : distance_m(distance_m), inverse_sigma(1.0 / sigma_m) {}

  template <typename T>
  bool operator()(const T* ball_a, const T* ball_b, T* residual) const {
    const T dx = ball_a[0] - ball_b[0];
    const T dy = ball_a[1] - ball_b[1];
    const T dz = ball_a[2] - ball_b[2];
    using std::sqrt;
    residual[0] =
        (sqrt(dx * dx + dy * dy + dz * dz) - T(distance_m)) * T(inverse_sigma);
    return true;
  }

  static ceres::CostFunction* Create(double distance_m, double sigma_m) {
    return new ceres::AutoDiffCostFunction<TapeDistanceError, 1, 3, 3>(
        new TapeDistanceError(distance_m, sigma_m));
  }

  double distance_m;
  double inverse_sigma;
};

// Parameter blocks: ball_in_cloud [3].
// Residuals: 3, L^-1 (ball - measured) with L L^T = the measurement's
// covariance (m^2; must be positive definite).
struct BallCentreMeasurementError {
  BallCentreMeasurementError(const Eigen::Vector3d& measured_in_cloud,
                             const Eigen::Matrix3d& covariance_m2)
      : measured_in_cloud(measured_in_cloud) {
    const Eigen::LLT<Eigen::Matrix3d> llt(covariance_m2);
    inverse_sqrt = llt.matrixL().solve(Eigen::Matrix3d::Identity());
  }

  template <typename T>
  bool operator()(const T* ball_in_cloud, T* residuals) const {
    T delta[3];
    for (int i = 0; i < 3; ++i) {
      delta[i] = ball_in_cloud[i] - T(measured_in_cloud[i]);
    }
    for (int r = 0; r < 3; ++r) {
      residuals[r] = T(inverse_sqrt(r, 0)) * delta[0] +
                     T(inverse_sqrt(r, 1)) * delta[1] +
                     T(inverse_sqrt(r, 2)) * delta[2];
    }
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& measured_in_cloud,
                                     const Eigen::Matrix3d& covariance_m2) {
    return new ceres::AutoDiffCostFunction<BallCentreMeasurementError, 3, 3>(
        new BallCentreMeasurementError(measured_in_cloud, covariance_m2));
  }

  Eigen::Vector3d measured_in_cloud;
  Eigen::Matrix3d inverse_sqrt;  // L^-1
};

}  // namespace mmcal
