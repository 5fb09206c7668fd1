// DetectTarget on synthetic views. Each board is rendered by an
// undistorted pinhole camera in a known pose (datasets/board_renderer.h:
// every pixel 4 x 4 sub-sampled, anti-aliasing by area, a white margin
// around the board and seeded Gaussian noise). The detected corners are
// compared with the true projections of TargetSpec::CornerPointsInBoard,
// which checks the ids and the pixel convention as well as the accuracy.
// Chessboard views cover a tilted board, a strongly foreshortened one (the
// X-junction fit against cornerSubPix), a blurred one, a blotted corner
// (dropped by the fit's own checks) and a grazing view found only by the
// oblique search.
#include "calib/camera/target_detector.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"
#include "datasets/board_renderer.h"

namespace mmcal {
namespace {

// Accuracy required of the detected corners against the true projection.
constexpr double kChessboardRmsTolerancePx = 0.1;
// The X-junction fit (the default chessboard refinement) on the views below:
// measured 0.004 ... 0.016 px RMS, 0.07 px at most (docs/targets.md).
constexpr double kChessboardFitRmsTolerancePx = 0.03;
constexpr double kChessboardFitMaxErrorPx = 0.12;
constexpr double kAprilGridRmsTolerancePx = 0.2;
// A pixel-convention error would show as a mean offset of 0.5 px.
constexpr double kMaxMeanBiasPx = 0.05;
// Sensor noise of the clutter images, grey levels (the renderer's default).
constexpr double kNoiseSigma = 2.0;

CameraIntrinsics TestCamera() {
  CameraIntrinsics camera;
  camera.width = 800;
  camera.height = 600;
  camera.params = {620.0, 620.0, 399.5, 299.5, 0.0, 0.0, 0.0, 0.0, 0.0};
  return camera;
}

Eigen::Vector2d Project(const CameraIntrinsics& camera,
                        const Rigid3d& cam_from_board,
                        const Eigen::Vector3d& p_in_board) {
  const auto uv = camera.Project(cam_from_board * p_in_board);
  EXPECT_TRUE(uv.has_value());
  return uv.value_or(Eigen::Vector2d::Zero());
}

// The board rendered with the renderer's defaults and `seed`; AprilGrid
// tags carry ids first_tag_id + row * cols + col.
cv::Mat Render(const TargetSpec& target, const CameraIntrinsics& camera,
               const Rigid3d& cam_from_board, uint32_t seed,
               int first_tag_id = 0) {
  BoardRenderOptions options;
  options.seed = seed;
  options.first_tag_id = first_tag_id;
  return RenderBoardImage(target, camera, cam_from_board, options);
}

Eigen::Vector3d BoardCentre(const TargetSpec& t) {
  if (t.type == TargetType::kChessboard) {
    return {0.5 * (t.cols - 1) * t.square_size_m,
            0.5 * (t.rows - 1) * t.square_size_m, 0.0};
  }
  const double pitch = t.tag_size_m * (1.0 + t.tag_spacing);
  const double gap = pitch - t.tag_size_m;
  return {0.5 * (t.cols * pitch - gap), 0.5 * (t.rows * pitch - gap), 0.0};
}

// The camera faces the printed side of the board from `distance_m`, the
// board's centre `offset_m` off the optical axis (camera x, y), the board
// turned by `roll_rad` about the viewing direction and then tilted by the
// rotation vector `tilt_rad` (camera frame). At roll 0 the board's x runs
// along the image's u; its y along v for a chessboard (y down on paper) and
// against v for an AprilGrid (y up on paper).
Rigid3d ViewPose(const TargetSpec& t, double roll_rad,
                 const Eigen::Vector3d& tilt_rad, double distance_m,
                 const Eigen::Vector2d& offset_m = Eigen::Vector2d::Zero()) {
  const Eigen::Quaterniond facing = t.type == TargetType::kAprilGrid
                                        ? Eigen::Quaterniond(Eigen::AngleAxisd(
                                              M_PI, Eigen::Vector3d::UnitX()))
                                        : Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond roll(
      Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()));
  const double angle = tilt_rad.norm();
  const Eigen::Quaterniond tilt =
      angle > 0.0
          ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, tilt_rad / angle))
          : Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond q = tilt * roll * facing;
  const Eigen::Vector3d centre_in_cam(offset_m.x(), offset_m.y(), distance_m);
  return Rigid3d(q, centre_in_cam - q * BoardCentre(t));
}

