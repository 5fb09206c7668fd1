// Spheres in a lidar cloud: primitives and the candidate detectors
// (calib/spheres/sphere_cloud.h).
#include "calib/spheres/sphere_cloud.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <glog/logging.h>

#include "calib/core/kdtree.h"
#include "calib/core/stats.h"

namespace mmcal {
namespace {

// Four points closer to coplanar than this (|det| over the product of the
// edge lengths, a volume sine) define no sphere.
constexpr double kMinVolumeSine = 1e-6;
// Three points closer to collinear than this (sine of the angle between
// two edges) define no circle.
constexpr double kMinSine = 1e-6;
// RANSAC scores hypotheses on a fixed random subsample of at most this many
// points of large clusters; the final inliers come from all of them.
constexpr int kMaxScoredPoints = 4000;
// The height noise of a point on a plane is its range sigma times |n . ray|;
// this floor keeps grazing points from claiming absurd precision.
constexpr double kMinIncidenceCosine = 0.2;
// Points this far in front of a ball (beyond its top) and within its
// annulus reveal an object between it and the sensor.
constexpr double kMaxObjectGapM = 0.2;

int RandomIndex(std::mt19937_64* rng, int n) {
  return static_cast<int>((*rng)() % static_cast<uint64_t>(n));
}

double Band(const SphereRansacOptions& o, const std::vector<double>* sigmas,
            int i) {
  const double s = sigmas ? (*sigmas)[i] : 0.0;
  return std::max(o.inlier_distance_m, o.inlier_k_sigma * s);
}

Plane3d FacingSensor(Plane3d plane, const Eigen::Vector3d& sensor) {
  if (plane.SignedDistance(sensor) < 0) {
    plane.normal = -plane.normal;
    plane.offset_m = -plane.offset_m;
  }
  return plane;
}

// Inliers of `sphere` among points[indices].
std::vector<int> CollectInliers(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<int>& indices,
                                const Sphere3d& sphere,
                                const SphereRansacOptions& o,
                                const std::vector<double>* sigmas) {
  std::vector<int> out;
  for (int i : indices) {
    if (std::abs(sphere.SignedDistance(points[i])) <= Band(o, sigmas, i))
      out.push_back(i);
  }
  return out;
}

Eigen::Vector3d Centroid(const std::vector<Eigen::Vector3d>& points,
                         const std::vector<int>& indices) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int i : indices) c += points[i];
  return indices.empty() ? c : Eigen::Vector3d(c / indices.size());
}

bool CentreBehind(const Sphere3d& s, const Eigen::Vector3d& surface_point,
                  const Eigen::Vector3d& sensor) {
  return (s.centre - sensor).norm() > (surface_point - sensor).norm();
}

// Mean resultant length of the unit normals (p - c) / |p - c|: 1 for a
// point-like cap, 0 for a full sphere; for a uniformly covered cap of
// half-angle a it is (1 + cos a) / 2.
double MeanResultantLength(const std::vector<Eigen::Vector3d>& points,
                           const std::vector<int>& indices,
                           const Eigen::Vector3d& centre) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (int i : indices) {
    const Eigen::Vector3d d = points[i] - centre;
    if (d.norm() > 0) {
      sum += d.normalized();
      ++n;
    }
  }
  return n > 0 ? sum.norm() / n : 1.0;
}

}  // namespace

std::optional<Sphere3d> SphereThrough4Points(const Eigen::Vector3d& p0,
                                             const Eigen::Vector3d& p1,
                                             const Eigen::Vector3d& p2,
                                             const Eigen::Vector3d& p3) {
  // With q_i = p_i - p0 and c' = c - p0: 2 q_i . c' = |q_i|^2, i = 1..3.
  Eigen::Matrix3d a;
  a.row(0) = (p1 - p0).transpose();
  a.row(1) = (p2 - p0).transpose();
  a.row(2) = (p3 - p0).transpose();
  const double scale = a.row(0).norm() * a.row(1).norm() * a.row(2).norm();
  if (!(scale > 0) || std::abs(a.determinant()) < kMinVolumeSine * scale)
    return std::nullopt;
  const Eigen::Vector3d b(a.row(0).squaredNorm(), a.row(1).squaredNorm(),
                          a.row(2).squaredNorm());
  const Eigen::Vector3d c = a.partialPivLu().solve(0.5 * b);
  Sphere3d s;
  s.centre = p0 + c;
  s.radius_m = c.norm();
  if (!s.centre.allFinite()) return std::nullopt;
  return s;
}

int SphereCentresThrough3Points(const Eigen::Vector3d& p0,
                                const Eigen::Vector3d& p1,
                                const Eigen::Vector3d& p2, double radius_m,
                                Eigen::Vector3d centres[2]) {
  const Eigen::Vector3d a = p1 - p0, b = p2 - p0;
  const Eigen::Vector3d n = a.cross(b);
  const double n2 = n.squaredNorm();
  if (!(n2 > 0) || std::sqrt(n2) < kMinSine * a.norm() * b.norm()) return 0;
  // Circumcentre: p0 + ((|a|^2 b - |b|^2 a) x (a x b)) / (2 |a x b|^2).
  const Eigen::Vector3d offset =
      (a.squaredNorm() * b - b.squaredNorm() * a).cross(n) / (2.0 * n2);
  const double rho2 = offset.squaredNorm();
  const double h2 = radius_m * radius_m - rho2;
  if (h2 < 0) return 0;
  const Eigen::Vector3d unit_n = n / std::sqrt(n2);
  const double h = std::sqrt(h2);
  centres[0] = p0 + offset + h * unit_n;
  centres[1] = p0 + offset - h * unit_n;
  return 2;
}

std::optional<Sphere3d> FitSphereAlgebraic(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<int>& indices) {
  if (indices.size() < 4) return std::nullopt;
  const Eigen::Vector3d mean = Centroid(points, indices);
  // |q|^2 + D . q + E = 0 for q = p - mean: rows [q 1] x = -|q|^2.
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  for (int i : indices) {
    const Eigen::Vector3d q = points[i] - mean;
    const Eigen::Vector4d row(q.x(), q.y(), q.z(), 1.0);
    ata += row * row.transpose();
    atb -= row * q.squaredNorm();
  }
  Eigen::LDLT<Eigen::Matrix4d> ldlt(ata);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-14))
    return std::nullopt;
  const Eigen::Vector4d x = ldlt.solve(atb);
  const Eigen::Vector3d c = -0.5 * x.head<3>();
  const double r2 = c.squaredNorm() - x(3);
  if (!(r2 > 0) || !c.allFinite()) return std::nullopt;
  Sphere3d s;
  s.centre = mean + c;
  s.radius_m = std::sqrt(r2);
  return s;
}

