// Renders calibration-target images (board_renderer.h): the printed
// intensity of a chessboard or AprilGrid on its board plane, and the
// ray-casting, area-sampling renderer that images it through a camera.
#include "datasets/board_renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <glog/logging.h>

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
}

#include "calib/core/stats.h"
#include "datasets/lens_rays.h"

namespace mmcal {
namespace {

// tag36h11 has this many codes (target.h limits an AprilGrid to it).
constexpr int kTag36h11Codes = 587;
// Fixed-point steps of a ray's meeting with the warped board: each shrinks
// the error by the warp's slope times the ray's tan of incidence (< 0.1 for
// a sag of a few mm at 60 deg), so 5 leave < 1e-5 of the sag.
constexpr int kWarpIterations = 5;

// The 8-bit image of the present renderer: one N(0, noise_sigma^2) draw a
// pixel in raster order from one generator seeded by `seed`, added to the
// ideal level and rounded; the bytes of the renderer before camera realism.
cv::Mat QuantiseWithGaussianNoise(const IdealImage& ideal, double noise_sigma,
                                  uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> unit_noise(0.0, 1.0);
  cv::Mat image(ideal.height, ideal.width, CV_8UC1);
  for (int v = 0; v < ideal.height; ++v) {
    uint8_t* row = image.ptr<uint8_t>(v);
    const double* mean = &ideal.level[static_cast<size_t>(v) * ideal.width];
    for (int u = 0; u < ideal.width; ++u) {
      const double noisy =
          noise_sigma > 0.0 ? mean[u] + noise_sigma * unit_noise(rng) : mean[u];
      row[u] = static_cast<uint8_t>(
          std::clamp(std::lround(noisy), long{0}, long{255}));
    }
  }
  return image;
}

}  // namespace

bool BoardRenderOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (supersampling < 1 || supersampling > 16) {
    s << "supersampling must be in [1, 16], got " << supersampling;
  } else if (!InClosedRange(black, 0, 255) || !InClosedRange(white, 0, 255) ||
             !InClosedRange(background, 0, 255)) {
    s << "black, white and background must be grey levels in [0, 255]";
  } else if (!InClosedRange(noise_sigma, 0, 100)) {
    s << "noise_sigma must be in [0, 100] grey levels, got " << noise_sigma;
  } else if (first_tag_id < 0 || first_tag_id >= kTag36h11Codes) {
    s << "first_tag_id must be in [0, " << kTag36h11Codes << "), got "
      << first_tag_id;
  } else if (std::string sub; !realism.Check(&sub)) {
    s << "realism: " << sub;
  } else if (!print.Check(&sub)) {
    s << "print: " << sub;
  }
  if (why) *why = s.str();
  return s.str().empty();
}

BoardAlbedo::BoardAlbedo(const TargetSpec& target,
                         const BoardRenderOptions& options)
    : target_(target),
      black_(options.black),
      white_(options.white),
      background_(options.background) {
  std::string why;
  CHECK(target.Check(&why)) << why;
  CHECK(options.Check(&why)) << why;
  if (target.type != TargetType::kAprilGrid) return;
  CHECK_LE(options.first_tag_id + target.NumTags(), kTag36h11Codes)
      << "first_tag_id + rows * cols exceeds the tag36h11 codes";
  apriltag_family_t* family = tag36h11_create();
  cells_per_tag_ = family->width_at_border;
  const int n = cells_per_tag_;
  tag_cells_.assign(static_cast<size_t>(target.NumTags()) * n * n, false);
  for (int tag = 0; tag < target.NumTags(); ++tag) {
    const uint64_t code = family->codes[options.first_tag_id + tag];
    for (uint32_t i = 0; i < family->nbits; ++i) {
      const bool white = (code >> (family->nbits - 1 - i)) & 1u;
      tag_cells_[(tag * n + family->bit_y[i]) * n + family->bit_x[i]] = white;
    }
  }
  tag36h11_destroy(family);
}

double BoardAlbedo::MinPieceM() const {
  const TargetSpec& t = target_;
  if (t.type == TargetType::kChessboard) return t.square_size_m;
  const double cell = t.tag_size_m / cells_per_tag_;
  const double gap = t.tag_size_m * t.tag_spacing;
  return gap > 0.0 ? std::min(cell, gap) : cell;
}

