// Each camera effect of camera_realism.h rendered on and off by the board
// renderer and measured against its model: the edge width of the lens
// blur (10-90 % rise against 2.5631 sigma, the Gaussian's), its growth
// towards the corners, the defocus against the thin lens at three depths,
// the photon noise's variance-against-signal line (slope = gain, intercept
// = read noise), the vignetting's corner/centre ratio, the tone curve, the
// JPEG's 8 x 8 blocks, the board print's warp and scale in the true corners
// and in the detector's corners; and the bytes are the same for the same
// seed.
#include "datasets/camera_realism.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "calib/camera/target_detector.h"
#include "datasets/board_renderer.h"

namespace mmcal {
namespace {

// The 10-90 % rise of a Gaussian edge is 2 * 1.2816 sigma.
constexpr double kGaussian10To90 = 2.5631031311;
// The renderer's 4 x 4 area samples: a discrete box of variance
// (n^2 - 1) / (12 n^2) px^2 along each axis.
constexpr double kBoxVariancePx2 = 15.0 / 192.0;
// Measured edge widths against the model (relative). The model's width,
// 2.5631 sqrt(sigma^2 + box), is within 0.1 % of the exact 10-90 % rise of
// a Gaussian convolved with the 4 x 4 box for sigma >= 0.8 px; but the
// blur is a kernel sampled at the pixel grid, whose rise departs from the
// continuous Gaussian's by -1.3 % to +2.3 % for sigma 0.84-2.2 px at edges
// 4-5 deg off the pixel columns (computed from the discrete kernel), and
// the ESF is binned at 0.05 px: 4 %.
constexpr double kEdgeWidthTolerance = 0.04;
// An edge without blur: the box's 10-90 % rise, 0.75-0.8 px.
constexpr double kSharpEdgeMaxWidthPx = 1.0;

CameraIntrinsics Pinhole(int width, int height, double f_px) {
  CameraIntrinsics camera;
  camera.width = width;
  camera.height = height;
  camera.params = {f_px, f_px, 0.5 * (width - 1), 0.5 * (height - 1), 0, 0, 0,
                   0,    0};
  return camera;
}

// The board parallel to the image plane at depth z_m, its centre on the
// optical axis, rolled by roll_rad about it (so that its edges cross the
// pixel grid at every phase).
Rigid3d FrontalPose(const TargetSpec& t, double z_m, double roll_rad) {
  const Eigen::Quaterniond q(
      Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()));
  const Eigen::Vector3d centre_in_board(0.5 * (t.cols - 1) * t.square_size_m,
                                        0.5 * (t.rows - 1) * t.square_size_m,
                                        0.0);
  return Rigid3d(q, Eigen::Vector3d(0, 0, z_m) - q * centre_in_board);
}

// A pose that sees nothing of the board (behind the camera): a uniform
// image of the background level.
Rigid3d BoardBehind() {
  return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -1));
}

// One pixel near a vertical chessboard edge: its signed distance to the
// edge (px, positive towards the brighter square) and its level
// normalised to 0 (dark side) .. 1 (bright side).
struct EdgeSample {
  int u, v;
  double d_px, value;
};

// The pixels of `image` within window_px of the board's vertical edges,
// in the middle half of each square's height, inside [u0, u1) x [v0, v1).
std::vector<EdgeSample> EdgeSamples(const cv::Mat& image, const TargetSpec& t,
                                    const CameraIntrinsics& camera,
                                    const Rigid3d& cam_from_board,
                                    double window_px, int u0, int u1, int v0,
                                    int v1) {
  BoardRenderOptions plain;
  const BoardAlbedo albedo(t, plain);
  const Eigen::Matrix3d R = cam_from_board.rotation.toRotationMatrix();
  const Eigen::Vector3d t_in_board = R.transpose() * cam_from_board.translation;
  const double s = t.square_size_m;
  std::vector<EdgeSample> out;
  for (int v = v0; v < v1; ++v) {
    for (int u = u0; u < u1; ++u) {
      const Eigen::Vector3d ray((u - camera.cx()) / camera.fx(),
                                (v - camera.cy()) / camera.fy(), 1.0);
      const Eigen::Vector3d ray_in_board = R.transpose() * ray;
      const double depth = t_in_board.z() / ray_in_board.z();
      const Eigen::Vector3d p = depth * ray_in_board - t_in_board;
      const double row_phase = p.y() / s - std::floor(p.y() / s);
      if (row_phase < 0.25 || row_phase > 0.75) continue;
      const double row = std::floor(p.y() / s) + 1;
      const double edge = std::round(p.x() / s);
      if (row < 0 || row > t.rows || edge < 0 || edge > t.cols - 1) continue;
      double d_px = (p.x() - edge * s) * camera.fx() / depth;
      if (std::abs(d_px) > window_px) continue;
      double lo = albedo(edge * s - 0.5 * s, p.y());
      double hi = albedo(edge * s + 0.5 * s, p.y());
      if (lo == hi) continue;
      if (hi < lo) {
        std::swap(lo, hi);
        d_px = -d_px;
      }
      out.push_back({u, v, d_px, (image.at<uint8_t>(v, u) - lo) / (hi - lo)});
    }
  }
  return out;
}

