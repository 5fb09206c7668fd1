// CarryAxisUncertainty on input it cannot use: an axis covariance with a
// NaN, one that is not positive semi-definite, or one of zeros leaves the
// extrinsic's covariance as it was (conditional on the axis) and says why;
// so does an extrinsic without a covariance. The carrying itself is checked
// against a whole pipeline re-run in tests/extrinsic_lab_test.cc.
#include "solvers/extrinsic_pipeline.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

// A usable result whose covariance holds left_from_cloud's 6 coordinates.
ExtrinsicPipelineResult UsableResult() {
  ExtrinsicPipelineResult r;
  r.result.summary.usable = true;
  CovarianceReport& c = r.result.summary.covariance;
  c.ok = true;
  c.names = {"left_from_cloud_rx", "left_from_cloud_ry", "left_from_cloud_rz",
             "left_from_cloud_tx", "left_from_cloud_ty", "left_from_cloud_tz"};
  c.units = {"rad", "rad", "rad", "m", "m", "m"};
  c.values = Eigen::VectorXd::Zero(6);
  c.covariance = 1e-6 * Eigen::MatrixXd::Identity(6, 6);
  return r;
}

void ExpectNotCarried(const CloudAxis& axis, const std::string& why_part) {
  ExtrinsicPipelineResult r = UsableResult();
  const Eigen::MatrixXd before = r.result.summary.covariance.covariance;
  CarryAxisUncertainty(axis, {}, ExtrinsicPipelineOptions::PingPongBalls(), &r);
  EXPECT_FALSE(r.axis_propagated);
  EXPECT_NE(r.axis_message.find(why_part), std::string::npos) << r.axis_message;
  EXPECT_EQ(r.result.summary.covariance.covariance, before);
  EXPECT_EQ(r.axis_covariance, (Eigen::Matrix<double, 6, 6>::Zero()));
}

TEST(CarryAxisUncertainty, UnusableAxisCovarianceLeavesTheExtrinsicAlone) {
  CloudAxis axis;
  axis.covariance = 1e-8 * Eigen::Matrix4d::Identity();
  axis.covariance(2, 2) = std::nan("");
  ExpectNotCarried(axis, "not positive semi-definite");
  axis.covariance = 1e-8 * Eigen::Matrix4d::Identity();
  axis.covariance(1, 1) = -1e-8;
  ExpectNotCarried(axis, "not positive semi-definite");
  axis.covariance.setZero();
  ExpectNotCarried(axis, "not positive semi-definite");
}

TEST(CarryAxisUncertainty, ExtrinsicWithoutCovarianceIsNotChanged) {
  CloudAxis axis;
  axis.covariance = 1e-8 * Eigen::Matrix4d::Identity();
  ExtrinsicPipelineResult r = UsableResult();
  r.result.summary.covariance.ok = false;
  CarryAxisUncertainty(axis, {}, ExtrinsicPipelineOptions::PingPongBalls(), &r);
  EXPECT_FALSE(r.axis_propagated);
  EXPECT_NE(r.axis_message.find("no covariance"), std::string::npos)
      << r.axis_message;
}

}  // namespace
}  // namespace mmcal
