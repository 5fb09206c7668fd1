#include "calib/spheres/sphere_image.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include "calib/core/eigen_solvers.h"

namespace mmcal {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kCoverageSectors = 36;

template <typename... Args>
std::string Str(const Args&... args) {
  std::ostringstream s;
  (s << ... << args);
  return s.str();
}

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

bool InUnit(double x) { return std::isfinite(x) && x >= 0.0 && x <= 1.0; }

// --- A small dense Levenberg-Marquardt with a central-difference Jacobian --

// residual_fn(x, &r) fills r (fixed length) and returns false where x is
// outside the model's domain (the step is then refused).
template <int N, typename F>
bool SolveLevenbergMarquardt(const F& residual_fn,
                             Eigen::Matrix<double, N, 1>* x,
                             Eigen::VectorXd* residuals,
                             Eigen::MatrixXd* jacobian,
                             int max_iterations = 60) {
  using Vec = Eigen::Matrix<double, N, 1>;
  Eigen::VectorXd r;
  if (!residual_fn(*x, &r)) return false;
  const int m = static_cast<int>(r.size());
  if (m < N) return false;
  auto numeric_jacobian = [&](const Vec& at, Eigen::MatrixXd* j) -> bool {
    j->resize(m, N);
    Eigen::VectorXd rp, rm;
    for (int k = 0; k < N; ++k) {
      const double h = 1e-7 * std::max(1.0, std::abs(at[k]));
      Vec xp = at, xm = at;
      xp[k] += h;
      xm[k] -= h;
      if (!residual_fn(xp, &rp) || !residual_fn(xm, &rm)) return false;
      j->col(k) = (rp - rm) / (2.0 * h);
    }
    return true;
  };
  double cost = r.squaredNorm();
  double lambda = 1e-4;
  Eigen::MatrixXd j;
  if (!numeric_jacobian(*x, &j)) return false;
  for (int it = 0; it < max_iterations; ++it) {
    const Eigen::Matrix<double, N, N> jtj = j.transpose() * j;
    const Vec jtr = j.transpose() * r;
    bool improved = false;
    for (int attempt = 0; attempt < 12; ++attempt) {
      Eigen::Matrix<double, N, N> a = jtj;
      a.diagonal() += lambda * jtj.diagonal().cwiseMax(1e-12);
      const Vec step = a.ldlt().solve(-jtr);
      if (!step.allFinite()) {
        lambda *= 10.0;
        continue;
      }
      const Vec x_new = *x + step;
      Eigen::VectorXd r_new;
      if (residual_fn(x_new, &r_new) && r_new.squaredNorm() < cost) {
        const double rel =
            (cost - r_new.squaredNorm()) / std::max(cost, 1e-300);
        *x = x_new;
        r = r_new;
        cost = r.squaredNorm();
        lambda = std::max(lambda * 0.3, 1e-12);
        improved = true;
        if (rel < 1e-14 || step.norm() < 1e-15 * (1.0 + x->norm())) {
          it = max_iterations;  // converged
        }
        break;
      }
      lambda *= 10.0;
    }
    if (!improved) break;
    if (!numeric_jacobian(*x, &j)) return false;
  }
  if (residuals != nullptr) *residuals = r;
  if (jacobian != nullptr) {
    if (!numeric_jacobian(*x, &j)) return false;
    *jacobian = j;
  }
  return true;
}

// --- Edge points prepared for fitting ---------------------------------------

// An edge point taken into undistorted pixels q = K x~, with the map that
// turns a gradient with respect to q into one with respect to the image
// pixel (J_d^-T, J_d = d(image px) / d(q)), so that f / |J_d^-T grad_q f|
// is the Sampson distance in the image.
struct PreparedPoint {
  Eigen::Vector2d q = Eigen::Vector2d::Zero();             // undistorted px
  Eigen::Vector3d x = Eigen::Vector3d::UnitZ();            // (xn, yn, 1)
  Eigen::Matrix2d to_image = Eigen::Matrix2d::Identity();  // J_d^-T
  bool valid = false;
};

std::vector<PreparedPoint> PreparePoints(
    const std::vector<Eigen::Vector2d>& points_px,
    const CameraIntrinsics& camera) {
  const double fold = FoldRadius(camera);
  const double fx = camera.fx(), fy = camera.fy();
  std::vector<PreparedPoint> out(points_px.size());
  for (size_t i = 0; i < points_px.size(); ++i) {
    if (!points_px[i].allFinite()) continue;
    const auto xn = camera.Unproject(points_px[i], fold);
    if (!xn) continue;
    PreparedPoint& p = out[i];
    p.x = Eigen::Vector3d(xn->x(), xn->y(), 1.0);
    p.q =
        Eigen::Vector2d(fx * xn->x() + camera.cx(), fy * xn->y() + camera.cy());
    // d(distorted normalised)/d(undistorted normalised), central differences.
    Eigen::Matrix2d d;
    constexpr double h = 1e-7;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d a = *xn, b = *xn;
      a[k] += h;
      b[k] -= h;
      double ax, ay, bx, by;
      BrownConradyModel::Distort(camera.params.data(), a.x(), a.y(), &ax, &ay);
      BrownConradyModel::Distort(camera.params.data(), b.x(), b.y(), &bx, &by);
      d(0, k) = (ax - bx) / (2 * h);
      d(1, k) = (ay - by) / (2 * h);
    }
    Eigen::Matrix2d jd;  // d(image px)/d(q)
    jd << d(0, 0), d(0, 1) * fx / fy, d(1, 0) * fy / fx, d(1, 1);
    if (!(std::abs(jd.determinant()) > 1e-12)) continue;
    p.to_image = jd.inverse().transpose();
    p.valid = true;
  }
  return out;
}

// Sampson distance (image px, outside positive) of a point to the conic C
// given in undistorted pixels and scaled negative inside.
double ConicResidual(const Eigen::Matrix3d& c, const PreparedPoint& p) {
  const Eigen::Vector3d qh(p.q.x(), p.q.y(), 1.0);
  const Eigen::Vector3d cq = c * qh;
  const double f = qh.dot(cq);
  const Eigen::Vector2d g = 2.0 * cq.head<2>();
  const double n = (p.to_image * g).norm();
  if (!(n > 0.0)) return std::numeric_limits<double>::infinity();
  return f / n;
}

// Sampson distance (image px, outside positive) of a point to the sphere
// cone x~^T (w w^T - I) x~ = 0, written |x~|^2 - (w.x~)^2 (positive outside).
double ConeResidual(const Eigen::Vector3d& w, const PreparedPoint& p, double fx,
                    double fy) {
  const double wx = w.dot(p.x);
  const double f = p.x.squaredNorm() - wx * wx;
  const Eigen::Vector2d g((2.0 * p.x.x() - 2.0 * wx * w.x()) / fx,
                          (2.0 * p.x.y() - 2.0 * wx * w.y()) / fy);
  const double n = (p.to_image * g).norm();
  if (!(n > 0.0)) return std::numeric_limits<double>::infinity();
  return f / n;
}

// --- Ellipses and conics ----------------------------------------------------

std::optional<Ellipse2d> EllipseFromConic(const Eigen::Matrix3d& conic) {
  if (!conic.allFinite()) return std::nullopt;
  const Eigen::Matrix3d c = 0.5 * (conic + conic.transpose());
  const Eigen::Matrix2d m = c.topLeftCorner<2, 2>();
  if (!(std::abs(m.determinant()) > 0.0)) return std::nullopt;
  const Eigen::Vector2d centre = -m.inverse() * c.block<2, 1>(0, 2);
  const double f_centre = c(2, 2) + c.block<2, 1>(0, 2).dot(centre);
  if (!(std::abs(f_centre) > 0.0)) return std::nullopt;
  const Eigen::Matrix2d mn = m / (-f_centre);  // (p - c)^T mn (p - c) = 1
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es =
      SymmetricEigen<Eigen::Matrix2d>(mn);
  const Eigen::Vector2d lambda = es.eigenvalues();  // ascending
  if (!(lambda[0] > 0.0)) return std::nullopt;      // not an ellipse
  Ellipse2d e;
  e.centre_px = centre;
  e.semi_major_px = 1.0 / std::sqrt(lambda[0]);
  e.semi_minor_px = 1.0 / std::sqrt(lambda[1]);
  const Eigen::Vector2d axis = es.eigenvectors().col(0);
  double angle = std::atan2(axis.y(), axis.x());
  if (angle > kPi / 2) angle -= kPi;
  if (angle <= -kPi / 2) angle += kPi;
  e.angle_rad = angle;
  if (!centre.allFinite() || !std::isfinite(e.semi_major_px) ||
      !std::isfinite(e.semi_minor_px)) {
    return std::nullopt;
  }
  return e;
}

// Conic (3x3) from the 6 coefficients of a x^2 + b xy + c y^2 + d x + e y + f.
Eigen::Matrix3d ConicMatrix(const Eigen::Matrix<double, 6, 1>& k) {
  Eigen::Matrix3d c;
  c << k[0], 0.5 * k[1], 0.5 * k[3], 0.5 * k[1], k[2], 0.5 * k[4], 0.5 * k[3],
      0.5 * k[4], k[5];
  return c;
}

// Hartley normalisation of the undistorted points: p' = s (q - mean).
struct Normaliser {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double scale = 1.0;
  Eigen::Matrix3d T() const {
    Eigen::Matrix3d t = Eigen::Matrix3d::Identity();
    t(0, 0) = t(1, 1) = scale;
    t(0, 2) = -scale * mean.x();
    t(1, 2) = -scale * mean.y();
    return t;
  }
  Eigen::Vector2d Apply(const Eigen::Vector2d& q) const {
    return scale * (q - mean);
  }
};

Normaliser MakeNormaliser(const std::vector<PreparedPoint>& pts,
                          const std::vector<int>& idx) {
  Normaliser n;
  if (idx.empty()) return n;
  for (int i : idx) n.mean += pts[i].q;
  n.mean /= static_cast<double>(idx.size());
  double d = 0.0;
  for (int i : idx) d += (pts[i].q - n.mean).norm();
  d /= static_cast<double>(idx.size());
  n.scale = d > 0.0 ? std::sqrt(2.0) / d : 1.0;
  return n;
}

Eigen::Matrix<double, 6, 1> DesignRow(const Eigen::Vector2d& p) {
  Eigen::Matrix<double, 6, 1> r;
  r << p.x() * p.x(), p.x() * p.y(), p.y() * p.y(), p.x(), p.y(), 1.0;
  return r;
}

// Algebraic conic through the points (least squares on |k| = 1, Hartley
// normalised), in undistorted pixels.
std::optional<Eigen::Matrix3d> AlgebraicConic(
    const std::vector<PreparedPoint>& pts, const std::vector<int>& idx) {
  if (idx.size() < 5) return std::nullopt;
  const Normaliser n = MakeNormaliser(pts, idx);
  Eigen::Matrix<double, Eigen::Dynamic, 6> a(idx.size(), 6);
  for (size_t r = 0; r < idx.size(); ++r) {
    a.row(r) = DesignRow(n.Apply(pts[idx[r]].q)).transpose();
  }
  Eigen::Matrix<double, 6, 6> ata = a.transpose() * a;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es =
      SymmetricEigen<Eigen::Matrix<double, 6, 6>>(ata);
  const Eigen::Matrix<double, 6, 1> k = es.eigenvectors().col(0);
  const Eigen::Matrix3d t = n.T();
  return Eigen::Matrix3d(t.transpose() * ConicMatrix(k) * t);
}

bool EllipseSizeOk(const Ellipse2d& e, const SphereImageOptions& o) {
  return e.semi_minor_px >= 0.5 * o.min_radius_px &&
         e.semi_major_px <= 1.5 * o.max_radius_px &&
         e.semi_minor_px >= 0.25 * e.semi_major_px;
}

// Ellipse parameters (cx, cy, a, b, angle) for the LM.
Eigen::Matrix<double, 5, 1> EllipseParams(const Ellipse2d& e) {
  Eigen::Matrix<double, 5, 1> p;
  p << e.centre_px.x(), e.centre_px.y(), e.semi_major_px, e.semi_minor_px,
      e.angle_rad;
  return p;
}
Ellipse2d EllipseFromParams(const Eigen::Matrix<double, 5, 1>& p) {
  Ellipse2d e;
  e.centre_px = p.head<2>();
  e.semi_major_px = p[2];
  e.semi_minor_px = p[3];
  e.angle_rad = p[4];
  return e;
}

