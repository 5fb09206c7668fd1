// Covariance reports for every solve: ceres::Covariance over the chosen
// parameter blocks, in their tangent spaces, scaled by the a-posteriori
// variance factor sigma0^2 (the residuals are unweighted pixels or metres).
//
// Tangent conventions: a Euclidean block's tangent is the block itself (minus
// the coordinates a SubsetManifold holds constant); a pose block [qx qy qz qw
// tx ty tz] on EigenQuaternionManifold x EuclideanManifold<3> has the tangent
// (delta, dt) with q <- Exp(delta) * q, where Exp takes HALF the rotation
// angle: |delta| is half the angle of the left-multiplied correction. The
// report converts that to the left full-angle rotation vector (2 * delta, rad)
// so that rx, ry, rz read as rotation angles (docs/conventions.md).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <ceres/problem.h>

namespace mmcal {

struct CovarianceReport {
  bool ok = false;  // false: see message
  std::string message;
  std::vector<std::string> names;  // one per tangent coordinate
  std::vector<std::string> units;  // "px", "", "rad", "m"
  Eigen::VectorXd values;          // the estimate, same order
  Eigen::MatrixXd covariance;      // scaled by variance_factor
  double variance_factor = 1.0;
  // Coordinates the data cannot determine (rank-deficient information).
  std::vector<std::string> unobservable;

  Eigen::VectorXd Sigmas() const;
  Eigen::MatrixXd Correlation() const;
  // Index of a named coordinate, -1 when absent.
  int IndexOf(const std::string& name) const;
  // The covariance of the named coordinates, in the order given. False,
  // with the reason in *why ("uncertainty not ok: ...", "no left_fx in the
  // uncertainty block"), when the report is not ok or a name is absent.
  bool SubCovariance(const std::vector<std::string>& names,
                     Eigen::MatrixXd* out, std::string* why) const;
};

// One parameter block of the report.
struct CovarianceBlock {
  const double* block = nullptr;
  bool is_pose = false;  // 7-double pose block with the quaternion manifold
  // Euclidean blocks: the names of the FREE coordinates in tangent order,
  // their units, and the indices into the block they correspond to.
  std::vector<std::string> names;
  std::vector<std::string> units;
  std::vector<int> free_indices;
  std::string pose_prefix;  // pose blocks: names "<prefix>rx" ... "<prefix>tz"
};

enum class CovarianceAlgorithm {
  // Dense normal equations J^T J of the whole problem (tangent space, from
  // ceres::Problem::Evaluate), Jacobi-scaled, Cholesky; the report blocks'
  // part of the inverse. Exact for the problems mmcal builds (a few hundred
  // tangent dimensions) and several times faster than the QR below.
  kDenseNormal,
  // ceres::Covariance with SPARSE_QR (SuiteSparse) over the whole Jacobian.
  kCeresSparseQr,
};

// Computes the joint covariance of the blocks, scaled by variance_factor.
// On rank deficiency the report is not ok and `unobservable` names the
// parameters along the null directions of the information matrix.
// kDenseNormal falls back to kCeresSparseQr above kMaxDenseTangentSize.
constexpr int kMaxDenseTangentSize = 3000;
CovarianceReport ComputeCovarianceReport(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    double variance_factor, int num_threads,
    CovarianceAlgorithm algorithm = CovarianceAlgorithm::kDenseNormal);

// Residual blocks in clusters: errors may be correlated within a cluster
// (the corners of one board view share a board that bends as it is held,
// docs/stereo-calibration.md, "Residuals of real photographs") and are
// independent between clusters. The cluster-robust (sandwich) covariance
// of the report blocks, dense normal equations only:
//   C = G / (G - 1) B^-1 M B^-1,  B = J^T J,  M = sum_c g_c g_c^T,
//   g_c = J_c^T r_c (cluster c's gradient at the estimate), G clusters,
// over every free parameter (the nuisance ones marginalised through B^-1).
// It needs no variance factor (recorded in the report, not applied): where
// the corners are independent with one variance it agrees with the
// variance_factor-scaled covariance to within its own sampling noise
// (relative sd about sqrt(2 / G) per variance); where they are not, it is
// the honest one. Residual blocks in no cluster enter B but not M (give
// every block a cluster). Fails like ComputeCovarianceReport on rank
// deficiency; CHECK-fails with fewer than 2 clusters or above
// kMaxDenseTangentSize.
CovarianceReport ComputeClusterRobustCovarianceReport(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    const std::vector<std::vector<ceres::ResidualBlockId>>& clusters,
    double variance_factor);

// Residual errors with a known structure (docs/stereo-calibration.md,
// "Errors the corners share"): besides independent noise of variance v_0,
// K families of shared errors, family k moving the residuals by Phi_k a_k
// with a_k ~ N(0, v_k I) (its modes: the residuals' derivatives with
// respect to the mode amplitudes, one row per residual of
// `residual_blocks` in order, one column per mode):
//   e = eps + sum_k Phi_k a_k,  Cov(e) = v_0 I + sum_k v_k Phi_k Phi_k^T.
// The variances are estimated from the residuals r at the estimate by the
// method of moments (linearised, exact in expectation; H = J B^-1 J^T the
// hat matrix, B = J^T J, U_k = J^T Phi_k, Q_kl = Phi_k^T (I - H) Phi_l =
// Phi_k^T Phi_l - U_k^T B^-1 U_l, D_k = Phi_k^T Phi_k, P the projector on
// all the modes, G = [Phi]^T [Phi]):
//   the residual off every mode, r^T (I - P) r:
//     v_0 (N - p - tr(G^-1 Q)) + sum_l v_l (tr Q_ll - tr(Q_l. G^-1 Q_.l)),
//   each family's least-squares amplitudes A_k = D_k^-1 Phi_k^T r (each
//   mode counted once, whatever its energy), |A_k|^2:
//     v_0 tr(D_k^-1 Q_kk D_k^-1) + sum_l v_l |D_k^-1 Q_kl|_F^2,
// N residuals, p free tangent parameters; a variance that comes out
// negative is set to 0 and the rest re-estimated. A family enters only
// where the residuals show it: its |A_k|^2 must exceed what the other
// errors give by 3 standard deviations, else its variance is 0 (the
// weakest dropped first, the rest re-estimated). The covariance of the
// least-squares estimate under that model, C = B^-1 (v_0 B + sum_k v_k U_k
// U_k^T) B^-1, over the report blocks; report.variance_factor is v_0.
// Modes that touch no residual are dropped. Dense normal equations only:
// above kMaxDenseTangentSize the report is not ok and says so; CHECK-fails
// on a family whose rows differ from the residuals. `residual_blocks`
// must hold every residual block of the problem. Fails like
// ComputeCovarianceReport on rank deficiency.
struct ErrorFamily {
  std::string name;
  Eigen::SparseMatrix<double> modes;  // residuals x modes
};
// variances: [0] the independent noise's (residual units^2), [1 + k]
// family k's (mode units^2).
CovarianceReport ComputeModalCovarianceReport(
    ceres::Problem* problem, const std::vector<CovarianceBlock>& blocks,
    const std::vector<ceres::ResidualBlockId>& residual_blocks,
    const std::vector<ErrorFamily>& families, std::vector<double>* variances);

}  // namespace mmcal
