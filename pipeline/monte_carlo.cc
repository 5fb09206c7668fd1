#include "pipeline/monte_carlo.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>
#include <tuple>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/cloud/point_cloud_io.h"
#include "calib/core/atomic_file.h"
#include "calib/core/chi_square.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"
#include "calib/io/svg_plot.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/simulate.h"
#include "pipeline/chain.h"
#include "pipeline/dataset_inputs.h"
#include "pipeline/truth_errors.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

std::string Exact(double v) {
  char b[40];
  std::snprintf(b, sizeof(b), "%.17g", v);
  return b;
}

// `text` with the CSV's separators replaced.
std::string CsvField(std::string text) {
  std::replace(text.begin(), text.end(), ',', '_');
  std::replace(text.begin(), text.end(), '"', '_');
  std::replace(text.begin(), text.end(), '\n', '_');
  return text;
}

fs::path RunFile(const std::string& out_dir, const std::string& stem,
                 const char* extension) {
  return fs::path(out_dir) / "runs" / (stem + extension);
}

// --- One run -----------------------------------------------------------------

struct RunOutcome {
  std::string csv;      // the run's rows (no header)
  std::string failure;  // "stage: message" when the chain failed
  // "without the offset model: stage: message" when that comparison failed
  // (the run itself is ok): printed with the run's progress line.
  std::string note;
  double extrinsic_nees = std::nan("");
};

// A run's rows.
class RowWriter {
 public:
  explicit RowWriter(const SeededRun& run)
      : prefix_(CsvField(run.property) + "," + CsvField(run.value) + "," +
                std::to_string(run.seed) + ",") {}
  void Add(const std::string& metric, double value, const std::string& unit) {
    csv_ += prefix_ + metric + "," + Exact(value) + "," + unit + "\n";
  }
  const std::string& csv() const { return csv_; }

 private:
  std::string prefix_, csv_;
};

// Removes OUT/work/<stem> and the simulator's staging folders of it
// (datasets/simulate.h: <out>.tmp.<pid>), left by a run killed before.
void RemoveWork(const fs::path& work) {
  fs::remove_all(work);
  std::error_code ec;
  const std::string staging = work.filename().string() + ".tmp.";
  for (const fs::directory_entry& e :
       fs::directory_iterator(work.parent_path(), ec)) {
    if (e.path().filename().string().rfind(staging, 0) == 0) {
      fs::remove_all(e.path());
    }
  }
}

// The simulation of `run` into `work`.
SimulateOptions SimulationOf(const SeededRun& run, const fs::path& work) {
  const CaptureDesign& d = run.design;
  SimulateOptions sim;
  sim.scene_path = d.scene_path;
  sim.rig_path = d.rig_path;
  sim.out_dir = work.string();
  sim.seed = run.seed;
  sim.num_threads = 1;
  sim.max_board_views = d.max_board_views;
  sim.lidar.scans_per_stop = d.scans_per_stop;
  sim.lidar.step_counts = d.servo_step_counts;
  sim.ball_distance_sigma_m = d.tape_sigma_m;
  // The simulator's range noise model (datasets/simulate.h: lidar.noise is
  // used as given), scaled; the chain keeps its own sensor model.
  sim.lidar.noise.near_sigma_m *= d.range_noise_scale;
  sim.lidar.noise.far_relative_sigma *= d.range_noise_scale;
  // The NEES need no reference; the products' RMSE does.
  sim.reference_cloud = d.compare_offset_model;
  return sim;
}

// A method's products: whether it ran through, the cloud's RMSE against the
// reference (registered, point to plane) and the wrong-colour share.
void AddProducts(const std::string& method, const MethodFigures& f,
                 RowWriter* rows) {
  const std::string prefix = "products." + method + ".";
  rows->Add(prefix + "ok", f.ok ? 1 : 0, "");
  if (!f.ok) return;
  rows->Add(prefix + "cloud_rmse", f.rmse_m, "m");
  rows->Add(prefix + "wrong_colour_share", f.wrong_colour_share, "");
}

