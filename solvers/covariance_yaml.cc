#include "solvers/covariance_yaml.h"

#include <cmath>
#include <vector>

#include "calib/core/input_error.h"
#include "calib/io/yaml_util.h"

namespace mmcal {

void EmitCovarianceReport(YAML::Emitter& out, const CovarianceReport& report,
                          const std::string& tangent,
                          const std::string& variance_factor_key,
                          double variance_factor) {
  out << YAML::BeginMap;
  out << YAML::Key << "ok" << YAML::Value << report.ok;
  out << YAML::Key << "message" << YAML::Value << report.message;
  out << YAML::Key << "tangent" << YAML::Value << tangent;
  out << YAML::Key << variance_factor_key << YAML::Value << variance_factor;
  out << YAML::Key << "names" << YAML::Value << YAML::Flow << report.names;
  out << YAML::Key << "units" << YAML::Value << YAML::Flow << report.units;
  const Eigen::VectorXd sigma = report.Sigmas();
  out << YAML::Key << "sigma" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < sigma.size(); ++i) out << sigma(i);
  out << YAML::EndSeq;
  out << YAML::Key << "covariance_row_major" << YAML::Value << YAML::Flow
      << YAML::BeginSeq;
  for (int i = 0; i < report.covariance.rows(); ++i) {
    for (int j = 0; j < report.covariance.cols(); ++j) {
      out << report.covariance(i, j);
    }
  }
  out << YAML::EndSeq;
  out << YAML::Key << "correlation_row_major" << YAML::Value << YAML::Flow
      << YAML::BeginSeq;
  const Eigen::MatrixXd correlation = report.Correlation();
  for (int i = 0; i < correlation.rows(); ++i) {
    for (int j = 0; j < correlation.cols(); ++j) out << correlation(i, j);
  }
  out << YAML::EndSeq;
  out << YAML::Key << "unobservable" << YAML::Value << YAML::Flow
      << report.unobservable;
  out << YAML::EndMap;
}

CovarianceReport ReadCovarianceReport(const YAML::Node& node,
                                      const std::string& file,
                                      const std::string& field,
                                      const std::string& variance_factor_key) {
  const YamlMapReader map(file, node, field,
                          "an uncertainty map {ok, message, " +
                              variance_factor_key + ", names, ...}");
  // A list of names (every item a scalar).
  auto strings = [&](const std::string& key) {
    const YAML::Node list = map.Sequence(key, "a list of strings");
    std::vector<std::string> out;
    for (size_t i = 0; i < list.size(); ++i) {
      if (!list[i].IsScalar()) {
        throw InputError(file, map.PathOf(key) + "[" + std::to_string(i) + "]",
                         "a string", YamlDescribe(list[i]));
      }
      out.push_back(list[i].Scalar());
    }
    return out;
  };
  CovarianceReport report;
  report.ok = map.Get<bool>("ok", "true or false");
  // A report that says it is not ok may stop there (a tool that computed
  // no covariance writes `ok: false` and why): nothing else is read.
  if (!report.ok && !map.Has("names")) {
    if (map.Has("message") && map.Node("message").IsScalar()) {
      report.message = map.Node("message").Scalar();
    }
    return report;
  }
  const YAML::Node message = map.Node("message");
  if (!message.IsDefined() || !(message.IsScalar() || message.IsNull())) {
    map.Fail("message", "a string", YamlDescribe(message));
  }
  report.message = message.IsScalar() ? message.Scalar() : "";
  // The variance factor may be NaN in a report that is not ok.
  const YAML::Node factor = map.Scalar(variance_factor_key, "a number");
  try {
    report.variance_factor = factor.as<double>();
  } catch (const YAML::Exception&) {
    map.Fail(variance_factor_key, "a number", "'" + factor.Scalar() + "'");
  }
  if (report.ok && !std::isfinite(report.variance_factor)) {
    map.Fail(variance_factor_key, "a finite number",
             "'" + factor.Scalar() + "'");
  }
  report.names = strings("names");
  report.units = strings("units");
  report.unobservable = strings("unobservable");
  const size_t n = report.names.size();
  if (report.units.size() != n) {
    throw InputError(file, field + ".units",
                     std::to_string(n) + " units (one per name)",
                     std::to_string(report.units.size()));
  }
  if (!map.Has("covariance_row_major")) {
    map.Fail("covariance_row_major", "names^2 numbers, row-major",
             "nothing (field missing)");
  }
  const std::vector<double> values =
      YamlDoubles(file, map.Node("covariance_row_major"),
                  field + ".covariance_row_major", static_cast<int>(n * n),
                  static_cast<int>(n * n), "names^2 numbers, row-major");
  if (values.size() != n * n) {
    throw InputError(file, field + ".covariance_row_major",
                     std::to_string(n * n) + " numbers (names^2)",
                     std::to_string(values.size()));
  }
  report.covariance.resize(n, n);
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < n; ++j) report.covariance(i, j) = values[i * n + j];
  }
  // The estimate itself lives in the file's own keys, not in this block.
  report.values = Eigen::VectorXd::Zero(n);
  return report;
}

}  // namespace mmcal
