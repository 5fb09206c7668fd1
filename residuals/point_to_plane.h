// Point-to-plane residuals of the rotating lidar's axis-offset calibration
// (docs/axis-calibration.md). A return of range r on beam alpha at servo angle
// beta (all three measured) is re-projected through the scanner's mount
// servo_from_lidar and must lie on its plane n . p + d = 0:
//   p_in_cloud = Rservo(beta) * (R p_in_lidar + t),  p_in_lidar = r (cos a,
//   sin a, 0),  Rservo(beta) = AngleAxis(-beta, y) (calib/lidar/lidar_model.h)
//   u          = Rservo(beta) * R (cos a, sin a, 0)  (the beam, unit)
//   residual   = (n . p_in_cloud + d) / ((n . u) * range_sigma_m)
// Energy: sum over planes and their points of residual^2.
//
// The residual is the signed point-to-plane distance divided by the range
// sigma and by the cosine of the incidence: the range error along the beam
// (the measured range minus the range at which the beam meets the plane),
// in sigmas. Why the cosine is part of the model and not a fixed weight:
// range noise e moves the point along u, so the distance is D = D_true +
// e (n . u). With a fixed weight 1/c, the expected cost carries
// sigma^2 (n . u(theta))^2 / c^2, which depends on the tilts and normals and
// biases them (it turns planes away from the beams; a bias of order
// sigma^2 / r, 0.6 mm in offset_x in the lab, five reported sigmas).
// Divided by n . u(theta), the measured range enters additively and the
// Jacobian does not depend on it: ordinary nonlinear least squares, whose
// noise term is constant. The caller keeps n . u away from 0 (a maximum
// incidence) and evaluates range_sigma_m at a range free of the noise (the
// plane's, at the current estimate): a sigma that grows with the measured
// range weights long readings down and shortens every plane (2 sigma^2 / r).
//
// Parameterisation of servo_from_lidar: of its 6 DOF, rotation about the
// servo axis y (the encoder zero) and translation along y move the whole
// cloud rigidly, so no cloud can show them (the gauge). They are fixed at
// their prior (AxisGauge, 0 by default) and the block holds exactly the 4
// observable ones:
//   axis[4] = [tilt_x_rad, tilt_z_rad, offset_x_m, offset_z_m]
//   R = Exp(w), w = (tilt_x, gauge.rotation_y, tilt_z)  (rotation vector)
//   t = (offset_x, gauge.translation_y, offset_z)
// so configs/rig_paper.yaml's rotation_vector_rad and translation_m read off
// directly. The plane's unit normal lives on ceres::SphereManifold<3> and its
// offset d (metres) is a 1-block; the residual does not change when (n, d)
// flips sign.
//
// AxisPriorError is a weak prior on the four parameters (see there).
//
// Two implementations of the same residual: LidarPointToPlaneError, one
// autodiff functor per point (the reference, and for small problems), and
// LidarPlanePointsCost, one analytic cost function for a batch of points on
// one plane (the rotation and its Jacobian computed once a batch, and an
// optional per-point robust loss), which the solver uses for 10^5-10^6
// points. Their test checks one against the other and both against numeric
// differences.
#pragma once

#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <ceres/autodiff_cost_function.h>
#include <ceres/cost_function.h>
#include <ceres/rotation.h>

#include "calib/core/rigid.h"

