// The camera model between the ideal image and the file (camera_realism.h):
// vignetting, the per-pixel Gaussian blur (lens and thin-lens defocus),
// photon or Gaussian sensor noise, the tone curve, 8-bit quantisation and
// the JPEG round trip; and the printed board's warp and scale.
#include "datasets/camera_realism.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>

#include "calib/core/parallel.h"
#include "calib/core/stats.h"

namespace mmcal {
namespace {

// Blur sigmas are quantised to 1/kSigmaSteps px for the kernel table.
constexpr int kSigmaSteps = 128;
// Kernels reach this many sigmas each side.
constexpr double kKernelSigmas = 4.0;

// Normalised Gaussian kernels, one per quantised sigma, built on demand.
class KernelTable {
 public:
  // Index of sigma (pixels) in the table; 0 is the identity.
  static int IndexOf(double sigma_px) {
    const double s = std::clamp(sigma_px, 0.0, kMaxBlurSigmaPx);
    return static_cast<int>(std::lround(s * kSigmaSteps));
  }
  void Require(int index) {
    if (index >= static_cast<int>(kernels_.size())) {
      kernels_.resize(index + 1);
    }
    std::vector<double>& k = kernels_[index];
    if (!k.empty()) return;
    const double sigma = static_cast<double>(index) / kSigmaSteps;
    if (index == 0) {
      k = {1.0};
      return;
    }
    const int radius = static_cast<int>(std::ceil(kKernelSigmas * sigma));
    k.resize(2 * radius + 1);
    double sum = 0.0;
    for (int i = -radius; i <= radius; ++i) {
      k[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
      sum += k[i + radius];
    }
    for (double& w : k) w /= sum;
  }
  const std::vector<double>& operator[](int index) const {
    return kernels_[index];
  }

 private:
  std::vector<std::vector<double>> kernels_;
};

// The largest distance from the principal point to a pixel centre.
double MaxRadiusPx(const CameraIntrinsics& camera) {
  double r = 0.0;
  for (double u : {0.0, camera.width - 1.0}) {
    for (double v : {0.0, camera.height - 1.0}) {
      r = std::max(r, std::hypot(u - camera.cx(), v - camera.cy()));
    }
  }
  return std::max(r, 1.0);
}

// One separable pass of the per-pixel Gaussian: along rows (horizontal) or
// columns, each output pixel weighting its neighbours with its own kernel,
// the border replicated.
void BlurPass(const std::vector<double>& in, const std::vector<int>& sigma,
              const KernelTable& table, int width, int height, int channels,
              bool horizontal, int threads, std::vector<double>* out) {
  out->assign(in.size(), 0.0);
  ParallelFor(height, threads, [&](int v) {
    for (int u = 0; u < width; ++u) {
      const size_t p = static_cast<size_t>(v) * width + u;
      const std::vector<double>& k = table[sigma[p]];
      const int radius = static_cast<int>(k.size() / 2);
      for (int ch = 0; ch < channels; ++ch) {
        double sum = 0.0;
        for (int i = -radius; i <= radius; ++i) {
          const int uu = horizontal ? std::clamp(u + i, 0, width - 1) : u;
          const int vv = horizontal ? v : std::clamp(v + i, 0, height - 1);
          sum += k[i + radius] *
                 in[(static_cast<size_t>(vv) * width + uu) * channels + ch];
        }
        (*out)[p * channels + ch] = sum;
      }
    }
  });
}

// Steps 1 and 2: vignetting and blur, in place.
void ApplyOptics(const IdealImage& ideal, const CameraIntrinsics& camera,
                 const CameraRealism& realism, int threads,
                 std::vector<double>* level) {
  const int w = ideal.width, h = ideal.height, c = ideal.channels;
  const double r_max = MaxRadiusPx(camera);
  const auto radius = [&](int u, int v) {
    return std::hypot(u - camera.cx(), v - camera.cy()) / r_max;
  };
  if (realism.vignetting != VignettingModel::kNone) {
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const size_t p = static_cast<size_t>(v) * w + u;
        const double tan2 = realism.NeedsRayAngles() ? ideal.ray_tan2[p] : 0.0;
        const double f = std::isfinite(tan2)
                             ? realism.VignettingFactor(radius(u, v), tan2)
                             : 0.0;
        for (int ch = 0; ch < c; ++ch) (*level)[p * c + ch] *= f;
      }
    }
  }
  const bool lens_blur =
      realism.blur_sigma_centre_px > 0 || realism.blur_sigma_corner_px > 0;
  if (!lens_blur && !realism.defocus) return;
  std::vector<int> sigma(static_cast<size_t>(w) * h, 0);
  KernelTable table;
  table.Require(0);
  bool any = false;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const size_t p = static_cast<size_t>(v) * w + u;
      const double lens = realism.LensSigmaPx(radius(u, v));
      const double coc = realism.defocus ? realism.CircleOfConfusionPx(
                                               ideal.depth_m[p], camera.fx())
                                         : 0.0;
      const double s = std::sqrt(lens * lens + 0.0625 * coc * coc);
      sigma[p] = KernelTable::IndexOf(s);
      table.Require(sigma[p]);
      any |= sigma[p] != 0;
    }
  }
  if (!any) return;
  std::vector<double> tmp;
  BlurPass(*level, sigma, table, w, h, c, /*horizontal=*/true, threads, &tmp);
  BlurPass(tmp, sigma, table, w, h, c, /*horizontal=*/false, threads, level);
}

