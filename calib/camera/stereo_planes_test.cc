#include "calib/camera/stereo_planes.h"

#include <cmath>
#include <random>
#include <vector>

#include <glog/logging.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

constexpr double kBasisTolerance = 1e-12;
// Synthetic points: 2000 points of a 1.2 x 0.8 m patch with sigmas of 2 to
// 20 mm (a normal sigma of ~0.4 mrad), or stereo clouds of ~20000 points
// with 0.3 px disparity noise: about 5 sigmas.
constexpr double kNormalToleranceRad = 2e-3;
constexpr double kOffsetToleranceM = 1e-3;
constexpr double kSgbmPlaneToleranceM = 0.01;  // SGBM points vs true plane
// Mean NEES (3 dof) over kTrials fixed-seed trials must lie in the two-sided
// 99 % band of chi-square(3 kTrials) / kTrials (Wilson-Hilferty).
constexpr int kTrials = 200;
constexpr double kNeesLow = 3 * 0.857, kNeesHigh = 3 * 1.155;
constexpr double kPhotometricNormalToleranceRad = 2e-3;
constexpr double kPhotometricOffsetToleranceM = 1e-3;
constexpr double kSensitivityTolerance = 1e-6;  // relative
// The photometric residual's RMS against its noise floor (below): the
// texture's interpolation error adds ~0.3 grey in quadrature (measured
// 0.67-0.69 grey over the 8 seeds against a floor of 0.61).
constexpr double kPhotometricRmsToleranceGrey = 0.1;

struct Plane {
  Eigen::Vector3d normal;
  double offset_m;
};

// A plane through `point` with normal turned from -z by `tilt_rad` about y
// (facing the camera, slanted like a corner wall).
Plane SlantedPlane(double tilt_rad, const Eigen::Vector3d& point) {
  const Eigen::Vector3d n(std::sin(tilt_rad), 0.0, -std::cos(tilt_rad));
  return {n, -n.dot(point)};
}

Eigen::Vector3d Whitened(const PlaneMeasurement& m, const Plane& truth) {
  return Eigen::Vector3d(m.tangent_1.dot(truth.normal),
                         m.tangent_2.dot(truth.normal),
                         truth.normal.dot(m.centroid_in_left) + truth.offset_m);
}

double Nees(const PlaneMeasurement& m, const Plane& truth) {
  const Eigen::Vector3d r = Whitened(m, truth);
  return r.dot(m.covariance.ldlt().solve(r));
}

double AngleRad(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, a.normalized().dot(b.normalized())));
}

// A stereo cloud of the plane as the disparity model of stereo_planes.h
// makes it: rectified = left frame, f' 750 px, B 0.12 m, centre (640, 360);
// pixels of the box [u0, u1) x [v0, v1) (every `step` px) with true
// disparity -B (n . ray) / d plus N(0, sigma_d^2).
struct SyntheticCamera {
  double f = 750, cx = 640, cy = 360, baseline = 0.12;
};

void AddPlanePoints(const Plane& plane, int u0, int u1, int v0, int v1,
                    int step, double sigma_d, std::mt19937_64* rng,
                    StereoPointCloud* cloud, const cv::Rect& hidden = {}) {
  const SyntheticCamera cam;
  std::normal_distribution<double> noise(0.0, sigma_d);
  for (int v = v0; v < v1; v += step) {
    for (int u = u0; u < u1; u += step) {
      if (hidden.contains(cv::Point(u, v))) continue;  // behind something
      const Eigen::Vector3d ray(u - cam.cx, v - cam.cy, cam.f);
      const double d =
          -cam.baseline * plane.normal.dot(ray) / plane.offset_m + noise(*rng);
      StereoPoint p;
      p.p_in_left = ray * cam.baseline / d;
      p.left_px = Eigen::Vector2f(u, v);
      p.rect_px = p.left_px;
      p.disparity_px = static_cast<float>(d);
      p.depth_sigma_m = static_cast<float>(p.p_in_left.z() * sigma_d / d);
      cloud->points.push_back(p);
    }
  }
}

StereoPointCloud EmptyCloud(double sigma_d) {
  StereoPointCloud cloud;
  cloud.disparity_sigma_px = sigma_d;
  cloud.rectified_focal_px = 750;
  cloud.baseline_m = 0.12;
  cloud.point_stride_px = 1;
  cloud.image_size = cv::Size(1280, 720);
  const SyntheticCamera cam;
  cloud.projection_left << cam.f, 0, cam.cx, 0, 0, cam.f, cam.cy, 0, 0, 0, 1, 0;
  return cloud;
}

PlaneFitOptions IndependentPoints() {
  PlaneFitOptions options;
  options.correlation_patch_px = 0.0;        // synthetic errors are independent
  options.systematic_angle_sigma_rad = 0.0;  // and unbiased
  options.systematic_offset_sigma_m = 0.0;
  return options;
}

TEST(PlaneTangentBasis, OrthonormalAndRightHanded) {
  for (const Eigen::Vector3d& raw :
       {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(-1, 0, 0),
        Eigen::Vector3d(0.3, -0.8, 0.2), Eigen::Vector3d(1, 1, 1)}) {
    const Eigen::Vector3d n = raw.normalized();
    Eigen::Vector3d t1, t2;
    PlaneTangentBasis(n, &t1, &t2);
    EXPECT_NEAR(t1.norm(), 1.0, kBasisTolerance);
    EXPECT_NEAR(t2.norm(), 1.0, kBasisTolerance);
    EXPECT_NEAR(t1.dot(n), 0.0, kBasisTolerance);
    EXPECT_NEAR(t2.dot(n), 0.0, kBasisTolerance);
    EXPECT_NEAR(t1.cross(t2).dot(n), 1.0, kBasisTolerance);
  }
}

