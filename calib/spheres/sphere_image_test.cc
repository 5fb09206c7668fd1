// Unit tests of calib/spheres/sphere_image.h without the scene renderer: sphere
// outlines computed exactly from the cone of tangent rays (SphereOutlinePx)
// for a pinhole and a distorted camera, with seeded noise and outliers; a
// few small images of area-sampled discs drawn here for the detector; and a
// synthetic stereo pair for the matching. Every tolerance is named and
// explained where it is declared.
#include "calib/spheres/sphere_image.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace mmcal {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Exact data: the fits reproduce the truth to the LM's convergence.
constexpr double kExactPx = 1e-6;
constexpr double kExactRad = 1e-9;
constexpr double kExactM = 1e-7;

CameraIntrinsics Pinhole() {
  CameraIntrinsics c;
  c.width = 1280;
  c.height = 720;
  c.params = {800.0, 800.0, 639.5, 359.5, 0.0, 0.0, 0.0, 0.0, 0.0};
  return c;
}

// The lens of configs/rig_paper.yaml's left camera.
CameraIntrinsics Distorted() {
  CameraIntrinsics c;
  c.width = 1280;
  c.height = 720;
  c.params = {755.7, 749.4, 671.3, 279.4, -0.25, 0.05, 0.0008, -0.0011, 0.0};
  return c;
}

// Pinhole() on a 240 x 200 image (principal point at its centre): one
// drawn ball's neighbourhood.
CameraIntrinsics SmallPinhole() {
  CameraIntrinsics cam = Pinhole();
  cam.width = 240;
  cam.height = 200;
  cam.params[2] = 119.5;
  cam.params[3] = 99.5;
  return cam;
}

// The centre image point's error of the one ball DetectSpheres should find
// (1e9 px when it finds none; the count is asserted).
Eigen::Vector2d OnlyBallCentreError(const cv::Mat& image,
                                    const CameraIntrinsics& cam,
                                    const SphereImageOptions& o,
                                    const Eigen::Vector2d& truth,
                                    SphereEdgeModel* model = nullptr) {
  const SphereDetectionResult res = DetectSpheres(image, cam, o);
  EXPECT_EQ(res.detections.size(), 1u);
  if (res.detections.empty()) return Eigen::Vector2d(1e9, 1e9);
  if (model != nullptr) *model = res.detections[0].fit.edge_model;
  return Eigen::Vector2d(res.detections[0].fit.centre_px - truth);
}

// The centre (camera frame) of a sphere of `radius_m` at `distance_m` along
// the ray through pixel `uv`.
Eigen::Vector3d CentreThroughPixel(const CameraIntrinsics& cam,
                                   const Eigen::Vector2d& uv,
                                   double distance_m) {
  const auto x = cam.Unproject(uv);
  EXPECT_TRUE(x.has_value());
  return distance_m * Eigen::Vector3d(x->x(), x->y(), 1.0).normalized();
}

std::vector<Eigen::Vector2d> NoisyOutline(const CameraIntrinsics& cam,
                                          const Eigen::Vector3d& centre,
                                          double radius_m, int n,
                                          double sigma_px, uint64_t seed) {
  std::vector<Eigen::Vector2d> pts =
      SphereOutlinePx(cam, SphereConeW(centre, radius_m), n);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma_px);
  for (auto& p : pts) p += Eigen::Vector2d(noise(rng), noise(rng));
  return pts;
}

SphereImageOptions FitOptions(double radius_m) {
  SphereImageOptions o;
  o.radius_m = radius_m;
  o.min_radius_px = 3.0;
  o.max_radius_px = 500.0;
  return o;
}

TEST(SphereCone, WGivesCentreDirectionAndHalfAngle) {
  const Eigen::Vector3d centre(0.3, -0.2, 1.7);
  const double r = 0.02;
  SphereImageFit fit;
  fit.w = SphereConeW(centre, r);
  // Round-off of a few operations on metre-sized numbers.
  constexpr double kRoundOffM = 1e-12;
  EXPECT_NEAR((fit.CentreForRadius(r) - centre).norm(), 0.0, kRoundOffM);
  EXPECT_NEAR(std::acos(1.0 / fit.w.norm()), std::asin(r / centre.norm()),
              1e-12);
  EXPECT_NEAR(fit.w.normalized().cross(centre.normalized()).norm(), 0.0, 1e-15);
}

TEST(SphereCone, OutlineRaysAreTangentToTheSphere) {
  const CameraIntrinsics cam = Distorted();
  const Eigen::Vector3d centre = CentreThroughPixel(cam, {1150, 620}, 1.2);
  const double r = 0.05;
  const auto outline = SphereOutlinePx(cam, SphereConeW(centre, r), 90);
  ASSERT_EQ(outline.size(), 90u);
  const double half_angle = std::asin(r / centre.norm());
  for (const auto& p : outline) {
    const auto x = cam.Unproject(p);
    ASSERT_TRUE(x.has_value());
    const Eigen::Vector3d ray =
        Eigen::Vector3d(x->x(), x->y(), 1.0).normalized();
    EXPECT_NEAR(std::acos(ray.dot(centre.normalized())), half_angle, 1e-9);
  }
}

TEST(FitSphereImage, NoiseFreePinholeAndDistortedRecoverTheCentre) {
  for (const CameraIntrinsics& cam : {Pinhole(), Distorted()}) {
    const Eigen::Vector3d centre = CentreThroughPixel(cam, {1100, 600}, 1.5);
    const double r = 0.04;
    const auto pts = NoisyOutline(cam, centre, r, 120, 0.0, 1);
    const SphereImageFit fit = FitSphereImage(pts, cam, FitOptions(r));
    ASSERT_TRUE(fit.usable) << fit.message;
    EXPECT_EQ(fit.num_inliers, 120);
    EXPECT_NEAR((fit.centre_px - *cam.Project(centre)).norm(), 0.0, kExactPx);
    // The angle by its sine: acos near 1 resolves only ~1.5e-8 rad.
    EXPECT_NEAR(fit.direction_in_cam.cross(centre.normalized()).norm(), 0.0,
                kExactRad);
    EXPECT_NEAR(fit.half_angle_rad, std::asin(r / centre.norm()), kExactRad);
    ASSERT_TRUE(fit.centre_in_cam.has_value());
    EXPECT_NEAR((*fit.centre_in_cam - centre).norm(), 0.0, kExactM);
    EXPECT_LT(fit.cone_rms_px, 1e-6);
  }
}