// Least squares on the Sampson distances (image px) over the 5 geometric
// parameters.
std::optional<Ellipse2d> RefineEllipse(const std::vector<PreparedPoint>& pts,
                                       const std::vector<int>& idx,
                                       const Ellipse2d& start) {
  if (idx.size() < 6) return std::nullopt;
  auto fn = [&](const Eigen::Matrix<double, 5, 1>& p, Eigen::VectorXd* r) {
    if (!(p[2] > 0.0) || !(p[3] > 0.0)) return false;
    const Eigen::Matrix3d c = EllipseFromParams(p).Conic();
    r->resize(idx.size());
    for (size_t k = 0; k < idx.size(); ++k) {
      (*r)[k] = ConicResidual(c, pts[idx[k]]);
      if (!std::isfinite((*r)[k])) return false;
    }
    return true;
  };
  Eigen::Matrix<double, 5, 1> p = EllipseParams(start);
  if (!SolveLevenbergMarquardt<5>(fn, &p, nullptr, nullptr, 40)) {
    return std::nullopt;
  }
  Ellipse2d e = EllipseFromParams(p);
  // Canonical form: major >= minor, angle in (-pi/2, pi/2].
  if (e.semi_minor_px > e.semi_major_px) {
    std::swap(e.semi_major_px, e.semi_minor_px);
    e.angle_rad += kPi / 2;
  }
  e.angle_rad = std::remainder(e.angle_rad, kPi);
  if (e.angle_rad <= -kPi / 2) e.angle_rad += kPi;
  return e;
}

// The sphere cone closest to an ellipse (undistorted px): the conic taken to
// normalised coordinates, C_n = K^T C K, has one eigenvalue of one sign and
// two of the other; scaled to w w^T - I, w lies along the odd eigenvector
// with |w|^2 - 1 = its eigenvalue. asymmetry = |l1 - l2| / |mean(l1, l2)|.
std::optional<Eigen::Vector3d> ConeFromConic(const Eigen::Matrix3d& conic_q,
                                             const CameraIntrinsics& camera,
                                             double* asymmetry) {
  const Eigen::Matrix3d k = camera.K();
  Eigen::Matrix3d cn = k.transpose() * conic_q * k;
  cn = 0.5 * (cn + cn.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es =
      SymmetricEigen<Eigen::Matrix3d>(cn);
  Eigen::Vector3d l = es.eigenvalues();
  Eigen::Matrix3d v = es.eigenvectors();
  const int positives = (l.array() > 0.0).count();
  if (positives == 2) {
    cn = -cn;
    l = -l;
    // Now ascending order is reversed: re-sort.
    es.compute(cn);
    l = es.eigenvalues();
    v = es.eigenvectors();
  } else if (positives != 1) {
    return std::nullopt;
  }
  // Ascending: l[0], l[1] < 0 < l[2].
  if (!(l[1] < 0.0) || !(l[2] > 0.0)) return std::nullopt;
  const double s = -0.5 * (l[0] + l[1]);
  if (asymmetry != nullptr) *asymmetry = std::abs(l[0] - l[1]) / s;
  Eigen::Vector3d axis = v.col(2);
  if (axis.z() < 0.0) axis = -axis;
  if (!(axis.z() > 0.0)) return std::nullopt;
  return Eigen::Vector3d(std::sqrt(1.0 + l[2] / s) * axis);
}

std::optional<Eigen::Vector3d> RefineCone(const std::vector<PreparedPoint>& pts,
                                          const std::vector<int>& idx,
                                          const CameraIntrinsics& camera,
                                          const Eigen::Vector3d& start,
                                          Eigen::VectorXd* residuals,
                                          Eigen::MatrixXd* jacobian) {
  if (idx.size() < 4) return std::nullopt;
  const double fx = camera.fx(), fy = camera.fy();
  auto fn = [&](const Eigen::Vector3d& w, Eigen::VectorXd* r) {
    if (!(w.squaredNorm() > 1.0) || !(w.z() > 0.0)) return false;
    r->resize(idx.size());
    for (size_t k = 0; k < idx.size(); ++k) {
      (*r)[k] = ConeResidual(w, pts[idx[k]], fx, fy);
      if (!std::isfinite((*r)[k])) return false;
    }
    return true;
  };
  Eigen::Vector3d w = start;
  if (!SolveLevenbergMarquardt<3>(fn, &w, residuals, jacobian, 60)) {
    return std::nullopt;
  }
  return w;
}

// 1.4826 times the UPPER median of the absolute residuals (element n / 2
// of n, not calib/core/stats.h's mean of the two middle values), 0 for
// none. Kept so: with the true median, edge points right at the inlier
// gate change sides in some fits.
double RobustSigma(std::vector<double> abs_residuals) {
  if (abs_residuals.empty()) return 0.0;
  const size_t mid = abs_residuals.size() / 2;
  std::nth_element(abs_residuals.begin(), abs_residuals.begin() + mid,
                   abs_residuals.end());
  return 1.4826 * abs_residuals[mid];
}

// Numeric Jacobian of a vector function of w (central differences).
template <int M, typename F>
Eigen::Matrix<double, M, 3> JacobianOfW(const F& fn, const Eigen::Vector3d& w) {
  Eigen::Matrix<double, M, 3> j;
  for (int k = 0; k < 3; ++k) {
    const double h = 1e-7 * std::max(1.0, std::abs(w[k]));
    Eigen::Vector3d a = w, b = w;
    a[k] += h;
    b[k] -= h;
    j.col(k) = (fn(a) - fn(b)) / (2.0 * h);
  }
  return j;
}

Eigen::Vector2d ProjectDirection(const CameraIntrinsics& camera,
                                 const Eigen::Vector3d& w) {
  Eigen::Vector2d uv;
  BrownConradyModel::Project(camera.params.data(), w.data(), uv.data());
  return uv;
}

// The valid points within `threshold` of the cone w (Sampson distance, px).
std::vector<int> ConeInliers(const std::vector<PreparedPoint>& pts,
                             const Eigen::Vector3d& w, double threshold,
                             double fx, double fy) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(pts.size()); ++i) {
    if (pts[i].valid && std::abs(ConeResidual(w, pts[i], fx, fy)) <= threshold)
      idx.push_back(i);
  }
  return idx;
}

// From *w, the inliers within inlier_threshold_px, then up to 8 rounds:
// refine the cone on its inliers, then tighten the gate to k robust sigmas
// (clamped) and re-select, until the set is stable. False when no round
// refined the cone.
bool ReselectConeInliers(const std::vector<PreparedPoint>& pts,
                         const CameraIntrinsics& camera,
                         const SphereImageOptions& o, Eigen::Vector3d* w,
                         std::vector<int>* idx) {
  const double fx = camera.fx(), fy = camera.fy();
  double threshold = o.inlier_threshold_px;
  *idx = ConeInliers(pts, *w, threshold, fx, fy);
  Eigen::VectorXd residuals;
  Eigen::MatrixXd jacobian;
  bool have_cone = false;
  for (int round = 0; round < 8; ++round) {
    if (static_cast<int>(idx->size()) < std::max(o.min_inliers, 4)) break;
    const auto refined =
        RefineCone(pts, *idx, camera, *w, &residuals, &jacobian);
    if (!refined) break;
    *w = *refined;
    have_cone = true;
    std::vector<double> abs_r(residuals.size());
    for (int k = 0; k < residuals.size(); ++k)
      abs_r[k] = std::abs(residuals[k]);
    const double gate =
        std::clamp(o.inlier_k_sigma * RobustSigma(abs_r),
                   o.min_inlier_threshold_px, o.inlier_threshold_px);
    std::vector<int> next = ConeInliers(pts, *w, gate, fx, fy);
    const bool stable = next == *idx && gate == threshold;
    threshold = gate;
    *idx = std::move(next);
    if (stable) break;
  }
  return have_cone;
}

// The cone's RMS and w's covariance sigma0^2 (J^T J)^-1 from the final
// refinement's residuals and Jacobian over fit->num_inliers inliers, plus
// the centre's floor; false (with the message) when J^T J is singular.
bool SetConeCovariance(const Eigen::VectorXd& residuals,
                       const Eigen::MatrixXd& jacobian, double fx, double fy,
                       const SphereImageOptions& o, SphereImageFit* fit) {
  const int dof = fit->num_inliers - 3;
  fit->cone_rms_px = std::sqrt(residuals.squaredNorm() / fit->num_inliers);
  const double sigma0_sq = residuals.squaredNorm() / std::max(dof, 1);
  const Eigen::Matrix3d jtj = jacobian.transpose() * jacobian;
  Eigen::FullPivLU<Eigen::Matrix3d> lu(jtj);
  if (!lu.isInvertible()) {
    fit->message = "the edge points do not determine the sphere cone";
    return false;
  }
  fit->w_covariance = sigma0_sq * lu.inverse();
  if (o.centre_floor_sigma_px > 0.0) {
    // An angular sigma of floor / f about the axis moves w by |w| times it
    // perpendicular to w.
    const Eigen::Vector3d a = fit->w.normalized();
    const double s =
        fit->w.norm() * o.centre_floor_sigma_px / std::sqrt(fx * fy);
    fit->w_covariance +=
        s * s * (Eigen::Matrix3d::Identity() - a * a.transpose());
  }
  return true;
}

// What follows from the cone w, each with its first-order covariance from
// w's: the direction and half-angle, the centre's image and, with a known
// radius, the centre in the camera frame.
void SetConeGeometry(const CameraIntrinsics& camera,
                     const SphereImageOptions& o, SphereImageFit* fit) {
  const Eigen::Vector3d w = fit->w;
  fit->direction_in_cam = w.normalized();
  fit->half_angle_rad = std::acos(1.0 / w.norm());
  {
    auto theta = [](const Eigen::Vector3d& v) {
      return Eigen::Matrix<double, 1, 1>(std::acos(1.0 / v.norm()));
    };
    const Eigen::Matrix<double, 1, 3> j = JacobianOfW<1>(theta, w);
    fit->half_angle_sigma_rad =
        std::sqrt(std::max(0.0, (j * fit->w_covariance * j.transpose())(0, 0)));
  }
  fit->centre_px = ProjectDirection(camera, w);
  {
    auto proj = [&](const Eigen::Vector3d& v) {
      return ProjectDirection(camera, v);
    };
    const Eigen::Matrix<double, 2, 3> j = JacobianOfW<2>(proj, w);
    fit->centre_covariance_px2 = j * fit->w_covariance * j.transpose();
  }
  if (o.radius_m > 0.0) {
    const double r = o.radius_m;
    fit->centre_in_cam = fit->CentreForRadius(r);
    auto centre = [r](const Eigen::Vector3d& v) {
      return Eigen::Vector3d(r * v / std::sqrt(v.squaredNorm() - 1.0));
    };
    const Eigen::Matrix3d j = JacobianOfW<3>(centre, w);
    fit->centre_covariance_m2 = j * fit->w_covariance * j.transpose();
  }
}

// The 5-dof ellipse on the cone's inliers, for the report: from
// ellipse_start (else the cone's own ellipse), replaced by the algebraic
// conic's, then refined; its RMS, its centre through the lens and how far
// its conic is from a sphere cone.
void SetReportEllipse(const std::vector<PreparedPoint>& pts,
                      const std::vector<int>& idx,
                      const CameraIntrinsics& camera,
                      const std::optional<Ellipse2d>& ellipse_start,
                      SphereImageFit* fit) {
  const Eigen::Vector3d& w = fit->w;
  std::optional<Ellipse2d> e = ellipse_start;
  if (!e) {  // start from the cone's own ellipse
    const Eigen::Matrix3d k_inv = camera.K().inverse();
    e = EllipseFromConic(k_inv.transpose() *
                         (w * w.transpose() - Eigen::Matrix3d::Identity()) *
                         k_inv);
  }
  if (const auto c = AlgebraicConic(pts, idx)) {
    if (const auto ea = EllipseFromConic(*c)) e = ea;
  }
  if (e) {
    if (const auto er = RefineEllipse(pts, idx, *e)) e = er;
  }
  if (!e) return;
  fit->ellipse_undistorted = *e;
  const Eigen::Matrix3d c = e->Conic();
  double ss = 0.0;
  for (int i : idx) ss += std::pow(ConicResidual(c, pts[i]), 2);
  fit->ellipse_rms_px = std::sqrt(ss / idx.size());
  const Eigen::Vector3d ray((e->centre_px.x() - camera.cx()) / camera.fx(),
                            (e->centre_px.y() - camera.cy()) / camera.fy(),
                            1.0);
  fit->ellipse_centre_px = ProjectDirection(camera, ray);
  double asym = 0.0;
  if (ConeFromConic(c, camera, &asym)) fit->cone_asymmetry = asym;
}

