// Reprojection residuals of calibration-board corners (the stereo bundle
// adjustment, docs/stereo-calibration.md). For a corner X_j in the board frame
// seen at pixel z_ij in view i the energy is
//   sum_ij || pi(K_c, c_from_board_i * X_j) - z_ij ||^2          (pixels)
// with c_from_board_i = left_from_board_i for the left camera and
// right_from_left * left_from_board_i for the right one. The left camera is
// the reference frame of the rig, so no gauge freedom remains.
//
// The board may be warped (mrcal's board deformation): corner X_j lies off
// the board plane by w_x b_x,j + w_y b_y,j along board z, with the board
// warp w = (w_x, w_y) (metres, one block shared by every view) and the
// corner's basis b_j = BoardWarpShape::Basis (calib/camera/target.h). A flat
// board is w = 0, held constant.
//
// Both functors are templated on the camera model
// (calib/camera/camera_model.h), so a new lens model is one more struct. The
// residual is predicted minus observed, in pixels, unweighted: the a-posteriori
// variance factor of the solve scales the covariance.
//
// BoardReprojectionAnalytic and ChainedBoardReprojectionAnalytic (at the end)
// are the same residuals for BrownConradyModel with hand-written Jacobians:
// what the stereo solver adds as residual blocks (the autodiff Jacobians were
// most of its cost). The functors stay: other models and direct evaluation.
#pragma once

#include <Eigen/Core>
#include <ceres/autodiff_cost_function.h>
#include <ceres/sized_cost_function.h>

#include "calib/camera/camera_model.h"
#include "residuals/pose.h"

namespace mmcal {

// The corner of the nominal board point corner_in_board (z = 0 on a flat
// board) on the board warped by board_warp, with the corner's warp basis.
template <typename T>
void WarpedBoardCorner(const Eigen::Vector3d& corner_in_board,
                       const Eigen::Vector2d& warp_basis, const T* board_warp,
                       T corner[3]) {
  corner[0] = T(corner_in_board.x());
  corner[1] = T(corner_in_board.y());
  corner[2] = T(corner_in_board.z()) + board_warp[0] * warp_basis.x() +
              board_warp[1] * warp_basis.y();
}

// Parameter blocks: intrinsics [CameraModel::kNumParams],
//                   cam_from_board [7: qx qy qz qw tx ty tz],
//                   board_warp [2: w_x w_y, metres].
// Residuals: 2 (u, v) in pixels.
template <typename CameraModel>
struct BoardReprojectionError {
  BoardReprojectionError(const Eigen::Vector2d& observed_px,
                         const Eigen::Vector3d& corner_in_board,
                         const Eigen::Vector2d& warp_basis)
      : observed_px(observed_px),
        corner_in_board(corner_in_board),
        warp_basis(warp_basis) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* cam_from_board,
                  const T* board_warp, T* residuals) const {
    T corner[3];
    WarpedBoardCorner(corner_in_board, warp_basis, board_warp, corner);
    T corner_in_cam[3];
    TransformPoint(cam_from_board, corner, corner_in_cam);
    T uv[2];
    if (!CameraModel::Project(intrinsics, corner_in_cam, uv)) return false;
    residuals[0] = uv[0] - T(observed_px.x());
    residuals[1] = uv[1] - T(observed_px.y());
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& observed_px,
                                     const Eigen::Vector3d& corner_in_board,
                                     const Eigen::Vector2d& warp_basis) {
    return new ceres::AutoDiffCostFunction<BoardReprojectionError, 2,
                                           CameraModel::kNumParams, 7, 2>(
        new BoardReprojectionError(observed_px, corner_in_board, warp_basis));
  }

  Eigen::Vector2d observed_px;
  Eigen::Vector3d corner_in_board;
  Eigen::Vector2d warp_basis;
};

// Parameter blocks: intrinsics of the second camera [CameraModel::kNumParams],
//                   second_from_first [7], first_from_board [7],
//                   board_warp [2].
// Residuals: 2 (u, v) in pixels in the second camera.
template <typename CameraModel>
struct ChainedBoardReprojectionError {
  ChainedBoardReprojectionError(const Eigen::Vector2d& observed_px,
                                const Eigen::Vector3d& corner_in_board,
                                const Eigen::Vector2d& warp_basis)
      : observed_px(observed_px),
        corner_in_board(corner_in_board),
        warp_basis(warp_basis) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* second_from_first,
                  const T* first_from_board, const T* board_warp,
                  T* residuals) const {
    T corner[3];
    WarpedBoardCorner(corner_in_board, warp_basis, board_warp, corner);
    T corner_in_first[3];
    T corner_in_second[3];
    TransformPoint(first_from_board, corner, corner_in_first);
    TransformPoint(second_from_first, corner_in_first, corner_in_second);
    T uv[2];
    if (!CameraModel::Project(intrinsics, corner_in_second, uv)) return false;
    residuals[0] = uv[0] - T(observed_px.x());
    residuals[1] = uv[1] - T(observed_px.y());
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& observed_px,
                                     const Eigen::Vector3d& corner_in_board,
                                     const Eigen::Vector2d& warp_basis) {
    return new ceres::AutoDiffCostFunction<ChainedBoardReprojectionError, 2,
                                           CameraModel::kNumParams, 7, 7, 2>(
        new ChainedBoardReprojectionError(observed_px, corner_in_board,
                                          warp_basis));
  }

  Eigen::Vector2d observed_px;
  Eigen::Vector3d corner_in_board;
  Eigen::Vector2d warp_basis;
};

