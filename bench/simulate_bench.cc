// simulate_bench: the time of each step of SimulateDataset on the default
// lab (configs/scenes/lab_static.yaml, configs/rig_paper.yaml, default
// options: 30 board pairs, the scene pair, a 180-deg sweep in 2-count
// steps, the 2 mm reference cloud), the same run `mmcal simulate` makes.
// Target: under 90 s on 2 cores (docs/benchmarks.md, "Synthetic dataset
// generation"). A plain program, not Google Benchmark: one run takes tens
// of seconds, and each step's time is the figure of interest.
//
//   simulate_bench [--runs N] [--threads N] [--seed N] [--out DIR] [--keep]
//
// Writes into DIR (default: a directory under the system's temp dir) and
// removes it afterwards unless --keep.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

#include "bench/machine_info.h"
#include "calib/core/input_error.h"
#include "datasets/dataset_io.h"
#include "datasets/reference_cloud.h"
#include "datasets/simulate.h"
#include "datasets/truth.h"

namespace {

namespace fs = std::filesystem;

void Usage() {
  std::fprintf(stderr,
               "usage: simulate_bench [--runs N] [--threads N] [--seed N] "
               "[--out DIR] [--keep]\n");
}

// Nearest-neighbour spacing of the reference points on one room plane
// (world frame): the points within 5 mm of the plane `axis` = `value`,
// inside a window of the two other coordinates, measured in the plane.
void PrintPlaneSpacing(const char* name, const std::vector<Eigen::Vector3d>& p,
                       int axis, double value, double lo0, double hi0,
                       double lo1, double hi1) {
  const int a0 = (axis + 1) % 3, a1 = (axis + 2) % 3;
  const double cell = 0.01;
  auto key = [&](const Eigen::Vector2d& q) {
    return static_cast<int64_t>(std::floor(q.x() / cell)) * 1000003 +
           static_cast<int64_t>(std::floor(q.y() / cell));
  };
  std::unordered_map<int64_t, std::vector<Eigen::Vector2d>> grid;
  std::vector<Eigen::Vector2d> in;
  for (const Eigen::Vector3d& x : p) {
    if (std::abs(x[axis] - value) > 0.005) continue;
    const Eigen::Vector2d q(x[a0], x[a1]);
    if (q.x() < lo0 || q.x() > hi0 || q.y() < lo1 || q.y() > hi1) continue;
    in.push_back(q);
    grid[key(q)].push_back(q);
  }
  if (in.size() < 100) {
    std::printf("  %-26s %9zu points (too few to measure)\n", name, in.size());
    return;
  }
  std::vector<double> nn;
  for (size_t i = 0; i < in.size(); i += 17) {
    const Eigen::Vector2d& q = in[i];
    double best = 1e9;
    for (int d0 = -1; d0 <= 1; ++d0) {
      for (int d1 = -1; d1 <= 1; ++d1) {
        const auto it = grid.find(key(q + Eigen::Vector2d(d0, d1) * cell));
        if (it == grid.end()) continue;
        for (const Eigen::Vector2d& o : it->second) {
          const double d = (o - q).norm();
          if (d > 0 && d < best) best = d;
        }
      }
    }
    nn.push_back(best);
  }
  std::sort(nn.begin(), nn.end());
  std::printf(
      "  %-26s %9zu points, spacing median %.2f mm, 95th percentile "
      "%.2f mm\n",
      name, in.size(), nn[nn.size() / 2] * 1e3, nn[nn.size() * 95 / 100] * 1e3);
}

}  // namespace

