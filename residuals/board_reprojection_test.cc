#include "residuals/board_reprojection.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
#include <gtest/gtest.h>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"

namespace mmcal {
namespace {

using Model = BrownConradyModel;

constexpr double kValueTolerancePx = 1e-10;
constexpr double kGradientRelativePrecision = 1e-8;
const double kFlatBoard[2] = {0.0, 0.0};
const Eigen::Vector2d kWarpBasis(0.75, 0.36);  // xr = 0.5, yr = 0.8

// No distortion and an identity pose: the corner (0.1, -0.05, 0) of a board
// 2 m in front projects to u = 500*0.1/2 + 320 = 345, v = 400*(-0.05)/2 + 240
// = 230. `make` builds the cost function from (observed, corner, basis).
template <typename MakeCost>
void ExpectHandComputedValue(const MakeCost& make) {
  const double intrinsics[9] = {500, 400, 320, 240, 0, 0, 0, 0, 0};
  const double cam_from_board[7] = {0, 0, 0, 1, 0, 0, 2.0};
  std::unique_ptr<ceres::CostFunction> cost(make(
      Eigen::Vector2d(344, 231), Eigen::Vector3d(0.1, -0.05, 0), kWarpBasis));
  const double* params[3] = {intrinsics, cam_from_board, kFlatBoard};
  double residuals[2];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 1.0, kValueTolerancePx);   // 345 - 344
  EXPECT_NEAR(residuals[1], -1.0, kValueTolerancePx);  // 230 - 231
}

TEST(BoardReprojectionError, HandComputedValue) {
  ExpectHandComputedValue(&BoardReprojectionError<Model>::Create);
}

// The same corner on a warped board: w = (0.2, 0.25) m with the basis
// (0.75, 0.36) moves it 0.2 * 0.75 + 0.25 * 0.36 = 0.24 m along board z,
// to depth 2.24 m: u = 500 * 0.1 / 2.24 + 320 = 342.3214..., v = 400 *
// (-0.05) / 2.24 + 240 = 231.0714...
TEST(BoardReprojectionError, WarpedBoardHandComputedValue) {
  const double intrinsics[9] = {500, 400, 320, 240, 0, 0, 0, 0, 0};
  const double cam_from_board[7] = {0, 0, 0, 1, 0, 0, 2.0};
  const double warp[2] = {0.2, 0.25};
  std::unique_ptr<ceres::CostFunction> cost(
      BoardReprojectionError<Model>::Create(Eigen::Vector2d(344, 231),
                                            Eigen::Vector3d(0.1, -0.05, 0),
                                            kWarpBasis));
  const double* params[3] = {intrinsics, cam_from_board, warp};
  double residuals[2];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 500 * 0.1 / 2.24 + 320 - 344, kValueTolerancePx);
  EXPECT_NEAR(residuals[1], 400 * -0.05 / 2.24 + 240 - 231, kValueTolerancePx);
}

// Second camera 0.12 m to the right (second_from_first translation -0.12 in
// x), board 2 m ahead: corner (0.1, -0.05) is at x = -0.02 in the second
// camera, u = 500*(-0.02)/2 + 320 = 315.
TEST(ChainedBoardReprojectionError, HandComputedValue) {
  const double intrinsics[9] = {500, 400, 320, 240, 0, 0, 0, 0, 0};
  const double second_from_first[7] = {0, 0, 0, 1, -0.12, 0, 0};
  const double first_from_board[7] = {0, 0, 0, 1, 0, 0, 2.0};
  std::unique_ptr<ceres::CostFunction> cost(
      ChainedBoardReprojectionError<Model>::Create(
          Eigen::Vector2d(315, 230), Eigen::Vector3d(0.1, -0.05, 0),
          kWarpBasis));
  const double* params[4] = {intrinsics, second_from_first, first_from_board,
                             kFlatBoard};
  double residuals[2];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 0.0, kValueTolerancePx);
  EXPECT_NEAR(residuals[1], 0.0, kValueTolerancePx);
}