// The share of kCoverageSectors sectors about the cone's centre
// (undistorted) that hold an inlier.
double ArcCoverage(const std::vector<PreparedPoint>& pts,
                   const std::vector<int>& idx, const CameraIntrinsics& camera,
                   const Eigen::Vector3d& w) {
  const Eigen::Vector2d centre_q(camera.fx() * w.x() / w.z() + camera.cx(),
                                 camera.fy() * w.y() / w.z() + camera.cy());
  std::vector<bool> sector(kCoverageSectors, false);
  for (int i : idx) {
    const Eigen::Vector2d d = pts[i].q - centre_q;
    const double a = std::atan2(d.y(), d.x()) + kPi;
    sector[std::min(kCoverageSectors - 1,
                    static_cast<int>(a / (2 * kPi) * kCoverageSectors))] = true;
  }
  return std::count(sector.begin(), sector.end(), true) /
         double(kCoverageSectors);
}

// Acceptance of a complete fit of n edge points: apparent radius, inliers
// (count and share), arc coverage and RMS; usable, or the first reason not.
void Accept(int n, double fx, double fy, const SphereImageOptions& o,
            SphereImageFit* fit) {
  const double radius_px =
      fit->ellipse_undistorted.semi_major_px > 0.0
          ? std::sqrt(fit->ellipse_undistorted.semi_major_px *
                      fit->ellipse_undistorted.semi_minor_px)
          : std::tan(fit->half_angle_rad) * std::sqrt(fx * fy);
  if (radius_px < o.min_radius_px || radius_px > o.max_radius_px) {
    fit->message = Str("apparent radius ", radius_px, " px outside [",
                       o.min_radius_px, ", ", o.max_radius_px, "]");
  } else if (fit->num_inliers < o.min_inliers) {
    fit->message = Str("only ", fit->num_inliers, " inliers (at least ",
                       o.min_inliers, ")");
  } else if (fit->num_inliers < o.min_inlier_fraction * n) {
    fit->message = Str("only ", fit->num_inliers, " of ", n,
                       " edge points are inliers (at least ",
                       o.min_inlier_fraction * 100, " %)");
  } else if (fit->arc_coverage < o.min_arc_coverage) {
    fit->message =
        Str("the inliers cover ", fit->arc_coverage * 100,
            " % of the outline (at least ", o.min_arc_coverage * 100, " %)");
  } else if (!(fit->cone_rms_px <= o.max_rms_px)) {
    fit->message = Str("RMS ", fit->cone_rms_px, " px above ", o.max_rms_px);
  } else {
    fit->usable = true;
  }
}

// From an inlier set and a starting cone, in steps: re-select the inliers
// about the refined cone, refine on the final set, then the covariance, the
// derived geometry, the report's ellipse, the arc coverage and acceptance.
SphereImageFit FitFromStart(const std::vector<Eigen::Vector2d>& points_px,
                            const std::vector<PreparedPoint>& pts,
                            const CameraIntrinsics& camera,
                            const Eigen::Vector3d& w_start,
                            const std::optional<Ellipse2d>& ellipse_start,
                            const SphereImageOptions& o) {
  SphereImageFit fit;
  fit.edge_points_px = points_px;
  const double fx = camera.fx(), fy = camera.fy();
  const int n = static_cast<int>(pts.size());
  Eigen::Vector3d w = w_start;
  std::vector<int> idx;
  const bool have_cone = ReselectConeInliers(pts, camera, o, &w, &idx);
  if (!have_cone || static_cast<int>(idx.size()) < std::max(o.min_inliers, 4)) {
    fit.message =
        Str("too few inliers for the sphere cone (", idx.size(), " of ", n,
            ", at least ", std::max(o.min_inliers, 4), ")");
    return fit;
  }
  // The final refinement on the final inlier set.
  Eigen::VectorXd residuals;
  Eigen::MatrixXd jacobian;
  const auto refined = RefineCone(pts, idx, camera, w, &residuals, &jacobian);
  if (!refined) {
    fit.message = "the sphere cone refinement failed";
    return fit;
  }
  w = *refined;
  fit.w = w;
  fit.num_inliers = static_cast<int>(idx.size());
  fit.inlier.assign(n, false);
  fit.residual_px.assign(n, std::numeric_limits<double>::quiet_NaN());
  for (int i = 0; i < n; ++i) {
    if (pts[i].valid) fit.residual_px[i] = ConeResidual(w, pts[i], fx, fy);
  }
  for (int i : idx) fit.inlier[i] = true;
  if (!SetConeCovariance(residuals, jacobian, fx, fy, o, &fit)) return fit;
  SetConeGeometry(camera, o, &fit);
  SetReportEllipse(pts, idx, camera, ellipse_start, &fit);
  fit.arc_coverage = ArcCoverage(pts, idx, camera, w);
  Accept(n, fx, fy, o, &fit);
  return fit;
}

// RANSAC over 5-point conics (Hartley-normalised). Each conic that is an
// ellipse of a sphere's size is taken to its nearest sphere cone
// (ConeFromConic) and scored by MSAC on the cone's Sampson distances in the
// image: a general ellipse would also fit a sphere's arc joined to another
// curve (a chair's seat below a ball), a sphere cone cannot bend that way.
// Returns the best cone, refined by least squares on its inliers.
std::optional<Eigen::Vector3d> RansacCone(const std::vector<PreparedPoint>& pts,
                                          const CameraIntrinsics& camera,
                                          const SphereImageOptions& o,
                                          std::string* why) {
  std::vector<int> valid;
  for (int i = 0; i < static_cast<int>(pts.size()); ++i) {
    if (pts[i].valid) valid.push_back(i);
  }
  if (valid.size() < 6) {
    *why = Str("too few edge points (", valid.size(), ")");
    return std::nullopt;
  }
  const double fx = camera.fx(), fy = camera.fy();
  const Normaliser nrm = MakeNormaliser(pts, valid);
  const Eigen::Matrix3d t = nrm.T();
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<int> pick(0,
                                          static_cast<int>(valid.size()) - 1);
  const double thr = o.inlier_threshold_px;
  double best_cost = std::numeric_limits<double>::infinity();
  int best_inliers = 0;
  std::optional<Eigen::Vector3d> best;
  int max_iterations = o.ransac_iterations;
  for (int it = 0; it < max_iterations; ++it) {
    int s[5];
    for (int k = 0; k < 5; ++k) {
      bool dup = true;
      while (dup) {
        s[k] = valid[pick(rng)];
        dup = false;
        for (int m = 0; m < k; ++m) dup = dup || s[m] == s[k];
      }
    }
    Eigen::Matrix<double, 5, 6> a;
    for (int k = 0; k < 5; ++k) a.row(k) = DesignRow(nrm.Apply(pts[s[k]].q));
    Eigen::JacobiSVD<Eigen::Matrix<double, 5, 6>> svd =
        JacobiSvd<Eigen::Matrix<double, 5, 6>>(a, Eigen::ComputeFullV);
    const Eigen::Matrix<double, 6, 1> k6 = svd.matrixV().col(5);
    const Eigen::Matrix3d c = t.transpose() * ConicMatrix(k6) * t;
    const auto e = EllipseFromConic(c);
    if (!e || !EllipseSizeOk(*e, o)) continue;
    const auto w = ConeFromConic(e->Conic(), camera, nullptr);
    if (!w) continue;
    double cost = 0.0;
    int inliers = 0;
    for (int i : valid) {
      const double r = ConeResidual(*w, pts[i], fx, fy);
      const double r2 = std::isfinite(r) ? r * r : thr * thr;
      if (r2 <= thr * thr) ++inliers;
      cost += std::min(r2, thr * thr);
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_inliers = inliers;
      best = w;
      // Adaptive stop: enough samples for 99.9 % confidence of one
      // all-inlier sample at the best inlier share so far.
      const double eps = double(inliers) / valid.size();
      const double p5 = std::min(std::pow(eps, 5), 1.0 - 1e-12);
      if (p5 > 0.0) {
        const double needed = std::log(1.0 - 0.999) / std::log1p(-p5);
        if (needed < o.ransac_iterations) {
          max_iterations =
              std::max(it + 1, static_cast<int>(std::ceil(needed)));
        }
      }
    }
  }
  if (!best) {
    *why =
        "no 5-point conic of the edge points is an ellipse of a sphere's size";
    return std::nullopt;
  }
  if (best_inliers < 6) {
    *why = "RANSAC found no sphere outline supported by the edge points";
    return std::nullopt;
  }
  // Least squares on the inliers, re-selecting them a few times.
  Eigen::Vector3d w = *best;
  for (int round = 0; round < 3; ++round) {
    std::vector<int> idx;
    for (int i : valid) {
      if (std::abs(ConeResidual(w, pts[i], fx, fy)) <= thr) idx.push_back(i);
    }
    const auto refined = RefineCone(pts, idx, camera, w, nullptr, nullptr);
    if (!refined) break;
    w = *refined;
  }
  return w;
}

// --- Image cues and candidates ----------------------------------------------

struct CircleCandidate {
  int cue = 0;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0.0;
  double score = 0.0;
};

cv::Mat ToBgr(const cv::Mat& image) {
  if (image.type() == CV_8UC3) return image;
  cv::Mat bgr;
  cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

// Chain points per unit length of an 8-connected contour of a circle.
constexpr double kChainDensity = 0.9003;

// The circle through three points; false when they are (nearly) collinear.
bool CircleThrough3Points(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                          const Eigen::Vector2d& c, Eigen::Vector2d* centre) {
  const double d = 2.0 * (a.x() * (b.y() - c.y()) + b.x() * (c.y() - a.y()) +
                          c.x() * (a.y() - b.y()));
  if (std::abs(d) < 1e-9) return false;
  const double a2 = a.squaredNorm(), b2 = b.squaredNorm(), c2 = c.squaredNorm();
  *centre = Eigen::Vector2d(
      (a2 * (b.y() - c.y()) + b2 * (c.y() - a.y()) + c2 * (a.y() - b.y())) / d,
      (a2 * (c.x() - b.x()) + b2 * (a.x() - c.x()) + c2 * (b.x() - a.x())) / d);
  return true;
}

// A circle on a contour chain and how many chain points lie on it.
struct ChainCircle {
  int count = 0;  // 0: none found
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0.0;
};

// RANSAC over 3-point circles of a sphere's size: the circle with the
// most chain points within contour_tolerance_px.
ChainCircle RansacCircleOnChain(const std::vector<Eigen::Vector2d>& pts,
                                const SphereImageOptions& o,
                                std::mt19937_64* rng) {
  const size_t m = pts.size();
  std::uniform_int_distribution<size_t> pick(0, m - 1);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  ChainCircle best;
  const int iterations = 300;
  for (int it = 0; it < iterations; ++it) {
    // Half the samples are global, half local: three points spread over
    // 10 to 45 % of the chain length of a circle of a random radius in
    // [min, max] (log-uniform), so that a sphere's arc on a long contour
    // (a region merged with the background) is sampled often enough.
    size_t ia = pick(*rng), ib, ic;
    if (it % 2 == 0) {
      ib = pick(*rng);
      ic = pick(*rng);
    } else {
      const double rho =
          o.min_radius_px *
          std::pow(o.max_radius_px / o.min_radius_px, unit(*rng));
      const double span =
          kChainDensity * 2 * kPi * rho * (0.1 + 0.35 * unit(*rng));
      const size_t step = std::max<size_t>(
          1, std::min<size_t>(m / 3, static_cast<size_t>(span / 2)));
      ib = (ia + step) % m;
      ic = (ia + 2 * step) % m;
    }
    // Contour points are ordered along the chain only before the first
    // circle removes its inliers; afterwards local sampling is still
    // valid within each remaining run.
    const Eigen::Vector2d a = pts[ia], b = pts[ib], c = pts[ic];
    Eigen::Vector2d centre;
    if (!CircleThrough3Points(a, b, c, &centre)) continue;
    const double r = (a - centre).norm();
    if (r < 0.7 * o.min_radius_px || r > 1.3 * o.max_radius_px) continue;
    int count = 0;
    for (const auto& p : pts) {
      if (std::abs((p - centre).norm() - r) <= o.contour_tolerance_px) ++count;
    }
    if (count > best.count) {
      best.count = count;
      best.centre = centre;
      best.radius = r;
    }
  }
  return best;
}

// The mask's pixels inside the disc over the disc's area (at least 1).
double DiscFill(const cv::Mat& mask, const Eigen::Vector2d& centre,
                double radius) {
  const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - radius)));
  const int x1 =
      std::min(mask.cols - 1, static_cast<int>(std::ceil(centre.x() + radius)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - radius)));
  const int y1 =
      std::min(mask.rows - 1, static_cast<int>(std::ceil(centre.y() + radius)));
  long set = 0;
  for (int y = y0; y <= y1; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    for (int x = x0; x <= x1; ++x) {
      if ((Eigen::Vector2d(x, y) - centre).squaredNorm() > radius * radius)
        continue;
      if (row[x]) ++set;
    }
  }
  const double disc_area = kPi * radius * radius;
  return set / std::max(disc_area, 1.0);
}