struct Errors {
  double rms_px = 0.0;
  double max_px = 0.0;
  Eigen::Vector2d mean_px = Eigen::Vector2d::Zero();
};

// Detected minus true pixel over all observations.
Errors CompareWithTruth(const TargetSpec& target,
                        const CameraIntrinsics& camera,
                        const Rigid3d& cam_from_board,
                        const CornerObservations& obs) {
  const std::vector<Eigen::Vector3d> points = target.CornerPointsInBoard();
  Errors e;
  if (obs.empty()) return e;
  double sum2 = 0.0;
  for (size_t i = 0; i < obs.size(); ++i) {
    const Eigen::Vector2d d =
        obs.pixels[i] -
        Project(camera, cam_from_board, points.at(obs.corner_ids[i]));
    sum2 += d.squaredNorm();
    e.max_px = std::max(e.max_px, d.norm());
    e.mean_px += d;
  }
  e.rms_px = std::sqrt(sum2 / obs.size());
  e.mean_px /= static_cast<double>(obs.size());
  return e;
}

void Report(const char* what, const Errors& e) {
  std::printf("%s: rms %.4f px, max %.4f px, mean (%+.4f, %+.4f) px\n", what,
              e.rms_px, e.max_px, e.mean_px.x(), e.mean_px.y());
}

void ExpectEveryIdOnce(const TargetSpec& target,
                       const CornerObservations& obs) {
  ASSERT_EQ(static_cast<int>(obs.size()), target.NumCorners());
  const std::set<int> ids(obs.corner_ids.begin(), obs.corner_ids.end());
  EXPECT_EQ(static_cast<int>(ids.size()), target.NumCorners());
  EXPECT_EQ(*ids.begin(), 0);
  EXPECT_EQ(*ids.rbegin(), target.NumCorners() - 1);
}

TEST(DetectTarget, ChessboardAllCornersAccurate) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.04);
  const Rigid3d pose = ViewPose(target, 0.1, {0.3, -0.2, 0.0}, 0.75);
  const cv::Mat image = Render(target, camera, pose, 1);
  const CornerObservations obs = DetectTarget(target, image);
  ExpectEveryIdOnce(target, obs);
  const Errors e = CompareWithTruth(target, camera, pose, obs);
  Report("chessboard 9x6, tilted", e);
  EXPECT_LT(e.rms_px, kChessboardRmsTolerancePx);
  EXPECT_LT(e.rms_px, kChessboardFitRmsTolerancePx);
  EXPECT_LT(e.max_px, kChessboardFitMaxErrorPx);
  EXPECT_LT(e.mean_px.norm(), kMaxMeanBiasPx);

  // A BGR image gives the same corners.
  cv::Mat bgr;
  cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  const CornerObservations from_bgr = DetectTarget(target, bgr);
  EXPECT_EQ(from_bgr.corner_ids, obs.corner_ids);
  ASSERT_EQ(from_bgr.size(), obs.size());
  for (size_t i = 0; i < obs.size(); ++i) {
    EXPECT_NEAR((from_bgr.pixels[i] - obs.pixels[i]).norm(), 0.0, 1e-9);
  }
}

