#include "calib/cloud/colorizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <thread>

#include <Eigen/Cholesky>
#include <glog/logging.h>

#include "calib/core/parallel.h"

#include <sys/mman.h>

namespace mmcal {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Runs fn(t) for t in [0, threads): threads - 1 new threads and the caller
// (chunk 0). The colouriser needs a fixed split into contiguous chunks (each
// t owns its depth grid). Not ParallelFor (calib/core/parallel.h), which leaves
// the caller idle: with it a one-shot colouring of 2 M points took ~30 %
// longer (bench/colorize_bench, "one-shot").
template <typename Fn>
void RunOnThreads(int threads, const Fn& fn) {
  if (threads <= 1) {
    fn(0);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) pool.emplace_back([&fn, t] { fn(t); });
  fn(0);
  for (std::thread& th : pool) th.join();
}

// Chunk t of [0, n) split in `parts` nearly equal contiguous ranges.
size_t ChunkBegin(size_t n, int parts, int t) {
  return static_cast<size_t>((static_cast<unsigned __int128>(n) * t) / parts);
}

constexpr uint8_t kFlagColoured = static_cast<uint8_t>(ColourFlag::kColoured);
constexpr uint8_t kFlagOutOfView = static_cast<uint8_t>(ColourFlag::kOutOfView);
constexpr uint8_t kFlagBehind = static_cast<uint8_t>(ColourFlag::kBehind);
constexpr uint8_t kFlagOccluded = static_cast<uint8_t>(ColourFlag::kOccluded);
constexpr uint8_t kFlagInvalid = static_cast<uint8_t>(ColourFlag::kInvalid);

bool FiniteNonNegative(double x) { return std::isfinite(x) && x >= 0.0; }

}  // namespace

// The two passes are compiled twice: for the x86-64 baseline (SSE2, 4
// floats an instruction) and for AVX2 (8 floats), chosen at run time. Both
// use the same IEEE single-precision operations (no FMA: -std=c++17 does
// not contract a * b + c), so they give the same bits.
#if defined(__GNUC__) && defined(__x86_64__)
#define MMCAL_COLORIZER_AVX2 1
#define MMCAL_ALWAYS_INLINE __attribute__((always_inline)) inline
#define MMCAL_TARGET_AVX2 __attribute__((target("avx2")))
#else
#define MMCAL_COLORIZER_AVX2 0
#define MMCAL_ALWAYS_INLINE inline
#define MMCAL_TARGET_AVX2
#endif

void* AllocateBulk(size_t bytes) {
  if (bytes == 0) bytes = 1;
  constexpr size_t kHugePage = size_t{2} << 20;
  if (bytes < kHugePage) {
    void* p = std::malloc(bytes);
    if (p == nullptr) throw std::bad_alloc();
    return p;
  }
  const size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (p == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, rounded, MADV_HUGEPAGE);  // a hint: failure changes nothing
#endif
  return p;
}

// The camera in float, and the projection both passes run (pass 2 repeats
// it rather than storing 12 bytes a point between the passes: recomputing
// is cheaper than the memory, see docs/evaluation.md, "Colouring" > "Speed").
// Without distortion the coefficients are zero and r2_max is the largest float.
struct Colorizer::FloatCamera {
  float r[9], t[3];
  float fx, fy, cx, cy, k1, k2, k3, p1, p2;
  float z_min, r2_max;
  float u_lo, u_hi, v_lo, v_hi;

