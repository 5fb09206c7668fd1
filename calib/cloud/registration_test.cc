// Tests of point-to-plane ICP on a synthetic room corner (floor, two
// walls, a box): a start 3 cm and 2 deg off is pulled back to the true
// transform to a fraction of a millimetre; clutter far from the surfaces
// and a partial overlap are gated out; one plane is reported degenerate, a
// start far away as too few correspondences, a capped iteration count as
// not converged; the result is the same on any number of threads.
#include "calib/cloud/registration.h"

#include <cmath>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace mmcal {
namespace {

using ::testing::HasSubstr;

// A rectangle centre + s u + t v, |s| <= half_u, |t| <= half_v.
struct Patch {
  Eigen::Vector3d centre, u, v;
  double half_u, half_v;
};

// The room corner: floor z = 0, walls x = 0 and y = 0, and a 0.6 x 0.4 x
// 0.5 m box on the floor (its top and two faces).
std::vector<Patch> RoomCorner() {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(),
                        y = Eigen::Vector3d::UnitY(),
                        z = Eigen::Vector3d::UnitZ();
  return {
      {{2.0, 1.5, 0.0}, x, y, 2.0, 1.5},    // floor
      {{0.0, 1.5, 1.25}, y, z, 1.5, 1.25},  // wall x = 0
      {{2.0, 0.0, 1.25}, x, z, 2.0, 1.25},  // wall y = 0
      {{1.5, 1.2, 0.5}, x, y, 0.3, 0.2},    // box top
      {{1.8, 1.2, 0.25}, y, z, 0.2, 0.25},  // box face x = 1.8
      {{1.5, 1.4, 0.25}, x, z, 0.3, 0.25},  // box face y = 1.4
  };
}

// n points spread over the patches by area, Gaussian noise of sigma along
// each patch's normal.
std::vector<Eigen::Vector3d> SamplePatches(const std::vector<Patch>& patches,
                                           int n, double sigma_m,
                                           uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, sigma_m);
  double total = 0;
  for (const Patch& p : patches) total += p.half_u * p.half_v;
  std::vector<Eigen::Vector3d> out;
  for (const Patch& p : patches) {
    const int count =
        static_cast<int>(std::lround(n * p.half_u * p.half_v / total));
    const Eigen::Vector3d normal = p.u.cross(p.v);
    for (int k = 0; k < count; ++k) {
      out.push_back(p.centre + unit(rng) * p.half_u * p.u +
                    unit(rng) * p.half_v * p.v + noise(rng) * normal);
    }
  }
  return out;
}

std::vector<Eigen::Vector3d> Transform(const Rigid3d& b_from_a,
                                       const std::vector<Eigen::Vector3d>& p) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& q : p) out.push_back(b_from_a * q);
  return out;
}

// Rotation (deg) and translation (m) between two transforms.
double RotationErrorDeg(const Rigid3d& a, const Rigid3d& b) {
  return RotationAngleBetween(a.rotation, b.rotation) * 180.0 / M_PI;
}
double TranslationErrorM(const Rigid3d& a, const Rigid3d& b) {
  return (a.translation - b.translation).norm();
}

constexpr double kTargetNoiseM = 0.001;
constexpr double kSourceNoiseM = 0.005;
// With ~20k correspondences of 5 mm noise over a 4 m scene the estimate
// scatters by ~0.1 mm and ~0.005 deg.
constexpr double kTranslationToleranceM = 0.0005;
constexpr double kRotationToleranceDeg = 0.02;

struct Scene {
  Rigid3d target_from_source;  // truth
  Rigid3d initial;             // 3 cm and 2 deg off
  std::vector<Eigen::Vector3d> target, source;
  Scene() {
    target_from_source =
        Rigid3d::FromAngleAxis(Eigen::Vector3d(0.035, -0.052, 0.070),
                               Eigen::Vector3d(0.045, -0.030, 0.025));
    const Rigid3d error =
        Rigid3d::FromAngleAxis(Eigen::Vector3d(0.02, -0.015, 0.018),
                               Eigen::Vector3d(0.02, -0.015, 0.015));
    initial = error * target_from_source;
    target = SamplePatches(RoomCorner(), 150000, kTargetNoiseM, 1);
    source = Transform(Inverse(target_from_source),
                       SamplePatches(RoomCorner(), 60000, kSourceNoiseM, 2));
  }
};