// Weighted TLS on points scattered across a known plane by known sigmas:
// the estimate is within tolerance and the covariance is consistent (mean
// NEES over 200 seeded trials inside the chi-square band).
TEST(FitPlaneWeighted, RecoversPlaneWithConsistentCovariance) {
  const Plane truth = SlantedPlane(0.6, Eigen::Vector3d(0.1, -0.05, 1.5));
  Eigen::Vector3d u = truth.normal.cross(Eigen::Vector3d::UnitY()).normalized();
  const Eigen::Vector3d w = truth.normal.cross(u);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> along(-0.5, 0.5);
  std::uniform_real_distribution<double> sigma_pick(0.002, 0.02);
  std::normal_distribution<double> unit(0.0, 1.0);
  double nees_sum = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::vector<Eigen::Vector3d> points;
    std::vector<double> sigmas;
    for (int i = 0; i < 2000; ++i) {
      const double sigma = sigma_pick(rng);
      const Eigen::Vector3d on = Eigen::Vector3d(0.1, -0.05, 1.5) +
                                 1.2 * along(rng) * u + 0.8 * along(rng) * w;
      points.push_back(on + sigma * unit(rng) * truth.normal);
      sigmas.push_back(sigma);
    }
    const PlaneMeasurement m =
        FitPlaneWeighted(points, sigmas, truth.normal, 1.0, false);
    ASSERT_TRUE(m.ok) << m.message;
    EXPECT_LT(AngleRad(m.normal_in_left, truth.normal), kNormalToleranceRad);
    EXPECT_LT(std::abs(Whitened(m, truth).z()), kOffsetToleranceM);
    EXPECT_GT(m.normal_in_left.dot(truth.normal), 0.0);  // oriented
    nees_sum += Nees(m, truth);
  }
  const double mean_nees = nees_sum / kTrials;
  EXPECT_GT(mean_nees, kNeesLow);
  EXPECT_LT(mean_nees, kNeesHigh);
}

TEST(FitPlaneWeighted, CollinearPointsAreNotAPlane) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 10; ++i) points.emplace_back(0.1 * i, 0.2 * i, 1.0);
  const PlaneMeasurement m =
      FitPlaneWeighted(points, std::vector<double>(10, 0.01),
                       Eigen::Vector3d::UnitZ(), 1, false);
  EXPECT_FALSE(m.ok);
  EXPECT_NE(m.message.find("collinear"), std::string::npos) << m.message;
}

TEST(FitPlaneWeighted, VarianceFactorInflatesWhenResidualsExceedSigmas) {
  const Plane truth{Eigen::Vector3d(0, 0, -1), 2.0};
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);  // twice the stated
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 2000; ++i) {
    points.emplace_back(0.001 * (i % 50), 0.001 * (i / 50), 2.0 + noise(rng));
  }
  const std::vector<double> stated(points.size(), 0.005);
  const PlaneMeasurement plain =
      FitPlaneWeighted(points, stated, truth.normal, 1.0, false);
  const PlaneMeasurement inflated =
      FitPlaneWeighted(points, stated, truth.normal, 1.0, true);
  ASSERT_TRUE(plain.ok && inflated.ok);
  EXPECT_NEAR(plain.variance_factor, 4.0, 0.4);
  EXPECT_NEAR(inflated.covariance_inflation, plain.variance_factor, 1e-12);
  EXPECT_NEAR(inflated.covariance(2, 2) / plain.covariance(2, 2),
              plain.variance_factor, 1e-9);
}

