// Test helpers of the lidar sphere fits (solvers/sphere_fit.h): ray-cast
// scans of balls and walls with range noise, and the NEES of a centre.
// Shared by sphere_fit_test.cc (the unit tests, under the sanitizers) and
// sphere_fit_statistics_test.cc (the 200-seed study, in the Release build).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>

#include "solvers/sphere_fit.h"

namespace mmcal {
namespace sphere_fit_testing {

// Ray-cast points from a sensor at the origin: first hit of a sphere and a
// plane, Gaussian range noise along each ray.
inline std::vector<Eigen::Vector3d> Scan(
    const std::vector<Sphere3d>& spheres, const std::vector<Plane3d>& planes,
    double az_min, double az_max, double el_min, double el_max, double step_rad,
    double sigma_m, uint64_t seed, double el_step_rad = 0.0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, sigma_m);
  std::vector<Eigen::Vector3d> out;
  const double el_step = el_step_rad > 0.0 ? el_step_rad : step_rad;
  for (double el = el_min; el <= el_max; el += el_step) {
    for (double az = az_min; az <= az_max; az += step_rad) {
      const Eigen::Vector3d u(std::cos(el) * std::cos(az),
                              std::cos(el) * std::sin(az), std::sin(el));
      double t = std::numeric_limits<double>::infinity();
      for (const Sphere3d& s : spheres) {
        const double b = u.dot(s.centre);
        const double disc =
            b * b - s.centre.squaredNorm() + s.radius_m * s.radius_m;
        if (disc >= 0 && b - std::sqrt(disc) > 0)
          t = std::min(t, b - std::sqrt(disc));
      }
      for (const Plane3d& p : planes) {
        const double denom = p.normal.dot(u);
        if (std::abs(denom) < 1e-9) continue;
        const double tp = -p.offset_m / denom;
        if (tp > 0) t = std::min(t, tp);
      }
      if (!std::isfinite(t)) continue;
      out.push_back((t + g(rng)) * u);
    }
  }
  return out;
}

inline std::vector<int> AllIndices(size_t n) {
  std::vector<int> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<int>(i);
  return v;
}

inline double Nees(const Eigen::Vector3d& error, const Eigen::Matrix3d& cov) {
  return error.dot(cov.inverse() * error);
}

// A lidar wall and a ping-pong ball resting on it.
struct BallScene {
  Plane3d wall;
  Sphere3d ball;
};

}  // namespace sphere_fit_testing
}  // namespace mmcal
