#include "calib/core/horn.h"

#include <cmath>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"

namespace mmcal {
namespace {

// Singular values (largest first) of the centred, sqrt(w)-scaled points.
Eigen::Vector3d SpreadSingularValues(const std::vector<Eigen::Vector3d>& p,
                                     const Eigen::Vector3d& centroid,
                                     const std::vector<double>& w) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d d = p[i] - centroid;
    scatter += w[i] * d * d.transpose();
  }
  // Eigenvalues of the scatter are the squared singular values.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig =
      SymmetricEigen<Eigen::Matrix3d>(scatter);
  const Eigen::Vector3d ev = eig.eigenvalues().cwiseMax(0.0);  // ascending
  return Eigen::Vector3d(std::sqrt(ev(2)), std::sqrt(ev(1)), std::sqrt(ev(0)));
}

}  // namespace

bool HornOptions::Check(std::string* why) const {
  std::string s;
  if (!(min_spread >= 0 && std::isfinite(min_spread))) {
    s = "min_spread must be finite and >= 0";
  } else if (!(collinear_ratio >= 0 && collinear_ratio < 1)) {
    s = "collinear_ratio must be in [0, 1)";
  } else if (!(min_eigen_gap_ratio >= 0 && min_eigen_gap_ratio < 1)) {
    s = "min_eigen_gap_ratio must be in [0, 1)";
  }
  if (why) *why = s;
  return s.empty();
}

Eigen::Matrix4d HornMatrix(const Eigen::Matrix3d& m) {
  // Horn 1987, sec. 4.A, with S_xy = sum x'_a y'_b = m(0, 1) and so on; the
  // quaternion is ordered (w, x, y, z).
  const double sxx = m(0, 0), sxy = m(0, 1), sxz = m(0, 2);
  const double syx = m(1, 0), syy = m(1, 1), syz = m(1, 2);
  const double szx = m(2, 0), szy = m(2, 1), szz = m(2, 2);
  Eigen::Matrix4d n;
  n << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,   //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,  //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;
  return n;
}

