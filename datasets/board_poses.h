// Board poses a person would hold in front of the stereo rig, for the board
// session of the synthetic lab (docs/dataset-format.md, "Board poses"), and
// the check of one board view that says why a camera would not find it.
//
// MakeHeldBoardPoses draws each pose from the scene file's generator
// (BoardPoseGenerator, scene_config.h) and keeps it only when
// - the board's printed area (corner grid plus white margin) lies in both
//   images at least margin_px from the border (BoardViewProblem),
// - each camera sees the board at most max_tilt_deg from its line of sight
//   (the angle between the board's normal and the ray to its centre), and
// - the printed area meets nothing of the room (ValidateBoardPoses).
// The board centres are spread over a grid of image cells (one cell a view,
// the outer cells' boards pushed against the image border, the corner
// cells' into the corner) and the distances over [min_distance_m,
// max_distance_m] (one stratum a view, the far ones to the outer cells;
// moved nearer where the room is in the way), so the corners and edges of
// both images and the depth range the room allows are covered.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/camera_model.h"
#include "calib/camera/target.h"
#include "calib/core/rigid.h"
#include "datasets/scene_config.h"

namespace mmcal {

// The printed area of `target` in the board frame (z = 0): the corner grid
// plus the white margin board_renderer prints around it (two squares of a
// chessboard beyond its inner corners, one tag pitch of an AprilGrid).
struct BoardPrintedArea {
  Eigen::Vector2d min_in_board_m;
  Eigen::Vector2d max_in_board_m;
};
BoardPrintedArea PrintedAreaOf(const TargetSpec& target);

// Why `camera` would not see the whole board at cam_from_board, in words
// ("3 of 54 corners outside the image", "the printed area is cut by the
// image border (12 px outside)", "seen at 71.2 deg from the line of sight
// (at most 40.0)", "the board is behind the camera"), or empty when every
// corner and the printed area are at least margin_px inside the image and
// the board is seen at most max_view_angle_deg from the line of sight.
std::string BoardViewProblem(const TargetSpec& target,
                             const CameraIntrinsics& camera,
                             const Rigid3d& cam_from_board, double margin_px,
                             double max_view_angle_deg);

// The largest angle from the line of sight at which the chessboard
// detector with its defaults (findChessboardCornersSB, no oblique search,
// calib/camera/target_detector.h) is expected to find the lab's board:
// tests/lab_stereo_test.cc saw it find none at 66 to 77 deg. `mmcal
// simulate` warns of views beyond it (and of views not whole in the image).
constexpr double kDetectableViewAngleDeg = 60.0;

// The angle between the board's normal and the ray from the camera centre
// to the board's centre, degrees (0: the board faces the camera).
double BoardViewAngleDeg(const TargetSpec& target,
                         const Rigid3d& cam_from_board);

// generator.count poses in the world (see above), reproducible from
// generator.seed; world_from_left places the left camera in `scene`.
// Throws InputError when a pose cannot be placed (the room too small for
// the distances, the tilts or the margin asked for), naming the pose.
std::vector<Rigid3d> MakeHeldBoardPoses(const Scene& scene,
                                        const TargetSpec& target,
                                        const StereoRig& stereo,
                                        const Rigid3d& world_from_left,
                                        const BoardPoseGenerator& generator);

}  // namespace mmcal