namespace mmcal {

// Number and names of the estimated mount parameters, in block order.
inline constexpr int kNumAxisParams = 4;
inline constexpr const char* kAxisParamNames[kNumAxisParams] = {
    "tilt_x", "tilt_z", "offset_x", "offset_z"};
inline constexpr const char* kAxisParamUnits[kNumAxisParams] = {"rad", "rad",
                                                                "m", "m"};

// The two gauge components of servo_from_lidar, held fixed.
struct AxisGauge {
  double rotation_y_rad = 0.0;   // rotation vector's y (the encoder zero)
  double translation_y_m = 0.0;  // translation along the servo axis
};

// servo_from_lidar of an axis block (with the gauge).
inline Rigid3d ServoFromLidarFromAxisParams(
    const std::array<double, kNumAxisParams>& axis,
    const AxisGauge& gauge = AxisGauge()) {
  return Rigid3d::FromAngleAxis(
      Eigen::Vector3d(axis[0], gauge.rotation_y_rad, axis[1]),
      Eigen::Vector3d(axis[2], gauge.translation_y_m, axis[3]));
}

// The axis block and gauge of a servo_from_lidar (its rotation vector's x, z
// and translation's x, z; y of both into *gauge when given).
inline std::array<double, kNumAxisParams> AxisParamsFromServoFromLidar(
    const Rigid3d& servo_from_lidar, AxisGauge* gauge = nullptr) {
  const Eigen::Vector3d w =
      QuaternionToRotationVector(servo_from_lidar.rotation);
  const Eigen::Vector3d& t = servo_from_lidar.translation;
  if (gauge) {
    gauge->rotation_y_rad = w.y();
    gauge->translation_y_m = t.y();
  }
  return {w.x(), w.z(), t.x(), t.z()};
}

// Parameter blocks: axis [4: tilt_x_rad tilt_z_rad offset_x_m offset_z_m],
//                   plane normal [3, unit, SphereManifold<3>],
//                   plane offset [1, m].
// Residual: 1, range error / range_sigma_m (dimensionless).
struct LidarPointToPlaneError {
  LidarPointToPlaneError(double range_m, double alpha_rad, double beta_rad,
                         double range_sigma_m, const AxisGauge& gauge)
      : range_m(range_m),
        cos_alpha(std::cos(alpha_rad)),
        sin_alpha(std::sin(alpha_rad)),
        cos_beta(std::cos(beta_rad)),
        sin_beta(std::sin(beta_rad)),
        inv_sigma(1.0 / range_sigma_m),
        gauge(gauge) {}

  template <typename T>
  bool operator()(const T* axis, const T* normal, const T* offset,
                  T* residual) const {
    const T w[3] = {axis[0], T(gauge.rotation_y_rad), axis[1]};
    const T beam_in_lidar[3] = {T(cos_alpha), T(sin_alpha), T(0.0)};
    T e[3];  // the beam in the servo frame at servo angle 0
    ceres::AngleAxisRotatePoint(w, beam_in_lidar, e);
    const T t[3] = {axis[2], T(gauge.translation_y_m), axis[3]};
    T q[3];  // p_in_servo at servo angle 0
    for (int k = 0; k < 3; ++k) q[k] = range_m * e[k] + t[k];
    // Rservo(beta) = AngleAxis(-beta, y).
    const T p[3] = {cos_beta * q[0] - sin_beta * q[2], q[1],
                    sin_beta * q[0] + cos_beta * q[2]};
    const T u[3] = {cos_beta * e[0] - sin_beta * e[2], e[1],
                    sin_beta * e[0] + cos_beta * e[2]};
    const T distance =
        normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2] + offset[0];
    const T cos_incidence =
        normal[0] * u[0] + normal[1] * u[1] + normal[2] * u[2];
    residual[0] = distance / cos_incidence * inv_sigma;
    return true;
  }

  static ceres::CostFunction* Create(double range_m, double alpha_rad,
                                     double beta_rad, double range_sigma_m,
                                     const AxisGauge& gauge = AxisGauge()) {
    return new ceres::AutoDiffCostFunction<LidarPointToPlaneError, 1,
                                           kNumAxisParams, 3, 1>(
        new LidarPointToPlaneError(range_m, alpha_rad, beta_rad, range_sigma_m,
                                   gauge));
  }

  double range_m;
  double cos_alpha, sin_alpha;
  double cos_beta, sin_beta;
  double inv_sigma;
  AxisGauge gauge;
};

// A weak prior on the axis block: (axis - prior) / sigma per parameter.
// It keeps the solver where the prior puts it along the directions a scene
// cannot determine (a sweep too narrow leaves offsets free, and
// Levenberg-Marquardt would wander along them); with sigmas of centimetres
// and degrees it changes a determined estimate by far less than its own
// sigma. Parameter block: axis [4]. Residuals: 4 (dimensionless).
struct AxisPriorError {
  AxisPriorError(const std::array<double, kNumAxisParams>& prior,
                 const std::array<double, kNumAxisParams>& sigma)
      : prior(prior) {
    for (int k = 0; k < kNumAxisParams; ++k) inv_sigma[k] = 1.0 / sigma[k];
  }