// Steps 3 to 5: sensor noise, tone curve, 8 bits.
cv::Mat ApplySensor(const std::vector<double>& level, int w, int h, int c,
                    const CameraRealism& realism, double gaussian_noise_sigma,
                    uint64_t seed, int threads) {
  cv::Mat image(h, w, c == 3 ? CV_8UC3 : CV_8UC1);
  const bool photon = realism.sensor_noise == SensorNoiseModel::kPhoton;
  const double inv_gamma = 1.0 / realism.gamma;
  ParallelFor(h, threads, [&](int v) {
    std::mt19937_64 rng(
        SplitMix64(SplitMix64(seed) ^ static_cast<uint64_t>(v)));
    std::normal_distribution<double> unit(0.0, 1.0);
    uint8_t* row = image.ptr<uint8_t>(v);
    for (int i = 0; i < w * c; ++i) {
      double dn = level[static_cast<size_t>(v) * w * c + i];
      if (photon) {
        const double mean_e = std::max(0.0, dn) / realism.gain_dn_per_e;
        double e = 0.0;
        if (mean_e > kPoissonExactMaxE) {
          e = mean_e + std::sqrt(mean_e) * unit(rng);
        } else if (mean_e > 0.0) {
          e = static_cast<double>(
              std::poisson_distribution<int64_t>(mean_e)(rng));
        }
        e = std::min(e, realism.full_well_e);
        e += realism.read_noise_e * unit(rng);
        dn = e * realism.gain_dn_per_e;
      } else if (gaussian_noise_sigma > 0.0) {
        dn += gaussian_noise_sigma * unit(rng);
      }
      dn = std::clamp(dn, 0.0, 255.0);
      if (realism.gamma != 1.0) dn = 255.0 * std::pow(dn / 255.0, inv_gamma);
      row[i] =
          static_cast<uint8_t>(std::clamp(std::lround(dn), long{0}, long{255}));
    }
  });
  return image;
}

}  // namespace

bool CameraRealism::Check(std::string* why) const {
  std::ostringstream s;
  if (!InClosedRange(blur_sigma_centre_px, 0, 8) ||
      !InClosedRange(blur_sigma_corner_px, 0, 8)) {
    s << "blur_sigma_centre_px and blur_sigma_corner_px must be in [0, 8] "
         "px";
  } else if (!InClosedRange(focus_distance_m, 0.05, 1000)) {
    s << "focus_distance_m must be in [0.05, 1000] m, got " << focus_distance_m;
  } else if (!InClosedRange(f_number, 0.5, 32)) {
    s << "f_number must be in [0.5, 32], got " << f_number;
  } else if (!InClosedRange(pixel_pitch_um, 0.5, 50)) {
    s << "pixel_pitch_um must be in [0.5, 50] um, got " << pixel_pitch_um;
  } else if (!InClosedRange(full_well_e, 100, 1e7)) {
    s << "full_well_e must be in [100, 1e7] electrons, got " << full_well_e;
  } else if (!InClosedRange(gain_dn_per_e, 1e-5, 10)) {
    s << "gain_dn_per_e must be in [1e-5, 10] grey levels per electron, got "
      << gain_dn_per_e;
  } else if (!InClosedRange(read_noise_e, 0, 1000)) {
    s << "read_noise_e must be in [0, 1000] electrons, got " << read_noise_e;
  } else if (!InClosedRange(gamma, 0.2, 5)) {
    s << "gamma must be in [0.2, 5], got " << gamma;
  } else if (jpeg_quality < 0 || jpeg_quality > 100) {
    s << "jpeg_quality must be in [0, 100] (0: no JPEG), got " << jpeg_quality;
  } else {
    for (int i = 0; i <= 100; ++i) {
      const double r2 = (i / 100.0) * (i / 100.0);
      const auto& a = vignetting_coefficients;
      const double f = 1 + r2 * (a[0] + r2 * (a[1] + r2 * a[2]));
      if (!InClosedRange(f, 1e-3, 2)) {
        s << "vignetting_coefficients must keep 1 + a1 r^2 + a2 r^4 + a3 r^6 "
             "in (0, 2] for r in [0, 1], got "
          << f << " at r = " << i / 100.0;
        break;
      }
    }
  }
  if (why) *why = s.str();
  return s.str().empty();
}