GeometricSphereFit RefineSphereGeometric(
    const std::vector<Eigen::Vector3d>& points, const std::vector<int>& indices,
    const Sphere3d& initial, bool fix_radius,
    const std::vector<double>* weights, int max_iterations) {
  GeometricSphereFit fit;
  fit.sphere = initial;
  const int num_unknowns = fix_radius ? 3 : 4;
  if (static_cast<int>(indices.size()) < num_unknowns) return fit;
  auto cost_of = [&](const Sphere3d& s) {
    double c = 0.0;
    for (int i : indices) {
      const double w = weights ? (*weights)[i] : 1.0;
      const double e = s.SignedDistance(points[i]);
      c += w * e * e;
    }
    return c;
  };
  double cost = cost_of(fit.sphere);
  double lambda = 1e-4;
  for (int it = 0; it < max_iterations; ++it) {
    fit.iterations = it + 1;
    Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
    Eigen::Vector4d jte = Eigen::Vector4d::Zero();
    for (int i : indices) {
      const Eigen::Vector3d d = points[i] - fit.sphere.centre;
      const double dist = d.norm();
      if (!(dist > 0)) continue;
      const double w = weights ? (*weights)[i] : 1.0;
      Eigen::Vector4d j;
      j.head<3>() = -d / dist;
      j(3) = -1.0;
      const double e = dist - fit.sphere.radius_m;
      jtj += w * j * j.transpose();
      jte += w * j * e;
    }
    if (fix_radius) {
      jtj.row(3).setZero();
      jtj.col(3).setZero();
      jtj(3, 3) = 1.0;
      jte(3) = 0.0;
    }
    bool improved = false;
    for (int attempt = 0; attempt < 10 && !improved; ++attempt) {
      Eigen::Matrix4d damped = jtj;
      damped.diagonal() += lambda * jtj.diagonal().cwiseMax(1e-12);
      Eigen::LDLT<Eigen::Matrix4d> ldlt(damped);
      if (ldlt.info() != Eigen::Success) return fit;
      const Eigen::Vector4d step = -ldlt.solve(jte);
      if (!step.allFinite()) return fit;
      Sphere3d next = fit.sphere;
      next.centre += step.head<3>();
      if (!fix_radius) next.radius_m += step(3);
      const double next_cost = cost_of(next);
      if (next_cost <= cost) {
        const double scale = std::max(1.0, fit.sphere.radius_m);
        const bool converged = step.norm() < 1e-12 * scale;
        fit.sphere = next;
        cost = next_cost;
        lambda = std::max(lambda * 0.1, 1e-12);
        improved = true;
        if (converged) it = max_iterations;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) break;  // no descent: at the minimum
  }
  if (!fit.sphere.centre.allFinite() || !(fit.sphere.radius_m > 0)) return fit;
  double sum2 = 0.0;
  for (int i : indices)
    sum2 += std::pow(fit.sphere.SignedDistance(points[i]), 2);
  fit.rms_m = std::sqrt(sum2 / indices.size());
  fit.ok = true;
  return fit;
}

bool SphereRansacOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(radius_m >= 0 && std::isfinite(radius_m))) {
    s << "radius_m must be finite and >= 0 (0: free)";
  } else if (!(min_radius_m >= 0 && max_radius_m > min_radius_m)) {
    s << "need 0 <= min_radius_m < max_radius_m";
  } else if (!(inlier_distance_m >= 0 && inlier_k_sigma >= 0 &&
               (inlier_distance_m > 0 || inlier_k_sigma > 0))) {
    s << "inlier_distance_m and inlier_k_sigma must be >= 0, one > 0";
  } else if (iterations < 1) {
    s << "iterations must be >= 1";
  } else if (min_inliers < 4) {
    s << "min_inliers must be >= 4";
  } else if (!sensor_in_cloud.allFinite()) {
    s << "sensor_in_cloud must be finite";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

namespace {

// The scoring subsample: the indices, or kMaxScoredPoints of them drawn by
// a partial Fisher-Yates shuffle.
std::vector<int> ScoringSubsample(const std::vector<int>& indices,
                                  std::mt19937_64* rng) {
  const int n = static_cast<int>(indices.size());
  std::vector<int> scored = indices;
  if (n > kMaxScoredPoints) {
    for (int k = 0; k < kMaxScoredPoints; ++k)
      std::swap(scored[k], scored[k + RandomIndex(rng, n - k)]);
    scored.resize(kMaxScoredPoints);
  }
  return scored;
}

// RANSAC's best hypothesis so far: the most inliers among the scored
// points, then the smallest sum of their squared distances; hypotheses of
// a radius outside the range are not scored.
struct SphereHypotheses {
  SphereHypotheses(const std::vector<Eigen::Vector3d>& points,
                   const std::vector<int>& scored,
                   const SphereRansacOptions& options,
                   const std::vector<double>* sigmas)
      : points(points), scored(scored), options(options), sigmas(sigmas) {}

  const std::vector<Eigen::Vector3d>& points;
  const std::vector<int>& scored;
  const SphereRansacOptions& options;
  const std::vector<double>* sigmas;
  int best_count = -1;
  double best_sum2 = 0.0;
  Sphere3d best;

  bool RadiusOk(double r) const {
    return options.radius_m > 0 ||
           (r >= options.min_radius_m && r <= options.max_radius_m);
  }
  void Score(const Sphere3d& s) {
    if (!RadiusOk(s.radius_m)) return;
    int count = 0;
    double sum2 = 0.0;
    for (int i : scored) {
      const double e = std::abs(s.SignedDistance(points[i]));
      if (e <= Band(options, sigmas, i)) {
        ++count;
        sum2 += e * e;
      }
    }
    if (count > best_count || (count == best_count && sum2 < best_sum2)) {
      best_count = count;
      best_sum2 = sum2;
      best = s;
    }
  }
};

// One RANSAC iteration: a minimal sample of distinct points (3 for a known
// radius, 4 otherwise) and its spheres (both centres for a known radius),
// those whose centre is not behind the sample's surface dropped when
// centre_behind_surface.
void ScoreMinimalSample(const std::vector<int>& indices, std::mt19937_64* rng,
                        SphereHypotheses* hypotheses) {
  const std::vector<Eigen::Vector3d>& points = hypotheses->points;
  const SphereRansacOptions& options = hypotheses->options;
  const bool known = options.radius_m > 0;
  const int sample_size = known ? 3 : 4;
  const int n = static_cast<int>(indices.size());
  int pick[4];
  for (int k = 0; k < sample_size; ++k) {
    bool fresh = false;
    while (!fresh) {
      pick[k] = indices[RandomIndex(rng, n)];
      fresh = true;
      for (int q = 0; q < k; ++q) fresh = fresh && pick[q] != pick[k];
    }
  }
  const Eigen::Vector3d mean =
      known ? Eigen::Vector3d(
                  (points[pick[0]] + points[pick[1]] + points[pick[2]]) / 3.0)
            : Eigen::Vector3d((points[pick[0]] + points[pick[1]] +
                               points[pick[2]] + points[pick[3]]) /
                              4.0);
  if (known) {
    Eigen::Vector3d centres[2];
    const int m =
        SphereCentresThrough3Points(points[pick[0]], points[pick[1]],
                                    points[pick[2]], options.radius_m, centres);
    for (int k = 0; k < m; ++k) {
      Sphere3d s{centres[k], options.radius_m};
      if (options.centre_behind_surface &&
          !CentreBehind(s, mean, options.sensor_in_cloud))
        continue;
      hypotheses->Score(s);
    }
  } else {
    const std::optional<Sphere3d> s = SphereThrough4Points(
        points[pick[0]], points[pick[1]], points[pick[2]], points[pick[3]]);
    if (!s) return;
    if (options.centre_behind_surface &&
        !CentreBehind(*s, mean, options.sensor_in_cloud))
      return;
    hypotheses->Score(*s);
  }
}

// Refit on the inliers among all the indices, three rounds (the band moves
// with the sphere).
void RefitOnAllInliers(const std::vector<Eigen::Vector3d>& points,
                       const std::vector<int>& indices,
                       const SphereRansacOptions& options,
                       const std::vector<double>* range_sigmas_m,
                       Sphere3d* sphere, std::vector<int>* inliers) {
  const bool known = options.radius_m > 0;
  *inliers = CollectInliers(points, indices, *sphere, options, range_sigmas_m);
  for (int round = 0; round < 3; ++round) {
    const GeometricSphereFit fit =
        RefineSphereGeometric(points, *inliers, *sphere, known);
    if (!fit.ok) break;
    *sphere = fit.sphere;
    *inliers =
        CollectInliers(points, indices, *sphere, options, range_sigmas_m);
  }
}

// Why the refitted sphere is not taken, "" when it is: too few inliers, a
// radius out of range, or seen from inside.
std::string RefitProblem(const std::vector<Eigen::Vector3d>& points,
                         const Sphere3d& sphere,
                         const std::vector<int>& inliers,
                         const SphereHypotheses& hypotheses,
                         const SphereRansacOptions& options) {
  std::ostringstream s;
  if (static_cast<int>(inliers.size()) < options.min_inliers) {
    s << "best sphere has " << inliers.size() << " inliers (< "
      << options.min_inliers << ")";
  } else if (!hypotheses.RadiusOk(sphere.radius_m)) {
    s << "refitted radius " << sphere.radius_m << " m outside ["
      << options.min_radius_m << ", " << options.max_radius_m << "]";
  } else if (options.centre_behind_surface &&
             !CentreBehind(sphere, Centroid(points, inliers),
                           options.sensor_in_cloud)) {
    s << "refitted sphere is seen from inside";
  }
  return s.str();
}

}  // namespace

// In steps: the scoring subsample, the minimal-sample hypotheses, the refit
// on all inliers and the verdict.
SphereRansacResult RansacSphere(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<int>& indices,
                                const SphereRansacOptions& options,
                                const std::vector<double>* range_sigmas_m) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  if (range_sigmas_m) CHECK_EQ(range_sigmas_m->size(), points.size());
  SphereRansacResult result;
  const bool known = options.radius_m > 0;
  const int sample_size = known ? 3 : 4;
  const int n = static_cast<int>(indices.size());
  if (n < std::max(sample_size, options.min_inliers)) {
    std::ostringstream s;
    s << "too few points for a sphere: " << n << " (at least "
      << std::max(sample_size, options.min_inliers) << ")";
    result.message = s.str();
    return result;
  }
  std::mt19937_64 rng(options.seed);
  const std::vector<int> scored = ScoringSubsample(indices, &rng);
  SphereHypotheses hypotheses(points, scored, options, range_sigmas_m);
  for (int it = 0; it < options.iterations; ++it)
    ScoreMinimalSample(indices, &rng, &hypotheses);
  if (hypotheses.best_count < 0) {
    result.message = "no sphere hypothesis of plausible radius";
    return result;
  }
  Sphere3d sphere = hypotheses.best;
  std::vector<int> inliers;
  RefitOnAllInliers(points, indices, options, range_sigmas_m, &sphere,
                    &inliers);
  result.sphere = sphere;
  result.inliers = inliers;
  double sum2 = 0.0;
  for (int i : inliers) sum2 += std::pow(sphere.SignedDistance(points[i]), 2);
  result.rms_m = inliers.empty() ? 0.0 : std::sqrt(sum2 / inliers.size());
  const std::string problem =
      RefitProblem(points, sphere, inliers, hypotheses, options);
  result.message = problem.empty() ? "ok" : problem;
  result.ok = problem.empty();
  return result;
}

