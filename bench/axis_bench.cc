// axis_bench: the time of each stage of the axis-offset calibration
// (`mmcal calibrate-axis`) on a sweep of the default lab
// (configs/scenes/lab_static.yaml, configs/rig_paper.yaml) of at least 1 M
// points: 180 deg in 1-count steps (2049 stops x 683 beams). Target: the
// calibration under 10 s on 2 cores (docs/method.md, "Targets";
// docs/axis-calibration.md, "Benchmark"). Simulating the sweep is timed
// too but is not part of the target. A plain program, not Google
// Benchmark: one run takes seconds and each stage's time is the figure.
//
//   axis_bench [--step COUNTS] [--scans-per-stop K] [--no-average]
//              [--max-points N] [--threads N] [--seed N] [--runs N]
#include <time.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>

#include "bench/machine_info.h"
#include "calib/lidar/lidar_cloud.h"
#include "datasets/lidar_simulator.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "solvers/axis_calibration.h"

namespace mmcal {
namespace {

// CPU time of the process (all threads), seconds.
double CpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t)
      .count();
}

int Main(int argc, char** argv) {
  mmcal::bench::PrintMachineInfo("axis_bench");
  int step = 1, scans_per_stop = 1, threads = 2, runs = 1, max_points = -1;
  uint64_t seed = 1;
  bool average = true, clean = false, verbose_planes = false, noise = true,
       prior_truth = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--step") {
      step = std::atoi(next());
    } else if (a == "--scans-per-stop") {
      scans_per_stop = std::atoi(next());
    } else if (a == "--prior-truth") {
      prior_truth = true;
    } else if (a == "--no-noise") {
      noise = false;
    } else if (a == "--clean") {
      clean = true;
    } else if (a == "--planes") {
      verbose_planes = true;
    } else if (a == "--no-average") {
      average = false;
    } else if (a == "--max-points") {
      max_points = std::atoi(next());
    } else if (a == "--threads") {
      threads = std::atoi(next());
    } else if (a == "--seed") {
      seed = std::strtoull(next(), nullptr, 10);
    } else if (a == "--runs") {
      runs = std::atoi(next());
    } else {
      std::fprintf(stderr,
                   "usage: axis_bench [--step COUNTS] [--scans-per-stop K] "
                   "[--no-average] [--max-points N] [--threads N] [--seed N] "
                   "[--runs N]\n");
      return 2;
    }
  }
  const std::string root = MMCAL_SOURCE_DIR;
  const RigConfig rig = LoadRig(root + "/configs/rig_paper.yaml");
  const SceneConfig scene =
      LoadSceneConfig(root + "/configs/scenes/lab_static.yaml", rig);
  LidarSimOptions sim;
  sim.lidar = rig.lidar;
  sim.servo = rig.servo;
  sim.step_counts = step;
  sim.scans_per_stop = scans_per_stop;
  sim.seed = seed;
  sim.num_threads = threads;
  if (!noise) {
    sim.add_noise = false;
    sim.quantise_mm = false;
    sim.beam_divergence_rad = 0.0;
  }
  auto t = std::chrono::steady_clock::now();
  SweepTruth sweep_truth;
  const Sweep sweep = SimulateSweep(scene.scene, scene.world_from_cloud,
                                    rig.servo_from_lidar, sim, &sweep_truth);
  std::printf("simulate: %zu scans x %d beams in %.2f s (not in the target)\n",
              sweep.scans.size(), sweep.NumBeams(), Since(t));

  AxisCalibrationOptions options;
  options.num_threads = threads;
  if (max_points >= 0) options.max_points = max_points;
  const std::array<double, 4> truth =
      AxisParamsFromServoFromLidar(rig.servo_from_lidar);
  for (int run = 0; run < runs; ++run) {
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = CpuSeconds();
    t = start;
    CloudOptions cloud_options;
    cloud_options.paper_mode = true;
    cloud_options.average_repeated_scans = average;
    LidarCloud cloud = BuildLidarCloud(sweep, cloud_options);
    if (clean) {
      // Diagnosis: only single-surface returns of the room's big surfaces.
      std::vector<CloudPoint> kept;
      for (const CloudPoint& p : cloud.points) {
        const BeamTruth& b = sweep_truth.scans[p.scan][p.beam];
        if (b.outcome != BeamOutcome::kValid) continue;
        const std::string& m = scene.scene.materials[b.material].name;
        if (m != "plaster" && m != "wallpaper" && m != "floor_tiles" &&
            m != "ceiling")
          continue;
        kept.push_back(p);
      }
      cloud.points.swap(kept);
    }
    const double cloud_s = Since(t);
    AxisCalibrationConfig config;
    if (prior_truth) config.prior_servo_from_lidar = rig.servo_from_lidar;
    const AxisCalibrationResult r = CalibrateAxis(cloud, config, options);
    const double total_s = Since(start);
    const double cpu_s = CpuSeconds() - cpu_start;
    const AxisCalibrationSummary& s = r.summary;
    std::printf(
        "run %d: cloud %zu points (%lld returns, %lld not distances) in "
        "%.3f s\n",
        run, cloud.points.size(), static_cast<long long>(cloud.num_returns),
        static_cast<long long>(cloud.dropped.NotDistances()), cloud_s);
    std::printf(
        "  subsample %.3f s, segmentation %.3f s, assignment %.3f s, solves "
        "%.3f s (%d iterations, %d rounds), covariance %.3f s\n",
        s.subsample_time_s, s.segmentation_time_s, s.assignment_time_s,
        s.solve_time_s, s.iterations, s.rounds, s.covariance_time_s);
    std::printf(
        "  calibrate-axis total (cloud + calibration) %.3f s wall, %.3f s CPU "
        "over %d threads (target < 10 s wall): %s\n",
        total_s, cpu_s, threads, total_s < 10 ? "met" : "MISSED");
    std::printf("  %s: %s; %d planes, %d points used of %d subsampled\n",
                s.usable ? "usable" : "NOT USABLE", s.message.c_str(),
                static_cast<int>(s.planes.size()), s.num_points_used,
                s.num_points_subsampled);
    const double to_unit[4] = {180 / M_PI, 180 / M_PI, 1e3, 1e3};
    const char* unit[4] = {"deg", "deg", "mm", "mm"};
    for (int k = 0; k < 4; ++k) {
      const double sig = s.covariance.ok ? s.covariance.Sigmas()(k) : NAN;
      std::printf("  %-9s %9.4f +- %.4f %s (truth %.4f, error %.2f sigma)\n",
                  kAxisParamNames[k], r.params[k] * to_unit[k],
                  sig * to_unit[k], unit[k], truth[k] * to_unit[k],
                  (r.params[k] - truth[k]) / sig);
    }
    if (verbose_planes) {
      for (size_t j = 0; j < s.planes.size(); ++j) {
        const AxisPlaneStatistics& p = s.planes[j];
        // What the plane's points hit (simulator truth).
        std::map<std::string, int> hits;
        for (int i : r.plane_point_indices[j]) {
          const CloudPoint& q = cloud.points[i];
          const BeamTruth& b = sweep_truth.scans[q.scan][q.beam];
          hits[(b.material >= 0 ? scene.scene.materials[b.material].name
                                : std::string("none")) +
               (b.outcome == BeamOutcome::kMixed ? "/mixed" : "")]++;
        }
        int shown = 0;
        for (int i : r.plane_point_indices[j]) {
          const CloudPoint& q = cloud.points[i];
          const BeamTruth& b = sweep_truth.scans[q.scan][q.beam];
          if (j != 2 || b.material < 0 ||
              scene.scene.materials[b.material].name != "plaster" ||
              shown++ > 6)
            continue;
          const Eigen::Vector3d w =
              scene.world_from_cloud * PointInCloud(q.range_m, q.alpha_rad,
                                                    q.beta_rad,
                                                    rig.servo_from_lidar);
          std::printf(
              "    plaster on floor: world %.3f %.3f %.3f r %.3f a %.1f b "
              "%.1f\n",
              w.x(), w.y(), w.z(), q.range_m, q.alpha_rad * 180 / M_PI,
              q.beta_rad * 180 / M_PI);
        }
        std::printf("   ");
        for (const auto& [name, n] : hits)
          std::printf(" %s %d", name.c_str(), n);
        std::printf("\n");
        std::printf(
            "  plane n (%+.3f %+.3f %+.3f) d %.3f: %d points, rms before %.2f "
            "after %.2f expected %.2f mm, whitened %.3f\n",
            p.plane.normal.x(), p.plane.normal.y(), p.plane.normal.z(),
            p.plane.offset_m, p.num_points, 1e3 * p.rms_before_m,
            1e3 * p.rms_after_m, 1e3 * p.expected_rms_m, p.whitened_rms);
      }
      for (const std::string& w : s.warnings)
        std::printf("  warning: %s\n", w.c_str());
    }
    std::printf(
        "  planarity RMS before %.2f mm, after %.2f mm, modelled noise %.2f "
        "mm, sigma0^2 %.4f\n",
        1e3 * s.rms_before_m, 1e3 * s.rms_after_m, 1e3 * s.expected_rms_m,
        s.variance_factor);
  }
  return 0;
}

}  // namespace
}  // namespace mmcal

int main(int argc, char** argv) { return mmcal::Main(argc, argv); }