// ------------------------------------------------ analytic Jacobians
//
// The chain, for a corner X_board (metres, board frame, warp included):
//   p_cam = q * X_board + t                      (pose block, metres)
//   (x, y) = (p_cam.x / p_cam.z, p_cam.y / p_cam.z)   (normalised)
//   (xd, yd) = Distort(x, y)                     (normalised, distorted)
//   (u, v) = (fx xd + cx, fy yd + cy)            (pixels)
// so d(pixel)/d(block) = d(pixel)/d(p_cam) * d(p_cam)/d(block) with
//   d(pixel)/d(p_cam) = diag(fx, fy) * d(xd, yd)/d(x, y) * d(x, y)/d(p_cam),
//   d(x, y)/d(p_cam) = [1 0 -x; 0 1 -y] / p_cam.z.
// The quaternion's Jacobian is taken in its 4 ambient coordinates (Ceres
// applies EigenQuaternionManifold's PlusJacobian), of the expression Eigen
// evaluates for Quaternion * vector (QuaternionBase::_transformVector),
// which for q = (u, w) of any norm is
//   q * v = v + 2 w (u x v) + 2 u x (u x v) = M(q) v,
//   M(q) = (1 - 2 |u|^2) I + 2 w [u]x + 2 u u^T
// (the rotation matrix when |q| = 1; autodiff differentiates the same
// expression, so the two agree off the unit sphere too).
namespace board_reprojection_internal {

// M(q) of the pose block's quaternion [qx qy qz qw]: d(q * v)/dv.
inline Eigen::Matrix3d QuaternionVectorMatrix(const double* quaternion) {
  const Eigen::Map<const Eigen::Vector3d> u(quaternion);
  const double w = quaternion[3];
  Eigen::Matrix3d cross_u;
  cross_u << 0.0, -u.z(), u.y(), u.z(), 0.0, -u.x(), -u.y(), u.x(), 0.0;
  return (1.0 - 2.0 * u.squaredNorm()) * Eigen::Matrix3d::Identity() +
         2.0 * w * cross_u + 2.0 * u * u.transpose();
}

// d(q * v)/d(qx, qy, qz, qw), ambient: columns 0-2
//   2 (u.v) I + 2 u v^T - 4 v u^T - 2 w [v]x,
// column 3: 2 u x v.
inline Eigen::Matrix<double, 3, 4> QuaternionVectorJacobian(
    const double* quaternion, const Eigen::Vector3d& v) {
  const Eigen::Map<const Eigen::Vector3d> u(quaternion);
  const double w = quaternion[3];
  Eigen::Matrix3d cross_v;
  cross_v << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  Eigen::Matrix<double, 3, 4> d_rotated;
  d_rotated.leftCols<3>() = 2.0 * u.dot(v) * Eigen::Matrix3d::Identity() +
                            2.0 * u * v.transpose() - 4.0 * v * u.transpose() -
                            2.0 * w * cross_v;
  d_rotated.col(3) = 2.0 * u.cross(v);
  return d_rotated;
}

using RowMajor2x3 = Eigen::Matrix<double, 2, 3, Eigen::RowMajor>;

// The Brown-Conrady projection of corner_in_cam_m (metres, camera frame) by
// BrownConradyModel::Project<double> (the functors' value in doubles, bit for
// bit; autodiff's value can differ in the last bits, a Jet divides by
// multiplying with the reciprocal), and, when d_pixel_d_intrinsics /
// d_pixel_d_corner are not null, d(pixel)/d([fx fy cx cy k1 k2 p1 p2 k3]) (2 x
// 9, row-major, pixels per unit) and d(pixel)/d(corner_in_cam) (pixels per
// metre). False at or behind the camera plane, like Project.
inline bool ProjectWithJacobians(const double* intrinsics,
                                 const double* corner_in_cam_m,
                                 double* pixel_px, double* d_pixel_d_intrinsics,
                                 RowMajor2x3* d_pixel_d_corner) {
  using M = BrownConradyModel;
  if (!M::Project(intrinsics, corner_in_cam_m, pixel_px)) return false;
  if (d_pixel_d_intrinsics == nullptr && d_pixel_d_corner == nullptr) {
    return true;
  }
  const double inv_z = 1.0 / corner_in_cam_m[2];
  const double x = corner_in_cam_m[0] / corner_in_cam_m[2];
  const double y = corner_in_cam_m[1] / corner_in_cam_m[2];
  const double fx = intrinsics[M::kFx];
  const double fy = intrinsics[M::kFy];
  const double k1 = intrinsics[M::kK1];
  const double k2 = intrinsics[M::kK2];
  const double k3 = intrinsics[M::kK3];
  const double p1 = intrinsics[M::kP1];
  const double p2 = intrinsics[M::kP2];
  const double r2 = x * x + y * y;
  const double r4 = r2 * r2;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  if (d_pixel_d_intrinsics != nullptr) {
    const double xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    Eigen::Map<Eigen::Matrix<double, 2, 9, Eigen::RowMajor>> d(
        d_pixel_d_intrinsics);
    d << xd, 0.0, 1.0, 0.0, fx * x * r2, fx * x * r4, fx * 2.0 * x * y,
        fx * (r2 + 2.0 * x * x), fx * x * r4 * r2,  //
        0.0, yd, 0.0, 1.0, fy * y * r2, fy * y * r4, fy * (r2 + 2.0 * y * y),
        fy * 2.0 * x * y, fy * y * r4 * r2;
  }
  if (d_pixel_d_corner != nullptr) {
    // d(radial)/d(r^2), then d(xd, yd)/d(x, y).
    const double d_radial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
    const double dxd_dx =
        radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x;
    const double dxd_dy = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y;
    const double dyd_dx = dxd_dy;
    const double dyd_dy =
        radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x;
    const double a = fx * inv_z;
    const double b = fy * inv_z;
    *d_pixel_d_corner << a * dxd_dx, a * dxd_dy,
        -a * (dxd_dx * x + dxd_dy * y),  //
        b * dyd_dx, b * dyd_dy, -b * (dyd_dx * x + dyd_dy * y);
  }
  return true;
}

// d(residual)/d(pose block) = [d_pixel_d_point * d(q*v)/dq | d_pixel_d_point]
// (2 x 7, row-major) for the pose applied to point v.
inline void PoseBlockJacobian(const RowMajor2x3& d_pixel_d_point,
                              const double* pose, const Eigen::Vector3d& v,
                              double* jacobian) {
  Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> d(jacobian);
  d.leftCols<4>() = d_pixel_d_point * QuaternionVectorJacobian(pose, v);
  d.rightCols<3>() = d_pixel_d_point;
}

// d(residual)/d(board_warp) (2 x 2, row-major) from d(pixel)/d(corner's
// board z) (the warp moves the corner along board z by w . basis).
inline void WarpBlockJacobian(const Eigen::Vector2d& d_pixel_d_board_z,
                              const Eigen::Vector2d& warp_basis,
                              double* jacobian) {
  Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>> d(jacobian);
  d = d_pixel_d_board_z * warp_basis.transpose();
}

// What both analytic residuals hold: the observed pixel, the nominal
// corner and its warp basis.
struct ObservedCorner {
  Eigen::Vector2d observed_px;
  Eigen::Vector3d corner_in_board;
  Eigen::Vector2d warp_basis;

