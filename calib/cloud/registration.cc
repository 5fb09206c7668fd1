// Point-to-plane ICP with a shrinking correspondence gate
// (calib/cloud/registration.h, docs/evaluation.md "Registration").
#include "calib/cloud/registration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"
#include "calib/core/parallel.h"

namespace mmcal {
namespace {

// The correspondences of one iteration.
struct Correspondences {
  std::vector<Eigen::Vector3d> moved;   // target_from_source * s_i
  std::vector<Eigen::Vector3d> normal;  // n_j
  std::vector<double> residual_m;       // n_j . (moved - t_j)
};

Correspondences Match(const std::vector<Eigen::Vector3d>& samples,
                      RegistrationTarget* target, const Rigid3d& t_from_s,
                      double gate_m, const IcpOptions& options, int threads) {
  const int64_t m = static_cast<int64_t>(samples.size());
  std::vector<int> match(m, -1);
  std::vector<Eigen::Vector3d> moved(m);
  const double gate_sq = gate_m * gate_m;
  ParallelChunks(m, threads, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      moved[i] = t_from_s * samples[i];
      double d2 = 0.0;
      const int j = target->tree().Nearest(moved[i], &d2);
      if (j >= 0 && d2 <= gate_sq) match[i] = j;
    }
  });
  target->EnsurePlanes(match, threads);
  Correspondences c;
  for (int64_t i = 0; i < m; ++i) {
    const int j = match[i];
    if (j < 0) continue;
    if (target->surface_variation(j) > options.max_surface_variation) continue;
    const Eigen::Vector3d n = target->normal(j).cast<double>();
    c.moved.push_back(moved[i]);
    c.normal.push_back(n);
    c.residual_m.push_back(n.dot(moved[i]) - target->plane_offset_m(j));
  }
  if (options.trim_fraction < 1.0 && !c.residual_m.empty()) {
    std::vector<double> abs_r(c.residual_m.size());
    for (size_t k = 0; k < abs_r.size(); ++k)
      abs_r[k] = std::abs(c.residual_m[k]);
    const size_t keep = std::max<size_t>(
        1, static_cast<size_t>(options.trim_fraction * abs_r.size()));
    std::vector<double> sorted = abs_r;
    std::nth_element(sorted.begin(), sorted.begin() + (keep - 1), sorted.end());
    const double limit = sorted[keep - 1];
    Correspondences t;
    for (size_t k = 0; k < abs_r.size() && t.moved.size() < keep; ++k) {
      if (abs_r[k] > limit) continue;
      t.moved.push_back(c.moved[k]);
      t.normal.push_back(c.normal[k]);
      t.residual_m.push_back(c.residual_m[k]);
    }
    c = std::move(t);
  }
  return c;
}

double Rms(const std::vector<double>& r) {
  if (r.empty()) return 0.0;
  double s = 0;
  for (double v : r) s += v * v;
  return std::sqrt(s / r.size());
}

}  // namespace

namespace {

// The 21 low bits of x spread to every third bit (Morton interleaving).
uint64_t SpreadBits(uint64_t x) {
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}

uint64_t Morton(uint64_t x, uint64_t y, uint64_t z) {
  return SpreadBits(x) | SpreadBits(y) << 1 | SpreadBits(z) << 2;
}

// Sorts (63-bit key, index) pairs by key, then index: an LSD radix sort in
// six passes of 11 bits (several times faster than std::sort on 1 M
// pairs; stable, and the indices come in increasing order, so ties keep
// that order).
void SortByKey(std::vector<std::pair<uint64_t, int>>* keyed) {
  constexpr int kBits = 11, kBuckets = 1 << kBits;
  std::vector<std::pair<uint64_t, int>> buffer(keyed->size());
  std::vector<size_t> count(kBuckets);
  for (int pass = 0; pass < 6; ++pass) {
    const int shift = pass * kBits;
    std::fill(count.begin(), count.end(), 0);
    for (const auto& e : *keyed) ++count[(e.first >> shift) & (kBuckets - 1)];
    if (count[(keyed->empty() ? 0 : (*keyed)[0].first >> shift) &
              (kBuckets - 1)] == keyed->size()) {
      continue;  // every key has this digit: nothing moves
    }
    size_t sum = 0;
    for (size_t& c : count) {
      const size_t n = c;
      c = sum;
      sum += n;
    }
    for (const auto& e : *keyed)
      buffer[count[(e.first >> shift) & (kBuckets - 1)]++] = e;
    keyed->swap(buffer);
  }
}

}  // namespace