  // Transform, cull and project n <= kBlock points (cloud frame, x y z):
  // u, v, z and the flag (uint8 ColourFlag values; kColoured means in
  // view). Written without branches so that the
  // compiler vectorises it (SSE2 on any x86-64: 4 points an instruction;
  // GCC if-converts the float compares only with -fno-trapping-math, which
  // calib/CMakeLists.txt sets for this file: no FP exception is relied on).
  // Paper mode runs it with zero distortion coefficients, which leave x, y
  // unchanged exactly, and r2_max is the largest float.
  static constexpr int kBlock = 256;
  MMCAL_ALWAYS_INLINE void ProjectBlock(const float* __restrict xyz, int n,
                                        float* __restrict u_out,
                                        float* __restrict v_out,
                                        float* __restrict z_out,
                                        int32_t* __restrict flag_out) const {
    const float r0 = r[0], r1 = r[1], r2 = r[2], r3 = r[3], r4 = r[4],
                r5 = r[5], r6 = r[6], r7 = r[7], r8 = r[8];
    const float t0 = t[0], t1 = t[1], t2 = t[2];
    // Deinterleaved first: the main loop then runs on unit strides.
    float xs[kBlock], ys[kBlock], zs[kBlock];
    for (int j = 0; j < n; ++j) {
      xs[j] = xyz[3 * j];
      ys[j] = xyz[3 * j + 1];
      zs[j] = xyz[3 * j + 2];
    }
    for (int j = 0; j < n; ++j) {
      const float px = xs[j], py = ys[j], pz = zs[j];
      const float sum = px + py + pz;
      const bool finite = sum - sum == 0.0f;  // false for inf and NaN
      const float x_c = r0 * px + r1 * py + r2 * pz + t0;
      const float y_c = r3 * px + r4 * py + r5 * pz + t1;
      const float z_c = r6 * px + r7 * py + r8 * pz + t2;
      const bool in_front = z_c > z_min;
      const float iz = 1.0f / (in_front ? z_c : 1.0f);
      const float x = x_c * iz, y = y_c * iz;
      const float rr = x * x + y * y;
      const float radial = 1.0f + rr * (k1 + rr * (k2 + rr * k3));
      const float xy2 = 2.0f * x * y;
      const float xd = x * radial + p1 * xy2 + p2 * (rr + 2.0f * x * x);
      const float yd = y * radial + p1 * (rr + 2.0f * y * y) + p2 * xy2;
      const float u = fx * xd + cx, v = fy * yd + cy;
      // Bitwise & (not &&): no short-circuit branches in the loop.
      const bool in_view = (rr <= r2_max) & (u >= u_lo) & (u <= u_hi) &
                           (v >= v_lo) & (v <= v_hi);
      u_out[j] = u;
      v_out[j] = v;
      z_out[j] = z_c;
      int32_t fl = in_view ? kFlagColoured : kFlagOutOfView;
      fl = in_front ? fl : kFlagBehind;
      flag_out[j] = finite ? fl : kFlagInvalid;
    }
  }

  // The depth cell of each point of a block: the cell of the pixel whose
  // square [k - 0.5, k + 0.5) holds (u, v), clamped to the grid (float
  // rounding of (u + 0.5) / cell may reach the edge); points not in view
  // get `outside`, a spare cell past the grid, so that the loops over the
  // cells need no branch.
  static MMCAL_ALWAYS_INLINE void CellBlock(
      const float* __restrict u, const float* __restrict v,
      const int32_t* __restrict f, int n, float inv_cell, int grid_w,
      int cx_max, int cy_max, int32_t outside, int32_t* __restrict cell) {
    for (int j = 0; j < n; ++j) {
      const bool in_view = f[j] == kFlagColoured;
      // In view, u >= -0.5 and v >= -0.5: the cell indices are >= 0. Out of
      // view they may be anything (NaN included): not converted.
      const float uu = in_view ? u[j] : 0.0f, vv = in_view ? v[j] : 0.0f;
      const int cx = std::min(static_cast<int>((uu + 0.5f) * inv_cell), cx_max);
      const int cy = std::min(static_cast<int>((vv + 0.5f) * inv_cell), cy_max);
      cell[j] = in_view ? cy * grid_w + cx : outside;
    }
  }

  // The passes for the CPU at hand (AVX2 when it has it, else the
  // baseline build); the same results either way.
  static void Pass1For(const Colorizer& c, size_t begin, size_t end,
                       const float* xyz, float* depth, uint8_t* flag,
                       float* xyz_out);
  static void Pass2For(const Colorizer& c, size_t begin, size_t end,
                       const float* xyz, const cv::Mat& image, uint8_t* flag,
                       uint8_t* rgb, float* sigma);
#if MMCAL_COLORIZER_AVX2
  MMCAL_TARGET_AVX2 static void Pass1Avx2(const Colorizer& c, size_t begin,
                                          size_t end, const float* xyz,
                                          float* depth, uint8_t* flag,
                                          float* xyz_out);
  MMCAL_TARGET_AVX2 static void Pass2Avx2(const Colorizer& c, size_t begin,
                                          size_t end, const float* xyz,
                                          const cv::Mat& image, uint8_t* flag,
                                          uint8_t* rgb, float* sigma);
#endif
};

Colorizer::FloatCamera Colorizer::Camera() const {
  FloatCamera c;
  std::copy(rot_, rot_ + 9, c.r);
  std::copy(trans_, trans_ + 3, c.t);
  c.fx = fx_;
  c.fy = fy_;
  c.cx = cx_;
  c.cy = cy_;
  c.k1 = k1_;
  c.k2 = k2_;
  c.k3 = k3_;
  c.p1 = p1_;
  c.p2 = p2_;
  c.z_min = static_cast<float>(options_.z_min_m);
  c.r2_max = static_cast<float>(std::min(
      r2_max_, static_cast<double>(std::numeric_limits<float>::max())));
  c.u_lo = u_lo_;
  c.u_hi = u_hi_;
  c.v_lo = v_lo_;
  c.v_hi = v_hi_;
  return c;
}