// A sphere 30 deg off the axis of a pinhole camera with a half-angle of
// 0.15 rad: its outline is an ellipse whose major axis runs radially from
// tan(alpha - theta) to tan(alpha + theta), so the ellipse's centre lies at
// f (tan(alpha + theta) + tan(alpha - theta)) / 2 from the principal
// point, 14.17 px beyond the sphere centre's image at f tan(alpha).
TEST(FitSphereImage, EllipseCentreIsNotTheProjectedSphereCentre) {
  const CameraIntrinsics cam = Pinhole();
  const double alpha = 30.0 * kPi / 180.0, theta = 0.15, f = cam.fx();
  const double distance = 2.0, r = distance * std::sin(theta);
  const Eigen::Vector3d centre =
      distance * Eigen::Vector3d(std::sin(alpha), 0.0, std::cos(alpha));
  const auto pts = NoisyOutline(cam, centre, r, 200, 0.0, 1);
  const SphereImageFit fit = FitSphereImage(pts, cam, FitOptions(r));
  ASSERT_TRUE(fit.usable) << fit.message;
  const Eigen::Vector2d projected = *cam.Project(centre);
  const double ellipse_u =
      cam.cx() + f * 0.5 * (std::tan(alpha + theta) + std::tan(alpha - theta));
  // The recovered centre image point is the projection of the centre ...
  EXPECT_NEAR((fit.centre_px - projected).norm(), 0.0, kExactPx);
  // ... the ellipse's centre is where the closed form puts it ...
  EXPECT_NEAR(fit.ellipse_centre_px.x(), ellipse_u, kExactPx);
  EXPECT_NEAR(fit.ellipse_centre_px.y(), cam.cy(), kExactPx);
  EXPECT_NEAR(fit.ellipse_undistorted.semi_major_px,
              f * 0.5 * (std::tan(alpha + theta) - std::tan(alpha - theta)),
              kExactPx);
  // ... and the two differ by the 14.17 px of the closed form
  // (800 * (0.59500 - 0.57735)).
  constexpr double kExpectedOffsetPx = 14.175;
  constexpr double kOffsetTolerancePx = 0.01;
  EXPECT_NEAR(fit.ellipse_centre_px.x() - projected.x(), kExpectedOffsetPx,
              kOffsetTolerancePx);
  EXPECT_NEAR(fit.cone_asymmetry, 0.0, 1e-8);
}

// A lab ball (20 mm at 1.7 m, ~9 px) near the corner of the distorted
// camera, edge points with 0.1 px noise. The centre's image point is
// determined to sigma ~ 0.1 px * sqrt(2 / N) ~ 0.02 px; its depth only to
// ~0.3 % (the radius of a 9 px outline to ~0.015 px).
TEST(FitSphereImage, NoisySmallBallNearTheCornerOfADistortedLens) {
  const CameraIntrinsics cam = Distorted();
  const double r = 0.02;
  const Eigen::Vector3d centre = CentreThroughPixel(cam, {1180, 640}, 1.7);
  constexpr double kNoisePx = 0.1;
  const auto pts = NoisyOutline(cam, centre, r, 60, kNoisePx, 7);
  const SphereImageFit fit = FitSphereImage(pts, cam, FitOptions(r));
  ASSERT_TRUE(fit.usable) << fit.message;
  const Eigen::Vector2d err = fit.centre_px - *cam.Project(centre);
  constexpr double kCentreTolerancePx = 0.06;  // 3 sigma
  EXPECT_LT(err.norm(), kCentreTolerancePx);
  // Within 3.5 reported sigma per axis (the sigma is from the residuals).
  const Eigen::Vector2d sigma = fit.CentreSigmaPx();
  EXPECT_LT(std::abs(err.x()), 3.5 * sigma.x());
  EXPECT_LT(std::abs(err.y()), 3.5 * sigma.y());
  constexpr double kDirectionToleranceRad = 0.06 / 700.0;
  EXPECT_LT(
      std::acos(std::min(1.0, fit.direction_in_cam.dot(centre.normalized()))),
      kDirectionToleranceRad);
  ASSERT_TRUE(fit.centre_in_cam.has_value());
  constexpr double kCentreToleranceM = 0.010;  // ~2 sigma of the depth
  EXPECT_LT((*fit.centre_in_cam - centre).norm(), kCentreToleranceM);
  EXPECT_NEAR(fit.cone_rms_px, kNoisePx, 0.3 * kNoisePx);
}

// The distortion must be undone before the conic is fitted: a 60 px ball in
// the corner of the distorted lens, fitted as if the lens were a pinhole,
// misplaces its centre by over a pixel, and the best ellipse through the
// noise-free outline misses it by 0.03 px RMS (measured 0.034): the outline
// is no conic; with the lens the fit is exact.
TEST(FitSphereImage, DistortedOutlineIsNotAConic) {
  const CameraIntrinsics cam = Distorted();
  CameraIntrinsics no_lens = cam;
  for (int k = 4; k < 9; ++k) no_lens.params[k] = 0.0;
  const double r = 0.1;
  const Eigen::Vector3d centre = CentreThroughPixel(cam, {1150, 600}, 1.25);
  const auto pts = NoisyOutline(cam, centre, r, 200, 0.0, 1);
  const Eigen::Vector2d truth = *cam.Project(centre);
  SphereImageOptions o = FitOptions(r);
  o.inlier_threshold_px = 20.0;  // keep every point for the naive fit
  o.min_inlier_threshold_px = 20.0;
  o.max_rms_px = 50.0;
  const SphereImageFit naive = FitSphereImage(pts, no_lens, o);
  const SphereImageFit right = FitSphereImage(pts, cam, o);
  ASSERT_TRUE(naive.usable) << naive.message;
  ASSERT_TRUE(right.usable) << right.message;
  constexpr double kNaiveErrorAtLeastPx = 1.0;
  EXPECT_GT((naive.centre_px - truth).norm(), kNaiveErrorAtLeastPx);
  constexpr double kNaiveEllipseRmsAtLeastPx = 0.02;
  EXPECT_GT(naive.ellipse_rms_px, kNaiveEllipseRmsAtLeastPx);
  EXPECT_LT(right.ellipse_rms_px, kExactPx);
  EXPECT_NEAR((right.centre_px - truth).norm(), 0.0, kExactPx);
}

