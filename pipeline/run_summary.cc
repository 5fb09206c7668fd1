#include "pipeline/run_summary.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "report/mmcal_version.h"

namespace mmcal {
namespace {

// The chain's stages in order (the progress lines' names, pipeline/chain.cc).
constexpr const char* kChainStages[] = {
    "stereo calibration", "axis-offset calibration", "lidar-camera extrinsic",
    "colour and evaluate"};

std::string UtcNow() {
  const std::time_t now =
      std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buffer;
}

void EmitFigures(YAML::Emitter& out, const std::string& method,
                 const MethodFigures& f) {
  out << YAML::BeginMap;
  out << YAML::Key << "method" << YAML::Value << method;
  out << YAML::Key << "ok" << YAML::Value << f.ok;
  if (!f.ok) {
    out << YAML::Key << "failed_stage" << YAML::Value << f.failed_stage;
    out << YAML::Key << "message" << YAML::Value << f.message;
  }
  const std::vector<std::pair<const char*, double>> values = {
      {"rmse_m", f.rmse_m},
      {"mae_m", f.mae_m},
      {"std_m", f.std_m},
      {"density_all_per_m2", f.density_all_per_m2},
      {"density_near_per_m2", f.density_near_per_m2},
      {"wrong_colour_share", f.wrong_colour_share}};
  for (const auto& [key, v] : values) {
    out << YAML::Key << key << YAML::Value;
    if (std::isfinite(v)) {
      out << v;
    } else {
      out << YAML::Null;
    }
  }
  out << YAML::EndMap;
}

void EmitStage(YAML::Emitter& out, const std::string& name,
               const std::string& status, double time_s,
               const std::string& message) {
  out << YAML::BeginMap << YAML::Key << "name" << YAML::Value << name
      << YAML::Key << "status" << YAML::Value << status;
  if (time_s >= 0) out << YAML::Key << "time_s" << YAML::Value << time_s;
  if (!message.empty()) out << YAML::Key << "message" << YAML::Value << message;
  out << YAML::EndMap;
}

void EmitStages(YAML::Emitter& out, const ChainResult& r) {
  out << YAML::Key << "stages" << YAML::Value << YAML::BeginSeq;
  const std::size_t n = r.stage_times_s.size();
  for (std::size_t i = 0; i < n; ++i) {
    const auto& [name, time_s] = r.stage_times_s[i];
    const bool paper = name.rfind("paper mode", 0) == 0;
    std::string status = "ok", message;
    if (paper && r.paper_ran && !r.paper.ok) {
      status = "failed";
      message = r.paper.failed_stage + ": " + r.paper.message;
    } else if (!paper && r.status != 0 && i + 1 == n) {
      status = "failed";
      message = r.failed_stage + ": " + r.message;
    }
    EmitStage(out, name, status, time_s, message);
  }
  for (const char* stage : kChainStages) {
    const bool ran = std::any_of(
        r.stage_times_s.begin(), r.stage_times_s.end(),
        [&](const auto& s) { return s.first.rfind(stage, 0) == 0; });
    if (!ran) {
      EmitStage(out, stage, "skipped", -1,
                "not reached: " +
                    (r.failed_stage.empty() ? std::string("an earlier stage")
                                            : r.failed_stage) +
                    " failed");
    }
  }
  if (!r.options.paper_mode_too) {
    EmitStage(out, "paper mode", "skipped", -1, "not asked");
  }
  out << YAML::EndSeq;
}

}  // namespace

std::string RunSummaryYaml(const ChainResult& r,
                           const std::string& dataset_dir) {
  YAML::Emitter out;
  out.SetDoublePrecision(9);
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kRunFormatName;
  out << YAML::Key << "format_version" << YAML::Value << kRunFormatVersion;
  out << YAML::Key << "software" << YAML::Value << YAML::Flow << YAML::BeginMap
      << YAML::Key << "name" << YAML::Value << "mmcal" << YAML::Key << "version"
      << YAML::Value << MmcalVersion() << YAML::EndMap;
  out << YAML::Key << "date_utc" << YAML::Value << UtcNow();
  out << YAML::Key << "dataset" << YAML::Value << dataset_dir;
  out << YAML::Key << "threads" << YAML::Value << r.options.threads;
  out << YAML::Key << "status" << YAML::Value << r.status;
  out << YAML::Key << "failed_stage" << YAML::Value << r.failed_stage;
  out << YAML::Key << "message" << YAML::Value << r.message;
  out << YAML::Key << "total_time_s" << YAML::Value << r.total_s;
  EmitStages(out, r);
  out << YAML::Key << "results" << YAML::Value << YAML::BeginSeq;
  // A method's row when its colouring and evaluation ran (the stage list
  // says why the others did not).
  if (r.full.ok || !r.full.failed_stage.empty()) {
    EmitFigures(out, "mmcal (full method)", r.full);
  }
  if (r.paper_ran) EmitFigures(out, "paper mode (eq. 2, Horn)", r.paper);
  out << YAML::EndSeq;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace mmcal
