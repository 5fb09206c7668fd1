// Monte Carlo validation of the reported covariances (`mmcal montecarlo`,
// docs/sensitivity.md, "Monte Carlo"): the synthetic lab re-simulated with N
// seeds, the whole chain calibrated on each (pipeline/chain.h, paper mode
// off), and every calibrated block compared with the truth
// (pipeline/truth_errors.h): the NEES of each block against the chi-square
// 95 % band of its mean, and per coordinate the bias and the empirical
// against the predicted sigma.
//
// Runs and files (OUT = MonteCarloOptions::out_dir):
//   OUT/runs/seed_<S>.csv    one run's rows, written atomically when it ends
//                            (a run killed half-way leaves nothing); a run
//                            whose file exists is not run again (resume)
//   OUT/runs/seed_<S>.failed the failed stage and its message, for a run
//                            whose chain failed
//   OUT/work/seed_<S>/       the run's dataset while it runs (removed after,
//                            unless keep_datasets)
//   OUT/montecarlo.csv       every present run's rows, by seed (tidy:
//                            property,property_value,seed,metric,value,unit)
//   OUT/summary.yaml         the summary below
//   OUT/nees_<block>.svg     each run's NEES with the mean and its band
//   OUT/sigma_ratio.svg      empirical / predicted sigma per coordinate
// Runs are independent and deterministic per seed: each runs on one thread
// (the simulation and the chain), `jobs` of them at once, so the rows do not
// depend on `jobs`, on a resume or on `--shard`. Shards (shard_index of
// shard_count: the seeds whose position in the list is shard_index modulo
// shard_count) write into the same OUT; each summarises the runs present,
// and a last run over every seed, all present, writes the whole result.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace mmcal {

// The first line of montecarlo.csv and sweep.csv (the run files have none).
inline constexpr const char* kRunCsvHeader =
    "property,property_value,seed,metric,value,unit\n";

// What a run simulates: the scene and rig files (the rig is the truth) and
// the simulator's knobs the design sweeps vary (pipeline/design_sweep.h).
struct CaptureDesign {
  std::string scene_path = "configs/scenes/lab_static.yaml";
  std::string rig_path = "configs/rig_paper.yaml";
  // As `mmcal demo`: 4 scans a servo stop, every board pose of the scene.
  int scans_per_stop = 4;
  int max_board_views = -1;
  int servo_step_counts = 2;  // encoder counts between stops (0.176 deg)
  // The simulated range noise, as a multiple of the rig's sensor model
  // (calib/lidar/lidar_model.h); the calibration keeps its own model.
  double range_noise_scale = 1.0;
  double tape_sigma_m = 0.001;  // the tape measurements' noise
  // Also simulate the reference cloud and record the products (the cloud's
  // RMSE against the reference, the wrong-colour share) of the chain with
  // and without the offset model (ChainOptions::without_offset_model_too):
  // rows products.<method>.<metric>, <method> with_offset_model or
  // without_offset_model.
  bool compare_offset_model = false;
  bool Check(std::string* why) const;
};

// One run: a design and a seed, labelled for the CSV (property and its
// value) and named for its files (OUT/runs/<stem>.csv).
struct SeededRun {
  std::string property = "scene", value;
  std::string stem;
  CaptureDesign design;
  uint64_t seed = 1;
};

struct SeededRunOptions {
  std::string out_dir;
  int jobs = 2;  // runs at once, one thread each
  // Kept datasets have their board pairs (no stereo stage shared then).
  bool keep_datasets = false;
  // Runs whose board pairs would be the same (BoardPairsKey,
  // datasets/simulate.h: the same seed, cameras and board views, as in a
  // design sweep of the balls or the lidar) share the first one's stereo
  // stage: the runs that start after it has ended neither render nor
  // calibrate the boards (those that start while it runs calibrate their
  // own). The rows are the same as without (the stereo stage is
  // deterministic on its one thread), the runs about twice as fast.
  bool share_stereo = false;
  std::function<void(const std::string&)> progress;
};