// MeasurePlane on stereo points with the disparity model: the wall, a ball
// standing off it, a box 10 cm in front and the neighbouring wall of a
// corner; the prior is 1 deg and 3 cm off. The wall is recovered; the
// covariance is consistent over seeded trials.
TEST(MeasurePlane, RobustFitOfAWallWithClutter) {
  const Plane east = SlantedPlane(0.7, Eigen::Vector3d(0.3, 0, 1.8));
  const Plane north = SlantedPlane(-0.8, Eigen::Vector3d(-0.3, 0, 1.8));
  // The box: a plane parallel to the wall, 10 cm in front.
  const Plane box{east.normal, east.offset_m - 0.10};
  const double sigma_d = 0.3;
  double nees_sum = 0.0;
  constexpr int kCloudTrials = 12;
  for (int trial = 0; trial < kCloudTrials; ++trial) {
    std::mt19937_64 rng(100 + trial);
    StereoPointCloud cloud = EmptyCloud(sigma_d);
    cloud.point_stride_px = 4;  // the walls are sampled every 4 px
    const cv::Rect box_px(900, 450, 200, 200);
    AddPlanePoints(east, 700, 1200, 100, 650, 4, sigma_d, &rng, &cloud, box_px);
    AddPlanePoints(north, 150, 640, 100, 650, 4, sigma_d, &rng, &cloud);
    AddPlanePoints(box, 900, 1100, 450, 650, 2, sigma_d, &rng, &cloud);
    // A "ball": 2-4 cm in front of the wall in a disc of 40 px.
    const size_t before = cloud.points.size();
    AddPlanePoints({east.normal, east.offset_m - 0.03}, 780, 820, 200, 240, 1,
                   sigma_d, &rng, &cloud);
    const size_t after = cloud.points.size();
    ASSERT_GT(after, before);

    PlanePrior prior;
    prior.name = "east";
    const Eigen::AngleAxisd tilt(M_PI / 180,
                                 Eigen::Vector3d(1, 1, 0).normalized());
    prior.normal_in_left = tilt * east.normal;
    prior.offset_m = east.offset_m + 0.03;
    PlanePrior prior_north = prior;
    prior_north.name = "north";
    prior_north.normal_in_left = tilt * north.normal;
    prior_north.offset_m = north.offset_m - 0.03;
    const std::vector<ImageDisc> ball = {{Eigen::Vector2d(800, 220), 30}};
    const std::vector<PlaneMeasurement> both =
        MeasurePlanes(cloud, {prior, prior_north}, ball, IndependentPoints());
    ASSERT_EQ(both.size(), 2u);
    for (int k = 0; k < 2; ++k) {
      const PlaneMeasurement& m = both[k];
      const Plane& truth = k ? north : east;
      ASSERT_TRUE(m.ok) << m.message;
      EXPECT_LT(AngleRad(m.normal_in_left, truth.normal), kNormalToleranceRad);
      EXPECT_LT(std::abs(Whitened(m, truth).z()), kOffsetToleranceM);
      nees_sum += Nees(m, truth);
    }
    // The east wall's inliers exclude the box (and the ball disc).
    EXPECT_LT(both[0].num_inliers, both[0].num_candidates);
    EXPECT_EQ(both[0].inlier_mask_left.at<uint8_t>(550, 1000), 0);
    EXPECT_EQ(both[0].inlier_mask_left.at<uint8_t>(220, 800), 0);
    EXPECT_NE(both[0].inlier_mask_left.at<uint8_t>(400, 1150), 0);
    EXPECT_FALSE(both[0].support_left_px.empty());
  }
  const double mean_nees = nees_sum / (2 * kCloudTrials);
  // 24 draws of 3 dof: the 99 % band of chi-square(72) / 24.
  std::printf("robust wall fit: mean NEES %.2f over %d draws (3 dof)\n",
              mean_nees, 2 * kCloudTrials);
  EXPECT_GT(mean_nees, 3 * 0.62);
  EXPECT_LT(mean_nees, 3 * 1.48);
}

TEST(MeasurePlane, NoPointsNearThePriorIsAReportedFailure) {
  std::mt19937_64 rng(1);
  StereoPointCloud cloud = EmptyCloud(0.3);
  AddPlanePoints({Eigen::Vector3d(0, 0, -1), 2.0}, 400, 800, 200, 500, 4, 0.3,
                 &rng, &cloud);
  PlanePrior prior;
  prior.name = "far wall";
  prior.normal_in_left = Eigen::Vector3d(0, 0, -1);
  prior.offset_m = 3.0;  // 1 m behind the points
  const PlaneMeasurement m = MeasurePlane(cloud, prior);
  EXPECT_FALSE(m.ok);
  EXPECT_NE(m.message.find("only 0"), std::string::npos) << m.message;
}

TEST(MeasurePlane, MaskAndBoxLimitTheCandidates) {
  std::mt19937_64 rng(2);
  StereoPointCloud cloud = EmptyCloud(0.3);
  const Plane wall{Eigen::Vector3d(0, 0, -1), 2.0};
  AddPlanePoints(wall, 200, 1000, 100, 600, 2, 0.3, &rng, &cloud);
  PlanePrior prior;
  prior.normal_in_left = wall.normal;
  prior.offset_m = wall.offset_m;
  const int all =
      MeasurePlane(cloud, prior, {}, IndependentPoints()).num_candidates;
  prior.mask = cv::Mat::zeros(720, 1280, CV_8UC1);
  prior.mask(cv::Rect(200, 100, 440, 500)).setTo(255);  // u < 640: 55 %
  const int masked =
      MeasurePlane(cloud, prior, {}, IndependentPoints()).num_candidates;
  EXPECT_NEAR(masked, 0.55 * all, 0.01 * all);
  prior.mask.release();
  // The box keeps x < 0 (left frame), the same pixels u < 640.
  prior.box_in_left = Eigen::AlignedBox3d(Eigen::Vector3d(-10, -10, 0),
                                          Eigen::Vector3d(-1e-9, 10, 10));
  const int boxed =
      MeasurePlane(cloud, prior, {}, IndependentPoints()).num_candidates;
  EXPECT_EQ(boxed, masked);
}

// --- Rendered-free images: a textured plane seen by a small stereo pair.

StereoRig SmallRig() {
  StereoRig rig;
  for (CameraIntrinsics* cam : {&rig.left, &rig.right}) {
    cam->width = 320;
    cam->height = 240;
    cam->params = {300, 300, 160, 120, -0.05, 0.01, 0, 0, 0};
  }
  rig.right.params[0] = 295;  // slightly different lenses
  rig.right.params[2] = 162;
  rig.right_from_left = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.002, -0.004, 0.001), Eigen::Vector3d(-0.12, 0.001, 0));
  return rig;
}

