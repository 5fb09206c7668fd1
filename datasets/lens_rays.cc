// The TRUE lens's rays for the renderers (lens_rays.h): Unproject with the
// fold radius cached, rows of pixel-corner rays.
#include "datasets/lens_rays.h"

#include <glog/logging.h>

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

void LensRays::CornerRow(int i, Eigen::Vector2d* rays) const {
  for (int j = 0; j <= camera_.width; ++j) rays[j] = At(j - 0.5, i - 0.5);
}

}  // namespace mmcal
