// Cloud-to-reference distances, surface density, colour error, the scale
// check and the error image (calib/cloud/cloud_evaluation.h,
// docs/evaluation.md).
#include "calib/cloud/cloud_evaluation.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <limits>
#include <sstream>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/parallel.h"
#include "calib/core/stats.h"

namespace mmcal {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Wall (calib/core/stats.h) and process CPU time since construction.
class Stopwatch {
 public:
  Stopwatch() : wall_(Now()), cpu_(std::clock()) {}
  StageTime Elapsed() const {
    StageTime t;
    t.wall_s = SecondsSince(wall_);
    t.cpu_s = static_cast<double>(std::clock() - cpu_) / CLOCKS_PER_SEC;
    return t;
  }

 private:
  SteadyTime wall_;
  std::clock_t cpu_;
};

// Nearest-rank percentile of sorted-in-place values (p in (0, 1]).
double Percentile(std::vector<double>* v, double p) {
  if (v->empty()) return 0.0;
  size_t k = static_cast<size_t>(std::ceil(p * v->size()));
  k = std::clamp<size_t>(k, 1, v->size()) - 1;
  std::nth_element(v->begin(), v->begin() + k, v->end());
  return (*v)[k];
}

// The robust extent (1-99 % box diagonal) and median spacing of a sample.
void ExtentAndSpacing(const KdTree3d& tree, int samples, uint64_t seed,
                      double* extent, double* spacing) {
  const std::vector<int> picked =
      SeededSubset(Iota(tree.size()), samples, seed);
  double diag_sq = 0;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> c;
    c.reserve(picked.size());
    for (int i : picked) c.push_back(tree.points()[i][k]);
    std::vector<double> copy = c;
    const double lo = Percentile(&c, 0.01);
    const double hi = Percentile(&copy, 0.99);
    diag_sq += (hi - lo) * (hi - lo);
  }
  *extent = std::sqrt(diag_sq);
  std::vector<double> nn;
  for (int i : picked) {
    std::vector<double> d2;
    const std::vector<int> near = tree.KNearest(tree.points()[i], 2, &d2);
    if (near.size() == 2) nn.push_back(std::sqrt(d2[1]));
  }
  // The nearest-rank median, like the distances' p50: for an even count the
  // lower middle value, not the mean of the two (calib/core/stats.h).
  *spacing = nn.empty() ? 0.0 : Percentile(&nn, 0.5);
}

// The unit a ratio of extents most likely comes from ("" when none near).
std::string LikelyUnit(double ratio) {
  const double r = ratio >= 1 ? ratio : 1 / ratio;
  static const std::pair<double, const char*> kUnits[] = {
      {1000.0, "millimetres"},
      {100.0, "centimetres"},
      {39.37, "inches"},
      {3.281, "feet"}};
  std::string best;
  double best_err = std::log(1.5);
  for (const auto& [f, name] : kUnits) {
    const double err = std::abs(std::log(r / f));
    if (err < best_err) {
      best_err = err;
      best = name;
    }
  }
  return best;
}

}  // namespace

