// The `uncertainty` block every mmcal calibration file carries
// (stereo.yaml, axis.yaml, extrinsic.yaml; docs/formats.md): a
// CovarianceReport (solvers/covariance.h) as YAML, and back.
//
//   uncertainty:
//     ok: true
//     message: ok
//     tangent: <what the coordinates mean>
//     <variance factor key>: 1.02
//     names: [...]            one per coordinate
//     units: [...]
//     sigma: [...]            1-sigma, in units
//     covariance_row_major: [...]
//     correlation_row_major: [...]
//     unobservable: [...]     coordinates the data cannot determine
#pragma once

#include <string>

#include <yaml-cpp/yaml.h>

#include "solvers/covariance.h"

namespace mmcal {

// Emits the block's map (the caller has written the key).
void EmitCovarianceReport(YAML::Emitter& out, const CovarianceReport& report,
                          const std::string& tangent,
                          const std::string& variance_factor_key,
                          double variance_factor);

// Reads a block written by EmitCovarianceReport from `node` (the value of
// the `uncertainty` key); `file` and `field` (its key path) name it in
// InputError for a missing key, a wrong type or inconsistent sizes.
CovarianceReport ReadCovarianceReport(const YAML::Node& node,
                                      const std::string& file,
                                      const std::string& field,
                                      const std::string& variance_factor_key);

}  // namespace mmcal