// Circles on a contour, best first: the best RANSAC circle becomes a
// candidate when its arc and the mask's fill of its disc are large
// enough; its points are removed and the rest searched again, up to
// max_circles_per_region times.
void CirclesOnContour(const std::vector<cv::Point>& contour,
                      const cv::Mat& mask, int cue, const SphereImageOptions& o,
                      std::mt19937_64* rng, std::vector<CircleCandidate>* out) {
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(contour.size());
  for (const cv::Point& p : contour) pts.emplace_back(p.x, p.y);
  for (int circle = 0; circle < o.max_circles_per_region; ++circle) {
    const double min_points =
        o.min_arc_fraction * kChainDensity * 2 * kPi * o.min_radius_px;
    if (pts.size() < 3 || pts.size() < min_points) return;
    const ChainCircle best = RansacCircleOnChain(pts, o, rng);
    if (best.count == 0) return;
    const double arc = best.count / (kChainDensity * 2 * kPi * best.radius);
    if (arc < o.min_arc_fraction) return;
    const double fill = DiscFill(mask, best.centre, best.radius);
    std::vector<Eigen::Vector2d> rest;
    for (const auto& p : pts) {
      if (std::abs((p - best.centre).norm() - best.radius) >
          o.contour_tolerance_px)
        rest.push_back(p);
    }
    if (fill >= o.min_fill && best.radius >= o.min_radius_px * 0.7 &&
        best.radius <= o.max_radius_px * 1.3) {
      CircleCandidate cand;
      cand.cue = cue;
      cand.centre = best.centre;
      cand.radius = best.radius;
      cand.score = std::min(arc, 1.0) * std::min(fill, 1.0);
      out->push_back(cand);
    }
    pts = std::move(rest);
  }
}

std::vector<CircleCandidate> FindCandidates(const cv::Mat& bgr,
                                            const SphereImageOptions& o) {
  std::vector<CircleCandidate> all;
  std::mt19937_64 rng(o.seed ^ 0x9e3779b97f4a7c15ULL);
  for (int ci = 0; ci < static_cast<int>(o.cues.size()); ++ci) {
    cv::Mat mask = SphereCueMask(bgr, o.cues[ci], o.max_radius_px);
    if (o.mask_open_px > 0) {
      const int s = 2 * o.mask_open_px + 1;
      cv::morphologyEx(mask, mask, cv::MORPH_OPEN,
                       cv::getStructuringElement(cv::MORPH_ELLIPSE, {s, s}));
    }
    if (o.mask_close_px > 0) {
      const int s = 2 * o.mask_close_px + 1;
      cv::morphologyEx(mask, mask, cv::MORPH_CLOSE,
                       cv::getStructuringElement(cv::MORPH_ELLIPSE, {s, s}));
    }
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL,
                     cv::CHAIN_APPROX_NONE);
    for (const auto& contour : contours) {
      const cv::Rect box = cv::boundingRect(contour);
      if (std::max(box.width, box.height) < o.min_radius_px) continue;
      CirclesOnContour(contour, mask, ci, o, &rng, &all);
    }
  }
  // Best first; a candidate whose centre lies within half the larger radius
  // of a better one is the same sphere.
  std::stable_sort(all.begin(), all.end(),
                   [](const CircleCandidate& a, const CircleCandidate& b) {
                     return a.score > b.score;
                   });
  std::vector<CircleCandidate> kept;
  for (const CircleCandidate& c : all) {
    bool dup = false;
    for (const CircleCandidate& k : kept) {
      if ((c.centre - k.centre).norm() < 0.5 * std::max(c.radius, k.radius)) {
        dup = true;
        break;
      }
    }
    if (!dup) kept.push_back(c);
    if (static_cast<int>(kept.size()) >= o.max_candidates) break;
  }
  return kept;
}

// --- Edge points
// ---------------------------------------------------------------

// Gaussian-derivative gradients of each channel (float) over a region of
// the image, and with `smoothed` the channels blurred by the same Gaussian
// (what unmixing samples); `origin` is the region's top-left pixel.
struct Gradients {
  std::vector<cv::Mat> gx, gy;    // CV_32F, one per channel
  std::vector<cv::Mat> smoothed;  // the channels blurred alike, CV_32F
  int cols = 0, rows = 0;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();
};

Gradients ComputeGradients(const cv::Mat& image, const cv::Rect& region,
                           double sigma, bool colour, bool smoothed) {
  const int half = std::max(1, static_cast<int>(std::ceil(4.0 * sigma)));
  // Filter a margin beyond the region so its border pixels are exact.
  const cv::Rect padded =
      cv::Rect(region.x - half, region.y - half, region.width + 2 * half,
               region.height + 2 * half) &
      cv::Rect(0, 0, image.cols, image.rows);
  cv::Mat src;
  if (colour && image.channels() == 3) {
    image(padded).convertTo(src, CV_32FC3);
  } else {
    cv::Mat grey;
    if (image.channels() == 3) {
      cv::cvtColor(image(padded), grey, cv::COLOR_BGR2GRAY);
    } else {
      grey = image(padded);
    }
    grey.convertTo(src, CV_32F);
  }
  std::vector<cv::Mat> ch;
  cv::split(src, ch);
  cv::Mat smooth(1, 2 * half + 1, CV_32F), deriv(1, 2 * half + 1, CV_32F);
  double sum = 0.0, moment = 0.0;
  for (int i = -half; i <= half; ++i) {
    const double g = std::exp(-0.5 * i * i / (sigma * sigma));
    smooth.at<float>(i + half) = static_cast<float>(g);
    sum += g;
    moment += i * i * g;
  }
  for (int i = -half; i <= half; ++i) {
    const double g = smooth.at<float>(i + half);
    // Correlation kernel: sum_i k(i) f(x + i) = f'(x) for a ramp.
    deriv.at<float>(i + half) = static_cast<float>(i * g / moment);
    smooth.at<float>(i + half) = static_cast<float>(g / sum);
  }
  Gradients out;
  out.cols = padded.width;
  out.rows = padded.height;
  out.origin = Eigen::Vector2d(padded.x, padded.y);
  for (const cv::Mat& c : ch) {
    cv::Mat gx, gy;
    cv::sepFilter2D(c, gx, CV_32F, deriv, smooth.t(), cv::Point(-1, -1), 0,
                    cv::BORDER_REPLICATE);
    cv::sepFilter2D(c, gy, CV_32F, smooth, deriv.t(), cv::Point(-1, -1), 0,
                    cv::BORDER_REPLICATE);
    out.gx.push_back(gx);
    out.gy.push_back(gy);
    if (!smoothed) continue;
    cv::Mat sm;
    cv::sepFilter2D(c, sm, CV_32F, smooth, smooth.t(), cv::Point(-1, -1), 0,
                    cv::BORDER_REPLICATE);
    out.smoothed.push_back(sm);
  }
  return out;
}

// The cell of the gradient region holding a sub-pixel point: its top-left
// pixel (x, y) and the fractions (a, b) towards the next; false outside.
struct RegionCell {
  int x = 0, y = 0;
  double a = 0.0, b = 0.0;
  bool Set(const Gradients& g, const Eigen::Vector2d& p) {
    const double u = p.x() - g.origin.x(), v = p.y() - g.origin.y();
    if (!(u >= 0.0 && v >= 0.0 && u < g.cols - 1 && v < g.rows - 1))
      return false;
    x = static_cast<int>(u);
    y = static_cast<int>(v);
    a = u - x;
    b = v - y;
    return true;
  }
  // Bilinear interpolation of a CV_32F map of the region at the point.
  double Of(const cv::Mat& m) const {
    const float* r0 = m.ptr<float>(y);
    const float* r1 = m.ptr<float>(y + 1);
    return (1 - b) * ((1 - a) * r0[x] + a * r0[x + 1]) +
           b * ((1 - a) * r1[x] + a * r1[x + 1]);
  }
};

// The smoothed channels at a sub-pixel point, bilinear; false outside the
// gradient region or when it has no smoothed colour channels.
bool SmoothedColour(const Gradients& g, const Eigen::Vector2d& p,
                    Eigen::Vector3d* out) {
  RegionCell cell;
  if (g.smoothed.size() != 3 || !cell.Set(g, p)) return false;
  for (int c = 0; c < 3; ++c) (*out)[c] = cell.Of(g.smoothed[c]);
  return true;
}

// Directional derivative magnitude over the channels at a sub-pixel point,
// bilinear; false outside the image.
bool DirectionalStrength(const Gradients& g, const Eigen::Vector2d& p,
                         const Eigen::Vector2d& dir, double* strength) {
  RegionCell cell;
  if (!cell.Set(g, p)) return false;
  double s2 = 0.0;
  for (size_t c = 0; c < g.gx.size(); ++c) {
    const double d = cell.Of(g.gx[c]) * dir.x() + cell.Of(g.gy[c]) * dir.y();
    s2 += d * d;
  }
  *strength = std::sqrt(s2);
  return true;
}

// Signed directional derivative of each channel at a sub-pixel point,
// bilinear; false outside the gradient region.
bool DirectionalDerivatives(const Gradients& g, const Eigen::Vector2d& p,
                            const Eigen::Vector2d& dir,
                            std::vector<double>* out) {
  RegionCell cell;
  if (!cell.Set(g, p)) return false;
  out->resize(g.gx.size());
  for (size_t c = 0; c < g.gx.size(); ++c) {
    (*out)[c] = cell.Of(g.gx[c]) * dir.x() + cell.Of(g.gy[c]) * dir.y();
  }
  return true;
}

double StandardNormalCdf(double x) {
  return 0.5 * std::erfc(-x / std::sqrt(2.0));
}

// The shift x* of the blurred gradient's maximum from the true edge at
// `edge` along `dir` (outward), for an edge of jump J between two linear
// ramps of slopes s_in, s_out (per channel). The smoothed derivative along
// the ray is f(x) = s_in Phi(-x/S) + s_out Phi(x/S) + J phi(x/S) / S (S the
// total blur), so f(-a), f(a) and the integral of f over [-a, a] give
// s_in, s_out and J by a 3x3 solve per channel; then the maximum of
// sum_c f_c^2 lies at x* = S^2 sum_c J_c (s_out - s_in) / sum_c J_c^2.
std::optional<double> ShadingShift(const Gradients& g,
                                   const Eigen::Vector2d& edge,
                                   const Eigen::Vector2d& dir,
                                   double total_sigma, double step,
                                   double max_shift, double min_strength) {
  const double a = 3.0 * total_sigma;
  std::vector<double> fm, fp, f;
  if (!DirectionalDerivatives(g, edge - a * dir, dir, &fm) ||
      !DirectionalDerivatives(g, edge + a * dir, dir, &fp)) {
    return 0.0;
  }
  const int n = std::max(2, static_cast<int>(std::ceil(2.0 * a / step)));
  const double h = 2.0 * a / n;
  std::vector<double> integral(fm.size(), 0.0);
  std::vector<double> strength(n + 1, 0.0);
  for (int i = 0; i <= n; ++i) {
    if (!DirectionalDerivatives(g, edge + (-a + i * h) * dir, dir, &f)) {
      return 0.0;
    }
    const double wgt = (i == 0 || i == n) ? 0.5 * h : h;
    for (size_t c = 0; c < f.size(); ++c) {
      integral[c] += wgt * f[c];
      strength[i] += f[c] * f[c];
    }
    strength[i] = std::sqrt(strength[i]);
  }
  // Another edge within the window (a local maximum of the strength of at
  // least min_strength more than a blur sigma from this one): the model of
  // one jump between two ramps does not hold, and its shift would follow
  // the other edge (a ball's limb 3 px from its shadow's edge); the point
  // is dropped.
  for (int i = 1; i < n; ++i) {
    const double from_edge = std::abs(-a + i * h);
    if (from_edge > total_sigma && strength[i] >= min_strength &&
        strength[i] >= strength[i - 1] && strength[i] > strength[i + 1]) {
      return std::nullopt;
    }
  }
  const double big = StandardNormalCdf(3.0), small = 1.0 - big;
  const double tail = std::exp(-4.5) / std::sqrt(2.0 * kPi) / total_sigma;
  Eigen::Matrix3d m;
  m << big, small, tail,  //
      small, big, tail,   //
      a, a, 1.0 - 2.0 * small;
  const Eigen::Matrix3d m_inv = m.inverse();
  double num = 0.0, den = 0.0;
  for (size_t c = 0; c < fm.size(); ++c) {
    const Eigen::Vector3d x =
        m_inv * Eigen::Vector3d(fm[c], fp[c], integral[c]);
    num += x[2] * (x[1] - x[0]);
    den += x[2] * x[2];
  }
  if (!(den > 0.0)) return 0.0;
  return std::clamp(total_sigma * total_sigma * num / den, -max_shift,
                    max_shift);
}

