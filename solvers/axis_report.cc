// axis.yaml writer and reader, and the printed axis report
// (solvers/axis_report.h).
#include "solvers/axis_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <tuple>

#include <yaml-cpp/yaml.h>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/text.h"
#include "calib/io/yaml_util.h"
#include "solvers/covariance_yaml.h"
#include "solvers/solve_summary.h"

namespace mmcal {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr double kStrongCorrelation = 0.5;
// The estimated parameters and servo_from_lidar must agree this well when
// read back (17 significant digits are written).
constexpr double kConsistencyTolerance = 1e-9;

constexpr const char* kModel =
    "p_in_cloud = AngleAxis(-beta, y) * (servo_from_lidar * p_in_lidar); "
    "servo_from_lidar = (Exp(tilt_x, rotation_y, tilt_z), (offset_x, "
    "translation_y, offset_z))";
constexpr const char* kTangent =
    "the parameters themselves: tilt_x, tilt_z = x and z of servo_from_lidar's "
    "rotation vector (rad); offset_x, offset_z = x and z of its translation "
    "(m); rotation_y and translation_y are the fixed gauge";
constexpr const char* kVarianceKey = "variance_factor";

void EmitDoubles(YAML::Emitter& out, const double* v, int n) {
  out << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < n; ++i) out << v[i];
  out << YAML::EndSeq;
}

void EmitMatrix4(YAML::Emitter& out, const Eigen::Matrix4d& m) {
  out << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) out << m(i, j);
  }
  out << YAML::EndSeq;
}

// Degrees for tilts, millimetres for offsets.
double Display(int k, double v) { return k < 2 ? v * kRadToDeg : v * 1e3; }
const char* DisplayUnit(int k) { return k < 2 ? "deg" : "mm"; }

// The 1-sigma of the 4 estimated parameters (NaN without a covariance).
Eigen::VectorXd ParameterSigmas(const AxisCalibrationSummary& s) {
  return s.covariance.covariance.size() == 16
             ? s.covariance.Sigmas()
             : Eigen::VectorXd::Constant(4, NAN);
}

bool IsObservable(const AxisCalibrationSummary& s, int k) {
  return std::find(s.unobservable.begin(), s.unobservable.end(),
                   kAxisParamNames[k]) == s.unobservable.end();
}

// `estimated`: the 4 parameters with sigma, display values and
// observability.
void EmitEstimated(YAML::Emitter& out, const AxisCalibrationResult& result) {
  const AxisCalibrationSummary& s = result.summary;
  const Eigen::VectorXd sig = ParameterSigmas(s);
  out << YAML::Key << "estimated" << YAML::Value << YAML::BeginSeq;
  for (int k = 0; k < kNumAxisParams; ++k) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << kAxisParamNames[k];
    out << YAML::Key << "unit" << YAML::Value << kAxisParamUnits[k];
    out << YAML::Key << "value" << YAML::Value << result.params[k];
    out << YAML::Key << "sigma" << YAML::Value << sig(k);
    out << YAML::Key << "display_unit" << YAML::Value << DisplayUnit(k);
    out << YAML::Key << "display_value" << YAML::Value
        << Display(k, result.params[k]);
    out << YAML::Key << "display_sigma" << YAML::Value << Display(k, sig(k));
    out << YAML::Key << "observable" << YAML::Value << IsObservable(s, k);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
}

// `fixed`: the 2 gauge parameters held at the prior.
void EmitFixedGauge(YAML::Emitter& out, const AxisGauge& gauge) {
  out << YAML::Key << "fixed" << YAML::Value << YAML::BeginSeq;
  out << YAML::Flow << YAML::BeginMap << YAML::Key << "name" << YAML::Value
      << "rotation_y" << YAML::Key << "unit" << YAML::Value << "rad"
      << YAML::Key << "value" << YAML::Value << gauge.rotation_y_rad
      << YAML::Key << "why" << YAML::Value
      << "gauge: rotation about the servo axis (the encoder zero) turns the "
         "whole cloud rigidly; held at the prior"
      << YAML::EndMap;
  out << YAML::Flow << YAML::BeginMap << YAML::Key << "name" << YAML::Value
      << "translation_y" << YAML::Key << "unit" << YAML::Value << "m"
      << YAML::Key << "value" << YAML::Value << gauge.translation_y_m
      << YAML::Key << "why" << YAML::Value
      << "gauge: translation along the servo axis shifts the whole cloud; "
         "held at the prior"
      << YAML::EndMap;
  out << YAML::EndSeq;
}

