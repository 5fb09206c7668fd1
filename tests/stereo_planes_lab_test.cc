// The room corner's walls measured by the stereo camera on the synthetic
// lab (docs/stereo-planes.md): the scene pair of
// configs/scenes/lab_static.yaml rendered through the TRUE lenses of
// configs/rig_paper.yaml at the true rig (as datasets/simulate.cc renders
// it), dense stereo with the true (= perfectly calibrated) rig, and the
// corner's two plaster walls, east x = 4 and north y = 3 in the world,
// fitted from priors that carry a realistic initial-extrinsic error (the
// lidar's walls mapped to the left camera through left_from_cloud turned by
// 1 deg and shifted by 3 cm). Both stages are measured: the weighted fit
// to the SGBM points (MeasurePlanes) and the photometric refinement
// (RefinePlanePhotometric, the final measurement), each compared with the
// true walls in the left frame: normal angle (deg), offset at the
// measurement's centroid (mm), and the error in the measurement's own
// sigmas. The targets are asserted on the final measurement; the SGBM
// stage's figures are printed (its fronto-parallel bias is the reason for
// the refinement). Printed too: how far a typical stereo-calibration error
// would move each wall (PlaneSensitivityToStereoCalibration).
//
// It also measures, on the wall pixels, the disparity error against the
// exact disparity of the true plane (bias, spread, correlation between
// neighbouring pixels): the figures behind the sigma model of
// calib/camera/stereo_planes.h (docs/stereo-planes.md).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/camera/stereo_planes.h"
#include "calib/core/eigen_solvers.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/scene_renderer.h"
#include "tests/realism_effects.h"