TEST(FitLocalPlaneTest, NormalCentroidAndVariationOfANoisyPatch) {
  const Patch tilted{{1, 2, 3},
                     Eigen::Vector3d(1, 1, 0).normalized(),
                     Eigen::Vector3d(-1, 1, 1).normalized(),
                     0.1,
                     0.1};
  const auto pts = SamplePatches({tilted}, 2000, 0.001, 7);
  std::vector<int> all(pts.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const LocalPlane p = FitLocalPlane(pts, all);
  const Eigen::Vector3d truth = tilted.u.cross(tilted.v);
  // 1 mm noise over a 0.2 m patch: the normal is good to ~0.1 deg.
  EXPECT_GT(std::abs(p.normal.dot(truth)), std::cos(0.2 * M_PI / 180));
  EXPECT_LT((p.centroid - tilted.centre).norm(), 0.005);
  EXPECT_LT(p.surface_variation, 1e-3);
  EXPECT_EQ(p.neighbours, 2000);
  EXPECT_EQ(FitLocalPlane(pts, {0, 1}).neighbours, 0);
}

TEST(RegistrationTest, RecoversTheTransformFromAFewCentimetresAndDegreesOff) {
  const Scene s;
  RegistrationTarget target(s.target);
  IcpOptions options;
  const IcpSummary r =
      RegisterPointToPlane(s.source, &target, s.initial, options);
  ASSERT_EQ(r.status, IcpStatus::kConverged) << r.message;
  EXPECT_TRUE(r.usable());
  std::printf(
      "ICP: %d iterations, %d of %d points matched, rms %.2f mm, "
      "errors %.4f deg %.4f mm (start %.2f deg %.1f mm), %.3f s\n",
      r.iterations, r.correspondences, r.source_points_used, r.rms_m * 1e3,
      RotationErrorDeg(r.target_from_source, s.target_from_source),
      TranslationErrorM(r.target_from_source, s.target_from_source) * 1e3,
      RotationErrorDeg(s.initial, s.target_from_source),
      TranslationErrorM(s.initial, s.target_from_source) * 1e3, r.seconds);
  EXPECT_LT(RotationErrorDeg(r.target_from_source, s.target_from_source),
            kRotationToleranceDeg);
  EXPECT_LT(TranslationErrorM(r.target_from_source, s.target_from_source),
            kTranslationToleranceM);
  EXPECT_EQ(r.source_points_used, options.max_source_points);
  // The residual RMS is the source noise, plus the target's averaged over
  // the 20 points of each plane; 20,000 samples scatter by 0.5 %.
  const double expected_rms_m =
      std::hypot(kSourceNoiseM, kTargetNoiseM / std::sqrt(20.0));
  constexpr double kRmsTolerance = 0.03;
  EXPECT_NEAR(r.rms_m, expected_rms_m, kRmsTolerance * expected_rms_m);
  EXPECT_GT(r.inlier_share, 0.97);
  ASSERT_EQ(r.stages.size(), options.max_correspondence_distances_m.size());
  EXPECT_TRUE(r.stages.back().converged);
}

TEST(RegistrationTest, GatesOutClutterAndPartialOverlap) {
  Scene s;
  // 25 % of the source is clutter 0.5-1 m in front of the walls, and only
  // half of the floor of the target exists (x < 2).
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.5, 1.0);
  const size_t clutter = s.source.size() / 3;
  for (size_t k = 0; k < clutter; ++k) {
    s.source.push_back(
        Inverse(s.target_from_source) *
        Eigen::Vector3d(u(rng) + 0.5, u(rng) + 0.5, u(rng) + 1.0));
  }
  std::vector<Eigen::Vector3d> half;
  for (const auto& p : s.target)
    if (p.z() > 0.01 || p.x() < 2.0) half.push_back(p);
  RegistrationTarget target(half);
  IcpOptions options;
  const IcpSummary r =
      RegisterPointToPlane(s.source, &target, s.initial, options);
  ASSERT_EQ(r.status, IcpStatus::kConverged) << r.message;
  EXPECT_LT(RotationErrorDeg(r.target_from_source, s.target_from_source),
            kRotationToleranceDeg);
  EXPECT_LT(TranslationErrorM(r.target_from_source, s.target_from_source),
            kTranslationToleranceM);
  EXPECT_LT(r.inlier_share, 0.85);  // the clutter and the missing floor

  // Trimmed: keeping 80 % of the gated correspondences still converges.
  options.trim_fraction = 0.8;
  const IcpSummary t =
      RegisterPointToPlane(s.source, &target, s.initial, options);
  ASSERT_EQ(t.status, IcpStatus::kConverged) << t.message;
  EXPECT_LT(TranslationErrorM(t.target_from_source, s.target_from_source),
            kTranslationToleranceM);
}