TEST(BoardReprojectionError, BehindTheCameraFailsTheEvaluation) {
  const double intrinsics[9] = {500, 400, 320, 240, 0, 0, 0, 0, 0};
  const double cam_from_board[7] = {0, 0, 0, 1, 0, 0, -2.0};
  std::unique_ptr<ceres::CostFunction> cost(
      BoardReprojectionError<Model>::Create(
          Eigen::Vector2d(0, 0), Eigen::Vector3d(0, 0, 0), kWarpBasis));
  const double* params[3] = {intrinsics, cam_from_board, kFlatBoard};
  double residuals[2];
  EXPECT_FALSE(cost->Evaluate(params, residuals, nullptr));
}

// The manifolds of a board residual's parameter blocks: the intrinsics, a
// pose (quaternion and translation) and the warp.
struct BoardManifolds {
  ceres::EuclideanManifold<9> intrinsics;
  ceres::ProductManifold<ceres::EigenQuaternionManifold,
                         ceres::EuclideanManifold<3>>
      pose;
  ceres::EuclideanManifold<2> warp;
};

// Jacobians against numeric differences, with a strongly distorted lens:
// the single camera's on the pose manifolds, the chained one's on the
// manifolds or (on_manifolds false) in the ambient coordinates. `make`
// builds the cost function from (observed, corner, basis).
template <typename MakeCost>
void ExpectGradientCheck(const MakeCost& make) {
  const double intrinsics[9] = {755.7, 749.4,  671.3,   279.4, -0.25,
                                0.05,  0.0008, -0.0011, 0.01};
  const Rigid3d cam_from_board = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.2, -0.3, 0.1), Eigen::Vector3d(-0.2, 0.1, 1.5));
  const auto pose = cam_from_board.ToParams();
  std::unique_ptr<ceres::CostFunction> cost(make(
      Eigen::Vector2d(600, 300), Eigen::Vector3d(0.3, 0.2, 0), kWarpBasis));
  const BoardManifolds m;
  const std::vector<const ceres::Manifold*> manifolds = {&m.intrinsics, &m.pose,
                                                         &m.warp};
  const double warp[2] = {0.002, -0.001};
  ceres::GradientChecker checker(cost.get(), &manifolds,
                                 ceres::NumericDiffOptions());
  ceres::GradientChecker::ProbeResults results;
  const double* params[3] = {intrinsics, pose.data(), warp};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

template <typename MakeCost>
void ExpectChainedGradientCheck(const MakeCost& make, bool on_manifolds) {
  const double intrinsics[9] = {737.1, 738.2,  640.0,   360.0, -0.25,
                                0.05,  0.0008, -0.0011, 0.0};
  const auto second_from_first =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.0079, 0.0276, -0.0196),
                             Eigen::Vector3d(-0.12, -0.0003, -0.0008))
          .ToParams();
  const auto first_from_board =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(-0.4, 0.2, 0.05),
                             Eigen::Vector3d(0.1, -0.1, 2.0))
          .ToParams();
  std::unique_ptr<ceres::CostFunction> cost(make(
      Eigen::Vector2d(500, 400), Eigen::Vector3d(0.1, 0.4, 0), kWarpBasis));
  const BoardManifolds m;
  const std::vector<const ceres::Manifold*> manifolds = {&m.intrinsics, &m.pose,
                                                         &m.pose, &m.warp};
  const double warp[2] = {-0.003, 0.0015};
  ceres::GradientChecker checker(cost.get(),
                                 on_manifolds ? &manifolds : nullptr,
                                 ceres::NumericDiffOptions());
  ceres::GradientChecker::ProbeResults results;
  const double* params[4] = {intrinsics, second_from_first.data(),
                             first_from_board.data(), warp};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

TEST(BoardReprojectionError, GradientCheck) {
  ExpectGradientCheck(&BoardReprojectionError<Model>::Create);
}

TEST(ChainedBoardReprojectionError, GradientCheck) {
  ExpectChainedGradientCheck(&ChainedBoardReprojectionError<Model>::Create,
                             false);
}

