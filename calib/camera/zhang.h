// Closed-form initialisation of a pinhole camera from planar-target views
// (Z. Zhang, "A flexible new technique for camera calibration", PAMI 2000,
// section 3.1 and appendix B), with zero skew imposed as an extra row.
// Distortion is ignored here; the bundle adjustment estimates it.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

#include "calib/camera/camera_model.h"
#include "calib/camera/observations.h"
#include "calib/core/rigid.h"

namespace mmcal {

// Homography taking board-plane (x, y) in metres to pixels, by normalised
// DLT (OpenCV's findHomography without outlier rejection). nullopt for fewer
// than 4 points or a degenerate fit.
std::optional<Eigen::Matrix3d> BoardToImageHomography(
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const CornerObservations& observations);

// K from at least 2 (3 for a fully free principal point) homographies.
// nullopt when the views do not determine it (e.g. all boards parallel).
std::optional<Eigen::Matrix3d> ZhangIntrinsics(
    const std::vector<Eigen::Matrix3d,
                      Eigen::aligned_allocator<Eigen::Matrix3d>>& homographies,
    int image_width, int image_height);

// cam_from_board by planar PnP (OpenCV's IPPE: both solutions of the planar
// ambiguity are scored by reprojection error, the better one is refined by
// Levenberg-Marquardt), with the camera's distortion.
std::optional<Rigid3d> BoardPoseFromCorners(
    const CameraIntrinsics& camera,
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const CornerObservations& observations);

}  // namespace mmcal
