// The TRUE lens's rays for the renderers (lens_rays.h): Unproject with the
// fold radius cached, rows of pixel-corner rays.
#include "datasets/lens_rays.h"

#include <algorithm>

#include <glog/logging.h>

#include "calib/core/parallel.h"

namespace mmcal {

LensRays::LensRays(const CameraIntrinsics& camera) : camera_(camera) {
  CHECK_GT(camera.width, 0);
  CHECK_GT(camera.height, 0);
  CHECK(camera.fx() > 0.0 && camera.fy() > 0.0)
      << "focal lengths must be positive";
  for (int k = BrownConradyModel::kK1; k < BrownConradyModel::kNumParams; ++k) {
    if (camera.params[k] != 0.0) distorted_ = true;
  }
  if (distorted_) fold_radius_ = FoldRadius(camera);
}

Eigen::Vector2d LensRays::At(double u, double v) const {
  // A pinhole camera's ray is affine in (u, v), so interpolating it is exact.
  if (!distorted_) {
    return {(u - camera_.cx()) / camera_.fx(),
            (v - camera_.cy()) / camera_.fy()};
  }
  return camera_.Unproject(Eigen::Vector2d(u, v), fold_radius_)
      .value_or(Eigen::Vector2d::Constant(std::nan("")));
}

LensRays LensRays::WithCornerGrid(const CameraIntrinsics& camera, int threads) {
  LensRays lens(camera);
  const int row = camera.width + 1;
  std::vector<Eigen::Vector2d> grid(static_cast<size_t>(row) *
                                    (camera.height + 1));
  ParallelFor(camera.height + 1, ResolveThreadCount(threads), [&](int i) {
    lens.CornerRow(i, grid.data() + static_cast<size_t>(i) * row);
  });
  lens.corner_grid_ = std::move(grid);
  return lens;
}

void LensRays::CornerRow(int i, Eigen::Vector2d* rays) const {
  const int row = camera_.width + 1;
  if (!corner_grid_.empty()) {
    const Eigen::Vector2d* stored =
        corner_grid_.data() + static_cast<size_t>(i) * row;
    std::copy(stored, stored + row, rays);
    return;
  }
  for (int j = 0; j < row; ++j) rays[j] = At(j - 0.5, i - 0.5);
}

}  // namespace mmcal
