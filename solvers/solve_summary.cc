#include "solvers/solve_summary.h"

#include <yaml-cpp/yaml.h>

namespace mmcal {

void EmitSolveStatus(YAML::Emitter& out, const SolveSummary& s) {
  out << YAML::Key << "usable" << YAML::Value << s.usable;
  out << YAML::Key << "message" << YAML::Value << s.message;
}

void EmitSolveIterations(YAML::Emitter& out, const SolveSummary& s) {
  out << YAML::Key << "termination" << YAML::Value << s.termination;
  out << YAML::Key << "iterations" << YAML::Value << s.iterations;
}

void EmitSolveSummary(YAML::Emitter& out, const SolveSummary& s) {
  EmitSolveStatus(out, s);
  EmitSolveIterations(out, s);
  out << YAML::Key << "solve_time_s" << YAML::Value << s.solve_time_s;
}

std::string SolveStatusText(const SolveSummary& s) {
  return std::string(s.usable ? "usable" : "NOT USABLE") + " (" + s.message +
         ")";
}

}  // namespace mmcal