// The stereo stages of the runs by their board pairs' key, for
// SeededRunOptions::share_stereo; thread-safe. Each key's stage is kept
// until the last run of that key (Expect, once a run) has ended (Release).
class SharedStereoStages {
 public:
  using Stage = std::shared_ptr<const StereoStage>;
  void Expect(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++keys_[key].runs_left;
  }
  // {the stage of `key`, false} when a run has provided it (null when that
  // run had none); {null, false} while that run still computes it (the
  // caller computes its own rather than wait: never slower than no
  // sharing, and the same stage); {null, true} for the first run of
  // `key`, which must then Provide.
  std::pair<Stage, bool> Take(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    Key& k = keys_.at(key);
    if (!k.claimed) {
      k.claimed = true;
      return {nullptr, true};
    }
    return {k.provided ? k.stage : nullptr, false};
  }
  void Provide(const std::string& key, Stage stage) {
    std::lock_guard<std::mutex> lock(mutex_);
    Key& k = keys_.at(key);
    k.stage = std::move(stage);
    k.provided = true;
  }
  void Release(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto found = keys_.find(key);
    if (found != keys_.end() && --found->second.runs_left == 0) {
      keys_.erase(found);
    }
  }

 private:
  struct Key {
    int runs_left = 0;
    bool claimed = false;   // a run computes or has computed the stage
    bool provided = false;  // and has ended its stereo stage
    Stage stage;
  };
  std::mutex mutex_;
  std::map<std::string, Key> keys_;
};

// The run's stereo stage from `shared` when an earlier run of the same
// board pairs (`key`) has finished one; the first run of its board pairs
// provides its own (or none, when its chain stopped before the stereo
// stage) to the runs after it, also when it throws. No sharing: `shared`
// null.
class StereoFromOtherRuns {
 public:
  StereoFromOtherRuns(SharedStereoStages* shared, const std::string& key)
      : shared_(shared), key_(key) {
    if (shared_ != nullptr) std::tie(stage_, first_) = shared_->Take(key_);
  }
  ~StereoFromOtherRuns() {
    if (shared_ == nullptr) return;
    if (first_) shared_->Provide(key_, nullptr);
    shared_->Release(key_);
  }
  StereoFromOtherRuns(const StereoFromOtherRuns&) = delete;
  StereoFromOtherRuns& operator=(const StereoFromOtherRuns&) = delete;

  const SharedStereoStages::Stage& stage() const { return stage_; }
  void ProvideFrom(const ChainResult& result) {
    if (!first_) return;
    first_ = false;
    shared_->Provide(key_,
                     result.stereo_ran
                         ? std::make_shared<const StereoStage>(result.stereo)
                         : nullptr);
  }

 private:
  SharedStereoStages* shared_;
  std::string key_;
  SharedStereoStages::Stage stage_;
  bool first_ = false;
};

fs::path WorkOf(const SeededRun& run, const SeededRunOptions& o) {
  return fs::path(o.out_dir) / "work" / run.stem;
}

