// End-to-end stereo calibration on synthetic board observations: the
// paper's rig as truth (datasets/synthetic_boards.h), recovered within the
// tolerances of docs/stereo-calibration.md, with and without gross
// outliers; and
// the honesty of the reported covariance (mean NEES over seeded draws).
#include "solvers/stereo_calibration.h"

#include <cmath>
#include <random>
#include <set>
#include <string>
#include <tuple>

#include <gtest/gtest.h>

#include "calib/camera/camera_io.h"
#include "calib/camera/target.h"
#include "calib/core/chi_square.h"
#include "datasets/synthetic_boards.h"

namespace mmcal {
namespace {

constexpr double kFocalTolerancePx = 0.5;
constexpr double kPrincipalPointTolerancePx = 1.0;
constexpr double kBaselineToleranceM = 0.2e-3;
// The stereo rotation is the hardest tolerance (0.02 deg): with 25 views at
// 0.3 px the reported (and, by the NEES test, honest) RMS of the rotation
// error is 0.015-0.023 deg for boards of 88-280 corners, whatever the tilts
// and distances, so those boards meet 0.02 deg only at about one sigma. The
// accuracy tests therefore use a dense board (DenseBoard below, 551 corners),
// which brings the RMS to 0.009 deg; they assert both the 0.02 deg tolerance
// and the error inside the 99.73 % ellipsoid of the reported covariance.
constexpr double kRotationToleranceDeg = 0.02;
constexpr double kRotationChi2_3dof_9973 = 14.16;
constexpr double kMinOutlierRecall = 0.95;
constexpr double kDeg = M_PI / 180.0;

// 15 x 11 inner corners, 45 mm squares: a 0.63 m x 0.45 m chessboard (an A1
// print). With 25 views its focal lengths come out with sigma ~0.19 px, so
// the 0.5 px tolerance is 2.6 sigma; the 8 x 11 board of 60 mm squares gives
// 0.30 px and fails it for one seed in five.
std::vector<Eigen::Vector3d> Board() {
  return ChessboardCorners(11, 15, 0.045);
}

// 29 x 19 inner corners, 25 mm: a 0.70 m x 0.45 m board, too large to be
// seen whole at 0.5 m, so the near views are partial (at least 40 % of the
// corners in the left image), as an AprilGrid or ChArUco board allows.
std::vector<Eigen::Vector3d> DenseBoard() {
  return ChessboardCorners(19, 29, 0.025);
}
constexpr double kDenseBoardMinLeftVisible = 0.4;

void ExpectRigNear(const StereoRig& estimate, const CovarianceReport& cov,
                   const StereoRig& truth) {
  for (auto [est, tru, name] :
       {std::tuple{&estimate.left, &truth.left, "left"},
        std::tuple{&estimate.right, &truth.right, "right"}}) {
    EXPECT_NEAR(est->fx(), tru->fx(), kFocalTolerancePx) << name;
    EXPECT_NEAR(est->fy(), tru->fy(), kFocalTolerancePx) << name;
    EXPECT_NEAR(est->cx(), tru->cx(), kPrincipalPointTolerancePx) << name;
    EXPECT_NEAR(est->cy(), tru->cy(), kPrincipalPointTolerancePx) << name;
  }
  const double baseline_est =
      Inverse(estimate.right_from_left).translation.norm();
  const double baseline_true =
      Inverse(truth.right_from_left).translation.norm();
  EXPECT_NEAR(baseline_est, baseline_true, kBaselineToleranceM);
  const Eigen::Vector3d e_rot =
      LeftTangentError(estimate.right_from_left, truth.right_from_left)
          .head<3>();
  const int r0 = cov.IndexOf("right_from_left_rx");
  ASSERT_GE(r0, 0);
  const Eigen::Matrix3d s_rot = cov.covariance.block<3, 3>(r0, r0);
  EXPECT_LT(e_rot.dot(s_rot.ldlt().solve(e_rot)), kRotationChi2_3dof_9973);
  EXPECT_LT(e_rot.norm() / kDeg, kRotationToleranceDeg);
  std::printf(
      "stereo rotation error %.4f deg (reported RMS %.4f deg), baseline "
      "error %.4f mm; left/right errors fx %.3f/%.3f fy %.3f/%.3f cx %.3f/%.3f "
      "cy %.3f/%.3f px\n",
      e_rot.norm() / kDeg, std::sqrt(s_rot.trace()) / kDeg,
      1e3 * std::abs(Inverse(estimate.right_from_left).translation.norm() -
                     Inverse(truth.right_from_left).translation.norm()),
      estimate.left.fx() - truth.left.fx(),
      estimate.right.fx() - truth.right.fx(),
      estimate.left.fy() - truth.left.fy(),
      estimate.right.fy() - truth.right.fy(),
      estimate.left.cx() - truth.left.cx(),
      estimate.right.cx() - truth.right.cx(),
      estimate.left.cy() - truth.left.cy(),
      estimate.right.cy() - truth.right.cy());
}

SyntheticBoardData MakeData(uint64_t seed, double outlier_fraction,
                            bool dense = false) {
  SyntheticBoardOptions options;
  options.num_views = 25;
  options.min_distance_m = 0.5;
  options.max_distance_m = 2.5;
  options.corner_noise_px = 0.3;
  options.outlier_fraction = outlier_fraction;
  options.seed = seed;
  if (dense) options.min_left_visible = kDenseBoardMinLeftVisible;
  return MakeSyntheticBoardViews(PaperStereoRig(),
                                 dense ? DenseBoard() : Board(), options);
}

TEST(StereoCalibration, RecoversThePaperRigFromNoisyCorners) {
  const StereoRig truth = PaperStereoRig();
  const SyntheticBoardData data = MakeData(7, 0.0, /*dense=*/true);
  const StereoCalibrationResult result =
      CalibrateStereo(DenseBoard(), data.views, 1280, 720, 1280, 720, {}, {});
  ASSERT_TRUE(result.summary.usable) << result.summary.message;
  ExpectRigNear(result.rig, result.summary.covariance, truth);
  // With 0.3 px per coordinate, the per-coordinate RMS is about 0.3 px.
  EXPECT_NEAR(result.summary.rms_reproj_px_per_coordinate, 0.3, 0.02);
  EXPECT_NEAR(result.summary.rms_reproj_px_per_point,
              std::sqrt(2.0) * result.summary.rms_reproj_px_per_coordinate,
              1e-12);
  EXPECT_NEAR(std::sqrt(result.summary.variance_factor), 0.3, 0.02);
  EXPECT_TRUE(result.summary.covariance.ok)
      << result.summary.covariance.message;
}

TEST(StereoCalibration, RejectsGrossOutliersAndStillRecoversTheRig) {
  const StereoRig truth = PaperStereoRig();
  const SyntheticBoardData data = MakeData(11, 0.02, /*dense=*/true);
  ASSERT_GT(data.outliers.size(), 50u);
  const StereoCalibrationResult result =
      CalibrateStereo(DenseBoard(), data.views, 1280, 720, 1280, 720, {}, {});
  ASSERT_TRUE(result.summary.usable) << result.summary.message;
  ExpectRigNear(result.rig, result.summary.covariance, truth);
  std::set<std::tuple<int, bool, int>> planted, rejected;
  for (const auto& o : data.outliers)
    planted.insert({o.view, o.right, o.index});
  for (const auto& r : result.summary.rejected)
    rejected.insert({r.view, r.right, r.index});
  int caught = 0;
  for (const auto& p : planted) caught += rejected.count(p);
  const double recall = static_cast<double>(caught) / planted.size();
  EXPECT_GE(recall, kMinOutlierRecall);
  // And the rejection did not eat the inliers: at most 0.5 % of them.
  const int false_rejections = static_cast<int>(rejected.size()) - caught;
  const int total =
      result.summary.num_corners_used + result.summary.num_corners_rejected;
  EXPECT_LE(false_rejections, 0.005 * total);
  std::printf(
      "outliers planted %zu, rejected %d (recall %.4f), inliers rejected %d of "
      "%d\n",
      planted.size(), caught, recall, false_rejections, total);
  RecordProperty("outliers_planted", static_cast<int>(planted.size()));
  RecordProperty("outliers_caught", caught);
  RecordProperty("false_rejections", false_rejections);
}

// The board of Board() warped as a print on a board sags (mrcal's board
// deformation, calib/camera/target.h BoardWarpShape): w = (0.75, 0.75) mm,
// 1.5 mm at the centre.
constexpr double kWarpXM = 0.75e-3, kWarpYM = 0.75e-3;
std::vector<Eigen::Vector3d> WarpedBoard() {
  std::vector<Eigen::Vector3d> corners = Board();
  const BoardWarpShape shape(corners);
  for (Eigen::Vector3d& p : corners) {
    const Eigen::Vector2d b = shape.Basis(p.x(), p.y());
    p.z() = kWarpXM * b.x() + kWarpYM * b.y();
  }
  return corners;
}
// The warp's estimate within 3 of its sigmas (each component), and the
// focal lengths within kFocalTolerancePx of the truth, which the flat
// model misses by several px.
constexpr double kWarpSigmas = 3.0;
constexpr double kMinFlatModelFocalBiasPx = 2.0;

// Corners of a warped board, calibrated with the flat nominal board: with
// estimate_board_warp the warp is recovered and the intrinsics are
// unbiased; without it fx is off by px and the RMS grows.
// The print's scale share (docs/targets.md, "The print's scale"): with
// board_scale_sigma s the translation block of right_from_left's covariance
// grows by exactly s^2 t t^T and nothing else changes.
TEST(StereoCalibration, PrintScaleSigmaAddsItsShareToTheTranslation) {
  constexpr double kScaleSigma = 0.002;
  // Relative: the share against its prediction (1e-3: the translation's own
  // covariance is ~1e-9 m^2 beside a share of ~6e-8 m^2, and the two solves
  // differ in their last digits), the rest against the largest entry.
  constexpr double kShareTolerance = 1e-3;
  constexpr double kOtherTolerance = 1e-9;
  const SyntheticBoardData data = MakeData(5, 0.0);
  StereoCalibrationConfig exact, printed;
  printed.board_scale_sigma = kScaleSigma;
  const StereoCalibrationResult a =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, exact, {});
  const StereoCalibrationResult b =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, printed, {});
  ASSERT_TRUE(a.summary.usable && b.summary.usable);
  const int t0 = a.summary.covariance.IndexOf("right_from_left_tx");
  ASSERT_GE(t0, 0);
  // The two solves are the same up to the threads' summation order.
  const Eigen::MatrixXd& ca = a.summary.covariance.covariance;
  const Eigen::MatrixXd& cb = b.summary.covariance.covariance;
  const Eigen::Vector3d t = a.rig.right_from_left.translation;
  const Eigen::Matrix3d share = kScaleSigma * kScaleSigma * t * t.transpose();
  const Eigen::Matrix3d added = cb.block<3, 3>(t0, t0) - ca.block<3, 3>(t0, t0);
  EXPECT_LT((added - share).norm(), kShareTolerance * share.norm());
  Eigen::MatrixXd rest = cb - ca;
  rest.block<3, 3>(t0, t0).setZero();
  EXPECT_LT(rest.cwiseAbs().maxCoeff(),
            kOtherTolerance * ca.cwiseAbs().maxCoeff());
  StereoCalibrationConfig bad;
  bad.board_scale_sigma = -0.1;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("board_scale_sigma"), std::string::npos);
}