// Runs those of `runs` without a file in OUT/runs (each simulated into
// OUT/work/<stem>, calibrated by the chain on one thread, compared with its
// truth; its rows written atomically when it ends). Throws InputError for
// a file that cannot be written or a design the simulator refuses (the
// first such error, once every running run has ended).
void RunSeededRuns(const std::vector<SeededRun>& runs,
                   const SeededRunOptions& options);

struct MonteCarloOptions {
  CaptureDesign design;
  std::string out_dir;  // required
  int runs = 30;
  uint64_t first_seed = 1;  // seeds first_seed .. first_seed + runs - 1
  int jobs = 2;             // runs at once, one thread each
  int shard_index = 0, shard_count = 1;
  bool keep_datasets = false;
  // One line per finished run and per step of the summary; null: quiet.
  std::function<void(const std::string&)> progress;
  bool Check(std::string* why) const;
};

// One coordinate over the runs whose block had an ok covariance.
struct CoordinateSummary {
  std::string name, unit;
  int runs = 0;
  double bias = 0.0;  // mean error
  double bias_standard_error = 0.0;
  double empirical_sigma = 0.0;  // sample standard deviation of the errors
  double predicted_sigma = 0.0;  // RMS of the reported 1-sigma
};

struct BlockSummary {
  std::string block;
  int dof = 0;
  int runs = 0;  // with an ok covariance
  double mean_nees = 0.0;
  double band_low = 0.0, band_high = 0.0;  // 95 % band of the mean
  bool InBand() const {
    return mean_nees >= band_low && mean_nees <= band_high;
  }
  std::vector<CoordinateSummary> coordinates;
};

// One product metric (a products.* row) over the runs that have it.
struct ProductSummary {
  std::string metric, unit;  // "products.with_offset_model.cloud_rmse", "m"
  int runs = 0;
  double mean = 0.0;
  double standard_error = 0.0;  // of the mean
};

struct MonteCarloSummary {
  int requested = 0;                  // seeds of the whole list (every shard)
  int present = 0;                    // runs whose file is in OUT/runs
  int failed = 0;                     // of those, runs whose chain failed
  std::vector<std::string> failures;  // "seed S: stage: message"
  std::vector<BlockSummary> blocks;
  std::vector<ProductSummary> products;  // in the runs' row order
  std::vector<std::string> written;      // files written, relative to OUT
};

// Runs this shard's missing runs, then summarises every run present and
// writes the files above. Throws InputError for a scene or rig file the
// simulator refuses (before any run) or a file that cannot be written; a
// run whose chain fails is a row (run.ok 0), not an error. CHECK-fails on
// options that fail Check().
MonteCarloSummary MonteCarloValidation(const MonteCarloOptions& options);

// One run's file as read back (OUT/runs/<stem>.csv, its rows without a
// header) and, for a failed run, the reason (<stem>.failed).
struct MonteCarloRunFile {
  uint64_t seed = 0;
  std::string csv;
  std::string failure;
  std::string path;  // named in an InputError for a malformed row
};

// The files of those of `runs` that are present in OUT/runs, in the order
// of `runs`.
std::vector<MonteCarloRunFile> ReadSeededRuns(
    const std::vector<SeededRun>& runs, const std::string& out_dir);

// The summary of run files, as MonteCarloValidation makes it (from the
// files' text, so that a resumed or sharded result is summarised from the
// same bytes as an uninterrupted one). Throws InputError for a malformed
// row. `written` is left empty.
MonteCarloSummary SummariseMonteCarloRuns(
    const std::vector<MonteCarloRunFile>& runs, int requested);

// Printed units of a file's unit: "rad" in degrees, "m" in millimetres,
// others as they are ("-" for none). PrintedScale(unit) * value is the
// printed value.
double PrintedScale(const std::string& unit);
std::string PrintedUnit(const std::string& unit);

// The summary's fields (runs_requested, runs_present, runs_failed,
// failures, blocks: each block's dof, runs, mean_nees, band_95, in_band and
// coordinates; products, when there are any) into an open YAML map.
void EmitMonteCarloSummary(YAML::Emitter* out, const MonteCarloSummary& s);

// The summary as a table (one line a block, then one a coordinate).
std::string FormatMonteCarloSummary(const MonteCarloSummary& summary);

}  // namespace mmcal