// Band-limited texture on the plane (wavelengths 3-9 cm), grey levels.
double Texture(const Eigen::Vector2d& q) {
  static const std::vector<Eigen::Vector3d> waves = [] {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> angle(0, 2 * M_PI);
    std::uniform_real_distribution<double> wavelength(0.03, 0.09);
    std::vector<Eigen::Vector3d> out;  // (kx, ky, phase)
    for (int i = 0; i < 12; ++i) {
      const double a = angle(rng), k = 2 * M_PI / wavelength(rng);
      out.emplace_back(k * std::cos(a), k * std::sin(a), angle(rng));
    }
    return out;
  }();
  double v = 0;
  for (const Eigen::Vector3d& w : waves) {
    v += std::sin(w.x() * q.x() + w.y() * q.y() + w.z());
  }
  return 128 + 12 * v;
}

// The plane seen by `camera` at cam_from_left, 2 x 2 samples a pixel,
// before the sensor (CV_64F grey levels), painted with `texture` (grey at
// the plane's tangent coordinates, m).
cv::Mat CleanPlaneImage(const CameraIntrinsics& camera,
                        const Rigid3d& cam_from_left,
                        const Plane& plane_in_left,
                        double (*texture)(const Eigen::Vector2d&) = Texture) {
  const Rigid3d left_from_cam = Inverse(cam_from_left);
  const Eigen::Vector3d n = plane_in_left.normal;
  Eigen::Vector3d e1, e2;
  PlaneTangentBasis(n, &e1, &e2);
  cv::Mat image(camera.height, camera.width, CV_64FC1);
  const double fold = FoldRadius(camera);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      double sum = 0;
      for (int s = 0; s < 4; ++s) {
        const Eigen::Vector2d px(u - 0.25 + 0.5 * (s % 2),
                                 v - 0.25 + 0.5 * (s / 2));
        const auto xy = camera.Unproject(px, fold);
        CHECK(xy.has_value());
        const Eigen::Vector3d origin = left_from_cam.translation;
        const Eigen::Vector3d dir =
            left_from_cam.rotation * Eigen::Vector3d(xy->x(), xy->y(), 1.0);
        const double t = -(n.dot(origin) + plane_in_left.offset_m) / n.dot(dir);
        const Eigen::Vector3d hit = origin + t * dir;
        sum += texture(Eigen::Vector2d(e1.dot(hit), e2.dot(hit)));
      }
      image.at<double>(v, u) = sum / 4;
    }
  }
  return image;
}

// The sensor: Gaussian noise of sigma grey levels, 8 bits.
cv::Mat WithNoise(const cv::Mat& clean, double noise_sigma, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_sigma);
  cv::Mat image(clean.size(), CV_8UC1);
  for (int v = 0; v < clean.rows; ++v) {
    for (int u = 0; u < clean.cols; ++u) {
      image.at<uint8_t>(v, u) = cv::saturate_cast<uint8_t>(
          std::lround(clean.at<double>(v, u) + noise(rng)));
    }
  }
  return image;
}

cv::Mat RenderPlane(const CameraIntrinsics& camera,
                    const Rigid3d& cam_from_left, const Plane& plane_in_left,
                    double noise_sigma, uint64_t seed) {
  return WithNoise(CleanPlaneImage(camera, cam_from_left, plane_in_left),
                   noise_sigma, seed);
}

TEST(ComputeStereoPoints, TexturedPlanePointsLieOnThePlane) {
  const StereoRig rig = SmallRig();
  const Plane truth = SlantedPlane(0.6, Eigen::Vector3d(0, 0, 1.5));
  const cv::Mat left = RenderPlane(rig.left, Rigid3d(), truth, 1.0, 1);
  const cv::Mat right =
      RenderPlane(rig.right, rig.right_from_left, truth, 1.0, 2);
  StereoDenseOptions options;
  options.min_disparity_px = 0;
  options.num_disparities_px = 64;
  const StereoPointCloud cloud = ComputeStereoPoints(rig, left, right, options);
  ASSERT_GT(cloud.points.size(), 20000u);
  EXPECT_NEAR(cloud.baseline_m, 0.12, 1e-3);
  std::vector<double> distances;
  for (const StereoPoint& p : cloud.points) {
    distances.push_back(
        std::abs(truth.normal.dot(p.p_in_left) + truth.offset_m));
  }
  std::nth_element(distances.begin(), distances.begin() + distances.size() / 2,
                   distances.end());
  EXPECT_LT(distances[distances.size() / 2], kSgbmPlaneToleranceM);
  // The unrectified left pixel reprojects the point.
  const StereoPoint& p = cloud.points[cloud.points.size() / 2];
  const auto px = rig.left.Project(p.p_in_left);
  ASSERT_TRUE(px.has_value());
  EXPECT_NEAR((*px - p.left_px.cast<double>()).norm(), 0.0, 1e-3);
}

// With a point stride the inliers are dots a stride apart; the inlier
// mask must still be the wall's region (the photometric refinement erodes
// it by 3 px and would otherwise find no pixel left).
TEST(MeasurePlane, InlierMaskIsTheRegionAtAPointStride) {
  const StereoRig rig = SmallRig();
  const Plane truth = SlantedPlane(0.6, Eigen::Vector3d(0, 0, 1.5));
  const cv::Mat left = RenderPlane(rig.left, Rigid3d(), truth, 1.0, 1);
  const cv::Mat right =
      RenderPlane(rig.right, rig.right_from_left, truth, 1.0, 2);
  StereoDenseOptions options;
  options.min_disparity_px = 0;
  options.num_disparities_px = 64;
  PlanePrior prior;
  prior.normal_in_left = truth.normal;
  prior.offset_m = truth.offset_m;
  const PlaneMeasurement dense =
      MeasurePlane(ComputeStereoPoints(rig, left, right, options), prior);
  options.point_stride_px = 4;
  const PlaneMeasurement sparse =
      MeasurePlane(ComputeStereoPoints(rig, left, right, options), prior);
  ASSERT_TRUE(dense.ok && sparse.ok) << dense.message << "; " << sparse.message;
  // The stride-4 mask covers (nearly) all of the stride-1 mask.
  cv::Mat both;
  cv::bitwise_and(dense.inlier_mask_left, sparse.inlier_mask_left, both);
  constexpr double kMinCoverage = 0.95;
  EXPECT_GT(cv::countNonZero(both),
            kMinCoverage * cv::countNonZero(dense.inlier_mask_left));
  const PlaneMeasurement refined =
      RefinePlanePhotometric(rig, left, right, sparse, sparse.inlier_mask_left);
  ASSERT_TRUE(refined.ok) << refined.message;
  EXPECT_LT(AngleRad(refined.normal_in_left, truth.normal),
            kPhotometricNormalToleranceRad);
}