// Whether a hue (degrees) lies in the cue's hue box (which wraps through 0
// when hue_min_deg > hue_max_deg).
bool HueInCue(const SphereCue& cue, double deg) {
  return cue.hue_min_deg <= cue.hue_max_deg
             ? deg >= cue.hue_min_deg && deg <= cue.hue_max_deg
             : deg >= cue.hue_min_deg || deg <= cue.hue_max_deg;
}

// Whether a colour (B, G, R, any scale) has the cue's chromaticity: its hue
// and saturation inside the cue's boxes (OpenCV's HSV: S = (V - min) / V),
// whatever its value, so that a shaded part of the ball still counts.
bool ChromaInCue(const SphereCue& cue, const Eigen::Vector3d& bgr) {
  const double v = bgr.maxCoeff(), lo = bgr.minCoeff();
  if (!(v > 0.0)) return false;
  const double sat = (v - lo) / v;
  if (sat < cue.saturation_min || sat > cue.saturation_max) return false;
  if (cue.hue_min_deg <= 0.0 && cue.hue_max_deg >= 360.0) return true;
  if (!(v > lo)) return false;  // grey: no hue
  const double b = bgr[0], g = bgr[1], r = bgr[2];
  double hue;
  if (v == r) {
    hue = 60.0 * (g - b) / (v - lo);
  } else if (v == g) {
    hue = 120.0 + 60.0 * (b - r) / (v - lo);
  } else {
    hue = 240.0 + 60.0 * (r - g) / (v - lo);
  }
  if (hue < 0.0) hue += 360.0;
  return HueInCue(cue, hue);
}

// Whether a cue can tell the ball from its surroundings by colour alone.
bool CueHasChroma(const SphereCue& cue) {
  return cue.saturation_min > 0.0 || cue.saturation_max < 1.0 ||
         cue.hue_min_deg > 0.0 || cue.hue_max_deg < 360.0;
}

// The outline along origin + s dir by unmixing (edge_unmixing): each
// smoothed colour c(s) = alpha a + beta b, a the mean colour over
// [-(gap + span), -gap] inside the peak at s = along, b over [gap, gap +
// span] outside; beta is then the blurred share of the background,
// whatever the ball's shading (which scales a), and the outline is where
// beta crosses half its value just outside. nullopt when a and b are too
// close in chromaticity to unmix (the sine of their angle below min_sin),
// a has not the cue's chromaticity or b has (the colour test), or there is
// no crossing near the peak.
std::optional<double> UnmixedEdgeAlongLine(const Gradients& g,
                                           const Eigen::Vector2d& origin,
                                           const Eigen::Vector2d& dir,
                                           double along, double sigma,
                                           double min_sin,
                                           const SphereCue& cue) {
  const double gap = 2.0 * sigma + 0.5, span = 2.0, step = 0.25;
  auto mean = [&](double s0, double s1, Eigen::Vector3d* m) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), c;
    int n = 0;
    for (double s = s0; s <= s1 + 1e-9; s += step, ++n) {
      if (!SmoothedColour(g, origin + (along + s) * dir, &c)) return false;
      sum += c;
    }
    *m = sum / n;
    return true;
  };
  Eigen::Vector3d a, b;
  if (!mean(-gap - span, -gap, &a) || !mean(gap, gap + span, &b) ||
      !ChromaInCue(cue, a) || ChromaInCue(cue, b)) {
    return std::nullopt;
  }
  const double sin_ab = a.normalized().cross(b.normalized()).norm();
  if (!(sin_ab >= min_sin)) return std::nullopt;
  Eigen::Matrix<double, 3, 2> m;
  m << a, b;
  const Eigen::Matrix2d normal = m.transpose() * m;
  const Eigen::Matrix2d normal_inv = normal.inverse();
  auto beta = [&](double s, double* out) {
    Eigen::Vector3d c;
    if (!SmoothedColour(g, origin + (along + s) * dir, &c)) return false;
    *out = (normal_inv * (m.transpose() * c))(1);
    return true;
  };
  double near_out;
  if (!beta(gap, &near_out)) return std::nullopt;
  if (!(near_out > 0.5)) return std::nullopt;
  const double half = 0.5 * near_out;
  // The crossing nearest the peak, searched outward and inward.
  double best = std::numeric_limits<double>::infinity();
  double prev_s = -gap, prev;
  if (!beta(prev_s, &prev)) return std::nullopt;
  for (double s = -gap + step; s <= gap + 1e-9; s += step) {
    double cur;
    if (!beta(s, &cur)) return std::nullopt;
    if (prev < half && cur >= half) {
      const double x = prev_s + step * (half - prev) / (cur - prev);
      if (std::abs(x) < std::abs(best)) best = x;
    }
    prev = cur;
    prev_s = s;
  }
  if (!std::isfinite(best)) return std::nullopt;
  return along + best;
}

// The colour test of an edge point (SphereImageOptions::edge_colour_check):
// the image's mean colour over [gap, gap + span] px inside the point along
// the ray has the cue's chromaticity and the mean over the same span
// outside has not. Off (Accepts() always true) without a cue.
struct EdgeColourTest {
  const cv::Mat* bgr = nullptr;  // the whole image, CV_8UC3
  const SphereCue* cue = nullptr;
  double gap_px = 1.0, span_px = 2.0, step_px = 0.5;
  // Whether the point is then placed by unmixing (UnmixedEdgeAlongLine)
  // instead of the gradient's peak and the shading correction, and the
  // least sine of the angle between the two colours it unmixes.
  bool unmix = false;
  double unmix_min_sin = 0.05;
  double blur_sigma_px = 1.0;  // the total blur (TotalBlurSq)

  bool On() const { return bgr != nullptr && cue != nullptr; }
  // The mean colour over origin + s dir, s in [s0, s1]; false off the image.
  bool MeanColour(const Eigen::Vector2d& origin, const Eigen::Vector2d& dir,
                  double s0, double s1, Eigen::Vector3d* mean) const {
    const int n = std::max(2, static_cast<int>(std::ceil((s1 - s0) / step_px)));
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector2d p = origin + (s0 + (s1 - s0) * i / n) * dir;
      const int x = static_cast<int>(std::floor(p.x()));
      const int y = static_cast<int>(std::floor(p.y()));
      if (x < 0 || y < 0 || x + 1 >= bgr->cols || y + 1 >= bgr->rows)
        return false;
      const double a = p.x() - x, b = p.y() - y;
      const cv::Vec3b* r0 = bgr->ptr<cv::Vec3b>(y);
      const cv::Vec3b* r1 = bgr->ptr<cv::Vec3b>(y + 1);
      for (int c = 0; c < 3; ++c) {
        sum[c] += (1 - b) * ((1 - a) * r0[x][c] + a * r0[x + 1][c]) +
                  b * ((1 - a) * r1[x][c] + a * r1[x + 1][c]);
      }
    }
    *mean = sum / (n + 1);
    return true;
  }
  bool Accepts(const Eigen::Vector2d& edge, const Eigen::Vector2d& dir) const {
    if (!On()) return true;
    Eigen::Vector3d inside, outside;
    if (!MeanColour(edge, dir, -gap_px - span_px, -gap_px, &inside) ||
        !MeanColour(edge, dir, gap_px, gap_px + span_px, &outside)) {
      return false;
    }
    return ChromaInCue(*cue, inside) && !ChromaInCue(*cue, outside);
  }
  // Where the edge at the peak `along` lies when it passes the colour
  // test: the peak, or unmixed about it (unmix); nullopt when the test or
  // the unmixing fails.
  std::optional<double> Place(const Gradients& g, const Eigen::Vector2d& origin,
                              const Eigen::Vector2d& dir, double along) const {
    if (!Accepts(origin + along * dir, dir)) return std::nullopt;
    if (!unmix) return along;
    return UnmixedEdgeAlongLine(g, origin, dir, along, blur_sigma_px,
                                unmix_min_sin, *cue);
  }
};

// The edge along origin + s dir, s in [s0, s1]: the sub-sample maximum of
// the directional gradient strength; nullopt when the peak is at an end of
// the band, weaker than min_strength, or the band leaves the image. With
// the colour test on, the strongest local maximum of at least min_strength
// that passes it (a shading edge inside the ball, or a shadow's edge
// beside it, does not), placed by unmixing when that is on
// (EdgeColourTest::Place); nullopt when none does.
std::optional<double> EdgeAlongLine(const Gradients& g,
                                    const Eigen::Vector2d& origin,
                                    const Eigen::Vector2d& dir, double s0,
                                    double s1, double step, double min_strength,
                                    const EdgeColourTest& colour) {
  const int total = static_cast<int>(std::floor((s1 - s0) / step)) + 1;
  // The band is cut where it leaves the gradient region (the image): the
  // samples up to there are searched, a peak at the cut is refused below.
  std::vector<double> e;
  e.reserve(total);
  for (int i = 0; i < total; ++i) {
    double strength;
    if (!DirectionalStrength(g, origin + (s0 + i * step) * dir, dir, &strength))
      break;
    e.push_back(strength);
  }
  const int n = static_cast<int>(e.size());
  if (n < 3) return std::nullopt;
  auto refined = [&](int k) {
    const double denom = e[k - 1] - 2.0 * e[k] + e[k + 1];
    const double delta =
        denom < 0.0 ? std::clamp(0.5 * (e[k - 1] - e[k + 1]) / denom, -0.5, 0.5)
                    : 0.0;
    return s0 + (k + delta) * step;
  };
  if (!colour.On()) {
    const int k =
        static_cast<int>(std::max_element(e.begin(), e.end()) - e.begin());
    if (k == 0 || k == n - 1 || e[k] < min_strength) return std::nullopt;
    return refined(k);
  }
  std::vector<int> peaks;
  for (int k = 1; k + 1 < n; ++k) {
    if (e[k] >= min_strength && e[k] >= e[k - 1] && e[k] > e[k + 1]) {
      peaks.push_back(k);
    }
  }
  std::sort(peaks.begin(), peaks.end(),
            [&](int a, int b) { return e[a] > e[b]; });
  for (int k : peaks) {
    const std::optional<double> placed =
        colour.Place(g, origin, dir, refined(k));
    if (placed) return placed;
  }
  return std::nullopt;
}

int RayCount(double radius_px, const SphereImageOptions& o) {
  const int n =
      static_cast<int>(std::lround(2 * kPi * radius_px / o.ray_spacing_px));
  return std::clamp(n, o.min_rays, o.max_rays);
}

double TotalBlurSq(const SphereImageOptions& o) {
  return o.edge_smoothing_sigma_px * o.edge_smoothing_sigma_px +
         o.optics_blur_sigma_px * o.optics_blur_sigma_px + 1.0 / 12;
}

double CurvatureShift(double radius_px, const SphereImageOptions& o) {
  if (!o.curvature_correction || !(radius_px > 0.0)) return 0.0;
  return TotalBlurSq(o) / (2.0 * radius_px);
}

// The edge point at `along` on origin + s dir: as placed by unmixing
// (colour.unmix), else the peak with the shading correction; then the
// curvature correction. nullopt when the shading correction finds another
// edge in its window.
std::optional<Eigen::Vector2d> CorrectedEdge(
    const Gradients& g, const Eigen::Vector2d& origin,
    const Eigen::Vector2d& dir, double along, double curvature_shift,
    const SphereImageOptions& o, const EdgeColourTest& colour) {
  if (colour.unmix) {  // placed by EdgeAlongLine already
    return Eigen::Vector2d(origin + (along + curvature_shift) * dir);
  }
  Eigen::Vector2d p = origin + along * dir;
  if (o.shading_correction) {
    const std::optional<double> shift = ShadingShift(
        g, p, dir, std::sqrt(TotalBlurSq(o)), o.edge_sample_step_px,
        o.max_shading_shift_px, o.min_edge_strength);
    if (!shift) return std::nullopt;
    p -= *shift * dir;
  }
  return Eigen::Vector2d(p + curvature_shift * dir);
}

std::vector<Eigen::Vector2d> EdgesFromCentre(const Gradients& g,
                                             const Eigen::Vector2d& centre,
                                             double radius,
                                             const SphereImageOptions& o,
                                             const EdgeColourTest& colour) {
  const int n = RayCount(radius, o);
  const double band =
      std::max(o.edge_search_fraction * radius, o.edge_refine_band_px);
  const double shift = CurvatureShift(radius, o);
  std::vector<Eigen::Vector2d> out;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * kPi * k / n;
    const Eigen::Vector2d dir(std::cos(a), std::sin(a));
    const auto s = EdgeAlongLine(g, centre, dir, std::max(0.5, radius - band),
                                 radius + band, o.edge_sample_step_px,
                                 o.min_edge_strength, colour);
    if (!s) continue;
    const auto p = CorrectedEdge(g, centre, dir, *s, shift, o, colour);
    if (p) out.push_back(*p);
  }
  return out;
}