TEST(StereoCalibration, EstimatesTheBoardWarpAndRemovesItsBias) {
  const StereoRig truth = PaperStereoRig();
  SyntheticBoardOptions options;
  options.num_views = 25;
  options.min_distance_m = 0.5;
  options.max_distance_m = 2.5;
  options.corner_noise_px = 0.3;
  options.seed = 21;
  const SyntheticBoardData data =
      MakeSyntheticBoardViews(truth, WarpedBoard(), options);
  StereoCalibrationConfig flat, warped;
  flat.estimate_board_warp = false;
  warped.estimate_board_warp = true;
  const StereoCalibrationResult f =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, flat, {});
  const StereoCalibrationResult w =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, warped, {});
  ASSERT_TRUE(f.summary.usable) << f.summary.message;
  ASSERT_TRUE(w.summary.usable) << w.summary.message;
  const CovarianceReport& cov = w.summary.covariance;
  const int i0 = cov.IndexOf("board_warp_x");
  ASSERT_GE(i0, 0);
  EXPECT_EQ(cov.IndexOf("board_warp_y"), i0 + 1);
  const Eigen::Vector2d sigma(std::sqrt(cov.covariance(i0, i0)),
                              std::sqrt(cov.covariance(i0 + 1, i0 + 1)));
  EXPECT_NEAR(w.board_warp_m.x(), kWarpXM, kWarpSigmas * sigma.x());
  EXPECT_NEAR(w.board_warp_m.y(), kWarpYM, kWarpSigmas * sigma.y());
  EXPECT_EQ(f.board_warp_m, Eigen::Vector2d::Zero());
  EXPECT_LT(f.summary.covariance.IndexOf("board_warp_x"), 0);
  EXPECT_EQ(StereoParameterNames(warped).size(),
            StereoParameterNames(flat).size() + 2);
  for (auto [est, tru] : {std::pair{&w.rig.left, &truth.left},
                          std::pair{&w.rig.right, &truth.right}}) {
    EXPECT_NEAR(est->fx(), tru->fx(), kFocalTolerancePx);
    EXPECT_NEAR(est->fy(), tru->fy(), kFocalTolerancePx);
  }
  EXPECT_GT(std::abs(f.rig.left.fx() - truth.left.fx()),
            kMinFlatModelFocalBiasPx);
  std::printf(
      "warp estimate (%.4f, %.4f) mm (sigma %.4f, %.4f; truth %.2f, %.2f); "
      "left fx error flat %.3f px, warped %.3f px; RMS per point flat %.4f, "
      "warped %.4f px\n",
      1e3 * w.board_warp_m.x(), 1e3 * w.board_warp_m.y(), 1e3 * sigma.x(),
      1e3 * sigma.y(), 1e3 * kWarpXM, 1e3 * kWarpYM,
      f.rig.left.fx() - truth.left.fx(), w.rig.left.fx() - truth.left.fx(),
      f.summary.rms_reproj_px_per_point, w.summary.rms_reproj_px_per_point);
}