TEST(DetectTarget, ChessboardRefinementHelps) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.04);
  const Rigid3d pose = ViewPose(target, -0.2, {-0.2, 0.25, 0.0}, 0.7);
  const cv::Mat image = Render(target, camera, pose, 2);
  DetectorOptions coarse;
  coarse.subpixel_refine = false;
  const Errors e_coarse = CompareWithTruth(target, camera, pose,
                                           DetectTarget(target, image, coarse));
  const Errors e_fine =
      CompareWithTruth(target, camera, pose, DetectTarget(target, image));
  Report("chessboard 9x6, unrefined", e_coarse);
  Report("chessboard 9x6, refined", e_fine);
  EXPECT_LT(e_fine.rms_px, e_coarse.rms_px);
  EXPECT_LT(e_fine.rms_px, kChessboardRmsTolerancePx);
}

// A strongly foreshortened view (the board ~65 deg from the line of sight,
// its squares thin parallelograms): cornerSubPix's square window, cut to half
// the smallest square, leaves some corners pixels off (as on two of the lab's
// views, docs/targets.md); the fit's window follows the grid.
TEST(DetectTarget, ChessboardFitOnForeshortenedView) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.04);
  const Rigid3d pose = ViewPose(target, -0.4, {0.6, -0.8, 0.0}, 0.9);
  const cv::Mat image = Render(target, camera, pose, 30);
  DetectionReport report;
  const CornerObservations obs = DetectTarget(target, image, {}, &report);
  EXPECT_TRUE(report.found);
  EXPECT_EQ(report.RejectedCorners(), 0);
  ExpectEveryIdOnce(target, obs);
  const Errors e_fit = CompareWithTruth(target, camera, pose, obs);
  DetectorOptions subpix;
  subpix.chessboard_refinement = ChessboardRefinement::kCornerSubPix;
  const CornerObservations obs_subpix = DetectTarget(target, image, subpix);
  ExpectEveryIdOnce(target, obs_subpix);
  const Errors e_subpix = CompareWithTruth(target, camera, pose, obs_subpix);
  Report("chessboard 9x6, foreshortened, X-junction fit", e_fit);
  Report("chessboard 9x6, foreshortened, cornerSubPix", e_subpix);
  EXPECT_LT(e_fit.rms_px, kChessboardFitRmsTolerancePx);
  EXPECT_LT(e_fit.max_px, kChessboardFitMaxErrorPx);
  EXPECT_LT(e_fit.mean_px.norm(), kMaxMeanBiasPx);
  // The reason for the fit: cornerSubPix is several times worse here.
  EXPECT_LT(3.0 * e_fit.rms_px, e_subpix.rms_px);
}

// Optics blur (a Gaussian of 1.2 px on top of the pixel's area) is fitted,
// so it neither biases nor drops corners.
TEST(DetectTarget, ChessboardFitOnBlurredView) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.04);
  const Rigid3d pose = ViewPose(target, 0.1, {0.3, -0.2, 0.0}, 0.75);
  cv::Mat image = Render(target, camera, pose, 31);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.2);
  DetectionReport report;
  const CornerObservations obs = DetectTarget(target, image, {}, &report);
  EXPECT_EQ(report.RejectedCorners(), 0);
  ExpectEveryIdOnce(target, obs);
  const Errors e = CompareWithTruth(target, camera, pose, obs);
  Report("chessboard 9x6, blurred 1.2 px", e);
  EXPECT_LT(e.rms_px, kChessboardFitRmsTolerancePx);
  EXPECT_LT(e.max_px, kChessboardFitMaxErrorPx);
  EXPECT_LT(e.mean_px.norm(), kMaxMeanBiasPx);
}