// `observability`: the information matrix, its scaled spectrum and the
// parameters the scene cannot determine.
void EmitObservability(YAML::Emitter& out, const AxisCalibrationSummary& s) {
  out << YAML::Key << "observability" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "information_row_major" << YAML::Value;
  EmitMatrix4(out, s.information);
  out << YAML::Key << "reference_range_m" << YAML::Value << s.reference_range_m;
  out << YAML::Key << "eigenvalues_per_m2" << YAML::Value;
  EmitDoubles(out, s.information_eigenvalues.data(), 4);
  out << YAML::Key << "eigenvectors_columns_row_major" << YAML::Value;
  EmitMatrix4(out, s.information_eigenvectors);
  out << YAML::Key << "unobservable" << YAML::Value << YAML::Flow
      << s.unobservable;
  out << YAML::EndMap;
}

// `planarity`: pooled and per plane.
void EmitPlanarity(YAML::Emitter& out, const AxisCalibrationSummary& s) {
  out << YAML::Key << "planarity" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "rms_before_m" << YAML::Value << s.rms_before_m;
  out << YAML::Key << "rms_after_m" << YAML::Value << s.rms_after_m;
  out << YAML::Key << "expected_rms_m" << YAML::Value << s.expected_rms_m;
  out << YAML::Key << "planes" << YAML::Value << YAML::BeginSeq;
  for (const AxisPlaneStatistics& p : s.planes) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "normal" << YAML::Value;
    EmitVector(out, p.plane.normal);
    out << YAML::Key << "offset_m" << YAML::Value << p.plane.offset_m;
    out << YAML::Key << "centroid_m" << YAML::Value;
    EmitVector(out, p.centroid_in_cloud);
    out << YAML::Key << "points" << YAML::Value << p.num_points;
    out << YAML::Key << "rms_before_m" << YAML::Value << p.rms_before_m;
    out << YAML::Key << "rms_after_m" << YAML::Value << p.rms_after_m;
    out << YAML::Key << "expected_rms_m" << YAML::Value << p.expected_rms_m;
    out << YAML::Key << "whitened_rms" << YAML::Value << p.whitened_rms;
    if (!p.residuals_before.empty()) {
      out << YAML::Key << "residual_histogram" << YAML::Value << YAML::BeginMap
          << YAML::Key << "lo_m" << YAML::Value << p.residual_lo_m << YAML::Key
          << "bin_m" << YAML::Value << p.residual_bin_m << YAML::Key << "before"
          << YAML::Value << YAML::Flow << p.residuals_before << YAML::Key
          << "after" << YAML::Value << YAML::Flow << p.residuals_after
          << YAML::EndMap;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::EndMap;
}

// `points`: the counts and the returns the cloud dropped.
void EmitPointCounts(YAML::Emitter& out, const AxisCalibrationSummary& s) {
  const DroppedReturns& d = s.dropped;
  out << YAML::Key << "points" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "cloud" << YAML::Value << s.num_cloud_points;
  out << YAML::Key << "subsampled" << YAML::Value << s.num_points_subsampled;
  out << YAML::Key << "used" << YAML::Value << s.num_points_used;
  out << YAML::Key << "rejected" << YAML::Value << s.num_points_rejected;
  out << YAML::Key << "grazing" << YAML::Value << s.num_points_grazing;
  out << YAML::Key << "near_balls" << YAML::Value << s.num_points_near_balls;
  out << YAML::Key << "near_junctions" << YAML::Value
      << s.num_points_near_junctions;
  out << YAML::Key << "uneven" << YAML::Value << s.num_points_uneven;
  out << YAML::Key << "balls" << YAML::Value << s.ball_centres_in_cloud.size();
  out << YAML::Key << "dropped_returns" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "no_echo" << YAML::Value << d.no_echo;
  out << YAML::Key << "low_intensity" << YAML::Value << d.low_intensity;
  out << YAML::Key << "too_near" << YAML::Value << d.too_near;
  out << YAML::Key << "other_error_code" << YAML::Value << d.other_error_code;
  out << YAML::Key << "below_range_min" << YAML::Value << d.below_range_min;
  out << YAML::Key << "above_range_max" << YAML::Value << d.above_range_max;
  out << YAML::Key << "invalid_value" << YAML::Value << d.invalid_value;
  out << YAML::Key << "averaging_rejected" << YAML::Value
      << d.averaging_rejected;
  out << YAML::EndMap;
  out << YAML::EndMap;
}

// `solve`: termination and iterations (solvers/solve_summary.h), rounds,
// degrees of freedom, wall times.
void EmitSolveBlock(YAML::Emitter& out, const AxisCalibrationSummary& s) {
  out << YAML::Key << "solve" << YAML::Value << YAML::BeginMap;
  EmitSolveIterations(out, s);
  out << YAML::Key << "rounds" << YAML::Value << s.rounds;
  out << YAML::Key << "degrees_of_freedom" << YAML::Value
      << s.degrees_of_freedom;
  out << YAML::Key << "segmentation_time_s" << YAML::Value
      << s.segmentation_time_s;
  out << YAML::Key << "assignment_time_s" << YAML::Value << s.assignment_time_s;
  out << YAML::Key << "solve_time_s" << YAML::Value << s.solve_time_s;
  out << YAML::Key << "covariance_time_s" << YAML::Value << s.covariance_time_s;
  out << YAML::Key << "total_time_s" << YAML::Value << s.total_time_s;
  out << YAML::EndMap;
}

}  // namespace

