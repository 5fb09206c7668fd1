// Finds a calibration target's corners in an image and labels each with its
// corner id (TargetSpec::CornerPointsInBoard), for chessboards through
// OpenCV and for AprilGrids through libapriltag (tag36h11).
//
// Chessboard corners: OpenCV's sector-based detector finds the grid, then
// each corner is refined by fitting a model of the X-junction (two straight
// edges, integrated over the pixel area and blurred) to the pixels of a
// window shaped by the local grid, so strongly foreshortened views keep
// enough pixels without reaching the neighbouring corners. The fit checks
// itself and drops corners it cannot trust (DetectionReport counts them);
// every returned corner has passed. docs/targets.md has the measured
// accuracy.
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

#include <string>

#include <opencv2/core.hpp>

#include "calib/camera/observations.h"
#include "calib/camera/target.h"

namespace mmcal {

// How chessboard corners are refined after the coarse detection.
enum class ChessboardRefinement {
  // Fit a model of the X-junction (two straight, blurred, pixel-integrated
  // edges) to the pixels of a window shaped by the local grid; corners that
  // fail the fit's own checks are dropped (see DetectionReport).
  kXJunctionFit,
  // cv::cornerSubPix with a square window of half-side subpixel_window_px,
  // cut to half the smallest square; corners are never dropped.
  kCornerSubPix,
};

struct DetectorOptions {
  // Refine the detected corners: chessboard as chessboard_refinement says,
  // AprilGrid by re-fitting each tag edge (see the .cc for why not
  // cornerSubPix).
  bool subpixel_refine = true;
  // Chessboard: the refinement method.
  ChessboardRefinement chessboard_refinement =
      ChessboardRefinement::kXJunctionFit;
  // kCornerSubPix: half-side w of the cornerSubPix window (2w+1 px square);
  // AprilGrid: half-length of the edge profiles, px. Shrunk per board / tag
  // so it never reaches a neighbouring corner or a tag's data bits.
  int subpixel_window_px = 5;
  // kXJunctionFit: the fit uses pixels at most this far (px) from both edges
  // through the corner; the window is also cut to 0.7 of a square along each
  // grid direction and kept 2 px clear of the next edges.
  double chessboard_fit_window_px = 12.0;
  // kXJunctionFit: a corner whose position's standard deviation from the
  // fit's covariance exceeds this, px, is dropped.
  double chessboard_max_corner_sigma_px = 0.1;
  // Chessboard: add CALIB_CB_FAST_CHECK. Off by default because it can
  // reject blurred boards, but without it findChessboardCorners can spend
  // seconds on a noisy frame that has no board; turn it on for videos.
  bool chessboard_fast_check = false;
  // Chessboard: when the sector-based detector (findChessboardCornersSB)
  // finds nothing, try the classic findChessboardCorners too. It can take
  // seconds to minutes on a tilted 1280 x 720 view.
  bool chessboard_classic_fallback = false;
  // Chessboard: when nothing else found the board, search again for a board
  // seen at a grazing angle: SB on the image's saddle-point region stretched
  // 2x and 3x along four directions. Up to ~3 s per image without a board
  // (Release, one core, 1280 x 720), so off by default.
  bool chessboard_oblique_search = false;
  // AprilGrid: libapriltag's quad_decimate; 1 searches quads at full
  // resolution (most reliable on small tags), 2 is faster on large images.
  double apriltag_quad_decimate = 1.0;
  // AprilGrid: tags with a corner closer than this to the image edge, px, are
  // dropped (their corners would be cut by the border).
  double min_border_distance_px = 4.0;

  // True when every field is in range: subpixel_window_px in [1, 30],
  // chessboard_fit_window_px in [2, 100], chessboard_max_corner_sigma_px in
  // (0, 10], apriltag_quad_decimate in [1, 8], min_border_distance_px in
  // [0, 1000]. Otherwise false and, if why is not null, *why names the field.
  bool Check(std::string* why = nullptr) const;
};

// What DetectTarget did besides returning the corners: whether it found the
// target and which corners its own checks dropped (no truth involved).
struct DetectionReport {
  bool found = false;  // the target was found (possibly every corner dropped)
  // Chessboard: found by DetectorOptions::chessboard_oblique_search.
  bool oblique_search_used = false;
  // Chessboard corners dropped by the X-junction fit's checks: the window
  // held too few pixels; the fit or its re-centring did not converge; the
  // fitted junction had the wrong shape (edges far from the grid
  // directions, too little contrast, squares of the wrong colours, moved
  // more than 0.4 square from the coarse corner or onto another corner);
  // the residual exceeded 15 % of the amplitude; the corner's standard
  // deviation exceeded chessboard_max_corner_sigma_px.
  int rejected_window = 0;
  int rejected_not_converged = 0;
  int rejected_shape = 0;
  int rejected_residual = 0;
  int rejected_uncertain = 0;
  // AprilGrid: tags whose edge refinement failed; they keep libapriltag's
  // corners.
  int tags_unrefined = 0;

  int RejectedCorners() const {
    return rejected_window + rejected_not_converged + rejected_shape +
           rejected_residual + rejected_uncertain;
  }
};

// Returns the corners found in an 8-bit grayscale or BGR (converted) image;
// empty if the target is not found. Pixel convention: (0,0) is the centre of
// the top-left pixel (OpenCV's). A chessboard's corners are all there unless
// the refinement dropped some (counted in *report when report is not null).
// CHECK-fails on an invalid target or options, an empty image or another
// pixel type.
CornerObservations DetectTarget(const TargetSpec& target, const cv::Mat& image,
                                const DetectorOptions& options = {},
                                DetectionReport* report = nullptr);

}  // namespace mmcal