RunOutcome RunOne(const SeededRun& run, const SeededRunOptions& o,
                  SharedStereoStages* shared, const std::string& key) {
  const fs::path work = WorkOf(run, o);
  RemoveWork(work);  // a run killed before starts again
  SimulateOptions sim = SimulationOf(run, work);
  StereoFromOtherRuns stereo(shared, key);
  // With a stereo stage given, the board pairs are neither rendered nor
  // read: they would be those the stage was calibrated from.
  if (stereo.stage()) sim.max_board_views = 0;
  SimulateDataset(sim);
  DatasetLoadOptions load;
  load.reference_cloud = run.design.compare_offset_model;
  const DatasetInputs inputs = LoadDatasetInputs(work.string(), load);
  CHECK(inputs.truth.has_value()) << work << ": the simulation wrote no truth";
  ChainOptions chain;
  chain.threads = 1;
  chain.progress = false;
  chain.paper_mode_too = false;
  chain.without_offset_model_too = run.design.compare_offset_model;
  chain.extrinsic.ball_radius_m = inputs.truth->ball_radius_m;
  chain.given_stereo = stereo.stage();
  const ChainResult result = RunChain(inputs, chain);
  stereo.ProvideFrom(result);
  if (!o.keep_datasets) fs::remove_all(work);

  RunOutcome out;
  RowWriter rows(run);
  rows.Add("run.ok", result.status == 0 ? 1 : 0, "");
  if (result.status != 0) {
    out.failure = result.failed_stage + ": " + result.message;
  }
  for (const BlockTruthError& b :
       BlockErrorsAgainstTruth(result, *inputs.truth)) {
    rows.Add(b.block + ".dof", b.Dof(), "");
    if (b.covariance_ok) {
      rows.Add(b.block + ".nees", b.nees, "");
      if (b.block == "extrinsic_left_from_cloud") out.extrinsic_nees = b.nees;
    }
    for (int k = 0; k < b.Dof(); ++k) {
      const std::string m = b.block + "." + b.names[k];
      rows.Add(m + ".error", b.error(k), b.units[k]);
      if (b.covariance_ok) {
        rows.Add(m + ".sigma", std::sqrt(b.covariance(k, k)), b.units[k]);
      }
    }
    if (b.block == "extrinsic_left_from_cloud") {
      rows.Add(b.block + ".rotation_error", b.error.head<3>().norm(), "rad");
      rows.Add(b.block + ".translation_error", b.error.tail<3>().norm(), "m");
    }
  }
  if (run.design.compare_offset_model && result.status == 0) {
    AddProducts("with_offset_model", result.full, &rows);
  }
  if (result.without_offset_model_ran) {
    const MethodFigures& f = result.without_offset_model;
    AddProducts("without_offset_model", f, &rows);
    if (!f.ok) {
      out.note =
          "without the offset model: " + f.failed_stage + ": " + f.message;
    }
  }
  out.csv = rows.csv();
  return out;
}

// This shard's runs of the Monte Carlo list.
std::vector<SeededRun> MonteCarloRuns(const MonteCarloOptions& o,
                                      bool this_shard_only) {
  std::vector<SeededRun> runs;
  for (int i = 0; i < o.runs; ++i) {
    if (this_shard_only && i % o.shard_count != o.shard_index) continue;
    SeededRun r;
    r.property = "scene";
    r.value = fs::path(o.design.scene_path).stem().string();
    r.seed = o.first_seed + static_cast<uint64_t>(i);
    r.stem = "seed_" + std::to_string(r.seed);
    r.design = o.design;
    runs.push_back(r);
  }
  return runs;
}

// --- Summary -----------------------------------------------------------------

// One run's metrics as read back from its file (so that a resumed or
// sharded result is summarised from the same text as an uninterrupted one).
struct RunRows {
  uint64_t seed = 0;
  bool ok = false;
  std::vector<std::pair<std::string, double>> metrics;  // in file order
  std::map<std::string, std::string> units;
};

RunRows ParseRun(uint64_t seed, const std::string& csv,
                 const std::string& path) {
  RunRows r;
  r.seed = seed;
  std::istringstream in(csv);
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::stringstream fields(line);
    for (std::string x; std::getline(fields, x, ',');) f.push_back(x);
    if (line.back() == ',') f.push_back("");
    if (f.size() != 6) {
      throw InputError(path, "line " + std::to_string(line_number),
                       "6 comma-separated fields", line);
    }
    char* end = nullptr;
    const double v = std::strtod(f[4].c_str(), &end);
    if (end == f[4].c_str()) {
      throw InputError(path, "line " + std::to_string(line_number),
                       "a number in the value field", f[4]);
    }
    if (f[3] == "run.ok") r.ok = v != 0.0;
    r.metrics.emplace_back(f[3], v);
    r.units[f[3]] = f[5];
  }
  return r;
}

// Mean and sample standard deviation.
std::pair<double, double> MeanAndSigma(const std::vector<double>& v) {
  if (v.empty()) return {std::nan(""), std::nan("")};
  double sum = 0;
  for (double x : v) sum += x;
  const double mean = sum / v.size();
  double sq = 0;
  for (double x : v) sq += (x - mean) * (x - mean);
  return {mean, v.size() > 1 ? std::sqrt(sq / (v.size() - 1)) : std::nan("")};
}

// Per block: each run's NEES; per coordinate: each run's error and sigma
// (runs with the block's NEES only: an ok covariance).
struct BlockSamples {
  int dof = 0;
  std::vector<uint64_t> seeds;
  std::vector<double> nees;
  std::vector<std::string> coordinates;  // in file order
  std::map<std::string, std::vector<double>> errors, sigmas;
  std::map<std::string, std::string> units;
};