TEST(RegistrationTest, ReportsDegenerateTooFewAndNotConverged) {
  const Scene s;
  // One plane: two translations and a rotation are unobserved.
  const std::vector<Patch> floor = {RoomCorner()[0]};
  RegistrationTarget plane(SamplePatches(floor, 20000, 0.001, 3));
  const IcpSummary d = RegisterPointToPlane(
      SamplePatches(floor, 5000, 0.003, 4), &plane, Rigid3d(), IcpOptions());
  EXPECT_EQ(d.status, IcpStatus::kDegenerate);
  EXPECT_THAT(d.message, HasSubstr("constrain"));
  EXPECT_FALSE(d.usable());

  RegistrationTarget target(s.target);
  const Rigid3d far = Rigid3d::FromAngleAxis(Eigen::Vector3d::Zero(),
                                             Eigen::Vector3d(0, 0, 5.0)) *
                      s.initial;
  const IcpSummary f =
      RegisterPointToPlane(s.source, &target, far, IcpOptions());
  EXPECT_EQ(f.status, IcpStatus::kTooFewCorrespondences);
  EXPECT_THAT(f.message, HasSubstr("correspondences within 0.2 m"));

  // Step thresholds of 0 cannot be met: every stage runs its 2 steps.
  IcpOptions capped;
  capped.max_iterations_per_stage = 2;
  capped.min_rotation_step_rad = 0;
  capped.min_translation_step_m = 0;
  const IcpSummary c =
      RegisterPointToPlane(s.source, &target, s.initial, capped);
  EXPECT_EQ(c.status, IcpStatus::kNotConverged);
  EXPECT_EQ(c.iterations, 8);
  EXPECT_THAT(c.message, HasSubstr("last stage"));

  const IcpSummary e =
      RegisterPointToPlane({}, &target, s.initial, IcpOptions());
  EXPECT_EQ(e.status, IcpStatus::kTooFewCorrespondences);
}

TEST(RegistrationTest, SameResultOnAnyThreadCount) {
  const Scene s;
  IcpOptions options;
  options.max_source_points = 8000;
  options.num_threads = 1;
  RegistrationTarget t1(s.target);
  const IcpSummary one =
      RegisterPointToPlane(s.source, &t1, s.initial, options);
  options.num_threads = 3;
  RegistrationTarget t3(s.target);
  const IcpSummary three =
      RegisterPointToPlane(s.source, &t3, s.initial, options);
  EXPECT_EQ(one.target_from_source.ToParams(),
            three.target_from_source.ToParams());
  EXPECT_EQ(one.iterations, three.iterations);
  options.seed = 2;
  const IcpSummary other =
      RegisterPointToPlane(s.source, &t3, s.initial, options);
  EXPECT_NE(one.target_from_source.ToParams(),
            other.target_from_source.ToParams());
}

TEST(VoxelDownsampleTest, OneCentroidPerVoxel) {
  const std::vector<Eigen::Vector3d> pts = {
      {0.001, 0.002, 0.003},
      {0.009, 0.008, 0.007},  // voxel (0, 0, 0)
      {-0.001, 0.0, 0.0},     // voxel (-1, 0, 0)
      {0.015, 0.0, 0.0},
      {0.019, 0.0, 0.0}};  // voxel (1, 0, 0)
  const std::vector<Eigen::Vector3d> v = VoxelDownsample(pts, 0.01);
  ASSERT_EQ(v.size(), 3u);
  EXPECT_LT((v[0] - Eigen::Vector3d(-0.001, 0, 0)).norm(), 1e-15);
  EXPECT_LT((v[1] - Eigen::Vector3d(0.005, 0.005, 0.005)).norm(), 1e-15);
  EXPECT_LT((v[2] - Eigen::Vector3d(0.017, 0, 0)).norm(), 1e-15);
  EXPECT_TRUE(VoxelDownsample({}, 0.01).empty());
}

TEST(RegistrationTest, OptionsCheckNamesTheField) {
  std::string why;
  EXPECT_TRUE(IcpOptions().Check(&why)) << why;
  IcpOptions o;
  o.max_correspondence_distances_m = {0.1, -1};
  EXPECT_FALSE(o.Check(&why));
  EXPECT_THAT(why, HasSubstr("max_correspondence_distances_m[1]"));
  o = IcpOptions();
  o.trim_fraction = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_THAT(why, HasSubstr("trim_fraction"));
  o = IcpOptions();
  o.min_correspondences = 2;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_THAT(why, HasSubstr("min_correspondences"));
}

}  // namespace
}  // namespace mmcal