namespace mmcal {
namespace {

// A wall whose normal is off by more than the extrinsic's rotation target
// (0.1 deg, docs/method.md, "Targets") cannot deliver it; finer checks are the
// whitened ones (kMaxSigmas): the east wall's own 1-sigma is 0.025 deg, so a
// tighter absolute bound would fail on a fair share of noise draws.
constexpr double kNormalToleranceDeg = 0.1;
constexpr double kOffsetToleranceM = 0.002;  // at the centroid
constexpr double kMaxSigmas = 3.0;           // truth within 3 reported sigma
constexpr int kMinInliers = 50000;           // each wall is large in view
constexpr double kPriorRotationDeg = 1.0;    // initial-extrinsic error
constexpr double kPriorTranslationM = 0.03;
constexpr uint32_t kLeftSeed = 11, kRightSeed = 12;  // sensor noise

struct Plane {
  Eigen::Vector3d normal;
  double offset_m;
};

// n . p + d = 0 in frame a -> frame b, for b_from_a.
Plane Transform(const Rigid3d& b_from_a, const Plane& plane) {
  const Eigen::Vector3d n = b_from_a.rotation * plane.normal;
  return {n, plane.offset_m - n.dot(b_from_a.translation)};
}

struct Lab {
  RigConfig rig;
  SceneConfig scene;
  Rigid3d left_from_world;
  cv::Mat left, right;
  double render_s = 0.0;
};

double Since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
      .count();
}

// The lab's rig, scene and left_from_world, no images yet.
Lab LoadLab(const std::string& scene = "lab_static") {
  namespace fs = std::filesystem;
  Lab out;
  const fs::path configs = fs::path(MMCAL_SOURCE_DIR) / "configs";
  out.rig = LoadRig((configs / "rig_paper.yaml").string());
  out.scene = LoadSceneConfig((configs / "scenes" / (scene + ".yaml")).string(),
                              out.rig);
  out.left_from_world =
      out.rig.left_from_cloud * Inverse(out.scene.world_from_cloud);
  return out;
}

// Renders lab's scene pair at its left_from_world with `render` and the
// given sensor-noise seeds.
void RenderPair(SceneRenderOptions render, uint32_t left_seed,
                uint32_t right_seed, Lab* lab) {
  const auto t0 = std::chrono::steady_clock::now();
  render.seed = left_seed;
  lab->left = RenderSceneImage(lab->scene.scene, lab->rig.stereo.left,
                               lab->left_from_world, render);
  render.seed = right_seed;
  lab->right = RenderSceneImage(
      lab->scene.scene, lab->rig.stereo.right,
      lab->rig.stereo.right_from_left * lab->left_from_world, render);
  lab->render_s = Since(t0);
}

// The lab scene pair with the given sensor-noise seeds, rendered with
// simulate.cc's defaults.
Lab RenderLab(uint32_t left_seed, uint32_t right_seed,
              const std::string& scene = "lab_static") {
  Lab out = LoadLab(scene);
  RenderPair(SceneRenderOptions{}, left_seed, right_seed, &out);
  return out;
}

const Lab& GetLab() {
  static const Lab* lab = new Lab(RenderLab(kLeftSeed, kRightSeed));
  return *lab;
}

// The corner's walls in the world: east x = 4 facing -x, north y = 3
// facing -y (into the room, towards the rig).
const Plane kEastInWorld{Eigen::Vector3d(-1, 0, 0), 4.0};
const Plane kNorthInWorld{Eigen::Vector3d(0, -1, 0), 3.0};

// The balls' image discs in the left image (their outline's bound).
std::vector<ImageDisc> BallDiscs(const Lab& lab) {
  std::vector<ImageDisc> discs;
  for (const Sphere& s : lab.scene.scene.spheres) {
    const Eigen::Vector3d c = lab.left_from_world * s.centre_in_world;
    const auto px = lab.rig.stereo.left.Project(c);
    if (!px) continue;
    discs.push_back({*px, 1.5 * lab.rig.stereo.left.fx() * s.radius_m / c.z()});
  }
  return discs;
}

struct WallError {
  double normal_deg, offset_m;
  Eigen::Vector3d whitened;  // (t1.n, t2.n, n.c + d) / sigma, per component
  double nees = 0.0;         // r^T C^-1 r, 3 dof
};

WallError Compare(const PlaneMeasurement& m, const Plane& truth) {
  WallError e;
  e.normal_deg =
      std::acos(std::min(1.0, m.normal_in_left.dot(truth.normal))) * 180 / M_PI;
  const Eigen::Vector3d r(
      m.tangent_1.dot(truth.normal), m.tangent_2.dot(truth.normal),
      truth.normal.dot(m.centroid_in_left) + truth.offset_m);
  e.offset_m = r.z();
  e.whitened = r.cwiseQuotient(m.covariance.diagonal().cwiseSqrt());
  e.nees = r.dot(m.covariance.ldlt().solve(r));
  return e;
}

// Disparity error on the rectified pixels of one true plane: the exact
// disparity of the ray (u - cx', v - cy', f') through plane (n_r, d) in the
// rectified frame is -B (n_r . ray) / d. Prints bias, spread and the
// correlation of the error at lags of 1..8 px along rows.
void DisparityErrorFigures(const StereoPointCloud& cloud,
                           const PlaneMeasurement& m,
                           const Plane& truth_in_left, const char* name) {
  const Eigen::Vector3d n_r = cloud.rect_left_from_left * truth_in_left.normal;
  const double f = cloud.rectified_focal_px, b = cloud.baseline_m;
  const double cx = cloud.projection_left(0, 2),
               cy = cloud.projection_left(1, 2);
  cv::Mat error(cloud.disparity_px.size(), CV_64F,
                cv::Scalar(std::numeric_limits<double>::quiet_NaN()));
  double sum = 0, sum2 = 0;
  int count = 0;
  // Pixels whose stereo point lies within 5 mm of the fitted wall and whose
  // true disparity is that of this wall (no ball, table or other wall).
  const Plane fitted{m.normal_in_left, m.offset_m};
  for (int v = 0; v < error.rows; ++v) {
    for (int u = 0; u < error.cols; ++u) {
      const float d = cloud.disparity_px.at<float>(v, u);
      if (!std::isfinite(d)) continue;
      const Eigen::Vector3d ray(u - cx, v - cy, f);
      const double d_true = -b * n_r.dot(ray) / truth_in_left.offset_m;
      const Eigen::Vector3d p_rect = ray * b / d;
      const Eigen::Vector3d p_left =
          cloud.rect_left_from_left.transpose() * p_rect;
      if (std::abs(fitted.normal.dot(p_left) + fitted.offset_m) > 0.005 ||
          std::abs(d - d_true) > 1.0) {
        continue;
      }
      const double e = d - d_true;
      error.at<double>(v, u) = e;
      sum += e;
      sum2 += e * e;
      ++count;
    }
  }
  if (count == 0) return;
  const double mean = sum / count;
  const double sd = std::sqrt(std::max(0.0, sum2 / count - mean * mean));
  std::printf("  %s disparity error: %d px, mean %+.4f px, sd %.4f px\n", name,
              count, mean, sd);
  std::printf("    correlation at row lags 1..8 px:");
  for (int lag = 1; lag <= 8; ++lag) {
    double c = 0;
    int nc = 0;
    for (int v = 0; v < error.rows; ++v) {
      for (int u = 0; u + lag < error.cols; ++u) {
        const double a = error.at<double>(v, u),
                     e2 = error.at<double>(v, u + lag);
        if (std::isfinite(a) && std::isfinite(e2)) {
          c += (a - mean) * (e2 - mean);
          ++nc;
        }
      }
    }
    std::printf(" %.2f", nc ? c / nc / (sd * sd) : 0.0);
  }
  std::printf("\n    correlation at column lags 1..8 px:");
  for (int lag = 1; lag <= 8; ++lag) {
    double c = 0;
    int nc = 0;
    for (int v = 0; v + lag < error.rows; ++v) {
      for (int u = 0; u < error.cols; ++u) {
        const double a = error.at<double>(v, u),
                     e2 = error.at<double>(v + lag, u);
        if (std::isfinite(a) && std::isfinite(e2)) {
          c += (a - mean) * (e2 - mean);
          ++nc;
        }
      }
    }
    std::printf(" %.2f", nc ? c / nc / (sd * sd) : 0.0);
  }
  // Pixel locking: mean error per 1/8 of the disparity's fractional part.
  std::printf("\n    mean error by fractional disparity (1/8 bins):");
  std::vector<double> bin_sum(8, 0.0);
  std::vector<int> bin_n(8, 0);
  for (int v = 0; v < error.rows; ++v) {
    for (int u = 0; u < error.cols; ++u) {
      const double e = error.at<double>(v, u);
      if (!std::isfinite(e)) continue;
      const double d = cloud.disparity_px.at<float>(v, u) - e;  // true
      const int bin = std::min(7, static_cast<int>((d - std::floor(d)) * 8));
      bin_sum[bin] += e;
      ++bin_n[bin];
    }
  }
  for (int k = 0; k < 8; ++k) {
    std::printf(" %+.3f", bin_n[k] ? bin_sum[k] / bin_n[k] : 0.0);
  }
  std::printf("\n");
}

// The priors: the true walls through the cloud frame and a perturbed
// left_from_cloud (1 deg about a skew axis, 3 cm along a skew direction).
struct Priors {
  std::vector<PlanePrior> priors;
  Plane truth[2];
};

// The priors' initial-extrinsic error: 1 deg about a skew axis, 3 cm
// along a skew direction.
Rigid3d PriorPerturbation() {
  return Rigid3d::FromAngleAxis(
      Eigen::Vector3d(1, 2, -1).normalized() * kPriorRotationDeg * M_PI / 180,
      Eigen::Vector3d(1, -1, 1).normalized() * kPriorTranslationM);
}

Priors CornerPriors(const Lab& lab) {
  const Rigid3d cloud_from_world = Inverse(lab.scene.world_from_cloud);
  const Rigid3d left_from_cloud_initial =
      PriorPerturbation() * lab.rig.left_from_cloud;
  const char* names[2] = {"east wall", "north wall"};
  const Plane in_world[2] = {kEastInWorld, kNorthInWorld};
  Priors out;
  for (int k = 0; k < 2; ++k) {
    const Plane in_cloud = Transform(cloud_from_world, in_world[k]);
    out.truth[k] = Transform(lab.rig.left_from_cloud, in_cloud);
    const Plane prior = Transform(left_from_cloud_initial, in_cloud);
    PlanePrior p;
    p.name = names[k];
    p.normal_in_left = prior.normal;
    p.offset_m = prior.offset_m;
    out.priors.push_back(p);
  }
  return out;
}

void PrintMeasurement(const char* stage, const PlaneMeasurement& m,
                      const WallError& e) {
  std::printf(
      "  %s %s: %d of %d %s, variance factor %.3f, inflation %.2f%s\n"
      "    normal error %.4f deg (sigma %.4f deg), offset error %+.3f mm "
      "(sigma %.3f mm), centroid %.2f m away\n    error in sigmas (a1, a2, "
      "s): %+.2f %+.2f %+.2f\n",
      m.name.c_str(), stage, m.num_inliers, m.num_candidates,
      m.method == PlaneMethod::kPhotometric ? "pixels" : "points",
      m.variance_factor, m.covariance_inflation,
      m.method == PlaneMethod::kPhotometric
          ? (", residual RMS " + std::to_string(m.photometric_rms) + " grey, " +
             std::to_string(m.iterations) + " iterations")
                .c_str()
          : (", RMS " + std::to_string(1e3 * m.rms_m) + " mm").c_str(),
      e.normal_deg, m.angle_sigma_rad * 180 / M_PI, 1e3 * e.offset_m,
      1e3 * m.offset_sigma_m, m.centroid_in_left.norm(), e.whitened.x(),
      e.whitened.y(), e.whitened.z());
}

// Typical 1-sigma errors of a board calibration of this rig
// (docs/stereo-calibration.md: ~0.1 px on focal lengths and principal
// points, ~0.01 deg on the stereo rotation, a few um of baseline), the
// distortion left out. For the printed propagation only.
Eigen::MatrixXd TypicalCalibrationCovariance() {
  Eigen::VectorXd sigma = Eigen::VectorXd::Zero(kStereoCalibrationSize);
  for (int cam = 0; cam < 2; ++cam) {
    for (int i = 0; i < 4; ++i) sigma(9 * cam + i) = 0.1;
  }
  for (int i = 18; i < 21; ++i) sigma(i) = 0.01 * M_PI / 180;
  for (int i = 21; i < 24; ++i) sigma(i) = 10e-6;
  return sigma.cwiseAbs2().asDiagonal();
}

void CheckFinal(const PlaneMeasurement& m, const WallError& e) {
  EXPECT_GT(m.num_inliers, kMinInliers) << m.name;
  EXPECT_LT(e.normal_deg, kNormalToleranceDeg) << m.name;
  EXPECT_LT(std::abs(e.offset_m), kOffsetToleranceM) << m.name;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(e.whitened[i]), kMaxSigmas)
        << m.name << ": component " << i;
  }
}