double BoardAlbedo::operator()(double x, double y) const {
  const TargetSpec& t = target_;
  if (t.type == TargetType::kChessboard) {
    // Squares (i, j), i in [0, rows], j in [0, cols]; square (i, j) spans
    // x in [(j-1)s, js], y in [(i-1)s, is] and is black when i + j is even.
    const double s = t.square_size_m;
    const double j = std::floor(x / s) + 1;
    const double i = std::floor(y / s) + 1;
    if (!(i >= -1 && j >= -1 && i <= t.rows + 1 && j <= t.cols + 1)) {
      return background_;  // also far off (and NaN): no int overflow below
    }
    if (i < 0 || j < 0 || i > t.rows || j > t.cols) return white_;
    return (static_cast<int>(i) + static_cast<int>(j)) % 2 == 0 ? black_
                                                                : white_;
  }
  // AprilGrid: each tag is a cells_per_tag_ x cells_per_tag_ square of edge
  // tag_size_m (the black border square), printed upright with board y up,
  // so the tag's cell row 0 (top of the printed tag) is at its largest y.
  const double s = t.tag_size_m;
  const double pitch = s * (1.0 + t.tag_spacing);
  const double width = t.cols * pitch - (pitch - s);
  const double height = t.rows * pitch - (pitch - s);
  if (!(x >= -s && y >= -s && x <= width + s && y <= height + s)) {
    return background_;
  }
  const int col = static_cast<int>(std::floor(x / pitch));
  const int row = static_cast<int>(std::floor(y / pitch));
  const double lx = x - col * pitch;
  const double ly = y - row * pitch;
  if (col < 0 || row < 0 || col >= t.cols || row >= t.rows || lx >= s ||
      ly >= s) {
    return white_;
  }
  const int n = cells_per_tag_;
  const int cx = std::min(static_cast<int>(lx / s * n), n - 1);
  const int cy = n - 1 - std::min(static_cast<int>(ly / s * n), n - 1);
  const int tag = row * t.cols + col;
  return tag_cells_[(tag * n + cy) * n + cx] ? white_ : black_;
}

PrintedAlbedo::PrintedAlbedo(const TargetSpec& target,
                             const BoardRenderOptions& options)
    : albedo_(target, options),
      warp_(target, options.print),
      inv_scale_(1.0 / (1.0 + options.print.scale_error)),
      jittered_(options.print.Jittered()),
      jitter_bound_m_(options.print.JitterBoundM()),
      box_test_(2.0 * jitter_bound_m_ < albedo_.MinPieceM()) {}

double PrintedAlbedo::operator()(double x, double y) const {
  x *= inv_scale_;
  y *= inv_scale_;
  if (!jittered_) return albedo_(x, y);
  // The nominal point q of the printed p = (x, y) is within the bound b of
  // p per axis: where the box p +- b reads one grey, so does q
  // (BoardAlbedo::MinPieceM); only near the pattern's edges is q found.
  const double b = jitter_bound_m_;
  const double a = albedo_(x - b, y - b);
  if (box_test_ && albedo_(x + b, y - b) == a && albedo_(x - b, y + b) == a &&
      albedo_(x + b, y + b) == a) {
    return a;
  }
  const Eigen::Vector2d q = warp_.NominalOfPrinted(x, y);
  return albedo_(q.x(), q.y());
}

double PrintedAlbedo::ByInversion(double x, double y) const {
  const Eigen::Vector2d q =
      warp_.NominalOfPrinted(x * inv_scale_, y * inv_scale_);
  return albedo_(q.x(), q.y());
}

cv::Mat RenderBoardImage(const TargetSpec& target,
                         const CameraIntrinsics& camera,
                         const Rigid3d& cam_from_board,
                         const BoardRenderOptions& options) {
  // LensRays CHECKs the image size and the focal lengths.
  return RenderBoardImage(target, LensRays(camera), cam_from_board, options);
}