TEST(ComputeStereoPoints, ImagesOfTheWrongSizeAreInputErrors) {
  const StereoRig rig = SmallRig();
  const cv::Mat good(240, 320, CV_8UC1, cv::Scalar(100));
  EXPECT_THROW(ComputeStereoPoints(rig, cv::Mat(), good), InputError);
  EXPECT_THROW(ComputeStereoPoints(rig, good, cv::Mat(200, 320, CV_8UC1)),
               InputError);
  EXPECT_THROW(ComputeStereoPoints(rig, good, cv::Mat(240, 320, CV_32FC1)),
               InputError);
}

// The noise floor of the photometric residual I_left - I_right(warp) on
// images with independent Gaussian noise of `sigma` grey (plus the 8-bit
// rounding, 1/12 grey^2), both low-passed by RefinePlanePhotometric's
// presmoothing Gaussian: a separable kernel w scales white noise's sigma
// by sum_k w_k^2 (the 1D factor squared, square-rooted). OpenCV's kernel
// for a float image is cvRound(8 sigma + 1) | 1 taps wide. The bicubic
// sampling of the right image lowers its share slightly (ignored).
double PhotometricNoiseFloorGrey(double sigma, double presmooth_sigma_px) {
  const int taps = cvRound(8 * presmooth_sigma_px + 1) | 1;
  const cv::Mat w = cv::getGaussianKernel(taps, presmooth_sigma_px, CV_64F);
  const double factor = w.dot(w);  // sum w_k^2 = sqrt of the 2D factor
  return std::sqrt(2.0) * std::sqrt(sigma * sigma + 1.0 / 12.0) * factor;
}

// The photometric tests' plane (slanted like a corner wall, 1.4 m away),
// a start 0.5 deg and 5 mm off it, and the left pixels to fit (the right
// 200 px columns are in the right camera's view).
struct SlantedCase {
  Plane truth = SlantedPlane(0.7, Eigen::Vector3d(0.05, 0, 1.4));
  PlaneMeasurement initial;
  cv::Mat mask;
};

SlantedCase MakeSlantedCase() {
  SlantedCase c;
  c.initial.ok = true;
  c.initial.name = "slanted";
  c.initial.normal_in_left =
      Eigen::AngleAxisd(0.5 * M_PI / 180,
                        Eigen::Vector3d(0.3, 1, 0).normalized()) *
      c.truth.normal;
  c.initial.centroid_in_left = Eigen::Vector3d(0.05, 0, 1.4);
  c.initial.offset_m =
      -c.initial.normal_in_left.dot(c.initial.centroid_in_left) + 0.005;
  c.mask = cv::Mat::zeros(240, 320, CV_8UC1);
  c.mask(cv::Rect(100, 30, 200, 180)).setTo(255);
  return c;
}

// The photometric refinement from a plane 0.5 deg and 5 mm off: recovers
// the true plane; over seeded noise draws the reported covariance is
// consistent (correlation_patch_px 1: independent pixel noise).
TEST(RefinePlanePhotometric, RecoversSlantedPlaneWithConsistentCovariance) {
  const StereoRig rig = SmallRig();
  const SlantedCase slanted = MakeSlantedCase();
  const Plane& truth = slanted.truth;
  const PlaneMeasurement& initial = slanted.initial;
  const cv::Mat& mask = slanted.mask;
  PhotometricPlaneOptions options;
  options.correlation_patch_px = 1.0;
  constexpr int kSeeds = 8;
  const cv::Mat clean_left = CleanPlaneImage(rig.left, Rigid3d(), truth);
  const cv::Mat clean_right =
      CleanPlaneImage(rig.right, rig.right_from_left, truth);
  double nees_sum = 0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    const cv::Mat left = WithNoise(clean_left, 1.5, 10 + 2 * seed);
    const cv::Mat right = WithNoise(clean_right, 1.5, 11 + 2 * seed);
    const PlaneMeasurement m =
        RefinePlanePhotometric(rig, left, right, initial, mask, {}, options);
    ASSERT_TRUE(m.ok) << m.message;
    EXPECT_EQ(m.method, PlaneMethod::kPhotometric);
    EXPECT_LT(AngleRad(m.normal_in_left, truth.normal),
              kPhotometricNormalToleranceRad);
    EXPECT_LT(std::abs(Whitened(m, truth).z()), kPhotometricOffsetToleranceM);
    EXPECT_NEAR(m.photometric_rms,
                PhotometricNoiseFloorGrey(1.5, options.presmooth_sigma_px),
                kPhotometricRmsToleranceGrey);
    nees_sum += Nees(m, truth);
    if (seed == 0) {
      std::printf(
          "photometric: normal error %.4f deg (sigma %.4f), offset "
          "%+.3f mm (sigma %.3f), %d px, rms %.2f, %d iterations\n",
          AngleRad(m.normal_in_left, truth.normal) * 180 / M_PI,
          m.angle_sigma_rad * 180 / M_PI, 1e3 * Whitened(m, truth).z(),
          1e3 * m.offset_sigma_m, m.num_inliers, m.photometric_rms,
          m.iterations);
    }
  }
  const double mean_nees = nees_sum / kSeeds;
  std::printf("photometric: mean NEES %.2f over %d seeds (3 dof)\n", mean_nees,
              kSeeds);
  // 8 draws of 3 dof: the 99 % band of chi-square(24) / 8.
  EXPECT_GT(mean_nees, 3 * 0.41);
  EXPECT_LT(mean_nees, 3 * 1.90);
}