// ------------------------------------------------ analytic Jacobians
//
// BoardReprojectionAnalytic and ChainedBoardReprojectionAnalytic against
// ceres::AutoDiffCostFunction of the functors (their Create) on random
// realistic cameras, poses, warps and corners. Agreement is to
// kAnalyticTolerance relative to the scale of each compared block: the
// largest magnitude among the autodiff block's entries, floored at 1 (pixels
// for residuals; pixels per unit of the parameter for Jacobians), i.e.
// |analytic - autodiff| <= 1e-9 * max(1, max |autodiff block|). The two
// differ only by rounding: on these cases they agree to 1e-12 (the
// residuals by up to ~1e-13 px, since a Jet divides by multiplying with the
// reciprocal), so 1e-9 leaves a wide margin while any wrong term fails.

constexpr double kAnalyticTolerance = 1e-9;
constexpr int kCasesPerSeed = 200;
const std::array<unsigned, 5> kSeeds = {1u, 17u, 4242u, 20240611u, 987654321u};

struct RandomCase {
  std::array<double, 9> intrinsics{};
  std::array<double, 7> second_from_first{};
  std::array<double, 7> cam_from_board{};  // first_from_board when chained
  std::array<double, 2> warp{};
  Eigen::Vector3d corner_in_board;
  Eigen::Vector2d warp_basis;
  Eigen::Vector2d observed_px;
};

double Uniform(std::mt19937* rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(*rng);
}

// A pose block [qx qy qz qw tx ty tz] rotating by up to max_angle_rad about a
// random axis, its quaternion scaled by quaternion_norm (1: unit).
std::array<double, 7> RandomPose(std::mt19937* rng, double max_angle_rad,
                                 const Eigen::Vector3d& t_lo,
                                 const Eigen::Vector3d& t_hi,
                                 double quaternion_norm) {
  const Eigen::Vector3d axis =
      Eigen::Vector3d(Uniform(rng, -1, 1), Uniform(rng, -1, 1),
                      Uniform(rng, -1, 1))
          .normalized();
  const Eigen::Quaterniond q(
      Eigen::AngleAxisd(Uniform(rng, -max_angle_rad, max_angle_rad), axis));
  std::array<double, 7> pose;
  for (int i = 0; i < 3; ++i) {
    pose[i] = quaternion_norm * q.vec()(i);
    pose[4 + i] = Uniform(rng, t_lo(i), t_hi(i));
  }
  pose[3] = quaternion_norm * q.w();
  return pose;
}

// A Brown-Conrady lens of a 1280 x 720-ish camera, barrel or pincushion, with
// tangential terms.
std::array<double, 9> RandomIntrinsics(std::mt19937* rng) {
  return {Uniform(rng, 500, 1500),   Uniform(rng, 500, 1500),
          Uniform(rng, 560, 720),    Uniform(rng, 300, 420),
          Uniform(rng, -0.4, 0.2),   Uniform(rng, -0.1, 0.15),
          Uniform(rng, -2e-3, 2e-3), Uniform(rng, -2e-3, 2e-3),
          Uniform(rng, -0.05, 0.05)};
}