// 20 % of the edge points are outliers: half scattered over an annulus
// 0.5 to 1.5 radii (away from the outline), half on a straight segment
// crossing the lower part of the outline, like a chair's seat edge.
TEST(FitSphereImage, RobustToTwentyPercentOutliers) {
  const CameraIntrinsics cam = Distorted();
  const double r = 0.05;
  const Eigen::Vector3d centre = CentreThroughPixel(cam, {400, 200}, 1.4);
  const Eigen::Vector2d c_px = *cam.Project(centre);
  constexpr int kInliers = 200, kOutliers = 50;  // 20 % of 250
  constexpr double kNoisePx = 0.15;
  std::vector<Eigen::Vector2d> pts =
      NoisyOutline(cam, centre, r, kInliers, kNoisePx, 3);
  const double radius_px = std::tan(std::asin(r / centre.norm())) * 750.0;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int k = 0; k < kOutliers / 2; ++k) {
    double rho;
    do {
      rho = radius_px * (0.5 + unit(rng));
    } while (std::abs(rho - radius_px) < 3.0);
    const double a = 2 * kPi * unit(rng);
    pts.push_back(c_px + rho * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  for (int k = 0; k < kOutliers / 2; ++k) {
    const double x = (unit(rng) - 0.5) * 1.6 * radius_px;
    pts.push_back(c_px + Eigen::Vector2d(x, 0.7 * radius_px + 0.1 * x));
  }
  // Shuffle so the outliers are not a block.
  std::vector<int> order(pts.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<Eigen::Vector2d> shuffled;
  for (int i : order) shuffled.push_back(pts[i]);
  const SphereImageFit fit = FitSphereImage(shuffled, cam, FitOptions(r));
  ASSERT_TRUE(fit.usable) << fit.message;
  constexpr double kCentreTolerancePx = 0.05;  // ~3 sigma of 200 points
  EXPECT_LT((fit.centre_px - c_px).norm(), kCentreTolerancePx);
  int true_kept = 0, outliers_kept = 0;
  for (size_t k = 0; k < order.size(); ++k) {
    if (!fit.inlier[k]) continue;
    if (order[k] < kInliers) {
      ++true_kept;
    } else {
      // An outlier may fall on the outline by chance (the segment crosses
      // it): those within the gate are harmless.
      ++outliers_kept;
      EXPECT_LT(std::abs(fit.residual_px[k]), 1.0);
    }
  }
  constexpr double kKeptShare = 0.97;  // a 3-sigma gate keeps 99.7 %
  EXPECT_GE(true_kept, kKeptShare * kInliers);
  EXPECT_LE(outliers_kept, 4);
  EXPECT_LT((*fit.centre_in_cam - centre).norm(), 0.005);
}

// The reported 1-sigma of the centre's image point agrees with the scatter
// over 100 seeds (first-order propagation from the residuals): the RMS of
// error / sigma per axis lies within [0.75, 1.3] (a chi-square band for 100
// samples is +-0.14 at 95 %, plus the sigma's own estimation noise).
TEST(FitSphereImage, ReportedSigmaMatchesTheScatter) {
  const CameraIntrinsics cam = Distorted();
  const double r = 0.03;
  const Eigen::Vector3d centre = CentreThroughPixel(cam, {900, 450}, 1.5);
  const Eigen::Vector2d truth = *cam.Project(centre);
  constexpr int kTrials = 100;
  Eigen::Vector2d sum_sq = Eigen::Vector2d::Zero();
  double depth_sum_sq = 0.0;
  for (int t = 0; t < kTrials; ++t) {
    const auto pts = NoisyOutline(cam, centre, r, 80, 0.2, 100 + t);
    const SphereImageFit fit = FitSphereImage(pts, cam, FitOptions(r));
    ASSERT_TRUE(fit.usable) << fit.message;
    const Eigen::Vector2d z =
        (fit.centre_px - truth).cwiseQuotient(fit.CentreSigmaPx());
    sum_sq += z.cwiseProduct(z);
    const Eigen::Vector3d e3 = *fit.centre_in_cam - centre;
    depth_sum_sq += e3.dot(fit.centre_covariance_m2.inverse() * e3) / 3.0;
  }
  const Eigen::Vector2d rms = (sum_sq / kTrials).cwiseSqrt();
  EXPECT_GT(rms.x(), 0.75);
  EXPECT_LT(rms.x(), 1.3);
  EXPECT_GT(rms.y(), 0.75);
  EXPECT_LT(rms.y(), 1.3);
  const double rms3 = std::sqrt(depth_sum_sq / kTrials);
  EXPECT_GT(rms3, 0.75);
  EXPECT_LT(rms3, 1.3);
}

TEST(FitSphereImage, UnknownRadiusGivesDirectionAndHalfAngleOnly) {
  const CameraIntrinsics cam = Distorted();
  const Eigen::Vector3d centre = CentreThroughPixel(cam, {300, 500}, 2.0);
  const double r = 0.1;
  const auto pts = NoisyOutline(cam, centre, r, 100, 0.0, 1);
  const SphereImageFit fit = FitSphereImage(pts, cam, FitOptions(0.0));
  ASSERT_TRUE(fit.usable) << fit.message;
  EXPECT_FALSE(fit.centre_in_cam.has_value());
  EXPECT_NEAR(fit.half_angle_rad, std::asin(r / centre.norm()), kExactRad);
  EXPECT_NEAR((fit.CentreForRadius(r) - centre).norm(), 0.0, kExactM);
  EXPECT_GT(fit.half_angle_sigma_rad, 0.0);
}

TEST(FitSphereImage, PointsThatAreNoSphereAreRefusedWithAReason) {
  const CameraIntrinsics cam = Pinhole();
  // Too few points.
  const SphereImageFit few =
      FitSphereImage({{100, 100}, {110, 100}, {105, 108}}, cam, FitOptions(0));
  EXPECT_FALSE(few.usable);
  EXPECT_NE(few.message.find("too few"), std::string::npos) << few.message;
  // Points on a line: no ellipse.
  std::vector<Eigen::Vector2d> line;
  for (int k = 0; k < 50; ++k) line.emplace_back(100 + k, 200 + 0.5 * k);
  const SphereImageFit on_line = FitSphereImage(line, cam, FitOptions(0));
  EXPECT_FALSE(on_line.usable);
  EXPECT_FALSE(on_line.message.empty());
  // A 3:1 ellipse is far from any sphere image near the image centre.
  std::vector<Eigen::Vector2d> flat;
  for (int k = 0; k < 100; ++k) {
    const double a = 2 * kPi * k / 100;
    flat.emplace_back(640 + 60 * std::cos(a), 360 + 20 * std::sin(a));
  }
  const SphereImageFit ellipse = FitSphereImage(flat, cam, FitOptions(0));
  EXPECT_FALSE(ellipse.usable);
  EXPECT_FALSE(ellipse.message.empty());
}

TEST(RefineSphereImage, ConvergesFromANearbyCone) {
  const CameraIntrinsics cam = Distorted();
  const double r = 0.02;
  const Eigen::Vector3d centre = CentreThroughPixel(cam, {700, 300}, 1.6);
  const auto pts = NoisyOutline(cam, centre, r, 60, 0.0, 1);
  const Eigen::Vector3d w_start =
      SphereConeW(centre + Eigen::Vector3d(0.002, -0.001, 0.03), r);
  const SphereImageFit fit =
      RefineSphereImage(pts, cam, w_start, FitOptions(r));
  ASSERT_TRUE(fit.usable) << fit.message;
  EXPECT_NEAR((*fit.centre_in_cam - centre).norm(), 0.0, kExactM);
}

// --- Detection on drawn images ---------------------------------------------

// Draws a sphere (flat colour) into `image` by area sampling: each pixel is
// the mean of ss x ss sub-pixel samples whose rays (through the lens) are
// tested against the sphere cone. Only the sphere's neighbourhood is
// sampled.
void DrawSphere(cv::Mat* image, const CameraIntrinsics& cam,
                const Eigen::Vector3d& centre, double radius_m,
                const cv::Vec3d& bgr, int ss) {
  const Eigen::Vector3d w = SphereConeW(centre, radius_m);
  const Eigen::Vector2d c = *cam.Project(centre);
  const double reach =
      std::tan(std::asin(radius_m / centre.norm())) * cam.fx() * 1.3 + 4;
  const double fold = FoldRadius(cam);
  for (int v = std::max(0, int(c.y() - reach));
       v <= std::min(image->rows - 1, int(c.y() + reach)); ++v) {
    for (int u = std::max(0, int(c.x() - reach));
         u <= std::min(image->cols - 1, int(c.x() + reach)); ++u) {
      int in = 0;
      for (int a = 0; a < ss; ++a) {
        for (int b = 0; b < ss; ++b) {
          const Eigen::Vector2d p(u - 0.5 + (a + 0.5) / ss,
                                  v - 0.5 + (b + 0.5) / ss);
          const auto x = cam.Unproject(p, fold);
          if (!x) continue;
          const Eigen::Vector3d ray(x->x(), x->y(), 1.0);
          const double wx = w.dot(ray);
          if (wx * wx > ray.squaredNorm()) ++in;
        }
      }
      const double share = double(in) / (ss * ss);
      cv::Vec3b& px = image->at<cv::Vec3b>(v, u);
      for (int k = 0; k < 3; ++k) {
        px[k] =
            cv::saturate_cast<uint8_t>((1 - share) * px[k] + share * bgr[k]);
      }
    }
  }
}

void AddNoise(cv::Mat* image, double sigma, uint64_t seed) {
  cv::Mat noise(image->size(), CV_32FC3);
  cv::theRNG().state = seed;
  cv::randn(noise, 0.0, sigma);
  cv::Mat f;
  image->convertTo(f, CV_32FC3);
  f += noise;
  f.convertTo(*image, CV_8UC3);
}

SphereImageOptions DiscOptions(double radius_m) {
  SphereImageOptions o;
  SphereCue orange;
  orange.name = "orange";
  orange.hue_min_deg = 10;
  orange.hue_max_deg = 45;
  orange.saturation_min = 0.5;
  SphereCue white;
  white.name = "white";
  white.saturation_max = 0.1;
  white.value_min = 0.7;
  o.cues = {orange, white};
  o.min_radius_px = 4;
  o.max_radius_px = 60;
  o.radius_m = radius_m;
  return o;
}

// An orange and a white ball (radius 20 mm at 1.2 and 1.5 m, ~12 and 10 px)
// on a grey background, area-sampled 8 x 8, noise 1.5 grey levels, seen by
// the distorted lens (one of them near the corner). Both are found with
// their cue, centres within 0.05 px (uniform discs: no shading bias), and
// with the curvature correction the radius is right to 0.03 px (measured
// 0.021 px on the worse one).
TEST(DetectSpheres, FindsDrawnBallsOfTwoCues) {
  const CameraIntrinsics cam = Distorted();
  cv::Mat image(cam.height, cam.width, CV_8UC3, cv::Scalar(100, 100, 100));
  const double r = 0.02;
  const Eigen::Vector3d orange = CentreThroughPixel(cam, {1150, 620}, 1.2);
  const Eigen::Vector3d white = CentreThroughPixel(cam, {500, 250}, 1.5);
  DrawSphere(&image, cam, orange, r, {20, 110, 240}, 8);
  DrawSphere(&image, cam, white, r, {235, 240, 240}, 8);
  AddNoise(&image, 1.5, 5);
  const SphereDetectionResult res = DetectSpheres(image, cam, DiscOptions(r));
  ASSERT_EQ(res.detections.size(), 2u);
  // Sorted by u: the white one first.
  const SphereDetection& dw = res.detections[0];
  const SphereDetection& dorange = res.detections[1];
  EXPECT_EQ(dw.cue_name, "white");
  EXPECT_EQ(dorange.cue_name, "orange");
  constexpr double kDrawnCentreTolerancePx = 0.05;
  constexpr double kDrawnRadiusTolerancePx = 0.03;
  for (const auto& [d, c] :
       {std::pair{&dw, white}, std::pair{&dorange, orange}}) {
    EXPECT_LT((d->fit.centre_px - *cam.Project(c)).norm(),
              kDrawnCentreTolerancePx);
    const double true_theta = std::asin(r / c.norm());
    // Radius in px at the sphere's position ~ f * dtheta.
    EXPECT_LT(std::abs(d->fit.half_angle_rad - true_theta) * cam.fx(),
              kDrawnRadiusTolerancePx);
    EXPECT_LT(d->fit.cone_rms_px, 0.3);
  }
}

// Without the correction the gradient maximum of the blurred outline lies
// inside the true outline by ~sigma^2 / (2 R): on a 9 px ball the radius
// comes out ~0.06 px short; corrected, it is right to 0.03 px (measured
// 0.024 px).
TEST(DetectSpheres, CurvatureCorrectionRemovesTheRadiusBias) {
  const CameraIntrinsics cam = SmallPinhole();
  cv::Mat image(cam.height, cam.width, CV_8UC3, cv::Scalar(100, 100, 100));
  const double r = 0.02;
  const Eigen::Vector3d c(0.013, -0.007, 1.78);  // ~9 px
  DrawSphere(&image, cam, c, r, {20, 110, 240}, 16);
  AddNoise(&image, 1.0, 9);
  SphereImageOptions o = DiscOptions(r);
  const double true_px = std::tan(std::asin(r / c.norm())) * cam.fx();
  auto radius_error = [&](bool correct) {
    o.curvature_correction = correct;
    const SphereDetectionResult res = DetectSpheres(image, cam, o);
    EXPECT_EQ(res.detections.size(), 1u);
    if (res.detections.empty()) return 1e9;
    return std::tan(res.detections[0].fit.half_angle_rad) * cam.fx() - true_px;
  };
  const double corrected = radius_error(true);
  const double uncorrected = radius_error(false);
  constexpr double kCorrectedTolerancePx = 0.03;
  constexpr double kUncorrectedBiasAtLeastPx = 0.04;
  EXPECT_LT(std::abs(corrected), kCorrectedTolerancePx);
  EXPECT_LT(uncorrected, -kUncorrectedBiasAtLeastPx);
}

// Draws a Lambertian ball (albedo bgr, ambient + diffuse share, light
// direction towards the light in the camera frame) by area sampling: each
// sample ray inside the cone is intersected with the sphere for its normal.
void DrawShadedSphere(cv::Mat* image, const CameraIntrinsics& cam,
                      const Eigen::Vector3d& centre, double radius_m,
                      const cv::Vec3d& bgr, const Eigen::Vector3d& light,
                      double ambient, int ss) {
  const Eigen::Vector2d c = *cam.Project(centre);
  const double reach =
      std::tan(std::asin(radius_m / centre.norm())) * cam.fx() * 1.3 + 4;
  const Eigen::Vector3d l = light.normalized();
  for (int v = std::max(0, int(c.y() - reach));
       v <= std::min(image->rows - 1, int(c.y() + reach)); ++v) {
    for (int u = std::max(0, int(c.x() - reach));
         u <= std::min(image->cols - 1, int(c.x() + reach)); ++u) {
      cv::Vec3d sum(0, 0, 0);
      int in = 0;
      for (int a = 0; a < ss; ++a) {
        for (int b = 0; b < ss; ++b) {
          const Eigen::Vector2d p(u - 0.5 + (a + 0.5) / ss,
                                  v - 0.5 + (b + 0.5) / ss);
          const auto x = cam.Unproject(p);
          if (!x) continue;
          const Eigen::Vector3d d =
              Eigen::Vector3d(x->x(), x->y(), 1.0).normalized();
          const double dc = d.dot(centre);
          const double disc =
              dc * dc - centre.squaredNorm() + radius_m * radius_m;
          if (disc <= 0.0) continue;
          const Eigen::Vector3d n =
              ((dc - std::sqrt(disc)) * d - centre) / radius_m;
          const double shade =
              ambient + (1.0 - ambient) * std::max(0.0, n.dot(l));
          sum += shade * bgr;
          ++in;
        }
      }
      const double share = double(in) / (ss * ss);
      cv::Vec3b& px = image->at<cv::Vec3b>(v, u);
      for (int k = 0; k < 3; ++k) {
        px[k] = cv::saturate_cast<uint8_t>((1 - share) * px[k] +
                                           sum[k] / (ss * ss));
      }
    }
  }
}

// A ball lit from above and to the side (as the lab's light) is brighter
// towards its upper limb: the gradient maximum there moves outward by
// ~S^2 s / J (S the blur, s the brightness slope inside the edge, J the
// jump), which pulls the centre towards the light: measured 0.08 px
// uncorrected, 0.016 px corrected (seed 13).
TEST(DetectSpheres, ShadingCorrectionRemovesTheLitLimbBias) {
  const CameraIntrinsics cam = SmallPinhole();
  cv::Mat image(cam.height, cam.width, CV_8UC3, cv::Scalar(60, 60, 60));
  const double r = 0.02;
  const Eigen::Vector3d c(0.011, -0.006, 1.7);  // ~9.4 px
  // Towards the light: up (-y) and a little towards the camera (-z).
  DrawShadedSphere(&image, cam, c, r, {20, 115, 255}, {0.3, -0.95, -0.07}, 0.3,
                   8);
  AddNoise(&image, 1.5, 13);
  SphereImageOptions o = DiscOptions(r);
  o.cues = PingPongBallCues();
  o.edge_unmixing = false;  // unmixed points are not shading-corrected
  const Eigen::Vector2d truth = *cam.Project(c);
  auto centre_error = [&](bool correct) {
    o.shading_correction = correct;
    return OnlyBallCentreError(image, cam, o, truth);
  };
  const Eigen::Vector2d corrected = centre_error(true);
  const Eigen::Vector2d uncorrected = centre_error(false);
  std::printf(
      "shaded ball: centre error corrected (%.3f, %.3f) px, "
      "uncorrected (%.3f, %.3f) px\n",
      corrected.x(), corrected.y(), uncorrected.x(), uncorrected.y());
  constexpr double kCorrectedTolerancePx = 0.03;
  constexpr double kUncorrectedBiasAtLeastPx = 0.04;
  EXPECT_LT(corrected.norm(), kCorrectedTolerancePx);
  EXPECT_GT(uncorrected.norm(), kUncorrectedBiasAtLeastPx);
}

// A white ball in front of a beige wall, lit from above and behind the
// camera, casting its shadow on the wall below it (as the 40 mm balls of
// configs/scenes/lab_wide.yaml): its lower limb, in its own shade, meets the
// shadow with almost no intensity step, and the strongest gradient on those
// rays is the shading's edge inside the ball or the shadow's edge beside it.
// The colour test (SphereImageOptions::edge_colour_check) keeps only peaks
// with the cue's chromaticity inside and another outside, and unmixing
// places them (edge_unmixing). Measured (seed 17): 2.49 px with the test
// off, 0.045 px with it on (0.39 px with the colour test and unmixing off:
// the peaks of a shaded limb against its shadow are biased,
// docs/sphere-detection-image.md, "Shadows").
TEST(DetectSpheres, ColourTestRemovesTheShadowedLimbBias) {
  const CameraIntrinsics cam = SmallPinhole();
  // The mean of lab_wide's plaster (rgb 0.88 0.85 0.78 and 0.50 0.46 0.40).
  const cv::Vec3d wall_bgr(0.59 * 255, 0.655 * 255, 0.69 * 255);
  const double ambient = 0.3;
  cv::Mat image(cam.height, cam.width, CV_8UC3,
                cv::Scalar(wall_bgr * (ambient + 0.6)));
  const double r = 0.04;
  const Eigen::Vector3d c(0.012, -0.004, 2.5);  // ~12 px
  // The shadow: the ball's disc moved down and right by 0.6 radius on the
  // wall, lit by the ambient share only.
  const Eigen::Vector3d shadow_centre =
      c + Eigen::Vector3d(0.6 * r, 0.6 * r, 0.05);
  DrawSphere(&image, cam, shadow_centre, r, wall_bgr * ambient, 8);
  // Towards the light: up (-y) and towards the camera (-z).
  DrawShadedSphere(&image, cam, c, r, {0.94 * 255, 0.96 * 255, 0.96 * 255},
                   {-0.4, -0.6, -0.7}, ambient, 8);
  AddNoise(&image, 1.5, 17);
  SphereImageOptions o = PingPongBallOptions(r);
  const Eigen::Vector2d truth = *cam.Project(c);
  auto centre_error = [&](bool colour_check) {
    o.edge_colour_check = colour_check;
    SphereEdgeModel model;
    const Eigen::Vector2d e = OnlyBallCentreError(image, cam, o, truth, &model);
    EXPECT_EQ(model != SphereEdgeModel::kIntensity, colour_check);
    return e;
  };
  const Eigen::Vector2d checked = centre_error(true);
  const Eigen::Vector2d unchecked = centre_error(false);
  std::printf(
      "shadowed ball: centre error with the colour test (%.3f, %.3f) px, "
      "without (%.3f, %.3f) px\n",
      checked.x(), checked.y(), unchecked.x(), unchecked.y());
  constexpr double kCheckedTolerancePx = 0.1;
  constexpr double kUncheckedBiasAtLeastPx = 1.0;
  EXPECT_LT(checked.norm(), kCheckedTolerancePx);
  EXPECT_GT(unchecked.norm(), kUncheckedBiasAtLeastPx);
}

// The colour test needs a colour that tells the ball from its
// surroundings: a white ball on a white wall fails it on every ray, and the
// fit falls back to the intensity edges (edge_model kIntensity).
TEST(DetectSpheres, ColourTestFallsBackOnSurroundingsOfTheBallsColour) {
  const CameraIntrinsics cam = SmallPinhole();
  cv::Mat image(cam.height, cam.width, CV_8UC3, cv::Scalar(120, 120, 120));
  const double r = 0.02;
  const Eigen::Vector3d c(0.0, 0.0, 1.5);
  DrawSphere(&image, cam, c, r, {235, 235, 235}, 8);
  AddNoise(&image, 1.5, 19);
  SphereImageOptions o = PingPongBallOptions(r);
  o.cues[1].value_min = 0.7;  // the white cue by brightness: the wall is grey
  const SphereDetectionResult res = DetectSpheres(image, cam, o);
  ASSERT_EQ(res.detections.size(), 1u);
  EXPECT_EQ(res.detections[0].fit.edge_model, SphereEdgeModel::kIntensity);
  constexpr double kTolerancePx = 0.05;  // a uniform disc: no shading bias
  EXPECT_LT((res.detections[0].fit.centre_px - *cam.Project(c)).norm(),
            kTolerancePx);
}

// Lambertian balls lit from near the camera darken towards their limbs as
// sqrt(2 d / R), which moves the gradient's peak inside the outline: balls
// of 20 and 40 mm at 2.5 m (6 and 12 px), five light directions (from the
// side to straight from the camera), a dark and a light grey background,
// no shadow, noise 1.5 grey levels (seed 17). Orange balls are unmixed:
// measured centre errors RMS 0.027 px, up to 0.10 px, depth RMS 17 mm,
// against RMS 0.24 px, up to 0.87 px and 113 mm on the gradient's peaks.
// White balls on grey are too close to it in colour to unmix (sine ~0.04)
// and keep the peaks' bias (RMS 0.34 px, up to 0.70 px, depth RMS 205 mm):
// the known limit, asserted as the fallback taken.
TEST(DetectSpheres, UnmixingRemovesTheLimbDarkeningBias) {
  const CameraIntrinsics cam = SmallPinhole();
  const Eigen::Vector3d c(0.012, -0.004, 2.5);
  const std::vector<Eigen::Vector3d> lights = {{0.3, -0.95, -0.07},
                                               {0, -0.6, -0.8},
                                               {0.2, -0.3, -0.93},
                                               {0, 0, -1},
                                               {0, -0.9, 0.3}};
  struct Errors {
    double centre_rms = 0, centre_max = 0, depth_rms = 0;
    SphereEdgeModel model = SphereEdgeModel::kIntensity;
  };
  auto errors = [&](const cv::Vec3d& albedo, bool unmix) {
    Errors out;
    double c2 = 0, d2 = 0;
    int n = 0;
    for (const double r : {0.04, 0.02}) {
      for (const Eigen::Vector3d& l : lights) {
        for (const int bg : {60, 140}) {
          cv::Mat image(cam.height, cam.width, CV_8UC3,
                        cv::Scalar(bg, bg * 1.05, bg * 1.1));
          DrawShadedSphere(&image, cam, c, r, albedo, l, 0.3, 8);
          AddNoise(&image, 1.5, 17);
          SphereImageOptions o = PingPongBallOptions(r);
          o.edge_unmixing = unmix;
          const SphereDetectionResult res = DetectSpheres(image, cam, o);
          EXPECT_EQ(res.detections.size(), 1u);
          if (res.detections.empty()) continue;
          const SphereImageFit& f = res.detections[0].fit;
          const double e = (f.centre_px - *cam.Project(c)).norm();
          c2 += e * e;
          out.centre_max = std::max(out.centre_max, e);
          if (f.centre_in_cam) {
            const double d = f.centre_in_cam->norm() - c.norm();
            d2 += d * d;
          }
          out.model = f.edge_model;
          ++n;
        }
      }
    }
    out.centre_rms = std::sqrt(c2 / std::max(1, n));
    out.depth_rms = std::sqrt(d2 / std::max(1, n));
    return out;
  };
  const cv::Vec3d orange(0.05 * 255, 0.45 * 255, 255);
  const cv::Vec3d white(0.94 * 255, 0.96 * 255, 0.96 * 255);
  const Errors orange_on = errors(orange, true);
  const Errors orange_off = errors(orange, false);
  const Errors white_on = errors(white, true);
  std::printf(
      "limb darkening, orange: unmixed centre RMS %.3f px (max %.3f), depth "
      "RMS %.1f mm; gradient peaks %.3f px (max %.3f), %.1f mm; white (%s): "
      "%.3f px (max %.3f), %.1f mm\n",
      orange_on.centre_rms, orange_on.centre_max, 1e3 * orange_on.depth_rms,
      orange_off.centre_rms, orange_off.centre_max, 1e3 * orange_off.depth_rms,
      SphereEdgeModelName(white_on.model), white_on.centre_rms,
      white_on.centre_max, 1e3 * white_on.depth_rms);
  constexpr double kUnmixedMaxCentrePx = 0.2;
  constexpr double kUnmixedDepthRmsM = 0.05;
  constexpr double kPeakBiasAtLeastPx = 0.5;
  EXPECT_EQ(orange_on.model, SphereEdgeModel::kUnmixed);
  EXPECT_LT(orange_on.centre_max, kUnmixedMaxCentrePx);
  EXPECT_LT(orange_on.depth_rms, kUnmixedDepthRmsM);
  EXPECT_GT(orange_off.centre_max, kPeakBiasAtLeastPx);
  EXPECT_EQ(white_on.model, SphereEdgeModel::kColourChecked);
}

TEST(DetectSpheres, EmptyImageGivesNoDetection) {
  const CameraIntrinsics cam = Distorted();
  cv::Mat image(cam.height, cam.width, CV_8UC3, cv::Scalar(100, 100, 100));
  AddNoise(&image, 1.5, 5);
  const SphereDetectionResult res =
      DetectSpheres(image, cam, DiscOptions(0.02));
  EXPECT_TRUE(res.detections.empty());
}

TEST(SphereCueMask, HueWrapsThroughZeroAndContrastHasAPolarity) {
  cv::Mat image(60, 120, CV_8UC3, cv::Scalar(40, 40, 40));
  image(cv::Rect(10, 10, 20, 20)).setTo(cv::Scalar(30, 20, 220));    // red
  image(cv::Rect(70, 10, 20, 20)).setTo(cv::Scalar(200, 200, 200));  // white
  SphereCue red;
  red.hue_min_deg = 340;
  red.hue_max_deg = 20;
  red.saturation_min = 0.5;
  const cv::Mat m = SphereCueMask(image, red, 20);
  EXPECT_EQ(m.at<uint8_t>(20, 20), 255);
  EXPECT_EQ(m.at<uint8_t>(20, 80), 0);
  EXPECT_EQ(m.at<uint8_t>(50, 60), 0);
  SphereCue bright;
  bright.contrast_polarity = 1;
  bright.min_contrast = 0.2;
  const cv::Mat b = SphereCueMask(image, bright, 20);
  EXPECT_EQ(b.at<uint8_t>(20, 80), 255);
  EXPECT_EQ(b.at<uint8_t>(50, 60), 0);
  bright.contrast_polarity = -1;
  const cv::Mat d = SphereCueMask(image, bright, 20);
  EXPECT_EQ(d.at<uint8_t>(20, 80), 0);
}

// --- Stereo ------------------------------------------------------------------

StereoRig PaperLikeRig() {
  StereoRig rig;
  rig.left = Distorted();
  rig.right = Distorted();
  rig.right.params[0] = 737.08;
  rig.right.params[1] = 738.16;
  rig.right_from_left =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.0079, 0.0276, -0.0196),
                             Eigen::Vector3d(-0.119936, -0.0003041, -0.000821));
  return rig;
}

