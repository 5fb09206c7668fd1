// Small statistics and timing helpers shared across mmcal: infinity, a
// closed-range test that refuses NaN, the median (the mean of the two middle
// values for an even count) and the wall seconds since a steady-clock time
// point.
#pragma once

#include <algorithm>
#include <chrono>
#include <limits>
#include <vector>

#include <glog/logging.h>

namespace mmcal {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

// value in [lo, hi]; false for NaN.
inline bool InClosedRange(double value, double lo, double hi) {
  return value >= lo && value <= hi;
}

// Median of *v; reorders v. CHECK-fails on an empty v.
inline double MedianInPlace(std::vector<double>* v) {
  CHECK(!v->empty()) << "median of no values";
  const size_t n = v->size();
  const size_t mid = n / 2;
  std::nth_element(v->begin(), v->begin() + mid, v->end());
  const double upper = (*v)[mid];
  if (n % 2 == 1) return upper;
  const double lower = *std::max_element(v->begin(), v->begin() + mid);
  return 0.5 * (lower + upper);
}

// Median of v (a copy). CHECK-fails on an empty v.
inline double Median(std::vector<double> v) { return MedianInPlace(&v); }

using SteadyTime = std::chrono::steady_clock::time_point;

inline SteadyTime Now() { return std::chrono::steady_clock::now(); }

// Wall seconds from `start` to now.
inline double SecondsSince(SteadyTime start) {
  return std::chrono::duration<double>(Now() - start).count();
}

}  // namespace mmcal
