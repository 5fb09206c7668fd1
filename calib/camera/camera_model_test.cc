#include "calib/camera/camera_model.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

// The synthetic-truth lens of docs/method.md ("The paper's figures"):
// strong but monotonic.
CameraIntrinsics MonotonicLens() {
  CameraIntrinsics c;
  c.width = 1280;
  c.height = 720;
  c.params = {755.7, 749.4, 671.3, 279.4, -0.25, 0.05, 0.0008, -0.0011, 0.0};
  return c;
}

// The paper's published left-camera radial terms (Table 3), which fold.
CameraIntrinsics PaperLens() {
  CameraIntrinsics c = MonotonicLens();
  c.params = {755.7332, 749.3707, 671.2745, 279.3662, -0.4739,
              0.0894,   0.0,      0.0,      0.0};
  return c;
}

TEST(BrownConradyModel, HandComputedProjection) {
  // fx=500 fy=400 cx=300 cy=200, k1=0.1 k2=0.01 p1=0.001 p2=0.002, k3=0.
  const double params[9] = {500, 400, 300, 200, 0.1, 0.01, 0.001, 0.002, 0};
  const double p[3] = {0.2, -0.1, 1.0};
  // x=0.2 y=-0.1 r2=0.05 radial=1+0.1*0.05+0.01*0.0025=1.005025
  // xd = 0.2*1.005025 + 2*0.001*0.2*(-0.1) + 0.002*(0.05+0.08) = 0.201225
  // yd = -0.1*1.005025 + 0.001*(0.05+0.02) + 2*0.002*0.2*(-0.1) = -0.1005125
  double uv[2];
  ASSERT_TRUE(BrownConradyModel::Project(params, p, uv));
  EXPECT_NEAR(uv[0], 500 * 0.201225 + 300, 1e-12);
  EXPECT_NEAR(uv[1], 400 * -0.1005125 + 200, 1e-12);
  const double behind[3] = {0.0, 0.0, -1.0};
  EXPECT_FALSE(BrownConradyModel::Project(params, behind, uv));
}

TEST(CameraIntrinsics, RoundTripEveryPixelOfTheImage) {
  constexpr double kRoundTripTolerancePx = 1e-9;
  const CameraIntrinsics c = MonotonicLens();
  double worst_px = 0.0;
  int failures = 0;
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const Eigen::Vector2d uv(u, v);
      const auto ray = c.Unproject(uv);
      if (!ray) {
        ++failures;
        continue;
      }
      const auto back = c.Project(Eigen::Vector3d(ray->x(), ray->y(), 1.0));
      ASSERT_TRUE(back.has_value());
      worst_px = std::max(worst_px, (*back - uv).norm());
    }
  }
  EXPECT_EQ(failures, 0);
  EXPECT_LT(worst_px, kRoundTripTolerancePx);
  std::printf("round trip over %d pixels: worst %.3g px\n", c.width * c.height,
              worst_px);
}

TEST(CameraIntrinsics, MonotonicLensIsReportedMonotonic) {
  const LensMonotonicity m = CheckMonotonicity(MonotonicLens());
  EXPECT_TRUE(m.monotonic_over_image) << m.message;
  // k1=-0.25, k2=0.05: slope 1 - 0.75 r^2 + 0.25 r^4 > 0 for all r (its
  // discriminant 0.5625 - 1 < 0), so the radial map never folds.
  EXPECT_TRUE(std::isinf(m.fold_radius));
}

TEST(CameraIntrinsics, PaperLensFoldInsideTheImageIsReported) {
  const CameraIntrinsics c = PaperLens();
  const LensMonotonicity m = CheckMonotonicity(c);
  EXPECT_FALSE(m.monotonic_over_image);
  // docs/method.md: the distorted radius peaks at 0.616 at undistorted
  // radius 1.025. Slope 1 + 3 k1 r^2 + 5 k2 r^4 = 0 gives r^2 =
  // (1.4217 - sqrt(1.4217^2 - 1.788)) / 0.894 = 1.05007, r = 1.02473.
  EXPECT_NEAR(m.fold_radius, 1.02473, 1e-4);
  EXPECT_NEAR(m.fold_radius_distorted, 0.616, 1e-3);
  EXPECT_GT(m.max_image_radius_distorted, m.fold_radius_distorted);
  EXPECT_NE(m.message.find("folds"), std::string::npos);
  // A corner pixel lies beyond the fold: no ray rather than a wrong one.
  EXPECT_FALSE(c.Unproject(Eigen::Vector2d(0.0, 719.0)).has_value());
  // The principal point still unprojects to the optical axis.
  const auto centre = c.Unproject(Eigen::Vector2d(c.cx(), c.cy()));
  ASSERT_TRUE(centre.has_value());
  EXPECT_NEAR(centre->norm(), 0.0, 1e-12);
}

// The overload with a precomputed fold radius gives the same rays, and the
// same refusals beyond the fold.
TEST(CameraIntrinsics, UnprojectWithPrecomputedFoldRadiusMatches) {
  for (const CameraIntrinsics& c : {MonotonicLens(), PaperLens()}) {
    const double fold = FoldRadius(c);
    EXPECT_EQ(fold, CheckMonotonicity(c).fold_radius);
    for (int v = 0; v < c.height; v += 37) {
      for (int u = 0; u < c.width; u += 41) {
        const Eigen::Vector2d uv(u, v);
        const auto a = c.Unproject(uv);
        const auto b = c.Unproject(uv, fold);
        ASSERT_EQ(a.has_value(), b.has_value()) << uv.transpose();
        if (a) {
          EXPECT_EQ(*a, *b);
        }
      }
    }
  }
}

}  // namespace
}  // namespace mmcal