TEST(StereoPlanesLab, CornerWallsFromPerturbedPriors) {
  const Lab& lab = GetLab();
  const Priors priors = CornerPriors(lab);
  for (int k = 0; k < 2; ++k) {
    std::printf("  %s prior: %.3f deg, %+.1f mm off the truth\n",
                priors.priors[k].name.c_str(),
                std::acos(std::min(1.0, priors.priors[k].normal_in_left.dot(
                                            priors.truth[k].normal))) *
                    180 / M_PI,
                1e3 * (priors.priors[k].offset_m - priors.truth[k].offset_m));
  }
  const auto t0 = std::chrono::steady_clock::now();
  const StereoPlanesResult result = MeasureStereoPlanes(
      lab.rig.stereo, lab.left, lab.right, priors.priors, BallDiscs(lab), {});
  const double measure_s = Since(t0);
  std::printf(
      "lab scene pair: rendered in %.2f s; stereo planes measured in %.2f s "
      "(%d valid disparities, f' %.2f px, B %.2f mm)\n",
      lab.render_s, measure_s, result.cloud.num_valid_px,
      result.cloud.rectified_focal_px, 1e3 * result.cloud.baseline_m);
  ASSERT_EQ(result.planes.size(), 2u);
  ASSERT_EQ(result.stereo_planes.size(), 2u);
  const Eigen::MatrixXd calibration = TypicalCalibrationCovariance();
  for (int k = 0; k < 2; ++k) {
    const PlaneMeasurement& sgbm = result.stereo_planes[k];
    const PlaneMeasurement& m = result.planes[k];
    ASSERT_TRUE(sgbm.ok) << sgbm.name << ": " << sgbm.message;
    ASSERT_TRUE(m.ok) << m.name << ": " << m.message;
    EXPECT_EQ(m.method, PlaneMethod::kPhotometric);
    const WallError e_sgbm = Compare(sgbm, priors.truth[k]);
    const WallError e = Compare(m, priors.truth[k]);
    PrintMeasurement("SGBM points", sgbm, e_sgbm);
    DisparityErrorFigures(result.cloud, sgbm, priors.truth[k], m.name.c_str());
    PrintMeasurement("photometric", m, e);
    const std::string key = k ? "north" : "east";
    RecordProperty(key + "_sgbm_normal_error_deg",
                   std::to_string(e_sgbm.normal_deg));
    RecordProperty(key + "_normal_error_deg", std::to_string(e.normal_deg));
    RecordProperty(key + "_offset_error_mm", std::to_string(1e3 * e.offset_m));
    CheckFinal(m, e);

    const PlaneRigSensitivity g =
        PlaneSensitivityToStereoCalibration(lab.rig.stereo, m);
    ASSERT_TRUE(g.ok) << g.message;
    const Eigen::Matrix3d propagated =
        g.jacobian * calibration * g.jacobian.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> angles =
        SymmetricEigen<Eigen::Matrix2d>(propagated.topLeftCorner<2, 2>());
    std::printf(
        "    a typical stereo calibration (0.1 px, 0.01 deg, 10 um) would "
        "add sigma %.4f deg to the normal and %.3f mm to the offset\n",
        std::sqrt(angles.eigenvalues()(1)) * 180 / M_PI,
        1e3 * std::sqrt(propagated(2, 2)));
  }
}