std::vector<std::pair<std::string, BlockSamples>> CollectBlocks(
    const std::vector<RunRows>& runs) {
  std::vector<std::pair<std::string, BlockSamples>> blocks;
  const auto block_of = [&](const std::string& name) -> BlockSamples& {
    for (auto& [n, b] : blocks) {
      if (n == name) return b;
    }
    blocks.emplace_back(name, BlockSamples{});
    return blocks.back().second;
  };
  for (const RunRows& run : runs) {
    std::map<std::string, double> m(run.metrics.begin(), run.metrics.end());
    for (const auto& [metric, value] : run.metrics) {
      const size_t dot = metric.rfind(".nees");
      if (dot == std::string::npos || dot + 5 != metric.size()) continue;
      const std::string name = metric.substr(0, dot);
      BlockSamples& b = block_of(name);
      b.dof = static_cast<int>(m[name + ".dof"]);
      b.seeds.push_back(run.seed);
      b.nees.push_back(value);
      for (const auto& [metric2, v2] : run.metrics) {
        const std::string prefix = name + ".";
        const std::string suffix = ".error";
        if (metric2.rfind(prefix, 0) != 0 || metric2.size() <= suffix.size() ||
            metric2.compare(metric2.size() - suffix.size(), suffix.size(),
                            suffix) != 0)
          continue;
        const std::string c = metric2.substr(
            prefix.size(), metric2.size() - prefix.size() - suffix.size());
        if (!b.errors.count(c)) b.coordinates.push_back(c);
        b.errors[c].push_back(v2);
        b.sigmas[c].push_back(m[prefix + c + ".sigma"]);
        b.units[c] = run.units.at(metric2);
      }
    }
  }
  return blocks;
}

BlockSummary Summarise(const std::string& name, const BlockSamples& b) {
  BlockSummary s;
  s.block = name;
  s.dof = b.dof;
  s.runs = static_cast<int>(b.nees.size());
  s.mean_nees = MeanAndSigma(b.nees).first;
  std::tie(s.band_low, s.band_high) = MeanNeesBand95(s.runs, s.dof);
  for (const std::string& c : b.coordinates) {
    CoordinateSummary cs;
    cs.name = c;
    cs.unit = b.units.at(c);
    const std::vector<double>& e = b.errors.at(c);
    cs.runs = static_cast<int>(e.size());
    std::tie(cs.bias, cs.empirical_sigma) = MeanAndSigma(e);
    cs.bias_standard_error = cs.empirical_sigma / std::sqrt(cs.runs);
    double sq = 0;
    for (double sigma : b.sigmas.at(c)) sq += sigma * sigma;
    cs.predicted_sigma = std::sqrt(sq / cs.runs);
    s.coordinates.push_back(cs);
  }
  return s;
}

// Every products.* metric but the .ok flags: mean and its standard error
// over the runs that have it.
std::vector<ProductSummary> SummariseProducts(
    const std::vector<RunRows>& runs) {
  std::vector<std::pair<std::string, std::vector<double>>> samples;
  std::map<std::string, std::string> units;
  for (const RunRows& run : runs) {
    for (const auto& [metric, value] : run.metrics) {
      if (metric.rfind("products.", 0) != 0) continue;
      if (metric.size() >= 3 &&
          metric.compare(metric.size() - 3, 3, ".ok") == 0)
        continue;
      auto it = std::find_if(samples.begin(), samples.end(),
                             [&](const auto& e) { return e.first == metric; });
      if (it == samples.end()) {
        samples.emplace_back(metric, std::vector<double>{});
        it = samples.end() - 1;
      }
      it->second.push_back(value);
      units[metric] = run.units.at(metric);
    }
  }
  std::vector<ProductSummary> out;
  for (const auto& [metric, values] : samples) {
    ProductSummary p;
    p.metric = metric;
    p.unit = units[metric];
    p.runs = static_cast<int>(values.size());
    double sigma = 0.0;
    std::tie(p.mean, sigma) = MeanAndSigma(values);
    p.standard_error = p.runs > 1 ? sigma / std::sqrt(p.runs) : 0.0;
    out.push_back(p);
  }
  return out;
}