std::vector<Eigen::Vector2d> EdgesAlongOutline(const Gradients& g,
                                               const CameraIntrinsics& camera,
                                               const SphereImageFit& fit,
                                               const SphereImageOptions& o,
                                               const EdgeColourTest& colour) {
  const double radius_px =
      std::tan(fit.half_angle_rad) * std::sqrt(camera.fx() * camera.fy());
  const int n = RayCount(radius_px, o);
  const std::vector<Eigen::Vector2d> outline =
      SphereOutlinePx(camera, fit.w, n);
  const double shift = CurvatureShift(radius_px, o);
  std::vector<Eigen::Vector2d> out;
  const int m = static_cast<int>(outline.size());
  if (m < 3) return out;
  for (int k = 0; k < m; ++k) {
    const Eigen::Vector2d t = outline[(k + 1) % m] - outline[(k + m - 1) % m];
    if (!(t.norm() > 0.0)) continue;
    Eigen::Vector2d nrm(t.y(), -t.x());
    nrm.normalize();
    if ((outline[k] - fit.centre_px).dot(nrm) < 0.0) nrm = -nrm;
    const auto s = EdgeAlongLine(g, outline[k], nrm, -o.edge_refine_band_px,
                                 o.edge_refine_band_px, o.edge_sample_step_px,
                                 o.min_edge_strength, colour);
    if (!s) continue;
    const auto p = CorrectedEdge(g, outline[k], nrm, *s, shift, o, colour);
    if (p) out.push_back(*p);
  }
  return out;
}

// Cross with sub-pixel centre (4 fractional bits).
constexpr int kShift = 4;
cv::Point Fixed(const Eigen::Vector2d& p) {
  return cv::Point(static_cast<int>(std::lround(p.x() * (1 << kShift))),
                   static_cast<int>(std::lround(p.y() * (1 << kShift))));
}
void DrawCross(cv::Mat* img, const Eigen::Vector2d& p, int size,
               const cv::Scalar& colour, int thickness, bool diagonal) {
  const double h = 0.5 * size;
  const Eigen::Vector2d a =
      diagonal ? Eigen::Vector2d(h, h) : Eigen::Vector2d(h, 0);
  const Eigen::Vector2d b =
      diagonal ? Eigen::Vector2d(h, -h) : Eigen::Vector2d(0, h);
  cv::line(*img, Fixed(p - a), Fixed(p + a), colour, thickness, cv::LINE_AA,
           kShift);
  cv::line(*img, Fixed(p - b), Fixed(p + b), colour, thickness, cv::LINE_AA,
           kShift);
}

}  // namespace

// --- Public
// ---------------------------------------------------------------------

bool SphereCue::Check(std::string* why) const {
  if (!(std::isfinite(hue_min_deg) && hue_min_deg >= 0.0 &&
        hue_min_deg <= 360.0))
    return Fail(why, "cue '" + name + "': hue_min_deg must lie in [0, 360]");
  if (!(std::isfinite(hue_max_deg) && hue_max_deg >= 0.0 &&
        hue_max_deg <= 360.0))
    return Fail(why, "cue '" + name + "': hue_max_deg must lie in [0, 360]");
  if (!InUnit(saturation_min) || !InUnit(saturation_max) ||
      saturation_min > saturation_max)
    return Fail(why, "cue '" + name +
                         "': saturation_min <= saturation_max, both in [0, 1]");
  if (!InUnit(value_min) || !InUnit(value_max) || value_min > value_max)
    return Fail(why,
                "cue '" + name + "': value_min <= value_max, both in [0, 1]");
  if (contrast_polarity < -1 || contrast_polarity > 1)
    return Fail(why,
                "cue '" + name + "': contrast_polarity must be -1, 0 or 1");
  if (!InUnit(min_contrast))
    return Fail(why, "cue '" + name + "': min_contrast must lie in [0, 1]");
  if (contrast_window_px < 0)
    return Fail(why, "cue '" + name + "': contrast_window_px must be >= 0");
  if (!(std::isfinite(blur_sigma_px) && blur_sigma_px >= 0.0 &&
        blur_sigma_px <= 10.0))
    return Fail(why, "cue '" + name + "': blur_sigma_px must lie in [0, 10]");
  return true;
}

std::vector<SphereCue> PingPongBallCues() {
  SphereCue orange;
  orange.name = "orange";
  orange.hue_min_deg = 10.0;
  orange.hue_max_deg = 45.0;
  orange.saturation_min = 0.75;
  orange.value_min = 0.15;
  orange.blur_sigma_px = 1.5;
  SphereCue white;
  white.name = "white";
  white.saturation_max = 0.07;
  white.value_min = 0.2;
  white.blur_sigma_px = 1.5;
  return {orange, white};
}

const char* SphereEdgeModelName(SphereEdgeModel model) {
  switch (model) {
    case SphereEdgeModel::kUnmixed:
      return "unmixed";
    case SphereEdgeModel::kColourChecked:
      return "colour-checked";
    case SphereEdgeModel::kGreyColourChecked:
      return "grey-colour-checked";
    case SphereEdgeModel::kIntensity:
      break;
  }
  return "intensity";
}

SphereImageOptions PingPongBallOptions(double radius_m) {
  SphereImageOptions o;
  o.cues = PingPongBallCues();
  // Linear light (the lab without camera realism) or a camera's sRGB-like
  // output (docs/sphere-detection-image.md, "Camera realism").
  o.image_gammas = {1.0, 2.2};
  o.radius_m = radius_m;
  o.min_radius_px = 4.0;
  o.max_radius_px = 60.0;
  o.centre_floor_sigma_px = 0.03;
  return o;
}

bool SphereImageOptions::Check(std::string* why) const {
  if (cues.empty()) return Fail(why, "cues: at least one cue");
  if (image_gammas.empty()) return Fail(why, "image_gammas: at least one");
  if (!(coarse_chroma_ratio >= 0.0 && coarse_chroma_ratio <= 1.0))
    return Fail(why, "coarse_chroma_ratio must lie in [0, 1]");
  for (double g : image_gammas) {
    if (!(std::isfinite(g) && g >= 0.2 && g <= 5.0))
      return Fail(why, "image_gammas must lie in [0.2, 5]");
  }
  for (const SphereCue& c : cues) {
    if (!c.Check(why)) return false;
  }
  if (!(min_radius_px >= 2.0 && max_radius_px >= min_radius_px &&
        std::isfinite(max_radius_px)))
    return Fail(why, "min_radius_px >= 2 and max_radius_px >= min_radius_px");
  if (!(std::isfinite(radius_m) && radius_m >= 0.0))
    return Fail(why, "radius_m must be >= 0 (0: unknown)");
  if (mask_open_px < 0 || mask_close_px < 0)
    return Fail(why, "mask_open_px and mask_close_px must be >= 0");
  if (!(contour_tolerance_px > 0.0))
    return Fail(why, "contour_tolerance_px must be > 0");
  if (!InUnit(min_arc_fraction) || !InUnit(min_fill))
    return Fail(why, "min_arc_fraction and min_fill must lie in [0, 1]");
  if (max_circles_per_region < 1 || max_candidates < 1)
    return Fail(why, "max_circles_per_region and max_candidates must be >= 1");
  if (!(edge_smoothing_sigma_px >= 0.5 && edge_smoothing_sigma_px <= 10.0))
    return Fail(why, "edge_smoothing_sigma_px must lie in [0.5, 10]");
  if (!(edge_sample_step_px > 0.0 && edge_sample_step_px <= 1.0))
    return Fail(why, "edge_sample_step_px must lie in (0, 1]");
  if (!(edge_search_fraction > 0.0 && edge_search_fraction < 1.0))
    return Fail(why, "edge_search_fraction must lie in (0, 1)");
  if (!(edge_refine_band_px >= 2.0 * edge_sample_step_px))
    return Fail(why, "edge_refine_band_px must be >= 2 edge_sample_step_px");
  if (refine_passes < 0) return Fail(why, "refine_passes must be >= 0");
  if (!(ray_spacing_px > 0.0)) return Fail(why, "ray_spacing_px must be > 0");
  if (min_rays < 8 || max_rays < min_rays)
    return Fail(why, "min_rays >= 8 and max_rays >= min_rays");
  if (!(min_edge_strength >= 0.0))
    return Fail(why, "min_edge_strength must be >= 0");
  if (!(optics_blur_sigma_px >= 0.0))
    return Fail(why, "optics_blur_sigma_px must be >= 0");
  if (!(edge_unmixing_min_sin > 0.0 && edge_unmixing_min_sin < 1.0))
    return Fail(why, "edge_unmixing_min_sin must lie in (0, 1)");
  if (!(edge_colour_gap_px >= 0.0 && edge_colour_span_px > 0.0 &&
        std::isfinite(edge_colour_gap_px + edge_colour_span_px)))
    return Fail(why,
                "edge_colour_gap_px must be >= 0 and edge_colour_span_px > 0");
  if (!(max_shading_shift_px >= 0.0))
    return Fail(why, "max_shading_shift_px must be >= 0");
  if (!(std::isfinite(centre_floor_sigma_px) && centre_floor_sigma_px >= 0.0))
    return Fail(why, "centre_floor_sigma_px must be >= 0");
  if (!(inlier_threshold_px > 0.0 && min_inlier_threshold_px > 0.0 &&
        min_inlier_threshold_px <= inlier_threshold_px))
    return Fail(why,
                "0 < min_inlier_threshold_px <= inlier_threshold_px required");
  if (!(inlier_k_sigma > 0.0)) return Fail(why, "inlier_k_sigma must be > 0");
  if (ransac_iterations < 1) return Fail(why, "ransac_iterations must be >= 1");
  if (min_inliers < 6) return Fail(why, "min_inliers must be >= 6");
  if (!InUnit(min_inlier_fraction) || !InUnit(min_arc_coverage))
    return Fail(why,
                "min_inlier_fraction and min_arc_coverage must lie in [0, 1]");
  if (!(max_rms_px > 0.0)) return Fail(why, "max_rms_px must be > 0");
  return true;
}

Eigen::Matrix3d Ellipse2d::Conic() const {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  const Eigen::Matrix2d m =
      r *
      Eigen::Vector2d(1.0 / (semi_major_px * semi_major_px),
                      1.0 / (semi_minor_px * semi_minor_px))
          .asDiagonal() *
      r.transpose();
  Eigen::Matrix3d out;
  out.topLeftCorner<2, 2>() = m;
  out.block<2, 1>(0, 2) = -m * centre_px;
  out.block<1, 2>(2, 0) = (-m * centre_px).transpose();
  out(2, 2) = centre_px.dot(m * centre_px) - 1.0;
  return out;
}

Eigen::Vector2d SphereImageFit::CentreSigmaPx() const {
  return centre_covariance_px2.diagonal().cwiseMax(0.0).cwiseSqrt();
}
Eigen::Vector3d SphereImageFit::CentreSigmaM() const {
  return centre_covariance_m2.diagonal().cwiseMax(0.0).cwiseSqrt();
}
Eigen::Vector3d SphereImageFit::CentreForRadius(double radius_m) const {
  return radius_m * w / std::sqrt(w.squaredNorm() - 1.0);
}

cv::Mat SphereCueMask(const cv::Mat& image, const SphereCue& cue,
                      double max_radius_px) {
  CHECK(image.type() == CV_8UC3 || image.type() == CV_8UC1)
      << "SphereCueMask: 8-bit BGR or grey image expected";
  std::string why;
  CHECK(cue.Check(&why)) << why;
  cv::Mat bgr = ToBgr(image);
  if (cue.blur_sigma_px > 0.0) {
    cv::Mat blurred;
    cv::GaussianBlur(bgr, blurred, cv::Size(), cue.blur_sigma_px,
                     cue.blur_sigma_px, cv::BORDER_REPLICATE);
    bgr = blurred;
  }
  // 8-bit HSV (OpenCV's _FULL range: H = hue * 256 / 360, S and V * 255);
  // the float conversion is ~50 times slower and the masks need no finer
  // steps.
  cv::Mat hsv;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV_FULL);
  std::vector<cv::Mat> ch;
  cv::split(hsv, ch);
  cv::Mat lut(1, 256, CV_8U);
  for (int h = 0; h < 256; ++h) {
    lut.at<uint8_t>(h) = HueInCue(cue, h * 360.0 / 256.0) ? 255 : 0;
  }
  cv::Mat mask, h_ok, s_ok, v_ok;
  cv::LUT(ch[0], lut, h_ok);
  cv::inRange(ch[1], std::ceil(cue.saturation_min * 255.0 - 1e-9),
              std::floor(cue.saturation_max * 255.0 + 1e-9), s_ok);
  cv::inRange(ch[2], std::ceil(cue.value_min * 255.0 - 1e-9),
              std::floor(cue.value_max * 255.0 + 1e-9), v_ok);
  mask = h_ok & s_ok & v_ok;
  if (cue.contrast_polarity != 0) {
    int window = cue.contrast_window_px > 0
                     ? cue.contrast_window_px
                     : static_cast<int>(std::lround(4.0 * max_radius_px));
    window = std::min({window, image.cols, image.rows});
    window = std::max(3, window | 1);
    cv::Mat v, mean;
    ch[2].convertTo(v, CV_32F, 1.0 / 255.0);
    cv::boxFilter(v, mean, CV_32F, cv::Size(window, window), cv::Point(-1, -1),
                  true, cv::BORDER_REFLECT);
    const cv::Mat diff =
        (v - mean) * static_cast<double>(cue.contrast_polarity);
    cv::Mat c_ok;
    cv::inRange(diff, cue.min_contrast, 1e9, c_ok);
    mask &= c_ok;
  }
  return mask;
}

