#include "residuals/board_reprojection.h"

#include <memory>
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
// = 230.
TEST(BoardReprojectionError, HandComputedValue) {
  const double intrinsics[9] = {500, 400, 320, 240, 0, 0, 0, 0, 0};
  const double cam_from_board[7] = {0, 0, 0, 1, 0, 0, 2.0};
  std::unique_ptr<ceres::CostFunction> cost(
      BoardReprojectionError<Model>::Create(Eigen::Vector2d(344, 231),
                                            Eigen::Vector3d(0.1, -0.05, 0),
                                            kWarpBasis));
  const double* params[3] = {intrinsics, cam_from_board, kFlatBoard};
  double residuals[2];
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], 1.0, kValueTolerancePx);   // 345 - 344
  EXPECT_NEAR(residuals[1], -1.0, kValueTolerancePx);  // 230 - 231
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

// Jacobians of the autodiff functors against numeric differences, with the
// pose blocks on their manifold and a strongly distorted lens.
TEST(BoardReprojectionError, GradientCheck) {
  const double intrinsics[9] = {755.7, 749.4,  671.3,   279.4, -0.25,
                                0.05,  0.0008, -0.0011, 0.01};
  const Rigid3d cam_from_board = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.2, -0.3, 0.1), Eigen::Vector3d(-0.2, 0.1, 1.5));
  const auto pose = cam_from_board.ToParams();
  std::unique_ptr<ceres::CostFunction> cost(
      BoardReprojectionError<Model>::Create(
          Eigen::Vector2d(600, 300), Eigen::Vector3d(0.3, 0.2, 0), kWarpBasis));
  ceres::EuclideanManifold<9> intrinsics_manifold;
  ceres::ProductManifold<ceres::EigenQuaternionManifold,
                         ceres::EuclideanManifold<3>>
      pose_manifold;
  ceres::EuclideanManifold<2> warp_manifold;
  const std::vector<const ceres::Manifold*> manifolds = {
      &intrinsics_manifold, &pose_manifold, &warp_manifold};
  const double warp[2] = {0.002, -0.001};
  ceres::NumericDiffOptions numeric_options;
  ceres::GradientChecker checker(cost.get(), &manifolds, numeric_options);
  ceres::GradientChecker::ProbeResults results;
  const double* params[3] = {intrinsics, pose.data(), warp};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

TEST(ChainedBoardReprojectionError, GradientCheck) {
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
  std::unique_ptr<ceres::CostFunction> cost(
      ChainedBoardReprojectionError<Model>::Create(
          Eigen::Vector2d(500, 400), Eigen::Vector3d(0.1, 0.4, 0), kWarpBasis));
  const double warp[2] = {-0.003, 0.0015};
  ceres::GradientChecker checker(
      cost.get(),
      static_cast<const std::vector<const ceres::Manifold*>*>(nullptr),
      ceres::NumericDiffOptions());
  ceres::GradientChecker::ProbeResults results;
  const double* params[4] = {intrinsics, second_from_first.data(),
                             first_from_board.data(), warp};
  EXPECT_TRUE(checker.Probe(params, kGradientRelativePrecision, &results))
      << results.error_log;
}

}  // namespace
}  // namespace mmcal
