#include "solvers/covariance_yaml.h"

#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

CovarianceReport SampleReport() {
  CovarianceReport report;
  report.ok = true;
  report.message = "ok";
  report.names = {"a_m", "b_rad"};
  report.units = {"m", "rad"};
  report.values = Eigen::Vector2d(1.0, 2.0);
  report.covariance.resize(2, 2);
  report.covariance << 4e-6, 1e-7, 1e-7, 9e-8;
  report.unobservable = {"b_rad"};
  return report;
}

TEST(CovarianceYaml, RoundTrip) {
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "uncertainty" << YAML::Value;
  EmitCovarianceReport(out, SampleReport(), "plain", "variance_factor", 1.25);
  out << YAML::EndMap;
  const YAML::Node root = YAML::Load(out.c_str());
  const CovarianceReport back = ReadCovarianceReport(
      root["uncertainty"], "x.yaml", "uncertainty", "variance_factor");
  EXPECT_TRUE(back.ok);
  EXPECT_EQ(back.names, SampleReport().names);
  EXPECT_EQ(back.units, SampleReport().units);
  EXPECT_EQ(back.unobservable, SampleReport().unobservable);
  EXPECT_DOUBLE_EQ(back.variance_factor, 1.25);
  ASSERT_EQ(back.covariance.rows(), 2);
  // yaml-cpp writes doubles with enough digits to read back exactly.
  EXPECT_EQ(back.covariance, SampleReport().covariance);
}

TEST(CovarianceYaml, BadBlocksNameTheField) {
  const YAML::Node node = YAML::Load(
      "{ok: true, message: ok, tangent: t, variance_factor: 1, names: [a, b],"
      " units: [m, m], sigma: [1, 1], covariance_row_major: [1, 0, 0],"
      " correlation_row_major: [1, 0, 0, 1], unobservable: []}");
  try {
    ReadCovarianceReport(node, "x.yaml", "uncertainty", "variance_factor");
    FAIL() << "a 2x2 covariance with 3 numbers was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("uncertainty.covariance_row_major"),
              std::string::npos)
        << e.what();
  }
  const YAML::Node missing = YAML::Load("{ok: true}");
  EXPECT_THROW(
      ReadCovarianceReport(missing, "x.yaml", "uncertainty", "variance_factor"),
      InputError);
}

// A block that says it is not ok may give only that and why; `ok: true`
// still needs every key.
TEST(CovarianceYaml, NotOkBlockNeedsNoOtherKeys) {
  const CovarianceReport only_ok = ReadCovarianceReport(
      YAML::Load("{ok: false}"), "x.yaml", "uncertainty", "variance_factor");
  EXPECT_FALSE(only_ok.ok);
  EXPECT_TRUE(only_ok.names.empty());
  const CovarianceReport with_message =
      ReadCovarianceReport(YAML::Load("{ok: false, message: not computed}"),
                           "x.yaml", "uncertainty", "variance_factor");
  EXPECT_FALSE(with_message.ok);
  EXPECT_EQ(with_message.message, "not computed");
  EXPECT_THROW(ReadCovarianceReport(YAML::Load("{ok: true, message: ok}"),
                                    "x.yaml", "uncertainty", "variance_factor"),
               InputError);
}

}  // namespace
}  // namespace mmcal
