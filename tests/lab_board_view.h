// A board view as the system tests that render the board session
// themselves render it (tests/lab_boards_test.cc, tests/lab_realism_test.cc):
// view i's image in camera `side` (0 left, 1 right), noise seed 2 i + side +
// 1, the view's print (ViewBoardPrint of the rig's print with the seed
// kLabBoardFlexSeed: a hand-held board's flex, the same for both cameras),
// its true corners, and the target detected in it.
#pragma once

#include <cstdint>

#include "calib/camera/stereo_rig.h"
#include "calib/camera/target_detector.h"
#include "calib/core/parallel.h"
#include "calib/core/rigid.h"
#include "datasets/board_renderer.h"
#include "datasets/lens_rays.h"

namespace mmcal {

constexpr uint64_t kLabBoardFlexSeed = 1;

struct LabBoardView {
  Rigid3d cam_from_board;
  std::vector<Eigen::Vector3d> printed_in_board;  // the view's true corners
  CornerObservations corners;
};

// The board at left_from_board seen by camera `side` of `stereo` through
// `lens` (that camera's rays), with the given camera realism and print.
// session != 0 draws another capture: the noise seed and the flex from
// (session, view, side) instead of the fixed ones.
inline LabBoardView RenderLabBoardView(
    const TargetSpec& target, const LensRays& lens, const StereoRig& stereo,
    const Rigid3d& left_from_board, int view, int side,
    const CameraRealism& realism, const BoardPrint& print,
    const DetectorOptions& detector, uint64_t session = 0) {
  LabBoardView out;
  out.cam_from_board =
      side ? stereo.right_from_left * left_from_board : left_from_board;
  BoardRenderOptions render;
  const uint64_t image = static_cast<uint64_t>(2 * view + side + 1);
  render.seed = session == 0
                    ? static_cast<uint32_t>(image)
                    : static_cast<uint32_t>(
                          SplitMix64(session ^ SplitMix64(image)) >> 32);
  render.realism = realism;
  render.print = ViewBoardPrint(
      print, session == 0 ? kLabBoardFlexSeed : SplitMix64(session), view);
  out.printed_in_board = PrintedCornerPointsInBoard(target, render.print);
  out.corners = DetectTarget(
      target, RenderBoardImage(target, lens, out.cam_from_board, render),
      detector);
  return out;
}

}  // namespace mmcal
