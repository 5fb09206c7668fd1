// colorize_bench: the colouriser's speed on a 2 M-point cloud of the default
// lab (configs/scenes/lab_static.yaml seen by configs/rig_paper.yaml), with
// the occlusion test, against the obvious alternative measured in the same
// run: one cv::projectPoints call over the whole cloud (with the lens's
// distortion) followed by a nearest-pixel lookup loop, no occlusion test,
// one thread (docs/evaluation.md, "Colouring" > "Speed"). Target
// (docs/method.md, "Targets"): at least 20 M points/s on this 2-core machine
// and at least 10x the alternative.
//
// The cloud: rays from the cloud origin (the lidar's centre) on a regular
// azimuth x elevation grid over the left camera's field of view plus a
// margin, row by row as a sweep orders its scans, cast into the scene
// (datasets/scene.h); a point per hit. The image: the left camera's
// rendering of the scene (datasets/scene_renderer.h). Both are made once,
// before any timing.
//
// Timed, each --runs times, interleaved (mmcal, alternative, mmcal, ...):
//   mmcal/full        Colorizer::Run, full mode (distortion, bilinear,
//                     occlusion), Colorizer and output reused (warm);
//   alternative       cv::projectPoints + nearest-pixel loop into a reused
//                     output (rgb + flag);
// and once each per run, for reference: mmcal/full one-shot (a new
// Colorizer and output each time: allocations and page faults included),
// mmcal/full with 1 thread, mmcal/full + sigma, mmcal/paper.
// The figures are medians; the ratio is median(alternative) /
// median(mmcal/full), and also the median of the per-run ratios.
//
//   colorize_bench [--runs N] [--points N] [--threads N]
//                  [--depth_cell_px N] [--occlusion_radius_cells N]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "bench/machine_info.h"
#include "calib/cloud/colorizer.h"
#include "calib/core/input_error.h"
#include "calib/core/parallel.h"
#include "datasets/rig_config.h"
#include "datasets/scene.h"
#include "datasets/scene_config.h"
#include "datasets/scene_renderer.h"

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// CPU time of the process (all threads), seconds.
double CpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void Usage() {
  std::fprintf(stderr,
               "usage: colorize_bench [--runs N] [--points N] [--threads N] "
               "[--depth_cell_px N] [--occlusion_radius_cells N]\n");
}

// The alternative: one projectPoints call, then the nearest pixel.
struct Alternative {
  std::vector<cv::Point2f> uv;
  std::vector<uint8_t> rgb, flag;
};

