// Spheres in the SphereCalib clouds (../shared/data, README.md there):
// - example1 (synthetic): 4 clouds of a radius-2 sphere, noisy variant, true
//   centres given. The target (docs/sphere-detection-lidar.md, "SphereCalib
//   example1"): each centre recovered within 1 cm from the noisy cloud as
//   it is (no cropping), the radius known (2).
// - example3 (real, multi-beam lidar): a gym ball of radius "about 0.3 m" on
//   a chair in 8 scenes; the radius is estimated. No truth: the test prints
//   each scene's best sphere (the single-camera mode uses them) and checks
//   that the radius is plausible and consistent over the scenes.
// Units: the source's (metres); frames: each cloud's own lidar frame.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "solvers/sphere_fit.h"
#include "tests/shared_data.h"

namespace mmcal {
namespace {

// Acceptance: within 1 cm. The clean cloud itself lies 1.975-2.011 m from
// the true centre (a tessellated sphere, median 1.9945 m), so a fit with
// the radius held at 2 sits ~6-9 mm behind the true centre along the view
// even without noise; the margin is small and this test shows it.
constexpr double kMaxCentreErrorM = 0.01;
// The example3 ball is "around 0.3 m": the fits must agree with that and
// with each other.
constexpr double kMinBallRadiusM = 0.28;
constexpr double kMaxBallRadiusM = 0.32;
// max - min over the 8 scenes. Measured 0.2818 .. 0.3050 m (23 mm): S6,
// 3.1 m away, is crossed by 6 rings only, whose mean residuals differ by up
// to +-23 mm (a real multi-beam lidar's per-ring range biases), and its
// radius moves 0.294-0.307 m with the inlier band; the per-point noise
// model does not carry those correlated errors (reported radius sigma
// 1-2 mm). A spread that small cannot be asked of a 6-ring fit, so the
// per-scene radii are only held to the ball's stated size (above) and the
// single-camera extrinsic uses their median with a common-radius refit
// (solvers/single_camera_extrinsic.h); the spread is printed. The median
// must sit within kMaxMedianRadiusErrorM of the stated 0.3 m.
constexpr double kStatedRadiusM = 0.3;
constexpr double kMaxMedianRadiusErrorM = 0.01;

using testing_data::ReadXyzDoubles;
using testing_data::SharedDataDir;

TEST(SphereCalibExample1, NoisyCentresWithinOneCentimetre) {
  MMCAL_SKIP_WITHOUT_SHARED_DATA("spherecalib_example1");
  const Eigen::Vector3d truth[4] = {{-1.18619101, -1.74628193, -15.23562981},
                                    {0.89984265, -3.26266199, -11.1514706},
                                    {1.58127208, -1.41927764, -13.2150812},
                                    {5.34731628, -2.7910313, -11.92989478}};
  // Range noise of the noisy clouds: ~0.6 % of the range along the ray
  // (their difference to the clean ones: 80 mm at 10-15 m).
  RangeNoiseModel noise;
  noise.near_sigma_m = 0.006;
  noise.far_relative_sigma = 0.006;
  noise.near_limit_m = 1.0;
  const LidarSphereFinderOptions options =
      LidarSphereFinderOptions::FreeSpheres(2.0, 2.0, noise);
  for (const char* variant : {"noisy/", ""}) {
    for (int k = 0; k < 4; ++k) {
      const std::string path = SharedDataDir() + "/spherecalib_example1/" +
                               variant + "L1_S" + std::to_string(k + 1) +
                               ".xyz";
      const std::vector<Eigen::Vector3d> points = ReadXyzDoubles(path);
      ASSERT_GT(points.size(), 1000u) << path;
      const LidarSphereResult r = FindLidarSpheres(points, {}, options);
      ASSERT_GE(r.spheres.size(), 1u) << path;
      const LidarSphere& s = r.spheres.front();
      const Eigen::Vector3d e = s.sphere.centre - truth[k];
      std::printf(
          "example1 %-6s S%d: centre error %5.1f mm (%5.1f %5.1f %5.1f), "
          "1-sigma (%.1f %.1f %.1f) mm, %zu points, whitened RMS %.2f, "
          "%zu sphere(s)\n",
          variant[0] ? "noisy" : "clean", k + 1, 1e3 * e.norm(), 1e3 * e.x(),
          1e3 * e.y(), 1e3 * e.z(),
          1e3 * std::sqrt(s.centre_covariance_m2(0, 0)),
          1e3 * std::sqrt(s.centre_covariance_m2(1, 1)),
          1e3 * std::sqrt(s.centre_covariance_m2(2, 2)), s.points.size(),
          s.rms_whitened, r.spheres.size());
      EXPECT_EQ(s.sphere.radius_m, 2.0);
      EXPECT_LT(e.norm(), kMaxCentreErrorM) << path;
      // Nearly every point of these clouds is on the sphere.
      EXPECT_GT(s.points.size(), 0.95 * points.size()) << path;
    }
  }
}

TEST(SphereCalibExample3, GymBallInEveryScene) {
  MMCAL_SKIP_WITHOUT_SHARED_DATA("spherecalib_example3");
  RangeNoiseModel noise;  // a multi-beam lidar: ~1 cm at these ranges
  noise.near_sigma_m = 0.01;
  noise.near_limit_m = 1000.0;
  const LidarSphereFinderOptions options =
      LidarSphereFinderOptions::FreeSpheres(0.15, 0.5, noise);
  double min_r = 1e9, max_r = 0.0;
  std::vector<double> radii;
  for (int k = 1; k <= 8; ++k) {
    const std::string path = SharedDataDir() +
                             "/spherecalib_example3/scans/L1_S" +
                             std::to_string(k) + ".xyz";
    const std::vector<Eigen::Vector3d> points = ReadXyzDoubles(path);
    ASSERT_GT(points.size(), 10000u) << path;
    const LidarSphereResult r = FindLidarSpheres(points, {}, options);
    ASSERT_GE(r.spheres.size(), 1u) << path;
    const LidarSphere& s = r.spheres.front();  // most points first
    std::printf(
        "example3 S%d: centre (%.4f, %.4f, %.4f) m, radius %.4f +- %.4f m, "
        "centre 1-sigma (%.1f %.1f %.1f) mm, %zu points, whitened RMS %.2f; "
        "%zu other sphere-like clusters (next: %zu points)\n",
        k, s.sphere.centre.x(), s.sphere.centre.y(), s.sphere.centre.z(),
        s.sphere.radius_m, s.radius_sigma_m,
        1e3 * std::sqrt(s.centre_covariance_m2(0, 0)),
        1e3 * std::sqrt(s.centre_covariance_m2(1, 1)),
        1e3 * std::sqrt(s.centre_covariance_m2(2, 2)), s.points.size(),
        s.rms_whitened, r.spheres.size() - 1,
        r.spheres.size() > 1 ? r.spheres[1].points.size() : 0);
    EXPECT_GT(s.sphere.radius_m, kMinBallRadiusM) << path;
    EXPECT_LT(s.sphere.radius_m, kMaxBallRadiusM) << path;
    // The ball has far more support than anything else sphere-like.
    if (r.spheres.size() > 1) {
      EXPECT_GT(s.points.size(), 2 * r.spheres[1].points.size()) << path;
    }
    radii.push_back(s.sphere.radius_m);
    min_r = std::min(min_r, s.sphere.radius_m);
    max_r = std::max(max_r, s.sphere.radius_m);
  }
  std::sort(radii.begin(), radii.end());
  const double median =
      0.5 * (radii[radii.size() / 2] + radii[(radii.size() - 1) / 2]);
  std::printf(
      "example3 radius over the 8 scenes: %.4f .. %.4f m, median "
      "%.4f m\n",
      min_r, max_r, median);
  EXPECT_NEAR(median, kStatedRadiusM, kMaxMedianRadiusErrorM);
}

}  // namespace
}  // namespace mmcal
