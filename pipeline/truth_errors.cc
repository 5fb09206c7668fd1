#include "pipeline/truth_errors.h"

#include <array>

#include <Eigen/Cholesky>

#include "calib/core/rigid.h"
#include "residuals/point_to_plane.h"

namespace mmcal {
namespace {

// error^T covariance^-1 error by LDLT; false when the covariance is not
// positive definite (then the NEES is not defined).
bool Nees(const Eigen::VectorXd& error, const Eigen::MatrixXd& covariance,
          double* nees) {
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(covariance);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() ||
      !(ldlt.vectorD().minCoeff() > 0.0)) {
    return false;
  }
  *nees = error.dot(ldlt.solve(error));
  return std::isfinite(*nees);
}

// The coordinates `names` of `report` with their units (those absent, held
// constant in the solve, left out) and the error of each from `error_of`.
template <typename ErrorOf>
BlockTruthError FromReport(const std::string& block,
                           const CovarianceReport& report,
                           const std::string& prefix,
                           const std::vector<std::string>& names,
                           ErrorOf error_of) {
  BlockTruthError b;
  b.block = block;
  std::vector<int> index;
  std::vector<double> errors;
  for (size_t k = 0; k < names.size(); ++k) {
    const int i = report.IndexOf(prefix + names[k]);
    if (i < 0) continue;
    index.push_back(i);
    b.names.push_back(names[k]);
    b.units.push_back(report.units.at(i));
    errors.push_back(error_of(static_cast<int>(k)));
  }
  const int n = static_cast<int>(index.size());
  b.error = Eigen::Map<const Eigen::VectorXd>(errors.data(), n);
  b.covariance.resize(n, n);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      b.covariance(r, c) = report.covariance(index[r], index[c]);
    }
  }
  b.covariance_ok = report.ok && n > 0 && Nees(b.error, b.covariance, &b.nees);
  return b;
}

const std::vector<std::string> kPoseNames = {"rx", "ry", "rz",
                                             "tx", "ty", "tz"};

void AddStereo(const StereoCalibrationResult& stereo, const StereoRig& truth,
               std::vector<BlockTruthError>* out) {
  if (!stereo.summary.usable) return;
  const CovarianceReport& cov = stereo.summary.covariance;
  for (int side = 0; side < 2; ++side) {
    const CameraIntrinsics& est = side ? stereo.rig.right : stereo.rig.left;
    const CameraIntrinsics& tru = side ? truth.right : truth.left;
    const std::string camera = side ? "right" : "left";
    const auto param_error = [&](int offset) {
      return [&, offset](int k) {
        return est.params[offset + k] - tru.params[offset + k];
      };
    };
    out->push_back(FromReport("stereo_" + camera + "_intrinsics", cov,
                              camera + "_", {"fx", "fy", "cx", "cy"},
                              param_error(BrownConradyModel::kFx)));
    out->push_back(FromReport("stereo_" + camera + "_distortion", cov,
                              camera + "_", {"k1", "k2", "p1", "p2", "k3"},
                              param_error(BrownConradyModel::kK1)));
  }
  const Eigen::Matrix<double, 6, 1> e =
      LeftTangentError(stereo.rig.right_from_left, truth.right_from_left);
  out->push_back(FromReport("stereo_right_from_left", cov, "right_from_left_",
                            kPoseNames, [&](int k) { return e(k); }));
}

void AddAxis(const AxisCalibrationResult& axis, const Rigid3d& true_mount,
             std::vector<BlockTruthError>* out) {
  if (!axis.summary.usable) return;
  const std::array<double, kNumAxisParams> truth =
      AxisParamsFromServoFromLidar(true_mount);
  std::vector<std::string> names(kAxisParamNames,
                                 kAxisParamNames + kNumAxisParams);
  out->push_back(FromReport("axis_offset", axis.summary.covariance, "", names,
                            [&](int k) { return axis.params[k] - truth[k]; }));
}

void AddExtrinsic(const ExtrinsicPipelineResult& extrinsic,
                  const Rigid3d& truth, std::vector<BlockTruthError>* out) {
  if (!extrinsic.ok) return;
  const Eigen::Matrix<double, 6, 1> e =
      LeftTangentError(extrinsic.result.left_from_cloud, truth);
  out->push_back(FromReport(
      "extrinsic_left_from_cloud", extrinsic.result.summary.covariance,
      "left_from_cloud_", kPoseNames, [&](int k) { return e(k); }));
}

}  // namespace

std::vector<BlockTruthError> BlockErrorsAgainstTruth(
    const ChainResult& chain, const DatasetTruth& truth) {
  std::vector<BlockTruthError> out;
  AddStereo(chain.stereo.calibration, truth.rig.stereo, &out);
  AddAxis(chain.axis.calibration, truth.rig.servo_from_lidar, &out);
  AddExtrinsic(chain.extrinsic, truth.rig.left_from_cloud, &out);
  return out;
}

}  // namespace mmcal
