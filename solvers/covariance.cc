#include "solvers/covariance.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SparseCore>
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
  for (const CovarianceBlock& b : blocks) {
    double* p = const_cast<double*>(b.block);
    if (!problem->IsParameterBlockConstant(p))
      out.report_size += problem->ParameterBlockTangentSize(p);
  }
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = OrderedFreeBlocks(problem, blocks);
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

// jtj^-1 rhs (Jacobi-scaled Cholesky); false on rank deficiency.
bool SolveNormal(const Eigen::MatrixXd& jtj, const Eigen::MatrixXd& rhs,
                 Eigen::MatrixXd* solution) {
  const Eigen::VectorXd scale = JacobiScale(jtj);
  const Eigen::MatrixXd scaled = scale.cwiseInverse().asDiagonal() * jtj *
                                 scale.cwiseInverse().asDiagonal();
  const Eigen::LLT<Eigen::MatrixXd> llt(scaled);
  if (llt.info() != Eigen::Success || !(llt.rcond() > kRankTolerance))
    return false;
  // jtj^-1 = S^-1 scaled^-1 S^-1.
  *solution = scale.cwiseInverse().asDiagonal() *
              llt.solve(scale.cwiseInverse().asDiagonal() * rhs);
  return true;
}

// Columns 0..n-1 of the inverse of jtj; false on rank deficiency.
bool ReportColumnsOfInverse(const Eigen::MatrixXd& jtj, int n,
                            Eigen::MatrixXd* columns) {
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(jtj.rows(), n);
  rhs.topRows(n).setIdentity();
  return SolveNormal(jtj, rhs, columns);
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

namespace {

// The variances of the moment equations a v = b (ComputeModalCovariance-
// Report): least squares, and while one comes out negative the most
// negative is set to 0 and the rest re-solved.
Eigen::VectorXd NonNegativeMoments(const Eigen::MatrixXd& a,
                                   const Eigen::VectorXd& b) {
  const int n = static_cast<int>(a.cols());
  std::vector<bool> free(n, true);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
  for (int round = 0; round < n; ++round) {
    std::vector<int> cols;
    for (int j = 0; j < n; ++j) {
      if (free[j]) cols.push_back(j);
    }
    if (cols.empty()) break;
    Eigen::MatrixXd sub(a.rows(), cols.size());
    for (size_t j = 0; j < cols.size(); ++j) sub.col(j) = a.col(cols[j]);
    const Eigen::VectorXd x = sub.colPivHouseholderQr().solve(b);
    v.setZero();
    int worst = -1;
    for (size_t j = 0; j < cols.size(); ++j) {
      v(cols[j]) = x(j);
      if (x(j) < 0.0 && (worst < 0 || x(j) < v(worst))) worst = cols[j];
    }
    if (worst < 0) break;
    free[worst] = false;
    v(worst) = 0.0;
  }
  return v.cwiseMax(0.0);
}

// Every family's modes that touch a residual, side by side in *phi;
// family k's columns begin at (*begin)[k].
void StackFamilies(const std::vector<ErrorFamily>& families, int num_residuals,
                   Eigen::SparseMatrix<double>* phi, std::vector<int>* begin) {
  const int k_families = static_cast<int>(families.size());
  begin->assign(k_families + 1, 0);
  std::vector<Eigen::Triplet<double>> entries;
  for (int k = 0; k < k_families; ++k) {
    const Eigen::SparseMatrix<double>& m = families[k].modes;
    CHECK_EQ(static_cast<int>(m.rows()), num_residuals) << families[k].name;
    int kept = 0;
    for (int j = 0; j < m.outerSize(); ++j) {
      bool any = false;
      for (Eigen::SparseMatrix<double>::InnerIterator it(m, j); it; ++it) {
        if (it.value() == 0.0) continue;
        entries.emplace_back(it.row(), (*begin)[k] + kept, it.value());
        any = true;
      }
      kept += any;
    }
    (*begin)[k + 1] = (*begin)[k] + kept;
  }
  phi->resize(num_residuals, begin->back());
  phi->setFromTriplets(entries.begin(), entries.end());
}

// The linear system a v = b of the moments (see covariance.h): row 0 the
// residual off every mode, row 1 + k family k's amplitudes; unknowns v_0,
// v_1..v_K.
struct MomentEquations {
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
};
MomentEquations BuildMomentEquations(const Eigen::VectorXd& r,
                                     const Eigen::VectorXd& phi_r,
                                     const Eigen::MatrixXd& g,
                                     const Eigen::MatrixXd& q,
                                     const std::vector<int>& begin, int p) {
  const int k_families = static_cast<int>(begin.size()) - 1;
  const int num_residuals = static_cast<int>(r.size());
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> g_inv(g);
  const Eigen::MatrixXd g_inv_q = g_inv.solve(q);
  MomentEquations m;
  Eigen::MatrixXd& a = m.a;
  Eigen::VectorXd& b = m.b;
  a = Eigen::MatrixXd::Zero(k_families + 1, k_families + 1);
  b = Eigen::VectorXd::Zero(k_families + 1);
  b(0) = r.squaredNorm() - phi_r.dot(g_inv.solve(phi_r));
  a(0, 0) = (num_residuals - p) - g_inv_q.trace();
  for (int l = 0; l < k_families; ++l) {
    const int bl = begin[l], ml = begin[l + 1] - begin[l];
    a(0, 1 + l) =
        q.block(bl, bl, ml, ml).trace() -
        (q.middleCols(bl, ml).transpose() * g_inv_q.middleCols(bl, ml)).trace();
  }
  for (int k = 0; k < k_families; ++k) {
    const int bk = begin[k], mk = begin[k + 1] - begin[k];
    if (mk == 0) continue;
    const Eigen::LDLT<Eigen::MatrixXd> d_k(g.block(bk, bk, mk, mk));
    const Eigen::VectorXd amplitudes = d_k.solve(phi_r.segment(bk, mk));
    b(1 + k) = amplitudes.squaredNorm();
    const Eigen::MatrixXd dq_kk = d_k.solve(q.block(bk, bk, mk, mk));
    a(1 + k, 0) = d_k.solve(dq_kk.transpose()).trace();
    for (int l = 0; l < k_families; ++l) {
      const int bl = begin[l], ml = begin[l + 1] - begin[l];
      a(1 + k, 1 + l) = d_k.solve(q.block(bk, bl, mk, ml)).squaredNorm();
    }
  }
  return m;
}

// The variances of the moment equations, the families the residuals do
// not show left out. A family enters only when the residuals show it: its
// amplitudes'
// |A_k|^2 exceeds what the other errors alone give by kFamilySigmas
// standard deviations (a Gaussian quadratic form's: E = tr C_k, var = 2
// |C_k|_F^2, C_k = D_k^-1 (v_0 Q_kk + sum_l v_l Q_kl Q_lk) D_k^-1 over the
// other families l); the weakest family that does not is dropped and the
// rest re-estimated. Without the test a family the residuals do not
// show still comes out at its estimate's noise, and its share of the
// covariance has the wrong shape.
Eigen::VectorXd GatedVariances(const MomentEquations& m,
                               const Eigen::MatrixXd& g,
                               const Eigen::MatrixXd& q,
                               const std::vector<int>& begin) {
  const Eigen::MatrixXd& a = m.a;
  const Eigen::VectorXd& b = m.b;
  const int k_families = static_cast<int>(begin.size()) - 1;
  constexpr double kFamilySigmas = 3.0;
  std::vector<bool> active(k_families, true);
  Eigen::VectorXd v;
  for (;;) {
    std::vector<int> unknowns = {0};
    for (int k = 0; k < k_families; ++k) {
      if (active[k] && begin[k + 1] > begin[k]) unknowns.push_back(1 + k);
    }
    Eigen::MatrixXd sub_a(unknowns.size(), unknowns.size());
    Eigen::VectorXd sub_b(unknowns.size());
    for (size_t i = 0; i < unknowns.size(); ++i) {
      sub_b(i) = b(unknowns[i]);
      for (size_t j = 0; j < unknowns.size(); ++j) {
        sub_a(i, j) = a(unknowns[i], unknowns[j]);
      }
    }
    const Eigen::VectorXd sub_v = NonNegativeMoments(sub_a, sub_b);
    v = Eigen::VectorXd::Zero(k_families + 1);
    for (size_t i = 0; i < unknowns.size(); ++i) v(unknowns[i]) = sub_v(i);
    int weakest = -1;
    double weakest_z = kFamilySigmas;
    for (size_t i = 1; i < unknowns.size(); ++i) {
      const int k = unknowns[i] - 1;
      const int bk = begin[k], mk = begin[k + 1] - begin[k];
      Eigen::MatrixXd cov_a = v(0) * q.block(bk, bk, mk, mk);
      for (size_t j = 1; j < unknowns.size(); ++j) {
        const int l = unknowns[j] - 1;
        if (l == k) continue;
        const Eigen::MatrixXd q_kl =
            q.block(bk, begin[l], mk, begin[l + 1] - begin[l]);
        cov_a += v(1 + l) * q_kl * q_kl.transpose();
      }
      const Eigen::LDLT<Eigen::MatrixXd> d_k(g.block(bk, bk, mk, mk));
      cov_a = d_k.solve(d_k.solve(cov_a).transpose());
      const double z =
          (b(1 + k) - cov_a.trace()) / std::sqrt(2.0 * cov_a.squaredNorm());
      if (!(z >= weakest_z)) {
        weakest_z = z;
        weakest = k;
      }
    }
    if (weakest < 0) break;
    active[weakest] = false;
  }
  return v;
}

}  // namespace

CovarianceReport ComputeModalCovarianceReport(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    const std::vector<ceres::ResidualBlockId>& residual_blocks,
    const std::vector<ErrorFamily>& families, std::vector<double>* variances) {
  CovarianceReport report;
  std::vector<int> offsets;
  const int n = ReportLayout(problem, blocks, &report, &offsets);
  if (TotalTangentSize(problem) > kMaxDenseTangentSize) {
    report.message = "more than " + std::to_string(kMaxDenseTangentSize) +
                     " free tangent parameters: too large for the modal "
                     "covariance's dense algebra";
    return report;
  }
  const NormalEquations normal = BuildNormalEquations(problem, blocks);
  if (!normal.ok) return RankDeficient(report, normal);
  const int p = static_cast<int>(normal.jtj.rows());

  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = OrderedFreeBlocks(problem, blocks);
  eval.apply_loss_function = false;
  eval.residual_blocks = residual_blocks;
  std::vector<double> residuals;
  ceres::CRSMatrix crs;
  double cost = 0.0;
  if (!problem->Evaluate(eval, &cost, &residuals, nullptr, &crs))
    return RankDeficient(report, normal);
  CHECK_EQ(crs.num_cols, p);
  const Eigen::Map<const Eigen::VectorXd> r(residuals.data(), residuals.size());
  const int num_residuals = static_cast<int>(r.size());

  std::vector<int> begin;
  Eigen::SparseMatrix<double> phi;
  StackFamilies(families, num_residuals, &phi, &begin);
  // U = J^T Phi, Q = Phi^T Phi - U^T B^-1 U (J and Phi sparse).
  std::vector<Eigen::Triplet<double>> j_entries;
  for (int row = 0; row < crs.num_rows; ++row) {
    for (int a = crs.rows[row]; a < crs.rows[row + 1]; ++a) {
      j_entries.emplace_back(row, crs.cols[a], crs.values[a]);
    }
  }
  Eigen::SparseMatrix<double> jacobian(crs.num_rows, p);
  jacobian.setFromTriplets(j_entries.begin(), j_entries.end());
  const Eigen::MatrixXd u =
      Eigen::MatrixXd(Eigen::SparseMatrix<double>(jacobian.transpose() * phi));
  // One factorisation for B^-1 U and the report's columns of B^-1.
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(p, n + u.cols());
  rhs.topLeftCorner(n, n).setIdentity();
  rhs.rightCols(u.cols()) = u;
  Eigen::MatrixXd solved;
  if (!SolveNormal(normal.jtj, rhs, &solved))
    return RankDeficient(report, normal);
  const Eigen::MatrixXd columns = solved.leftCols(n);
  const Eigen::MatrixXd binv_u = solved.rightCols(u.cols());
  const Eigen::MatrixXd g =
      Eigen::MatrixXd(Eigen::SparseMatrix<double>(phi.transpose() * phi));
  const Eigen::MatrixXd q = g - u.transpose() * binv_u;
  const Eigen::VectorXd phi_r = phi.transpose() * r;

  const MomentEquations moments =
      BuildMomentEquations(r, phi_r, g, q, begin, p);
  const Eigen::VectorXd v = GatedVariances(moments, g, q, begin);
  if (variances) variances->assign(v.data(), v.data() + v.size());
  report.variance_factor = v(0);

  Eigen::MatrixXd cov = v(0) * columns.topRows(n);
  for (size_t k = 0; k < families.size(); ++k) {
    const Eigen::MatrixXd modal =
        binv_u.block(0, begin[k], n, begin[k + 1] - begin[k]);
    cov += v(1 + k) * modal * modal.transpose();
  }
  return Finish(report, cov, 1.0, blocks, offsets);
}

}  // namespace mmcal