  // The corner on the board warped by board_warp (metres, board frame).
  Eigen::Vector3d Warped(const double* board_warp) const {
    Eigen::Vector3d corner_m;
    WarpedBoardCorner(corner_in_board, warp_basis, board_warp, corner_m.data());
    return corner_m;
  }
  // Predicted minus observed, pixels.
  void Residual(const double* pixel_px, double* residuals) const {
    residuals[0] = pixel_px[0] - observed_px.x();
    residuals[1] = pixel_px[1] - observed_px.y();
  }
};

}  // namespace board_reprojection_internal

// BoardReprojectionError<BrownConradyModel> with analytic Jacobians.
// Parameter blocks: intrinsics [9], cam_from_board [7], board_warp [2].
class BoardReprojectionAnalytic final
    : public ceres::SizedCostFunction<2, BrownConradyModel::kNumParams, 7, 2> {
 public:
  BoardReprojectionAnalytic(const Eigen::Vector2d& observed_px,
                            const Eigen::Vector3d& corner_in_board,
                            const Eigen::Vector2d& warp_basis)
      : corner_{observed_px, corner_in_board, warp_basis} {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    namespace internal = board_reprojection_internal;
    const double* intrinsics = parameters[0];
    const double* cam_from_board = parameters[1];
    const Eigen::Vector3d corner_in_board_m = corner_.Warped(parameters[2]);
    double corner_in_cam_m[3];
    TransformPoint(cam_from_board, corner_in_board_m.data(), corner_in_cam_m);
    const bool pose_or_warp =
        jacobians != nullptr &&
        (jacobians[1] != nullptr || jacobians[2] != nullptr);
    internal::RowMajor2x3 d_pixel_d_cam;
    double pixel_px[2];
    if (!internal::ProjectWithJacobians(
            intrinsics, corner_in_cam_m, pixel_px,
            jacobians != nullptr ? jacobians[0] : nullptr,
            pose_or_warp ? &d_pixel_d_cam : nullptr)) {
      return false;
    }
    corner_.Residual(pixel_px, residuals);
    if (!pose_or_warp) return true;
    if (jacobians[1] != nullptr) {
      internal::PoseBlockJacobian(d_pixel_d_cam, cam_from_board,
                                  corner_in_board_m, jacobians[1]);
    }
    if (jacobians[2] != nullptr) {
      // Board z in the camera frame: column 2 of M(q).
      const Eigen::Vector3d board_z_in_cam =
          internal::QuaternionVectorMatrix(cam_from_board).col(2);
      internal::WarpBlockJacobian(d_pixel_d_cam * board_z_in_cam,
                                  corner_.warp_basis, jacobians[2]);
    }
    return true;
  }

 private:
  board_reprojection_internal::ObservedCorner corner_;
};