// The rejection's floor (outlier_floor_px, docs/stereo-calibration.md,
// "Rejection floor"). Clean corners: 0.005 px Gaussian noise per coordinate
// (sigma0 of the lab's clean renders is 0.0045 px, docs/targets.md), every
// kWideEvery-th observation 0.05 px instead (a corner with a small misfit,
// far inside any real capture's noise); gross outliers: kOutlierFraction
// of the corners moved by exactly 3 px. With the default floor (1 px) the
// rejection drops exactly the moved corners; with the floor at 0 (mrcal's
// plain k-sigma rule) its threshold follows sigma0 (about 0.011 px here, so
// 4 sigma0 = 0.045 px) and rejects most of the wider clean corners
// (exp(-0.045^2 / (2 0.05^2)) = 67 % of them in the first round alone).
constexpr double kCleanNoisePx = 0.005;
constexpr double kWideCleanNoisePx = 0.05;
constexpr int kWideEvery = 25;
constexpr double kOutlierFraction = 0.003;
constexpr double kGrossOutlierPx = 3.0;
constexpr double kMinWideRejectedWithoutFloor = 0.5;

TEST(StereoCalibration, RejectionFloorKeepsCleanCornersAndRejectsGrossOnes) {
  SyntheticBoardOptions options;
  options.num_views = 25;
  options.corner_noise_px = 0.0;
  options.outlier_fraction = kOutlierFraction;
  options.outlier_min_px = options.outlier_max_px = kGrossOutlierPx;
  options.seed = 17;
  SyntheticBoardData data =
      MakeSyntheticBoardViews(PaperStereoRig(), Board(), options);
  std::set<std::tuple<int, bool, int>> planted;
  for (const auto& o : data.outliers)
    planted.insert({o.view, o.right, o.index});
  ASSERT_GE(planted.size(), 10u);
  std::mt19937 rng(23);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::set<std::tuple<int, bool, int>> wide;
  int n = 0;
  for (size_t v = 0; v < data.views.size(); ++v) {
    for (const bool right : {false, true}) {
      CornerObservations& obs =
          right ? data.views[v].right : data.views[v].left;
      for (size_t k = 0; k < obs.size(); ++k) {
        const std::tuple<int, bool, int> key{int(v), right, int(k)};
        if (planted.count(key)) continue;
        const bool is_wide = ++n % kWideEvery == 0;
        if (is_wide) wide.insert(key);
        const double sigma = is_wide ? kWideCleanNoisePx : kCleanNoisePx;
        obs.pixels[k] += sigma * Eigen::Vector2d(normal(rng), normal(rng));
      }
    }
  }
  auto rejected_by = [&](double floor_px, int* caught, int* wide_rejected) {
    StereoCalibrationOptions solver;
    solver.outlier_floor_px = floor_px;
    solver.compute_covariance = false;
    const StereoCalibrationResult result =
        CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, {}, solver);
    EXPECT_TRUE(result.summary.usable) << result.summary.message;
    *caught = *wide_rejected = 0;
    for (const auto& r : result.summary.rejected) {
      *caught += planted.count({r.view, r.right, r.index});
      *wide_rejected += wide.count({r.view, r.right, r.index});
    }
    std::printf(
        "floor %.1f px: %d rejected of %d corners, %d of %zu planted %.0f px "
        "outliers, %d of %zu wider clean corners; RMS %.4f px per point\n",
        floor_px, result.summary.num_corners_rejected,
        result.summary.num_corners_used + result.summary.num_corners_rejected,
        *caught, planted.size(), kGrossOutlierPx, *wide_rejected, wide.size(),
        result.summary.rms_reproj_px_per_point);
    return result.summary.num_corners_rejected;
  };
  int caught = 0, wide_rejected = 0;
  const int rejected = rejected_by(StereoCalibrationOptions().outlier_floor_px,
                                   &caught, &wide_rejected);
  EXPECT_EQ(caught, static_cast<int>(planted.size()));
  EXPECT_EQ(rejected, caught);  // no clean corner rejected
  EXPECT_EQ(wide_rejected, 0);
  // The plain k-sigma rule on the same corners: it catches the outliers too
  // and rejects the wider clean corners with them.
  rejected_by(0.0, &caught, &wide_rejected);
  EXPECT_EQ(caught, static_cast<int>(planted.size()));
  EXPECT_GE(wide_rejected, kMinWideRejectedWithoutFloor * wide.size());
}