// The 10-90 % rise of the edge spread function the samples trace, binned
// at 0.05 px, the crossings interpolated linearly between bins.
double Width10To90Px(const std::vector<EdgeSample>& samples, double window_px) {
  constexpr double kBinPx = 0.05;
  const int bins = static_cast<int>(std::ceil(2 * window_px / kBinPx));
  std::vector<double> sum(bins, 0.0);
  std::vector<int> count(bins, 0);
  for (const EdgeSample& e : samples) {
    const int b = std::clamp(static_cast<int>((e.d_px + window_px) / kBinPx), 0,
                             bins - 1);
    sum[b] += e.value;
    ++count[b];
  }
  std::vector<double> d, esf;
  for (int b = 0; b < bins; ++b) {
    if (count[b] < 3) continue;
    d.push_back(-window_px + (b + 0.5) * kBinPx);
    esf.push_back(sum[b] / count[b]);
  }
  const auto crossing = [&](double level) {
    for (size_t i = 1; i < esf.size(); ++i) {
      if (esf[i] >= level && esf[i - 1] < level) {
        return d[i - 1] +
               (level - esf[i - 1]) / (esf[i] - esf[i - 1]) * (d[i] - d[i - 1]);
      }
    }
    return std::nan("");
  };
  return crossing(0.9) - crossing(0.1);
}

double ExpectedWidthPx(double sigma_px) {
  return kGaussian10To90 * std::sqrt(sigma_px * sigma_px + kBoxVariancePx2);
}

BoardRenderOptions Noiseless() {
  BoardRenderOptions o;
  o.noise_sigma = 0.0;
  return o;
}

TEST(CameraRealism, LensBlurEdgeWidthIsTheGaussians) {
  const CameraIntrinsics camera = Pinhole(640, 480, 800.0);
  const TargetSpec target = TargetSpec::Chessboard(7, 9, 0.04);
  const Rigid3d pose = FrontalPose(target, 1.0, 5.0 * M_PI / 180.0);
  constexpr double kSigmaPx = 1.5;
  constexpr double kWindowPx = 8.0;
  BoardRenderOptions off = Noiseless();
  BoardRenderOptions on = off;
  on.realism.blur_sigma_centre_px = on.realism.blur_sigma_corner_px = kSigmaPx;
  ASSERT_TRUE(on.realism.Active());
  const cv::Mat sharp = RenderBoardImage(target, camera, pose, off);
  const cv::Mat blurred = RenderBoardImage(target, camera, pose, on);
  const double width_off = Width10To90Px(
      EdgeSamples(sharp, target, camera, pose, kWindowPx, 0, 640, 0, 480),
      kWindowPx);
  const std::vector<EdgeSample> samples =
      EdgeSamples(blurred, target, camera, pose, kWindowPx, 0, 640, 0, 480);
  const double width_on = Width10To90Px(samples, kWindowPx);
  const double expected = ExpectedWidthPx(kSigmaPx);
  std::printf(
      "lens blur sigma %.2f px: 10-90 %% edge width %.3f px (model %.3f), "
      "off %.3f px, %zu samples\n",
      kSigmaPx, width_on, expected, width_off, samples.size());
  EXPECT_LT(width_off, kSharpEdgeMaxWidthPx);
  EXPECT_NEAR(width_on / expected, 1.0, kEdgeWidthTolerance);
}

TEST(CameraRealism, LensBlurGrowsTowardsTheCorners) {
  // A board filling the image: 23 x 17 corners of 4 cm at 0.5 m, 32 px
  // squares.
  const CameraIntrinsics camera = Pinhole(640, 480, 400.0);
  const TargetSpec target = TargetSpec::Chessboard(17, 23, 0.04);
  const Rigid3d pose = FrontalPose(target, 0.5, 4.0 * M_PI / 180.0);
  constexpr double kWindowPx = 10.0;
  BoardRenderOptions on = Noiseless();
  on.realism.blur_sigma_centre_px = 0.8;
  on.realism.blur_sigma_corner_px = 2.4;
  const cv::Mat image = RenderBoardImage(target, camera, pose, on);
  const double r_max = std::hypot(camera.cx(), camera.cy());
  const std::vector<EdgeSample> all =
      EdgeSamples(image, target, camera, pose, kWindowPx, 0, 640, 0, 480);
  // Rings of normalised radius r0 +- 0.03 (each pixel is blurred with its
  // own sigma), near the centre and in the corners.
  for (const double r0 : {0.3, 0.9}) {
    std::vector<EdgeSample> ring;
    double sum_sigma2 = 0.0;
    for (const EdgeSample& e : all) {
      const double r = std::hypot(e.u - camera.cx(), e.v - camera.cy()) / r_max;
      if (std::abs(r - r0) > 0.03) continue;
      ring.push_back(e);
      sum_sigma2 += std::pow(on.realism.LensSigmaPx(r), 2);
    }
    ASSERT_GT(ring.size(), 2000u) << r0;
    const double sigma = std::sqrt(sum_sigma2 / ring.size());
    EXPECT_NEAR(sigma, 0.8 + 1.6 * r0 * r0, 0.02);
    const double width = Width10To90Px(ring, kWindowPx);
    std::printf(
        "lens blur at r = %.2f: sigma %.3f px, width %.3f px (model %.3f), "
        "%zu samples\n",
        r0, sigma, width, ExpectedWidthPx(sigma), ring.size());
    EXPECT_NEAR(width / ExpectedWidthPx(sigma), 1.0, kEdgeWidthTolerance) << r0;
  }
}

