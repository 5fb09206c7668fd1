// The rays of a camera's TRUE lens, shared by the renderers
// (board_renderer.h, scene_renderer.h): the normalised undistorted ray
// (x, y) through an image point, by CameraIntrinsics::Unproject (Newton on
// the Brown distortion) with the lens's fold radius computed once, and the
// rays of a pixel's sub-samples interpolated bilinearly between the rays of
// the pixel's four corners.
//
// Each pixel (u, v) covers [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5] (pixel
// centres at integers, docs/conventions.md); corner (i, j) of the corner
// grid is the image point (j - 0.5, i - 0.5), the top-left corner of pixel
// (j, i). Interpolating is exact for a pinhole camera and at most 5e-4 px
// off in the corners of a 1280 x 720 image through the k1 = -0.25 lens of
// docs/method.md; it saves one Newton solve per sample. A sample whose
// pixel has a corner without a ray (beyond the lens's fold) is unprojected
// by itself, and may have no ray either (NaN).
//
// A renderer that images many poses through one lens (the simulator's 30
// board views a camera) builds the LensRays once with every corner's ray
// computed up front (WithCornerGrid): CornerRow then copies a stored row,
// the same numbers as computing it, and the Newton solves are done once a
// camera instead of once an image.
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/camera_model.h"

namespace mmcal {

class LensRays {
 public:
  // CHECK-fails on an image size or focal length that is not positive.
  explicit LensRays(const CameraIntrinsics& camera);

  // The same, with the rays of all (width + 1) x (height + 1) pixel
  // corners computed now, on `threads` threads (0: every core), and
  // stored (16 bytes a corner: 14.8 MB for 1280 x 720).
  static LensRays WithCornerGrid(const CameraIntrinsics& camera, int threads);

  // The normalised undistorted ray (x, y) through image point (u, v)
  // (pixels); NaN in both where the lens has none.
  Eigen::Vector2d At(double u, double v) const;
  static bool Valid(const Eigen::Vector2d& ray) {
    return std::isfinite(ray.x());
  }

  // Corner row i in [0, height]: rays[j] = At(j - 0.5, i - 0.5) for j in
  // [0, width]; `rays` holds width + 1 entries.
  void CornerRow(int i, Eigen::Vector2d* rays) const;

  // The ray of image point (u - 0.5 + c, v - 0.5 + b) of pixel (u, v), c and
  // b in [0, 1], from the pixel's corner rays top[u], top[u + 1]
  // (CornerRow(v)) and bottom[u], bottom[u + 1] (CornerRow(v + 1)):
  // interpolated bilinearly when the four have a ray, At() otherwise.
  Eigen::Vector2d Sample(const Eigen::Vector2d* top,
                         const Eigen::Vector2d* bottom, int u, int v, double c,
                         double b) const {
    const Eigen::Vector2d& r00 = top[u];
    const Eigen::Vector2d& r01 = top[u + 1];
    const Eigen::Vector2d& r10 = bottom[u];
    const Eigen::Vector2d& r11 = bottom[u + 1];
    if (!(Valid(r00) && Valid(r01) && Valid(r10) && Valid(r11))) {
      return At(u - 0.5 + c, v - 0.5 + b);
    }
    return (1 - b) * ((1 - c) * r00 + c * r01) + b * ((1 - c) * r10 + c * r11);
  }

  const CameraIntrinsics& camera() const { return camera_; }

 private:
  CameraIntrinsics camera_;
  bool distorted_ = false;    // any of k1 .. k3 non-zero
  double fold_radius_ = 0.0;  // FoldRadius(camera_) when distorted_
  // Row-major corner rays, (height + 1) rows of (width + 1); empty unless
  // built by WithCornerGrid.
  std::vector<Eigen::Vector2d> corner_grid_;
};

}  // namespace mmcal