// A white blot next to one corner (a glint, a finger) breaks its
// X-junction: the fit's own checks drop it (and any neighbour whose window
// it reaches), and every corner returned is still accurate.
TEST(DetectTarget, ChessboardCornerUnderABlotIsDropped) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.04);
  const Rigid3d pose = ViewPose(target, 0.1, {0.3, -0.2, 0.0}, 0.75);
  cv::Mat image = Render(target, camera, pose, 32);
  // The blot: a disc of 0.3 square radius, centred 0.2 square from corner
  // 22 along its row (placed from the truth; the detector does not see it).
  const std::vector<Eigen::Vector3d> points = target.CornerPointsInBoard();
  constexpr int kBlotted = 22;
  const Eigen::Vector2d a = Project(camera, pose, points[kBlotted]);
  const Eigen::Vector2d b = Project(camera, pose, points[kBlotted + 1]);
  const Eigen::Vector2d centre = a + 0.2 * (b - a);
  cv::circle(
      image,
      cv::Point(static_cast<int>(centre.x()), static_cast<int>(centre.y())),
      static_cast<int>(0.3 * (b - a).norm()), cv::Scalar(215), cv::FILLED,
      cv::LINE_AA);
  DetectionReport report;
  const CornerObservations obs = DetectTarget(target, image, {}, &report);
  ASSERT_TRUE(report.found);
  EXPECT_GE(report.RejectedCorners(), 1);
  EXPECT_EQ(static_cast<int>(obs.size()) + report.RejectedCorners(),
            target.NumCorners());
  EXPECT_EQ(std::count(obs.corner_ids.begin(), obs.corner_ids.end(), kBlotted),
            0);
  const Errors e = CompareWithTruth(target, camera, pose, obs);
  std::printf("blotted corner %d: %d corners dropped (residual %d, shape %d)\n",
              kBlotted, report.RejectedCorners(), report.rejected_residual,
              report.rejected_shape);
  Report("chessboard 9x6, one corner blotted, the rest", e);
  EXPECT_LT(e.rms_px, kChessboardFitRmsTolerancePx);
  EXPECT_LT(e.max_px, kChessboardFitMaxErrorPx);
}

// At ~70 deg from the line of sight findChessboardCornersSB finds nothing;
// the oblique search (off by default) stretches the board's region and
// finds it, and the fit refines its corners at full resolution.
TEST(DetectTarget, GrazingChessboardNeedsTheObliqueSearch) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.04);
  const Rigid3d pose = ViewPose(target, 0.3, {0.8, 0.9, 0.0}, 1.0);
  const cv::Mat image = Render(target, camera, pose, 33);
  DetectorOptions oblique;
  oblique.chessboard_oblique_search = true;
  DetectionReport report;
  const CornerObservations obs = DetectTarget(target, image, oblique, &report);
  // The search runs only when SB found nothing.
  EXPECT_TRUE(report.oblique_search_used);
  ExpectEveryIdOnce(target, obs);
  const Errors e = CompareWithTruth(target, camera, pose, obs);
  Report("chessboard 9x6, grazing view, oblique search", e);
  EXPECT_LT(e.rms_px, kChessboardFitRmsTolerancePx);
  EXPECT_LT(e.max_px, kChessboardFitMaxErrorPx);
}

// 9 x 6 has rows + cols odd: the square colours fix the labelling whichever
// way up the board is seen.
TEST(DetectTarget, ChessboardIdsFollowTheBoardInAnyOrientation) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.03);
  for (int quarter = 0; quarter < 4; ++quarter) {
    SCOPED_TRACE("roll " + std::to_string(90 * quarter) + " deg");
    const Rigid3d pose =
        ViewPose(target, quarter * M_PI / 2 + 0.15, {0.2, 0.15, 0.0}, 0.6);
    const cv::Mat image = Render(target, camera, pose, 10 + quarter);
    const CornerObservations obs = DetectTarget(target, image);
    ExpectEveryIdOnce(target, obs);
    const Errors e = CompareWithTruth(target, camera, pose, obs);
    EXPECT_LT(e.rms_px, kChessboardRmsTolerancePx);
  }
}