TEST(StereoCalibration, RejectionFloorIsChecked) {
  StereoCalibrationOptions options;
  std::string why;
  EXPECT_TRUE(options.Check(&why)) << why;
  options.outlier_floor_px = 0.0;  // the plain k-sigma rule
  EXPECT_TRUE(options.Check(&why)) << why;
  for (const double bad : {-0.5, std::nan(""), HUGE_VAL}) {
    options.outlier_floor_px = bad;
    EXPECT_FALSE(options.Check(&why)) << bad;
    EXPECT_NE(why.find("outlier_floor_px"), std::string::npos) << why;
  }
}

}  // namespace
}  // namespace mmcal

namespace mmcal {
namespace {

TEST(ChiSquare, QuantilesMatchTables) {
  // Tabulated chi2 quantiles: dof 300 -> 253.912 (2.5 %), 349.874 (97.5 %).
  EXPECT_NEAR(ChiSquareQuantile(300, 0.025), 253.912, 0.1);
  EXPECT_NEAR(ChiSquareQuantile(300, 0.975), 349.874, 0.1);
  EXPECT_NEAR(NormalQuantile(0.975), 1.959964, 1e-6);
}

// Over 50 seeded draws, the mean NEES of right_from_left (6 dof) and of each
// camera's (fx, fy, cx, cy) lies in the chi-square 95 % band for a mean of 50.
TEST(StereoCalibration, CovarianceIsHonestOverFiftyDraws) {
  constexpr int kDraws = 50;
  const StereoRig truth = PaperStereoRig();
  StereoCalibrationOptions options;
  double nees_rig = 0, nees_left = 0, nees_right = 0;
  for (int draw = 0; draw < kDraws; ++draw) {
    const SyntheticBoardData data = MakeData(1000 + draw, 0.0);
    const StereoCalibrationResult result =
        CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, {}, options);
    ASSERT_TRUE(result.summary.usable)
        << "draw " << draw << ": " << result.summary.message;
    const CovarianceReport& cov = result.summary.covariance;
    ASSERT_TRUE(cov.ok);
    const int rig0 = cov.IndexOf("right_from_left_rx");
    ASSERT_GE(rig0, 0);
    const Eigen::Matrix<double, 6, 1> e_rig =
        LeftTangentError(result.rig.right_from_left, truth.right_from_left);
    const Eigen::Matrix<double, 6, 6> s_rig =
        cov.covariance.block<6, 6>(rig0, rig0);
    nees_rig += e_rig.dot(s_rig.ldlt().solve(e_rig));
    for (auto [prefix, est, tru, acc] :
         {std::tuple{"left_", &result.rig.left, &truth.left, &nees_left},
          std::tuple{"right_", &result.rig.right, &truth.right, &nees_right}}) {
      const int i0 = cov.IndexOf(std::string(prefix) + "fx");
      ASSERT_GE(i0, 0);
      Eigen::Vector4d e;
      for (int k = 0; k < 4; ++k) e(k) = est->params[k] - tru->params[k];
      const Eigen::Matrix4d s = cov.covariance.block<4, 4>(i0, i0);
      *acc += e.dot(s.ldlt().solve(e));
    }
  }
  nees_rig /= kDraws;
  nees_left /= kDraws;
  nees_right /= kDraws;
  const auto band6 = MeanNeesBand95(kDraws, 6);
  const auto band4 = MeanNeesBand95(kDraws, 4);
  RecordProperty("mean_nees_right_from_left", std::to_string(nees_rig));
  RecordProperty("mean_nees_left_intrinsics", std::to_string(nees_left));
  RecordProperty("mean_nees_right_intrinsics", std::to_string(nees_right));
  std::printf(
      "mean NEES over %d draws: right_from_left %.3f (band %.3f..%.3f), "
      "left K %.3f, right K %.3f (band %.3f..%.3f)\n",
      kDraws, nees_rig, band6.first, band6.second, nees_left, nees_right,
      band4.first, band4.second);
  EXPECT_GT(nees_rig, band6.first);
  EXPECT_LT(nees_rig, band6.second);
  EXPECT_GT(nees_left, band4.first);
  EXPECT_LT(nees_left, band4.second);
  EXPECT_GT(nees_right, band4.first);
  EXPECT_LT(nees_right, band4.second);
}

}  // namespace
}  // namespace mmcal

