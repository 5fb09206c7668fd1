// Chi-square quantiles for covariance-honesty (NEES) checks: the tests and
// `mmcal montecarlo` (pipeline/monte_carlo.h).
//
// The mean of n independent NEES values of a d-dof Gaussian error is
// chi2(n d) / n; its two-sided 95 % band is [Q(0.025), Q(0.975)] / n with Q
// the chi2(n d) quantile. Q comes from the Wilson-Hilferty cube-root
// approximation, accurate to better than 0.1 % of the value for the
// hundreds of degrees of freedom these tests use.
#pragma once

#include <cmath>
#include <utility>

namespace mmcal {

// Standard normal quantile by bisection on erfc (not fast: for a handful of
// bands).
inline double NormalQuantile(double p) {
  double lo = -10.0, hi = 10.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

inline double ChiSquareQuantile(double dof, double p) {
  const double z = NormalQuantile(p);
  const double a = 2.0 / (9.0 * dof);
  const double c = 1.0 - a + z * std::sqrt(a);
  return dof * c * c * c;
}

// 95 % band of the mean of `draws` NEES values with `dof` degrees of freedom.
inline std::pair<double, double> MeanNeesBand95(int draws, int dof) {
  const double n = static_cast<double>(draws) * dof;
  return {ChiSquareQuantile(n, 0.025) / draws,
          ChiSquareQuantile(n, 0.975) / draws};
}

}  // namespace mmcal
