// The evaluation stage (docs/evaluation.md, "Metrics"): a (coloured) lidar
// cloud registered to a reference cloud by point-to-plane ICP and measured
// against it (calib/cloud/cloud_evaluation.h); the printed figures and the
// evaluation.yaml report of `mmcal evaluate` and the chain.
//
// Frames and units: the cloud is in `cloud` (metres), the reference in
// `ref`; p_in_ref = ref_from_cloud * p_in_cloud.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "calib/cloud/cloud_evaluation.h"
#include "calib/cloud/point_cloud_io.h"

namespace mmcal {

// What the report records it was computed from.
struct EvaluationInputs {
  std::string cloud, reference, initial;  // initial empty: identity
  bool coloured_only = false;             // only the flag-0 points
};

// The points to evaluate of a cloud with the colouriser's `flag` scalar:
// one byte a point, 1 for the coloured ones (flag 0). Empty, with
// *coloured_only false, when the cloud has no flag or `all_points`.
// InputError naming `cloud_name` when no point is coloured.
std::vector<uint8_t> ColouredMask(const PointCloud& cloud,
                                  const std::string& cloud_name,
                                  bool all_points, bool* coloured_only);

// The figures as `mmcal evaluate` prints them (stdout).
void PrintEvaluation(const CloudEvaluation& ev,
                     const CloudEvaluationOptions& options,
                     const EvaluationInputs& inputs);

// evaluation.yaml's text (docs/evaluation.md, "Command line").
std::string EvaluationYaml(const CloudEvaluation& ev,
                           const CloudEvaluationOptions& options,
                           const EvaluationInputs& in);

}  // namespace mmcal