// Both images darkened by one radial vignetting, V = 1 - 0.3 r^2 about
// each camera's principal point (r over the half diagonal: 0.7 in the
// corners, the lab's D1000 value, docs/dataset-format.md, "Camera
// realism"), before the sensor. A point of the plane lies at different
// radii in the two images, so the pair's brightness ratio varies over the
// plane, which a constant gain leaves to the plane's angles.
cv::Mat Vignetted(const cv::Mat& clean, const CameraIntrinsics& camera) {
  constexpr double kVignettingA1 = -0.3;
  const double half_diagonal2 =
      0.25 * (camera.width * camera.width + camera.height * camera.height);
  cv::Mat out = clean.clone();
  for (int v = 0; v < out.rows; ++v) {
    for (int u = 0; u < out.cols; ++u) {
      const double r2 = ((u - camera.cx()) * (u - camera.cx()) +
                         (v - camera.cy()) * (v - camera.cy())) /
                        half_diagonal2;
      out.at<double>(v, u) *= 1.0 + kVignettingA1 * r2;
    }
  }
  return out;
}

// With the vignetting ratio the plane comes out as without vignetting, its
// error within the photometric tolerance and its mean NEES in the band of
// RecoversSlantedPlaneWithConsistentCovariance; with a constant gain
// (vignetting_ratio off, no gain field) the same draws are off by more
// (measured: see the printed figures).
TEST(RefinePlanePhotometric, VignettingRatioTakesTheCamerasFalloff) {
  const StereoRig rig = SmallRig();
  const SlantedCase c = MakeSlantedCase();
  const cv::Mat clean_left =
      Vignetted(CleanPlaneImage(rig.left, Rigid3d(), c.truth), rig.left);
  const cv::Mat clean_right = Vignetted(
      CleanPlaneImage(rig.right, rig.right_from_left, c.truth), rig.right);
  PhotometricPlaneOptions with_ratio;  // the defaults: affine gain field
  with_ratio.correlation_patch_px = 1.0;
  PhotometricPlaneOptions constant_gain = with_ratio;
  constant_gain.vignetting_ratio = false;
  constant_gain.gain_field_degree = 0;
  constexpr int kSeeds = 8;
  double nees_sum[2] = {0, 0};
  Eigen::Vector3d error_sum[2] = {Eigen::Vector3d::Zero(),
                                  Eigen::Vector3d::Zero()};
  for (int seed = 0; seed < kSeeds; ++seed) {
    const cv::Mat left = WithNoise(clean_left, 1.5, 10 + 2 * seed);
    const cv::Mat right = WithNoise(clean_right, 1.5, 11 + 2 * seed);
    for (int k = 0; k < 2; ++k) {
      const PlaneMeasurement m =
          RefinePlanePhotometric(rig, left, right, c.initial, c.mask, {},
                                 k == 0 ? with_ratio : constant_gain);
      ASSERT_TRUE(m.ok) << m.message;
      nees_sum[k] += Nees(m, c.truth);
      error_sum[k] += Whitened(m, c.truth);
      if (k == 0) {
        EXPECT_LT(AngleRad(m.normal_in_left, c.truth.normal),
                  kPhotometricNormalToleranceRad);
        EXPECT_LT(std::abs(Whitened(m, c.truth).z()),
                  kPhotometricOffsetToleranceM);
      }
    }
  }
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d mean = error_sum[k] / kSeeds;
    std::printf(
        "%s: mean error a1 %+.4f a2 %+.4f deg, offset %+.3f mm, mean NEES "
        "%.2f over %d seeds\n",
        k == 0 ? "vignetting ratio" : "constant gain", mean.x() * 180 / M_PI,
        mean.y() * 180 / M_PI, 1e3 * mean.z(), nees_sum[k] / kSeeds, kSeeds);
  }
  EXPECT_GT(nees_sum[0] / kSeeds, 3 * 0.41);
  EXPECT_LT(nees_sum[0] / kSeeds, 3 * 1.90);
  // The constant gain's mean NEES is beyond the band's top: its error is
  // a bias, not noise.
  EXPECT_GT(nees_sum[1] / kSeeds, 3 * 1.90);
}

// A dim, low-contrast wall lit from one side: Texture's pattern at a
// quarter of its contrast on a dark level, times a brightness trend across
// the wall (a factor of about 2.2 over a metre), as on the lab's unlit
// east wall.
double DimLitFromOneSide(const Eigen::Vector2d& q) {
  return (60.0 + 0.25 * (Texture(q) - 128.0)) * std::exp(0.8 * (q.x() + q.y()));
}

