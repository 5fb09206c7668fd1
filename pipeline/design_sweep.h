// Design sweeps (`mmcal sweep`, docs/sensitivity.md, "Design sweeps"): one
// property of the synthetic capture varied over a list of values, each value
// re-simulated with N seeds and calibrated by the whole chain, and for every
// calibrated block the true error, the predicted 1-sigma and the NEES per
// value. The runs are those of the Monte Carlo (pipeline/monte_carlo.h:
// SeededRun, one thread each, resumable, sharded the same way).
//
// The spec (YAML; paths relative to the spec file):
//   kind: design
//   scene: ../scenes/lab_static.yaml   # the base capture
//   rig: ../rig_paper.yaml             # the truth
//   property: num_balls                # one of DesignSweepProperties()
//   values: [3, 4, 5, 6, 7, 8]
//   seeds: 10                          # runs per value
//   first_seed: 1                      # optional (1)
//   scans_per_stop: 4                  # optional base knobs (as mmcal demo)
//   views: -1
//   compare_offset_model: false        # optional: the products with and
//                                      # without the offset model
// Values whose design changes the scene or the rig file get their own
// files, OUT/designs/<property>=<value>/scene.yaml and rig.yaml.
//
// Files (OUT = DesignSweepOptions::out_dir):
//   OUT/runs/<property>=<value>_seed_<S>.csv   one run (as the Monte Carlo)
//   OUT/sweep.csv          every present run's rows, by value then seed
//                          (tidy:
//                          property,property_value,seed,metric,value,unit)
//   OUT/summary.yaml       per value, the Monte Carlo summary of its runs
//   OUT/<block>_nees.svg   mean NEES per value with the 95 % band
//   OUT/<block>_<unit>.svg per coordinate, the empirical and the predicted
//                          sigma per value (deg, mm, px or unitless)
//   OUT/products_cloud_rmse.svg, products_wrong_colour_share.svg
//                          with compare_offset_model: each method's mean
//                          per value, with its standard error
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "pipeline/monte_carlo.h"

namespace mmcal {

// A property a design sweep can vary: its name, unit and what it does.
struct DesignProperty {
  const char* name;
  const char* unit;
  const char* what;
  double min, max;  // the values allowed (physical limits)
  bool integer;
};
const std::vector<DesignProperty>& DesignSweepProperties();

struct DesignSweepSpec {
  std::string path;  // the spec file
  CaptureDesign base;
  std::string property;
  std::vector<double> values;
  int seeds = 10;
  uint64_t first_seed = 1;
};

// Reads and checks a spec. Throws InputError naming the spec file, the key
// and what was expected: an unknown kind, property or key, an empty value
// list, a value beyond the property's limits, seeds outside [1, 10000].
DesignSweepSpec LoadDesignSweepSpec(const std::string& path);

// The scene and the rig of the spec's value `index`: the base's, changed
// for the properties that change them (what RunDesignSweep writes in
// OUT/designs/<property>=<value>/); the base's for those that change the
// capture's knobs. Throws InputError naming the spec's value when the
// scene cannot take it, as RunDesignSweep does before any run.
struct DesignFiles {
  SceneConfig scene;
  RigConfig rig;
};
DesignFiles DesignFilesOf(const DesignSweepSpec& spec, int index);

struct DesignSweepOptions {
  DesignSweepSpec spec;
  std::string out_dir;  // required
  int jobs = 2;
  int shard_index = 0, shard_count = 1;
  bool keep_datasets = false;
  // The runs of one seed whose board pairs the property leaves as they
  // are share one stereo calibration (SeededRunOptions::share_stereo): the
  // same rows, in about half the time.
  bool share_stereo = true;
  std::function<void(const std::string&)> progress;
  bool Check(std::string* why) const;
};

struct DesignSweepResult {
  std::vector<std::pair<double, MonteCarloSummary>> per_value;
  std::vector<std::string> written;  // relative to OUT
};

// Writes each value's design files, runs this shard's missing runs, then
// summarises every run present and writes the files above. Throws
// InputError for a value the scene cannot take (more balls than it has, a
// rig that meets the room) before any run, or a file that cannot be
// written. CHECK-fails on options that fail Check().
DesignSweepResult RunDesignSweep(const DesignSweepOptions& options);

// One table: per value, each block's mean NEES (and whether in band) and
// the extrinsic's RMS rotation and translation errors.
std::string FormatDesignSweep(const DesignSweepSpec& spec,
                              const DesignSweepResult& result);

}  // namespace mmcal