// The thin lens from the lens equation (not the formula of the code): a
// point at s images at v = 1 / (1/f - 1/s), the sensor sits at v_f (the
// image of the focus distance), and the cone of aperture A = f / N cuts it
// in a disk of diameter A |v - v_f| / v.
double ThinLensBlurDiameterPx(double s_m, double focus_m, double f_m,
                              double f_number, double pitch_m) {
  const double v = 1.0 / (1.0 / f_m - 1.0 / s_m);
  const double v_f = 1.0 / (1.0 / f_m - 1.0 / focus_m);
  return (f_m / f_number) * std::abs(v - v_f) / v / pitch_m;
}

TEST(CameraRealism, DefocusBlurFollowsTheThinLens) {
  // A long lens at a wide aperture, so that the blur is measurable: f =
  // 2000 px x 3 um = 6 mm at f/1.4, focused at 1 m.
  const CameraIntrinsics camera = Pinhole(640, 480, 2000.0);
  const TargetSpec target = TargetSpec::Chessboard(9, 11, 0.04);
  BoardRenderOptions on = Noiseless();
  on.realism.defocus = true;
  on.realism.focus_distance_m = 1.0;
  on.realism.f_number = 1.4;
  on.realism.pixel_pitch_um = 3.0;
  const double f_m = 2000.0 * 3e-6;
  for (const double depth_m : {0.5, 1.0, 2.5}) {
    const double c_px = ThinLensBlurDiameterPx(depth_m, 1.0, f_m, 1.4, 3e-6);
    EXPECT_NEAR(on.realism.CircleOfConfusionPx(depth_m, camera.fx()), c_px,
                1e-9 * (1 + c_px));
    const double sigma = c_px / 4.0;  // the disk's second moment
    const double window = std::max(4.0, 5.0 * sigma);
    const Rigid3d pose = FrontalPose(target, depth_m, 5.0 * M_PI / 180.0);
    const cv::Mat image = RenderBoardImage(target, camera, pose, on);
    const cv::Mat sharp = RenderBoardImage(target, camera, pose, Noiseless());
    const double width = Width10To90Px(
        EdgeSamples(image, target, camera, pose, window, 0, 640, 0, 480),
        window);
    const double width_off = Width10To90Px(
        EdgeSamples(sharp, target, camera, pose, window, 0, 640, 0, 480),
        window);
    std::printf(
        "defocus at %.1f m: circle of confusion %.3f px, edge width %.3f px "
        "(model %.3f), off %.3f px\n",
        depth_m, c_px, width, ExpectedWidthPx(sigma), width_off);
    EXPECT_LT(width_off, kSharpEdgeMaxWidthPx);
    if (c_px < 1e-9) {
      EXPECT_LT(width, kSharpEdgeMaxWidthPx) << "in focus";
      EXPECT_EQ(cv::norm(image, sharp, cv::NORM_INF), 0.0) << "in focus";
    } else {
      EXPECT_NEAR(width / ExpectedWidthPx(sigma), 1.0, kEdgeWidthTolerance)
          << depth_m << " m";
    }
  }
}

// Mean and variance of every pixel of a grey image.
void MeanAndVariance(const cv::Mat& image, double* mean, double* variance) {
  cv::Scalar m, s;
  cv::meanStdDev(image, m, s);
  *mean = m[0];
  *variance = s[0] * s[0];
}

// Least-squares line y = a + b x.
void FitLine(const std::vector<double>& x, const std::vector<double>& y,
             double* a, double* b) {
  const double n = x.size();
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  *b = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  *a = (sy - *b * sx) / n;
}

