#include "solvers/covariance.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <ceres/covariance.h>
#include <ceres/crs_matrix.h>
#include <ceres/problem.h>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"
#include "calib/core/rigid.h"

namespace mmcal {
namespace {

// Normalised eigenvalues (or Cholesky reciprocal condition) below this mark a
// rank-deficient information matrix.
constexpr double kRankTolerance = 1e-12;

int TangentSize(const CovarianceBlock& b) {
  return b.is_pose ? 6 : static_cast<int>(b.free_indices.size());
}

// The problem's free parameter blocks with the report blocks first, and the
// dense normal matrix J^T J over them in tangent coordinates.
struct NormalEquations {
  int report_size = 0;  // tangent dimensions of the report blocks
  Eigen::MatrixXd jtj;
  bool ok = false;
};

NormalEquations BuildNormalEquations(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks) {
  NormalEquations out;
  std::vector<double*> all_blocks;
  problem->GetParameterBlocks(&all_blocks);
  std::vector<double*> ordered;
  for (const CovarianceBlock& b : blocks) {
    double* p = const_cast<double*>(b.block);
    if (problem->IsParameterBlockConstant(p)) continue;
    out.report_size += problem->ParameterBlockTangentSize(p);
    ordered.push_back(p);
  }
  for (double* p : all_blocks) {
    if (std::find(ordered.begin(), ordered.end(), p) != ordered.end()) continue;
    if (problem->IsParameterBlockConstant(p)) continue;
    ordered.push_back(p);
  }
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = ordered;
  eval.apply_loss_function = false;
  ceres::CRSMatrix crs;
  double cost = 0.0;
  if (!problem->Evaluate(eval, &cost, nullptr, nullptr, &crs)) return out;
  out.jtj = Eigen::MatrixXd::Zero(crs.num_cols, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r) {
    for (int a = crs.rows[r]; a < crs.rows[r + 1]; ++a) {
      const double va = crs.values[a];
      const int ca = crs.cols[a];
      for (int b = a; b < crs.rows[r + 1]; ++b) {
        const int cb = crs.cols[b];
        out.jtj(std::min(ca, cb), std::max(ca, cb)) += va * crs.values[b];
      }
    }
  }
  // Only the upper triangle was accumulated; mirror it.
  out.jtj = out.jtj.selfadjointView<Eigen::Upper>();
  out.ok = true;
  return out;
}

// Jacobi scaling, so that units do not masquerade as rank deficiency.
Eigen::VectorXd JacobiScale(const Eigen::MatrixXd& jtj) {
  Eigen::VectorXd scale = jtj.diagonal().cwiseSqrt();
  for (int i = 0; i < scale.size(); ++i) {
    if (!(scale(i) > 0)) scale(i) = 1.0;
  }
  return scale;
}

// Names the parameters along the null directions of the information matrix.
std::vector<std::string> FindUnobservable(
    const NormalEquations& normal, const std::vector<std::string>& names) {
  if (!normal.ok) return {"(the Jacobian could not be evaluated)"};
  const Eigen::VectorXd scale = JacobiScale(normal.jtj);
  const Eigen::MatrixXd normalised = scale.cwiseInverse().asDiagonal() *
                                     normal.jtj *
                                     scale.cwiseInverse().asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig =
      SymmetricEigen<Eigen::MatrixXd>(normalised);
  const double max_ev = eig.eigenvalues().maxCoeff();
  std::vector<std::string> out;
  for (int i = 0; i < eig.eigenvalues().size(); ++i) {
    if (eig.eigenvalues()(i) > kRankTolerance * max_ev) continue;
    const Eigen::VectorXd v = eig.eigenvectors().col(i);
    std::ostringstream s;
    // Every report parameter with a sizeable share of the null direction.
    bool any = false;
    for (int k = 0;
         k < normal.report_size && k < static_cast<int>(names.size()); ++k) {
      if (std::abs(v(k)) > 0.2) {
        s << (any ? " + " : "") << names[k];
        any = true;
      }
    }
    if (!any) s << "nuisance parameters only (e.g. a board pose)";
    s << " (null direction, normalised eigenvalue "
      << eig.eigenvalues()(i) / max_ev << ")";
    out.push_back(s.str());
  }
  if (out.empty())
    out.push_back("(numerically ill-conditioned, no exact null direction)");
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

bool CovarianceReport::SubCovariance(const std::vector<std::string>& wanted,
                                     Eigen::MatrixXd* out,
                                     std::string* why) const {
  if (!ok) {
    *why = "uncertainty not ok: " + message;
    return false;
  }
  std::vector<int> index(wanted.size());
  for (size_t i = 0; i < wanted.size(); ++i) {
    index[i] = IndexOf(wanted[i]);
    if (index[i] < 0) {
      *why = "no " + wanted[i] + " in the uncertainty block";
      return false;
    }
  }
  out->resize(wanted.size(), wanted.size());
  for (size_t i = 0; i < wanted.size(); ++i) {
    for (size_t j = 0; j < wanted.size(); ++j) {
      (*out)(i, j) = covariance(index[i], index[j]);
    }
  }
  return true;
}

namespace {

// The report's names, units and values in tangent order, and each block's
// offset; CHECKs that the blocks match the problem's layout.
int ReportLayout(ceres::Problem* problem,
                 const std::vector<CovarianceBlock>& blocks,
                 CovarianceReport* report, std::vector<int>* offsets) {
  int n = 0;
  for (const CovarianceBlock& b : blocks) n += TangentSize(b);
  report->values.resize(n);
  int offset = 0;
  for (const CovarianceBlock& b : blocks) {
    offsets->push_back(offset);
    if (b.is_pose) {
      const Rigid3d pose = Rigid3d::FromParams(b.block);
      const Eigen::Vector3d w = QuaternionToRotationVector(pose.rotation);
      const char* axes[3] = {"x", "y", "z"};
      for (int k = 0; k < 3; ++k) {
        report->names.push_back(b.pose_prefix + "r" + axes[k]);
        report->units.push_back("rad");
        report->values(offset + k) = w(k);
      }
      for (int k = 0; k < 3; ++k) {
        report->names.push_back(b.pose_prefix + "t" + axes[k]);
        report->units.push_back("m");
        report->values(offset + 3 + k) = pose.translation(k);
      }
    } else {
      CHECK_EQ(b.names.size(), b.free_indices.size());
      for (size_t k = 0; k < b.free_indices.size(); ++k) {
        report->names.push_back(b.names[k]);
        report->units.push_back(k < b.units.size() ? b.units[k] : "");
        report->values(offset + k) = b.block[b.free_indices[k]];
      }
    }
    offset += TangentSize(b);
  }
  for (const CovarianceBlock& b : blocks) {
    const int tangent =
        problem->ParameterBlockTangentSize(const_cast<double*>(b.block));
    CHECK_EQ(tangent, TangentSize(b)) << "covariance block layout mismatch";
    CHECK(!problem->IsParameterBlockConstant(const_cast<double*>(b.block)))
        << "a constant block has no covariance; leave it out of the report";
  }
  return n;
}

// The report of a rank-deficient information matrix.
CovarianceReport RankDeficient(CovarianceReport report,
                               const NormalEquations& normal) {
  const int n = static_cast<int>(report.names.size());
  report.ok = false;
  report.unobservable = FindUnobservable(normal, report.names);
  std::ostringstream msg;
  msg << "the information matrix is rank deficient; unobservable: ";
  for (size_t k = 0; k < report.unobservable.size(); ++k) {
    msg << (k ? "; " : "") << report.unobservable[k];
  }
  report.message = msg.str();
  report.covariance = Eigen::MatrixXd::Constant(n, n, std::nan(""));
  return report;
}

// The tangent-space covariance `cov` times `factor` into the report, the
// half-angle quaternion tangent converted to the full-angle rotation vector.
CovarianceReport Finish(CovarianceReport report, const Eigen::MatrixXd& cov,
                        double factor,
                        const std::vector<CovarianceBlock>& blocks,
                        const std::vector<int>& offsets) {
  Eigen::VectorXd jacobian_diag = Eigen::VectorXd::Ones(cov.rows());
  for (size_t k = 0; k < blocks.size(); ++k) {
    if (blocks[k].is_pose)
      jacobian_diag.segment<3>(offsets[k]).setConstant(2.0);
  }
  report.covariance =
      factor * (jacobian_diag.asDiagonal() * cov * jacobian_diag.asDiagonal());
  report.ok = true;
  report.message = "ok";
  return report;
}

// The free parameter blocks with the report blocks first.
std::vector<double*> OrderedFreeBlocks(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks) {
  std::vector<double*> all_blocks, ordered;
  problem->GetParameterBlocks(&all_blocks);
  for (const CovarianceBlock& b : blocks) {
    double* p = const_cast<double*>(b.block);
    if (!problem->IsParameterBlockConstant(p)) ordered.push_back(p);
  }
  for (double* p : all_blocks) {
    if (std::find(ordered.begin(), ordered.end(), p) != ordered.end()) continue;
    if (!problem->IsParameterBlockConstant(p)) ordered.push_back(p);
  }
  return ordered;
}

// Columns 0..n-1 of the inverse of jtj (Jacobi-scaled Cholesky); false on
// rank deficiency.
bool ReportColumnsOfInverse(const Eigen::MatrixXd& jtj, int n,
                            Eigen::MatrixXd* columns) {
  const Eigen::VectorXd scale = JacobiScale(jtj);
  const Eigen::MatrixXd scaled = scale.cwiseInverse().asDiagonal() * jtj *
                                 scale.cwiseInverse().asDiagonal();
  const Eigen::LLT<Eigen::MatrixXd> llt(scaled);
  if (llt.info() != Eigen::Success || !(llt.rcond() > kRankTolerance))
    return false;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(scaled.rows(), n);
  rhs.topRows(n).setIdentity();
  // inverse(jtj) = S^-1 inverse(scaled) S^-1; its first n columns.
  *columns = scale.cwiseInverse().asDiagonal() * llt.solve(rhs) *
             scale.head(n).cwiseInverse().asDiagonal();
  return true;
}

int TotalTangentSize(ceres::Problem* problem) {
  std::vector<double*> all;
  problem->GetParameterBlocks(&all);
  int total = 0;
  for (double* p : all) {
    if (!problem->IsParameterBlockConstant(p))
      total += problem->ParameterBlockTangentSize(p);
  }
  return total;
}

}  // namespace

CovarianceReport ComputeCovarianceReport(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    double variance_factor, int num_threads, CovarianceAlgorithm algorithm) {
  CovarianceReport report;
  report.variance_factor = variance_factor;
  std::vector<int> offsets;
  const int n = ReportLayout(problem, blocks, &report, &offsets);
  std::vector<const double*> block_ptrs;
  for (const CovarianceBlock& b : blocks) block_ptrs.push_back(b.block);

  Eigen::MatrixXd cov;
  if (algorithm == CovarianceAlgorithm::kDenseNormal &&
      TotalTangentSize(problem) <= kMaxDenseTangentSize) {
    const NormalEquations normal = BuildNormalEquations(problem, blocks);
    if (!normal.ok) return RankDeficient(report, normal);
    Eigen::MatrixXd columns;
    if (!ReportColumnsOfInverse(normal.jtj, n, &columns))
      return RankDeficient(report, normal);
    cov = columns.topRows(n);
  } else {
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
    if (!covariance.Compute(pairs, problem))
      return RankDeficient(report, BuildNormalEquations(problem, blocks));
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(n,
                                                                             n);
    CHECK(covariance.GetCovarianceMatrixInTangentSpace(block_ptrs, c.data()));
    cov = c;
  }
  return Finish(report, cov, variance_factor, blocks, offsets);
}

CovarianceReport ComputeClusterRobustCovarianceReport(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    const std::vector<std::vector<ceres::ResidualBlockId>>& clusters,
    double variance_factor) {
  CHECK_GE(clusters.size(), 2u);
  CHECK_LE(TotalTangentSize(problem), kMaxDenseTangentSize);
  CovarianceReport report;
  report.variance_factor = variance_factor;
  std::vector<int> offsets;
  const int n = ReportLayout(problem, blocks, &report, &offsets);
  const NormalEquations normal = BuildNormalEquations(problem, blocks);
  if (!normal.ok) return RankDeficient(report, normal);
  Eigen::MatrixXd columns;
  if (!ReportColumnsOfInverse(normal.jtj, n, &columns))
    return RankDeficient(report, normal);
  // Each cluster's gradient g_c = J_c^T r_c over the same ordered blocks;
  // only its projection onto the report columns is needed: columns^T g_c.
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = OrderedFreeBlocks(problem, blocks);
  eval.apply_loss_function = false;
  Eigen::MatrixXd meat = Eigen::MatrixXd::Zero(n, n);
  for (const std::vector<ceres::ResidualBlockId>& cluster : clusters) {
    if (cluster.empty()) continue;
    eval.residual_blocks = cluster;
    std::vector<double> gradient;
    double cost = 0.0;
    if (!problem->Evaluate(eval, &cost, nullptr, &gradient, nullptr))
      return RankDeficient(report, normal);
    CHECK_EQ(static_cast<int>(gradient.size()), columns.rows());
    const Eigen::VectorXd projected =
        columns.transpose() *
        Eigen::Map<const Eigen::VectorXd>(gradient.data(), gradient.size());
    meat += projected * projected.transpose();
  }
  const double g = static_cast<double>(clusters.size());
  return Finish(report, meat, g / (g - 1.0), blocks, offsets);
}

}  // namespace mmcal