bool CameraRealism::Active() const {
  return blur_sigma_centre_px > 0 || blur_sigma_corner_px > 0 || defocus ||
         sensor_noise != SensorNoiseModel::kGaussian ||
         vignetting != VignettingModel::kNone || gamma != 1.0 ||
         jpeg_quality > 0;
}

bool CameraRealism::IsDefault() const {
  const CameraRealism d;
  return blur_sigma_centre_px == d.blur_sigma_centre_px &&
         blur_sigma_corner_px == d.blur_sigma_corner_px &&
         defocus == d.defocus && focus_distance_m == d.focus_distance_m &&
         f_number == d.f_number && pixel_pitch_um == d.pixel_pitch_um &&
         sensor_noise == d.sensor_noise && full_well_e == d.full_well_e &&
         gain_dn_per_e == d.gain_dn_per_e && read_noise_e == d.read_noise_e &&
         vignetting == d.vignetting &&
         vignetting_coefficients == d.vignetting_coefficients &&
         gamma == d.gamma && jpeg_quality == d.jpeg_quality;
}

double CameraRealism::LensSigmaPx(double r) const {
  return blur_sigma_centre_px +
         (blur_sigma_corner_px - blur_sigma_centre_px) * r * r;
}

double CameraRealism::CircleOfConfusionPx(double depth_m, double fx_px) const {
  if (!defocus) return 0.0;
  const double pitch_m = pixel_pitch_um * 1e-6;
  const double f_m = fx_px * pitch_m;
  const double aperture_m = f_m / f_number;
  if (!(focus_distance_m > f_m)) return 0.0;  // Check() keeps s_f >> f
  const double s = std::max(depth_m, f_m * 1.001);
  // |s - s_f| / s, with its limit 1 at infinity.
  const double relative =
      std::isfinite(s) ? std::abs(s - focus_distance_m) / s : 1.0;
  return aperture_m * f_m / (focus_distance_m - f_m) * relative / pitch_m;
}

double CameraRealism::VignettingFactor(double r, double ray_tan2) const {
  switch (vignetting) {
    case VignettingModel::kNone:
      return 1.0;
    case VignettingModel::kCos4: {
      const double cos2 = 1.0 / (1.0 + ray_tan2);
      return cos2 * cos2;
    }
    case VignettingModel::kPolynomial: {
      const auto& a = vignetting_coefficients;
      const double r2 = r * r;
      return 1 + r2 * (a[0] + r2 * (a[1] + r2 * a[2]));
    }
  }
  return 1.0;
}

cv::Mat FinishImage(const IdealImage& ideal, const CameraIntrinsics& camera,
                    const CameraRealism& realism, double gaussian_noise_sigma,
                    uint64_t seed, int threads) {
  std::string why;
  CHECK(realism.Check(&why)) << why;
  const size_t pixels = static_cast<size_t>(ideal.width) * ideal.height;
  CHECK(ideal.channels == 1 || ideal.channels == 3);
  CHECK_EQ(ideal.level.size(), pixels * ideal.channels);
  if (realism.NeedsRayAngles()) CHECK_EQ(ideal.ray_tan2.size(), pixels);
  if (realism.NeedsDepth()) CHECK_EQ(ideal.depth_m.size(), pixels);
  std::vector<double> level = ideal.level;
  ApplyOptics(ideal, camera, realism, threads, &level);
  cv::Mat image = ApplySensor(level, ideal.width, ideal.height, ideal.channels,
                              realism, gaussian_noise_sigma, seed, threads);
  if (realism.jpeg_quality > 0) {
    std::vector<uchar> bytes;
    CHECK(cv::imencode(".jpg", image, bytes,
                       {cv::IMWRITE_JPEG_QUALITY, realism.jpeg_quality}));
    image = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
    CHECK_EQ(image.channels(), ideal.channels);
  }
  return image;
}

bool BoardPrint::Check(std::string* why) const {
  std::ostringstream s;
  if (!InClosedRange(warp_x_m, -0.05, 0.05) ||
      !InClosedRange(warp_y_m, -0.05, 0.05)) {
    s << "warp_x_m and warp_y_m must be in [-0.05, 0.05] m";
  } else if (!InClosedRange(scale_error, -0.05, 0.05)) {
    s << "scale_error must be in [-0.05, 0.05], got " << scale_error;
  } else if (!InClosedRange(twist_m, -0.05, 0.05)) {
    s << "twist_m must be in [-0.05, 0.05] m, got " << twist_m;
  } else if (!InClosedRange(flex_sigma_m, 0.0, 0.01)) {
    s << "flex_sigma_m must be in [0, 0.01] m, got " << flex_sigma_m;
  } else if (!InClosedRange(position_jitter_m, 0.0, 0.002)) {
    s << "position_jitter_m must be in [0, 0.002] m, got " << position_jitter_m;
  }
  if (why) *why = s.str();
  return s.str().empty();
}