TEST(Stereo, EpipolarDistanceOfAVerticallyOffsetPoint) {
  StereoRig rig;
  rig.left = Pinhole();
  rig.right = Pinhole();
  rig.right_from_left =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.12, 0, 0));
  // Rectified pair: epipolar lines are the rows.
  EXPECT_NEAR(EpipolarDistancePx(rig, {600, 300}, {540, 301.5}), 1.5, 1e-9);
  EXPECT_NEAR(EpipolarDistancePx(rig, {600, 300}, {540, 300}), 0.0, 1e-9);
}

TEST(Stereo, TriangulatesANoiseFreePointExactly) {
  const StereoRig rig = PaperLikeRig();
  const Eigen::Vector3d p(0.2, -0.1, 1.8);
  const auto t = TriangulateStereo(rig, *rig.left.Project(p),
                                   *rig.right.Project(rig.right_from_left * p));
  ASSERT_TRUE(t.has_value());
  EXPECT_NEAR((t->p_in_left - p).norm(), 0.0, 1e-9);
  EXPECT_LT(t->reprojection_rms_px, 1e-9);
}

// Six balls seen by both cameras, two of them on one epipolar line at
// different depths (only the known radius tells them apart), one seen only
// in the left image; the right list is reversed. Every pair is found, the
// lonely ball is reported, the centres are triangulated.
TEST(Stereo, MatchesBallsByEpipolarLineAndDistance) {
  const StereoRig rig = PaperLikeRig();
  const double r = 0.02;
  std::vector<Eigen::Vector3d> balls = {{-0.4, -0.3, 1.6},
                                        {0.1, -0.2, 1.9},
                                        {0.35, 0.1, 1.5},
                                        {-0.2, 0.25, 1.7},
                                        {0.0, 0.05, 1.4}};
  // The same left ray as ball 4 but 0.6 m farther.
  balls.push_back(balls[4] * (2.0 / balls[4].norm()));
  balls.push_back({0.5, -0.25, 1.8});  // left only
  SphereImageOptions o = FitOptions(r);
  std::vector<SphereDetection> left, right;
  for (size_t i = 0; i < balls.size(); ++i) {
    SphereDetection d;
    d.fit = FitSphereImage(NoisyOutline(rig.left, balls[i], r, 80, 0.05, i),
                           rig.left, o);
    ASSERT_TRUE(d.fit.usable) << d.fit.message;
    left.push_back(d);
    if (i + 1 == balls.size()) continue;
    const Eigen::Vector3d in_right = rig.right_from_left * balls[i];
    d.fit = FitSphereImage(
        NoisyOutline(rig.right, in_right, r, 80, 0.05, 50 + i), rig.right, o);
    ASSERT_TRUE(d.fit.usable) << d.fit.message;
    right.insert(right.begin(), d);  // reversed
  }
  const StereoSphereResult res = MatchStereoSpheres(left, right, rig);
  ASSERT_EQ(res.matches.size(), balls.size() - 1);
  ASSERT_EQ(res.unmatched_left.size(), 1u);
  EXPECT_EQ(res.unmatched_left[0], static_cast<int>(balls.size()) - 1);
  EXPECT_TRUE(res.unmatched_right.empty());
  constexpr double kEpipolarTolerancePx = 0.1;  // 0.05 px edge noise
  constexpr double kTriangulationToleranceM = 0.004;
  for (const StereoSphereMatch& m : res.matches) {
    const int n_right = static_cast<int>(right.size());
    EXPECT_EQ(m.right, n_right - 1 - m.left) << "ball " << m.left;
    EXPECT_LT(m.epipolar_px, kEpipolarTolerancePx);
    EXPECT_LT((m.centre_in_left - balls[m.left]).norm(),
              kTriangulationToleranceM)
        << "ball " << m.left;
    EXPECT_GT(m.centre_covariance_m2.trace(), 0.0);
  }
}