TEST(CameraRealism, PhotonNoiseVarianceAgainstSignalGivesGainAndReadNoise) {
  // Uniform images (the board out of view) at six levels: 200 to 2200
  // electrons, both sides of the exact-Poisson limit (1000 e).
  const CameraIntrinsics camera = Pinhole(640, 480, 500.0);
  const TargetSpec target = TargetSpec::Chessboard(5, 7, 0.04);
  constexpr double kGain = 0.1, kReadNoiseE = 20.0;
  // The variance of a variance over 307,200 pixels is 0.26 % (1 sigma);
  // the fitted slope and read noise are held to 3 %, the mean to 0.05 of
  // a grey level.
  constexpr double kGainTolerance = 0.03, kReadNoiseTolerance = 0.03;
  constexpr double kMeanToleranceGrey = 0.05;
  // The present Gaussian noise has no slope: |slope| below this.
  constexpr double kGaussianMaxSlope = 0.005;
  std::vector<double> means, variances, means_off, variances_off;
  for (const double level : {20.0, 50.0, 90.0, 130.0, 170.0, 220.0}) {
    BoardRenderOptions on;
    on.background = level;
    on.seed = static_cast<uint32_t>(level);
    BoardRenderOptions off = on;  // today's Gaussian, noise_sigma 2
    on.realism.sensor_noise = SensorNoiseModel::kPhoton;
    on.realism.full_well_e = 1e6;
    on.realism.gain_dn_per_e = kGain;
    on.realism.read_noise_e = kReadNoiseE;
    double mean, variance;
    MeanAndVariance(RenderBoardImage(target, camera, BoardBehind(), on), &mean,
                    &variance);
    EXPECT_NEAR(mean, level, kMeanToleranceGrey) << level;
    means.push_back(mean);
    variances.push_back(variance);
    MeanAndVariance(RenderBoardImage(target, camera, BoardBehind(), off), &mean,
                    &variance);
    means_off.push_back(mean);
    variances_off.push_back(variance);
  }
  double intercept, slope;
  FitLine(means, variances, &intercept, &slope);
  // Rounding to 8 bits adds 1/12 grey level^2.
  const double read_noise_e =
      std::sqrt(std::max(0.0, intercept - 1.0 / 12)) / slope;
  double intercept_off, slope_off;
  FitLine(means_off, variances_off, &intercept_off, &slope_off);
  std::printf(
      "photon noise: variance = %.4f + %.5f mean (gain %.3f DN/e, read noise "
      "%.2f e; model %.3f, %.1f); Gaussian: %.4f + %.5f mean\n",
      intercept, slope, slope, read_noise_e, kGain, kReadNoiseE, intercept_off,
      slope_off);
  EXPECT_NEAR(slope / kGain, 1.0, kGainTolerance);
  EXPECT_NEAR(read_noise_e / kReadNoiseE, 1.0, kReadNoiseTolerance);
  EXPECT_LT(std::abs(slope_off), kGaussianMaxSlope);
}

TEST(CameraRealism, PhotonNoiseClipsAtTheFullWell) {
  const CameraIntrinsics camera = Pinhole(64, 48, 50.0);
  const TargetSpec target = TargetSpec::Chessboard(5, 7, 0.04);
  BoardRenderOptions on;
  on.background = 200.0;
  on.realism.sensor_noise = SensorNoiseModel::kPhoton;
  on.realism.gain_dn_per_e = 0.1;  // 2000 e expected, 1500 e full
  on.realism.full_well_e = 1500.0;
  on.realism.read_noise_e = 0.0;
  const cv::Mat image = RenderBoardImage(target, camera, BoardBehind(), on);
  double lo, hi;
  cv::minMaxLoc(image, &lo, &hi);
  EXPECT_EQ(lo, 150.0);
  EXPECT_EQ(hi, 150.0);
}

// Mean of a square patch of a grey image.
double PatchMean(const cv::Mat& image, int u, int v, int half) {
  const cv::Rect rect(std::clamp(u - half, 0, image.cols - 2 * half - 1),
                      std::clamp(v - half, 0, image.rows - 2 * half - 1),
                      2 * half + 1, 2 * half + 1);
  return cv::mean(image(rect))[0];
}