cv::Mat RenderBoardImage(const TargetSpec& target, const LensRays& lens,
                         const Rigid3d& cam_from_board,
                         const BoardRenderOptions& options) {
  const CameraIntrinsics& camera = lens.camera();
  const PrintedAlbedo albedo(target, options);  // checks target and options
  const int width = camera.width, height = camera.height;
  const int n = options.supersampling;
  const double background = options.background;

  // board (x, y, 1) -> ray (xn, yn, 1) scaled by the depth, and back. The
  // third component of G * ray is 1 / depth: not positive where the ray
  // misses the plane (parallel to it or meeting it behind the camera).
  const Eigen::Matrix3d R = cam_from_board.rotation.toRotationMatrix();
  Eigen::Matrix3d N;
  N << R.col(0), R.col(1), cam_from_board.translation;
  const Eigen::Matrix3d G = N.inverse();
  // The print (camera_realism.h): the pattern at nominal (x, y) lies at
  // (1 + scale_error) (x, y) on the board and, when warped, off its plane
  // by the warp; a warped board's ray meets it by fixed-point steps from
  // the plane's meeting. With the default print inv_scale is 1 and the
  // albedo is read where it always was.
  const BoardWarp& warp = albedo.warp();
  const bool warped = options.print.Warped();
  const double inv_scale = albedo.inv_scale();
  const Eigen::Matrix3d board_from_cam_r = R.transpose();
  const Eigen::Vector3d origin_in_board =
      -(board_from_cam_r * cam_from_board.translation);
  const auto albedo_of_ray = [&](const Eigen::Vector2d& ray) {
    const double bx = G(0, 0) * ray.x() + G(0, 1) * ray.y() + G(0, 2);
    const double by = G(1, 0) * ray.x() + G(1, 1) * ray.y() + G(1, 2);
    const double bw = G(2, 0) * ray.x() + G(2, 1) * ray.y() + G(2, 2);
    if (!(bw > 0.0)) return background;
    double x = bx / bw, y = by / bw;
    if (warped) {
      const Eigen::Vector3d d =
          board_from_cam_r * Eigen::Vector3d(ray.x(), ray.y(), 1.0);
      for (int it = 0; it < kWarpIterations; ++it) {
        const double z = warp.ZInBoardM(x * inv_scale, y * inv_scale);
        const double t = (z - origin_in_board.z()) / d.z();
        x = origin_in_board.x() + t * d.x();
        y = origin_in_board.y() + t * d.y();
      }
    }
    return albedo(x, y);
  };
  // Camera z of the board plane along a ray (+inf where it misses), for
  // the defocus.
  const auto depth_of_ray = [&](const Eigen::Vector2d& ray) {
    const double bw = G(2, 0) * ray.x() + G(2, 1) * ray.y() + G(2, 2);
    return LensRays::Valid(ray) && bw > 0.0
               ? 1.0 / bw
               : std::numeric_limits<double>::infinity();
  };

  // Two rows of pixel corners, (w + 1) each, and the printed intensity
  // their rays see.
  std::vector<Eigen::Vector2d> rays_top(width + 1), rays_bottom(width + 1);
  std::vector<double> albedo_top(width + 1), albedo_bottom(width + 1);
  const auto fill_corner_row = [&](int i, std::vector<Eigen::Vector2d>* rays,
                                   std::vector<double>* albedos) {
    lens.CornerRow(i, rays->data());
    for (int j = 0; j <= width; ++j) {
      (*albedos)[j] =
          LensRays::Valid((*rays)[j]) ? albedo_of_ray((*rays)[j]) : background;
    }
  };
  fill_corner_row(0, &rays_bottom, &albedo_bottom);

  // The ideal image: each pixel's area-sampled mean, and what the realism
  // needs of its centre ray.
  const CameraRealism& realism = options.realism;
  IdealImage ideal;
  ideal.width = width;
  ideal.height = height;
  ideal.level.resize(static_cast<size_t>(width) * height);
  if (realism.NeedsRayAngles()) ideal.ray_tan2.resize(ideal.level.size());
  if (realism.NeedsDepth()) ideal.depth_m.resize(ideal.level.size());
  const double step = 1.0 / n;
  for (int v = 0; v < height; ++v) {
    std::swap(rays_top, rays_bottom);
    std::swap(albedo_top, albedo_bottom);
    fill_corner_row(v + 1, &rays_bottom, &albedo_bottom);
    double* row = &ideal.level[static_cast<size_t>(v) * width];
    for (int u = 0; u < width; ++u) {
      const double a = albedo_top[u];
      double mean = a;
      if (albedo_top[u + 1] != a || albedo_bottom[u] != a ||
          albedo_bottom[u + 1] != a) {
        double sum = 0.0;
        for (int si = 0; si < n; ++si) {
          const double b = (si + 0.5) * step;
          for (int sj = 0; sj < n; ++sj) {
            const double c = (sj + 0.5) * step;
            const Eigen::Vector2d ray =
                lens.Sample(rays_top.data(), rays_bottom.data(), u, v, c, b);
            sum += LensRays::Valid(ray) ? albedo_of_ray(ray) : background;
          }
        }
        mean = sum / (n * n);
      }
      row[u] = mean;
      if (realism.NeedsRayAngles() || realism.NeedsDepth()) {
        const size_t p = static_cast<size_t>(v) * width + u;
        const Eigen::Vector2d centre =
            lens.Sample(rays_top.data(), rays_bottom.data(), u, v, 0.5, 0.5);
        if (realism.NeedsRayAngles()) {
          ideal.ray_tan2[p] = static_cast<float>(centre.squaredNorm());
        }
        if (realism.NeedsDepth()) {
          ideal.depth_m[p] = static_cast<float>(depth_of_ray(centre));
        }
      }
    }
  }
  if (realism.Active()) {
    return FinishImage(ideal, camera, realism, options.noise_sigma,
                       options.seed, /*threads=*/1);
  }

  // Every effect off: the noise and rounding of before.
  return QuantiseWithGaussianNoise(ideal, options.noise_sigma, options.seed);
}

}  // namespace mmcal