std::vector<int> SpatialOrder(const std::vector<Eigen::Vector3d>& points) {
  std::vector<int> order(points.size());
  if (points.empty()) return order;
  Eigen::Vector3d lo = points[0], hi = points[0];
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  constexpr double kCells = 2097151.0;  // 2^21 - 1
  const Eigen::Vector3d scale =
      (kCells / (hi - lo).array().max(1e-300)).matrix();
  std::vector<std::pair<uint64_t, int>> keyed(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d c =
        ((points[i] - lo).array() * scale.array()).min(kCells).max(0.0);
    keyed[i] = {
        Morton(static_cast<uint64_t>(c.x()), static_cast<uint64_t>(c.y()),
               static_cast<uint64_t>(c.z())),
        static_cast<int>(i)};
  }
  SortByKey(&keyed);
  for (size_t i = 0; i < keyed.size(); ++i) order[i] = keyed[i].second;
  return order;
}

std::vector<Eigen::Vector3d> VoxelDownsample(
    const std::vector<Eigen::Vector3d>& points, double voxel_m) {
  CHECK(voxel_m > 0 && std::isfinite(voxel_m)) << voxel_m;
  constexpr int64_t kHalf = int64_t{1} << 20;  // 21 bits an axis
  std::vector<std::pair<uint64_t, int>> keyed(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    uint64_t cell[3];
    for (int k = 0; k < 3; ++k) {
      const double c = std::floor(points[i][k] / voxel_m);
      CHECK(c >= -kHalf && c < kHalf)
          << "point " << i << " lies beyond 2^20 voxels of the origin";
      cell[k] = static_cast<uint64_t>(static_cast<int64_t>(c) + kHalf);
    }
    keyed[i] = {Morton(cell[0], cell[1], cell[2]), static_cast<int>(i)};
  }
  SortByKey(&keyed);
  std::vector<Eigen::Vector3d> out;
  for (size_t a = 0; a < keyed.size();) {
    size_t b = a;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (; b < keyed.size() && keyed[b].first == keyed[a].first; ++b)
      sum += points[keyed[b].second];
    out.push_back(sum / static_cast<double>(b - a));
    a = b;
  }
  return out;
}