// --- Overlay
// -------------------------------------------------------------------

TEST(DrawSphereDetections, DrawsOutlineCentreAndExtraPoints) {
  const CameraIntrinsics cam = Pinhole();
  const Eigen::Vector3d centre(0.0, 0.0, 1.0);
  SphereDetection d;
  d.fit = FitSphereImage(NoisyOutline(cam, centre, 0.05, 100, 0.0, 1), cam,
                         FitOptions(0.05));
  ASSERT_TRUE(d.fit.usable);
  cv::Mat grey(cam.height, cam.width, CV_8UC1, cv::Scalar(0));
  DrawSphereDetections(&grey, cam, {d}, {{100.0, 100.0}});
  ASSERT_EQ(grey.type(), CV_8UC3);
  const Eigen::Vector2d on_outline = SphereOutlinePx(cam, d.fit.w, 4)[0];
  const cv::Vec3b o = grey.at<cv::Vec3b>(int(std::lround(on_outline.y())),
                                         int(std::lround(on_outline.x())));
  EXPECT_GT(o[1], 0);                             // green outline
  EXPECT_GT(grey.at<cv::Vec3b>(100, 100)[0], 0);  // blue extra point
  EXPECT_GT(grey.at<cv::Vec3b>(360, 640)[2], 0);  // red centre cross
}

TEST(Options, CheckNamesTheBadField) {
  std::string why;
  SphereImageOptions o;
  EXPECT_TRUE(o.Check(&why)) << why;
  o.min_radius_px = 10;
  o.max_radius_px = 5;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("max_radius_px"), std::string::npos);
  o = SphereImageOptions();
  o.cues[0].saturation_min = 0.8;
  o.cues[0].saturation_max = 0.2;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("saturation"), std::string::npos);
  o = SphereImageOptions();
  o.cues.clear();
  EXPECT_FALSE(o.Check(&why));
  StereoSphereOptions s;
  EXPECT_TRUE(s.Check(&why));
  s.max_epipolar_px = 0;
  EXPECT_FALSE(s.Check(&why));
  EXPECT_NE(why.find("max_epipolar_px"), std::string::npos);
}

}  // namespace
}  // namespace mmcal
