// Colouring a lidar cloud from the left camera's image (docs/method.md,
// stage 4; docs/evaluation.md, "Colouring").
//
// Problem: give every point of a cloud (frame `cloud`, metres) the colour of
// the left image where the point is seen, or say why it has none. A point is
// moved into the camera, p_in_left = left_from_cloud * p_in_cloud, and
//   - Z <= z_min_m                   -> kBehind (no projection attempted);
//   - projected with the calibrated Brown-Conrady lens
//   (calib/camera/camera_model.h)
//     to (u, v) px, pixel centres at integer coordinates
//     (docs/conventions.md). Bilinear sampling needs the 4 pixel centres
//     around (u, v), so the kept region is 0 <= u <= w - 1, 0 <= v <= h - 1
//     (the outer half-pixel ring of the image is out of view). With nearest-
//     pixel sampling it is the whole image, -0.5 <= u < w - 0.5, likewise v.
//     Outside, or beyond the lens's valid radius -> kOutOfView;
//   - occlusion: every in-view point writes its depth Z into one cell of a
//     depth grid (depth_cell_px pixels a side); the grid is min-filtered over
//     a (2 r + 1)^2-cell window (r = occlusion_radius_cells), which is the
//     splat that closes the holes between neighbouring lidar points; a point
//     whose Z exceeds the filtered nearest depth zn of its cell by more than
//     occlusion_abs_tolerance_m + occlusion_rel_tolerance * zn -> kOccluded;
//   - otherwise sampled (bilinear, or nearest pixel) -> kColoured.
// Non-finite coordinates -> kInvalid.
//
// Optionally each in-view point (coloured or occluded) gets the 1-sigma of
// its projection in px: the major semi-axis of the 1-sigma ellipse of (u, v)
// propagated from the covariance of left_from_cloud (tangent: left full-angle
// rotation vector rx ry rz in rad, then translation tx ty tz in m, as every
// mmcal report: R_true = Exp(r) R, t_true = t + dt) and, optionally, of the
// left intrinsics fx fy cx cy, through the analytic Jacobian of the
// projection in use (with the distortion in full mode).
//
// "Paper" mode (ColorizeOptions::Paper()): pinhole without distortion,
// nearest pixel, no occlusion test, as the paper coloured its cloud.
//
// Speed: two passes over the points on num_threads threads (contiguous
// chunks; per-thread depth grids merged and min-filtered in between), float
// arithmetic in blocks of 256 points with branch-free loops the compiler
// vectorises (compiled for the x86-64 baseline and for AVX2, picked at run
// time; the same bits either way), no per-point allocation; a Colorizer
// object keeps its scratch between calls. Figures in docs/evaluation.md,
// "Colouring" > "Speed" (bench/colorize_bench.cc).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"

namespace mmcal {

// Per-point outcome, stored as uint8 in ColouredCloud::flag (and in the PLY).
enum class ColourFlag : uint8_t {
  kColoured = 0,   // sampled from the image
  kOutOfView = 1,  // projects outside the kept image region (see above)
  kBehind = 2,     // Z <= z_min_m in the left camera
  kOccluded = 3,   // in view but behind a nearer point of the cloud
  kInvalid = 4,    // a non-finite coordinate
};
inline constexpr int kNumColourFlags = 5;
const char* ColourFlagName(ColourFlag flag);  // "coloured", "out_of_view", ...

struct ColorizeOptions {
  // Project with the calibrated distortion (false: pinhole, the paper).
  bool use_distortion = true;
  // Bilinear sampling between the 4 nearest pixel centres (false: nearest
  // pixel, the paper). Also selects the kept region, see the file head.
  bool bilinear = true;
  // Depth-buffer occlusion test (false: every in-view point is coloured).
  bool occlusion_test = true;
  // Points with Z <= z_min_m in the left frame are kBehind, metres, > 0.
  double z_min_m = 0.05;
  // Side of a depth-grid cell, px, in [1, 64] (1: image resolution).
  int depth_cell_px = 1;
  // Half-width of the nearest-depth window, cells, in [0, 32]: the splat
  // that must cover the gap between neighbouring points of the cloud in the
  // image (docs/evaluation.md, "Colouring" > "Occlusion").
  int occlusion_radius_cells = 3;
  // A point is occluded when Z > zn + abs + rel * zn (zn: nearest depth in
  // its window). Metres, >= 0; dimensionless, >= 0. The defaults are about
  // 4 sigma of the URG-04LX's range noise (10 mm below 1 m, 1 % beyond)
  // and leave room for a surface seen at a grazing angle across the window
  // (docs/evaluation.md, "Colouring" > "Occlusion", with the figures on the
  // default lab).
  double occlusion_abs_tolerance_m = 0.04;
  double occlusion_rel_tolerance = 0.03;
  // Keep points that were not coloured (with their flag, rgb 0 0 0); false:
  // drop them from the output (counted in ColorizeSummary::dropped).
  bool keep_uncoloured = true;
  int num_threads = 0;  // 0: std::thread::hardware_concurrency()
  // Run the AVX2 build of the passes when the CPU has AVX2 (false: the
  // x86-64 baseline build; both give the same bits, which a test checks).
  bool use_avx2 = true;