LocalPlane FitLocalPlane(const std::vector<Eigen::Vector3d>& points,
                         const std::vector<int>& indices) {
  LocalPlane plane;
  if (indices.size() < 3) return plane;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i : indices) mean += points[i];
  mean /= static_cast<double>(indices.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (int i : indices) {
    const Eigen::Vector3d d = points[i] - mean;
    scatter.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(scatter);
  const Eigen::Vector3d lambda = eig.eigenvalues().cwiseMax(0.0);  // ascending
  plane.centroid = mean;
  plane.normal = eig.eigenvectors().col(0).normalized();
  const double total = lambda.sum();
  plane.surface_variation = total > 0 ? lambda[0] / total : 1.0 / 3.0;
  plane.neighbours = static_cast<int>(indices.size());
  return plane;
}

RegistrationTarget::RegistrationTarget(
    std::vector<Eigen::Vector3d> points_in_target, int normal_neighbours)
    : tree_(std::move(points_in_target)),
      normal_neighbours_(normal_neighbours),
      normals_(tree_.size(), Eigen::Vector3f::Zero()),
      offsets_(tree_.size(), 0.0),
      variation_(tree_.size(), 0.0f),
      has_plane_(tree_.size(), 0) {
  CHECK_GE(normal_neighbours, 3);
}

void RegistrationTarget::EnsurePlanes(const std::vector<int>& indices,
                                      int threads) {
  // State 2 marks "queued" so a repeated index is computed once.
  std::vector<int> todo;
  for (int i : indices) {
    if (i < 0) continue;
    CHECK_LT(i, size());
    if (has_plane_[i] != 0) continue;
    has_plane_[i] = 2;
    todo.push_back(i);
  }
  ParallelChunks(
      static_cast<int64_t>(todo.size()), ResolveThreadCount(threads),
      [&](int64_t begin, int64_t end) {
        for (int64_t k = begin; k < end; ++k) {
          const int i = todo[k];
          const LocalPlane p = FitLocalPlane(
              points(), tree_.KNearest(points()[i], normal_neighbours_));
          normals_[i] = p.normal.cast<float>();
          // The offset from the float normal, so that the two
          // describe exactly one plane.
          offsets_[i] = normals_[i].cast<double>().dot(
              p.neighbours >= 3 ? p.centroid : points()[i]);
          variation_[i] = p.neighbours >= 3
                              ? static_cast<float>(p.surface_variation)
                              : 1.0f;
        }
      });
  for (int i : todo) has_plane_[i] = 1;
}

const Eigen::Vector3f& RegistrationTarget::normal(int i) const {
  CHECK_EQ(has_plane_[i], 1) << "no plane computed for target point " << i;
  return normals_[i];
}

double RegistrationTarget::plane_offset_m(int i) const {
  CHECK_EQ(has_plane_[i], 1) << "no plane computed for target point " << i;
  return offsets_[i];
}

float RegistrationTarget::surface_variation(int i) const {
  CHECK_EQ(has_plane_[i], 1) << "no plane computed for target point " << i;
  return variation_[i];
}

bool IcpOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (max_correspondence_distances_m.empty()) {
    s << "max_correspondence_distances_m must list at least one gate";
  }
  for (size_t k = 0; k < max_correspondence_distances_m.size(); ++k) {
    const double d = max_correspondence_distances_m[k];
    if (!(d > 0) || !std::isfinite(d)) {
      s << "max_correspondence_distances_m[" << k << "] must be > 0 (got " << d
        << ")";
      break;
    }
  }
  if (!s.str().empty()) {
  } else if (max_iterations_per_stage < 1) {
    s << "max_iterations_per_stage must be >= 1 (got "
      << max_iterations_per_stage << ")";
  } else if (!(min_rotation_step_rad >= 0) || !(min_translation_step_m >= 0)) {
    s << "min_rotation_step_rad and min_translation_step_m must be >= 0";
  } else if (max_source_points < 0) {
    s << "max_source_points must be >= 0 (got " << max_source_points << ")";
  } else if (!(huber_threshold_m >= 0)) {
    s << "huber_threshold_m must be >= 0 (got " << huber_threshold_m << ")";
  } else if (!(trim_fraction > 0 && trim_fraction <= 1)) {
    s << "trim_fraction must be in (0, 1] (got " << trim_fraction << ")";
  } else if (!(max_surface_variation > 0)) {
    s << "max_surface_variation must be > 0 (got " << max_surface_variation
      << ")";
  } else if (min_correspondences < 6) {
    s << "min_correspondences must be >= 6 (got " << min_correspondences << ")";
  } else if (!(min_eigenvalue_ratio >= 0 && min_eigenvalue_ratio < 1)) {
    s << "min_eigenvalue_ratio must be in [0, 1) (got " << min_eigenvalue_ratio
      << ")";
  } else if (num_threads < 0) {
    s << "num_threads must be >= 0 (got " << num_threads << ")";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

const char* ToString(IcpStatus status) {
  switch (status) {
    case IcpStatus::kConverged:
      return "converged";
    case IcpStatus::kNotConverged:
      return "not converged";
    case IcpStatus::kTooFewCorrespondences:
      return "too few correspondences";
    case IcpStatus::kDegenerate:
      return "degenerate geometry";
  }
  return "?";
}

IcpSummary RegisterPointToPlane(
    const std::vector<Eigen::Vector3d>& points_in_source,
    RegistrationTarget* target, const Rigid3d& initial_target_from_source,
    const IcpOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(target != nullptr);
  const int threads = ResolveThreadCount(options.num_threads);
  IcpSummary summary;
  summary.target_from_source = initial_target_from_source;
  auto finish = [&]() {
    summary.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
            .count();
    return summary;
  };
  if (points_in_source.empty() || target->size() == 0) {
    summary.status = IcpStatus::kTooFewCorrespondences;
    summary.message = points_in_source.empty() ? "the source cloud is empty"
                                               : "the target cloud is empty";
    return finish();
  }
  const std::vector<int> picked =
      SeededSubset(Iota(static_cast<int>(points_in_source.size())),
                   options.max_source_points, options.seed);
  std::vector<Eigen::Vector3d> samples;
  samples.reserve(picked.size());
  for (int i : picked) samples.push_back(points_in_source[i]);
  {
    // Queried in Z-order, the tree's nodes stay in cache.
    const std::vector<int> order = SpatialOrder(samples);
    std::vector<Eigen::Vector3d> sorted(samples.size());
    for (size_t k = 0; k < order.size(); ++k) sorted[k] = samples[order[k]];
    samples.swap(sorted);
  }
  summary.source_points_used = static_cast<int>(samples.size());

  Rigid3d t_from_s = initial_target_from_source;
  bool last_converged = false;
  for (const double gate : options.max_correspondence_distances_m) {
    IcpStageSummary stage;
    stage.max_distance_m = gate;
    for (int it = 0; it < options.max_iterations_per_stage; ++it) {
      const Correspondences c =
          Match(samples, target, t_from_s, gate, options, threads);
      const int n = static_cast<int>(c.moved.size());
      stage.correspondences = n;
      stage.rms_m = Rms(c.residual_m);
      if (n < options.min_correspondences) {
        std::ostringstream s;
        s << n << " correspondences within " << gate << " m (of "
          << samples.size() << " source points; at least "
          << options.min_correspondences
          << " needed): is the initial transform close enough, and do the "
             "clouds overlap?";
        summary.status = IcpStatus::kTooFewCorrespondences;
        summary.message = s.str();
        summary.target_from_source = t_from_s;
        summary.stages.push_back(stage);
        return finish();
      }
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
      for (const auto& q : c.moved) centroid += q;
      centroid /= n;
      double lever_sq = 0;
      for (const auto& q : c.moved) lever_sq += (q - centroid).squaredNorm();
      const double lever = std::max(1e-6, std::sqrt(lever_sq / n));
      Eigen::Matrix<double, 6, 6> h = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
      for (int k = 0; k < n; ++k) {
        Eigen::Matrix<double, 6, 1> j;
        j.head<3>() = (c.moved[k] - centroid).cross(c.normal[k]) / lever;
        j.tail<3>() = c.normal[k];
        const double r = c.residual_m[k];
        const double a = std::abs(r);
        const double w =
            options.huber_threshold_m > 0 && a > options.huber_threshold_m
                ? options.huber_threshold_m / a
                : 1.0;
        h.noalias() += w * j * j.transpose();
        g.noalias() += w * r * j;
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig =
          SymmetricEigen<Eigen::Matrix<double, 6, 6>>(h);
      const double lmin = eig.eigenvalues()[0], lmax = eig.eigenvalues()[5];
      if (!(lmax > 0) || lmin < options.min_eigenvalue_ratio * lmax) {
        const Eigen::Matrix<double, 6, 1> weak = eig.eigenvectors().col(0);
        std::ostringstream s;
        s << "the correspondences do not constrain every direction (smallest "
             "/ largest Hessian eigenvalue "
          << (lmax > 0 ? lmin / lmax : 0.0) << " < "
          << options.min_eigenvalue_ratio << "; weakest direction: rotation "
          << weak.head<3>().transpose() << ", translation "
          << weak.tail<3>().transpose()
          << "): one plane or a corridor cannot fix a rigid transform";
        summary.status = IcpStatus::kDegenerate;
        summary.message = s.str();
        summary.target_from_source = t_from_s;
        summary.stages.push_back(stage);
        return finish();
      }
      const Eigen::Matrix<double, 6, 1> step = h.ldlt().solve(-g);
      const Eigen::Vector3d w = step.head<3>() / lever;
      const Eigen::Vector3d v = step.tail<3>();
      const Rigid3d rot = Rigid3d::FromAngleAxis(w, Eigen::Vector3d::Zero());
      const Rigid3d delta(rot.rotation, centroid - rot * centroid + v);
      t_from_s = delta * t_from_s;
      ++stage.iterations;
      ++summary.iterations;
      if (w.norm() < options.min_rotation_step_rad &&
          v.norm() < options.min_translation_step_m) {
        stage.converged = true;
        break;
      }
    }
    last_converged = stage.converged;
    summary.stages.push_back(stage);
  }
  summary.target_from_source = t_from_s;
  const Correspondences final_c =
      Match(samples, target, t_from_s,
            options.max_correspondence_distances_m.back(), options, threads);
  summary.correspondences = static_cast<int>(final_c.moved.size());
  summary.rms_m = Rms(final_c.residual_m);
  summary.inlier_share =
      static_cast<double>(summary.correspondences) / samples.size();
  if (last_converged) {
    summary.status = IcpStatus::kConverged;
  } else {
    summary.status = IcpStatus::kNotConverged;
    std::ostringstream s;
    s << "the last stage (gate "
      << options.max_correspondence_distances_m.back() << " m) took "
      << options.max_iterations_per_stage
      << " steps without the step falling below "
      << options.min_rotation_step_rad << " rad and "
      << options.min_translation_step_m << " m";
    summary.message = s.str();
  }
  return finish();
}

}  // namespace mmcal