namespace mmcal {
namespace {

// Degenerate inputs are reported through the summary, never a crash.
// A board that flexes between views (SyntheticBoardOptions::board_flex_m,
// the lab's 0.6 mm; docs/stereo-calibration.md, "The board's flex") on
// corners of 0.05 px independent noise: over 50 seeded draws the mean NEES
// of right_from_left, of each camera's (fx, fy, cx, cy) and of its
// distortion (k1, k2, p1, p2) lies in the 95 % band, and the estimated
// flex's mean is within kFlexTolerance of the truth (the spread of one
// draw's estimate is ~15 %: 25 views x 3 modes, some absorbed by the pose).
TEST(StereoCalibration, CovarianceIsHonestWithAFlexingBoard) {
  constexpr int kDraws = 50;
  constexpr double kFlexM = 0.0006;
  constexpr double kCornerNoisePx = 0.05;
  constexpr double kFlexTolerance = 0.1;
  const StereoRig truth = PaperStereoRig();
  double nees_rig = 0, nees_k[2] = {0, 0}, nees_dist[2] = {0, 0};
  double flex_sum = 0, noise_sum = 0;
  for (int draw = 0; draw < kDraws; ++draw) {
    SyntheticBoardOptions data_options;
    data_options.corner_noise_px = kCornerNoisePx;
    data_options.board_flex_m = kFlexM;
    data_options.seed = 2000 + draw;
    const SyntheticBoardData data =
        MakeSyntheticBoardViews(truth, Board(), data_options);
    const StereoCalibrationResult result =
        CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, {},
                        StereoCalibrationOptions{});
    ASSERT_TRUE(result.summary.usable)
        << "draw " << draw << ": " << result.summary.message;
    const CovarianceReport& cov = result.summary.covariance;
    ASSERT_TRUE(cov.ok);
    flex_sum += result.summary.shared_errors.board_flex_sigma_m;
    noise_sum += result.summary.shared_errors.corner_sigma_px;
    const int rig0 = cov.IndexOf("right_from_left_rx");
    ASSERT_GE(rig0, 0);
    const Eigen::Matrix<double, 6, 1> e_rig =
        LeftTangentError(result.rig.right_from_left, truth.right_from_left);
    nees_rig +=
        e_rig.dot(cov.covariance.block<6, 6>(rig0, rig0).ldlt().solve(e_rig));
    int c = 0;
    for (auto [prefix, est, tru] :
         {std::tuple{"left_", &result.rig.left, &truth.left},
          std::tuple{"right_", &result.rig.right, &truth.right}}) {
      const int i0 = cov.IndexOf(std::string(prefix) + "fx");
      ASSERT_GE(i0, 0);
      Eigen::Vector4d e;
      for (int k = 0; k < 4; ++k) e(k) = est->params[k] - tru->params[k];
      nees_k[c] += e.dot(cov.covariance.block<4, 4>(i0, i0).ldlt().solve(e));
      const int k1 = cov.IndexOf(std::string(prefix) + "k1");
      ASSERT_GE(k1, 0);
      Eigen::Vector4d ed;
      for (int k = 0; k < 4; ++k) {
        ed(k) = est->params[4 + k] - tru->params[4 + k];
      }
      nees_dist[c] +=
          ed.dot(cov.covariance.block<4, 4>(k1, k1).ldlt().solve(ed));
      ++c;
    }
  }
  nees_rig /= kDraws;
  const auto band6 = MeanNeesBand95(kDraws, 6);
  const auto band4 = MeanNeesBand95(kDraws, 4);
  std::printf(
      "flexing board, %d draws: mean NEES right_from_left %.3f (band "
      "%.3f..%.3f), K %.3f / %.3f, distortion %.3f / %.3f (band "
      "%.3f..%.3f); flex estimated %.4f mm (true %.4f), corner noise %.4f "
      "px (true %.4f)\n",
      kDraws, nees_rig, band6.first, band6.second, nees_k[0] / kDraws,
      nees_k[1] / kDraws, nees_dist[0] / kDraws, nees_dist[1] / kDraws,
      band4.first, band4.second, 1e3 * flex_sum / kDraws, 1e3 * kFlexM,
      noise_sum / kDraws, kCornerNoisePx);
  EXPECT_GT(nees_rig, band6.first);
  EXPECT_LT(nees_rig, band6.second);
  for (const double* n : {nees_k, nees_dist}) {
    for (int c = 0; c < 2; ++c) {
      EXPECT_GT(n[c] / kDraws, band4.first);
      EXPECT_LT(n[c] / kDraws, band4.second);
    }
  }
  EXPECT_NEAR(flex_sum / kDraws, kFlexM, kFlexTolerance * kFlexM);
}

TEST(StereoCalibration, TooFewViewsIsReportedNotSolved) {
  SyntheticBoardData data = MakeData(5, 0.0);
  data.views.resize(2);
  const StereoCalibrationResult result =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, {}, {});
  EXPECT_FALSE(result.summary.usable);
  EXPECT_NE(result.summary.message.find("too few usable views"),
            std::string::npos)
      << result.summary.message;
}