// The same without the balls' image discs: the robust fits alone keep the
// balls (2-4 cm off the wall, a few hundred pixels each) out.
TEST(StereoPlanesLab, CornerWallsWithoutBallDiscs) {
  const Lab& lab = GetLab();
  const Priors priors = CornerPriors(lab);
  const StereoPlanesResult result = MeasureStereoPlanes(
      lab.rig.stereo, lab.left, lab.right, priors.priors, {}, {});
  ASSERT_EQ(result.planes.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    const PlaneMeasurement& m = result.planes[k];
    ASSERT_TRUE(m.ok) << m.name << ": " << m.message;
    const WallError e = Compare(m, priors.truth[k]);
    PrintMeasurement("photometric, no discs", m, e);
    CheckFinal(m, e);
  }
}

// Covariance honesty over sensor-noise draws: the pair rendered with
// kNoiseDraws seed pairs (the texture and the geometry stay), each wall's
// final measurement compared with the truth. The mean NEES (3 dof) of each
// wall over the draws must lie in the 99 % band of chi-square(3 kNoiseDraws)
// / kNoiseDraws: too high is an overconfident covariance, too low an
// inflation the errors do not need. Printed: each draw's error in sigmas.
TEST(StereoPlanesLab, CovarianceIsHonestOverNoiseDraws) {
  constexpr int kNoiseDraws = 4;
  // chi-square(12) quantiles 0.005 and 0.995: 3.074 and 28.30.
  constexpr double kMeanNeesLow = 3.074 / kNoiseDraws;
  constexpr double kMeanNeesHigh = 28.30 / kNoiseDraws;
  double nees_sum[2] = {0.0, 0.0}, sgbm_nees_sum[2] = {0.0, 0.0};
  for (int draw = 0; draw < kNoiseDraws; ++draw) {
    const uint32_t left_seed = kLeftSeed + 10 * draw;
    const Lab lab = draw == 0 ? GetLab() : RenderLab(left_seed, left_seed + 1);
    const Priors priors = CornerPriors(lab);
    const StereoPlanesResult result = MeasureStereoPlanes(
        lab.rig.stereo, lab.left, lab.right, priors.priors, BallDiscs(lab), {});
    ASSERT_EQ(result.planes.size(), 2u);
    for (int k = 0; k < 2; ++k) {
      const PlaneMeasurement& m = result.planes[k];
      ASSERT_TRUE(m.ok) << m.name << ": " << m.message;
      ASSERT_TRUE(result.stereo_planes[k].ok);
      const WallError e = Compare(m, priors.truth[k]);
      const WallError e_sgbm =
          Compare(result.stereo_planes[k], priors.truth[k]);
      std::printf(
          "  draw %d (seeds %u, %u) %s: normal %.4f deg (sigma %.4f), offset "
          "%+.3f mm (sigma %.3f), in sigmas %+.2f %+.2f %+.2f, NEES %.2f; "
          "SGBM stage %.4f deg, %+.3f mm, NEES %.2f\n",
          draw, left_seed, left_seed + 1, m.name.c_str(), e.normal_deg,
          m.angle_sigma_rad * 180 / M_PI, 1e3 * e.offset_m,
          1e3 * m.offset_sigma_m, e.whitened.x(), e.whitened.y(),
          e.whitened.z(), e.nees, e_sgbm.normal_deg, 1e3 * e_sgbm.offset_m,
          e_sgbm.nees);
      nees_sum[k] += e.nees;
      sgbm_nees_sum[k] += e_sgbm.nees;
    }
  }
  for (int k = 0; k < 2; ++k) {
    const double mean = nees_sum[k] / kNoiseDraws;
    std::printf(
        "  %s: mean NEES %.2f over %d draws (band %.2f-%.2f; SGBM "
        "stage %.1f)\n",
        k ? "north wall" : "east wall", mean, kNoiseDraws, kMeanNeesLow,
        kMeanNeesHigh, sgbm_nees_sum[k] / kNoiseDraws);
    EXPECT_GT(mean, kMeanNeesLow) << k;
    EXPECT_LT(mean, kMeanNeesHigh) << k;
  }
}