int main(int argc, char** argv) {
  mmcal::bench::PrintMachineInfo("simulate_bench");
  int runs = 1;
  int threads = 2;
  uint64_t seed = 1;
  bool keep = false;
  std::string out = (fs::temp_directory_path() /
                     ("mmcal_simulate_bench_" + std::to_string(::getpid())))
                        .string();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--runs" && has_value) {
      runs = std::atoi(argv[++i]);
    } else if (a == "--threads" && has_value) {
      threads = std::atoi(argv[++i]);
    } else if (a == "--seed" && has_value) {
      seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--out" && has_value) {
      out = argv[++i];
    } else if (a == "--keep") {
      keep = true;
    } else {
      Usage();
      return 2;
    }
  }
  if (runs < 1 || threads < 0) {
    Usage();
    return 2;
  }

  mmcal::SimulateOptions options;
  options.scene_path =
      std::string(MMCAL_SOURCE_DIR) + "/configs/scenes/lab_static.yaml";
  options.rig_path = std::string(MMCAL_SOURCE_DIR) + "/configs/rig_paper.yaml";
  options.out_dir = out;
  options.seed = seed;
  options.num_threads = threads;
  options.progress = [](const std::string& line) {
    std::printf("  %s\n", line.c_str());
    std::fflush(stdout);
  };
  std::printf(
      "SimulateDataset on the default lab: %s threads, seed %llu, "
      "%d run(s), into %s\n",
      threads == 0 ? "all" : std::to_string(threads).c_str(),
      static_cast<unsigned long long>(seed), runs, out.c_str());
  std::vector<mmcal::SimulateTimings> all;
  try {
    for (int r = 0; r < runs; ++r) {
      std::printf("run %d\n", r + 1);
      mmcal::SimulateTimings t;
      mmcal::SimulateDataset(options, &t);
      all.push_back(t);
    }
  } catch (const mmcal::InputError& e) {
    std::fprintf(stderr, "simulate_bench: %s\n", e.what());
    return 1;
  }
  // The reference cloud's point spacing on the lab's surfaces.
  try {
    const mmcal::Dataset d = mmcal::ReadDatasetLayout(out);
    const mmcal::DatasetTruth truth = mmcal::ReadTruth(d.truth_file);
    const mmcal::ReferenceCloud cloud =
        mmcal::ReadReferenceCloud(d.reference_cloud_file);
    const mmcal::Rigid3d world_from_ref = mmcal::Inverse(truth.RefFromWorld());
    std::vector<Eigen::Vector3d> p;
    p.reserve(cloud.size());
    for (const Eigen::Vector3f& x : cloud.points_in_ref) {
      p.push_back(world_from_ref * x.cast<double>());
    }
    std::printf("\nreference cloud spacing (in-plane nearest neighbour):\n");
    PrintPlaneSpacing("east wall x = 4", p, 0, 4.0, 0.2, 2.8, 0.2, 2.5);
    PrintPlaneSpacing("north wall y = 3", p, 1, 3.0, 0.2, 2.5, 0.2, 3.8);
    PrintPlaneSpacing("floor z = 0", p, 2, 0.0, 0.2, 3.8, 0.2, 2.8);
    PrintPlaneSpacing("table top z = 0.75", p, 2, 0.75, 0.0, 4.0, 0.0, 3.0);
  } catch (const mmcal::InputError& e) {
    std::fprintf(stderr, "simulate_bench: %s\n", e.what());
    return 1;
  }
  if (!keep) fs::remove_all(out);

  const mmcal::SimulateTimings& last = all.back();
  std::printf(
      "\nmade: %d board pairs, %lld beams, %lld reference points, %.1f MB\n",
      last.board_pairs, static_cast<long long>(last.sweep_beams),
      static_cast<long long>(last.reference_points), last.bytes_written / 1e6);
  std::printf("%-34s %10s %10s\n", "step (wall time, s)", "min", "max");
  auto row = [&](const char* name, double mmcal::SimulateTimings::*field) {
    double lo = 1e300, hi = 0;
    for (const auto& t : all) {
      lo = std::min(lo, t.*field);
      hi = std::max(hi, t.*field);
    }
    std::printf("%-34s %10.2f %10.2f\n", name, lo, hi);
  };
  row("load scene + rig", &mmcal::SimulateTimings::load_s);
  row("1 board pairs (render + PNG)", &mmcal::SimulateTimings::boards_s);
  row("2 scene pair (render + PNG)", &mmcal::SimulateTimings::scene_s);
  row("3 lidar sweep", &mmcal::SimulateTimings::sweep_s);
  row("4 reference cloud", &mmcal::SimulateTimings::reference_s);
  row("5 ball distances", &mmcal::SimulateTimings::ball_distances_s);
  row("6 truth.yaml", &mmcal::SimulateTimings::truth_s);
  row("7 dataset.yaml + rename", &mmcal::SimulateTimings::finish_s);
  row("total", &mmcal::SimulateTimings::total_s);
  double worst = 0;
  for (const auto& t : all) worst = std::max(worst, t.total_s);
  std::printf("target: total under 90 s: %s (worst run %.1f s)\n",
              worst < 90 ? "met" : "NOT met", worst);
  return 0;
}
