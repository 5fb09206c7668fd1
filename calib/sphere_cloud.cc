// Spheres in a lidar cloud: primitives and the candidate detectors
// (calib/sphere_cloud.h).
#include "calib/sphere_cloud.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <glog/logging.h>

#include "calib/kdtree.h"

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

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since)
      .count();
}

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

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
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
  // The scoring subsample.
  std::vector<int> scored = indices;
  if (n > kMaxScoredPoints) {
    for (int k = 0; k < kMaxScoredPoints; ++k)
      std::swap(scored[k], scored[k + RandomIndex(&rng, n - k)]);
    scored.resize(kMaxScoredPoints);
  }
  auto radius_ok = [&](double r) {
    return known || (r >= options.min_radius_m && r <= options.max_radius_m);
  };
  int best_count = -1;
  double best_sum2 = 0.0;
  Sphere3d best;
  auto score = [&](const Sphere3d& s) {
    if (!radius_ok(s.radius_m)) return;
    int count = 0;
    double sum2 = 0.0;
    for (int i : scored) {
      const double e = std::abs(s.SignedDistance(points[i]));
      if (e <= Band(options, range_sigmas_m, i)) {
        ++count;
        sum2 += e * e;
      }
    }
    if (count > best_count || (count == best_count && sum2 < best_sum2)) {
      best_count = count;
      best_sum2 = sum2;
      best = s;
    }
  };
  for (int it = 0; it < options.iterations; ++it) {
    int pick[4];
    for (int k = 0; k < sample_size; ++k) {
      bool fresh = false;
      while (!fresh) {
        pick[k] = indices[RandomIndex(&rng, n)];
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
      const int m = SphereCentresThrough3Points(
          points[pick[0]], points[pick[1]], points[pick[2]], options.radius_m,
          centres);
      for (int k = 0; k < m; ++k) {
        Sphere3d s{centres[k], options.radius_m};
        if (options.centre_behind_surface &&
            !CentreBehind(s, mean, options.sensor_in_cloud))
          continue;
        score(s);
      }
    } else {
      const std::optional<Sphere3d> s = SphereThrough4Points(
          points[pick[0]], points[pick[1]], points[pick[2]], points[pick[3]]);
      if (!s) continue;
      if (options.centre_behind_surface &&
          !CentreBehind(*s, mean, options.sensor_in_cloud))
        continue;
      score(*s);
    }
  }
  if (best_count < 0) {
    result.message = "no sphere hypothesis of plausible radius";
    return result;
  }
  // Refit on the inliers of all points, twice (the band moves with it).
  Sphere3d sphere = best;
  std::vector<int> inliers =
      CollectInliers(points, indices, sphere, options, range_sigmas_m);
  for (int round = 0; round < 3; ++round) {
    const GeometricSphereFit fit =
        RefineSphereGeometric(points, inliers, sphere, known);
    if (!fit.ok) break;
    sphere = fit.sphere;
    inliers = CollectInliers(points, indices, sphere, options, range_sigmas_m);
  }
  result.sphere = sphere;
  result.inliers = inliers;
  double sum2 = 0.0;
  for (int i : inliers) sum2 += std::pow(sphere.SignedDistance(points[i]), 2);
  result.rms_m = inliers.empty() ? 0.0 : std::sqrt(sum2 / inliers.size());
  std::ostringstream s;
  if (static_cast<int>(inliers.size()) < options.min_inliers) {
    s << "best sphere has " << inliers.size() << " inliers (< "
      << options.min_inliers << ")";
  } else if (!radius_ok(sphere.radius_m)) {
    s << "refitted radius " << sphere.radius_m << " m outside ["
      << options.min_radius_m << ", " << options.max_radius_m << "]";
  } else if (options.centre_behind_surface &&
             !CentreBehind(sphere, Centroid(points, inliers),
                           options.sensor_in_cloud)) {
    s << "refitted sphere is seen from inside";
  }
  result.message = s.str().empty() ? "ok" : s.str();
  result.ok = s.str().empty();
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
  const double max_cap_resultant =
      std::cos(options.min_cap_half_angle_deg * M_PI / 180.0);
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
        if (!all_tree) all_tree = std::make_unique<KdTree3d>(points);
        const double reach =
            sphere.radius_m + std::max(ransac.inlier_distance_m,
                                       ransac.inlier_k_sigma * max_sigma);
        std::vector<int> near = all_tree->WithinRadius(sphere.centre, reach);
        std::sort(near.begin(), near.end());
        for (int round = 0; round < 2; ++round) {
          std::vector<int> grown;
          for (int i : near) {
            if (std::abs(sphere.SignedDistance(points[i])) <=
                std::max(ransac.inlier_distance_m,
                         ransac.inlier_k_sigma * sigmas[i]))
              grown.push_back(i);
          }
          const GeometricSphereFit fit = RefineSphereGeometric(
              points, grown, sphere, options.radius_m > 0);
          if (!fit.ok) break;
          sphere = fit.sphere;
          support = grown;
        }
      }
      double sum2 = 0.0;
      std::vector<double> support_sigmas;
      for (int i : support) {
        sum2 += std::pow(sphere.SignedDistance(points[i]), 2);
        support_sigmas.push_back(sigmas[i]);
      }
      const double rms = std::sqrt(sum2 / std::max<size_t>(1, support.size()));
      const double sigma = Median(support_sigmas);
      const double resultant =
          MeanResultantLength(points, support, sphere.centre);
      // A uniform cap of half-angle a has mean resultant (1 + cos a) / 2.
      const double cap_resultant = 0.5 * (1.0 + max_cap_resultant);
      std::ostringstream reason;
      if (options.radius_m == 0 && (sphere.radius_m < options.min_radius_m ||
                                    sphere.radius_m > options.max_radius_m)) {
        reason << "radius " << sphere.radius_m << " m out of range";
      } else if (rms > options.max_rms_k_sigma * std::max(sigma, 1e-9) &&
                 rms > ransac.inlier_distance_m) {
        reason << "RMS " << rms << " m > " << options.max_rms_k_sigma
               << " x sigma " << sigma << " m";
      } else if (resultant > cap_resultant) {
        reason << "cap too narrow (mean resultant " << resultant << ")";
      }
      if (!reason.str().empty()) {
        out->rejections.push_back(
            why.str() + ": sphere r = " + std::to_string(sphere.radius_m) +
            " m, " + reason.str());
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

void DetectWallBumps(const std::vector<Eigen::Vector3d>& points,
                     const LidarSphereDetectionOptions& options,
                     LidarSphereDetection* out) {
  const std::vector<double>& sigmas = out->range_sigmas_m;
  const double r = options.radius_m;
  const double k = options.bump_front_k_sigma;
  std::vector<int> owner(points.size(), -1);
  for (size_t j = 0; j < out->planes.size(); ++j)
    for (int i : out->planes[j].inliers) owner[i] = static_cast<int>(j);
  struct Bump {
    double z;
    int plane;
    Eigen::Vector3d centre;
    std::vector<int> disc;
  };
  std::vector<Bump> bumps;
  for (size_t j = 0; j < out->planes.size(); ++j) {
    const Plane3d& plane = out->planes[j].plane;
    const Eigen::Vector3d& n = plane.normal;
    // The slab in front of the wall: its inliers and stray points.
    std::vector<int> slab;
    std::vector<double> height, height_sigma;
    for (size_t i = 0; i < points.size(); ++i) {
      if (owner[i] >= 0 && owner[i] != static_cast<int>(j)) continue;
      const double h = plane.SignedDistance(points[i]);
      const Eigen::Vector3d ray = points[i] - options.sensor_in_cloud;
      const double cosine =
          std::max(kMinIncidenceCosine, std::abs(n.dot(ray.normalized())));
      const double s = sigmas[i] * cosine;
      if (h < -k * s || h > 2 * r + k * s) continue;
      slab.push_back(static_cast<int>(i));
      height.push_back(h);
      height_sigma.push_back(s);
    }
    if (slab.empty()) continue;
    std::vector<Eigen::Vector3d> feet;  // projections onto the plane
    feet.reserve(slab.size());
    for (size_t q = 0; q < slab.size(); ++q)
      feet.push_back(points[slab[q]] - height[q] * n);
    const KdTree3d tree(feet);
    // An in-plane basis for the annulus sectors.
    const Eigen::Vector3d e1 = n.unitOrthogonal();
    const Eigen::Vector3d e2 = n.cross(e1);
    const double inner = options.bump_annulus_inner_radii * r;
    const double outer = options.bump_annulus_outer_radii * r;
    const int num_sectors = options.bump_annulus_sectors;
    // The disc statistic at an in-plane position, and the weighted
    // centroid of its positive heights.
    auto disc_at = [&](const Eigen::Vector3d& foot, std::vector<int>* disc,
                       Eigen::Vector3d* centroid) {
      *disc = tree.WithinRadius(foot, r);
      double sum_hw = 0.0, sum_w = 0.0, sum_pos = 0.0;
      Eigen::Vector3d weighted = Eigen::Vector3d::Zero();
      for (int d : *disc) {
        const double w = 1.0 / (height_sigma[d] * height_sigma[d]);
        sum_hw += height[d] * w;
        sum_w += w;
        const double pos = std::max(0.0, height[d]);
        weighted += pos * feet[d];
        sum_pos += pos;
      }
      *centroid = sum_pos > 0 ? Eigen::Vector3d(weighted / sum_pos) : foot;
      return sum_w > 0 ? sum_hw / std::sqrt(sum_w) : 0.0;
    };
    // The largest normalised mean height over the annulus sectors
    // (infinite when a sector has too few points).
    // The ball shades the wall behind it, away from the sensor: points
    // whose rays pass within `inner` of the ball's centre are left out,
    // and one sector (the shadow's) may be empty.
    auto annulus_max_z = [&](const Eigen::Vector3d& foot) {
      std::vector<double> sum_hw(num_sectors, 0.0), sum_w(num_sectors, 0.0);
      std::vector<int> count(num_sectors, 0);
      const Eigen::Vector3d centre = foot + r * n;
      const Eigen::Vector3d to_centre = centre - options.sensor_in_cloud;
      for (int d : tree.WithinRadius(foot, outer)) {
        const Eigen::Vector3d v = feet[d] - foot;
        if (v.norm() <= inner) continue;
        const Eigen::Vector3d u =
            (points[slab[d]] - options.sensor_in_cloud).normalized();
        if ((to_centre - u.dot(to_centre) * u).norm() <= inner) continue;
        double angle = std::atan2(v.dot(e2), v.dot(e1));
        if (angle < 0) angle += 2 * M_PI;
        const int s =
            std::min(num_sectors - 1,
                     static_cast<int>(angle / (2 * M_PI) * num_sectors));
        const double w = 1.0 / (height_sigma[d] * height_sigma[d]);
        sum_hw[s] += height[d] * w;
        sum_w[s] += w;
        ++count[s];
      }
      double worst = 0.0;
      int sparse = 0;
      for (int s = 0; s < num_sectors; ++s) {
        if (count[s] < options.bump_min_sector_points) {
          ++sparse;
          continue;
        }
        worst = std::max(worst, sum_hw[s] / std::sqrt(sum_w[s]));
      }
      return sparse > 1 ? std::numeric_limits<double>::infinity() : worst;
    };
    for (size_t q = 0; q < slab.size(); ++q) {
      if (height[q] < r) continue;  // seeds: points on the ball's front half
      std::vector<int> disc;
      Eigen::Vector3d centroid;
      if (disc_at(feet[q], &disc, &centroid) < options.bump_min_z) continue;
      // Re-centre on the bump, then judge it there.
      const Eigen::Vector3d foot = centroid;
      const double z = disc_at(foot, &disc, &centroid);
      if (z < options.bump_min_z ||
          static_cast<int>(disc.size()) < options.bump_min_points)
        continue;
      if (annulus_max_z(foot) > options.bump_max_annulus_z) continue;
      Bump b;
      b.z = z;
      b.plane = static_cast<int>(j);
      b.centre = foot + r * n;
      for (int d : disc) b.disc.push_back(slab[d]);
      bumps.push_back(std::move(b));
    }
  }
  // Non-maximum suppression: balls are at least a diameter apart.
  std::stable_sort(bumps.begin(), bumps.end(),
                   [](const Bump& a, const Bump& b) { return a.z > b.z; });
  std::vector<Bump> kept;
  for (Bump& b : bumps) {
    bool close = false;
    for (const Bump& c : kept)
      close = close || (b.centre - c.centre).norm() < 2 * r;
    if (close) continue;
    kept.push_back(std::move(b));
    if (static_cast<int>(kept.size()) >= options.max_candidates) break;
  }
  // Neighbourhoods for the joint fit.
  const double reach = options.bump_neighbourhood_radii * r;
  double max_sigma = 0.0;
  for (double s : sigmas) max_sigma = std::max(max_sigma, s);
  const KdTree3d all_tree(points);
  const double outer = options.bump_annulus_outer_radii * r;
  for (Bump& b : kept) {
    const Plane3d& plane = out->planes[b.plane].plane;
    const Eigen::Vector3d& n = plane.normal;
    // Near a junction with another plane, or behind an object (a table
    // leg, whose mixed pixels with the wall make bumps), a bump is no ball.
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
    if (other_plane >= options.bump_min_sector_points ||
        in_front >= options.bump_min_sector_points) {
      std::ostringstream m;
      m << "bump at (" << b.centre.transpose() << "), z " << b.z << ": "
        << (other_plane >= options.bump_min_sector_points
                ? "at a junction with another plane"
                : "behind an object standing in front of the wall");
      out->rejections.push_back(m.str());
      continue;
    }
    LidarSphereCandidate cand;
    cand.source = LidarSphereSource::kWallBump;
    cand.sphere = Sphere3d{b.centre, r};
    std::sort(b.disc.begin(), b.disc.end());
    cand.support = b.disc;
    cand.wall = b.plane;
    cand.wall_plane = plane;
    cand.score = b.z;
    const double slab_half = 2 * r + k * max_sigma;
    std::vector<int> near =
        all_tree.WithinRadius(b.centre, std::hypot(reach, slab_half));
    std::sort(near.begin(), near.end());
    for (int i : near) {
      if (owner[i] >= 0 && owner[i] != b.plane) continue;
      const Eigen::Vector3d d = points[i] - b.centre;
      const double along = d.dot(n);
      if ((d - along * n).squaredNorm() > reach * reach) continue;
      const double h = plane.SignedDistance(points[i]);
      const double s = sigmas[i];
      if (h < -k * s || h > 2 * r + k * s) continue;
      cand.neighbourhood.push_back(i);
    }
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
  const auto start = std::chrono::steady_clock::now();
  LidarSphereDetection out;
  out.range_sigmas_m = RangeSigmas(points, range_sigmas_m, options.noise,
                                   options.sensor_in_cloud);
  if (options.find_planes) {
    FindPlanes(points, options, &out);
  } else {
    out.off_plane.resize(points.size());
    std::iota(out.off_plane.begin(), out.off_plane.end(), 0);
  }
  out.time_planes_s = Seconds(start);
  if (options.detect_off_plane_clusters)
    DetectOffPlaneClusters(points, options, &out);
  if (options.detect_wall_bumps) DetectWallBumps(points, options, &out);
  out.time_total_s = Seconds(start);
  return out;
}

}  // namespace mmcal
