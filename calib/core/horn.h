// Absolute orientation in closed form with unit quaternions (B. K. P. Horn,
// "Closed-form solution of absolute orientation using unit quaternions",
// J. Opt. Soc. Am. A 4(4), 1987).
//
// Given corresponding points a_i (in frame a) and b_i (in frame b), with
// optional weights w_i >= 0, find b_from_a (and optionally a scale s) that
// minimise
//   sum_i w_i |b_i - (s R a_i + t)|^2.
// Horn's steps: the weighted centroids (the translation follows from them,
// sec. 2.C), the 3x3 cross-covariance M = sum w_i a'_i b'_i^T of the centred
// points (sec. 4.A), the 4x4 symmetric N built from M's entries (eq. in
// sec. 4.A), whose eigenvector of the largest eigenvalue is the rotation's
// unit quaternion (w, x, y, z) (sec. 4.B). The optional scale is Horn's
// SYMMETRIC one (sec. 2.E): s = sqrt(sum w |b'|^2 / sum w |a'|^2), which
// does not depend on the rotation and treats the two sets alike (inverting
// the problem gives 1/s). It differs from Umeyama's asymmetric scale
// trace(D S) / sigma_a^2 when the data are noisy; both agree on noise-free
// data, and the rotation is the same for either.
//
// Units: whatever the points carry (metres in mmcal); the result is the
// transform b_from_a (calib/core/rigid.h: p_in_b = R p_in_a + t) and the scale.
// Degenerate input (fewer than 3 points, all points coincident, collinear
// points, whose rotation about the line is free, or a non-unique top
// eigenvector) is an expected runtime failure: the result is not ok and
// `message` says why.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"

namespace mmcal {

struct HornOptions {
  bool estimate_scale = false;  // also estimate s (Horn's symmetric scale)
  // Points whose weighted RMS distance from their centroid is below this are
  // coincident (in the points' unit).
  double min_spread = 1e-9;
  // A set is collinear when the second singular value of its centred,
  // weighted points is below this fraction of the first: rotation about the
  // line would be free.
  double collinear_ratio = 1e-6;
  // The top eigenvalue of N must exceed the second by this fraction of its
  // magnitude, otherwise the quaternion is not unique.
  double min_eigen_gap_ratio = 1e-12;
  bool Check(std::string* why) const;
};

struct HornResult {
  bool ok = false;      // false: see message (b_from_a is then identity)
  std::string message;  // "ok" or why the input is degenerate
  Rigid3d b_from_a;     // b = scale * (R a) + t
  double scale = 1.0;   // 1 unless estimate_scale
  int num_points = 0;
  // RMS over the points of |b_i - (s R a_i + t)| (unweighted), and the
  // weighted RMS sqrt(sum w r^2 / sum w).
  double rms = 0.0;
  double weighted_rms = 0.0;
  // Per point |b_i - (s R a_i + t)|, input order.
  std::vector<double> residuals;
  // Conditioning figures of the a set: sigma2 / sigma1 and sigma3 / sigma1 of
  // the centred weighted points (planar sets have a small second ratio only
  // when nearly collinear), and the eigenvalues of N, largest first.
  double second_singular_ratio = 0.0;
  double third_singular_ratio = 0.0;
  Eigen::Vector4d n_eigenvalues = Eigen::Vector4d::Zero();
};

// points_in_a[i] corresponds to points_in_b[i]; `weights` (optional, same
// size, >= 0, not all zero) weigh the points. CHECK-fails on size mismatch;
// negative or non-finite weights and non-finite points give a not-ok result.
HornResult AbsoluteOrientation(const std::vector<Eigen::Vector3d>& points_in_a,
                               const std::vector<Eigen::Vector3d>& points_in_b,
                               const HornOptions& options = HornOptions(),
                               const std::vector<double>* weights = nullptr);

// Horn's 4x4 symmetric matrix N of a cross-covariance M = sum a' b'^T
// (M(r, c) = S_rc with r indexing a's coordinate and c b's): the quaternion
// (w, x, y, z) maximising q^T N q is the rotation b_from_a. Exposed for tests.
Eigen::Matrix4d HornMatrix(const Eigen::Matrix3d& cross_covariance);

}  // namespace mmcal