// A corner 0.7 to 4 m in front of the (second, when chained) camera, within
// 45 degrees of its axis. quaternion_norm scales both pose quaternions.
RandomCase MakeRandomCase(std::mt19937* rng, bool chained,
                          double quaternion_norm) {
  for (;;) {
    RandomCase c;
    c.intrinsics = RandomIntrinsics(rng);
    c.second_from_first = RandomPose(
        rng, 0.05, Eigen::Vector3d(-0.14, -0.01, -0.01),
        Eigen::Vector3d(-0.10, 0.01, 0.01), chained ? quaternion_norm : 1.0);
    c.cam_from_board =
        RandomPose(rng, 0.7, Eigen::Vector3d(-0.4, -0.3, 0.8),
                   Eigen::Vector3d(0.4, 0.3, 3.5), quaternion_norm);
    c.warp = {Uniform(rng, -0.01, 0.01), Uniform(rng, -0.01, 0.01)};
    c.corner_in_board =
        Eigen::Vector3d(Uniform(rng, -0.3, 0.3), Uniform(rng, -0.25, 0.25), 0);
    c.warp_basis = Eigen::Vector2d(Uniform(rng, 0, 1), Uniform(rng, 0, 1));
    double corner[3];
    WarpedBoardCorner(c.corner_in_board, c.warp_basis, c.warp.data(), corner);
    double in_first[3];
    double in_cam[3];
    TransformPoint(c.cam_from_board.data(), corner, in_first);
    if (chained) {
      TransformPoint(c.second_from_first.data(), in_first, in_cam);
    } else {
      std::copy(in_first, in_first + 3, in_cam);
    }
    const double lateral = std::hypot(in_cam[0], in_cam[1]);
    if (in_cam[2] < 0.7 || in_cam[2] > 4.0 || lateral > in_cam[2]) continue;
    double uv[2] = {0.0, 0.0};
    if (!Model::Project(c.intrinsics.data(), in_cam, uv)) continue;
    c.observed_px = Eigen::Vector2d(uv[0] + Uniform(rng, -2, 2),
                                    uv[1] + Uniform(rng, -2, 2));
    return c;
  }
}

std::vector<const double*> Parameters(const RandomCase& c, bool chained) {
  if (chained) {
    return {c.intrinsics.data(), c.second_from_first.data(),
            c.cam_from_board.data(), c.warp.data()};
  }
  return {c.intrinsics.data(), c.cam_from_board.data(), c.warp.data()};
}

std::unique_ptr<ceres::CostFunction> Analytic(const RandomCase& c,
                                              bool chained) {
  if (chained) {
    return std::make_unique<ChainedBoardReprojectionAnalytic>(
        c.observed_px, c.corner_in_board, c.warp_basis);
  }
  return std::make_unique<BoardReprojectionAnalytic>(
      c.observed_px, c.corner_in_board, c.warp_basis);
}

std::unique_ptr<ceres::CostFunction> AutoDiff(const RandomCase& c,
                                              bool chained) {
  if (chained) {
    return std::unique_ptr<ceres::CostFunction>(
        ChainedBoardReprojectionError<Model>::Create(
            c.observed_px, c.corner_in_board, c.warp_basis));
  }
  return std::unique_ptr<ceres::CostFunction>(
      BoardReprojectionError<Model>::Create(c.observed_px, c.corner_in_board,
                                            c.warp_basis));
}

// A cost function's residuals and every Jacobian block (row-major).
struct Evaluation {
  bool ok = false;
  std::array<double, 2> residuals{};
  std::vector<std::vector<double>> jacobians;
};

// Evaluates with the Jacobian blocks whose bit is set in block_mask (all by
// default; none and jacobians == nullptr when with_jacobians is false).
Evaluation Evaluate(const ceres::CostFunction& cost,
                    const std::vector<const double*>& params,
                    bool with_jacobians = true, unsigned block_mask = ~0u) {
  Evaluation e;
  const std::vector<int32_t>& sizes = cost.parameter_block_sizes();
  std::vector<double*> jacobians(sizes.size(), nullptr);
  e.jacobians.resize(sizes.size());
  for (size_t b = 0; b < sizes.size(); ++b) {
    if ((block_mask >> b) & 1u) {
      e.jacobians[b].assign(2 * sizes[b], 0.0);
      jacobians[b] = e.jacobians[b].data();
    }
  }
  e.ok = cost.Evaluate(params.data(), e.residuals.data(),
                       with_jacobians ? jacobians.data() : nullptr);
  return e;
}

// |a - b| <= kAnalyticTolerance * max(1, max |b|), entry by entry.
void ExpectBlockNear(const std::vector<double>& analytic,
                     const std::vector<double>& autodiff,
                     const std::string& what) {
  ASSERT_EQ(analytic.size(), autodiff.size()) << what;
  double scale = 1.0;
  for (double v : autodiff) scale = std::max(scale, std::abs(v));
  for (size_t i = 0; i < analytic.size(); ++i) {
    EXPECT_NEAR(analytic[i], autodiff[i], kAnalyticTolerance * scale)
        << what << " entry " << i << " (row " << i / (analytic.size() / 2)
        << ", column " << i % (analytic.size() / 2) << "), scale " << scale;
  }
}