// The brightness terms' instrument (PhotometricPlaneOptions::
// brightness_instrument_ring_px): with the presmoothed image's 8
// neighbours, which share most of the pixel's presmoothed noise, the gain
// comes out high by about that shared part of the noise variance over the
// texture's, and on a wall with a brightness trend the plane turns with
// it; with the raw image's ring beyond the presmoothing's reach (the
// default) both are unbiased. Over kDraws noise draws of one dim wall
// (same exposure in both cameras: true gain 1), the default's mean gain
// and plane errors are within kMeanStandardErrors of 0; the old
// instrument's gain bias is beyond it.
TEST(RefinePlanePhotometric, BrightnessInstrumentIsUnbiasedOnADimWall) {
  const StereoRig rig = SmallRig();
  const SlantedCase c = MakeSlantedCase();
  const cv::Mat clean_left =
      CleanPlaneImage(rig.left, Rigid3d(), c.truth, DimLitFromOneSide);
  const cv::Mat clean_right = CleanPlaneImage(rig.right, rig.right_from_left,
                                              c.truth, DimLitFromOneSide);
  cv::Scalar mean_grey, sd_grey;
  cv::meanStdDev(clean_left, mean_grey, sd_grey, c.mask);
  std::printf("dim wall: mean %.1f grey, sd %.1f grey\n", mean_grey[0],
              sd_grey[0]);
  PhotometricPlaneOptions shipped;
  shipped.correlation_patch_px = 1.0;
  PhotometricPlaneOptions old = shipped;
  old.brightness_instrument_ring_px = 0;
  constexpr int kDraws = 8;
  constexpr double kMeanStandardErrors = 3.0;
  // [variant] rows: gain - 1, a1 (rad), a2 (rad), offset (m)
  std::vector<Eigen::Vector4d> errors[2];
  for (int draw = 0; draw < kDraws; ++draw) {
    const cv::Mat left = WithNoise(clean_left, 1.5, 40 + 2 * draw);
    const cv::Mat right = WithNoise(clean_right, 1.5, 41 + 2 * draw);
    for (int k = 0; k < 2; ++k) {
      const PlaneMeasurement m = RefinePlanePhotometric(
          rig, left, right, c.initial, c.mask, {}, k == 0 ? shipped : old);
      ASSERT_TRUE(m.ok) << m.message;
      Eigen::Vector4d e;
      e << m.gain - 1.0, Whitened(m, c.truth);
      errors[k].push_back(e);
    }
  }
  Eigen::Vector4d mean[2], standard_error[2];
  for (int k = 0; k < 2; ++k) {
    mean[k].setZero();
    for (const Eigen::Vector4d& e : errors[k]) mean[k] += e / kDraws;
    Eigen::Vector4d var = Eigen::Vector4d::Zero();
    for (const Eigen::Vector4d& e : errors[k])
      var += (e - mean[k]).cwiseAbs2() / (kDraws - 1);
    standard_error[k] = (var / kDraws).cwiseSqrt();
    std::printf(
        "%s instrument: gain %+.5f (%.5f), a1 %+.4f (%.4f) a2 %+.4f "
        "(%.4f) deg, offset %+.3f (%.3f) mm\n",
        k == 0 ? "ring" : "8-neighbour", mean[k](0), standard_error[k](0),
        mean[k](1) * 180 / M_PI, standard_error[k](1) * 180 / M_PI,
        mean[k](2) * 180 / M_PI, standard_error[k](2) * 180 / M_PI,
        1e3 * mean[k](3), 1e3 * standard_error[k](3));
  }
  for (int j = 0; j < 4; ++j) {
    EXPECT_LT(std::abs(mean[0](j)), kMeanStandardErrors * standard_error[0](j))
        << "component " << j;
  }
  EXPECT_GT(mean[1](0), kMeanStandardErrors * standard_error[1](0));
}

// Scaling the baseline by (1 + eps) scales every stereo point by (1 + eps):
// the normal stays and the offset becomes d (1 + eps), so the centroid's
// distance to the moved plane is eps d. G must say so.
TEST(PlaneSensitivityToStereoCalibration, BaselineScaleMovesOnlyTheOffset) {
  const StereoRig rig = SmallRig();
  const Plane truth = SlantedPlane(0.5, Eigen::Vector3d(0, 0, 1.5));
  PlaneMeasurement m;
  m.ok = true;
  m.normal_in_left = truth.normal;
  m.offset_m = truth.offset_m;
  m.centroid_in_left = Eigen::Vector3d(0, 0, 1.5);
  for (int v = 40; v < 200; v += 20) {
    for (int u = 120; u < 300; u += 20) m.support_left_px.emplace_back(u, v);
  }
  const PlaneRigSensitivity g = PlaneSensitivityToStereoCalibration(rig, m);
  ASSERT_TRUE(g.ok) << g.message;
  ASSERT_EQ(PlaneRigSensitivity::Names().size(),
            static_cast<size_t>(kStereoCalibrationSize));
  EXPECT_EQ(PlaneRigSensitivity::Names()[21], "right_from_left_tx");
  const Eigen::Matrix<double, 24, 1> dq = [&] {
    Eigen::Matrix<double, 24, 1> q = Eigen::Matrix<double, 24, 1>::Zero();
    q.tail<3>() = rig.right_from_left.translation;  // eps = 1
    return q;
  }();
  const Eigen::Vector3d moved = g.jacobian * dq;
  EXPECT_NEAR(moved.x(), 0.0, kSensitivityTolerance);
  EXPECT_NEAR(moved.y(), 0.0, kSensitivityTolerance);
  EXPECT_NEAR(moved.z(), truth.offset_m,
              kSensitivityTolerance * truth.offset_m);

  // The joint covariance: the measurement blocks plus G Sigma G^T.
  m.covariance = Eigen::Matrix3d::Identity() * 1e-8;
  Eigen::MatrixXd sigma = Eigen::MatrixXd::Zero(24, 24);
  sigma(21, 21) = 1e-8;  // 0.1 mm of baseline
  const Eigen::MatrixXd joint = JointPlaneCovariance({m, m}, {g, g}, sigma);
  ASSERT_EQ(joint.rows(), 6);
  const Eigen::Vector3d gx = g.jacobian.col(21);
  EXPECT_NEAR(joint(2, 5), gx.z() * gx.z() * 1e-8, 1e-18);
  EXPECT_NEAR(joint(2, 2), 1e-8 + gx.z() * gx.z() * 1e-8, 1e-18);
}