TEST(CameraRealism, VignettingCornerOverCentreIsTheModels) {
  const CameraIntrinsics camera = Pinhole(640, 480, 500.0);
  const TargetSpec target = TargetSpec::Chessboard(5, 7, 0.04);
  constexpr double kLevel = 200.0;
  // Patches of 5 x 5 pixels without noise: rounding moves a level by at
  // most 0.5 of 200 x the factor.
  constexpr double kRatioTolerance = 0.005;
  BoardRenderOptions off = Noiseless();
  off.background = kLevel;
  const cv::Mat flat = RenderBoardImage(target, camera, BoardBehind(), off);
  const double flat_ratio =
      PatchMean(flat, 2, 2, 2) / PatchMean(flat, 320, 240, 2);
  EXPECT_NEAR(flat_ratio, 1.0, kRatioTolerance);
  // The patch means' model: the factor at each pixel, averaged.
  const auto model_ratio = [&](const CameraRealism& r) {
    const double r_max = std::hypot(camera.cx(), camera.cy());
    const auto factor_mean = [&](int u0, int v0) {
      double sum = 0;
      for (int v = v0; v < v0 + 5; ++v) {
        for (int u = u0; u < u0 + 5; ++u) {
          const double x = (u - camera.cx()) / camera.fx();
          const double y = (v - camera.cy()) / camera.fy();
          sum += r.VignettingFactor(
              std::hypot(u - camera.cx(), v - camera.cy()) / r_max,
              x * x + y * y);
        }
      }
      return sum / 25;
    };
    return factor_mean(0, 0) / factor_mean(318, 238);
  };
  BoardRenderOptions cos4 = off;
  cos4.realism.vignetting = VignettingModel::kCos4;
  BoardRenderOptions poly = off;
  poly.realism.vignetting = VignettingModel::kPolynomial;
  poly.realism.vignetting_coefficients = {-0.25, -0.1, 0.0};
  for (const auto& [name, options] :
       {std::pair<const char*, BoardRenderOptions>{"cos4", cos4},
        {"polynomial", poly}}) {
    const cv::Mat image =
        RenderBoardImage(target, camera, BoardBehind(), options);
    const double ratio =
        PatchMean(image, 2, 2, 2) / PatchMean(image, 320, 240, 2);
    std::printf("vignetting %s: corner / centre %.4f (model %.4f)\n", name,
                ratio, model_ratio(options.realism));
    EXPECT_NEAR(ratio, model_ratio(options.realism), kRatioTolerance) << name;
  }
  // cos^4 at the corner pixel by hand: tan^2 = (319.5^2 + 239.5^2) / 500^2.
  const double tan2 = (319.5 * 319.5 + 239.5 * 239.5) / (500.0 * 500.0);
  EXPECT_NEAR(cos4.realism.VignettingFactor(1.0, tan2),
              std::pow(1.0 / std::sqrt(1 + tan2), 4), 1e-12);
}

TEST(CameraRealism, ToneCurveMapsLevelsByTheGamma) {
  const CameraIntrinsics camera = Pinhole(64, 48, 50.0);
  const TargetSpec target = TargetSpec::Chessboard(5, 7, 0.04);
  for (const double level : {10.0, 60.0, 120.0, 200.0}) {
    BoardRenderOptions o = Noiseless();
    o.background = level;
    o.realism.gamma = 2.2;
    const cv::Mat image = RenderBoardImage(target, camera, BoardBehind(), o);
    o.realism.gamma = 1.0;
    const cv::Mat linear = RenderBoardImage(target, camera, BoardBehind(), o);
    const double expected = 255.0 * std::pow(level / 255.0, 1 / 2.2);
    double lo, hi;
    cv::minMaxLoc(image, &lo, &hi);
    EXPECT_EQ(lo, std::round(expected)) << level;
    EXPECT_EQ(hi, std::round(expected)) << level;
    cv::minMaxLoc(linear, &lo, &hi);
    EXPECT_EQ(lo, level);
    EXPECT_EQ(hi, level);
  }
}

// Mean absolute difference between horizontally adjacent pixels, across
// the 8 x 8 block boundaries (columns 8k - 1 | 8k) and inside blocks.
void Blockiness(const cv::Mat& image, double* at_boundary, double* inside) {
  double sum_b = 0, sum_i = 0;
  int n_b = 0, n_i = 0;
  for (int v = 0; v < image.rows; ++v) {
    for (int u = 0; u + 1 < image.cols; ++u) {
      const double d =
          std::abs(image.at<uint8_t>(v, u) - image.at<uint8_t>(v, u + 1));
      if ((u + 1) % 8 == 0) {
        sum_b += d;
        ++n_b;
      } else {
        sum_i += d;
        ++n_i;
      }
    }
  }
  *at_boundary = sum_b / n_b;
  *inside = sum_i / n_i;
}

TEST(CameraRealism, JpegLeavesItsEightByEightBlocks) {
  const CameraIntrinsics camera = Pinhole(640, 480, 500.0);
  const TargetSpec target = TargetSpec::Chessboard(7, 9, 0.04);
  const Rigid3d pose = FrontalPose(target, 0.8, 0.2);
  // Without JPEG a boundary column is like any other: the ratio is 1 up
  // to the statistic's noise (38,000 boundary pairs) and the board's edges.
  constexpr double kPlainBlockinessTolerance = 0.05;
  // JPEG at quality 30 quantises each block on its own: the steps at the
  // boundaries exceed those inside by more than this factor.
  constexpr double kMinJpegBlockiness = 1.3;
  BoardRenderOptions off;  // the board with its Gaussian noise (2 grey)
  BoardRenderOptions on = off;
  on.realism.jpeg_quality = 30;
  double b_off, i_off, b_on, i_on;
  Blockiness(RenderBoardImage(target, camera, pose, off), &b_off, &i_off);
  Blockiness(RenderBoardImage(target, camera, pose, on), &b_on, &i_on);
  std::printf(
      "blockiness (boundary / inside steps): off %.3f / %.3f = %.3f, JPEG "
      "q30 %.3f / %.3f = %.3f\n",
      b_off, i_off, b_off / i_off, b_on, i_on, b_on / i_on);
  EXPECT_NEAR(b_off / i_off, 1.0, kPlainBlockinessTolerance);
  EXPECT_GT(b_on / i_on, kMinJpegBlockiness);
}