void ExpectAgreesWithAutoDiff(bool chained, double quaternion_norm) {
  for (unsigned seed : kSeeds) {
    std::mt19937 rng(seed);
    for (int k = 0; k < kCasesPerSeed; ++k) {
      const RandomCase c = MakeRandomCase(&rng, chained, quaternion_norm);
      const std::vector<const double*> params = Parameters(c, chained);
      const Evaluation analytic = Evaluate(*Analytic(c, chained), params);
      const Evaluation autodiff = Evaluate(*AutoDiff(c, chained), params);
      const std::string where =
          "seed " + std::to_string(seed) + " case " + std::to_string(k);
      ASSERT_TRUE(autodiff.ok) << where;
      ASSERT_TRUE(analytic.ok) << where;
      ExpectBlockNear({analytic.residuals.begin(), analytic.residuals.end()},
                      {autodiff.residuals.begin(), autodiff.residuals.end()},
                      where + " residuals");
      for (size_t b = 0; b < params.size(); ++b) {
        ExpectBlockNear(analytic.jacobians[b], autodiff.jacobians[b],
                        where + " Jacobian block " + std::to_string(b));
      }
      if (::testing::Test::HasFailure()) return;  // one case's report
    }
  }
}

TEST(BoardReprojectionAnalytic, MatchesAutoDiffOnRandomCases) {
  ExpectAgreesWithAutoDiff(/*chained=*/false, /*quaternion_norm=*/1.0);
}

TEST(ChainedBoardReprojectionAnalytic, MatchesAutoDiffOnRandomCases) {
  ExpectAgreesWithAutoDiff(/*chained=*/true, /*quaternion_norm=*/1.0);
}

// Off the unit sphere (Eigen's Quaternion * vector is then not a rotation):
// both differentiate the same expression, so they still agree.
TEST(BoardReprojectionAnalytic, MatchesAutoDiffForNonUnitQuaternions) {
  for (double norm : {0.8, 1.1, 1.25}) {
    SCOPED_TRACE("quaternion norm " + std::to_string(norm));
    ExpectAgreesWithAutoDiff(/*chained=*/false, norm);
  }
}

TEST(ChainedBoardReprojectionAnalytic, MatchesAutoDiffForNonUnitQuaternions) {
  for (double norm : {0.8, 1.1, 1.25}) {
    SCOPED_TRACE("quaternion norm " + std::to_string(norm));
    ExpectAgreesWithAutoDiff(/*chained=*/true, norm);
  }
}

// Every subset of Jacobian blocks requested (null entries are blocks held
// constant) and jacobians == nullptr: the same residuals and, for each
// requested block, the same Jacobian as with all blocks requested.
void ExpectNullJacobiansRespected(bool chained) {
  std::mt19937 rng(kSeeds[0]);
  for (int k = 0; k < 10; ++k) {
    const RandomCase c = MakeRandomCase(&rng, chained, 1.0);
    const std::vector<const double*> params = Parameters(c, chained);
    const std::unique_ptr<ceres::CostFunction> cost = Analytic(c, chained);
    const Evaluation all = Evaluate(*cost, params);
    ASSERT_TRUE(all.ok);
    const Evaluation none = Evaluate(*cost, params, /*with_jacobians=*/false);
    ASSERT_TRUE(none.ok);
    EXPECT_EQ(none.residuals, all.residuals);
    const unsigned num_masks = 1u << params.size();
    for (unsigned mask = 0; mask < num_masks; ++mask) {
      const Evaluation some = Evaluate(*cost, params, true, mask);
      ASSERT_TRUE(some.ok) << "mask " << mask;
      EXPECT_EQ(some.residuals, all.residuals) << "mask " << mask;
      for (size_t b = 0; b < params.size(); ++b) {
        if ((mask >> b) & 1u) {
          EXPECT_EQ(some.jacobians[b], all.jacobians[b])
              << "mask " << mask << " block " << b;
        }
      }
    }
  }
}