HornResult AbsoluteOrientation(const std::vector<Eigen::Vector3d>& points_in_a,
                               const std::vector<Eigen::Vector3d>& points_in_b,
                               const HornOptions& options,
                               const std::vector<double>* weights) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_EQ(points_in_a.size(), points_in_b.size());
  if (weights) CHECK_EQ(weights->size(), points_in_a.size());
  HornResult result;
  const int n = static_cast<int>(points_in_a.size());
  result.num_points = n;
  auto fail = [&](const std::string& message) {
    result.ok = false;
    result.message = message;
    result.b_from_a = Rigid3d();
    result.scale = 1.0;
    return result;
  };
  if (n < 3) {
    std::ostringstream s;
    s << "absolute orientation needs at least 3 point pairs, got " << n;
    return fail(s.str());
  }
  std::vector<double> w(n, 1.0);
  if (weights) w = *weights;
  double sum_w = 0.0;
  int num_positive = 0;
  for (int i = 0; i < n; ++i) {
    if (!(w[i] >= 0 && std::isfinite(w[i]))) {
      std::ostringstream s;
      s << "weight " << i << " is " << w[i] << ", expected finite and >= 0";
      return fail(s.str());
    }
    if (!points_in_a[i].allFinite() || !points_in_b[i].allFinite()) {
      std::ostringstream s;
      s << "point pair " << i << " is not finite";
      return fail(s.str());
    }
    sum_w += w[i];
    if (w[i] > 0) ++num_positive;
  }
  if (num_positive < 3) {
    std::ostringstream s;
    s << "absolute orientation needs at least 3 points of positive weight, "
         "got "
      << num_positive;
    return fail(s.str());
  }

  // Centroids (Horn sec. 2.C): the translation maps one onto the other.
  Eigen::Vector3d centroid_a = Eigen::Vector3d::Zero();
  Eigen::Vector3d centroid_b = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    centroid_a += w[i] * points_in_a[i];
    centroid_b += w[i] * points_in_b[i];
  }
  centroid_a /= sum_w;
  centroid_b /= sum_w;

  // Degeneracy: coincident or collinear sets leave the rotation free.
  const Eigen::Vector3d sv_a = SpreadSingularValues(points_in_a, centroid_a, w);
  const Eigen::Vector3d sv_b = SpreadSingularValues(points_in_b, centroid_b, w);
  const double spread_a = sv_a.norm() / std::sqrt(sum_w);  // weighted RMS
  const double spread_b = sv_b.norm() / std::sqrt(sum_w);
  result.second_singular_ratio = sv_a(0) > 0 ? sv_a(1) / sv_a(0) : 0.0;
  result.third_singular_ratio = sv_a(0) > 0 ? sv_a(2) / sv_a(0) : 0.0;
  for (int set = 0; set < 2; ++set) {
    const double spread = set == 0 ? spread_a : spread_b;
    const Eigen::Vector3d& sv = set == 0 ? sv_a : sv_b;
    const char* name = set == 0 ? "first (a)" : "second (b)";
    if (spread <= options.min_spread) {
      std::ostringstream s;
      s << "the " << name << " point set is coincident (RMS spread " << spread
        << " <= " << options.min_spread << "): rotation is undetermined";
      return fail(s.str());
    }
    if (sv(1) <= options.collinear_ratio * sv(0)) {
      std::ostringstream s;
      s << "the " << name << " point set is collinear (second/first singular "
        << "value " << sv(1) / sv(0) << " <= " << options.collinear_ratio
        << "): rotation about the line is undetermined";
      return fail(s.str());
    }
  }

  // Cross-covariance M (sec. 4.A) and N; its top eigenvector is q (sec. 4.B).
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  double sum_a2 = 0.0, sum_b2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d a = points_in_a[i] - centroid_a;
    const Eigen::Vector3d b = points_in_b[i] - centroid_b;
    m += w[i] * a * b.transpose();
    sum_a2 += w[i] * a.squaredNorm();
    sum_b2 += w[i] * b.squaredNorm();
  }
  const Eigen::Matrix4d big_n = HornMatrix(m);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig =
      SymmetricEigen<Eigen::Matrix4d>(big_n);
  const Eigen::Vector4d ev = eig.eigenvalues();  // ascending
  result.n_eigenvalues = Eigen::Vector4d(ev(3), ev(2), ev(1), ev(0));
  const double magnitude = ev.cwiseAbs().maxCoeff();
  if (!(ev(3) - ev(2) > options.min_eigen_gap_ratio * magnitude)) {
    std::ostringstream s;
    s << "the largest eigenvalue of Horn's N is not unique (" << ev(3) << " vs "
      << ev(2) << "): the rotation is not determined";
    return fail(s.str());
  }
  const Eigen::Vector4d q = eig.eigenvectors().col(3);  // (w, x, y, z)
  const Eigen::Quaterniond rotation =
      Eigen::Quaterniond(q(0), q(1), q(2), q(3)).normalized();

  // Horn's symmetric scale (sec. 2.E), independent of the rotation.
  const double scale =
      options.estimate_scale ? std::sqrt(sum_b2 / sum_a2) : 1.0;
  const Eigen::Vector3d translation =
      centroid_b - scale * (rotation * centroid_a);

  result.ok = true;
  result.message = "ok";
  result.b_from_a = Rigid3d(rotation, translation);
  result.scale = scale;
  result.residuals.resize(n);
  double sum_r2 = 0.0, sum_wr2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d predicted =
        scale * (result.b_from_a.rotation * points_in_a[i]) + translation;
    const double r2 = (points_in_b[i] - predicted).squaredNorm();
    result.residuals[i] = std::sqrt(r2);
    sum_r2 += r2;
    sum_wr2 += w[i] * r2;
  }
  result.rms = std::sqrt(sum_r2 / n);
  result.weighted_rms = std::sqrt(sum_wr2 / sum_w);
  return result;
}

}  // namespace mmcal
