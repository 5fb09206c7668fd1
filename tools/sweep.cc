// mmcal sweep: a design sweep, one property of the synthetic capture varied
// over a list of values, N seeds each, every calibrated block's error,
// predicted sigma and NEES per value (pipeline/design_sweep.h); or a
// perturbation sweep, one calibrated parameter of a calibrated run moved over
// a range and the products' response (pipeline/perturbation_sweep.h).
// docs/sensitivity.md.
#include <cstdio>
#include <iostream>
#include <string>

#include "pipeline/design_sweep.h"
#include "pipeline/perturbation_sweep.h"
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
      "A sweep (docs/sensitivity.md), by the spec's kind.\n"
      "kind: design: the spec's property of the synthetic capture set to\n"
      "each of its values, each value simulated with the spec's seeds and\n"
      "calibrated by the whole chain, and for every calibrated block the\n"
      "error against the truth, the predicted sigma and the NEES per value;\n"
      "with compare_offset_model: true, also the chain without the offset\n"
      "model, and both clouds' RMSE against the reference and wrong-colour\n"
      "share.\n"
      "kind: perturbation: a calibrated run (the spec's dataset and\n"
      "calibration folder, or --dataset and --calibration) with each listed\n"
      "parameter moved over its range: the cloud RMSE against the reference\n"
      "(placed through the camera), the wrong-colour share, the ball\n"
      "reprojection error, the pixel shift and colour change of fixed points,\n"
      "and their sensitivity from the sweep and the analytic Jacobian.\n"
      "Both write OUT/runs/ (one file a run, written when it ends: a rerun\n"
      "resumes), OUT/sweep.csv (tidy), OUT/summary.yaml and SVG plots, and\n"
      "print the table. Examples: configs/sweeps/. Design properties:\n" +
          properties +
          "Perturbation parameters: " + PerturbationParameterNames() + "\n");
  flags.Add("spec", &spec_path, "sweep spec (YAML; required)");
  flags.Add("out", &o.out_dir, "output directory (required)");
  flags.Add("jobs", &o.jobs,
            "design: runs at once (one thread each); perturbation: threads",
            FlagRange::Between(1, kMaxFlagThreads));
  flags.Add("shard", &shard,
            "I/N: only the runs at positions I, I + N, ... of the sweep's "
            "list (0 <= I < N); shards share OUT");
  flags.Add("keep_datasets", &o.keep_datasets,
            "keep each run's dataset in OUT/work/ (design sweeps; each then "
            "calibrates its own stereo pair)");
  flags.Add("share_stereo", &o.share_stereo,
            "design sweeps: the runs of a seed whose board pairs are the same "
            "share one stereo calibration (the same results, faster)");
  std::string dataset, calibration;
  flags.Add("dataset", &dataset,
            "perturbation sweeps: the dataset folder (instead of the spec's)");
  flags.Add("calibration", &calibration,
            "perturbation sweeps: the calibration folder (instead of the "
            "spec's)");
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
  const auto progress = [](const std::string& line) {
    std::cerr << line << "\n";
  };
  if (SweepSpecKind(spec_path) == "perturbation") {
    PerturbationSweepOptions p;
    p.spec = LoadPerturbationSweepSpec(spec_path);
    if (!dataset.empty()) p.spec.dataset = dataset;
    if (!calibration.empty()) p.spec.calibration = calibration;
    p.out_dir = o.out_dir;
    p.threads = o.jobs;
    p.shard_index = o.shard_index;
    p.shard_count = o.shard_count;
    p.progress = progress;
    std::string why;
    if (!p.Check(&why)) {
      std::fprintf(stderr, "mmcal sweep: %s\n", why.c_str());
      return 2;
    }
    const PerturbationSweepResult r = RunPerturbationSweep(p);
    std::cout << FormatPerturbationSweep(r);
    std::cout << "written in " << o.out_dir << ": sweep.csv, summary.yaml, "
              << r.written.size() - 2
              << " plots (<parameter>_<metric>.svg), runs/\n";
    return 0;
  }
  o.spec = LoadDesignSweepSpec(spec_path);
  o.progress = progress;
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