double ChromaDetailRatio(const cv::Mat& image) {
  CHECK(image.type() == CV_8UC3 || image.type() == CV_8UC1)
      << "ChromaDetailRatio: 8-bit BGR or grey image expected";
  if (image.channels() != 3 || image.cols < 3 || image.rows < 3) return 1.0;
  cv::Mat bgr, ycrcb;
  image.convertTo(bgr, CV_32FC3);
  cv::cvtColor(bgr, ycrcb, cv::COLOR_BGR2YCrCb);
  double detail[3] = {0.0, 0.0, 0.0};
  for (int v = 1; v + 1 < ycrcb.rows; ++v) {
    const cv::Vec3f* up = ycrcb.ptr<cv::Vec3f>(v - 1);
    const cv::Vec3f* row = ycrcb.ptr<cv::Vec3f>(v);
    const cv::Vec3f* down = ycrcb.ptr<cv::Vec3f>(v + 1);
    for (int u = 1; u + 1 < ycrcb.cols; ++u) {
      for (int c = 0; c < 3; ++c) {
        detail[c] +=
            std::abs(row[u][c] - 0.5 * (row[u - 1][c] + row[u + 1][c]));
        detail[c] += std::abs(row[u][c] - 0.5 * (up[u][c] + down[u][c]));
      }
    }
  }
  const double chroma = 0.5 * (detail[1] + detail[2]);
  if (!(detail[0] > 0.0) || !(chroma > 0.0)) return 1.0;
  return chroma / detail[0];
}

SphereImageFit FitSphereImage(const std::vector<Eigen::Vector2d>& points_px,
                              const CameraIntrinsics& camera,
                              const SphereImageOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const std::vector<PreparedPoint> pts = PreparePoints(points_px, camera);
  const auto w = RansacCone(pts, camera, options, &why);
  if (!w) {
    SphereImageFit fit;
    fit.edge_points_px = points_px;
    fit.message = why;
    return fit;
  }
  return FitFromStart(points_px, pts, camera, *w, std::nullopt, options);
}

SphereImageFit RefineSphereImage(const std::vector<Eigen::Vector2d>& points_px,
                                 const CameraIntrinsics& camera,
                                 const Eigen::Vector3d& w_start,
                                 const SphereImageOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(w_start.squaredNorm() > 1.0 && w_start.z() > 0.0)
      << "RefineSphereImage: w_start must satisfy |w| > 1, w_z > 0";
  const std::vector<PreparedPoint> pts = PreparePoints(points_px, camera);
  return FitFromStart(points_px, pts, camera, w_start, std::nullopt, options);
}

namespace {

// One candidate's fit: pass 1's edges on rays from its centre, then
// refine_passes passes along the fitted outline's normals; the fit of
// pass 1 when it has too few inliers to refine. fit.edge_model says which
// edges `colour` made.
SphereImageFit FitFromEdges(const Gradients& g, const CameraIntrinsics& camera,
                            const CircleCandidate& c,
                            const SphereImageOptions& options,
                            const EdgeColourTest& colour) {
  std::vector<Eigen::Vector2d> edges =
      EdgesFromCentre(g, c.centre, c.radius, options, colour);
  SphereImageFit fit = FitSphereImage(edges, camera, options);
  if (fit.usable || fit.num_inliers >= options.min_inliers) {
    for (int pass = 0; pass < options.refine_passes; ++pass) {
      edges = EdgesAlongOutline(g, camera, fit, options, colour);
      SphereImageFit next = RefineSphereImage(edges, camera, fit.w, options);
      if (next.num_inliers == 0) break;
      fit = std::move(next);
    }
  }
  fit.edge_model = !colour.On()   ? SphereEdgeModel::kIntensity
                   : colour.unmix ? SphereEdgeModel::kUnmixed
                                  : SphereEdgeModel::kColourChecked;
  return fit;
}

// The image in linear levels: 255 (v / 255)^gamma of each 8-bit value v,
// rounded (the image itself for gamma 1).
cv::Mat LinearisedImage(const cv::Mat& image, double gamma) {
  if (gamma == 1.0) return image;
  cv::Mat lut(1, 256, CV_8U);
  for (int v = 0; v < 256; ++v) {
    lut.at<uint8_t>(v) = cv::saturate_cast<uint8_t>(
        std::lround(255.0 * std::pow(v / 255.0, gamma)));
  }
  cv::Mat linear;
  cv::LUT(image, lut, linear);
  return linear;
}

// DetectSpheres on an image in linear levels; coarse_chroma: the edges on
// the grey image's gradient, without unmixing
// (SphereImageOptions::coarse_chroma_ratio).
SphereDetectionResult DetectSpheresInLinearImage(
    const cv::Mat& image, const CameraIntrinsics& camera,
    const SphereImageOptions& options, bool coarse_chroma) {
  SphereDetectionResult result;
  result.coarse_chroma = coarse_chroma;
  const cv::Mat bgr = ToBgr(image);
  const std::vector<CircleCandidate> candidates = FindCandidates(bgr, options);
  result.num_candidates = static_cast<int>(candidates.size());
  std::vector<SphereDetection> found;
  for (const CircleCandidate& c : candidates) {
    // The gradients around the candidate: its pass-1 search band and the
    // later passes' bands around any outline inside it.
    const double reach = c.radius * (1.0 + options.edge_search_fraction) +
                         2.0 * options.edge_refine_band_px + 2.0;
    const cv::Rect region =
        cv::Rect(static_cast<int>(std::floor(c.centre.x() - reach)),
                 static_cast<int>(std::floor(c.centre.y() - reach)),
                 static_cast<int>(std::ceil(2 * reach)) + 1,
                 static_cast<int>(std::ceil(2 * reach)) + 1) &
        cv::Rect(0, 0, image.cols, image.rows);
    if (region.area() == 0) continue;
    const std::string label =
        Str("candidate (", c.centre.x(), ", ", c.centre.y(), ") r ", c.radius,
            " px, cue '", options.cues[c.cue].name, "': ");
    // Where the image and the cue have colour: the unmixed edges, then (the
    // fit unusable: the ball and its surroundings too alike in colour to
    // unmix) the colour-checked peaks, then the intensity peaks alone. On
    // coarse chroma: the colour-checked peaks of the grey image's gradient
    // first, no unmixing.
    const bool colour_test = options.edge_colour_check &&
                             image.channels() == 3 && options.colour_edges &&
                             CueHasChroma(options.cues[c.cue]);
    const bool unmix = colour_test && options.edge_unmixing && !coarse_chroma;
    const Gradients g =
        ComputeGradients(image, region, options.edge_smoothing_sigma_px,
                         options.colour_edges, unmix);
    const bool grey_first = colour_test && coarse_chroma;
    const Gradients g_grey =
        grey_first
            ? ComputeGradients(image, region, options.edge_smoothing_sigma_px,
                               false, false)
            : Gradients{};
    EdgeColourTest colour;
    std::vector<EdgeColourTest> models;
    if (colour_test) {
      colour.bgr = &bgr;
      colour.cue = &options.cues[c.cue];
      colour.gap_px = std::max(options.edge_colour_gap_px,
                               2.0 * options.optics_blur_sigma_px);
      colour.span_px = options.edge_colour_span_px;
      colour.unmix_min_sin = options.edge_unmixing_min_sin;
      colour.blur_sigma_px = std::sqrt(TotalBlurSq(options));
      if (grey_first) models.push_back(colour);  // on g_grey
      if (unmix) {
        models.push_back(colour);
        models.back().unmix = true;
      }
      models.push_back(colour);
    }
    models.push_back(EdgeColourTest{});
    SphereImageFit fit;
    for (size_t m = 0; m < models.size(); ++m) {
      const bool grey = grey_first && m == 0;
      SphereImageFit next =
          FitFromEdges(grey ? g_grey : g, camera, c, options, models[m]);
      if (grey) next.edge_model = SphereEdgeModel::kGreyColourChecked;
      const bool better = next.usable || next.num_inliers > fit.num_inliers;
      if (better) fit = std::move(next);
      if (fit.usable) break;
    }
    if (!fit.usable) {
      result.rejected.push_back(label + fit.message);
      continue;
    }
    SphereDetection d;
    d.cue = c.cue;
    d.cue_name = options.cues[c.cue].name;
    d.candidate_centre_px = c.centre;
    d.candidate_radius_px = c.radius;
    d.fit = std::move(fit);
    found.push_back(std::move(d));
  }
  // Two candidates that converged on one sphere: keep the better fit.
  std::vector<int> order(found.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return found[a].fit.num_inliers *
               (1.0 / (1e-3 + found[a].fit.cone_rms_px)) >
           found[b].fit.num_inliers * (1.0 / (1e-3 + found[b].fit.cone_rms_px));
  });
  const double f = std::sqrt(camera.fx() * camera.fy());
  for (int i : order) {
    const SphereImageFit& fi = found[i].fit;
    const double ri = std::tan(fi.half_angle_rad) * f;
    bool dup = false;
    for (const SphereDetection& k : result.detections) {
      const double rk = std::tan(k.fit.half_angle_rad) * f;
      if ((fi.centre_px - k.fit.centre_px).norm() < 0.5 * std::max(ri, rk)) {
        dup = true;
        break;
      }
    }
    if (dup) {
      result.rejected.push_back(
          Str("detection at (", fi.centre_px.x(), ", ", fi.centre_px.y(),
              "): the same sphere as a better detection"));
    } else {
      result.detections.push_back(std::move(found[i]));
    }
  }
  // Left to right, top to bottom: a stable order for the caller.
  std::stable_sort(result.detections.begin(), result.detections.end(),
                   [](const SphereDetection& a, const SphereDetection& b) {
                     return a.fit.centre_px.x() < b.fit.centre_px.x();
                   });
  return result;
}

}  // namespace

SphereDetectionResult DetectSpheres(const cv::Mat& image,
                                    const CameraIntrinsics& camera,
                                    const SphereImageOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(image.type() == CV_8UC3 || image.type() == CV_8UC1)
      << "DetectSpheres: 8-bit BGR or grey image expected";
  CHECK(image.cols == camera.width && image.rows == camera.height)
      << "DetectSpheres: image " << image.cols << " x " << image.rows
      << " but camera " << camera.width << " x " << camera.height;
  const double chroma_ratio = ChromaDetailRatio(image);
  const bool coarse_chroma = chroma_ratio < options.coarse_chroma_ratio;
  SphereDetectionResult best;
  for (size_t k = 0; k < options.image_gammas.size(); ++k) {
    const double gamma = options.image_gammas[k];
    SphereDetectionResult r = DetectSpheresInLinearImage(
        LinearisedImage(image, gamma), camera, options, coarse_chroma);
    r.image_gamma = gamma;
    r.chroma_detail_ratio = chroma_ratio;
    if (k == 0 || r.detections.size() > best.detections.size()) {
      best = std::move(r);
    }
  }
  return best;
}

Eigen::Vector3d SphereConeW(const Eigen::Vector3d& centre_in_cam,
                            double radius_m) {
  const double d2 = centre_in_cam.squaredNorm();
  CHECK(radius_m > 0.0 && d2 > radius_m * radius_m)
      << "SphereConeW: the camera centre lies inside the sphere";
  return centre_in_cam / std::sqrt(d2 - radius_m * radius_m);
}