// 8 x 6 looks the same turned by 180 degrees: upside down, the ids come from
// the other end, corner 0 being the corner nearest the image's top-left.
TEST(DetectTarget, SymmetricChessboardPutsCornerZeroNearestTopLeft) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 8, 0.03);
  const std::vector<Eigen::Vector3d> points = target.CornerPointsInBoard();
  const int n = target.NumCorners();
  for (const bool upside_down : {false, true}) {
    SCOPED_TRACE(upside_down ? "upside down" : "upright");
    const Rigid3d pose = ViewPose(target, (upside_down ? M_PI : 0.0) + 0.1,
                                  {0.15, -0.2, 0.0}, 0.6);
    const cv::Mat image = Render(target, camera, pose, 20);
    const CornerObservations obs = DetectTarget(target, image);
    ExpectEveryIdOnce(target, obs);
    double sum2 = 0.0;
    for (size_t i = 0; i < obs.size(); ++i) {
      const int true_id =
          upside_down ? n - 1 - obs.corner_ids[i] : obs.corner_ids[i];
      sum2 += (obs.pixels[i] - Project(camera, pose, points[true_id]))
                  .squaredNorm();
    }
    EXPECT_LT(std::sqrt(sum2 / n), kChessboardRmsTolerancePx);
    // Corner 0 is the detected corner nearest the image origin.
    const auto nearest = std::min_element(
        obs.pixels.begin(), obs.pixels.end(),
        [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
          return a.squaredNorm() < b.squaredNorm();
        });
    EXPECT_EQ(obs.corner_ids[nearest - obs.pixels.begin()], 0);
  }
}

TEST(DetectTarget, AprilGridAllCornersAccurate) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::AprilGrid(4, 5, 0.05, 0.3);
  const Rigid3d pose = ViewPose(target, 0.2, {0.3, 0.2, 0.0}, 0.55);
  const cv::Mat image = Render(target, camera, pose, 3);
  const cv::Mat untouched = image.clone();
  const CornerObservations obs = DetectTarget(target, image);
  EXPECT_EQ(cv::norm(image, untouched, cv::NORM_INF), 0.0)
      << "DetectTarget modified the image";
  ExpectEveryIdOnce(target, obs);
  EXPECT_TRUE(std::is_sorted(obs.corner_ids.begin(), obs.corner_ids.end()));
  DetectionReport report;
  DetectTarget(target, image, {}, &report);
  EXPECT_TRUE(report.found);
  EXPECT_EQ(report.tags_unrefined, 0);
  const Errors e = CompareWithTruth(target, camera, pose, obs);
  Report("aprilgrid 4x5, refined", e);
  EXPECT_LT(e.rms_px, kAprilGridRmsTolerancePx);
  EXPECT_LT(e.mean_px.norm(), kMaxMeanBiasPx);

  // libapriltag's own corners, shifted by its +0.5 pixel-centre offset: no
  // half-pixel bias remains, and they are within tolerance too.
  DetectorOptions raw;
  raw.subpixel_refine = false;
  const CornerObservations obs_raw = DetectTarget(target, image, raw);
  ExpectEveryIdOnce(target, obs_raw);
  const Errors e_raw = CompareWithTruth(target, camera, pose, obs_raw);
  Report("aprilgrid 4x5, libapriltag corners", e_raw);
  EXPECT_LT(e_raw.rms_px, kAprilGridRmsTolerancePx);
  EXPECT_LT(e_raw.mean_px.norm(), kMaxMeanBiasPx);
  EXPECT_LT(e.rms_px, e_raw.rms_px);
}

// The tags fix the board's orientation: ids stay right when it is upside
// down or on its side.
TEST(DetectTarget, AprilGridIdsFollowTheBoardInAnyOrientation) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::AprilGrid(4, 5, 0.05, 0.3);
  for (const double roll_deg : {90.0, 180.0, -100.0}) {
    SCOPED_TRACE("roll " + std::to_string(roll_deg) + " deg");
    const Rigid3d pose =
        ViewPose(target, roll_deg * M_PI / 180, {-0.25, 0.2, 0.0}, 0.6);
    const cv::Mat image = Render(target, camera, pose, 4);
    const CornerObservations obs = DetectTarget(target, image);
    ExpectEveryIdOnce(target, obs);
    const Errors e = CompareWithTruth(target, camera, pose, obs);
    EXPECT_LT(e.rms_px, kAprilGridRmsTolerancePx);
  }
}