const char* ColourFlagName(ColourFlag flag) {
  switch (flag) {
    case ColourFlag::kColoured:
      return "coloured";
    case ColourFlag::kOutOfView:
      return "out_of_view";
    case ColourFlag::kBehind:
      return "behind";
    case ColourFlag::kOccluded:
      return "occluded";
    case ColourFlag::kInvalid:
      return "invalid";
  }
  return "unknown";
}

ColorizeOptions ColorizeOptions::Paper() {
  ColorizeOptions o;
  o.use_distortion = false;
  o.bilinear = false;
  o.occlusion_test = false;
  return o;
}

bool ColorizeOptions::Check(std::string* why) const {
  auto fail = [why](const std::string& m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (!(std::isfinite(z_min_m) && z_min_m > 0.0))
    return fail("z_min_m: expected a finite value > 0 m");
  if (depth_cell_px < 1 || depth_cell_px > 64)
    return fail("depth_cell_px: expected an integer in [1, 64]");
  if (occlusion_radius_cells < 0 || occlusion_radius_cells > 32)
    return fail("occlusion_radius_cells: expected an integer in [0, 32]");
  if (!FiniteNonNegative(occlusion_abs_tolerance_m))
    return fail("occlusion_abs_tolerance_m: expected a finite value >= 0 m");
  if (!FiniteNonNegative(occlusion_rel_tolerance))
    return fail("occlusion_rel_tolerance: expected a finite value >= 0");
  if (num_threads < 0) return fail("num_threads: expected >= 0 (0: all cores)");
  return true;
}

ProjectionCovariance ProjectionCovariance::FromPose(
    const Eigen::Matrix<double, 6, 6>& left_from_cloud) {
  ProjectionCovariance c;
  c.joint.topLeftCorner<6, 6>() = left_from_cloud;
  return c;
}

ProjectionCovariance ProjectionCovariance::FromPoseAndIntrinsics(
    const Eigen::Matrix<double, 6, 6>& left_from_cloud,
    const Eigen::Matrix4d& fx_fy_cx_cy) {
  ProjectionCovariance c = FromPose(left_from_cloud);
  c.joint.bottomRightCorner<4, 4>() = fx_fy_cx_cy;
  return c;
}

bool ProjectionCovariance::Check(std::string* why) const {
  auto fail = [why](const std::string& m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (!joint.allFinite()) return fail("covariance: non-finite entry");
  const double scale = joint.cwiseAbs().maxCoeff();
  if (scale == 0.0) return true;
  if ((joint - joint.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    return fail("covariance: not symmetric");
  // Positive semi-definite to 1e-9 relative: C + 1e-9 scale I has a
  // Cholesky factor.
  const Eigen::Matrix<double, 10, 10> shifted =
      joint + 1e-9 * scale * Eigen::Matrix<double, 10, 10>::Identity();
  if (Eigen::LLT<Eigen::Matrix<double, 10, 10>>(shifted).info() !=
      Eigen::Success)
    return fail("covariance: not positive semi-definite");
  return true;
}

bool CheckColorizeInputs(const cv::Mat& image, const CameraIntrinsics& left,
                         std::string* why) {
  auto fail = [why](const std::string& m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (image.empty()) return fail("the image is empty");
  if (image.type() != CV_8UC3) {
    std::ostringstream s;
    s << "the image must be 8-bit, 3 channels (BGR); got " << image.channels()
      << " channel(s) of depth code " << image.depth();
    return fail(s.str());
  }
  if (image.cols < 2 || image.rows < 2)
    return fail("the image must be at least 2 x 2 pixels");
  if (image.cols != left.width || image.rows != left.height) {
    std::ostringstream s;
    s << "the image is " << image.cols << " x " << image.rows
      << " px but the intrinsics are for " << left.width << " x " << left.height
      << " px";
    return fail(s.str());
  }
  if (!(std::isfinite(left.fx()) && std::isfinite(left.fy()) &&
        left.fx() > 0.0 && left.fy() > 0.0))
    return fail("the focal lengths must be finite and > 0");
  for (double p : left.params)
    if (!std::isfinite(p)) return fail("non-finite intrinsic parameter");
  return true;
}

Colorizer::Colorizer(const CameraIntrinsics& left,
                     const Rigid3d& left_from_cloud,
                     const ColorizeOptions& options,
                     const ProjectionCovariance* covariance)
    : left_(left), options_(options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_GE(left.width, 2);
  CHECK_GE(left.height, 2);
  CHECK(left.fx() > 0.0 && left.fy() > 0.0);
  if (covariance != nullptr) {
    CHECK(covariance->Check(&why)) << why;
    has_covariance_ = true;
    has_intrinsics_covariance_ =
        covariance->joint.bottomRows<4>().cwiseAbs().maxCoeff() > 0.0;
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j < 10; ++j)
        cov_[i][j] = static_cast<float>(covariance->joint(i, j));
  }
  const Eigen::Matrix3d r = left_from_cloud.rotation.toRotationMatrix();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rot_[3 * i + j] = static_cast<float>(r(i, j));
    trans_[i] = static_cast<float>(left_from_cloud.translation[i]);
  }
  using M = BrownConradyModel;
  fx_ = static_cast<float>(left.params[M::kFx]);
  fy_ = static_cast<float>(left.params[M::kFy]);
  cx_ = static_cast<float>(left.params[M::kCx]);
  cy_ = static_cast<float>(left.params[M::kCy]);
  if (options.use_distortion) {
    k1_ = static_cast<float>(left.params[M::kK1]);
    k2_ = static_cast<float>(left.params[M::kK2]);
    k3_ = static_cast<float>(left.params[M::kK3]);
    p1_ = static_cast<float>(left.params[M::kP1]);
    p2_ = static_cast<float>(left.params[M::kP2]);
    // The largest undistorted radius the image shows (its corners), with a
    // margin, capped by the fold: beyond it the polynomial is not the lens.
    const double fold = FoldRadius(left);
    const double w = left.width, h = left.height;
    double r2_corner = 0.0;
    bool all_ok = true;
    for (const Eigen::Vector2d& c :
         {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(w - 0.5, -0.5),
          Eigen::Vector2d(-0.5, h - 0.5), Eigen::Vector2d(w - 0.5, h - 0.5)}) {
      const auto ray = left.Unproject(c, fold);
      if (!ray) {
        all_ok = false;
        continue;
      }
      r2_corner = std::max(r2_corner, ray->squaredNorm());
    }
    r2_max_ = all_ok ? 1.21 * r2_corner : std::numeric_limits<double>::max();
    if (std::isfinite(fold)) r2_max_ = std::min(r2_max_, fold * fold);
    if (!std::isfinite(fold) && !all_ok) r2_max_ = 25.0;  // FoldRadius' range
  } else {
    r2_max_ = std::numeric_limits<double>::infinity();
  }
  // Kept region (file head): bilinear needs the 4 surrounding centres.
  if (options.bilinear) {
    u_lo_ = 0.0f;
    v_lo_ = 0.0f;
    u_hi_ = static_cast<float>(left.width - 1);
    v_hi_ = static_cast<float>(left.height - 1);
  } else {
    u_lo_ = -0.5f;
    v_lo_ = -0.5f;
    // u < w - 0.5, written as u <= the float below it.
    u_hi_ = std::nextafter(static_cast<float>(left.width) - 0.5f, -1.0f);
    v_hi_ = std::nextafter(static_cast<float>(left.height) - 0.5f, -1.0f);
  }
  const int cell = options.depth_cell_px;
  grid_w_ = (left.width + cell - 1) / cell;
  grid_h_ = (left.height + cell - 1) / cell;
  inv_cell_ = 1.0f / static_cast<float>(cell);
  threads_ = ResolveThreadCount(options.num_threads);
}

// Pass 1 over [begin, end): transform, cull, project, splat the depth into
// this thread's grid (one cell a point; the window minimum comes later).
MMCAL_ALWAYS_INLINE void Colorizer::Pass1(size_t begin, size_t end,
                                          const float* xyz, float* depth,
                                          uint8_t* flag, float* xyz_out) const {
  const FloatCamera cam = Camera();
  const bool occlusion = options_.occlusion_test;
  const float inv_cell = inv_cell_;
  const int grid_w = grid_w_, cx_max = grid_w_ - 1, cy_max = grid_h_ - 1;
  const int32_t outside = grid_w_ * grid_h_;
  constexpr int kBlock = FloatCamera::kBlock;
  float u[kBlock], v[kBlock], z[kBlock];
  int32_t f[kBlock], cell[kBlock];
  for (size_t b = begin; b < end; b += kBlock) {
    const int m = static_cast<int>(std::min<size_t>(kBlock, end - b));
    const float* p = xyz + 3 * b;
    if (xyz_out != nullptr) std::copy(p, p + 3 * m, xyz_out + 3 * b);
    cam.ProjectBlock(p, m, u, v, z, f);
    uint8_t* fl = flag + b;
    for (int j = 0; j < m; ++j) fl[j] = static_cast<uint8_t>(f[j]);
    if (!occlusion) continue;
    // kColoured is tentative here: in view, occlusion not yet tested.
    FloatCamera::CellBlock(u, v, f, m, inv_cell, grid_w, cx_max, cy_max,
                           outside, cell);
    // Points not in view write the spare cell (their z may be NaN, which
    // the compare leaves out).
    for (int j = 0; j < m; ++j) {
      float& d = depth[cell[j]];
      d = z[j] < d ? z[j] : d;
    }
  }
}

// Merges the per-thread grids and takes the minimum over the (2r+1)^2
// window, separably (rows, then columns), rows split among threads.
void Colorizer::FilterDepth(int threads) {
  const int gw = grid_w_, gh = grid_h_, r = options_.occlusion_radius_cells;
  const size_t cells = static_cast<size_t>(gw) * gh;
  const float inf = std::numeric_limits<float>::infinity();
  const int t_count = threads;
  const float* grids = depth_threads_.data();
  float* rows = depth_rows_.data();
  float* nearest = depth_nearest_.data();
  RunOnThreads(threads, [&](int t) {
    std::vector<float> padded(gw + 2 * r, inf);
    const int y0 = static_cast<int>(ChunkBegin(gh, threads, t));
    const int y1 = static_cast<int>(ChunkBegin(gh, threads, t + 1));
    for (int y = y0; y < y1; ++y) {
      float* pad = padded.data() + r;
      const size_t row = static_cast<size_t>(y) * gw;
      std::copy(grids + row, grids + row + gw, pad);
      for (int k = 1; k < t_count; ++k) {
        const float* g = grids + k * (cells + 1) + row;
        for (int x = 0; x < gw; ++x) pad[x] = std::min(pad[x], g[x]);
      }
      float* out = rows + row;
      std::copy(padded.data(), padded.data() + gw, out);  // dx = -r
      for (int dx = -r + 1; dx <= r; ++dx) {
        const float* src = pad + dx;
        for (int x = 0; x < gw; ++x) out[x] = std::min(out[x], src[x]);
      }
    }
  });
  RunOnThreads(threads, [&](int t) {
    const int y0 = static_cast<int>(ChunkBegin(gh, threads, t));
    const int y1 = static_cast<int>(ChunkBegin(gh, threads, t + 1));
    for (int y = y0; y < y1; ++y) {
      float* out = nearest + static_cast<size_t>(y) * gw;
      std::fill(out, out + gw, inf);
      const int ya = std::max(0, y - r), yb = std::min(gh - 1, y + r);
      for (int yy = ya; yy <= yb; ++yy) {
        const float* src = rows + static_cast<size_t>(yy) * gw;
        for (int x = 0; x < gw; ++x) out[x] = std::min(out[x], src[x]);
      }
    }
  });
}

// Major semi-axis (px) of the 1-sigma ellipse of the projection of one
// point: J C J^T with J = d(u, v)/d(rx ry rz tx ty tz fx fy cx cy).
// d p_in_left / d r = -[q]x with q = R p_in_cloud (left update Exp(r) R),
// d p_in_left / d t = I; d(u, v)/d p_in_left = diag(fx, fy) D P, with D
// the distortion Jacobian and P = d(x, y)/d p_in_left.
template <int kParams>
float Colorizer::SigmaAt(const float* p) const {
  const float qx = rot_[0] * p[0] + rot_[1] * p[1] + rot_[2] * p[2];
  const float qy = rot_[3] * p[0] + rot_[4] * p[1] + rot_[5] * p[2];
  const float qz = rot_[6] * p[0] + rot_[7] * p[1] + rot_[8] * p[2];
  const float iz = 1.0f / (qz + trans_[2]);
  const float x = (qx + trans_[0]) * iz, y = (qy + trans_[1]) * iz;
  float d00 = 1.0f, d01 = 0.0f, d10 = 0.0f, d11 = 1.0f, xd = x, yd = y;
  if (options_.use_distortion) {
    const float rr = x * x + y * y;
    const float radial = 1.0f + rr * (k1_ + rr * (k2_ + rr * k3_));
    const float dradial = k1_ + rr * (2.0f * k2_ + 3.0f * rr * k3_);
    d00 = radial + 2.0f * x * x * dradial + 2.0f * p1_ * y + 6.0f * p2_ * x;
    d01 = 2.0f * x * y * dradial + 2.0f * p1_ * x + 2.0f * p2_ * y;
    d10 = d01;
    d11 = radial + 2.0f * y * y * dradial + 6.0f * p1_ * y + 2.0f * p2_ * x;
    xd = x * radial + 2.0f * p1_ * x * y + p2_ * (rr + 2.0f * x * x);
    yd = y * radial + p1_ * (rr + 2.0f * y * y) + 2.0f * p2_ * x * y;
  }
  // Rows of d(u, v)/d p_in_left.
  const float su = fx_ * iz, sv = fy_ * iz;
  const float au[3] = {su * d00, su * d01, -su * (d00 * x + d01 * y)};
  const float av[3] = {sv * d10, sv * d11, -sv * (d10 * x + d11 * y)};
  // Rotation part q x a, translation part a, intrinsics part.
  const float ju[10] = {qy * au[2] - qz * au[1],
                        qz * au[0] - qx * au[2],
                        qx * au[1] - qy * au[0],
                        au[0],
                        au[1],
                        au[2],
                        xd,
                        0.0f,
                        1.0f,
                        0.0f};
  const float jv[10] = {qy * av[2] - qz * av[1],
                        qz * av[0] - qx * av[2],
                        qx * av[1] - qy * av[0],
                        av[0],
                        av[1],
                        av[2],
                        0.0f,
                        yd,
                        0.0f,
                        1.0f};
  // kParams = 6 when the intrinsics are exact (their block is zero).
  float cuu = 0.0f, cuv = 0.0f, cvv = 0.0f;
  for (int i = 0; i < kParams; ++i) {
    float cu = 0.0f, cv = 0.0f;
    for (int j = 0; j < kParams; ++j) {
      cu += cov_[i][j] * ju[j];
      cv += cov_[i][j] * jv[j];
    }
    cuu += ju[i] * cu;
    cuv += jv[i] * cu;
    cvv += jv[i] * cv;
  }
  const float half_sum = 0.5f * (cuu + cvv), half_diff = 0.5f * (cuu - cvv);
  const float major = half_sum + std::sqrt(half_diff * half_diff + cuv * cuv);
  return std::sqrt(std::max(0.0f, major));
}

// Pass 2 over [begin, end): occlusion test, sampling, sigma. The pixel
// coordinates are recomputed by the same ProjectBlock as in pass 1 (the
// same floats), which costs less than storing them; the flags of pass 1
// decide, and the indices are clamped all the same (a point whose
// recomputed flag differed would still read inside the grid and image).
MMCAL_ALWAYS_INLINE void Colorizer::Pass2(size_t begin, size_t end,
                                          const float* xyz,
                                          const cv::Mat& image, uint8_t* flag,
                                          uint8_t* rgb, float* sigma) const {
  const FloatCamera cam = Camera();
  const bool occlusion = options_.occlusion_test;
  const bool bilinear = options_.bilinear;
  const float abs_tol = static_cast<float>(options_.occlusion_abs_tolerance_m);
  const float rel_tol =
      1.0f + static_cast<float>(options_.occlusion_rel_tolerance);
  const float inv_cell = inv_cell_;
  const int grid_w = grid_w_, cx_max = grid_w_ - 1, cy_max = grid_h_ - 1;
  const float* nearest = depth_nearest_.data();
  const int x_max = image.cols - 2, y_max = image.rows - 2;
  const uint8_t* data = image.data;
  // Pixel offsets in int32 (vectorised loops): images below 2 GiB.
  CHECK_LT(static_cast<uint64_t>(image.rows) * image.step[0],
           uint64_t{1} << 31);
  const int step = static_cast<int>(image.step[0]);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int32_t outside = grid_w_ * grid_h_;
  constexpr int kBlock = FloatCamera::kBlock;
  float ub[kBlock], vb[kBlock], zb[kBlock];
  int32_t fb[kBlock], cell[kBlock], occluded[kBlock], offset[kBlock],
      wxb[kBlock], wyb[kBlock];
  for (size_t b = begin; b < end; b += kBlock) {
    const int m = static_cast<int>(std::min<size_t>(kBlock, end - b));
    cam.ProjectBlock(xyz + 3 * b, m, ub, vb, zb, fb);
    // Branch-free loops over the block first (the compiler vectorises
    // them): the occlusion test against the window minimum (the spare cell
    // of points not in view is +inf: never occluded), then where to
    // sample. Points not in view sample pixel (0, 0), unused.
    if (occlusion) {
      FloatCamera::CellBlock(ub, vb, fb, m, inv_cell, grid_w, cx_max, cy_max,
                             outside, cell);
      for (int j = 0; j < m; ++j)
        occluded[j] = zb[j] > rel_tol * nearest[cell[j]] + abs_tol;
    }
    if (bilinear) {
      // u in [0, w - 1]: the left centre is floor(u), clamped to w - 2 so
      // that u = w - 1 takes the right centre with weight 1. Weights in
      // 1/2048 (integer arithmetic: no conversions per channel; the weight
      // error of 1/4096 moves a value by at most 0.06 levels).
      for (int j = 0; j < m; ++j) {
        const bool in_view = fb[j] == kFlagColoured;
        const float u = in_view ? ub[j] : 0.0f, v = in_view ? vb[j] : 0.0f;
        const int x0 = std::min(static_cast<int>(u), x_max);
        const int y0 = std::min(static_cast<int>(v), y_max);
        wxb[j] =
            static_cast<int>((u - static_cast<float>(x0)) * 2048.0f + 0.5f);
        wyb[j] =
            static_cast<int>((v - static_cast<float>(y0)) * 2048.0f + 0.5f);
        offset[j] = y0 * step + 3 * x0;
      }
    } else {
      // u in [-0.5, w - 0.5): the nearest centre is floor(u + 0.5).
      for (int j = 0; j < m; ++j) {
        const bool in_view = fb[j] == kFlagColoured;
        const float u = in_view ? ub[j] : 0.0f, v = in_view ? vb[j] : 0.0f;
        const int x = std::min(static_cast<int>(u + 0.5f), x_max + 1);
        const int y = std::min(static_cast<int>(v + 0.5f), y_max + 1);
        offset[j] = y * step + 3 * x;
      }
    }
    for (int j = 0; j < m; ++j) {
      const size_t i = b + j;
      uint8_t* out = rgb + 3 * i;
      out[0] = out[1] = out[2] = 0;
      if (flag[i] != kFlagColoured) {
        if (sigma != nullptr) sigma[i] = nan;
        continue;
      }
      if (sigma != nullptr) {
        const float* p = xyz + 3 * i;
        sigma[i] = has_intrinsics_covariance_ ? SigmaAt<10>(p) : SigmaAt<6>(p);
      }
      if (occlusion && occluded[j]) {
        flag[i] = kFlagOccluded;
        continue;
      }
      const uint8_t* a = data + offset[j];
      if (bilinear) {
        const int wx = wxb[j], wy = wyb[j];
        const uint8_t* c = a + step;
        // BGR in, RGB out.
        for (int ch = 0; ch < 3; ++ch) {
          const int top = (a[ch] << 11) + wx * (a[ch + 3] - a[ch]);
          const int bot = (c[ch] << 11) + wx * (c[ch + 3] - c[ch]);
          out[2 - ch] = static_cast<uint8_t>(
              ((top << 11) + wy * (bot - top) + (1 << 21)) >> 22);
        }
      } else {
        out[0] = a[2];
        out[1] = a[1];
        out[2] = a[0];
      }
    }
  }
}

#if MMCAL_COLORIZER_AVX2
namespace {
bool CpuHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}
}  // namespace

MMCAL_TARGET_AVX2 void Colorizer::FloatCamera::Pass1Avx2(
    const Colorizer& c, size_t begin, size_t end, const float* xyz,
    float* depth, uint8_t* flag, float* xyz_out) {
  c.Pass1(begin, end, xyz, depth, flag, xyz_out);
}

MMCAL_TARGET_AVX2 void Colorizer::FloatCamera::Pass2Avx2(
    const Colorizer& c, size_t begin, size_t end, const float* xyz,
    const cv::Mat& image, uint8_t* flag, uint8_t* rgb, float* sigma) {
  c.Pass2(begin, end, xyz, image, flag, rgb, sigma);
}
#endif

void Colorizer::FloatCamera::Pass1For(const Colorizer& c, size_t begin,
                                      size_t end, const float* xyz,
                                      float* depth, uint8_t* flag,
                                      float* xyz_out) {
#if MMCAL_COLORIZER_AVX2
  if (c.options_.use_avx2 && CpuHasAvx2()) {
    Pass1Avx2(c, begin, end, xyz, depth, flag, xyz_out);
    return;
  }
#endif
  c.Pass1(begin, end, xyz, depth, flag, xyz_out);
}

void Colorizer::FloatCamera::Pass2For(const Colorizer& c, size_t begin,
                                      size_t end, const float* xyz,
                                      const cv::Mat& image, uint8_t* flag,
                                      uint8_t* rgb, float* sigma) {
#if MMCAL_COLORIZER_AVX2
  if (c.options_.use_avx2 && CpuHasAvx2()) {
    Pass2Avx2(c, begin, end, xyz, image, flag, rgb, sigma);
    return;
  }
#endif
  c.Pass2(begin, end, xyz, image, flag, rgb, sigma);
}

int Colorizer::ThreadsFor(size_t n) const {
  // Few points: one thread (spawning costs more than the work).
  constexpr size_t kMinPointsPerThread = 50000;
  return static_cast<int>(
      std::max<size_t>(1, std::min<size_t>(threads_, n / kMinPointsPerThread)));
}

ColorizeSummary Colorizer::Run(const std::vector<Eigen::Vector3d>& points,
                               const cv::Mat& image, ColouredCloud* out) {
  CHECK(out != nullptr);
  const size_t n = points.size();
  out->xyz.resize(3 * n);
  float* xyz = out->xyz.data();
  const int threads = ThreadsFor(n);
  RunOnThreads(threads, [&](int t) {
    const size_t e = ChunkBegin(n, threads, t + 1);
    for (size_t i = ChunkBegin(n, threads, t); i < e; ++i)
      for (int k = 0; k < 3; ++k)
        xyz[3 * i + k] = static_cast<float>(points[i][k]);
  });
  return RunImpl(out->xyz.data(), n, image, out, /*copy_xyz=*/false);
}

ColorizeSummary Colorizer::Run(const float* xyz, size_t n, const cv::Mat& image,
                               ColouredCloud* out) {
  CHECK(out != nullptr);
  CHECK(n == 0 || xyz != out->xyz.data())
      << "Run(float*): the input may not alias out->xyz";
  out->xyz.resize(3 * n);
  return RunImpl(xyz, n, image, out, /*copy_xyz=*/true);
}

ColorizeSummary Colorizer::RunImpl(const float* xyz, size_t n,
                                   const cv::Mat& image, ColouredCloud* out,
                                   bool copy_xyz) {
  const Clock::time_point t_start = Clock::now();
  std::string why;
  CHECK(CheckColorizeInputs(image, left_, &why)) << why;
  ColorizeSummary summary;
  summary.input_points = static_cast<int64_t>(n);
  out->rgb.resize(3 * n);
  out->flag.resize(n);
  if (has_covariance_) {
    out->sigma_px.resize(n);
  } else {
    out->sigma_px.clear();
  }
  const int threads = ThreadsFor(n);
  const size_t cells = static_cast<size_t>(grid_w_) * grid_h_;
  const bool occlusion = options_.occlusion_test;
  if (occlusion) {
    // Each grid has a spare cell past its end (FloatCamera::CellBlock).
    depth_threads_.resize((cells + 1) * threads);
    depth_rows_.resize(cells);
    depth_nearest_.resize(cells + 1);
    depth_nearest_[cells] = std::numeric_limits<float>::infinity();
  }
  float* xyz_out = copy_xyz ? out->xyz.data() : nullptr;
  uint8_t* flag = out->flag.data();

  Clock::time_point t0 = Clock::now();
  RunOnThreads(threads, [&](int t) {
    float* depth = nullptr;
    if (occlusion) {
      depth = depth_threads_.data() + t * (cells + 1);
      std::fill(depth, depth + cells + 1,
                std::numeric_limits<float>::infinity());
    }
    FloatCamera::Pass1For(*this, ChunkBegin(n, threads, t),
                          ChunkBegin(n, threads, t + 1), xyz, depth, flag,
                          xyz_out);
  });
  summary.project_s = SecondsSince(t0);

  t0 = Clock::now();
  if (occlusion) FilterDepth(threads);
  summary.filter_s = SecondsSince(t0);

  t0 = Clock::now();
  const float* xyz_src = copy_xyz ? out->xyz.data() : xyz;
  float* sigma = has_covariance_ ? out->sigma_px.data() : nullptr;
  thread_counts_.assign(static_cast<size_t>(threads) * kNumColourFlags, 0);
  RunOnThreads(threads, [&](int t) {
    const size_t b = ChunkBegin(n, threads, t),
                 e = ChunkBegin(n, threads, t + 1);
    FloatCamera::Pass2For(*this, b, e, xyz_src, image, flag, out->rgb.data(),
                          sigma);
    int64_t counts[kNumColourFlags] = {0, 0, 0, 0, 0};
    for (size_t i = b; i < e; ++i) ++counts[flag[i]];
    for (int f = 0; f < kNumColourFlags; ++f)
      thread_counts_[t * kNumColourFlags + f] = counts[f];
  });
  for (int t = 0; t < threads; ++t)
    for (int f = 0; f < kNumColourFlags; ++f)
      summary.counts[f] += thread_counts_[t * kNumColourFlags + f];
  summary.sample_s = SecondsSince(t0);

  t0 = Clock::now();
  summary.kept = summary.input_points;
  if (!options_.keep_uncoloured) {
    // In place, in order: a point moves only towards the front.
    size_t k = 0;
    float* p = out->xyz.data();
    uint8_t* c = out->rgb.data();
    for (size_t i = 0; i < n; ++i) {
      if (flag[i] != kFlagColoured) continue;
      if (k != i) {
        std::copy(p + 3 * i, p + 3 * i + 3, p + 3 * k);
        std::copy(c + 3 * i, c + 3 * i + 3, c + 3 * k);
        flag[k] = flag[i];
        if (sigma != nullptr) sigma[k] = sigma[i];
      }
      ++k;
    }
    out->xyz.resize(3 * k);
    out->rgb.resize(3 * k);
    out->flag.resize(k);
    if (sigma != nullptr) out->sigma_px.resize(k);
    summary.kept = static_cast<int64_t>(k);
    summary.dropped = summary.input_points - summary.kept;
  }
  summary.compact_s = SecondsSince(t0);
  summary.total_s = SecondsSince(t_start);
  return summary;
}

ColouredCloud ColorizeCloud(const std::vector<Eigen::Vector3d>& points_in_cloud,
                            const cv::Mat& left_image_bgr,
                            const CameraIntrinsics& left,
                            const Rigid3d& left_from_cloud,
                            const ColorizeOptions& options,
                            const ProjectionCovariance* covariance,
                            ColorizeSummary* summary) {
  Colorizer colorizer(left, left_from_cloud, options, covariance);
  ColouredCloud out;
  const ColorizeSummary s =
      colorizer.Run(points_in_cloud, left_image_bgr, &out);
  if (summary != nullptr) *summary = s;
  return out;
}

}  // namespace mmcal
