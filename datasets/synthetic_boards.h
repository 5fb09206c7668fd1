// Synthetic board observations for the stereo calibration: a planar board in
// seeded random poses in front of a stereo rig, its corners projected with
// the TRUE camera models, Gaussian pixel noise, and optional gross outliers.
// Used by the end-to-end tests, the NEES test, the benchmark and `mmcal demo`
// until the renderer exists. Everything is reproducible from the seed.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/observations.h"
#include "calib/camera/stereo_rig.h"
#include "calib/core/rigid.h"

namespace mmcal {

struct SyntheticBoardOptions {
  int num_views = 25;           // board poses
  double min_distance_m = 0.5;  // board centre distance from the left camera
  double max_distance_m = 2.5;
  double max_tilt_deg = 50.0;     // about the board's x and y axes
  double max_roll_deg = 30.0;     // about the viewing direction
  double corner_noise_px = 0.3;   // Gaussian sigma per coordinate
  double outlier_fraction = 0.0;  // share of corners moved grossly
  double outlier_min_px = 10.0;   // outlier displacement, uniform in [min, max]
  double outlier_max_px = 50.0;
  double margin_px = 5.0;  // corners this close to the border are not seen
  double min_right_visible = 0.5;  // share of corners the right camera must see
  // Share of corners the left camera must see; 1 = whole boards only (a
  // chessboard detector needs them), less = partial views (AprilGrids).
  double min_left_visible = 1.0;
  // A hand-held board that flexes between views: each view's corners move
  // along the board's normal by fx (1 - xr^2) + fy (1 - yr^2) + ft xr yr
  // (BoardWarpShape, calib/camera/target.h; xr, yr in [-1, 1] over the
  // corners), fx, fy, ft ~ N(0, board_flex_m^2) drawn per view from a
  // generator of its own (the other draws are those of board_flex_m = 0):
  // errors common to the neighbouring corners of a view, as a real
  // capture's (docs/stereo-calibration.md, "Residuals of real photographs").
  double board_flex_m = 0.0;
  uint64_t seed = 1;
  bool Check(std::string* why) const;
};

struct SyntheticBoardData {
  std::vector<StereoView> views;
  std::vector<Rigid3d> left_from_board;  // truth per view
  // Corner observations that were made outliers: (view, right?, index).
  struct Outlier {
    int view;
    bool right;
    int index;
  };
  std::vector<Outlier> outliers;
};

// The paper's rig (docs/method.md) with the monotonic lens for both cameras:
// left fx 755.7, fy 749.4, cx 671.3, cy 279.4; right fx 737.0797, fy 738.1565
// with the principal point of the left (the paper gives none for the right);
// k1 -0.25, k2 0.05, p1 0.0008, p2 -0.0011; 1280 x 720; right_from_left =
// rotation vector (0.0079, 0.0276, -0.0196) rad (the paper's omega, phi,
// kappa, small enough that the Euler order does not matter at 1e-4 rad),
// translation (-119.936, -0.3041, -0.821) mm.
StereoRig PaperStereoRig();

SyntheticBoardData MakeSyntheticBoardViews(
    const StereoRig& truth,
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const SyntheticBoardOptions& options);

// Inner-corner grid of a chessboard, id = row * cols + col, (col*s, row*s, 0).
std::vector<Eigen::Vector3d> ChessboardCorners(int rows, int cols,
                                               double square_m);

}  // namespace mmcal