void RunAlternative(const std::vector<float>& xyz, const cv::Mat& image,
                    const cv::Mat& rvec, const cv::Mat& tvec, const cv::Mat& k,
                    const cv::Mat& dist, Alternative* out) {
  const int n = static_cast<int>(xyz.size() / 3);
  const cv::Mat object(n, 1, CV_32FC3, const_cast<float*>(xyz.data()));
  cv::projectPoints(object, rvec, tvec, k, dist, out->uv);
  out->rgb.resize(3 * static_cast<size_t>(n));
  out->flag.resize(n);
  const int w = image.cols, h = image.rows;
  for (int i = 0; i < n; ++i) {
    const int x = cvRound(out->uv[i].x), y = cvRound(out->uv[i].y);
    uint8_t* c = &out->rgb[3 * static_cast<size_t>(i)];
    if (x >= 0 && x < w && y >= 0 && y < h) {
      const uint8_t* p = image.ptr<uint8_t>(y) + 3 * x;
      c[0] = p[2];
      c[1] = p[1];
      c[2] = p[0];
      out->flag[i] = 0;
    } else {
      c[0] = c[1] = c[2] = 0;
      out->flag[i] = 1;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  mmcal::bench::PrintMachineInfo("colorize_bench");
  int runs = 9;
  int64_t num_points = 2000000;
  int threads = 0;
  mmcal::ColorizeOptions full;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--runs" && has_value) {
      runs = std::atoi(argv[++i]);
    } else if (a == "--points" && has_value) {
      num_points = std::atoll(argv[++i]);
    } else if (a == "--threads" && has_value) {
      threads = std::atoi(argv[++i]);
    } else if (a == "--depth_cell_px" && has_value) {
      full.depth_cell_px = std::atoi(argv[++i]);
    } else if (a == "--occlusion_radius_cells" && has_value) {
      full.occlusion_radius_cells = std::atoi(argv[++i]);
    } else {
      Usage();
      return 2;
    }
  }
  if (runs < 1 || num_points < 1000 || threads < 0 || !full.Check(nullptr)) {
    Usage();
    return 2;
  }
  const int resolved_threads = mmcal::ResolveThreadCount(threads);

  mmcal::RigConfig rig;
  mmcal::SceneConfig scene_config;
  try {
    rig = mmcal::LoadRig(std::string(MMCAL_SOURCE_DIR) +
                         "/configs/rig_paper.yaml");
    scene_config = mmcal::LoadSceneConfig(
        std::string(MMCAL_SOURCE_DIR) + "/configs/scenes/lab_static.yaml", rig);
  } catch (const mmcal::InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  const mmcal::Scene& scene = scene_config.scene;
  const mmcal::CameraIntrinsics& left = rig.stereo.left;
  const mmcal::Rigid3d left_from_cloud = rig.left_from_cloud;
  const mmcal::Rigid3d world_from_cloud = scene_config.world_from_cloud;
  const mmcal::Rigid3d left_from_world =
      left_from_cloud * mmcal::Inverse(world_from_cloud);

  // The image.
  Clock::time_point t0 = Clock::now();
  mmcal::SceneRenderOptions render;
  render.num_threads = threads;
  const cv::Mat image =
      mmcal::RenderSceneImage(scene, left, left_from_world, render);
  const double render_s = Seconds(t0);

  // The cloud: an azimuth x elevation grid (cloud frame: x forward, y left,
  // z up) over the field of view (+-49 deg x -31..+20 deg through this lens)
  // and a little more: +-52 deg x -33..+22 deg.
  t0 = Clock::now();
  const double az_half = 52.0 * M_PI / 180.0;
  const double el_lo = -33.0 * M_PI / 180.0, el_hi = 22.0 * M_PI / 180.0;
  const int n_az = static_cast<int>(
      std::ceil(std::sqrt(num_points * 2 * az_half / (el_hi - el_lo))));
  const int n_el = static_cast<int>((num_points + n_az - 1) / n_az);
  std::vector<float> grid_xyz(3 * static_cast<size_t>(n_az) * n_el,
                              std::nanf(""));
  const Eigen::Vector3d origin = world_from_cloud.translation;
  const Eigen::Matrix3d world_from_cloud_r =
      world_from_cloud.rotation.toRotationMatrix();
  mmcal::ParallelFor(n_el, resolved_threads, [&](int row) {
    const double el = el_hi - (el_hi - el_lo) * (row + 0.5) / n_el;
    for (int col = 0; col < n_az; ++col) {
      const double az = -az_half + 2 * az_half * (col + 0.5) / n_az;
      const Eigen::Vector3d d_in_cloud(std::cos(el) * std::cos(az),
                                       std::cos(el) * std::sin(az),
                                       std::sin(el));
      const auto hit =
          mmcal::Intersect(scene, origin, world_from_cloud_r * d_in_cloud);
      if (!hit || hit->t > 5.6) continue;  // the URG's range
      const Eigen::Vector3d p = d_in_cloud * hit->t;
      float* out = &grid_xyz[3 * (static_cast<size_t>(row) * n_az + col)];
      for (int c = 0; c < 3; ++c) out[c] = static_cast<float>(p[c]);
    }
  });
  std::vector<float> xyz;
  xyz.reserve(3 * num_points);
  for (size_t i = 0; i + 2 < grid_xyz.size() &&
                     static_cast<int64_t>(xyz.size()) < 3 * num_points;
       i += 3)
    if (std::isfinite(grid_xyz[i]))
      xyz.insert(xyz.end(), grid_xyz.begin() + i, grid_xyz.begin() + i + 3);
  grid_xyz = {};
  const size_t n = xyz.size() / 3;
  const double cloud_s = Seconds(t0);

  // OpenCV's form of the same camera.
  const Eigen::Vector3d rv =
      mmcal::QuaternionToRotationVector(left_from_cloud.rotation);
  const cv::Mat rvec = (cv::Mat_<double>(3, 1) << rv.x(), rv.y(), rv.z());
  const cv::Mat tvec =
      (cv::Mat_<double>(3, 1) << left_from_cloud.translation.x(),
       left_from_cloud.translation.y(), left_from_cloud.translation.z());
  const cv::Mat k = (cv::Mat_<double>(3, 3) << left.fx(), 0, left.cx(), 0,
                     left.fy(), left.cy(), 0, 0, 1);
  const std::array<double, 5> d5 = left.Distortion();
  const cv::Mat dist =
      (cv::Mat_<double>(1, 5) << d5[0], d5[1], d5[2], d5[3], d5[4]);

  std::printf(
      "colorize_bench: %zu points (grid %d x %d, rays cast in %.2f s), "
      "image %d x %d (rendered in %.2f s), %d thread(s), %d run(s), depth "
      "cell %d px, occlusion radius %d cells\n",
      n, n_az, n_el, cloud_s, image.cols, image.rows, render_s,
      resolved_threads, runs, full.depth_cell_px, full.occlusion_radius_cells);

  full.num_threads = threads;
  mmcal::ColorizeOptions one_thread = full;
  one_thread.num_threads = 1;
  mmcal::ColorizeOptions paper = mmcal::ColorizeOptions::Paper();
  paper.num_threads = threads;
  // A plausible calibration covariance: 0.5 mrad, 2 mm, 1 px, 0.5 px.
  Eigen::Matrix<double, 6, 6> pose_cov = Eigen::Matrix<double, 6, 6>::Zero();
  pose_cov.diagonal() << 2.5e-7, 2.5e-7, 2.5e-7, 4e-6, 4e-6, 4e-6;
  const mmcal::ProjectionCovariance cov =
      mmcal::ProjectionCovariance::FromPoseAndIntrinsics(
          pose_cov, Eigen::Vector4d(1, 1, 0.25, 0.25).asDiagonal());

  mmcal::Colorizer warm(left, left_from_cloud, full);
  mmcal::Colorizer warm_one(left, left_from_cloud, one_thread);
  mmcal::Colorizer warm_paper(left, left_from_cloud, paper);
  mmcal::Colorizer warm_sigma(left, left_from_cloud, full, &cov);
  mmcal::ColouredCloud out, out_one, out_paper, out_sigma;
  Alternative alt;
  // One untimed pass of each (first-touch of the outputs and scratch).
  mmcal::ColorizeSummary summary = warm.Run(xyz.data(), n, image, &out);
  warm_one.Run(xyz.data(), n, image, &out_one);
  warm_paper.Run(xyz.data(), n, image, &out_paper);
  warm_sigma.Run(xyz.data(), n, image, &out_sigma);
  RunAlternative(xyz, image, rvec, tvec, k, dist, &alt);

  std::vector<double> t_full, t_alt, t_cold, t_one, t_sigma, t_paper, ratio;
  std::vector<double> t_project, t_filter, t_sample, cpu_full, cpu_alt;
  for (int r = 0; r < runs; ++r) {
    t0 = Clock::now();
    double c0 = CpuSeconds();
    const mmcal::ColorizeSummary s = warm.Run(xyz.data(), n, image, &out);
    t_full.push_back(Seconds(t0));
    cpu_full.push_back(CpuSeconds() - c0);
    t_project.push_back(s.project_s);
    t_filter.push_back(s.filter_s);
    t_sample.push_back(s.sample_s);
    t0 = Clock::now();
    c0 = CpuSeconds();
    RunAlternative(xyz, image, rvec, tvec, k, dist, &alt);
    t_alt.push_back(Seconds(t0));
    cpu_alt.push_back(CpuSeconds() - c0);
    ratio.push_back(t_alt.back() / t_full.back());
    t0 = Clock::now();
    {
      mmcal::Colorizer cold(left, left_from_cloud, full);
      mmcal::ColouredCloud cold_out;
      cold.Run(xyz.data(), n, image, &cold_out);
    }
    t_cold.push_back(Seconds(t0));
    t0 = Clock::now();
    warm_one.Run(xyz.data(), n, image, &out_one);
    t_one.push_back(Seconds(t0));
    t0 = Clock::now();
    warm_sigma.Run(xyz.data(), n, image, &out_sigma);
    t_sigma.push_back(Seconds(t0));
    t0 = Clock::now();
    warm_paper.Run(xyz.data(), n, image, &out_paper);
    t_paper.push_back(Seconds(t0));
  }

  auto line = [n](const char* name, const std::vector<double>& t) {
    const double med = Median(t);
    std::printf("  %-34s median %8.2f ms  best %8.2f ms  %7.2f M points/s\n",
                name, 1e3 * med, 1e3 * *std::min_element(t.begin(), t.end()),
                n / med / 1e6);
  };
  std::printf("timings (%d runs each):\n", runs);
  line("mmcal/full (occlusion, warm)", t_full);
  line("alternative (projectPoints + NN)", t_alt);
  line("mmcal/full one-shot (cold)", t_cold);
  line("mmcal/full, 1 thread (warm)", t_one);
  line("mmcal/full + sigma (warm)", t_sigma);
  line("mmcal/paper (warm)", t_paper);
  std::printf(
      "  mmcal/full split (medians): project+splat %.2f ms, depth filter "
      "%.2f ms, occlusion+sampling %.2f ms\n",
      1e3 * Median(t_project), 1e3 * Median(t_filter), 1e3 * Median(t_sample));
  std::printf(
      "  CPU time (all threads, medians): mmcal/full %.1f ns a point, "
      "alternative %.1f ns a point; CPU-time ratio %.1fx\n",
      1e9 * Median(cpu_full) / n, 1e9 * Median(cpu_alt) / n,
      Median(cpu_alt) / Median(cpu_full));
  const double speed = n / Median(t_full) / 1e6;
  const double cold_speed = n / Median(t_cold) / 1e6;
  std::printf(
      "ratio alternative / mmcal/full: %.1fx (medians), %.1fx (median of "
      "per-run ratios); one-shot: %.1fx\n",
      Median(t_alt) / Median(t_full), Median(ratio),
      Median(t_alt) / Median(t_cold));
  std::printf(
      "flags (full): coloured %lld, occluded %lld, out_of_view %lld, "
      "behind %lld, invalid %lld\n",
      static_cast<long long>(summary.Count(mmcal::ColourFlag::kColoured)),
      static_cast<long long>(summary.Count(mmcal::ColourFlag::kOccluded)),
      static_cast<long long>(summary.Count(mmcal::ColourFlag::kOutOfView)),
      static_cast<long long>(summary.Count(mmcal::ColourFlag::kBehind)),
      static_cast<long long>(summary.Count(mmcal::ColourFlag::kInvalid)));

  // Sanity: mmcal with the lens, nearest pixel, no occlusion test is the
  // alternative's computation; they must agree but for float rounding.
  mmcal::ColorizeOptions same = full;
  same.bilinear = false;
  same.occlusion_test = false;
  mmcal::ColouredCloud check;
  mmcal::Colorizer(left, left_from_cloud, same)
      .Run(xyz.data(), n, image, &check);
  size_t agree = 0;
  for (size_t i = 0; i < n; ++i)
    agree += check.flag[i] == alt.flag[i] &&
             std::memcmp(&check.rgb[3 * i], &alt.rgb[3 * i], 3) == 0;
  std::printf(
      "check: mmcal (lens, nearest, no occlusion) agrees with the "
      "alternative on %.4f %% of the points\n",
      100.0 * agree / n);

  // Issue 20's targets: >= 100 M points/s warm on 2 cores with the
  // occlusion test, and >= 10x the alternative (medians).
  constexpr double kTargetMPointsPerS = 100.0, kTargetRatio = 10.0;
  const double median_ratio = Median(t_alt) / Median(t_full);
  const bool pass = speed >= kTargetMPointsPerS && median_ratio >= kTargetRatio;
  std::printf(
      "targets (>= %.0f M points/s warm, >= %.0fx): %s (warm %.1f M "
      "points/s, %.1fx; one-shot %.1f M points/s)\n",
      kTargetMPointsPerS, kTargetRatio, pass ? "met" : "NOT met", speed,
      median_ratio, cold_speed);
  return 0;
}