TEST(BoardReprojectionAnalytic, NullJacobianBlocksAreSkipped) {
  ExpectNullJacobiansRespected(/*chained=*/false);
}

TEST(ChainedBoardReprojectionAnalytic, NullJacobianBlocksAreSkipped) {
  ExpectNullJacobiansRespected(/*chained=*/true);
}

// A corner behind the camera (z = -2 m) and one on its plane (z = 0) fail
// the evaluation, with and without Jacobians, as the functors do.
TEST(BoardReprojectionAnalytic, AtOrBehindTheCameraFailsTheEvaluation) {
  const double intrinsics[9] = {500, 400, 320, 240, -0.2, 0.05, 0, 0, 0};
  for (double z_m : {-2.0, 0.0}) {
    const std::array<double, 7> cam_from_board = {0, 0, 0, 1, 0.1, 0, z_m};
    const BoardReprojectionAnalytic cost(Eigen::Vector2d(0, 0),
                                         Eigen::Vector3d(0, 0, 0), kWarpBasis);
    const std::vector<const double*> params = {
        intrinsics, cam_from_board.data(), kFlatBoard};
    EXPECT_FALSE(Evaluate(cost, params, /*with_jacobians=*/false).ok) << z_m;
    EXPECT_FALSE(Evaluate(cost, params).ok) << z_m;
    std::unique_ptr<ceres::CostFunction> autodiff(
        BoardReprojectionError<Model>::Create(
            Eigen::Vector2d(0, 0), Eigen::Vector3d(0, 0, 0), kWarpBasis));
    EXPECT_FALSE(Evaluate(*autodiff, params).ok) << z_m;
  }
}

// In front of the first camera but behind the second: the chain fails.
TEST(ChainedBoardReprojectionAnalytic, AtOrBehindTheCameraFailsTheEvaluation) {
  const double intrinsics[9] = {500, 400, 320, 240, -0.2, 0.05, 0, 0, 0};
  const std::array<double, 7> first_from_board = {0, 0, 0, 1, 0, 0, 2.0};
  for (double tz_m : {-3.0, -2.0}) {
    const std::array<double, 7> second_from_first = {0,     0, 0,   1,
                                                     -0.12, 0, tz_m};
    const ChainedBoardReprojectionAnalytic cost(
        Eigen::Vector2d(0, 0), Eigen::Vector3d(0, 0, 0), kWarpBasis);
    const std::vector<const double*> params = {
        intrinsics, second_from_first.data(), first_from_board.data(),
        kFlatBoard};
    EXPECT_FALSE(Evaluate(cost, params, /*with_jacobians=*/false).ok) << tz_m;
    EXPECT_FALSE(Evaluate(cost, params).ok) << tz_m;
  }
}

// The hand-computed value and the gradient checks of the functors' tests.
ceres::CostFunction* MakeAnalytic(const Eigen::Vector2d& observed_px,
                                  const Eigen::Vector3d& corner_in_board,
                                  const Eigen::Vector2d& warp_basis) {
  return new BoardReprojectionAnalytic(observed_px, corner_in_board,
                                       warp_basis);
}

ceres::CostFunction* MakeChainedAnalytic(const Eigen::Vector2d& observed_px,
                                         const Eigen::Vector3d& corner_in_board,
                                         const Eigen::Vector2d& warp_basis) {
  return new ChainedBoardReprojectionAnalytic(observed_px, corner_in_board,
                                              warp_basis);
}

TEST(BoardReprojectionAnalytic, HandComputedValue) {
  ExpectHandComputedValue(&MakeAnalytic);
}

// On the pose manifolds (what the solver sees).
TEST(BoardReprojectionAnalytic, GradientCheck) {
  ExpectGradientCheck(&MakeAnalytic);
}

TEST(ChainedBoardReprojectionAnalytic, GradientCheck) {
  ExpectChainedGradientCheck(&MakeChainedAnalytic, true);
}

}  // namespace
}  // namespace mmcal
