// mmcal simulate: flags -> SimulateOptions -> SimulateDataset
// (datasets/simulate.h). Writes a whole synthetic dataset in the layout of
// docs/dataset-format.md, "Directory layout", printing one line per step
// with its wall time.
#include "datasets/simulate.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "calib/core/input_error.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunSimulate(int argc, char** argv) {
  SimulateOptions o;
  double sweep_start_deg = o.lidar.sweep_start_rad * 180 / M_PI;
  double sweep_end_deg = o.lidar.sweep_end_rad * 180 / M_PI;
  bool progress = true;
  FlagSet flags(
      "simulate", "--scene scene.yaml --rig rig.yaml --out DIR [--seed N]",
      "Simulates a synthetic dataset of the scene seen by the rig: board "
      "image pairs\n"
      "for the stereo calibration, the scene pair, the rotating lidar's "
      "sweep, the\n"
      "reference cloud, tape-measured ball distances and truth.yaml\n"
      "(docs/dataset-format.md, \"Directory layout\"). Same seed, same "
      "bytes. The dataset\n"
      "is built beside DIR and moved into place at the end; an existing DIR "
      "is replaced\n"
      "only if it is empty or holds a dataset.");
  flags.Add("scene", &o.scene_path, "scene file (docs/dataset-format.md)");
  flags.Add("rig", &o.rig_path, "rig file: the true rig");
  flags.Add("out", &o.out_dir, "dataset directory to create");
  flags.Add("seed", &o.seed, "master random seed (same seed, same bytes)");
  flags.Add("threads", &o.num_threads, "threads (0: all cores)",
            FlagRange::Between(0, kMaxFlagThreads));
  flags.Add(
      "views", &o.max_board_views,
      "board pairs to render (-1: every pose of the scene file)",
      FlagRange::Between(-1, kMaxFlagBoardViews).Because(kBoardViewsCost));
  flags.Add("sweep_start_deg", &sweep_start_deg, "first servo angle, degrees",
            FlagRange::Between(-180, 180));
  flags.Add("sweep_end_deg", &sweep_end_deg, "last servo angle, degrees",
            FlagRange::Between(-180, 180));
  flags.Add("step_counts", &o.lidar.step_counts,
            "encoder counts between scans (4096 a turn)",
            FlagRange::Between(1, 4096));
  flags.Add("scans_per_stop", &o.lidar.scans_per_stop,
            "stop-and-go: repeated scans at each servo angle (static mode)",
            FlagRange::Between(1, 100));
  flags.Add("continuous", &o.lidar.continuous,
            "the servo turns during each scan (else stop-and-go)");
  flags.Add("reference", &o.reference_cloud, "simulate the reference cloud");
  flags.Add("reference_spacing_m", &o.reference.max_spacing_m,
            "largest point spacing of the reference cloud, metres",
            FlagRange::Between(kMinReferenceSpacingM, 0.1)
                .Because(kReferenceSpacingCost));
  flags.Add("progress", &progress, "print one line per step on stderr");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.out_dir.empty()) {
    std::fprintf(stderr, "mmcal simulate: --out is required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  o.lidar.sweep_start_rad = sweep_start_deg * M_PI / 180;
  o.lidar.sweep_end_rad = sweep_end_deg * M_PI / 180;
  if (progress) {
    o.progress = [](const std::string& line) {
      std::fprintf(stderr, "%s\n", line.c_str());
    };
  }
  o.scene_path = FindConfig(o.scene_path);
  o.rig_path = FindConfig(o.rig_path);
  std::string why;
  if (!o.Check(&why)) {
    std::fprintf(stderr, "mmcal simulate: %s\n", why.c_str());
    return 2;
  }
  try {
    SimulateTimings timings;
    SimulateDataset(o, &timings);
    std::fprintf(stderr, "total %.2f s; wrote %s\n", timings.total_s,
                 o.out_dir.c_str());
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\nmmcal: no output written\n";
    return 1;
  }
}

}  // namespace mmcal