  // The paper's colouring: no distortion, nearest pixel, no occlusion test.
  static ColorizeOptions Paper();
  // True when every field is in range; else false and *why (if not null)
  // names the field and its range.
  bool Check(std::string* why) const;
};

// Covariance of the parameters a projection depends on, joint, in the order
// (rx ry rz tx ty tz fx fy cx cy): left_from_cloud in the left full-angle
// tangent (rad, m; docs/conventions.md, "Covariance tangent"), then the left
// intrinsics (px). Zero blocks mean "known exactly".
struct ProjectionCovariance {
  Eigen::Matrix<double, 10, 10> joint = Eigen::Matrix<double, 10, 10>::Zero();

  // Only left_from_cloud uncertain (intrinsics exact).
  static ProjectionCovariance FromPose(
      const Eigen::Matrix<double, 6, 6>& left_from_cloud);
  // Independent pose and intrinsics (separate solves: zero cross terms).
  static ProjectionCovariance FromPoseAndIntrinsics(
      const Eigen::Matrix<double, 6, 6>& left_from_cloud,
      const Eigen::Matrix4d& fx_fy_cx_cy);
  // Symmetric, finite and positive semi-definite (to 1e-9 relative).
  bool Check(std::string* why) const;
};

// Allocator of the colouriser's large arrays: resize() leaves trivially
// constructible elements uninitialised (the passes write every element, on
// their own threads, so the pages are first touched in parallel), and
// blocks of 2 MiB and more are 2 MiB-aligned with madvise(MADV_HUGEPAGE)
// (Linux), which cuts the page faults of a fresh 2 M-point output 512-fold
// (on this machine a first touch costs ~15 ms a MiB in 4 KiB pages and ~0.3
// ms in huge pages; docs/evaluation.md, "Colouring" > "Speed"). Otherwise
// std::vector.
template <typename T>
struct BulkAllocator {
  using value_type = T;
  BulkAllocator() = default;
  template <typename U>
  BulkAllocator(const BulkAllocator<U>&) {}
  T* allocate(size_t n);
  void deallocate(T* p, size_t) { std::free(p); }
  // Default-initialise (no zeroing) on resize(); other constructors as usual.
  template <typename U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  template <typename U>
  bool operator==(const BulkAllocator<U>&) const {
    return true;
  }
  template <typename U>
  bool operator!=(const BulkAllocator<U>&) const {
    return false;
  }
};
// Aligned allocation with the huge-page hint; throws std::bad_alloc.
void* AllocateBulk(size_t bytes);
template <typename T>
T* BulkAllocator<T>::allocate(size_t n) {
  if (n > static_cast<size_t>(-1) / sizeof(T)) throw std::bad_alloc();
  return static_cast<T*>(AllocateBulk(n * sizeof(T)));
}
template <typename T>
using BulkVector = std::vector<T, BulkAllocator<T>>;

// The coloured cloud as a struct of arrays (what the PLY/PCD writers take).
struct ColouredCloud {
  BulkVector<float> xyz;       // x y z per point, `cloud` frame, metres
  BulkVector<uint8_t> rgb;     // R G B per point (the image is BGR; this
                               // is RGB), 0 0 0 when not coloured
  BulkVector<uint8_t> flag;    // ColourFlag per point
  BulkVector<float> sigma_px;  // projection 1-sigma, px; NaN for points
                               // not in view; empty without a covariance
  size_t size() const { return flag.size(); }
};

// What a run did. Counts are over the input points; every point is in
// exactly one flag count. dropped = input - kept (keep_uncoloured false).
struct ColorizeSummary {
  int64_t input_points = 0;
  int64_t counts[kNumColourFlags] = {0, 0, 0, 0, 0};  // by ColourFlag
  int64_t dropped = 0;
  int64_t kept = 0;
  double project_s = 0.0;  // pass 1: transform, project, depth splat
  double filter_s = 0.0;   // depth-grid merge and window minimum
  double sample_s = 0.0;   // pass 2: occlusion test, sampling, sigma
  double compact_s = 0.0;  // dropping uncoloured points
  double total_s = 0.0;
  int64_t Count(ColourFlag f) const { return counts[static_cast<int>(f)]; }
};

// False (and *why) when the image cannot be coloured from with `left`: not
// 8-bit 3-channel, empty, smaller than 2 x 2, or of another size than the
// intrinsics (calibration from another camera mode), or non-positive or
// non-finite focal lengths. Tools turn this into an InputError naming files.
bool CheckColorizeInputs(const cv::Mat& left_image_bgr,
                         const CameraIntrinsics& left, std::string* why);

// Colours clouds seen by one camera pose; keeps its scratch buffers between
// calls (no allocation per call once they have grown). Not thread-safe: one
// Run at a time per object (each Run uses num_threads threads itself).
class Colorizer {
 public:
  // CHECK-fails on options or a covariance that fail Check(), or on
  // intrinsics without a positive size and focal lengths. `covariance` may
  // be null (no sigma_px); it is copied.
  Colorizer(const CameraIntrinsics& left, const Rigid3d& left_from_cloud,
            const ColorizeOptions& options,
            const ProjectionCovariance* covariance = nullptr);