TEST(CameraRealism, SameSeedSameBytes) {
  const CameraIntrinsics camera = Pinhole(320, 240, 300.0);
  const TargetSpec target = TargetSpec::Chessboard(7, 9, 0.04);
  const Rigid3d pose = FrontalPose(target, 0.6, 0.3);
  BoardRenderOptions o;
  o.realism.blur_sigma_centre_px = 0.7;
  o.realism.blur_sigma_corner_px = 1.2;
  o.realism.defocus = true;
  o.realism.sensor_noise = SensorNoiseModel::kPhoton;
  o.realism.vignetting = VignettingModel::kCos4;
  o.realism.gamma = 2.2;
  o.realism.jpeg_quality = 90;
  o.print.warp_x_m = 0.002;
  o.print.scale_error = 0.001;
  const cv::Mat a = RenderBoardImage(target, camera, pose, o);
  const cv::Mat b = RenderBoardImage(target, camera, pose, o);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  o.seed = 2;
  const cv::Mat c = RenderBoardImage(target, camera, pose, o);
  EXPECT_GT(cv::norm(a, c, cv::NORM_L1), 0.0);
}

TEST(BoardPrint, CornersCarryTheWarpAndTheScale) {
  const TargetSpec target = TargetSpec::Chessboard(7, 9, 0.04);
  BoardPrint print;
  EXPECT_EQ(PrintedCornerPointsInBoard(target, print),
            target.CornerPointsInBoard());
  print.warp_x_m = 0.002;
  print.warp_y_m = 0.001;
  print.scale_error = 0.004;
  const std::vector<Eigen::Vector3d> nominal = target.CornerPointsInBoard();
  const std::vector<Eigen::Vector3d> printed =
      PrintedCornerPointsInBoard(target, print);
  ASSERT_EQ(printed.size(), nominal.size());
  // Corner (row 3, col 4) is the grid's centre: the peak deflection; the
  // grid's corners have none.
  const int centre = 3 * 9 + 4;
  EXPECT_NEAR(printed[centre].z(), 0.003, 1e-15);
  EXPECT_NEAR(printed[0].z(), 0.0, 1e-15);
  EXPECT_NEAR(printed[8].z(), 0.0, 1e-15);
  // Edge midpoints: only the other axis's term.
  EXPECT_NEAR(printed[3 * 9].z(), 0.001, 1e-15);  // col 0, row 3: xr = -1
  EXPECT_NEAR(printed[4].z(), 0.002, 1e-15);      // row 0, col 4: yr = -1
  for (size_t i = 0; i < nominal.size(); ++i) {
    EXPECT_NEAR(printed[i].x(), 1.004 * nominal[i].x(), 1e-15);
    EXPECT_NEAR(printed[i].y(), 1.004 * nominal[i].y(), 1e-15);
  }
}

// The paper's left camera and lens (docs/method.md).
CameraIntrinsics PaperLeftCamera() {
  CameraIntrinsics camera;
  camera.width = 1280;
  camera.height = 720;
  camera.params = {755.7, 749.4,  671.3,   279.4, -0.25,
                   0.05,  0.0008, -0.0011, 0.0};
  return camera;
}

// The 7 x 9 board of 40 mm with its centre 0.6 m ahead, tilted 30 deg.
Rigid3d TiltedBoardPose() {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(
      30.0 * M_PI / 180.0, Eigen::Vector3d(1.0, 1.0, 0.0).normalized()));
  const Eigen::Vector3d centre_in_board(0.16, 0.12, 0.0);
  return Rigid3d(q, Eigen::Vector3d(0.0, -0.05, 0.6) - q * centre_in_board);
}