std::string AxisCalibrationYaml(const AxisCalibrationResult& result,
                                const AxisInputs& inputs) {
  const AxisCalibrationSummary& s = result.summary;
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::Comment(
      "mmcal axis-offset calibration of the rotating lidar; keys are "
      "documented in docs/axis-calibration.md");
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kAxisFormatName;
  out << YAML::Key << "format_version" << YAML::Value << kAxisFormatVersion;
  out << YAML::Key << "model" << YAML::Value << kModel;
  out << YAML::Key << "servo_from_lidar" << YAML::Value;
  EmitPose(out, result.servo_from_lidar);
  EmitSolveStatus(out, s);
  out << YAML::Key << "warnings" << YAML::Value << s.warnings;
  EmitEstimated(out, result);
  EmitFixedGauge(out, result.gauge);
  out << YAML::Key << "uncertainty" << YAML::Value;
  EmitCovarianceReport(out, s.covariance, kTangent, kVarianceKey,
                       s.variance_factor);
  EmitObservability(out, s);
  EmitPlanarity(out, s);
  EmitPointCounts(out, s);
  EmitSolveBlock(out, s);
  out << YAML::Key << "inputs" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "sweep" << YAML::Value << inputs.sweep;
  out << YAML::Key << "prior" << YAML::Value << inputs.prior;
  out << YAML::Key << "averaged" << YAML::Value << inputs.averaged;
  out << YAML::EndMap;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void WriteAxisCalibrationYaml(const std::string& path,
                              const AxisCalibrationResult& result,
                              const AxisInputs& inputs) {
  WriteFileAtomically(path, AxisCalibrationYaml(result, inputs));
}

AxisCalibrationFile ReadAxisCalibrationYaml(const std::string& path,
                                            bool require_usable) {
  const YAML::Node root = LoadYamlFile(path, "axis calibration file");
  const YamlMapReader doc(path, root, "", "an mmcal axis.yaml mapping");
  const std::string format = doc.Get<std::string>("format", "'mmcal-axis'");
  if (format != kAxisFormatName) {
    doc.Fail("format", std::string("'") + kAxisFormatName + "'",
             "'" + format + "'");
  }
  const int version = doc.Get<int>("format_version", "an integer");
  if (version != kAxisFormatVersion) {
    doc.Fail("format_version", std::to_string(kAxisFormatVersion),
             std::to_string(version));
  }
  AxisCalibrationFile file;
  file.usable = doc.Get<bool>("usable", "true or false");
  file.message = doc.GetOr<std::string>("message", "", "a string");
  if (require_usable && !file.usable) {
    doc.Fail("usable", "true (a calibration the solver found usable)",
             "false: " + file.message);
  }
  file.servo_from_lidar = ReadPose(doc.Map(
      "servo_from_lidar", "a pose {rotation_vector_rad, translation_m}"));

  const YAML::Node estimated = doc.Sequence("estimated", "a list of 4 maps");
  if (estimated.size() != kNumAxisParams) {
    doc.Fail("estimated", "4 parameters (tilt_x, tilt_z, offset_x, offset_z)",
             std::to_string(estimated.size()) + " entries");
  }
  for (int k = 0; k < kNumAxisParams; ++k) {
    const std::string key = "estimated[" + std::to_string(k) + "]";
    const YamlMapReader item(path, estimated[k], key, "a parameter map");
    const std::string name = item.Get<std::string>("name", "a name");
    if (name != kAxisParamNames[k]) {
      item.Fail("name", std::string("'") + kAxisParamNames[k] + "'",
                "'" + name + "'");
    }
    file.params[k] = item.Get<double>("value", "a finite number");
    // sigma may be .nan for an unusable calibration.
    const YAML::Node sigma = item.Scalar("sigma", "a number");
    try {
      file.sigmas[k] = sigma.as<double>();
    } catch (const YAML::Exception&) {
      item.Fail("sigma", "a number", "'" + sigma.Scalar() + "'");
    }
  }
  const YAML::Node fixed = doc.Sequence("fixed", "a list of 2 maps");
  for (size_t k = 0; k < fixed.size(); ++k) {
    const std::string key = "fixed[" + std::to_string(k) + "]";
    const YamlMapReader item(path, fixed[k], key, "a parameter map");
    const std::string name = item.Get<std::string>("name", "a name");
    const double value = item.Get<double>("value", "a finite number");
    if (name == "rotation_y") {
      file.gauge.rotation_y_rad = value;
    } else if (name == "translation_y") {
      file.gauge.translation_y_m = value;
    } else {
      item.Fail("name", "'rotation_y' or 'translation_y'", "'" + name + "'");
    }
  }
  // The parameters and the pose must say the same.
  AxisGauge gauge;
  const std::array<double, kNumAxisParams> from_pose =
      AxisParamsFromServoFromLidar(file.servo_from_lidar, &gauge);
  for (int k = 0; k < kNumAxisParams; ++k) {
    if (std::abs(from_pose[k] - file.params[k]) > kConsistencyTolerance) {
      throw InputError(path, "estimated[" + std::to_string(k) + "].value",
                       std::string("the ") + kAxisParamNames[k] +
                           " of servo_from_lidar (" +
                           Sprintf("%.17g", from_pose[k]) + ")",
                       Sprintf("%.17g", file.params[k]));
    }
  }
  if (std::abs(gauge.rotation_y_rad - file.gauge.rotation_y_rad) >
          kConsistencyTolerance ||
      std::abs(gauge.translation_y_m - file.gauge.translation_y_m) >
          kConsistencyTolerance) {
    throw InputError(path, "fixed",
                     "the y components of servo_from_lidar's rotation vector "
                     "and translation",
                     "other values");
  }
  const YAML::Node uncertainty = doc.Node("uncertainty");
  if (!uncertainty) doc.Fail("uncertainty", "the uncertainty block", "nothing");
  const bool ok = YamlMapReader(path, uncertainty, "uncertainty")
                      .Get<bool>("ok", "true or false");
  if (ok) {
    const CovarianceReport cov =
        ReadCovarianceReport(uncertainty, path, "uncertainty", kVarianceKey);
    if (cov.covariance.rows() != kNumAxisParams) {
      throw InputError(path, "uncertainty.names", "the 4 estimated parameters",
                       std::to_string(cov.covariance.rows()) + " names");
    }
    file.covariance = cov.covariance;
  } else {
    file.covariance.setConstant(NAN);
  }
  const YamlMapReader obs = doc.Map("observability", "the observability block");
  const YAML::Node names = obs.Sequence("unobservable", "a list of names");
  for (size_t k = 0; k < names.size(); ++k) {
    if (!names[k].IsScalar()) {
      throw InputError(path,
                       "observability.unobservable[" + std::to_string(k) + "]",
                       "a name", YamlDescribe(names[k]));
    }
    file.unobservable.push_back(names[k].Scalar());
  }
  return file;
}

std::string FormatAxisReport(const AxisCalibrationResult& result) {
  const AxisCalibrationSummary& s = result.summary;
  const CovarianceReport& cov = s.covariance;
  const Eigen::VectorXd sig = ParameterSigmas(s);
  std::ostringstream o;
  o << "Axis-offset calibration (servo_from_lidar): " << SolveStatusText(s)
    << "\n";
  o << Sprintf(
      "  points: cloud %lld, solve subsample %d, used %d in %zu planes, "
      "rejected %d (k-sigma), grazing %d, at junctions %d, near %zu balls "
      "on the walls %d, in uneven discs %d\n",
      static_cast<long long>(s.num_cloud_points), s.num_points_subsampled,
      s.num_points_used, s.planes.size(), s.num_points_rejected,
      s.num_points_grazing, s.num_points_near_junctions,
      s.ball_centres_in_cloud.size(), s.num_points_near_balls,
      s.num_points_uneven);
  const DroppedReturns& d = s.dropped;
  o << Sprintf(
      "  returns that were no distance: %lld (no echo %lld, low intensity "
      "%lld, too near %lld, other codes %lld, below min %lld, above max %lld, "
      "invalid %lld); averaging rejected %lld\n",
      static_cast<long long>(d.NotDistances()),
      static_cast<long long>(d.no_echo),
      static_cast<long long>(d.low_intensity),
      static_cast<long long>(d.too_near),
      static_cast<long long>(d.other_error_code),
      static_cast<long long>(d.below_range_min),
      static_cast<long long>(d.above_range_max),
      static_cast<long long>(d.invalid_value),
      static_cast<long long>(d.averaging_rejected));
  o << Sprintf(
      "  solve %.2f s (segmentation %.2f, assignment %.2f, solves %.2f, "
      "covariance %.2f), %d iterations in %d rounds + final, %s, sigma0^2 "
      "%.4f\n",
      s.total_time_s, s.segmentation_time_s, s.assignment_time_s,
      s.solve_time_s, s.covariance_time_s, s.iterations, s.rounds,
      s.termination.c_str(), s.variance_factor);
  o << "\n  parameter (value +- 1-sigma)\n";
  const char* what[4] = {"tilt about the scanner's x", "tilt about its z",
                         "offset along x", "offset along z"};
  for (int k = 0; k < kNumAxisParams; ++k) {
    o << Sprintf("  %-9s %-27s %10.4f +- %-8.4f %s%s\n", kAxisParamNames[k],
                 what[k], Display(k, result.params[k]), Display(k, sig(k)),
                 DisplayUnit(k), IsObservable(s, k) ? "" : "  UNOBSERVABLE");
  }
  o << Sprintf("  %-9s %-27s %10.4f (fixed: gauge) deg\n", "rotation_y",
               "about the servo axis", result.gauge.rotation_y_rad * kRadToDeg);
  o << Sprintf("  %-9s %-27s %10.4f (fixed: gauge) mm\n", "transl_y",
               "along the servo axis", result.gauge.translation_y_m * 1e3);
  const Eigen::Vector3d w =
      QuaternionToRotationVector(result.servo_from_lidar.rotation);
  o << Sprintf(
      "  servo_from_lidar: rotation_vector_rad [%.6g, %.6g, %.6g], "
      "translation_m [%.6g, %.6g, %.6g]\n",
      w.x(), w.y(), w.z(), result.servo_from_lidar.translation.x(),
      result.servo_from_lidar.translation.y(),
      result.servo_from_lidar.translation.z());
  if (cov.ok) {
    const Eigen::MatrixXd corr = cov.Correlation();
    o << "  correlations |rho| >= " << kStrongCorrelation << ":";
    bool any = false;
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        if (std::abs(corr(i, j)) < kStrongCorrelation) continue;
        o << " " << kAxisParamNames[i] << "~" << kAxisParamNames[j]
          << Sprintf(" %+.3f", corr(i, j));
        any = true;
      }
    }
    o << (any ? "\n" : " none\n");
  }
  o << Sprintf("  information spectrum (planes marginalised, tilts x %.2f m): ",
               s.reference_range_m);
  const double max_ev = s.information_eigenvalues.maxCoeff();
  for (int i = 0; i < 4; ++i) {
    const double ev = s.information_eigenvalues(i);
    o << Sprintf("%s%.3g (rel %.2g)", i ? ", " : "", ev,
                 max_ev > 0 ? ev / max_ev : 0.0);
  }
  o << " per m^2\n";
  if (!s.unobservable.empty()) {
    o << "  the scene cannot determine:";
    for (const std::string& u : s.unobservable) o << " " << u;
    o << "\n";
  }
  for (const std::string& warning : s.warnings) {
    o << "  warning: " << warning << "\n";
  }
  o << Sprintf(
      "\n  planarity RMS: before %.2f mm, after %.2f mm, modelled range "
      "noise %.2f mm (after / modelled %.3f)\n",
      1e3 * s.rms_before_m, 1e3 * s.rms_after_m, 1e3 * s.expected_rms_m,
      s.expected_rms_m > 0 ? s.rms_after_m / s.expected_rms_m : 0.0);
  o << "  plane  normal                     offset   points   before    after "
       "modelled  whitened\n";
  for (size_t j = 0; j < s.planes.size(); ++j) {
    const AxisPlaneStatistics& p = s.planes[j];
    o << Sprintf(
        "  %5zu  (%+.3f %+.3f %+.3f)  %7.3f m %8d %6.2f mm %6.2f mm %6.2f mm "
        "%8.3f\n",
        j, p.plane.normal.x(), p.plane.normal.y(), p.plane.normal.z(),
        p.plane.offset_m, p.num_points, 1e3 * p.rms_before_m,
        1e3 * p.rms_after_m, 1e3 * p.expected_rms_m, p.whitened_rms);
  }
  return o.str();
}

}  // namespace mmcal