// The summary of run files and the per-block samples it was made from
// (the plots draw each run's NEES).
struct SummaryAndSamples {
  MonteCarloSummary summary;
  std::vector<std::pair<std::string, BlockSamples>> blocks;
};

SummaryAndSamples SummariseWithSamples(
    const std::vector<MonteCarloRunFile>& files, int requested) {
  SummaryAndSamples out;
  MonteCarloSummary& s = out.summary;
  s.requested = requested;
  std::vector<RunRows> runs;
  for (const MonteCarloRunFile& f : files) {
    runs.push_back(ParseRun(f.seed, f.csv, f.path));
    ++s.present;
    if (runs.back().ok) continue;
    ++s.failed;
    std::string why = f.failure;
    while (!why.empty() && why.back() == '\n') why.pop_back();
    s.failures.push_back("seed " + std::to_string(f.seed) + ": " + why);
  }
  out.blocks = CollectBlocks(runs);
  for (const auto& [name, samples] : out.blocks) {
    s.blocks.push_back(Summarise(name, samples));
  }
  s.products = SummariseProducts(runs);
  return out;
}

// The 95 % band of a sample standard deviation over its true value, n runs.
std::pair<double, double> SigmaRatioBand95(int n) {
  if (n < 2) return {std::nan(""), std::nan("")};
  const double dof = n - 1;
  return {std::sqrt(ChiSquareQuantile(dof, 0.025) / dof),
          std::sqrt(ChiSquareQuantile(dof, 0.975) / dof)};
}

std::string NeesPlot(const BlockSummary& s, const BlockSamples& b) {
  SvgPlot p;
  p.title = s.block + ": NEES of each run (" + std::to_string(s.dof) +
            " dof, " + std::to_string(s.runs) + " runs)";
  p.x_label = "seed";
  p.y_label = "NEES";
  SvgSeries runs;
  runs.label = "run";
  for (size_t k = 0; k < b.seeds.size(); ++k) {
    runs.x.push_back(static_cast<double>(b.seeds[k]));
    runs.y.push_back(b.nees[k]);
  }
  p.series.push_back(runs);
  p.bands.push_back({s.band_low, s.band_high, "95 % band of the mean", ""});
  p.hlines.push_back({s.mean_nees, "mean", "#d62728", false});
  p.hlines.push_back(
      {static_cast<double>(s.dof), "dof (expected mean)", "", true});
  return RenderSvgPlot(p);
}

std::string SigmaRatioPlot(const MonteCarloSummary& summary) {
  SvgPlot p;
  p.title = "empirical over predicted sigma, per coordinate";
  p.x_label = "coordinate";
  p.y_label = "empirical sigma / predicted sigma";
  SvgSeries ratio;
  ratio.label = "ratio";
  int runs = 0;
  for (const BlockSummary& b : summary.blocks) {
    for (const CoordinateSummary& c : b.coordinates) {
      ratio.x.push_back(static_cast<double>(p.x_tick_labels.size()));
      ratio.y.push_back(c.empirical_sigma / c.predicted_sigma);
      p.x_tick_labels.push_back(b.block + "." + c.name);
      runs = std::max(runs, c.runs);
    }
  }
  p.series.push_back(ratio);
  const auto [lo, hi] = SigmaRatioBand95(runs);
  if (std::isfinite(lo)) {
    p.bands.push_back({lo, hi, "95 % band of the ratio", ""});
  }
  p.hlines.push_back({1.0, "honest", "", true});
  p.width_px = 960;
  p.height_px = 520;
  return RenderSvgPlot(p);
}

std::string SummaryYaml(const MonteCarloSummary& s,
                        const MonteCarloOptions& o) {
  YAML::Emitter y;
  y.SetDoublePrecision(10);
  y << YAML::BeginMap;
  y << YAML::Key << "scene" << YAML::Value << o.design.scene_path;
  y << YAML::Key << "rig" << YAML::Value << o.design.rig_path;
  y << YAML::Key << "first_seed" << YAML::Value << o.first_seed;
  EmitMonteCarloSummary(&y, s);
  y << YAML::EndMap;
  return std::string(y.c_str()) + "\n";
}

