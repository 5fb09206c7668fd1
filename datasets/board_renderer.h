// Synthetic images of a calibration target: the printed board (chessboard or
// AprilGrid, laid out as calib/camera/target.h describes) seen by a camera in a
// known pose, 8-bit grey, with area anti-aliasing and seeded sensor noise, and
// optionally the camera realism of datasets/camera_realism.h (blur, defocus,
// photon noise, vignetting, tone curve, JPEG) and a printed board that is
// warped and scaled (BoardPrint; the true corners are then
// PrintedCornerPointsInBoard).
// Tests render boards with it and compare DetectTarget's corners with the
// true projections; tools and benchmarks render whole captures.
//
// Each pixel (u, v) covers [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5] (pixel
// centres at integers, docs/conventions.md) and is the mean of
// supersampling^2 samples over that area, each the printed intensity where
// the sample's ray meets the board plane. A pixel whose four corners see the
// same intensity is taken as uniform and not sub-sampled, so features
// smaller than a pixel may be missed; every printed feature of a usable
// target spans several pixels.
//
// The rays come from the TRUE lens (datasets/lens_rays.h, shared with the
// scene renderer). For a camera with distortion each pixel corner is
// unprojected by CameraIntrinsics::Unproject (Newton on the distortion map,
// the lens's fold radius computed once per image) and the rays of the
// samples inside a pixel are interpolated bilinearly between its four
// corners: exact for a pinhole camera, at most 5e-4 px off in the
// corners of a 1280 x 720 image through the k1 = -0.25 lens of
// docs/method.md. Measured on that lens (Release, one core): 0.24 s per
// 1280 x 720 image of a 15 x 11 chessboard, against 0.27 s when every sample
// of the sub-sampled pixels is unprojected. Where a pixel corner has no ray
// (beyond the lens's fold) that pixel's samples are unprojected one by one,
// and samples without a ray get the background.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/camera/target.h"
#include "calib/core/rigid.h"
#include "datasets/camera_realism.h"
#include "datasets/lens_rays.h"

namespace mmcal {

struct BoardRenderOptions {
  // Samples per pixel side (supersampling^2 per pixel), in [1, 16].
  int supersampling = 4;
  // Printed intensities (grey levels) of the black and white parts of the
  // board, and of everything that is not the board, in [0, 255].
  double black = 35.0;
  double white = 215.0;
  double background = 120.0;
  // Gaussian sensor noise added to every pixel, grey levels, in [0, 100].
  double noise_sigma = 2.0;
  // Seed of the noise: same seed, same image, byte for byte.
  uint32_t seed = 1;
  // AprilGrid only: the printed tags carry ids first_tag_id + row * cols +
  // col (0 prints the board the spec describes; another value prints a board
  // whose tags are not the spec's). first_tag_id + rows * cols <= 587.
  int first_tag_id = 0;
  // The camera between the ideal image and the file (camera_realism.h);
  // the default (every effect off) gives the images of before, byte for
  // byte: noise_sigma's Gaussian added to the area-sampled mean, rounded.
  CameraRealism realism;
  // The printed board's warp and scale error (camera_realism.h); the
  // default is the flat, true-to-size print.
  BoardPrint print;

  // True when every field is in range; otherwise false and, if why is not
  // null, *why names the field and its range.
  bool Check(std::string* why) const;
};

// The printed intensity of a target at a point of its board plane (metres,
// board frame, target.h): a chessboard with one square of white margin, an
// AprilGrid (libapriltag's tag36h11 bit layout, tags upright with board y
// up) with white gaps and one tag of white margin; options.background
// outside the margin.
class BoardAlbedo {
 public:
  // CHECK-fails on a target or options that fail Check().
  BoardAlbedo(const TargetSpec& target, const BoardRenderOptions& options);
  double operator()(double x_in_board_m, double y_in_board_m) const;
  // The print is a tiling of axis-aligned rectangles of one grey each, no
  // side shorter than this (metres): a chessboard's squares, an AprilGrid's
  // cells and gaps. A box of side below it whose 4 corners read one grey is
  // that grey throughout (each rectangle meeting it holds one of its
  // corners).
  double MinPieceM() const;

 private:
  TargetSpec target_;
  double black_, white_, background_;
  int cells_per_tag_ = 0;        // aprilgrid: cells along a tag's side
  std::vector<bool> tag_cells_;  // [tag][printed row][col], true = white
};

// The grey of the print at a point of the board plane (metres, the board
// frame's x, y, as the print lies: scaled by 1 + scale_error and moved by
// the print's jitter, camera_realism.h). Away from the pattern's edges,
// further than the jitter's bound, it reads the albedo once per box corner
// instead of inverting the jitter; the same grey either way.
class PrintedAlbedo {
 public:
  PrintedAlbedo(const TargetSpec& target, const BoardRenderOptions& options);
  double operator()(double x_in_board_m, double y_in_board_m) const;
  // The same by inverting the jitter at every point (for tests).
  double ByInversion(double x_in_board_m, double y_in_board_m) const;
  // The print it reads: its warp and 1 / (1 + scale_error).
  const BoardWarp& warp() const { return warp_; }
  double inv_scale() const { return inv_scale_; }

 private:
  BoardAlbedo albedo_;
  BoardWarp warp_;
  double inv_scale_;
  bool jittered_;
  double jitter_bound_m_;
  bool box_test_;  // the bound's box is smaller than any piece of the print
};

// Renders `target` seen by `camera` at cam_from_board: an 8-bit grey image
// (CV_8UC1) of camera.width x camera.height. The camera looks along +z;
// the board is seen from either side. CHECK-fails on an invalid target or
// options, an image size or focal length that is not positive.
cv::Mat RenderBoardImage(const TargetSpec& target,
                         const CameraIntrinsics& camera,
                         const Rigid3d& cam_from_board,
                         const BoardRenderOptions& options = {});

// The same through a lens whose rays are already set up (lens_rays.h;
// LensRays::WithCornerGrid for many images through one camera): the same
// image, byte for byte, as RenderBoardImage(target, lens.camera(), ...).
cv::Mat RenderBoardImage(const TargetSpec& target, const LensRays& lens,
                         const Rigid3d& cam_from_board,
                         const BoardRenderOptions& options = {});

}  // namespace mmcal