// ChainedBoardReprojectionError<BrownConradyModel> with analytic Jacobians.
// Parameter blocks: intrinsics of the second camera [9], second_from_first
// [7], first_from_board [7], board_warp [2]. With p_first = q1 * X + t1 and
// p_second = q2 * p_first + t2, the first pose's Jacobians pass through
// M(q2): d(pixel)/d(p_first) = d(pixel)/d(p_second) * M(q2).
class ChainedBoardReprojectionAnalytic final
    : public ceres::SizedCostFunction<2, BrownConradyModel::kNumParams, 7, 7,
                                      2> {
 public:
  ChainedBoardReprojectionAnalytic(const Eigen::Vector2d& observed_px,
                                   const Eigen::Vector3d& corner_in_board,
                                   const Eigen::Vector2d& warp_basis)
      : corner_{observed_px, corner_in_board, warp_basis} {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    namespace internal = board_reprojection_internal;
    const double* intrinsics = parameters[0];
    const double* second_from_first = parameters[1];
    const double* first_from_board = parameters[2];
    const Eigen::Vector3d corner_in_board_m = corner_.Warped(parameters[3]);
    Eigen::Vector3d corner_in_first_m;
    double corner_in_second_m[3];
    TransformPoint(first_from_board, corner_in_board_m.data(),
                   corner_in_first_m.data());
    TransformPoint(second_from_first, corner_in_first_m.data(),
                   corner_in_second_m);
    const bool poses_or_warp =
        jacobians != nullptr &&
        (jacobians[1] != nullptr || jacobians[2] != nullptr ||
         jacobians[3] != nullptr);
    internal::RowMajor2x3 d_pixel_d_second;
    double pixel_px[2];
    if (!internal::ProjectWithJacobians(
            intrinsics, corner_in_second_m, pixel_px,
            jacobians != nullptr ? jacobians[0] : nullptr,
            poses_or_warp ? &d_pixel_d_second : nullptr)) {
      return false;
    }
    corner_.Residual(pixel_px, residuals);
    if (!poses_or_warp) return true;
    if (jacobians[1] != nullptr) {
      internal::PoseBlockJacobian(d_pixel_d_second, second_from_first,
                                  corner_in_first_m, jacobians[1]);
    }
    if (jacobians[2] == nullptr && jacobians[3] == nullptr) return true;
    const internal::RowMajor2x3 d_pixel_d_first =
        d_pixel_d_second * internal::QuaternionVectorMatrix(second_from_first);
    if (jacobians[2] != nullptr) {
      internal::PoseBlockJacobian(d_pixel_d_first, first_from_board,
                                  corner_in_board_m, jacobians[2]);
    }
    if (jacobians[3] != nullptr) {
      const Eigen::Vector3d board_z_in_first =
          internal::QuaternionVectorMatrix(first_from_board).col(2);
      internal::WarpBlockJacobian(d_pixel_d_first * board_z_in_first,
                                  corner_.warp_basis, jacobians[3]);
    }
    return true;
  }

 private:
  board_reprojection_internal::ObservedCorner corner_;
};

}  // namespace mmcal