// Per left pixel (CV_32S), the index of the scene's rectangle its ray meets
// first when the right camera sees that point too; -1 elsewhere.
cv::Mat RectangleSeenByBothCameras(const Lab& lab) {
  const Rigid3d world_from_left = Inverse(lab.left_from_world);
  const Rigid3d world_from_right =
      Inverse(lab.rig.stereo.right_from_left * lab.left_from_world);
  const Scene& scene = lab.scene.scene;
  const CameraIntrinsics& left = lab.rig.stereo.left;
  cv::Mat labels(left.height, left.width, CV_32S, cv::Scalar(-1));
  for (int v = 0; v < labels.rows; ++v) {
    for (int u = 0; u < labels.cols; ++u) {
      const auto xy = left.Unproject(Eigen::Vector2d(u, v));
      if (!xy) continue;
      const Eigen::Vector3d dir =
          world_from_left.rotation *
          Eigen::Vector3d(xy->x(), xy->y(), 1.0).normalized();
      const auto hit = Intersect(scene, world_from_left.translation, dir, 1e-6);
      if (!hit || hit->kind != PrimitiveKind::kRectangle) continue;
      const Eigen::Vector3d to = hit->point_in_world;
      const Eigen::Vector3d from = world_from_right.translation;
      const double dist = (to - from).norm();
      if (Intersect(scene, from, (to - from) / dist, 1e-6, dist - 1e-4))
        continue;
      labels.at<int>(v, u) = hit->index;
    }
  }
  return labels;
}

