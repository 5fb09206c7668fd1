// mmcal sweep: a design sweep, one property of the synthetic capture varied
// over a list of values, N seeds each, every calibrated block's error,
// predicted sigma and NEES per value (pipeline/design_sweep.h,
// docs/sensitivity.md).
#include <cstdio>
#include <iostream>
#include <string>

#include "pipeline/design_sweep.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunSweep(int argc, char** argv) {
  DesignSweepOptions o;
  std::string spec_path, shard;
  std::string properties;
  for (const DesignProperty& p : DesignSweepProperties()) {
    properties +=
        std::string("  ") + p.name + " (" + p.unit + "): " + p.what + "\n";
  }
  FlagSet flags(
      "sweep", "--spec SPEC.yaml --out DIR [--jobs J] [--shard I/N]",
      "A design sweep (docs/sensitivity.md): the spec's property of the\n"
      "synthetic capture set to each of its values, each value simulated\n"
      "with the spec's seeds and calibrated by the whole chain, and for every\n"
      "calibrated block the error against the truth, the predicted sigma and\n"
      "the NEES per value. Writes OUT/runs/ (one file a run, written when it\n"
      "ends: a rerun resumes), OUT/sweep.csv (tidy), OUT/summary.yaml and SVG\n"
      "plots, and prints the table. Examples: configs/sweeps/. Properties:\n" +
          properties);
  flags.Add("spec", &spec_path, "sweep spec (YAML; required)");
  flags.Add("out", &o.out_dir, "output directory (required)");
  flags.Add("jobs", &o.jobs, "runs at once (one thread each)",
            FlagRange::Between(1, kMaxFlagThreads));
  flags.Add("shard", &shard,
            "I/N: only the runs at positions I, I + N, ... of the sweep's "
            "list (0 <= I < N); shards share OUT");
  flags.Add("keep_datasets", &o.keep_datasets,
            "keep each run's dataset in OUT/work/");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (!shard.empty() && !ParseShard(shard, &o.shard_index, &o.shard_count)) {
    std::fprintf(stderr,
                 "mmcal sweep: --shard: expected I/N with 0 <= I < N, got "
                 "'%s'\n",
                 shard.c_str());
    return 2;
  }
  if (spec_path.empty() || o.out_dir.empty()) {
    std::fprintf(stderr, "mmcal sweep: --spec and --out are required\n");
    return 2;
  }
  o.spec = LoadDesignSweepSpec(spec_path);
  o.progress = [](const std::string& line) { std::cerr << line << "\n"; };
  std::string why;
  if (!o.Check(&why)) {
    std::fprintf(stderr, "mmcal sweep: %s\n", why.c_str());
    return 2;
  }
  const DesignSweepResult r = RunDesignSweep(o);
  std::cout << FormatDesignSweep(o.spec, r);
  std::cout << "written in " << o.out_dir << ":";
  for (const std::string& f : r.written) std::cout << " " << f;
  std::cout << "\n";
  return 0;
}

}  // namespace mmcal
