// run.yaml: what a chain run did, for people and for the report
// (report/run_report.h): the software and the date, the dataset, each
// stage's status, time and message in the order it ran (the stages it
// did not reach as skipped), and the results table's figures for the full
// method and paper mode (docs/formats.md, "run.yaml").
#pragma once

#include <string>

#include "pipeline/chain.h"

namespace mmcal {

inline constexpr const char* kRunFormatName = "mmcal-run";
inline constexpr int kRunFormatVersion = 1;

// The run.yaml text of `result` on the dataset at `dataset_dir`, dated
// now (UTC).
std::string RunSummaryYaml(const ChainResult& result,
                           const std::string& dataset_dir);

}  // namespace mmcal