TEST(BoardPrint, DetectedCornersMoveByThePrintsPrediction) {
  // The paper's left camera and lens (docs/method.md), the board 0.6 m
  // away tilted 30 deg, printed 0.5 % large and sagging 8 mm at its centre.
  const CameraIntrinsics camera = PaperLeftCamera();
  const TargetSpec target = TargetSpec::Chessboard(7, 9, 0.04);
  const Rigid3d pose = TiltedBoardPose();
  BoardRenderOptions flat;
  BoardRenderOptions printed = flat;
  printed.print.warp_x_m = 0.004;
  printed.print.warp_y_m = 0.004;
  printed.print.scale_error = 0.005;
  // The detector on clean renders is 0.02 px RMS off the truth (docs:
  // tests/lab_stereo_test.cc); each comparison allows 0.05 px RMS.
  constexpr double kCornerRmsTolerancePx = 0.05;
  // The print must move the corners far more than that.
  constexpr double kMinPredictedShiftRmsPx = 1.0;
  const CornerObservations obs_flat =
      DetectTarget(target, RenderBoardImage(target, camera, pose, flat));
  const CornerObservations obs_printed =
      DetectTarget(target, RenderBoardImage(target, camera, pose, printed));
  ASSERT_EQ(static_cast<int>(obs_flat.size()), target.NumCorners());
  ASSERT_EQ(static_cast<int>(obs_printed.size()), target.NumCorners());
  const std::vector<Eigen::Vector3d> nominal = target.CornerPointsInBoard();
  const std::vector<Eigen::Vector3d> truth =
      PrintedCornerPointsInBoard(target, printed.print);
  double shift2 = 0, truth2 = 0, flat_truth2 = 0, move2 = 0;
  for (size_t k = 0; k < obs_printed.size(); ++k) {
    const int id = obs_printed.corner_ids[k];
    ASSERT_EQ(obs_flat.corner_ids[k], id);
    const Eigen::Vector2d uv_nominal = *camera.Project(pose * nominal[id]);
    const Eigen::Vector2d uv_true = *camera.Project(pose * truth[id]);
    const Eigen::Vector2d predicted = uv_true - uv_nominal;
    shift2 += predicted.squaredNorm();
    truth2 += (obs_printed.pixels[k] - uv_true).squaredNorm();
    flat_truth2 += (obs_printed.pixels[k] - uv_nominal).squaredNorm();
    move2 += ((obs_printed.pixels[k] - obs_flat.pixels[k]) - predicted)
                 .squaredNorm();
  }
  const double n = obs_printed.size();
  std::printf(
      "board print: predicted corner shift RMS %.3f px; detected against "
      "the printed truth %.4f px, against the flat board %.3f px; detected "
      "shift minus predicted %.4f px RMS\n",
      std::sqrt(shift2 / n), std::sqrt(truth2 / n), std::sqrt(flat_truth2 / n),
      std::sqrt(move2 / n));
  EXPECT_GT(std::sqrt(shift2 / n), kMinPredictedShiftRmsPx);
  EXPECT_LT(std::sqrt(truth2 / n), kCornerRmsTolerancePx);
  EXPECT_LT(std::sqrt(move2 / n), kCornerRmsTolerancePx);
}

// The print's position jitter: each node's offset is N(0, sigma^2) per
// axis (over the 7 x 9 board's 63 corners, 126 draws: the sample sigma
// within 30 % of sigma, 3.4 standard errors of a sample variance), the same
// for the same jitter_seed, the inverse of the printing map exact, and the
// detector's corners on the render follow the printed truth (the same
// 0.05 px as for the warp) while the nominal board is 0.15 px off. The
// edges kink at a jittered corner and the X-junction fit assumes straight
// ones, so the detector follows less closely as the jitter grows (measured:
// 0.027 px at 0.1 mm, 0.049 px at 0.2 mm, 0.176 px at 0.8 mm).
TEST(BoardPrint, PositionJitterMovesEachCornerAndTheDetectorFollows) {
  const CameraIntrinsics camera = PaperLeftCamera();
  const TargetSpec target = TargetSpec::Chessboard(7, 9, 0.04);
  BoardPrint print;
  print.position_jitter_m = 0.0001;
  print.jitter_seed = 7;
  constexpr double kSampleSigmaTolerance = 0.3;
  constexpr double kInverseToleranceM = 1e-9;
  constexpr double kCornerRmsTolerancePx = 0.05;
  constexpr double kMinPredictedShiftRmsPx = 0.1;
  const std::vector<Eigen::Vector3d> nominal = target.CornerPointsInBoard();
  const std::vector<Eigen::Vector3d> printed =
      PrintedCornerPointsInBoard(target, print);
  double d2 = 0;
  for (size_t i = 0; i < nominal.size(); ++i) {
    d2 += (printed[i] - nominal[i]).head<2>().squaredNorm();
    EXPECT_EQ(printed[i].z(), 0.0);
  }
  const double sample_sigma = std::sqrt(d2 / (2.0 * nominal.size()));
  EXPECT_NEAR(sample_sigma, print.position_jitter_m,
              kSampleSigmaTolerance * print.position_jitter_m);
  EXPECT_EQ(PrintedCornerPointsInBoard(target, print), printed);
  BoardPrint other = print;
  other.jitter_seed = 8;
  EXPECT_NE(PrintedCornerPointsInBoard(target, other), printed);
  const BoardWarp warp(target, print);
  for (const Eigen::Vector2d& q :
       {Eigen::Vector2d(0.013, 0.021), Eigen::Vector2d(0.17, 0.09),
        Eigen::Vector2d(-0.02, 0.25)}) {
    const Eigen::Vector3d p = warp.PointInBoard(q.x(), q.y());
    EXPECT_LT((warp.NominalOfPrinted(p.x(), p.y()) - q).norm(),
              kInverseToleranceM);
  }

  const Rigid3d pose = TiltedBoardPose();
  BoardRenderOptions o;
  o.print = print;
  const CornerObservations obs =
      DetectTarget(target, RenderBoardImage(target, camera, pose, o));
  ASSERT_EQ(static_cast<int>(obs.size()), target.NumCorners());
  double shift2 = 0, truth2 = 0;
  for (size_t k = 0; k < obs.size(); ++k) {
    const int id = obs.corner_ids[k];
    const Eigen::Vector2d uv_true = *camera.Project(pose * printed[id]);
    shift2 += (uv_true - *camera.Project(pose * nominal[id])).squaredNorm();
    truth2 += (obs.pixels[k] - uv_true).squaredNorm();
  }
  const double n = obs.size();
  std::printf(
      "print jitter %.2f mm: sample sigma %.3f mm; corner shift RMS %.3f px; "
      "detected against the printed truth %.4f px\n",
      1e3 * print.position_jitter_m, 1e3 * sample_sigma, std::sqrt(shift2 / n),
      std::sqrt(truth2 / n));
  EXPECT_GT(std::sqrt(shift2 / n), kMinPredictedShiftRmsPx);
  EXPECT_LT(std::sqrt(truth2 / n), kCornerRmsTolerancePx);
}