bool ScaleCheckOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(max_extent_ratio > 1)) {
    s << "scale.max_extent_ratio must be > 1 (got " << max_extent_ratio << ")";
  } else if (!(max_spacing_ratio > 1)) {
    s << "scale.max_spacing_ratio must be > 1 (got " << max_spacing_ratio
      << ")";
  } else if (samples < 10) {
    s << "scale.samples must be >= 10 (got " << samples << ")";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

ScaleCheck CompareCloudScales(const KdTree3d& cloud, const KdTree3d& reference,
                              const ScaleCheckOptions& options, uint64_t seed) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  ScaleCheck check;
  if (cloud.size() == 0 || reference.size() == 0) {
    check.ok = false;
    check.message = cloud.size() == 0 ? "the cloud has no point"
                                      : "the reference cloud has no point";
    return check;
  }
  ExtentAndSpacing(cloud, options.samples, seed, &check.cloud_extent_m,
                   &check.cloud_spacing_m);
  ExtentAndSpacing(reference, options.samples, SplitMix64(seed),
                   &check.reference_extent_m, &check.reference_spacing_m);
  if (check.cloud_extent_m > 0 && check.reference_extent_m > 0) {
    check.extent_ratio = check.reference_extent_m / check.cloud_extent_m;
  }
  if (check.cloud_spacing_m > 0 && check.reference_spacing_m > 0) {
    check.spacing_ratio = check.reference_spacing_m / check.cloud_spacing_m;
  }
  auto beyond = [](double r, double limit) {
    return r > limit || r < 1.0 / limit;
  };
  const bool extent_bad = beyond(check.extent_ratio, options.max_extent_ratio);
  const bool spacing_bad =
      beyond(check.spacing_ratio, options.max_spacing_ratio);
  if (!extent_bad && !spacing_bad) return check;
  check.ok = false;
  std::ostringstream s;
  s.precision(4);
  s << "the reference cloud's extent is " << check.extent_ratio
    << " times the cloud's (" << check.reference_extent_m << " against "
    << check.cloud_extent_m << ", robust 1-99 % box diagonals) and its point "
    << "spacing " << check.spacing_ratio << " times ("
    << check.reference_spacing_m << " against " << check.cloud_spacing_m
    << "); both must be in metres (accepted ratios within "
    << options.max_extent_ratio << " and " << options.max_spacing_ratio << ")";
  const std::string unit =
      LikelyUnit(extent_bad ? check.extent_ratio : check.spacing_ratio);
  if (!unit.empty()) {
    s << ": the "
      << ((extent_bad ? check.extent_ratio : check.spacing_ratio) > 1
              ? "reference"
              : "cloud")
      << " looks like it is in " << unit;
  }
  check.message = s.str();
  return check;
}

void RequireSameScale(const ScaleCheck& check,
                      const std::string& reference_file) {
  if (check.ok) return;
  throw InputError(reference_file, "units",
                   "coordinates in metres, like the cloud's", check.message);
}