  template <typename T>
  bool operator()(const T* axis, T* residuals) const {
    for (int k = 0; k < kNumAxisParams; ++k)
      residuals[k] = (axis[k] - prior[k]) * inv_sigma[k];
    return true;
  }

  static ceres::CostFunction* Create(
      const std::array<double, kNumAxisParams>& prior,
      const std::array<double, kNumAxisParams>& sigma) {
    return new ceres::AutoDiffCostFunction<AxisPriorError, kNumAxisParams,
                                           kNumAxisParams>(
        new AxisPriorError(prior, sigma));
  }

  std::array<double, kNumAxisParams> prior;
  std::array<double, kNumAxisParams> inv_sigma{};
};

// One return of a batch: its measurement and its range sigma.
struct PlanePointMeasurement {
  double range_m = 0.0;
  double alpha_rad = 0.0;
  double beta_rad = 0.0;
  double range_sigma_m = 1.0;  // at the plane's range (see above)
};

// A robust loss applied per point inside a batch. A ceres::LossFunction acts
// on a residual block's squared norm, i.e. on a whole batch; instead each
// whitened residual r becomes psi(r) with psi(r)^2 = rho(r^2) for Ceres's
// HuberLoss(a) or CauchyLoss(a), so that the batch's cost is
// 1/2 sum rho(r_i^2), as if every point had its own loss function:
//   Huber:  psi = r for |r| <= a, else sign(r) sqrt(2 a |r| - a^2)
//   Cauchy: psi = sign(r) a sqrt(log(1 + r^2 / a^2))
// Both are C1 with psi'(0) = 1 (Gauss-Newton on psi, without Triggs's
// second-order correction).
struct PointRobustifier {
  enum class Kernel { kTrivial, kHuber, kCauchy } kernel = Kernel::kTrivial;
  double scale = 1.0;  // a, in sigmas

  void Apply(double r, double* psi, double* dpsi_dr) const {
    const double a = scale, abs_r = std::abs(r);
    const double sign = r < 0 ? -1.0 : 1.0;
    if (kernel == Kernel::kHuber && abs_r > a) {
      const double root = std::sqrt(2.0 * a * abs_r - a * a);
      *psi = sign * root;
      *dpsi_dr = a / root;
    } else if (kernel == Kernel::kCauchy && abs_r > 1e-8 * a) {
      const double u = r * r / (a * a);
      const double root = std::sqrt(std::log1p(u));
      *psi = sign * a * root;
      *dpsi_dr = abs_r / (a * root * (1.0 + u));
    } else {
      *psi = r;
      *dpsi_dr = 1.0;
    }
  }
};

// The same residual for a batch of points on one plane, with analytic
// Jacobians and an optional per-point robust loss. Parameter blocks as
// LidarPointToPlaneError; residuals: one per point, in the order given.
class LidarPlanePointsCost : public ceres::CostFunction {
 public:
  LidarPlanePointsCost(const std::vector<PlanePointMeasurement>& points,
                       const AxisGauge& gauge,
                       const PointRobustifier& robustifier = PointRobustifier())
      : gauge_(gauge), robustifier_(robustifier) {
    set_num_residuals(static_cast<int>(points.size()));
    mutable_parameter_block_sizes()->assign({kNumAxisParams, 3, 1});
    for (const PlanePointMeasurement& m : points) {
      r_.push_back(m.range_m);
      ca_.push_back(std::cos(m.alpha_rad));
      sa_.push_back(std::sin(m.alpha_rad));
      cb_.push_back(std::cos(m.beta_rad));
      sb_.push_back(std::sin(m.beta_rad));
      inv_sigma_.push_back(1.0 / m.range_sigma_m);
    }
  }