// Reads every run file present (all shards), summarises and writes the
// result files.
MonteCarloSummary SummariseRuns(const MonteCarloOptions& o) {
  const std::vector<MonteCarloRunFile> files =
      ReadSeededRuns(MonteCarloRuns(o, false), o.out_dir);
  std::string all = kRunCsvHeader;
  for (const MonteCarloRunFile& f : files) all += f.csv;
  SummaryAndSamples summarised = SummariseWithSamples(files, o.runs);
  MonteCarloSummary& s = summarised.summary;
  const auto& blocks = summarised.blocks;
  std::vector<std::pair<std::string, std::string>> outputs = {
      {"montecarlo.csv", all}, {"summary.yaml", SummaryYaml(s, o)}};
  for (size_t k = 0; k < blocks.size(); ++k) {
    if (s.blocks[k].runs == 0) continue;
    outputs.emplace_back("nees_" + blocks[k].first + ".svg",
                         NeesPlot(s.blocks[k], blocks[k].second));
  }
  if (!s.blocks.empty()) {
    outputs.emplace_back("sigma_ratio.svg", SigmaRatioPlot(s));
  }
  for (const auto& [name, contents] : outputs) {
    WriteFileAtomically((fs::path(o.out_dir) / name).string(), contents);
    s.written.push_back(name);
  }
  return s;
}

// Whether `v` lies in [lo, hi]; else *why names the field and the range.
bool InRange(double v, double lo, double hi, const char* field,
             std::string* why) {
  if (v >= lo && v <= hi) return true;
  if (why) {
    std::ostringstream s;
    s << field << " must lie in [" << lo << ", " << hi << "], got " << v;
    *why = s.str();
  }
  return false;
}

}  // namespace

bool CaptureDesign::Check(std::string* why) const {
  if (scene_path.empty() || rig_path.empty()) {
    if (why) *why = "scene_path and rig_path are required";
    return false;
  }
  return InRange(scans_per_stop, 1, 100, "scans_per_stop", why) &&
         InRange(max_board_views, -1, 1000, "max_board_views", why) &&
         InRange(servo_step_counts, 1, 4096, "servo_step_counts", why) &&
         InRange(range_noise_scale, 0, 100, "range_noise_scale", why) &&
         InRange(tape_sigma_m, 0, 0.1, "tape_sigma_m", why);
}

bool MonteCarloOptions::Check(std::string* why) const {
  if (!design.Check(why)) return false;
  if (out_dir.empty()) {
    if (why) *why = "out_dir: an output directory is required";
    return false;
  }
  if (!(shard_count >= 1 && shard_index >= 0 && shard_index < shard_count)) {
    if (why) *why = "shard: index I of N needs 0 <= I < N";
    return false;
  }
  return InRange(runs, 1, 100000, "runs", why) &&
         InRange(jobs, 1, 1024, "jobs", why);
}