  // Points as n x 3 floats (x y z, cloud frame, m). `left_image_bgr` is
  // CV_8UC3 as cv::imread loads it; CHECK-fails unless CheckColorizeInputs.
  // `out` is overwritten (its capacity reused); xyz_in_cloud must not alias
  // out->xyz.
  ColorizeSummary Run(const float* xyz_in_cloud, size_t n,
                      const cv::Mat& left_image_bgr, ColouredCloud* out);
  // The same for doubles (converted to float into out->xyz first: metres in
  // a local frame keep ~1 um).
  ColorizeSummary Run(const std::vector<Eigen::Vector3d>& points_in_cloud,
                      const cv::Mat& left_image_bgr, ColouredCloud* out);

  // The undistorted normalised radius^2 beyond which points are out of view
  // (full mode): the image corners' rays with a 10 % margin, capped by the
  // lens's fold (FoldRadius), so a folding polynomial cannot bring points
  // from outside the field of view into the image. +inf without distortion.
  double max_normalised_radius2() const { return r2_max_; }

 private:
  struct FloatCamera;  // the constants below in float, and the projection
  FloatCamera Camera() const;
  int ThreadsFor(size_t n) const;
  ColorizeSummary RunImpl(const float* xyz, size_t n, const cv::Mat& image,
                          ColouredCloud* out, bool copy_xyz);
  void Pass1(size_t begin, size_t end, const float* xyz, float* depth,
             uint8_t* flag, float* xyz_out) const;
  void Pass2(size_t begin, size_t end, const float* xyz, const cv::Mat& image,
             uint8_t* flag, uint8_t* rgb, float* sigma) const;
  void FilterDepth(int threads);
  template <int kParams>
  float SigmaAt(const float* p_in_cloud) const;

  CameraIntrinsics left_;
  ColorizeOptions options_;
  bool has_covariance_ = false;
  bool has_intrinsics_covariance_ = false;
  float cov_[10][10] = {};
  // Camera constants in float.
  float rot_[9] = {}, trans_[3] = {};
  float fx_ = 0, fy_ = 0, cx_ = 0, cy_ = 0, k1_ = 0, k2_ = 0, k3_ = 0, p1_ = 0,
        p2_ = 0;
  double r2_max_ = 0.0;
  // Kept region: u in [u_lo, u_hi], v in [v_lo, v_hi] (file head).
  float u_lo_ = 0, u_hi_ = 0, v_lo_ = 0, v_hi_ = 0;
  int grid_w_ = 0, grid_h_ = 0;
  float inv_cell_ = 1.0f;
  int threads_ = 1;
  // Scratch: per-thread depth grids, their row minimum, the window minimum.
  BulkVector<float> depth_threads_;
  BulkVector<float> depth_rows_;
  BulkVector<float> depth_nearest_;
  std::vector<int64_t> thread_counts_;
};

// One-shot convenience: Colorizer(left, left_from_cloud, options,
// covariance).Run(points, image, &out); fills *summary when not null.
ColouredCloud ColorizeCloud(const std::vector<Eigen::Vector3d>& points_in_cloud,
                            const cv::Mat& left_image_bgr,
                            const CameraIntrinsics& left,
                            const Rigid3d& left_from_cloud,
                            const ColorizeOptions& options = {},
                            const ProjectionCovariance* covariance = nullptr,
                            ColorizeSummary* summary = nullptr);

}  // namespace mmcal
