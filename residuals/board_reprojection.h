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
#pragma once

#include <Eigen/Core>
#include <ceres/autodiff_cost_function.h>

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

}  // namespace mmcal