TEST(StereoCalibration, NoViewSeenByBothCamerasIsReported) {
  SyntheticBoardData data = MakeData(5, 0.0);
  for (size_t v = 0; v < data.views.size(); ++v) {
    (v % 2 ? data.views[v].left : data.views[v].right) = CornerObservations();
  }
  const StereoCalibrationResult result =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, {}, {});
  EXPECT_FALSE(result.summary.usable);
  EXPECT_NE(result.summary.message.find("both cameras"), std::string::npos)
      << result.summary.message;
}

// Right images that copy the left (docs/cli.md, "Degenerate data"): the
// right corners are the left ones, so the solve finds one viewpoint twice,
// |t| ~ 0. It must be refused, not reported as a 0 mm baseline.
TEST(StereoCalibration, RightCornersCopyingTheLeftAreDegenerate) {
  SyntheticBoardData data = MakeData(5, 0.0);
  for (StereoView& view : data.views) view.right = view.left;
  const StereoCalibrationResult result =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, {}, {});
  EXPECT_FALSE(result.summary.usable);
  EXPECT_LT(result.rig.right_from_left.translation.norm(), kMinBaselineM);
  EXPECT_NE(result.summary.message.find("degenerate: the calibrated baseline"),
            std::string::npos)
      << result.summary.message;
  EXPECT_NE(result.summary.message.find("one viewpoint"), std::string::npos)
      << result.summary.message;
}