std::vector<Eigen::Vector2d> SphereOutlinePx(const CameraIntrinsics& camera,
                                             const Eigen::Vector3d& w,
                                             int num_points) {
  CHECK(w.squaredNorm() > 1.0) << "SphereOutlinePx: |w| must exceed 1";
  const Eigen::Vector3d a = w.normalized();
  const double cos_t = 1.0 / w.norm();
  const double sin_t = std::sqrt(std::max(0.0, 1.0 - cos_t * cos_t));
  // An orthonormal pair perpendicular to a; e1 chosen in the plane of a and
  // the image's x axis so that angle 0 is the outline's +u side.
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX() - a.x() * a;
  if (e1.norm() < 1e-9) e1 = Eigen::Vector3d::UnitY() - a.y() * a;
  e1.normalize();
  const Eigen::Vector3d e2 = a.cross(e1);
  const double fold = FoldRadius(camera);
  std::vector<Eigen::Vector2d> out;
  out.reserve(num_points);
  for (int k = 0; k < num_points; ++k) {
    const double phi = 2 * kPi * k / num_points;
    const Eigen::Vector3d ray =
        cos_t * a + sin_t * (std::cos(phi) * e1 + std::sin(phi) * e2);
    if (!(ray.z() > 0.0)) continue;
    if (std::isfinite(fold) &&
        std::hypot(ray.x() / ray.z(), ray.y() / ray.z()) >= fold)
      continue;
    out.push_back(ProjectDirection(camera, ray));
  }
  return out;
}

// --- Stereo ------------------------------------------------------------------

bool StereoSphereOptions::Check(std::string* why) const {
  if (!(max_epipolar_px > 0.0)) return Fail(why, "max_epipolar_px must be > 0");
  if (!(max_distance_ratio_error > 0.0))
    return Fail(why, "max_distance_ratio_error must be > 0");
  if (!(min_depth_m >= 0.0)) return Fail(why, "min_depth_m must be >= 0");
  return true;
}

double EpipolarDistancePx(const StereoRig& rig, const Eigen::Vector2d& left_px,
                          const Eigen::Vector2d& right_px) {
  const auto xl = rig.left.Unproject(left_px);
  const auto xr = rig.right.Unproject(right_px);
  if (!xl || !xr) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix3d r = rig.right_from_left.rotation.toRotationMatrix();
  const Eigen::Vector3d t = rig.right_from_left.translation;
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  const Eigen::Matrix3d e = tx * r;  // x_r^T E x_l = 0
  const Eigen::Vector3d hl(xl->x(), xl->y(), 1.0), hr(xr->x(), xr->y(), 1.0);
  // Lines in undistorted pixels of each camera: l_q = K^-T l.
  auto distance = [](const CameraIntrinsics& cam, const Eigen::Vector3d& line_n,
                     const Eigen::Vector3d& x_n) {
    const Eigen::Vector3d lq = cam.K().inverse().transpose() * line_n;
    const Eigen::Vector3d q = cam.K() * x_n;
    const double n = lq.head<2>().norm();
    return n > 0.0 ? std::abs(lq.dot(q)) / n
                   : std::numeric_limits<double>::infinity();
  };
  return 0.5 * (distance(rig.right, e * hl, hr) +
                distance(rig.left, e.transpose() * hr, hl));
}

std::optional<TriangulatedPoint> TriangulateStereo(
    const StereoRig& rig, const Eigen::Vector2d& left_px,
    const Eigen::Vector2d& right_px, const Eigen::Matrix2d& left_cov,
    const Eigen::Matrix2d& right_cov) {
  const auto xl = rig.left.Unproject(left_px);
  const auto xr = rig.right.Unproject(right_px);
  if (!xl || !xr) return std::nullopt;
  const Eigen::Matrix3d r = rig.right_from_left.rotation.toRotationMatrix();
  const Eigen::Vector3d t = rig.right_from_left.translation;
  // Rays in the left frame: s dl and cr + u dr.
  const Eigen::Vector3d dl =
      Eigen::Vector3d(xl->x(), xl->y(), 1.0).normalized();
  const Eigen::Vector3d dr =
      (r.transpose() * Eigen::Vector3d(xr->x(), xr->y(), 1.0)).normalized();
  const Eigen::Vector3d cr = -r.transpose() * t;
  const double b = dl.dot(dr);
  const double denom = 1.0 - b * b;
  if (!(denom > 1e-12)) return std::nullopt;
  const double s = (dl.dot(cr) - b * dr.dot(cr)) / denom;
  const double u = (b * dl.dot(cr) - dr.dot(cr)) / denom;
  Eigen::Vector3d x = 0.5 * (s * dl + (cr + u * dr));
  // Gauss-Newton on the whitened reprojection errors.
  const Eigen::Matrix2d reg = 1e-8 * Eigen::Matrix2d::Identity();
  const Eigen::Matrix2d wl = Eigen::LLT<Eigen::Matrix2d>(left_cov + reg)
                                 .matrixL()
                                 .solve(Eigen::Matrix2d::Identity());
  const Eigen::Matrix2d wr = Eigen::LLT<Eigen::Matrix2d>(right_cov + reg)
                                 .matrixL()
                                 .solve(Eigen::Matrix2d::Identity());
  auto residual = [&](const Eigen::Vector3d& p,
                      Eigen::Vector4d* raw) -> std::optional<Eigen::Vector4d> {
    const auto pl = rig.left.Project(p);
    const auto pr = rig.right.Project(rig.right_from_left * p);
    if (!pl || !pr) return std::nullopt;
    const Eigen::Vector2d el = *pl - left_px, er = *pr - right_px;
    if (raw != nullptr) *raw << el, er;
    Eigen::Vector4d out;
    out << wl * el, wr * er;
    return out;
  };
  Eigen::Matrix<double, 4, 3> j;
  for (int it = 0; it < 20; ++it) {
    const auto r0 = residual(x, nullptr);
    if (!r0) return std::nullopt;
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-7 * std::max(1.0, std::abs(x[k]));
      Eigen::Vector3d a = x, c = x;
      a[k] += h;
      c[k] -= h;
      const auto ra = residual(a, nullptr), rc = residual(c, nullptr);
      if (!ra || !rc) return std::nullopt;
      j.col(k) = (*ra - *rc) / (2 * h);
    }
    const Eigen::Vector3d step =
        (j.transpose() * j).ldlt().solve(-j.transpose() * *r0);
    if (!step.allFinite()) return std::nullopt;
    x += step;
    if (step.norm() < 1e-12 * (1.0 + x.norm())) break;
  }
  Eigen::Vector4d raw;
  if (!residual(x, &raw)) return std::nullopt;
  TriangulatedPoint out;
  out.p_in_left = x;
  const Eigen::Matrix3d info = j.transpose() * j;
  Eigen::FullPivLU<Eigen::Matrix3d> lu(info);
  if (!lu.isInvertible()) return std::nullopt;
  out.covariance_m2 = lu.inverse();
  out.reprojection_rms_px = std::sqrt(raw.squaredNorm() / 2.0);
  return out;
}

StereoSphereResult MatchStereoSpheres(const std::vector<SphereDetection>& left,
                                      const std::vector<SphereDetection>& right,
                                      const StereoRig& rig,
                                      const StereoSphereOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  struct Pair {
    int l, r;
    double cost;
    StereoSphereMatch match;
  };
  // Pixel covariances used to weight the triangulation: the fits' own, with
  // a floor of (0.01 px)^2 so a noise-free fit does not dominate.
  const Eigen::Matrix2d floor = 1e-4 * Eigen::Matrix2d::Identity();
  std::vector<Pair> pairs;
  for (int i = 0; i < static_cast<int>(left.size()); ++i) {
    for (int k = 0; k < static_cast<int>(right.size()); ++k) {
      const SphereImageFit& fl = left[i].fit;
      const SphereImageFit& fr = right[k].fit;
      if (options.same_cue && left[i].cue != right[k].cue) continue;
      const double epi = EpipolarDistancePx(rig, fl.centre_px, fr.centre_px);
      if (!(epi <= options.max_epipolar_px)) continue;
      const auto tri = TriangulateStereo(rig, fl.centre_px, fr.centre_px,
                                         fl.centre_covariance_px2 + floor,
                                         fr.centre_covariance_px2 + floor);
      if (!tri) continue;
      const Eigen::Vector3d p_right = rig.right_from_left * tri->p_in_left;
      if (!(tri->p_in_left.z() > options.min_depth_m) ||
          !(p_right.z() > options.min_depth_m))
        continue;
      double cost = std::pow(epi / options.max_epipolar_px, 2);
      if (fl.centre_in_cam && fr.centre_in_cam) {
        const double dl = tri->p_in_left.norm();
        const double dr = p_right.norm();
        const double el = std::abs(fl.centre_in_cam->norm() - dl) / dl;
        const double er = std::abs(fr.centre_in_cam->norm() - dr) / dr;
        const double e = std::max(el, er);
        if (!(e <= options.max_distance_ratio_error)) continue;
        cost += std::pow(e / options.max_distance_ratio_error, 2);
      }
      Pair p{i, k, cost, {}};
      p.match.left = i;
      p.match.right = k;
      p.match.epipolar_px = epi;
      p.match.centre_in_left = tri->p_in_left;
      p.match.centre_covariance_m2 = tri->covariance_m2;
      p.match.reprojection_rms_px = tri->reprojection_rms_px;
      pairs.push_back(p);
    }
  }
  std::stable_sort(
      pairs.begin(), pairs.end(),
      [](const Pair& a, const Pair& b) { return a.cost < b.cost; });
  std::vector<bool> used_l(left.size(), false), used_r(right.size(), false);
  StereoSphereResult out;
  for (const Pair& p : pairs) {
    if (used_l[p.l] || used_r[p.r]) continue;
    used_l[p.l] = used_r[p.r] = true;
    out.matches.push_back(p.match);
  }
  std::sort(out.matches.begin(), out.matches.end(),
            [](const StereoSphereMatch& a, const StereoSphereMatch& b) {
              return a.left < b.left;
            });
  for (int i = 0; i < static_cast<int>(left.size()); ++i) {
    if (!used_l[i]) out.unmatched_left.push_back(i);
  }
  for (int k = 0; k < static_cast<int>(right.size()); ++k) {
    if (!used_r[k]) out.unmatched_right.push_back(k);
  }
  return out;
}

// --- Overlay -----------------------------------------------------------------

bool SphereOverlayOptions::Check(std::string* why) const {
  if (thickness < 1) return Fail(why, "thickness must be >= 1");
  if (marker_size_px < 1) return Fail(why, "marker_size_px must be >= 1");
  return true;
}

void DrawSphereDetections(cv::Mat* image, const CameraIntrinsics& camera,
                          const std::vector<SphereDetection>& detections,
                          const std::vector<Eigen::Vector2d>& extra_points_px,
                          const SphereOverlayOptions& options) {
  CHECK(image != nullptr && !image->empty());
  std::string why;
  CHECK(options.Check(&why)) << why;
  if (image->type() == CV_8UC1) {
    cv::Mat bgr;
    cv::cvtColor(*image, bgr, cv::COLOR_GRAY2BGR);
    *image = bgr;
  }
  CHECK(image->type() == CV_8UC3) << "DrawSphereDetections: 8-bit image";
  for (size_t i = 0; i < detections.size(); ++i) {
    const SphereImageFit& fit = detections[i].fit;
    if (options.draw_edge_points) {
      for (size_t k = 0; k < fit.edge_points_px.size(); ++k) {
        const bool in = k < fit.inlier.size() && fit.inlier[k];
        cv::circle(*image, Fixed(fit.edge_points_px[k]), 1 << (kShift - 2),
                   in ? options.inlier_bgr : options.outlier_bgr, 1,
                   cv::LINE_AA, kShift);
      }
    }
    if (fit.w.squaredNorm() > 1.0) {
      const std::vector<Eigen::Vector2d> outline =
          SphereOutlinePx(camera, fit.w, 180);
      std::vector<cv::Point> poly;
      for (const auto& p : outline) poly.push_back(Fixed(p));
      if (poly.size() >= 3) {
        cv::polylines(*image, poly, true, options.outline_bgr,
                      options.thickness, cv::LINE_AA, kShift);
      }
    }
    DrawCross(image, fit.centre_px, options.marker_size_px, options.centre_bgr,
              options.thickness, false);
    DrawCross(image, fit.ellipse_centre_px, options.marker_size_px,
              options.ellipse_centre_bgr, options.thickness, true);
    if (options.draw_labels) {
      const double r =
          std::tan(fit.half_angle_rad) * std::sqrt(camera.fx() * camera.fy());
      const cv::Point at(static_cast<int>(fit.centre_px.x() + r + 3),
                         static_cast<int>(fit.centre_px.y() - r));
      cv::putText(*image, Str(i, " ", detections[i].cue_name), at,
                  cv::FONT_HERSHEY_SIMPLEX, 0.4, options.outline_bgr, 1,
                  cv::LINE_AA);
    }
  }
  for (const auto& p : extra_points_px) {
    if (!p.allFinite()) continue;
    cv::circle(*image, Fixed(p), 1 << kShift, options.extra_bgr, -1,
               cv::LINE_AA, kShift);
  }
}

}  // namespace mmcal