BoardWarp::BoardWarp(const TargetSpec& target, const BoardPrint& print)
    : print_(print),
      shape_(target.CornerPointsInBoard()),
      pitch_m_(target.type == TargetType::kChessboard
                   ? target.square_size_m
                   : target.tag_size_m * (1.0 + target.tag_spacing)) {}

Eigen::Vector2d BoardWarp::NodeJitterM(int64_t i, int64_t j) const {
  // Two standard normals by Box-Muller from a hash of (seed, i, j).
  uint64_t h =
      SplitMix64(print_.jitter_seed ^
                 SplitMix64(static_cast<uint64_t>(i) * 0x9E3779B97F4A7C15ull ^
                            SplitMix64(static_cast<uint64_t>(j))));
  const double u1 = (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53;
  h = SplitMix64(h);
  const double u2 = static_cast<double>(h >> 11) * 0x1.0p-53;
  const double r = print_.position_jitter_m * std::sqrt(-2.0 * std::log(u1));
  const double bound = print_.JitterBoundM();
  return Eigen::Vector2d(
      std::clamp(r * std::cos(2 * M_PI * u2), -bound, bound),
      std::clamp(r * std::sin(2 * M_PI * u2), -bound, bound));
}

Eigen::Vector2d BoardWarp::JitterM(double x, double y) const {
  if (!print_.Jittered()) return Eigen::Vector2d::Zero();
  const double gx = x / pitch_m_, gy = y / pitch_m_;
  const double fx = std::floor(gx), fy = std::floor(gy);
  const double ax = gx - fx, ay = gy - fy;
  const int64_t i = static_cast<int64_t>(fx), j = static_cast<int64_t>(fy);
  return (1 - ax) * (1 - ay) * NodeJitterM(i, j) +
         ax * (1 - ay) * NodeJitterM(i + 1, j) +
         (1 - ax) * ay * NodeJitterM(i, j + 1) +
         ax * ay * NodeJitterM(i + 1, j + 1);
}

Eigen::Vector2d BoardWarp::NominalOfPrinted(double x, double y) const {
  const Eigen::Vector2d p(x, y);
  if (!print_.Jittered()) return p;
  // Each step shrinks the error by d's slope, at most ~4 sigma / pitch
  // (< 0.3 for the largest jitter over a 25 mm square): 6 steps < 1e-3 of
  // the jitter.
  constexpr int kSteps = 6;
  Eigen::Vector2d q = p;
  for (int k = 0; k < kSteps; ++k) q = p - JitterM(q.x(), q.y());
  return q;
}

double BoardWarp::ZInBoardM(double x, double y) const {
  const Eigen::Vector3d modes = shape_.FlexModes(x, y);
  const double z = print_.warp_x_m * modes.x() + print_.warp_y_m * modes.y();
  return print_.twist_m == 0.0 ? z : z + print_.twist_m * modes.z();
}

BoardPrint ViewBoardPrint(const BoardPrint& board, uint64_t seed, int view) {
  BoardPrint print = board;
  print.flex_sigma_m = 0.0;
  if (board.flex_sigma_m == 0.0) return print;
  std::mt19937_64 rng(
      SplitMix64(SplitMix64(seed) ^ SplitMix64(static_cast<uint64_t>(view))));
  std::normal_distribution<double> flex(0.0, board.flex_sigma_m);
  print.warp_x_m += flex(rng);
  print.warp_y_m += flex(rng);
  print.twist_m += flex(rng);
  return print;
}

Eigen::Vector3d BoardWarp::PointInBoard(double x, double y) const {
  const double k = 1.0 + print_.scale_error;
  const Eigen::Vector2d d = JitterM(x, y);
  return Eigen::Vector3d(k * (x + d.x()), k * (y + d.y()), ZInBoardM(x, y));
}

std::vector<Eigen::Vector3d> PrintedCornerPointsInBoard(
    const TargetSpec& target, const BoardPrint& print) {
  std::vector<Eigen::Vector3d> corners = target.CornerPointsInBoard();
  if (print.IsDefault()) return corners;
  const BoardWarp warp(target, print);
  for (Eigen::Vector3d& p : corners) p = warp.PointInBoard(p.x(), p.y());
  return corners;
}

}  // namespace mmcal