// True when all of a tag's corners, pushed `grow_m` outwards, project at
// least `margin_px` inside the image.
bool TagInside(const TargetSpec& t, const CameraIntrinsics& camera,
               const Rigid3d& pose, int tag, double grow_m, double margin_px) {
  const std::vector<Eigen::Vector3d> points = t.CornerPointsInBoard();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (int k = 0; k < 4; ++k) centre += 0.25 * points[4 * tag + k];
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d p = points[4 * tag + k];
    const Eigen::Vector3d grown =
        p + grow_m * std::sqrt(2.0) * (p - centre).normalized();
    const Eigen::Vector2d uv = Project(camera, pose, grown);
    if (uv.x() < margin_px || uv.y() < margin_px ||
        uv.x() > camera.width - 1 - margin_px ||
        uv.y() > camera.height - 1 - margin_px) {
      return false;
    }
  }
  return true;
}

TEST(DetectTarget, PartialAprilGridGivesTheVisibleTags) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::AprilGrid(4, 5, 0.05, 0.3);
  // The board centre sits on the image's left edge: its left half is out.
  const double half_width_m = 0.5 * camera.width / camera.fx() * 0.55;
  const Rigid3d pose =
      ViewPose(target, 0.1, {0.1, 0.25, 0.0}, 0.55, {-half_width_m, 0.0});
  const cv::Mat image = Render(target, camera, pose, 5);
  const CornerObservations obs = DetectTarget(target, image);

  std::map<int, int> corners_per_tag;
  for (const int id : obs.corner_ids) ++corners_per_tag[id / 4];
  const DetectorOptions defaults;
  int visible = 0;
  for (int tag = 0; tag < target.NumTags(); ++tag) {
    SCOPED_TRACE("tag " + std::to_string(tag));
    // Fully visible with its white border (one cell): must be found.
    if (TagInside(target, camera, pose, tag, target.tag_size_m / 8, 2.0)) {
      ++visible;
      EXPECT_EQ(corners_per_tag[tag], 4);
    }
    // Any corner outside the image (less the border margin): must not.
    if (!TagInside(target, camera, pose, tag, 0.0,
                   defaults.min_border_distance_px)) {
      EXPECT_EQ(corners_per_tag.count(tag), 0u);
    }
  }
  EXPECT_GT(visible, target.NumTags() / 4);
  EXPECT_LT(static_cast<int>(corners_per_tag.size()), target.NumTags());
  const Errors e = CompareWithTruth(target, camera, pose, obs);
  Report("aprilgrid 4x5, half outside the image", e);
  EXPECT_LT(e.rms_px, kAprilGridRmsTolerancePx);
}

// Tags whose ids lie beyond rows * cols belong to something else.
TEST(DetectTarget, AprilGridIgnoresTagsNotOnTheBoard) {
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec printed = TargetSpec::AprilGrid(4, 5, 0.05, 0.3);
  TargetSpec smaller = printed;
  smaller.rows = 3;  // tags 15..19 are not part of this board
  const Rigid3d pose = ViewPose(printed, 0.0, {0.1, 0.1, 0.0}, 0.55);
  const cv::Mat image = Render(printed, camera, pose, 6);
  const CornerObservations obs = DetectTarget(smaller, image);
  EXPECT_EQ(static_cast<int>(obs.size()), smaller.NumCorners());
  for (const int id : obs.corner_ids) EXPECT_LT(id, smaller.NumCorners());

  // A grid printed with other ids (20..39) matches nothing of ours.
  const cv::Mat other = Render(printed, camera, pose, 7, 20);
  EXPECT_TRUE(DetectTarget(smaller, other).empty());
}

