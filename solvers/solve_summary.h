// What every solver of solvers/ reports about its solve, shared by
// AxisCalibrationSummary (solvers/axis_calibration.h),
// StereoCalibrationSummary (solvers/stereo_calibration.h) and
// ExtrinsicCalibrationSummary (solvers/extrinsic_calibration.h), and the
// pieces of the files and printed reports that show it.
//
// In the files (docs/formats.md, docs/axis-calibration.md) the keys are
//   usable, message                       EmitSolveStatus
//   termination, iterations               EmitSolveIterations
// and stereo.yaml's and extrinsic.yaml's `solve` block opens with
//   usable, message, termination, iterations, solve_time_s
// (EmitSolveSummary); axis.yaml has usable and message at the top level and
// termination and iterations at the head of its `solve` block.
// variance_factor and degrees_of_freedom sit in each file where its own
// writer puts them (the variance factor under `uncertainty`,
// solvers/covariance_yaml.h).
#pragma once

#include <string>

#include <yaml-cpp/emitter.h>

namespace mmcal {

// The part of a solve's summary every solver shares; see each derived
// summary for what its solve_time_s spans and the unit of its variance
// factor.
struct SolveSummary {
  bool usable = false;        // false: see message
  std::string message;        // why it is not usable, or "ok"
  std::string termination;    // Ceres's termination type of the final solve
  int iterations = 0;         // summed over all solves
  double solve_time_s = 0.0;  // wall time of the solves
  // The a-posteriori variance factor sigma0^2 = 2 * final cost / (residuals
  // - free parameters), and that denominator.
  double variance_factor = 0.0;
  int degrees_of_freedom = 0;
};

// Emits the keys `usable`, `message` into the open map.
void EmitSolveStatus(YAML::Emitter& out, const SolveSummary& s);

// Emits the keys `termination`, `iterations` into the open map.
void EmitSolveIterations(YAML::Emitter& out, const SolveSummary& s);

// Emits `usable`, `message`, `termination`, `iterations`, `solve_time_s`
// into the open map: the head of the `solve` block of stereo.yaml and
// extrinsic.yaml.
void EmitSolveSummary(YAML::Emitter& out, const SolveSummary& s);

// "usable (ok)" or "NOT USABLE (<message>)", for a printed report's first
// line.
std::string SolveStatusText(const SolveSummary& s);

}  // namespace mmcal