// A hand-held board's flex: each view's print draws its own warp and twist
// offsets from (seed, view), N(0, flex_sigma_m^2) each (over 2000 views the
// sample sigma within 5 %, 3.2 standard errors), the same for the same seed
// and view, none without flex; a twist deflects the grid's corners by
// +-twist_m and its centre lines not at all.
TEST(BoardPrint, FlexDrawsEachViewsWarpAndTwist) {
  constexpr int kViews = 2000;
  constexpr double kSampleSigmaTolerance = 0.05;
  BoardPrint board;
  board.warp_x_m = 0.001;
  EXPECT_EQ(ViewBoardPrint(board, 3, 7).warp_x_m, 0.001);
  EXPECT_EQ(ViewBoardPrint(board, 3, 7).twist_m, 0.0);
  board.flex_sigma_m = 0.0005;
  double sx = 0, sy = 0, st = 0;
  for (int v = 0; v < kViews; ++v) {
    const BoardPrint p = ViewBoardPrint(board, 3, v);
    EXPECT_EQ(p.flex_sigma_m, 0.0);
    sx += std::pow(p.warp_x_m - board.warp_x_m, 2);
    sy += std::pow(p.warp_y_m, 2);
    st += std::pow(p.twist_m, 2);
  }
  for (double s2 : {sx, sy, st}) {
    EXPECT_NEAR(std::sqrt(s2 / kViews), board.flex_sigma_m,
                kSampleSigmaTolerance * board.flex_sigma_m);
  }
  EXPECT_EQ(ViewBoardPrint(board, 3, 5).twist_m,
            ViewBoardPrint(board, 3, 5).twist_m);
  EXPECT_NE(ViewBoardPrint(board, 3, 5).twist_m,
            ViewBoardPrint(board, 4, 5).twist_m);
  const TargetSpec target = TargetSpec::Chessboard(7, 9, 0.04);
  BoardPrint twisted;
  twisted.twist_m = 0.002;
  const std::vector<Eigen::Vector3d> corners =
      PrintedCornerPointsInBoard(target, twisted);
  EXPECT_NEAR(corners[0].z(), 0.002, 1e-15);        // xr = yr = -1
  EXPECT_NEAR(corners[8].z(), -0.002, 1e-15);       // xr = 1, yr = -1
  EXPECT_NEAR(corners[3 * 9 + 4].z(), 0.0, 1e-15);  // the centre
  EXPECT_NEAR(corners[3 * 9].z(), 0.0, 1e-15);      // yr = 0
}

TEST(CameraRealism, Check) {
  std::string why;
  EXPECT_TRUE(CameraRealism().Check(&why)) << why;
  EXPECT_FALSE(CameraRealism().Active());
  EXPECT_TRUE(CameraRealism().IsDefault());
  CameraRealism r;
  r.blur_sigma_centre_px = -1;
  EXPECT_FALSE(r.Check(&why));
  EXPECT_NE(why.find("blur_sigma"), std::string::npos);
  r = CameraRealism();
  r.vignetting = VignettingModel::kPolynomial;
  r.vignetting_coefficients = {-1.5, 0, 0};  // negative at the corner
  EXPECT_FALSE(r.Check(&why));
  EXPECT_NE(why.find("vignetting"), std::string::npos);
  r = CameraRealism();
  r.jpeg_quality = 101;
  EXPECT_FALSE(r.Check(&why));
  r = CameraRealism();
  r.gamma = 0.0;
  EXPECT_FALSE(r.Check(&why));
  BoardPrint p;
  EXPECT_TRUE(p.Check(&why));
  p.warp_x_m = 0.2;  // 20 cm: metres, not millimetres
  EXPECT_FALSE(p.Check(&why));
  BoardRenderOptions o;
  o.print = p;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("print"), std::string::npos);
}

}  // namespace
}  // namespace mmcal
