// mmcal montecarlo: the synthetic lab re-simulated with N seeds and
// calibrated on each, every calibrated block's NEES and spread against its
// reported covariance (pipeline/monte_carlo.h, docs/sensitivity.md).
#include <cstdio>
#include <iostream>
#include <string>

#include "pipeline/monte_carlo.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunMonteCarlo(int argc, char** argv) {
  MonteCarloOptions o;
  std::string shard;
  FlagSet flags(
      "montecarlo", "--out DIR [--runs N] [--scene S] [--rig R] [--jobs J]",
      "Re-simulates the synthetic lab with N seeds (seed, seed + 1, ...),\n"
      "calibrates each run with the whole chain (stereo, axis offset,\n"
      "extrinsic; paper mode off) and compares every calibrated block with\n"
      "the truth: the mean NEES of each block against the chi-square 95 %\n"
      "band, and per coordinate the bias and the empirical against the\n"
      "predicted sigma. Writes OUT/runs/seed_S.csv as each run ends (a\n"
      "rerun skips the runs done: resume), OUT/montecarlo.csv (tidy),\n"
      "OUT/summary.yaml and SVG plots, and prints the table. Each run uses\n"
      "one thread; --jobs runs go at once. The figures do not depend on\n"
      "--jobs, on a resume or on --shard (docs/sensitivity.md).");
  flags.Add("out", &o.out_dir, "output directory (required)");
  flags.Add("runs", &o.runs, "number of seeds", FlagRange::Between(1, 100000));
  flags.Add("seed", &o.first_seed, "first seed");
  AddLabFlags(&flags, &o.design.scene_path, &o.design.rig_path,
              &o.design.max_board_views, &o.design.scans_per_stop);
  flags.Add("jobs", &o.jobs, "runs at once (one thread each)",
            FlagRange::Between(1, kMaxFlagThreads));
  flags.Add("shard", &shard,
            "I/N: only the seeds at positions I, I + N, ... of the list "
            "(0 <= I < N); shards share OUT");
  flags.Add("keep_datasets", &o.keep_datasets,
            "keep each run's dataset in OUT/work/seed_S");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (!shard.empty() && !ParseShard(shard, &o.shard_index, &o.shard_count)) {
    std::fprintf(stderr,
                 "mmcal montecarlo: --shard: expected I/N with 0 <= I < N, "
                 "got '%s'\n",
                 shard.c_str());
    return 2;
  }
  o.design.scene_path = FindConfig(o.design.scene_path);
  o.design.rig_path = FindConfig(o.design.rig_path);
  o.progress = [](const std::string& line) { std::cerr << line << "\n"; };
  std::string why;
  if (!o.Check(&why)) {
    std::fprintf(stderr, "mmcal montecarlo: %s\n", why.c_str());
    return 2;
  }
  const MonteCarloSummary s = MonteCarloValidation(o);
  std::cout << FormatMonteCarloSummary(s);
  std::cout << "written in " << o.out_dir << ":";
  for (const std::string& f : s.written) std::cout << " " << f;
  std::cout << "\n";
  return 0;
}

}  // namespace mmcal
