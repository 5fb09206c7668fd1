#include "solvers/covariance.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <ceres/covariance.h>
#include <ceres/crs_matrix.h>
#include <ceres/problem.h>
#include <Eigen/Eigenvalues>
#include <glog/logging.h>

#include "calib/rigid.h"

namespace mmcal {
namespace {

int TangentSize(const CovarianceBlock& b) {
  return b.is_pose ? 6 : static_cast<int>(b.free_indices.size());
}

// Dense J^T J of the whole problem in tangent coordinates, and the column
// offset of each report block in it. Used to name what cannot be observed.
std::vector<std::string> FindUnobservable(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    const std::vector<std::string>& names) {
  std::vector<double*> all_blocks;
  problem->GetParameterBlocks(&all_blocks);
  std::vector<double*> ordered;
  std::vector<int> report_offset(blocks.size(), -1);
  int offset = 0;
  for (size_t k = 0; k < blocks.size(); ++k) {
    double* b = const_cast<double*>(blocks[k].block);
    if (problem->IsParameterBlockConstant(b)) continue;
    report_offset[k] = offset;
    offset += problem->ParameterBlockTangentSize(b);
    ordered.push_back(b);
  }
  const int report_size = offset;
  for (double* b : all_blocks) {
    if (std::find(ordered.begin(), ordered.end(), b) != ordered.end()) continue;
    if (problem->IsParameterBlockConstant(b)) continue;
    ordered.push_back(b);
  }
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = ordered;
  eval.apply_loss_function = false;
  ceres::CRSMatrix crs;
  double cost = 0.0;
  if (!problem->Evaluate(eval, &cost, nullptr, nullptr, &crs)) {
    return {"(the Jacobian could not be evaluated)"};
  }
  Eigen::MatrixXd jtj = Eigen::MatrixXd::Zero(crs.num_cols, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r) {
    for (int a = crs.rows[r]; a < crs.rows[r + 1]; ++a) {
      for (int b = crs.rows[r]; b < crs.rows[r + 1]; ++b) {
        jtj(crs.cols[a], crs.cols[b]) += crs.values[a] * crs.values[b];
      }
    }
  }
  // Scale columns so that units do not masquerade as rank deficiency.
  Eigen::VectorXd scale = jtj.diagonal().cwiseSqrt();
  for (int i = 0; i < scale.size(); ++i) {
    if (!(scale(i) > 0)) scale(i) = 1.0;
  }
  const Eigen::MatrixXd normalised =
      scale.cwiseInverse().asDiagonal() * jtj * scale.cwiseInverse().asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(normalised);
  const double max_ev = eig.eigenvalues().maxCoeff();
  std::vector<std::string> out;
  for (int i = 0; i < eig.eigenvalues().size(); ++i) {
    if (eig.eigenvalues()(i) > 1e-10 * max_ev) continue;
    const Eigen::VectorXd v = eig.eigenvectors().col(i);
    int best = 0;
    v.cwiseAbs().maxCoeff(&best);
    std::string what;
    if (best < report_size && best < static_cast<int>(names.size())) {
      what = names[best];
    } else {
      what = "a nuisance parameter (e.g. a board pose)";
    }
    std::ostringstream s;
    s << what << " (null direction, normalised eigenvalue "
      << eig.eigenvalues()(i) / max_ev << ")";
    out.push_back(s.str());
  }
  if (out.empty()) out.push_back("(numerically ill-conditioned, no exact null direction)");
  return out;
}

}  // namespace

Eigen::VectorXd CovarianceReport::Sigmas() const {
  return covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
}

Eigen::MatrixXd CovarianceReport::Correlation() const {
  const Eigen::VectorXd s = Sigmas();
  Eigen::MatrixXd c = covariance;
  for (int i = 0; i < c.rows(); ++i) {
    for (int j = 0; j < c.cols(); ++j) {
      const double d = s(i) * s(j);
      c(i, j) = d > 0 ? covariance(i, j) / d : 0.0;
    }
  }
  return c;
}

int CovarianceReport::IndexOf(const std::string& name) const {
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<int>(i);
  }
  return -1;
}

CovarianceReport ComputeCovarianceReport(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    double variance_factor, int num_threads) {
  CovarianceReport report;
  report.variance_factor = variance_factor;
  // Names, units and values in tangent order.
  int n = 0;
  for (const CovarianceBlock& b : blocks) n += TangentSize(b);
  report.values.resize(n);
  std::vector<int> offsets;
  int offset = 0;
  for (const CovarianceBlock& b : blocks) {
    offsets.push_back(offset);
    if (b.is_pose) {
      const Rigid3d pose = Rigid3d::FromParams(b.block);
      const Eigen::Vector3d w = QuaternionToRotationVector(pose.rotation);
      const char* axes[3] = {"x", "y", "z"};
      for (int k = 0; k < 3; ++k) {
        report.names.push_back(b.pose_prefix + "r" + axes[k]);
        report.units.push_back("rad");
        report.values(offset + k) = w(k);
      }
      for (int k = 0; k < 3; ++k) {
        report.names.push_back(b.pose_prefix + "t" + axes[k]);
        report.units.push_back("m");
        report.values(offset + 3 + k) = pose.translation(k);
      }
    } else {
      CHECK_EQ(b.names.size(), b.free_indices.size());
      for (size_t k = 0; k < b.free_indices.size(); ++k) {
        report.names.push_back(b.names[k]);
        report.units.push_back(k < b.units.size() ? b.units[k] : "");
        report.values(offset + k) = b.block[b.free_indices[k]];
      }
    }
    offset += TangentSize(b);
  }

  std::vector<const double*> block_ptrs;
  for (const CovarianceBlock& b : blocks) block_ptrs.push_back(b.block);
  for (const CovarianceBlock& b : blocks) {
    const int tangent =
        problem->ParameterBlockTangentSize(const_cast<double*>(b.block));
    CHECK_EQ(tangent, TangentSize(b)) << "covariance block layout mismatch";
  }

  ceres::Covariance::Options options;
  options.num_threads = num_threads;
  options.algorithm_type = ceres::SPARSE_QR;
  options.apply_loss_function = false;
  ceres::Covariance covariance(options);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (size_t i = 0; i < block_ptrs.size(); ++i) {
    for (size_t j = i; j < block_ptrs.size(); ++j) {
      pairs.emplace_back(block_ptrs[i], block_ptrs[j]);
    }
  }
  if (!covariance.Compute(pairs, problem)) {
    report.ok = false;
    report.unobservable = FindUnobservable(problem, blocks, report.names);
    std::ostringstream s;
    s << "the information matrix is rank deficient; unobservable: ";
    for (size_t k = 0; k < report.unobservable.size(); ++k) {
      s << (k ? "; " : "") << report.unobservable[k];
    }
    report.message = s.str();
    report.covariance = Eigen::MatrixXd::Constant(n, n, std::nan(""));
    return report;
  }
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> cov(n, n);
  CHECK(covariance.GetCovarianceMatrixInTangentSpace(block_ptrs, cov.data()));
  // Half-angle quaternion tangent -> full-angle rotation vector.
  Eigen::VectorXd jacobian_diag = Eigen::VectorXd::Ones(n);
  for (size_t k = 0; k < blocks.size(); ++k) {
    if (blocks[k].is_pose) jacobian_diag.segment<3>(offsets[k]).setConstant(2.0);
  }
  report.covariance = variance_factor * (jacobian_diag.asDiagonal() * cov *
                                         jacobian_diag.asDiagonal());
  report.ok = true;
  report.message = "ok";
  return report;
}

}  // namespace mmcal
