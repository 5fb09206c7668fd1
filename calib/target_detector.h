// Finds a calibration target's corners in an image and labels each with its
// corner id (TargetSpec::CornerPointsInBoard), for chessboards through
// OpenCV and for AprilGrids through libapriltag (tag36h11).
//
// Pixel convention: (0, 0) is the centre of the top-left pixel (OpenCV's and
// docs/conventions.md). libapriltag reports corners with pixel centres at
// +0.5; DetectTarget removes that offset.
//
// Chessboard ids. OpenCV returns the rows x cols grid in some order; the
// detector relabels it so that (1) the order is a proper rotation of the
// board, never a mirror image (board x cross board y points into the image,
// as it does for the printed side), (2) the square bounded by corners 0, 1,
// cols, cols + 1 is the darker one, as on the printed board (target.h), and
// (3) among the labellings still possible, corner 0 is the one nearest the
// image's top-left corner. (2) pins the labelling down for boards with
// rows + cols odd (e.g. 9 x 6). A board with rows + cols even (8 x 6, 7 x 5)
// is unchanged by a 180 degree turn, so it cannot be told apart from its
// rotated self; (3) then chooses, and a view of such a board turned upside
// down gets the ids of the other end. Calibration stays valid because each
// view has its own board pose, but anything that relates board poses across
// views (e.g. a fixed board seen by two cameras at different times) needs an
// odd x even board or an AprilGrid. Square boards (rows == cols) add a 90
// degree ambiguity that (2) resolves only when rows is odd; avoid them.
//
// AprilGrid ids. Each tag36h11 detection with id < rows * cols yields its
// four corners as ids 4 * tag_id + k in Kalibr's order; tags seen twice
// (a stray tag) and tags with a corner near the image edge are dropped, so a
// partly visible board gives the corners of its fully visible tags. Corners
// are sorted by id. The edge refinement fits straight lines to the tag edges:
// on a strongly distorting lens the edges of large tags bend and the
// corners move by a fraction of the bend (libapriltag's own corners share
// this); use tags that are small in the image there.
#pragma once

#include <opencv2/core.hpp>

#include "calib/observations.h"
#include "calib/target.h"

namespace mmcal {

struct DetectorOptions {
  // Refine the detected corners: chessboard by cv::cornerSubPix, AprilGrid
  // by re-fitting each tag edge (see the .cc for why not cornerSubPix).
  bool subpixel_refine = true;
  // Chessboard: half-side w of the cornerSubPix window (2w+1 px square);
  // AprilGrid: half-length of the edge profiles, px. Shrunk per board / tag
  // so it never reaches a neighbouring corner or a tag's data bits.
  int subpixel_window_px = 5;
  // Chessboard: add CALIB_CB_FAST_CHECK. Off by default because it can
  // reject blurred boards, but without it findChessboardCorners can spend
  // seconds on a noisy frame that has no board; turn it on for videos.
  bool chessboard_fast_check = false;
  // Chessboard: when the sector-based detector (findChessboardCornersSB)
  // finds nothing, try the classic findChessboardCorners too. It can take
  // seconds to tens of seconds on a tilted 1280 x 720 view.
  bool chessboard_classic_fallback = false;
  // AprilGrid: libapriltag's quad_decimate; 1 searches quads at full
  // resolution (most reliable on small tags), 2 is faster on large images.
  double apriltag_quad_decimate = 1.0;
  // AprilGrid: tags with a corner closer than this to the image edge, px, are
  // dropped (their corners would be cut by the border).
  double min_border_distance_px = 4.0;

  // True when every field is in range: subpixel_window_px in [1, 30],
  // apriltag_quad_decimate in [1, 8], min_border_distance_px in [0, 1000].
  bool Check() const;
};

// Returns the corners found in an 8-bit grayscale or BGR (converted) image;
// empty if the target is not found. Pixel convention: (0,0) is the centre of
// the top-left pixel (OpenCV's). CHECK-fails on an invalid target or options,
// an empty image or another pixel type.
CornerObservations DetectTarget(const TargetSpec& target, const cv::Mat& image,
                                const DetectorOptions& options = {});

}  // namespace mmcal