void RunSeededRuns(const std::vector<SeededRun>& all,
                   const SeededRunOptions& o) {
  EnsureDirectory((fs::path(o.out_dir) / "runs").string());
  std::vector<const SeededRun*> pending;
  for (const SeededRun& r : all) {
    if (!fs::exists(RunFile(o.out_dir, r.stem, ".csv"))) pending.push_back(&r);
  }
  if (o.progress) {
    o.progress(std::to_string(pending.size()) + " of " +
               std::to_string(all.size()) + " runs to do (" +
               std::to_string(all.size() - pending.size()) +
               " already done), " + std::to_string(o.jobs) + " at once");
  }
  SharedStereoStages shared;
  SharedStereoStages* share =
      o.share_stereo && !o.keep_datasets ? &shared : nullptr;
  std::vector<std::string> keys(pending.size());
  if (share != nullptr) {
    // The keys of each design's runs at once: a key reads the scene and
    // rig files and places the boards (a quarter of a second), and the
    // runs of one design differ in their seed alone as far as the boards
    // go (SimulationOf sets no other board option).
    std::map<std::tuple<std::string, std::string, int>, std::vector<size_t>>
        by_design;
    for (size_t i = 0; i < pending.size(); ++i) {
      const CaptureDesign& d = pending[i]->design;
      by_design[{d.scene_path, d.rig_path, d.max_board_views}].push_back(i);
    }
    for (const auto& [design, runs] : by_design) {
      std::vector<uint64_t> seeds;
      for (size_t i : runs) seeds.push_back(pending[i]->seed);
      const std::vector<std::string> design_keys = BoardPairsKeys(
          SimulationOf(*pending[runs[0]], WorkOf(*pending[runs[0]], o)), seeds);
      for (size_t k = 0; k < runs.size(); ++k) {
        keys[runs[k]] = design_keys[k];
        shared.Expect(keys[runs[k]]);
      }
    }
  }
  std::atomic<size_t> next{0};
  std::atomic<int> done{0};
  std::mutex mutex;
  std::exception_ptr error;
  const auto worker = [&] {
    for (size_t i = next++; i < pending.size(); i = next++) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (error) return;
      }
      const SeededRun& run = *pending[i];
      const SteadyTime t = Now();
      try {
        const RunOutcome r = RunOne(run, o, share, keys[i]);
        const fs::path failed = RunFile(o.out_dir, run.stem, ".failed");
        if (!r.failure.empty()) {
          WriteFileAtomically(failed.string(), r.failure + "\n");
        } else {
          fs::remove(failed);
        }
        WriteFileAtomically(RunFile(o.out_dir, run.stem, ".csv").string(),
                            r.csv);
        std::lock_guard<std::mutex> lock(mutex);
        if (o.progress) {
          char line[160];
          std::snprintf(line, sizeof(line),
                        "[%d/%zu] %s: %s, extrinsic NEES %.2f, %.0f s", ++done,
                        pending.size(), run.stem.c_str(),
                        r.failure.empty() ? "ok" : "failed", r.extrinsic_nees,
                        SecondsSince(t));
          o.progress(line + (r.failure.empty() ? "" : " (" + r.failure + ")") +
                     (r.note.empty() ? "" : "; " + r.note));
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        return;
      }
    }
  };
  std::vector<std::thread> threads;
  const int n = std::min<int>(o.jobs, static_cast<int>(pending.size()));
  for (int k = 0; k < n; ++k) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  std::error_code ec;  // the work folder removed when empty
  fs::remove(fs::path(o.out_dir) / "work", ec);
}

std::vector<MonteCarloRunFile> ReadSeededRuns(
    const std::vector<SeededRun>& runs, const std::string& out_dir) {
  std::vector<MonteCarloRunFile> files;
  for (const SeededRun& r : runs) {
    const fs::path csv = RunFile(out_dir, r.stem, ".csv");
    if (!fs::exists(csv)) continue;
    MonteCarloRunFile f;
    f.seed = r.seed;
    f.path = csv.string();
    f.csv = ReadFileBytes(csv.string());
    const fs::path failed = RunFile(out_dir, r.stem, ".failed");
    if (fs::exists(failed)) f.failure = ReadFileBytes(failed.string());
    files.push_back(std::move(f));
  }
  return files;
}

double PrintedScale(const std::string& unit) {
  if (unit == "rad") return 180.0 / M_PI;
  if (unit == "m") return 1e3;
  return 1.0;
}
std::string PrintedUnit(const std::string& unit) {
  if (unit == "rad") return "deg";
  if (unit == "m") return "mm";
  return unit.empty() ? "-" : unit;
}