bool EuclideanClusterOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(tolerance_m > 0 && std::isfinite(tolerance_m))) {
    s << "tolerance_m must be > 0";
  } else if (!(tolerance_per_m >= 0 && std::isfinite(tolerance_per_m))) {
    s << "tolerance_per_m must be >= 0";
  } else if (min_points < 1 || max_points < min_points) {
    s << "need 1 <= min_points <= max_points";
  } else if (!sensor_in_cloud.allFinite()) {
    s << "sensor_in_cloud must be finite";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

std::vector<std::vector<int>> EuclideanClusters(
    const std::vector<Eigen::Vector3d>& points, const std::vector<int>& indices,
    const EuclideanClusterOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  std::vector<Eigen::Vector3d> subset;
  subset.reserve(indices.size());
  for (int i : indices) subset.push_back(points[i]);
  const KdTree3d tree(subset);
  const int n = static_cast<int>(subset.size());
  std::vector<char> seen(n, 0);
  std::vector<std::vector<int>> clusters;
  std::vector<int> queue;
  for (int start = 0; start < n; ++start) {
    if (seen[start]) continue;
    seen[start] = 1;
    queue.assign(1, start);
    for (size_t head = 0; head < queue.size(); ++head) {
      const Eigen::Vector3d& p = subset[queue[head]];
      const double tol =
          options.tolerance_m +
          options.tolerance_per_m * (p - options.sensor_in_cloud).norm();
      for (int k : tree.WithinRadius(p, tol)) {
        if (seen[k]) continue;
        seen[k] = 1;
        queue.push_back(k);
      }
    }
    const int size = static_cast<int>(queue.size());
    if (size < options.min_points || size > options.max_points) continue;
    std::vector<int> cluster;
    cluster.reserve(size);
    for (int k : queue) cluster.push_back(indices[k]);
    std::sort(cluster.begin(), cluster.end());
    clusters.push_back(std::move(cluster));
  }
  std::stable_sort(clusters.begin(), clusters.end(),
                   [](const std::vector<int>& a, const std::vector<int>& b) {
                     return a.size() > b.size();
                   });
  return clusters;
}

std::vector<double> RangeSigmas(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<double>& given,
                                const RangeNoiseModel& noise,
                                const Eigen::Vector3d& sensor_in_cloud) {
  if (!given.empty()) {
    CHECK_EQ(given.size(), points.size());
    return given;
  }
  std::vector<double> out(points.size());
  for (size_t i = 0; i < points.size(); ++i)
    out[i] = noise.Sigma((points[i] - sensor_in_cloud).norm());
  return out;
}

LidarSphereDetectionOptions LidarSphereDetectionOptions::BallsOnWalls(
    double radius_m) {
  LidarSphereDetectionOptions o;
  o.radius_m = radius_m;
  o.min_radius_m = 0.5 * radius_m;
  o.max_radius_m = 2.0 * radius_m;
  // Walls at 1.5-3 m have range sigmas of 15-30 mm: a 6 cm band keeps the
  // wall (and the ball, at most 2 r = 4 cm proud of it) in one plane.
  o.planes.inlier_distance_m = 0.06;
  o.planes.min_inliers = 2000;
  o.planes.max_planes = 8;
  o.planes.normal_cluster_radius_m = 0.10;
  o.plane_sample_step = 8;
  o.plane_sample_gap_m = 0.10;
  o.detect_off_plane_clusters = false;
  o.detect_wall_bumps = true;
  return o;
}

LidarSphereDetectionOptions LidarSphereDetectionOptions::FreeSpheres(
    double min_radius_m, double max_radius_m, const RangeNoiseModel& noise) {
  LidarSphereDetectionOptions o;
  o.radius_m = min_radius_m == max_radius_m ? min_radius_m : 0.0;
  o.min_radius_m =
      min_radius_m == max_radius_m ? 0.5 * min_radius_m : min_radius_m;
  o.max_radius_m =
      min_radius_m == max_radius_m ? 2.0 * max_radius_m : max_radius_m;
  o.noise = noise;
  o.planes.inlier_distance_m = std::max(0.03, 2.5 * noise.near_sigma_m);
  o.planes.min_inliers = 300;
  o.planes.normal_cluster_radius_m = std::max(0.2, 0.2 * max_radius_m);
  o.clusters.tolerance_m = std::max(0.1, 0.3 * max_radius_m);
  o.clusters.tolerance_per_m = 0.02;
  o.clusters.min_points = 20;
  o.ransac.inlier_distance_m = std::max(0.02, 2.0 * noise.near_sigma_m);
  o.ransac.inlier_k_sigma = 2.5;
  o.ransac.min_inliers = 20;
  o.ransac.iterations = 2000;
  o.detect_off_plane_clusters = true;
  o.detect_wall_bumps = false;
  return o;
}

bool LidarSphereDetectionOptions::Check(std::string* why) const {
  std::ostringstream s;
  std::string sub;
  if (!(radius_m >= 0 && std::isfinite(radius_m))) {
    s << "radius_m must be finite and >= 0 (0: free)";
  } else if (!(min_radius_m >= 0 && max_radius_m > min_radius_m &&
               std::isfinite(max_radius_m))) {
    s << "need 0 <= min_radius_m < max_radius_m < inf";
  } else if (!noise.Check(&sub)) {
    s << "noise: " << sub;
  } else if (!sensor_in_cloud.allFinite()) {
    s << "sensor_in_cloud must be finite";
  } else if (find_planes && !planes.Check(&sub)) {
    s << "planes: " << sub;
  } else if (plane_sample_step < 1) {
    s << "plane_sample_step must be >= 1";
  } else if (!(plane_sample_gap_m > 0)) {
    s << "plane_sample_gap_m must be > 0";
  } else if (detect_off_plane_clusters && !clusters.Check(&sub)) {
    s << "clusters: " << sub;
  } else if (max_spheres_per_cluster < 1) {
    s << "max_spheres_per_cluster must be >= 1";
  } else if (!(max_rms_k_sigma > 0)) {
    s << "max_rms_k_sigma must be > 0";
  } else if (!(min_cap_half_angle_deg >= 0 && min_cap_half_angle_deg < 90)) {
    s << "min_cap_half_angle_deg must be in [0, 90)";
  } else if (detect_wall_bumps && !(radius_m > 0)) {
    s << "detect_wall_bumps needs a known radius_m";
  } else if (detect_wall_bumps && !find_planes) {
    s << "detect_wall_bumps needs find_planes";
  } else if (!(bump_min_z > 0) || bump_min_points < 1 ||
             !(bump_front_k_sigma > 0) || !(bump_neighbourhood_radii > 1) ||
             max_candidates < 1) {
    s << "bump_min_z > 0, bump_min_points >= 1, bump_front_k_sigma > 0, "
         "bump_neighbourhood_radii > 1 and max_candidates >= 1 needed";
  } else if (!(bump_annulus_inner_radii >= 1 &&
               bump_annulus_outer_radii > bump_annulus_inner_radii) ||
             bump_annulus_sectors < 1 || !(bump_max_annulus_z > 0) ||
             bump_min_sector_points < 0) {
    s << "need 1 <= bump_annulus_inner_radii < bump_annulus_outer_radii, "
         "bump_annulus_sectors >= 1 and bump_max_annulus_z > 0";
  } else {
    SphereRansacOptions r = ransac;
    r.radius_m = radius_m;
    r.min_radius_m = min_radius_m;
    r.max_radius_m = max_radius_m;
    if (detect_off_plane_clusters && !r.Check(&sub)) s << "ransac: " << sub;
  }
  if (why) *why = s.str();
  return s.str().empty();
}

namespace {

// Planes of the cloud, segmented on a subsample and extended to all points.
void FindPlanes(const std::vector<Eigen::Vector3d>& points,
                const LidarSphereDetectionOptions& options,
                LidarSphereDetection* out) {
  const int n = static_cast<int>(points.size());
  const int step = options.plane_sample_step;
  std::vector<int> sample_to_point;
  std::vector<Eigen::Vector3d> sample;
  for (int i = 0; i < n; i += step) {
    sample_to_point.push_back(i);
    sample.push_back(points[i]);
  }
  std::vector<SegmentedPlane> planes = SegmentPlanes(sample, options.planes);
  std::vector<int> owner(n, -1);
  for (size_t j = 0; j < planes.size(); ++j) {
    for (int& k : planes[j].inliers) {
      k = sample_to_point[k];
      owner[k] = static_cast<int>(j);
    }
  }
  if (step > 1 && !planes.empty()) {
    // Every other point joins the nearest plane whose band holds it and
    // whose sampled inliers lie within the gap.
    std::vector<std::unique_ptr<KdTree3d>> trees;
    for (const SegmentedPlane& p : planes) {
      std::vector<Eigen::Vector3d> q;
      for (int i : p.inliers) q.push_back(points[i]);
      trees.push_back(std::make_unique<KdTree3d>(std::move(q)));
    }
    const double band = options.planes.inlier_distance_m;
    const double gap2 = std::pow(options.plane_sample_gap_m, 2);
    for (int i = 0; i < n; ++i) {
      if (i % step == 0) continue;
      int best = -1;
      double best_d = band;
      for (size_t j = 0; j < planes.size(); ++j) {
        const double d = std::abs(planes[j].plane.SignedDistance(points[i]));
        if (d > best_d) continue;
        double g2 = 0.0;
        if (trees[j]->Nearest(points[i], &g2) < 0 || g2 > gap2) continue;
        best = static_cast<int>(j);
        best_d = d;
      }
      owner[i] = best;
    }
    for (auto& p : planes) p.inliers.clear();
    for (int i = 0; i < n; ++i)
      if (owner[i] >= 0) planes[owner[i]].inliers.push_back(i);
    for (auto& p : planes) {
      p.plane = FitPlane(points, p.inliers);
      p.rms_m = PlaneRms(points, p.inliers, p.plane);
    }
  }
  for (auto& p : planes)
    p.plane = FacingSensor(p.plane, options.sensor_in_cloud);
  out->off_plane.clear();
  for (int i = 0; i < n; ++i)
    if (owner[i] < 0) out->off_plane.push_back(i);
  out->planes = std::move(planes);
}

// The support regrown from the whole cloud: the points within the inlier
// band of the sphere, and the sphere refitted on them, two rounds. The
// cloud's tree is built on first use.
void RegrowSupport(const std::vector<Eigen::Vector3d>& points,
                   const std::vector<double>& sigmas,
                   const SphereRansacOptions& ransac, double max_sigma,
                   bool known_radius, std::unique_ptr<KdTree3d>* all_tree,
                   Sphere3d* sphere, std::vector<int>* support) {
  if (!*all_tree) *all_tree = std::make_unique<KdTree3d>(points);
  const double reach =
      sphere->radius_m +
      std::max(ransac.inlier_distance_m, ransac.inlier_k_sigma * max_sigma);
  std::vector<int> near = (*all_tree)->WithinRadius(sphere->centre, reach);
  std::sort(near.begin(), near.end());
  for (int round = 0; round < 2; ++round) {
    std::vector<int> grown;
    for (int i : near) {
      if (std::abs(sphere->SignedDistance(points[i])) <=
          std::max(ransac.inlier_distance_m, ransac.inlier_k_sigma * sigmas[i]))
        grown.push_back(i);
    }
    const GeometricSphereFit fit =
        RefineSphereGeometric(points, grown, *sphere, known_radius);
    if (!fit.ok) break;
    *sphere = fit.sphere;
    *support = grown;
  }
}

// Why a cluster's sphere is no candidate, "" when it is one: a free radius
// out of range, a geometric RMS (*rms_m) above max_rms_k_sigma times the
// support's median range sigma (and above the inlier distance), or a cap
// too narrow to fix the radius.
std::string ClusterSphereProblem(const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<double>& sigmas,
                                 const Sphere3d& sphere,
                                 const std::vector<int>& support,
                                 const LidarSphereDetectionOptions& options,
                                 const SphereRansacOptions& ransac,
                                 double* rms_m) {
  double sum2 = 0.0;
  std::vector<double> support_sigmas;
  for (int i : support) {
    sum2 += std::pow(sphere.SignedDistance(points[i]), 2);
    support_sigmas.push_back(sigmas[i]);
  }
  const double rms = std::sqrt(sum2 / std::max<size_t>(1, support.size()));
  *rms_m = rms;
  // The support's median range sigma (0 for an empty support, which
  // RANSAC's min_inliers rules out).
  const double sigma =
      support_sigmas.empty() ? 0.0 : MedianInPlace(&support_sigmas);
  const double resultant = MeanResultantLength(points, support, sphere.centre);
  // A uniform cap of half-angle a has mean resultant (1 + cos a) / 2.
  const double max_cap_resultant =
      std::cos(options.min_cap_half_angle_deg * M_PI / 180.0);
  const double cap_resultant = 0.5 * (1.0 + max_cap_resultant);
  std::ostringstream reason;
  if (options.radius_m == 0 && (sphere.radius_m < options.min_radius_m ||
                                sphere.radius_m > options.max_radius_m)) {
    reason << "radius " << sphere.radius_m << " m out of range";
  } else if (rms > options.max_rms_k_sigma * std::max(sigma, 1e-9) &&
             rms > ransac.inlier_distance_m) {
    reason << "RMS " << rms << " m > " << options.max_rms_k_sigma << " x sigma "
           << sigma << " m";
  } else if (resultant > cap_resultant) {
    reason << "cap too narrow (mean resultant " << resultant << ")";
  }
  return reason.str();
}

// Detector 1, per cluster: RANSAC, the support regrown (regrow_support),
// the sphere accepted or its rejection noted, then RANSAC again on what
// it did not take, up to max_spheres_per_cluster times.
void DetectOffPlaneClusters(const std::vector<Eigen::Vector3d>& points,
                            const LidarSphereDetectionOptions& options,
                            LidarSphereDetection* out) {
  const std::vector<double>& sigmas = out->range_sigmas_m;
  EuclideanClusterOptions cluster_options = options.clusters;
  cluster_options.sensor_in_cloud = options.sensor_in_cloud;
  const std::vector<std::vector<int>> clusters =
      EuclideanClusters(points, out->off_plane, cluster_options);
  out->num_clusters = static_cast<int>(clusters.size());
  SphereRansacOptions ransac = options.ransac;
  ransac.radius_m = options.radius_m;
  ransac.min_radius_m = options.min_radius_m;
  ransac.max_radius_m = options.max_radius_m;
  ransac.sensor_in_cloud = options.sensor_in_cloud;
  std::unique_ptr<KdTree3d> all_tree;  // for regrowing, built when needed
  double max_sigma = 0.0;
  for (double s : sigmas) max_sigma = std::max(max_sigma, s);
  for (size_t c = 0; c < clusters.size(); ++c) {
    std::vector<int> remaining = clusters[c];
    for (int k = 0; k < options.max_spheres_per_cluster; ++k) {
      ransac.seed = options.ransac.seed + 7919 * c + k;
      SphereRansacResult r = RansacSphere(points, remaining, ransac, &sigmas);
      std::ostringstream why;
      why << "cluster " << c << " (" << clusters[c].size() << " points)";
      if (!r.ok) {
        if (k == 0) out->rejections.push_back(why.str() + ": " + r.message);
        break;
      }
      Sphere3d sphere = r.sphere;
      std::vector<int> support = r.inliers;
      if (options.regrow_support) {
        RegrowSupport(points, sigmas, ransac, max_sigma, options.radius_m > 0,
                      &all_tree, &sphere, &support);
      }
      double rms = 0.0;
      const std::string problem = ClusterSphereProblem(
          points, sigmas, sphere, support, options, ransac, &rms);
      if (!problem.empty()) {
        out->rejections.push_back(
            why.str() + ": sphere r = " + std::to_string(sphere.radius_m) +
            " m, " + problem);
      } else {
        LidarSphereCandidate cand;
        cand.source = LidarSphereSource::kOffPlaneCluster;
        cand.sphere = sphere;
        cand.support = support;
        cand.score = static_cast<double>(support.size());
        cand.rms_m = rms;
        cand.cluster = static_cast<int>(c);
        out->candidates.push_back(std::move(cand));
      }
      // Look again in what this sphere did not take.
      std::vector<int> rest;
      std::set_difference(remaining.begin(), remaining.end(), r.inliers.begin(),
                          r.inliers.end(), std::back_inserter(rest));
      remaining.swap(rest);
      if (static_cast<int>(remaining.size()) < ransac.min_inliers) break;
    }
  }
}

// For each point the plane it is an inlier of, -1 for none.
std::vector<int> PlaneOwners(size_t num_points,
                             const std::vector<SegmentedPlane>& planes) {
  std::vector<int> owner(num_points, -1);
  for (size_t j = 0; j < planes.size(); ++j)
    for (int i : planes[j].inliers) owner[i] = static_cast<int>(j);
  return owner;
}

// A bump on a wall: its disc statistic, the wall (index into the planes),
// the ball's centre and the disc's points (indices into the cloud).
struct WallBump {
  double z;
  int plane;
  Eigen::Vector3d centre;
  std::vector<int> disc;
};

// The slab in front of one wall: its inliers and stray points (on no other
// plane) with heights in [-k s, 2 r + k s], s the height's sigma, and their
// feet (projections onto the plane).
struct WallSlab {
  std::vector<int> points;  // indices into the cloud
  std::vector<double> height, height_sigma;
  std::vector<Eigen::Vector3d> feet;
};

WallSlab SlabInFrontOf(const std::vector<Eigen::Vector3d>& points,
                       const std::vector<double>& sigmas,
                       const std::vector<int>& owner, int wall,
                       const Plane3d& plane,
                       const LidarSphereDetectionOptions& options) {
  const double r = options.radius_m;
  const double k = options.bump_front_k_sigma;
  const Eigen::Vector3d& n = plane.normal;
  WallSlab slab;
  for (size_t i = 0; i < points.size(); ++i) {
    if (owner[i] >= 0 && owner[i] != wall) continue;
    const double h = plane.SignedDistance(points[i]);
    const Eigen::Vector3d ray = points[i] - options.sensor_in_cloud;
    const double cosine =
        std::max(kMinIncidenceCosine, std::abs(n.dot(ray.normalized())));
    const double s = sigmas[i] * cosine;
    if (h < -k * s || h > 2 * r + k * s) continue;
    slab.points.push_back(static_cast<int>(i));
    slab.height.push_back(h);
    slab.height_sigma.push_back(s);
  }
  slab.feet.reserve(slab.points.size());
  for (size_t q = 0; q < slab.points.size(); ++q)
    slab.feet.push_back(points[slab.points[q]] - slab.height[q] * n);
  return slab;
}

// The bump statistics on one wall's slab: the normalised mean height of a
// ball-sized disc, and the largest over the annulus sectors around it.
class BumpScorer {
 public:
  BumpScorer(const WallSlab& slab, const std::vector<Eigen::Vector3d>& points,
             const Plane3d& plane, const LidarSphereDetectionOptions& options)
      : slab_(slab),
        points_(points),
        n_(plane.normal),
        options_(options),
        r_(options.radius_m),
        tree_(slab.feet),
        // An in-plane basis for the annulus sectors.
        e1_(n_.unitOrthogonal()),
        e2_(n_.cross(e1_)),
        inner_(options.bump_annulus_inner_radii * r_),
        outer_(options.bump_annulus_outer_radii * r_),
        num_sectors_(options.bump_annulus_sectors) {}

  // The disc statistic at an in-plane position, the disc (indices into the
  // slab) and the centroid of its feet weighted by their positive heights.
  double DiscZ(const Eigen::Vector3d& foot, std::vector<int>* disc,
               Eigen::Vector3d* centroid) const {
    *disc = tree_.WithinRadius(foot, r_);
    double sum_hw = 0.0, sum_w = 0.0, sum_pos = 0.0;
    Eigen::Vector3d weighted = Eigen::Vector3d::Zero();
    for (int d : *disc) {
      const double w = 1.0 / (slab_.height_sigma[d] * slab_.height_sigma[d]);
      sum_hw += slab_.height[d] * w;
      sum_w += w;
      const double pos = std::max(0.0, slab_.height[d]);
      weighted += pos * slab_.feet[d];
      sum_pos += pos;
    }
    *centroid = sum_pos > 0 ? Eigen::Vector3d(weighted / sum_pos) : foot;
    return sum_w > 0 ? sum_hw / std::sqrt(sum_w) : 0.0;
  }

  // The largest normalised mean height over the annulus sectors (infinite
  // when more than one sector has too few points). The ball shades the
  // wall behind it, away from the sensor: points whose rays pass within
  // `inner` of the ball's centre are left out, and one sector (the
  // shadow's) may be empty.
  double AnnulusMaxZ(const Eigen::Vector3d& foot) const {
    std::vector<double> sum_hw(num_sectors_, 0.0), sum_w(num_sectors_, 0.0);
    std::vector<int> count(num_sectors_, 0);
    const Eigen::Vector3d centre = foot + r_ * n_;
    const Eigen::Vector3d to_centre = centre - options_.sensor_in_cloud;
    for (int d : tree_.WithinRadius(foot, outer_)) {
      const Eigen::Vector3d v = slab_.feet[d] - foot;
      if (v.norm() <= inner_) continue;
      const Eigen::Vector3d u =
          (points_[slab_.points[d]] - options_.sensor_in_cloud).normalized();
      if ((to_centre - u.dot(to_centre) * u).norm() <= inner_) continue;
      double angle = std::atan2(v.dot(e2_), v.dot(e1_));
      if (angle < 0) angle += 2 * M_PI;
      const int s =
          std::min(num_sectors_ - 1,
                   static_cast<int>(angle / (2 * M_PI) * num_sectors_));
      const double w = 1.0 / (slab_.height_sigma[d] * slab_.height_sigma[d]);
      sum_hw[s] += slab_.height[d] * w;
      sum_w[s] += w;
      ++count[s];
    }
    double worst = 0.0;
    int sparse = 0;
    for (int s = 0; s < num_sectors_; ++s) {
      if (count[s] < options_.bump_min_sector_points) {
        ++sparse;
        continue;
      }
      worst = std::max(worst, sum_hw[s] / std::sqrt(sum_w[s]));
    }
    return sparse > 1 ? std::numeric_limits<double>::infinity() : worst;
  }

  // The bumps of this wall (index `wall`): seeded at the points on a
  // ball's front half, re-centred on the bump and judged there, the
  // annulus around it flat.
  void FindBumps(int wall, std::vector<WallBump>* bumps) const {
    for (size_t q = 0; q < slab_.points.size(); ++q) {
      if (slab_.height[q] < r_) continue;
      std::vector<int> disc;
      Eigen::Vector3d centroid;
      if (DiscZ(slab_.feet[q], &disc, &centroid) < options_.bump_min_z)
        continue;
      const Eigen::Vector3d foot = centroid;
      const double z = DiscZ(foot, &disc, &centroid);
      if (z < options_.bump_min_z ||
          static_cast<int>(disc.size()) < options_.bump_min_points)
        continue;
      if (AnnulusMaxZ(foot) > options_.bump_max_annulus_z) continue;
      WallBump b;
      b.z = z;
      b.plane = wall;
      b.centre = foot + r_ * n_;
      for (int d : disc) b.disc.push_back(slab_.points[d]);
      bumps->push_back(std::move(b));
    }
  }

 private:
  const WallSlab& slab_;
  const std::vector<Eigen::Vector3d>& points_;
  const Eigen::Vector3d& n_;
  const LidarSphereDetectionOptions& options_;
  const double r_;
  const KdTree3d tree_;  // of the feet
  const Eigen::Vector3d e1_, e2_;
  const double inner_, outer_;
  const int num_sectors_;
};

// Non-maximum suppression: balls are at least a diameter apart; the
// highest z first, at most max_candidates.
std::vector<WallBump> SuppressNonMaxima(std::vector<WallBump> bumps,
                                        double radius_m, int max_candidates) {
  std::stable_sort(
      bumps.begin(), bumps.end(),
      [](const WallBump& a, const WallBump& b) { return a.z > b.z; });
  std::vector<WallBump> kept;
  for (WallBump& b : bumps) {
    bool close = false;
    for (const WallBump& c : kept)
      close = close || (b.centre - c.centre).norm() < 2 * radius_m;
    if (close) continue;
    kept.push_back(std::move(b));
    if (static_cast<int>(kept.size()) >= max_candidates) break;
  }
  return kept;
}

// Why a bump is no ball, "" when it may be one: near a junction with
// another plane, or behind an object (a table leg, whose mixed pixels with
// the wall make bumps), within the annulus's outer radius of its axis.
std::string BumpRejection(const WallBump& b,
                          const std::vector<Eigen::Vector3d>& points,
                          const std::vector<double>& sigmas,
                          const std::vector<int>& owner, const Plane3d& plane,
                          const KdTree3d& all_tree,
                          const LidarSphereDetectionOptions& options) {
  const double r = options.radius_m;
  const double k = options.bump_front_k_sigma;
  const double outer = options.bump_annulus_outer_radii * r;
  const Eigen::Vector3d& n = plane.normal;
  int other_plane = 0, in_front = 0;
  for (int i : all_tree.WithinRadius(
           b.centre, std::hypot(outer, 2 * r + kMaxObjectGapM))) {
    const Eigen::Vector3d d = points[i] - b.centre;
    const double along = d.dot(n);
    if ((d - along * n).norm() > outer) continue;
    const double h = plane.SignedDistance(points[i]);
    if (owner[i] >= 0 && owner[i] != b.plane) ++other_plane;
    if (h > 2 * r + k * sigmas[i] && h <= 2 * r + kMaxObjectGapM) ++in_front;
  }
  if (other_plane < options.bump_min_sector_points &&
      in_front < options.bump_min_sector_points) {
    return "";
  }
  std::ostringstream m;
  m << "bump at (" << b.centre.transpose() << "), z " << b.z << ": "
    << (other_plane >= options.bump_min_sector_points
            ? "at a junction with another plane"
            : "behind an object standing in front of the wall");
  return m.str();
}

// The joint fit's neighbourhood (ascending): points of the slab, on no
// other plane, within bump_neighbourhood_radii radii of the bump's axis
// (the normal through its centre).
std::vector<int> BumpNeighbourhood(const WallBump& b,
                                   const std::vector<Eigen::Vector3d>& points,
                                   const std::vector<double>& sigmas,
                                   const std::vector<int>& owner,
                                   const Plane3d& plane,
                                   const KdTree3d& all_tree, double max_sigma,
                                   const LidarSphereDetectionOptions& options) {
  const double r = options.radius_m;
  const double k = options.bump_front_k_sigma;
  const double reach = options.bump_neighbourhood_radii * r;
  const Eigen::Vector3d& n = plane.normal;
  const double slab_half = 2 * r + k * max_sigma;
  std::vector<int> near =
      all_tree.WithinRadius(b.centre, std::hypot(reach, slab_half));
  std::sort(near.begin(), near.end());
  std::vector<int> neighbourhood;
  for (int i : near) {
    if (owner[i] >= 0 && owner[i] != b.plane) continue;
    const Eigen::Vector3d d = points[i] - b.centre;
    const double along = d.dot(n);
    if ((d - along * n).squaredNorm() > reach * reach) continue;
    const double h = plane.SignedDistance(points[i]);
    const double s = sigmas[i];
    if (h < -k * s || h > 2 * r + k * s) continue;
    neighbourhood.push_back(i);
  }
  return neighbourhood;
}

// Detector 2, in steps: each wall's slab, its bumps, non-maximum
// suppression over all walls, then each kept bump checked against the
// whole cloud and given its neighbourhood for the joint fit.
void DetectWallBumps(const std::vector<Eigen::Vector3d>& points,
                     const LidarSphereDetectionOptions& options,
                     LidarSphereDetection* out) {
  const std::vector<double>& sigmas = out->range_sigmas_m;
  const std::vector<int> owner = PlaneOwners(points.size(), out->planes);
  std::vector<WallBump> bumps;
  for (size_t j = 0; j < out->planes.size(); ++j) {
    const Plane3d& plane = out->planes[j].plane;
    const WallSlab slab = SlabInFrontOf(points, sigmas, owner,
                                        static_cast<int>(j), plane, options);
    if (slab.points.empty()) continue;
    BumpScorer(slab, points, plane, options)
        .FindBumps(static_cast<int>(j), &bumps);
  }
  std::vector<WallBump> kept = SuppressNonMaxima(
      std::move(bumps), options.radius_m, options.max_candidates);
  double max_sigma = 0.0;
  for (double s : sigmas) max_sigma = std::max(max_sigma, s);
  const KdTree3d all_tree(points);
  for (WallBump& b : kept) {
    const Plane3d& plane = out->planes[b.plane].plane;
    const std::string rejection =
        BumpRejection(b, points, sigmas, owner, plane, all_tree, options);
    if (!rejection.empty()) {
      out->rejections.push_back(rejection);
      continue;
    }
    LidarSphereCandidate cand;
    cand.source = LidarSphereSource::kWallBump;
    cand.sphere = Sphere3d{b.centre, options.radius_m};
    std::sort(b.disc.begin(), b.disc.end());
    cand.support = b.disc;
    cand.wall = b.plane;
    cand.wall_plane = plane;
    cand.score = b.z;
    cand.neighbourhood = BumpNeighbourhood(b, points, sigmas, owner, plane,
                                           all_tree, max_sigma, options);
    out->candidates.push_back(std::move(cand));
  }
}

}  // namespace

LidarSphereDetection DetectLidarSphereCandidates(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<double>& range_sigmas_m,
    const LidarSphereDetectionOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const SteadyTime start = Now();
  LidarSphereDetection out;
  out.range_sigmas_m = RangeSigmas(points, range_sigmas_m, options.noise,
                                   options.sensor_in_cloud);
  if (options.find_planes) {
    FindPlanes(points, options, &out);
  } else {
    out.off_plane.resize(points.size());
    std::iota(out.off_plane.begin(), out.off_plane.end(), 0);
  }
  out.time_planes_s = SecondsSince(start);
  if (options.detect_off_plane_clusters)
    DetectOffPlaneClusters(points, options, &out);
  if (options.detect_wall_bumps) DetectWallBumps(points, options, &out);
  out.time_total_s = SecondsSince(start);
  return out;
}

LidarSphereDetection DetectWallBumpsOnPlanes(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<double>& range_sigmas_m,
    std::vector<SegmentedPlane> planes,
    const LidarSphereDetectionOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const SteadyTime start = Now();
  LidarSphereDetection out;
  out.range_sigmas_m = RangeSigmas(points, range_sigmas_m, options.noise,
                                   options.sensor_in_cloud);
  std::vector<char> in_plane(points.size(), 0);
  for (SegmentedPlane& p : planes) {
    p.plane = FacingSensor(p.plane, options.sensor_in_cloud);
    for (int i : p.inliers) in_plane[i] = 1;
  }
  for (size_t i = 0; i < points.size(); ++i)
    if (!in_plane[i]) out.off_plane.push_back(static_cast<int>(i));
  out.planes = std::move(planes);
  DetectWallBumps(points, options, &out);
  out.time_total_s = SecondsSince(start);
  return out;
}

}  // namespace mmcal