  // With D = n . p + d, C = n . u, m = Rservo(beta)^T n, e = R (cos a,
  // sin a, 0) and res = D / (C sigma):
  //   d res / d w = r_plane J_l(w)^T (e x m) / (C sigma), r_plane = r - D/C
  //                 (Exp(w + dw) = Exp(J_l(w) dw) Exp(w); dD/dw = r dC/dw)
  //   d res / d t = m / (C sigma)                   (x and z components)
  //   d res / d n = (p - (D / C) u) / (C sigma)     (the beam's hit point)
  //   d res / d d = 1 / (C sigma)
  // then times psi'(res) of the robust loss.
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* axis = parameters[0];
    const Eigen::Vector3d normal(parameters[1][0], parameters[1][1],
                                 parameters[1][2]);
    const double offset = parameters[2][0];
    const Eigen::Vector3d w(axis[0], gauge_.rotation_y_rad, axis[1]);
    const Eigen::Vector3d t(axis[2], gauge_.translation_y_m, axis[3]);
    const Eigen::Matrix3d r = RotationFromVector(w);
    const Eigen::Matrix3d jl_t = LeftJacobian(w).transpose();
    const int n = num_residuals();
    for (int k = 0; k < n; ++k) {
      const double cb = cb_[k], sb = sb_[k];
      const Eigen::Vector3d e = ca_[k] * r.col(0) + sa_[k] * r.col(1);
      const Eigen::Vector3d q = r_[k] * e + t;
      const Eigen::Vector3d p(cb * q.x() - sb * q.z(), q.y(),
                              sb * q.x() + cb * q.z());
      const Eigen::Vector3d u(cb * e.x() - sb * e.z(), e.y(),
                              sb * e.x() + cb * e.z());
      const double cos_incidence = normal.dot(u);
      const double along = (normal.dot(p) + offset) / cos_incidence;
      double psi, dpsi;
      robustifier_.Apply(along * inv_sigma_[k], &psi, &dpsi);
      residuals[k] = psi;
      if (jacobians == nullptr) continue;
      const double s = inv_sigma_[k] * dpsi / cos_incidence;
      if (jacobians[0] != nullptr) {
        const Eigen::Vector3d m(cb * normal.x() + sb * normal.z(), normal.y(),
                                -sb * normal.x() + cb * normal.z());
        const Eigen::Vector3d g = (r_[k] - along) * (jl_t * e.cross(m));
        double* j = jacobians[0] + kNumAxisParams * k;
        j[0] = g.x() * s;
        j[1] = g.z() * s;
        j[2] = m.x() * s;
        j[3] = m.z() * s;
      }
      if (jacobians[1] != nullptr) {
        const Eigen::Vector3d g = p - along * u;
        double* j = jacobians[1] + 3 * k;
        j[0] = g.x() * s;
        j[1] = g.y() * s;
        j[2] = g.z() * s;
      }
      if (jacobians[2] != nullptr) jacobians[2][k] = s;
    }
    return true;
  }

  // Rodrigues' formula, with its Taylor series near 0.
  static Eigen::Matrix3d RotationFromVector(const Eigen::Vector3d& w) {
    const double theta = w.norm();
    if (theta < 1e-12) return Eigen::Matrix3d::Identity() + Hat(w);
    return Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
  }

  // Left Jacobian of SO(3): I + (1 - cos t)/t^2 [w]x + (t - sin t)/t^3
  // [w]x^2, by its series for small t.
  static Eigen::Matrix3d LeftJacobian(const Eigen::Vector3d& w) {
    const double t2 = w.squaredNorm();
    const Eigen::Matrix3d h = Hat(w);
    double a, b;
    if (t2 < 1e-8) {
      a = 0.5 - t2 / 24.0;
      b = 1.0 / 6.0 - t2 / 120.0;
    } else {
      const double t = std::sqrt(t2);
      a = (1.0 - std::cos(t)) / t2;
      b = (t - std::sin(t)) / (t2 * t);
    }
    return Eigen::Matrix3d::Identity() + a * h + b * h * h;
  }

 private:
  static Eigen::Matrix3d Hat(const Eigen::Vector3d& w) {
    Eigen::Matrix3d h;
    h << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
    return h;
  }

  AxisGauge gauge_;
  PointRobustifier robustifier_;
  std::vector<double> r_, ca_, sa_, cb_, sb_, inv_sigma_;
};

}  // namespace mmcal