void EmitMonteCarloSummary(YAML::Emitter* out, const MonteCarloSummary& s) {
  YAML::Emitter& y = *out;
  y << YAML::Key << "runs_requested" << YAML::Value << s.requested;
  y << YAML::Key << "runs_present" << YAML::Value << s.present;
  y << YAML::Key << "runs_failed" << YAML::Value << s.failed;
  y << YAML::Key << "failures" << YAML::Value << YAML::BeginSeq;
  for (const std::string& f : s.failures) y << f;
  y << YAML::EndSeq;
  y << YAML::Key << "blocks" << YAML::Value << YAML::BeginSeq;
  for (const BlockSummary& b : s.blocks) {
    y << YAML::BeginMap;
    y << YAML::Key << "block" << YAML::Value << b.block;
    y << YAML::Key << "dof" << YAML::Value << b.dof;
    y << YAML::Key << "runs" << YAML::Value << b.runs;
    y << YAML::Key << "mean_nees" << YAML::Value << b.mean_nees;
    y << YAML::Key << "band_95" << YAML::Value << YAML::Flow << YAML::BeginSeq
      << b.band_low << b.band_high << YAML::EndSeq;
    y << YAML::Key << "in_band" << YAML::Value << b.InBand();
    y << YAML::Key << "coordinates" << YAML::Value << YAML::BeginSeq;
    for (const CoordinateSummary& c : b.coordinates) {
      y << YAML::Flow << YAML::BeginMap;
      y << YAML::Key << "name" << YAML::Value << c.name;
      y << YAML::Key << "unit" << YAML::Value << c.unit;
      y << YAML::Key << "bias" << YAML::Value << c.bias;
      y << YAML::Key << "bias_standard_error" << YAML::Value
        << c.bias_standard_error;
      y << YAML::Key << "empirical_sigma" << YAML::Value << c.empirical_sigma;
      y << YAML::Key << "predicted_sigma" << YAML::Value << c.predicted_sigma;
      y << YAML::EndMap;
    }
    y << YAML::EndSeq << YAML::EndMap;
  }
  y << YAML::EndSeq;
  if (s.products.empty()) return;
  y << YAML::Key << "products" << YAML::Value << YAML::BeginSeq;
  for (const ProductSummary& p : s.products) {
    y << YAML::Flow << YAML::BeginMap;
    y << YAML::Key << "metric" << YAML::Value << p.metric;
    y << YAML::Key << "unit" << YAML::Value << p.unit;
    y << YAML::Key << "runs" << YAML::Value << p.runs;
    y << YAML::Key << "mean" << YAML::Value << p.mean;
    y << YAML::Key << "standard_error" << YAML::Value << p.standard_error;
    y << YAML::EndMap;
  }
  y << YAML::EndSeq;
}

MonteCarloSummary SummariseMonteCarloRuns(
    const std::vector<MonteCarloRunFile>& files, int requested) {
  return SummariseWithSamples(files, requested).summary;
}

MonteCarloSummary MonteCarloValidation(const MonteCarloOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  // The inputs checked before anything is written.
  const RigConfig rig = LoadRig(options.design.rig_path);
  LoadSceneConfig(options.design.scene_path, rig);
  RequireOutputDirectoryPath(options.out_dir);
  SeededRunOptions run;
  run.out_dir = options.out_dir;
  run.jobs = options.jobs;
  run.keep_datasets = options.keep_datasets;
  run.progress = options.progress;
  RunSeededRuns(MonteCarloRuns(options, true), run);
  return SummariseRuns(options);
}

std::string FormatMonteCarloSummary(const MonteCarloSummary& s) {
  std::ostringstream out;
  char line[256];
  std::snprintf(line, sizeof(line), "runs: %d present of %d, %d failed\n",
                s.present, s.requested, s.failed);
  out << line;
  for (const std::string& f : s.failures) out << "  " << f << "\n";
  std::snprintf(line, sizeof(line), "%-28s %4s %5s %10s  %-17s %s\n", "block",
                "dof", "runs", "mean NEES", "95 % band", "");
  out << line;
  for (const BlockSummary& b : s.blocks) {
    std::snprintf(line, sizeof(line),
                  "%-28s %4d %5d %10.3f  %7.3f..%-8.3f %s\n", b.block.c_str(),
                  b.dof, b.runs, b.mean_nees, b.band_low, b.band_high,
                  b.InBand() ? "in band" : "OUTSIDE");
    out << line;
  }
  std::snprintf(line, sizeof(line), "\n%-40s %6s %12s %12s %12s %12s %7s\n",
                "coordinate", "unit", "bias", "bias s.e.", "empirical",
                "predicted", "ratio");
  out << line;
  for (const BlockSummary& b : s.blocks) {
    for (const CoordinateSummary& c : b.coordinates) {
      const double k = PrintedScale(c.unit);
      std::snprintf(
          line, sizeof(line), "%-40s %6s %12.5g %12.5g %12.5g %12.5g %7.3f\n",
          (b.block + "." + c.name).c_str(), PrintedUnit(c.unit).c_str(),
          k * c.bias, k * c.bias_standard_error, k * c.empirical_sigma,
          k * c.predicted_sigma, c.empirical_sigma / c.predicted_sigma);
      out << line;
    }
  }
  return out.str();
}

}  // namespace mmcal