bool CloudEvaluationOptions::Check(std::string* why) const {
  std::ostringstream s;
  auto positive = [&](double v, const char* name) {
    if (s.str().empty() && !(v > 0 && std::isfinite(v)))
      s << name << " must be > 0 (got " << v << ")";
  };
  positive(max_distance_m, "max_distance_m");
  positive(density_radius_m, "density_radius_m");
  positive(density_normal_radius_m, "density_normal_radius_m");
  positive(density_half_thickness_m, "density_half_thickness_m");
  positive(near_sensor_radius_m, "near_sensor_radius_m");
  if (s.str().empty() && !(reference_voxel_m >= 0))
    s << "reference_voxel_m must be >= 0 (got " << reference_voxel_m << ")";
  std::string scale_why;
  if (!s.str().empty()) {
  } else if (!sensor_in_cloud.allFinite()) {
    s << "sensor_in_cloud must be finite";
  } else if (density_samples < 1) {
    s << "density_samples must be >= 1 (got " << density_samples << ")";
  } else if (!(wrong_colour_threshold > 0 && wrong_colour_threshold < 1)) {
    s << "wrong_colour_threshold must be in (0, 1) (got "
      << wrong_colour_threshold << ")";
  } else if (!scale.Check(&scale_why)) {
    s << scale_why;
  } else if (num_threads < 0) {
    s << "num_threads must be >= 0 (got " << num_threads << ")";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

DistanceStats ComputeDistanceStats(const std::vector<double>& d) {
  DistanceStats st;
  st.count = static_cast<int64_t>(d.size());
  if (d.empty()) return st;
  double sum = 0, sum_abs = 0, sum_sq = 0;
  std::vector<double> abs_d(d.size());
  for (size_t i = 0; i < d.size(); ++i) {
    sum += d[i];
    sum_abs += std::abs(d[i]);
    sum_sq += d[i] * d[i];
    abs_d[i] = std::abs(d[i]);
  }
  const double n = static_cast<double>(d.size());
  st.mean_m = sum / n;
  st.mae_m = sum_abs / n;
  st.rmse_m = std::sqrt(sum_sq / n);
  double var = 0;
  for (double v : d) var += (v - st.mean_m) * (v - st.mean_m);
  st.std_m = std::sqrt(var / n);
  st.max_m = *std::max_element(abs_d.begin(), abs_d.end());
  st.p50_m = Percentile(&abs_d, 0.50);
  st.p90_m = Percentile(&abs_d, 0.90);
  st.p99_m = Percentile(&abs_d, 0.99);
  return st;
}

SurfaceDensity ComputeSurfaceDensity(const KdTree3d& tree,
                                     const std::vector<int>& region,
                                     const CloudEvaluationOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  SurfaceDensity out;
  out.region_points = static_cast<int64_t>(region.size());
  if (region.empty()) return out;
  const std::vector<int> picked =
      SeededSubset(region, options.density_samples, options.seed);
  const double r = options.density_radius_m;
  const double h = options.density_half_thickness_m;
  const double query_radius =
      std::max(options.density_normal_radius_m, std::hypot(r, h));
  const double normal_radius_sq =
      options.density_normal_radius_m * options.density_normal_radius_m;
  std::vector<int> counts(picked.size(), 0);
  const auto& pts = tree.points();
  ParallelChunks(
      static_cast<int64_t>(picked.size()),
      ResolveThreadCount(options.num_threads), [&](int64_t begin, int64_t end) {
        std::vector<double> d2;
        std::vector<int> for_plane;
        for (int64_t k = begin; k < end; ++k) {
          const Eigen::Vector3d& p = pts[picked[k]];
          const std::vector<int> near = tree.WithinRadius(p, query_radius, &d2);
          for_plane.clear();
          for (size_t m = 0; m < near.size(); ++m) {
            if (d2[m] <= normal_radius_sq) for_plane.push_back(near[m]);
          }
          const LocalPlane plane = FitLocalPlane(pts, for_plane);
          if (plane.neighbours < 3) {
            counts[k] = static_cast<int>(near.size());
            continue;
          }
          const Eigen::Vector3d& n = plane.normal;
          int count = 0;
          for (int q : near) {
            const Eigen::Vector3d dq = pts[q] - p;
            const double off_plane = n.dot(pts[q] - plane.centroid);
            const double along = n.dot(dq);
            const double in_plane_sq = dq.squaredNorm() - along * along;
            if (std::abs(off_plane) <= h && in_plane_sq <= r * r) ++count;
          }
          counts[k] = count;
        }
      });
  out.samples = static_cast<int>(counts.size());
  std::sort(counts.begin(), counts.end());
  const double disc_m2 = kPi * r * r;
  const size_t n = counts.size();
  auto rank = [&](double p) {
    const size_t k = static_cast<size_t>(std::ceil(p * n));
    return counts[std::clamp<size_t>(k, 1, n) - 1];
  };
  // The grouped-data median: within the run of samples tied at the median
  // count m, interpolate linearly over [m - 1/2, m + 1/2], so that the
  // estimate is not stuck to multiples of 1 / (pi R^2).
  const int m = rank(0.5);
  const auto lo = std::lower_bound(counts.begin(), counts.end(), m);
  const auto hi = std::upper_bound(counts.begin(), counts.end(), m);
  const double below = static_cast<double>(lo - counts.begin());
  const double tied = static_cast<double>(hi - lo);
  const double median = m - 0.5 + (0.5 * n - below) / tied;
  out.median_points_per_m2 = median / disc_m2;
  out.p10_points_per_m2 = rank(0.1) / disc_m2;
  out.p90_points_per_m2 = rank(0.9) / disc_m2;
  return out;
}

EvaluationReference::EvaluationReference(const PointCloud& reference,
                                         double voxel_m, int normal_neighbours)
    : voxel_m_(voxel_m),
      full_([&] {
        const std::vector<Eigen::Vector3d> raw = reference.PointsAsDouble();
        std::vector<Eigen::Vector3d> sorted;
        sorted.reserve(raw.size());
        for (int i : SpatialOrder(raw)) sorted.push_back(raw[i]);
        return sorted;
      }()),
      planes_(voxel_m > 0 ? VoxelDownsample(full_.points(), voxel_m)
                          : full_.points(),
              normal_neighbours) {
  CHECK(voxel_m >= 0) << voxel_m;
}

namespace {

// The cloud indices of the points in the include mask (all without one).
std::vector<int> IncludedPoints(const PointCloud& cloud,
                                const std::vector<uint8_t>* include) {
  std::vector<int> included;
  included.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (include == nullptr || (*include)[i] != 0)
      included.push_back(static_cast<int>(i));
  }
  return included;
}

// The included points (cloud indices) in the order they are queried:
// Z-order (SpatialOrder), so that the trees' nodes stay in cache; the
// caller's known_order when it has one.
std::vector<int> QueryOrder(const PointCloud& cloud,
                            const std::vector<int>& included,
                            const std::vector<int>* known_order) {
  if (known_order != nullptr) {
    CHECK_EQ(known_order->size(), included.size());
    return *known_order;
  }
  std::vector<Eigen::Vector3d> q;
  q.reserve(included.size());
  for (int i : included) q.push_back(cloud.xyz[i].cast<double>());
  std::vector<int> query_order = SpatialOrder(q);
  for (int& k : query_order) k = included[k];
  return query_order;
}

// Per point of query_order, into ev->nn_distance_m the distance to the
// nearest reference point (full tree) and into ev->plane_distance_m the
// signed distance to the plane of the nearest voxel centroid (positive on
// the sensor's side). Nothing for an empty reference.
void ComputeDistances(const PointCloud& cloud, EvaluationReference* reference,
                      const Rigid3d& ref_from_cloud,
                      const CloudEvaluationOptions& options,
                      const std::vector<int>& query_order, int threads,
                      CloudEvaluation* ev) {
  if (reference->size() == 0) return;
  const Eigen::Vector3d sensor_in_ref =
      ref_from_cloud * options.sensor_in_cloud;
  RegistrationTarget* planes = reference->planes();
  const int64_t nq = static_cast<int64_t>(query_order.size());
  std::vector<int> plane_of(nq, -1);
  ParallelChunks(nq, threads, [&](int64_t begin, int64_t end) {
    for (int64_t m = begin; m < end; ++m) {
      const int i = query_order[m];
      const Eigen::Vector3d p = ref_from_cloud * cloud.xyz[i].cast<double>();
      double d2 = 0;
      // No neighbour at all (a point so far off that its distance
      // overflows): an outlier, with no plane.
      ev->nn_distance_m[i] = reference->points().Nearest(p, &d2) < 0
                                 ? std::numeric_limits<float>::infinity()
                                 : static_cast<float>(std::sqrt(d2));
      plane_of[m] = planes->tree().Nearest(p);
    }
  });
  planes->EnsurePlanes(plane_of, threads);
  ParallelChunks(nq, threads, [&](int64_t begin, int64_t end) {
    for (int64_t m = begin; m < end; ++m) {
      const int i = query_order[m];
      const int j = plane_of[m];
      if (j < 0) {
        ev->plane_distance_m[i] = std::numeric_limits<float>::quiet_NaN();
        continue;
      }
      const Eigen::Vector3d p = ref_from_cloud * cloud.xyz[i].cast<double>();
      const Eigen::Vector3d n = planes->normal(j).cast<double>();
      const double offset = planes->plane_offset_m(j);
      const double sign = n.dot(sensor_in_ref) - offset < 0 ? -1.0 : 1.0;
      ev->plane_distance_m[i] = static_cast<float>(sign * (n.dot(p) - offset));
    }
  });
}

// The distance statistics over the included points within max_distance_m
// (the others are outliers); returns those points, the evaluated ones.
std::vector<int> SummariseDistances(const std::vector<int>& included,
                                    const CloudEvaluationOptions& options,
                                    CloudEvaluation* ev) {
  std::vector<double> nn, plane;
  std::vector<int> evaluated;
  for (int i : included) {
    if (!(ev->nn_distance_m[i] <= options.max_distance_m)) {
      ++ev->outliers;
      continue;
    }
    evaluated.push_back(i);
    nn.push_back(ev->nn_distance_m[i]);
    plane.push_back(ev->plane_distance_m[i]);
  }
  ev->evaluated = static_cast<int64_t>(evaluated.size());
  ev->outlier_share =
      ev->included > 0 ? static_cast<double>(ev->outliers) / ev->included : 0.0;
  ev->nearest_neighbour = ComputeDistanceStats(nn);
  ev->point_to_plane = ComputeDistanceStats(plane);
  return evaluated;
}

// The density over all included points and near the sensor, in the
// cloud's own frame, on density_tree (the included points) or, when null,
// on a tree built here over the points of query_order.
void ComputeDensities(const PointCloud& cloud,
                      const std::vector<int>& query_order,
                      const KdTree3d* density_tree,
                      const CloudEvaluationOptions& options,
                      CloudEvaluation* ev) {
  const Stopwatch t_tree;
  std::optional<KdTree3d> own_tree;
  if (density_tree == nullptr) {
    std::vector<Eigen::Vector3d> pts;
    pts.reserve(query_order.size());
    for (int i : query_order) pts.push_back(cloud.xyz[i].cast<double>());
    own_tree.emplace(std::move(pts));
    density_tree = &*own_tree;
    ev->timings.cloud_tree = t_tree.Elapsed();
  }
  const Stopwatch t_density;
  CHECK_EQ(static_cast<size_t>(density_tree->size()), query_order.size())
      << "density_tree must hold the included points";
  ev->density_all =
      ComputeSurfaceDensity(*density_tree, Iota(density_tree->size()), options);
  const std::vector<int> near_sensor = density_tree->WithinRadius(
      options.sensor_in_cloud, options.near_sensor_radius_m);
  ev->density_near_sensor =
      ComputeSurfaceDensity(*density_tree, near_sensor, options);
  ev->timings.density = t_density.Elapsed();
}

// The colour error of the evaluated points against truth (at their
// position in the reference frame): its mean, 90th percentile and the
// share beyond the threshold, over the points whose truth is known.
ColourStats ComputeColourError(const PointCloud& cloud,
                               const std::vector<int>& evaluated,
                               const Rigid3d& ref_from_cloud,
                               const TruthColourFn& truth,
                               const CloudEvaluationOptions& options,
                               int threads) {
  std::vector<double> error(evaluated.size(), -1.0);
  ParallelChunks(static_cast<int64_t>(evaluated.size()), threads,
                 [&](int64_t begin, int64_t end) {
                   for (int64_t m = begin; m < end; ++m) {
                     const int i = evaluated[m];
                     const auto t =
                         truth(ref_from_cloud * cloud.xyz[i].cast<double>());
                     if (!t) continue;
                     double e = 0;
                     for (int c = 0; c < 3; ++c) {
                       e += std::abs(cloud.rgb[i][c] -
                                     255.0 * std::clamp((*t)[c], 0.0, 1.0));
                     }
                     error[m] = e / 3.0;
                   }
                 });
  ColourStats cs;
  cs.threshold_levels = options.wrong_colour_threshold * 255.0;
  std::vector<double> compared;
  double sum = 0;
  for (double e : error) {
    if (e < 0) {
      ++cs.no_truth;
      continue;
    }
    compared.push_back(e);
    sum += e;
    if (e > cs.threshold_levels) ++cs.wrong;
  }
  cs.compared = static_cast<int64_t>(compared.size());
  if (cs.compared > 0) {
    cs.mae_levels = sum / cs.compared;
    cs.wrong_share = static_cast<double>(cs.wrong) / cs.compared;
    cs.p90_levels = Percentile(&compared, 0.9);
  }
  return cs;
}

// EvaluateCloud with, optionally, the included points' Z-order already
// known (cloud indices, from RegisterAndEvaluate).
CloudEvaluation EvaluateCloudImpl(
    const PointCloud& cloud, EvaluationReference* reference,
    const Rigid3d& ref_from_cloud, const CloudEvaluationOptions& options,
    const TruthColourFn& truth, const std::vector<uint8_t>* include,
    const KdTree3d* density_tree, const std::vector<int>* known_order) {
  const Stopwatch t_start;
  std::string why;
  CHECK(options.Check(&why)) << why;
  if (include != nullptr) CHECK_EQ(include->size(), cloud.size());
  const int threads = ResolveThreadCount(options.num_threads);
  CloudEvaluation ev;
  ev.ref_from_cloud = ref_from_cloud;
  ev.points = static_cast<int64_t>(cloud.size());
  const std::vector<int> included = IncludedPoints(cloud, include);
  ev.included = static_cast<int64_t>(included.size());
  ev.nn_distance_m.assign(cloud.size(), kNaN);
  ev.plane_distance_m.assign(cloud.size(), kNaN);

  Stopwatch t0;
  const std::vector<int> query_order = QueryOrder(cloud, included, known_order);
  ComputeDistances(cloud, reference, ref_from_cloud, options, query_order,
                   threads, &ev);
  const std::vector<int> evaluated = SummariseDistances(included, options, &ev);
  ev.timings.distances = t0.Elapsed();

  ComputeDensities(cloud, query_order, density_tree, options, &ev);

  t0 = Stopwatch();
  if (truth && cloud.has_rgb()) {
    ev.colour = ComputeColourError(cloud, evaluated, ref_from_cloud, truth,
                                   options, threads);
  }
  ev.timings.colour = t0.Elapsed();

  ev.usable = ev.evaluated > 0;
  if (!ev.usable) {
    std::ostringstream s;
    s << "no point of the cloud (" << ev.included << " included) lies within "
      << options.max_distance_m << " m of the reference";
    ev.message = s.str();
  }
  ev.timings.total = t_start.Elapsed();
  return ev;
}

}  // namespace

CloudEvaluation EvaluateCloud(const PointCloud& cloud,
                              EvaluationReference* reference,
                              const Rigid3d& ref_from_cloud,
                              const CloudEvaluationOptions& options,
                              const TruthColourFn& truth,
                              const std::vector<uint8_t>* include,
                              const KdTree3d* density_tree) {
  return EvaluateCloudImpl(cloud, reference, ref_from_cloud, options, truth,
                           include, density_tree, nullptr);
}

CloudEvaluation RegisterAndEvaluate(const PointCloud& cloud,
                                    const PointCloud& reference,
                                    const Rigid3d& initial_ref_from_cloud,
                                    const IcpOptions& icp_options,
                                    const CloudEvaluationOptions& options,
                                    const TruthColourFn& truth,
                                    const std::vector<uint8_t>* include) {
  const Stopwatch t0;
  EvaluationReference prepared(reference, options.reference_voxel_m);
  const StageTime reference_time = t0.Elapsed();
  CloudEvaluation ev =
      RegisterAndEvaluate(cloud, &prepared, initial_ref_from_cloud, icp_options,
                          options, truth, include);
  ev.timings.reference = reference_time;
  ev.timings.total = t0.Elapsed();
  return ev;
}

CloudEvaluation RegisterAndEvaluate(const PointCloud& cloud,
                                    EvaluationReference* reference,
                                    const Rigid3d& initial_ref_from_cloud,
                                    const IcpOptions& icp_options,
                                    const CloudEvaluationOptions& options,
                                    const TruthColourFn& truth,
                                    const std::vector<uint8_t>* include) {
  const Stopwatch t_start;
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(icp_options.Check(&why)) << why;
  CHECK_EQ(reference->voxel_m(), options.reference_voxel_m);
  if (include != nullptr) CHECK_EQ(include->size(), cloud.size());
  EvaluationTimings timings;
  EvaluationReference& prepared = *reference;

  Stopwatch t0;
  std::vector<Eigen::Vector3d> source;
  std::vector<int> included;
  source.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (include == nullptr || (*include)[i] != 0) {
      source.push_back(cloud.xyz[i].cast<double>());
      included.push_back(static_cast<int>(i));
    }
  }
  std::vector<int> order = SpatialOrder(source);
  std::vector<Eigen::Vector3d> source_sorted;
  source_sorted.reserve(source.size());
  for (int& k : order) {
    source_sorted.push_back(source[k]);
    k = included[k];  // now a cloud index
  }
  const KdTree3d cloud_tree(std::move(source_sorted));
  timings.cloud_tree = t0.Elapsed();

  t0 = Stopwatch();
  const ScaleCheck scale = CompareCloudScales(cloud_tree, prepared.points(),
                                              options.scale, options.seed);
  timings.scale_check = t0.Elapsed();
  if (!scale.ok) {
    CloudEvaluation ev;
    ev.scale = scale;
    ev.usable = false;
    ev.message = scale.message;
    ev.points = static_cast<int64_t>(cloud.size());
    ev.included = static_cast<int64_t>(source.size());
    ev.ref_from_cloud = initial_ref_from_cloud;
    timings.total = t_start.Elapsed();
    ev.timings = timings;
    return ev;
  }

  t0 = Stopwatch();
  const IcpSummary icp = RegisterPointToPlane(
      source, prepared.planes(), initial_ref_from_cloud, icp_options);
  timings.registration = t0.Elapsed();

  CloudEvaluation ev =
      EvaluateCloudImpl(cloud, &prepared, icp.target_from_source, options,
                        truth, include, &cloud_tree, &order);
  ev.scale = scale;
  ev.registration = icp;
  timings.distances = ev.timings.distances;
  timings.density = ev.timings.density;
  timings.colour = ev.timings.colour;
  if (!icp.usable()) {
    ev.usable = false;
    ev.message = std::string("registration ") + ToString(icp.status) + ": " +
                 icp.message + (ev.message.empty() ? "" : "; " + ev.message);
  }
  timings.total = t_start.Elapsed();
  ev.timings = timings;
  return ev;
}