// A cluttered scene: random grey rectangles and discs, blurred.
cv::Mat ClutterImage() {
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> x(0, 799), y(0, 599), grey(20, 235),
      r(5, 60);
  cv::Mat image(600, 800, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < 60; ++i) {
    const cv::Point a(x(rng), y(rng)), b(x(rng), y(rng));
    if (i % 2 == 0) {
      cv::rectangle(image, a, a + (b - a) / 4, cv::Scalar(grey(rng)),
                    cv::FILLED);
    } else {
      cv::circle(image, a, r(rng), cv::Scalar(grey(rng)), cv::FILLED);
    }
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.0);
  return image;
}

TEST(DetectTarget, NoBoardGivesNothing) {
  const cv::Mat clutter = ClutterImage();
  const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(200));
  for (const cv::Mat& image : {clutter, blank}) {
    DetectionReport report;
    report.found = true;  // DetectTarget resets it
    EXPECT_TRUE(
        DetectTarget(TargetSpec::Chessboard(6, 9, 0.04), image, {}, &report)
            .empty());
    EXPECT_FALSE(report.found);
    EXPECT_TRUE(DetectTarget(TargetSpec::AprilGrid(6, 6, 0.088, 0.3), image, {},
                             &report)
                    .empty());
    EXPECT_FALSE(report.found);
  }
}

// With sensor noise on a board-less frame findChessboardCorners without
// CALIB_CB_FAST_CHECK takes seconds (hence the option); with it, ms.
TEST(DetectTarget, NoisyFrameWithoutBoardWithFastCheck) {
  cv::Mat noisy, noise(600, 800, CV_32F);
  ClutterImage().convertTo(noisy, CV_32F);
  cv::RNG(7).fill(noise, cv::RNG::NORMAL, 0.0, kNoiseSigma);
  noisy += noise;
  cv::Mat image;
  noisy.convertTo(image, CV_8U);
  DetectorOptions fast;
  fast.chessboard_fast_check = true;
  EXPECT_TRUE(
      DetectTarget(TargetSpec::Chessboard(6, 9, 0.04), image, fast).empty());
  EXPECT_TRUE(DetectTarget(TargetSpec::AprilGrid(6, 6, 0.088, 0.3), image, fast)
                  .empty());

  // The fast check still accepts a real board.
  const CameraIntrinsics camera = TestCamera();
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.04);
  const Rigid3d pose = ViewPose(target, 0.1, {0.3, -0.2, 0.0}, 0.75);
  const cv::Mat board = Render(target, camera, pose, 1);
  const CornerObservations obs = DetectTarget(target, board, fast);
  ExpectEveryIdOnce(target, obs);
  EXPECT_LT(CompareWithTruth(target, camera, pose, obs).rms_px,
            kChessboardRmsTolerancePx);
}

TEST(DetectorOptions, Check) {
  EXPECT_TRUE(DetectorOptions{}.Check());
  DetectorOptions o;
  o.subpixel_window_px = 0;
  EXPECT_FALSE(o.Check());
  o = DetectorOptions{};
  o.apriltag_quad_decimate = 0.5;
  EXPECT_FALSE(o.Check());
  o = DetectorOptions{};
  o.min_border_distance_px = -1.0;
  EXPECT_FALSE(o.Check());
  o = DetectorOptions{};
  o.chessboard_fit_window_px = 1.0;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("chessboard_fit_window_px"), std::string::npos) << why;
  o = DetectorOptions{};
  o.chessboard_max_corner_sigma_px = 0.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("chessboard_max_corner_sigma_px"), std::string::npos)
      << why;
  EXPECT_TRUE(DetectorOptions{}.Check(&why));
  EXPECT_TRUE(why.empty());
}

}  // namespace
}  // namespace mmcal