// The pixels of `labels` (RectangleSeenByBothCameras) that are rectangle
// `rect`, eroded by 2 px (CV_8UC1).
cv::Mat TruthVisibleWallMask(const cv::Mat& labels, int rect) {
  cv::Mat eroded;
  cv::erode(labels == rect, eroded,
            cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  return eroded;
}

// The lab moved by a random shift (the whole scene and the rig, so the
// procedural textures change and the geometry does not), rendered with
// the given sensor-noise seeds, noise and camera realism.
Lab ShiftedLab(const Lab& base, const Eigen::Vector3d& shift_m,
               uint32_t left_seed, double noise_sigma,
               const CameraRealism& realism) {
  Lab lab = base;
  Scene& scene = lab.scene.scene;
  for (Rectangle& r : scene.rectangles) r.centre_in_world += shift_m;
  for (Box& b : scene.boxes) b.world_from_box.translation += shift_m;
  for (Sphere& s : scene.spheres) s.centre_in_world += shift_m;
  for (Cylinder& c : scene.cylinders) c.base_in_world += shift_m;
  lab.left_from_world =
      base.left_from_world * Rigid3d(Eigen::Quaterniond::Identity(), -shift_m);
  SceneRenderOptions render;  // simulate.cc's defaults
  render.noise_sigma = noise_sigma;
  render.realism = realism;
  RenderPair(render, left_seed, left_seed + 1, &lab);
  return lab;
}

// The walls of a lab: the rectangles with at least kMinVisiblePx pixels
// both cameras see, their true planes in the left frame and priors off by
// the corner test's 1 deg and 3 cm.
struct TruthWalls {
  std::vector<int> rects;
  std::vector<cv::Mat> masks;  // TruthVisibleWallMask
  std::vector<Plane> in_left;
  std::vector<PlanePrior> priors;
};

TruthWalls WallsSeenByBothCameras(const Lab& lab) {
  constexpr int kMinVisiblePx = 20000;
  const Rigid3d perturbation = PriorPerturbation();
  const cv::Mat labels = RectangleSeenByBothCameras(lab);
  const Scene& scene = lab.scene.scene;
  TruthWalls out;
  for (size_t r = 0; r < scene.rectangles.size(); ++r) {
    cv::Mat mask = TruthVisibleWallMask(labels, static_cast<int>(r));
    if (cv::countNonZero(mask) < kMinVisiblePx) continue;
    const Rectangle& q = scene.rectangles[r];
    const Plane in_world{q.Normal(), -q.Normal().dot(q.centre_in_world)};
    const Plane in_left = Transform(lab.left_from_world, in_world);
    const Plane prior = Transform(perturbation, in_left);
    PlanePrior p;
    p.name = "rectangles[" + std::to_string(r) + "]";
    p.normal_in_left = prior.normal;
    p.offset_m = prior.offset_m;
    out.priors.push_back(p);
    out.rects.push_back(static_cast<int>(r));
    out.masks.push_back(mask);
    out.in_left.push_back(in_left);
  }
  return out;
}

// A measured wall's error against its truth: the normal's along the true
// normal's tangent basis (a1, a2, deg), the offset at the centroid (mm),
// the reported angle sigma (deg), and the normal's turn about the left
// camera's optical axis (deg; what the extrinsic's roll inherits).
Eigen::Matrix<double, 5, 1> WallErrorFigures(const PlaneMeasurement& m,
                                             const Plane& truth) {
  Eigen::Vector3d t1, t2;
  PlaneTangentBasis(truth.normal, &t1, &t2);
  const Eigen::Vector3d about_z =
      Eigen::Vector3d::UnitZ().cross(truth.normal).normalized();
  Eigen::Matrix<double, 5, 1> e;
  e << t1.dot(m.normal_in_left) * 180 / M_PI,
      t2.dot(m.normal_in_left) * 180 / M_PI,
      1e3 * (truth.normal.dot(m.centroid_in_left) + truth.offset_m),
      m.angle_sigma_rad * 180 / M_PI,
      about_z.dot(m.normal_in_left) * 180 / M_PI;
  return e;
}

// Mean and standard error of each component over the draws.
template <int N>
void PrintMeanAndError(const std::string& what,
                       const std::vector<Eigen::Matrix<double, N, 1>>& v,
                       const char* const names[N]) {
  using Vec = Eigen::Matrix<double, N, 1>;
  Vec mean = Vec::Zero(), m2 = Vec::Zero();
  for (const Vec& e : v) mean += e;
  mean /= v.size();
  for (const Vec& e : v) m2 += (e - mean).cwiseAbs2();
  const Vec se = (m2 / (v.size() - 1) / v.size()).cwiseSqrt();
  std::printf("%s over %zu:", what.c_str(), v.size());
  for (int i = 0; i < N; ++i)
    std::printf(" %s %+.4f (%.4f)", names[i], mean(i), se(i));
  std::printf("\n");
}

// A study, not run by CI (docs/testing.md, "The stereo walls' pixel
// selection"): the photometric walls' error over MMCAL_STUDY_TEXTURES
// texture realisations (default 20; ShiftedLab), sensor noise of
// MMCAL_STUDY_NOISE grey levels (default the lab's 1.5), each wall fitted
// three ways on the same images: on its SGBM region as it is ("before":
// no hole filling, no split at the crease), as MeasureStereoPlanes fits it
// ("now"), and on the pixels the truth says both cameras see ("truth
// mask"). Printed: each fit's normal error along the true normal's tangent
// basis (deg) and offset error (mm), their means with standard errors, and
// the paired differences to "before".
TEST(StereoPlanesLab, DISABLED_PixelSelectionStudy) {
  const char* env_textures = std::getenv("MMCAL_STUDY_TEXTURES");
  const char* env_noise = std::getenv("MMCAL_STUDY_NOISE");
  const int textures = env_textures ? std::atoi(env_textures) : 20;
  ASSERT_GE(textures, 2);
  const char* env_scene = std::getenv("MMCAL_STUDY_SCENE");
  const Lab base = LoadLab(env_scene ? env_scene : "lab_static");
  const char* kVariant[3] = {"before", "now", "truth mask"};
  // errors[variant][wall]: a1, a2 (deg), offset (mm), sigma (deg), roll
  std::vector<std::vector<Eigen::Matrix<double, 5, 1>>> errors[3];
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> shift(-50.0, 50.0);
  for (int k = 0; k < textures; ++k) {
    const Eigen::Vector3d t(shift(rng), shift(rng), shift(rng));
    const Lab lab = ShiftedLab(
        base, t, 100 + 2 * k,
        env_noise ? std::atof(env_noise) : SceneRenderOptions{}.noise_sigma,
        CameraRealism{});
    const TruthWalls walls = WallsSeenByBothCameras(lab);
    if (k == 0) {
      for (size_t w = 0; w < walls.rects.size(); ++w)
        std::printf("wall %zu: %s, %d px seen by both cameras\n", w,
                    walls.priors[w].name.c_str(),
                    cv::countNonZero(walls.masks[w]));
      for (auto& e : errors) e.resize(walls.rects.size());
    }
    ASSERT_EQ(walls.rects.size(), errors[0].size()) << "texture " << k;
    const StereoPlanesOptions options;
    const StereoPlanesResult result =
        MeasureStereoPlanes(lab.rig.stereo, lab.left, lab.right, walls.priors,
                            BallDiscs(lab), options);
    ASSERT_EQ(result.planes.size(), walls.rects.size());
    for (size_t w = 0; w < walls.rects.size(); ++w) {
      const PlaneMeasurement& sgbm = result.stereo_planes[w];
      PhotometricPlaneOptions before = options.photometric;
      before.fill_holes = false;
      const PlaneMeasurement fits[3] = {
          RefinePlanePhotometric(lab.rig.stereo, lab.left, lab.right, sgbm,
                                 sgbm.inlier_mask_left, BallDiscs(lab), before),
          result.planes[w],
          RefinePlanePhotometric(lab.rig.stereo, lab.left, lab.right, sgbm,
                                 walls.masks[w], BallDiscs(lab),
                                 options.photometric)};
      for (int variant = 0; variant < 3; ++variant) {
        const PlaneMeasurement& m = fits[variant];
        ASSERT_TRUE(m.ok) << m.message;
        const auto e = WallErrorFigures(m, walls.in_left[w]);
        std::printf(
            "texture %d %s %s: a1 %+.4f a2 %+.4f deg, offset %+.3f mm "
            "(sigma %.4f deg, %d px)\n",
            k, m.name.c_str(), kVariant[variant], e(0), e(1), e(2), e(3),
            m.num_inliers);
        errors[variant][w].push_back(e);
      }
    }
  }
  const char* const names[5] = {"a1", "a2", "offset", "sigma", "roll"};
  for (size_t w = 0; w < errors[0].size(); ++w) {
    const std::string name = "wall " + std::to_string(w);
    for (int variant = 0; variant < 3; ++variant) {
      PrintMeanAndError<5>(name + " " + kVariant[variant], errors[variant][w],
                           names);
      if (variant == 0) continue;
      std::vector<Eigen::Matrix<double, 5, 1>> diff;
      for (size_t i = 0; i < errors[0][w].size(); ++i)
        diff.push_back(errors[variant][w][i] - errors[0][w][i]);
      PrintMeanAndError<5>(name + " " + kVariant[variant] + " - before", diff,
                           names);
    }
  }
}

// A study, not run by CI: the final walls' bias under the camera realism
// (docs/stereo-planes.md, "Under the camera realism"), MMCAL_STUDY_TEXTURES
// draws (default 12; ShiftedLab, new sensor noise each) for each effect set
// of MMCAL_EFFECTS (comma-separated, as tests/realism_effects.h reads them;
// default "none,all"). Printed per set and wall: the means (standard
// errors) of the normal's error along the true tangent basis, the offset,
// and the turn about the optical axis. MMCAL_STUDY_GAIN_DEGREE and
// MMCAL_STUDY_VIGNETTING_RATIO (0 or 1) set the photometric fit's
// brightness model, MMCAL_STUDY_NATIVE_BLUR its native_blur_sigma_px.
TEST(StereoPlanesLab, DISABLED_RealismBiasStudy) {
  const char* env_textures = std::getenv("MMCAL_STUDY_TEXTURES");
  const int textures = env_textures ? std::atoi(env_textures) : 12;
  ASSERT_GE(textures, 2);
  const std::vector<std::string> sets = EffectSetsFromEnv({"none", "all"});
  const Lab base = LoadLab();
  StereoPlanesOptions options;
  if (const char* v = std::getenv("MMCAL_STUDY_GAIN_DEGREE"))
    options.photometric.gain_field_degree = std::atoi(v);
  if (const char* v = std::getenv("MMCAL_STUDY_VIGNETTING_RATIO"))
    options.photometric.vignetting_ratio = std::atoi(v) != 0;
  if (const char* v = std::getenv("MMCAL_STUDY_NATIVE_BLUR"))
    options.photometric.native_blur_sigma_px = std::atof(v);
  if (const char* v = std::getenv("MMCAL_STUDY_INSTRUMENT_RING"))
    options.photometric.brightness_instrument_ring_px = std::atoi(v);
  const char* const names[5] = {"a1", "a2", "offset", "sigma", "roll"};
  for (const std::string& set : sets) {
    const CameraRealism realism = Effects(set);
    std::vector<std::vector<Eigen::Matrix<double, 5, 1>>> errors;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> shift(-50.0, 50.0);
    for (int k = 0; k < textures; ++k) {
      const Eigen::Vector3d t(shift(rng), shift(rng), shift(rng));
      const Lab lab = ShiftedLab(base, t, 100 + 2 * k,
                                 SceneRenderOptions{}.noise_sigma, realism);
      const TruthWalls walls = WallsSeenByBothCameras(lab);
      const StereoPlanesResult result =
          MeasureStereoPlanes(lab.rig.stereo, lab.left, lab.right, walls.priors,
                              BallDiscs(lab), options);
      if (k == 0) errors.resize(walls.rects.size());
      ASSERT_EQ(walls.rects.size(), errors.size()) << set << " texture " << k;
      for (size_t w = 0; w < walls.rects.size(); ++w) {
        const PlaneMeasurement& m = result.planes[w];
        if (!m.ok) {
          std::printf("%s texture %d wall %zu: %s\n", set.c_str(), k, w,
                      m.message.c_str());
          continue;
        }
        errors[w].push_back(WallErrorFigures(m, walls.in_left[w]));
        const auto& e = errors[w].back();
        std::printf(
            "%s texture %d wall %zu: a1 %+.4f a2 %+.4f deg offset "
            "%+.3f mm roll %+.4f deg gain %.5f\n",
            set.c_str(), k, w, e(0), e(1), e(2), e(4), m.gain);
      }
    }
    for (size_t w = 0; w < errors.size(); ++w) {
      PrintMeanAndError<5>(set + " wall " + std::to_string(w), errors[w],
                           names);
    }
    std::fflush(stdout);
  }
}

}  // namespace
}  // namespace mmcal