// ------------------------------------------------------------ the image ---

bool ErrorImageOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(max_error_m > 0) || !std::isfinite(max_error_m)) {
    s << "max_error_m must be > 0 (got " << max_error_m << ")";
  } else if (point_radius_px < 0 || point_radius_px > 20) {
    s << "point_radius_px must be in [0, 20] (got " << point_radius_px << ")";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

namespace {

// The colour of t in [0, 1] (unsigned: viridis) or [-1, 1] (signed:
// blue-white-red), BGR.
class ErrorColours {
 public:
  explicit ErrorColours(bool signed_scale) : signed_(signed_scale) {
    cv::Mat ramp(1, 256, CV_8UC1);
    for (int k = 0; k < 256; ++k)
      ramp.at<uint8_t>(0, k) = static_cast<uint8_t>(k);
    cv::applyColorMap(ramp, lut_, cv::COLORMAP_VIRIDIS);
  }
  cv::Vec3b operator()(double t) const {
    if (!signed_) {
      const int k =
          static_cast<int>(std::lround(std::clamp(t, 0.0, 1.0) * 255));
      return lut_.at<cv::Vec3b>(0, k);
    }
    t = std::clamp(t, -1.0, 1.0);
    const double a = std::abs(t);
    const uint8_t fade = static_cast<uint8_t>(std::lround(255 * (1 - a)));
    // Positive (in front of the surface): red; negative: blue.
    return t >= 0 ? cv::Vec3b(fade, fade, 255) : cv::Vec3b(255, fade, fade);
  }

 private:
  bool signed_;
  cv::Mat lut_;
};

}  // namespace

cv::Mat RenderErrorImage(const std::vector<Eigen::Vector3f>& points_in_cloud,
                         const std::vector<float>& error_m,
                         const CameraIntrinsics& camera,
                         const Rigid3d& camera_from_cloud,
                         const ErrorImageOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_EQ(points_in_cloud.size(), error_m.size());
  CHECK_GT(camera.width, 0);
  CHECK_GT(camera.height, 0);
  const int w = camera.width, h = camera.height;
  const int legend = options.colour_bar ? 110 : 0;
  cv::Mat image(h, w + legend, CV_8UC3,
                cv::Scalar(options.background[0], options.background[1],
                           options.background[2]));
  cv::Mat depth(h, w, CV_32FC1,
                cv::Scalar(std::numeric_limits<float>::infinity()));
  const ErrorColours colours(options.signed_error);
  const int r = options.point_radius_px;
  for (size_t i = 0; i < points_in_cloud.size(); ++i) {
    const Eigen::Vector3d p =
        camera_from_cloud * points_in_cloud[i].cast<double>();
    if (!(p.z() > 0)) continue;
    const auto uv = camera.Project(p);
    if (!uv) continue;
    const int u = static_cast<int>(std::lround(uv->x()));
    const int v = static_cast<int>(std::lround(uv->y()));
    if (u < -r || v < -r || u >= w + r || v >= h + r) continue;
    const float e = error_m[i];
    const cv::Vec3b c =
        std::isfinite(e)
            ? colours(options.signed_error ? e / options.max_error_m
                                           : std::abs(e) / options.max_error_m)
            : options.no_error;
    const float z = static_cast<float>(p.z());
    for (int dv = -r; dv <= r; ++dv) {
      const int y = v + dv;
      if (y < 0 || y >= h) continue;
      for (int du = -r; du <= r; ++du) {
        const int x = u + du;
        if (x < 0 || x >= w) continue;
        float& zb = depth.at<float>(y, x);
        if (z >= zb) continue;
        zb = z;
        image.at<cv::Vec3b>(y, x) = c;
      }
    }
  }
  if (options.colour_bar) {
    const int x0 = w + 15, bar_w = 22;
    const int y0 = std::max(10, h / 10), y1 = h - std::max(10, h / 10);
    for (int y = y0; y <= y1; ++y) {
      const double t = static_cast<double>(y1 - y) / std::max(1, y1 - y0);
      const cv::Vec3b c = colours(options.signed_error ? 2 * t - 1 : t);
      cv::line(image, {x0, y}, {x0 + bar_w, y}, cv::Scalar(c[0], c[1], c[2]));
    }
    cv::rectangle(image, {x0, y0}, {x0 + bar_w, y1}, cv::Scalar(0, 0, 0));
    const double top_mm = options.max_error_m * 1e3;
    auto label = [&](int y, const std::string& text) {
      cv::putText(image, text, {x0 + bar_w + 5, y + 5},
                  cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1,
                  cv::LINE_AA);
    };
    std::ostringstream top, mid, bottom;
    top.precision(3);
    mid.precision(3);
    bottom.precision(3);
    if (options.signed_error) {
      top << "+" << top_mm << " mm";
      mid << "0 mm";
      bottom << "-" << top_mm << " mm";
    } else {
      top << top_mm << " mm";
      mid << top_mm / 2 << " mm";
      bottom << "0 mm";
    }
    label(y0, top.str());
    label((y0 + y1) / 2, mid.str());
    label(y1, bottom.str());
  }
  return image;
}

std::string EncodePngImage(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> buffer;
  if (image.empty() || !cv::imencode(".png", image, buffer)) {
    throw InputError(path + ": cannot encode the image as PNG");
  }
  return std::string(buffer.begin(), buffer.end());
}

void WritePngImage(const std::string& path, const cv::Mat& image) {
  WriteFileAtomically(path, EncodePngImage(path, image));
}

}  // namespace mmcal