// The same views with the true 120 mm baseline pass the test, and the
// statistic's two arms on constructed results: |t| below 1 mm, and |t|
// above 1 mm but within 5 sigma of zero.
TEST(StereoCalibration, BaselineDegeneracyStatistic) {
  const SyntheticBoardData data = MakeData(5, 0.0);
  const StereoCalibrationResult good =
      CalibrateStereo(Board(), data.views, 1280, 720, 1280, 720, {}, {});
  ASSERT_TRUE(good.summary.usable) << good.summary.message;
  EXPECT_EQ(StereoBaselineDegeneracy(good), "");

  StereoCalibrationResult short_baseline = good;
  short_baseline.rig.right_from_left.translation =
      Eigen::Vector3d(-0.5 * kMinBaselineM, 0, 0);
  EXPECT_NE(StereoBaselineDegeneracy(short_baseline).find("below the physical"),
            std::string::npos);

  // 2 mm with the covariance of the good solve scaled to a 1 mm sigma.
  StereoCalibrationResult uncertain = good;
  uncertain.rig.right_from_left.translation = Eigen::Vector3d(-2e-3, 0, 0);
  const int tx = uncertain.summary.covariance.IndexOf("right_from_left_tx");
  ASSERT_GE(tx, 0);
  Eigen::MatrixXd& c = uncertain.summary.covariance.covariance;
  c.block<3, 3>(tx, tx) = Eigen::Matrix3d::Identity() * 1e-6;  // (1 mm)^2
  EXPECT_NE(StereoBaselineDegeneracy(uncertain).find("within 5 sigma"),
            std::string::npos)
      << StereoBaselineDegeneracy(uncertain);
  c.block<3, 3>(tx, tx) = Eigen::Matrix3d::Identity() * 0.1e-6;  // 0.32 mm
  EXPECT_EQ(StereoBaselineDegeneracy(uncertain), "");
}

// A view seen by one camera only still serves that camera: drop the right
// image of five views and the rig is still recovered.
TEST(StereoCalibration, ViewsSeenByOneCameraStillServeIt) {
  SyntheticBoardData data = MakeData(13, 0.0, /*dense=*/true);
  for (int v = 0; v < 5; ++v) data.views[v].right = CornerObservations();
  const StereoCalibrationResult result =
      CalibrateStereo(DenseBoard(), data.views, 1280, 720, 1280, 720, {}, {});
  ASSERT_TRUE(result.summary.usable) << result.summary.message;
  EXPECT_EQ(result.summary.num_views_left, 25);
  EXPECT_EQ(result.summary.num_views_right, 20);
  ExpectRigNear(result.rig, result.summary.covariance, PaperStereoRig());
}

}  // namespace
}  // namespace mmcal