// The holes a region encloses are filled; a bay open to the outside, the
// outside itself and a gap reaching the image's border are not.
TEST(FillMaskHoles, FillsEnclosedHolesOnly) {
  cv::Mat mask(80, 100, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(10, 0, 70, 60)).setTo(255);  // touches the top border
  mask(cv::Rect(30, 20, 10, 10)).setTo(0);   // an enclosed hole
  mask(cv::Rect(60, 40, 5, 20)).setTo(0);    // a bay open at the bottom
  mask(cv::Rect(45, 0, 4, 8)).setTo(0);      // a gap open at the top border
  const cv::Mat filled = FillMaskHoles(mask);
  EXPECT_EQ(cv::countNonZero(filled(cv::Rect(30, 20, 10, 10))), 100);
  EXPECT_EQ(cv::countNonZero(filled(cv::Rect(60, 40, 5, 20))), 0);
  EXPECT_EQ(cv::countNonZero(filled(cv::Rect(45, 0, 4, 8))), 0);
  EXPECT_EQ(cv::countNonZero(filled(cv::Rect(0, 0, 10, 80))), 0);
  EXPECT_EQ(cv::countNonZero(filled) - cv::countNonZero(mask), 100);
}

// Two planes meeting at a crease that projects onto column u_crease; each
// region runs kSpillPx past it. After the split each keeps only its side,
// whether the crease is a room's corner (the visible plane is the one a
// ray meets first) or an outside edge (the one it meets last).
TEST(SplitAtCreases, EachPlaneKeepsItsSideOfTheCrease) {
  constexpr int kSpillPx = 15;
  StereoRig rig = SmallRig();
  for (CameraIntrinsics* cam : {&rig.left, &rig.right}) {
    cam->params = {300, 300, 160, 120, 0,
                   0,   0,   0,   0};  // rays x = (u - 160) / 300
  }
  struct Case {
    const char* name;
    Eigen::Vector3d normal[2];
    double offset_m[2];
    double crease_x;   // the crease's ray slope x / z
    bool first_below;  // plane 0 holds the columns below the crease
  };
  const double r = 1 / std::sqrt(2.0);
  const Case cases[2] = {
      // A room's corner: front wall z = 2, right wall x = 0.5 (x / z = 0.25).
      {"corner",
       {Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(-1, 0, 0)},
       {2.0, 0.5},
       0.25,
       true},
      // An outside edge pointing at the camera: z = 2 + x (x > 0) and
      // z = 2 - x (x < 0), the edge at x = 0.
      {"edge",
       {Eigen::Vector3d(r, 0, -r), Eigen::Vector3d(-r, 0, -r)},
       {2 * r, 2 * r},
       0.0,
       false},
  };
  for (const Case& c : cases) {
    const int u_crease = static_cast<int>(std::lround(160 + 300 * c.crease_x));
    std::vector<PlaneMeasurement> planes(2);
    for (int k = 0; k < 2; ++k) {
      planes[k].ok = true;
      planes[k].normal_in_left = c.normal[k];
      planes[k].offset_m = c.offset_m[k];
      planes[k].inlier_mask_left = cv::Mat(240, 320, CV_8UC1, cv::Scalar(0));
      const bool below = (k == 0) == c.first_below;
      const int u0 = below ? 0 : u_crease - kSpillPx;
      const int u1 = below ? u_crease + kSpillPx : 320;
      planes[k].inlier_mask_left(cv::Rect(u0, 0, u1 - u0, 240)).setTo(255);
    }
    for (int k = 0; k < 2; ++k) {
      const cv::Mat split = SplitAtCreases(rig, planes, k);
      const bool below = (k == 0) == c.first_below;
      // Columns more than a pixel from the crease: all kept on the own
      // side, none on the other.
      const cv::Rect own = below
                               ? cv::Rect(0, 0, u_crease - 1, 240)
                               : cv::Rect(u_crease + 2, 0, 318 - u_crease, 240);
      const cv::Rect other =
          below ? cv::Rect(u_crease + 2, 0, kSpillPx - 2, 240)
                : cv::Rect(u_crease - kSpillPx, 0, kSpillPx - 1, 240);
      EXPECT_EQ(cv::countNonZero(split(own)), own.area()) << c.name << k;
      EXPECT_EQ(cv::countNonZero(split(other)), 0) << c.name << k;
    }
  }
}

}  // namespace
}  // namespace mmcal
