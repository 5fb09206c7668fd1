// The plane fit along the lidar's beams (beam_plane_fit.h).
#include "calib/lidar/beam_plane_fit.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"
#include "calib/core/kdtree.h"
#include "calib/core/parallel.h"
#include "calib/lidar/patch_grid.h"

namespace mmcal {
namespace {

// One return: its beam's unit ray, measured range and range sigma (the
// round's, at the range where the beam meets the round's starting plane).
struct BeamReturn {
  Eigen::Vector3d ray_in_cloud = Eigen::Vector3d::UnitX();
  double range_m = 0.0;
  double range_sigma_m = 0.0;
};

// The tangent basis rule of PlaneTangentBasis (calib/camera/stereo_planes.h,
// which this library may not include): t1 = unit(a x n) with a the
// coordinate axis least aligned with n (ties to the lower index), t2 = n x
// t1. The unit test checks that the two agree.
void TangentBasis(const Eigen::Vector3d& n, Eigen::Vector3d* t1,
                  Eigen::Vector3d* t2) {
  const Eigen::Vector3d a = n.cwiseAbs();
  int axis = 0;
  if (a.y() < a[axis]) axis = 1;
  if (a.z() < a[axis]) axis = 2;
  *t1 = Eigen::Vector3d::Unit(axis).cross(n).normalized();
  *t2 = n.cross(*t1);
}

// The normal equations of the range residuals at one plane: the tangent
// basis, the weighted centroid of the beams' points on the plane, the
// information J^T W J of (a1, a2, s) there, the gradient J^T W (r - rhat),
// and the residual sums.
struct Linearisation {
  bool ok = false;
  Eigen::Vector3d tangent_1 = Eigen::Vector3d::UnitX();
  Eigen::Vector3d tangent_2 = Eigen::Vector3d::UnitY();
  Eigen::Vector3d centroid_in_cloud = Eigen::Vector3d::Zero();
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
  double chi2 = 0.0;
  double sum_range_residual2_m2 = 0.0;
  double sum_distance2_m2 = 0.0;
  double max_lever_m = 0.0;  // largest |q - c|
};

Linearisation Linearise(const std::vector<BeamReturn>& returns,
                        const Eigen::Vector3d& normal, double offset_m) {
  Linearisation lin;
  TangentBasis(normal, &lin.tangent_1, &lin.tangent_2);
  // Pass 1: the centroid, weights 1 / (sigma n . u)^2.
  double sum_w = 0.0;
  Eigen::Vector3d sum_wq = Eigen::Vector3d::Zero();
  for (const BeamReturn& b : returns) {
    const double cosine = normal.dot(b.ray_in_cloud);
    if (!(std::abs(cosine) > 1e-9)) return lin;  // a beam along the plane
    const double plane_range_m = -offset_m / cosine;
    const double w = 1.0 / std::pow(b.range_sigma_m * cosine, 2);
    sum_w += w;
    sum_wq += w * plane_range_m * b.ray_in_cloud;
  }
  lin.centroid_in_cloud = sum_wq / sum_w;
  const Eigen::Vector3d& c = lin.centroid_in_cloud;
  // Pass 2: the rows (-t1 . (q - c), -t2 . (q - c), 1) / (n . u).
  for (const BeamReturn& b : returns) {
    const double cosine = normal.dot(b.ray_in_cloud);
    const double plane_range_m = -offset_m / cosine;
    const Eigen::Vector3d lever = plane_range_m * b.ray_in_cloud - c;
    const Eigen::Vector3d row =
        Eigen::Vector3d(-lin.tangent_1.dot(lever), -lin.tangent_2.dot(lever),
                        1.0) /
        cosine;
    const double w = 1.0 / (b.range_sigma_m * b.range_sigma_m);
    const double residual_m = b.range_m - plane_range_m;
    lin.information.noalias() += w * row * row.transpose();
    lin.gradient += w * residual_m * row;
    lin.chi2 += w * residual_m * residual_m;
    lin.sum_range_residual2_m2 += residual_m * residual_m;
    lin.sum_distance2_m2 += std::pow(cosine * residual_m, 2);
    lin.max_lever_m = std::max(lin.max_lever_m, lever.norm());
  }
  lin.ok = true;
  return lin;
}

// The angle block's smaller eigenvalue against its larger: a spread of
// returns along a line leaves one tilt undetermined.
bool Degenerate(const Eigen::Matrix3d& information) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig =
      SymmetricEigen<Eigen::Matrix2d>(information.topLeftCorner<2, 2>());
  return !(eig.eigenvalues()(0) > 1e-9 * eig.eigenvalues()(1)) ||
         !(information(2, 2) > 0);
}

BeamPlaneFit Failed(std::string message) {
  BeamPlaneFit f;
  f.message = std::move(message);
  return f;
}

// Gauss-Newton from (normal, offset_m) with the returns' sigmas fixed.
// Writes the solution into *fit (ok or the reason).
void GaussNewton(const std::vector<BeamReturn>& returns,
                 const BeamPlaneFitOptions& options, Eigen::Vector3d normal,
                 double offset_m, BeamPlaneFit* fit) {
  for (int it = 0; it < options.max_iterations; ++it) {
    const Linearisation lin = Linearise(returns, normal, offset_m);
    if (!lin.ok) {
      *fit = Failed("a beam runs along the plane");
      return;
    }
    if (Degenerate(lin.information)) {
      *fit = Failed("the returns are collinear: no plane");
      return;
    }
    const Eigen::Vector3d step = lin.information.ldlt().solve(lin.gradient);
    const Eigen::Vector3d moved =
        normal + step(0) * lin.tangent_1 + step(1) * lin.tangent_2;
    const Eigen::Vector3d through = lin.centroid_in_cloud + step(2) * normal;
    normal = moved.normalized();
    offset_m = -normal.dot(through);
    ++fit->iterations;
    const double move_m =
        std::abs(step(2)) + step.head<2>().norm() * lin.max_lever_m;
    if (move_m < options.convergence_m) break;
  }
  const Linearisation lin = Linearise(returns, normal, offset_m);
  if (!lin.ok || Degenerate(lin.information)) {
    *fit = Failed("the returns are collinear: no plane");
    return;
  }
  const int n = static_cast<int>(returns.size());
  fit->ok = true;
  fit->message = "ok";
  fit->normal_in_cloud = normal;
  fit->offset_m = -normal.dot(lin.centroid_in_cloud);
  fit->centroid_in_cloud = lin.centroid_in_cloud;
  fit->tangent_1_in_cloud = lin.tangent_1;
  fit->tangent_2_in_cloud = lin.tangent_2;
  fit->covariance = lin.information.inverse();
  fit->num_points = n;
  fit->rms_range_residual_m = std::sqrt(lin.sum_range_residual2_m2 / n);
  fit->rms_distance_m = std::sqrt(lin.sum_distance2_m2 / n);
  fit->variance_factor = lin.chi2 / (n - 3);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> angles =
      SymmetricEigen<Eigen::Matrix2d>(fit->covariance.topLeftCorner<2, 2>());
  fit->angle_sigma_rad = std::sqrt(std::max(0.0, angles.eigenvalues()(1)));
  fit->offset_sigma_m = std::sqrt(fit->covariance(2, 2));
}

}  // namespace

bool BeamPlaneFitOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (rounds < 1) {
    s << "rounds must be >= 1";
  } else if (!(reject_k_sigma > 0 && std::isfinite(reject_k_sigma))) {
    s << "reject_k_sigma must be > 0";
  } else if (!(min_abs_cosine >= 0 && min_abs_cosine < 1)) {
    s << "min_abs_cosine must be in [0, 1)";
  } else if (max_iterations < 1) {
    s << "max_iterations must be >= 1";
  } else if (!(convergence_m > 0 && std::isfinite(convergence_m))) {
    s << "convergence_m must be > 0";
  } else if (min_points < 4) {
    s << "min_points must be >= 4";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

BeamPlaneFit FitPlaneAlongBeams(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const RangeNoiseModel& noise,
    const std::vector<int>& candidates, const Plane3d& initial,
    const BeamPlaneFitOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_EQ(points_in_cloud.size(), range_sigmas_m.size());
  CHECK(initial.normal.norm() > 0) << "the initial plane has no normal";
  Eigen::Vector3d normal = initial.normal.normalized();
  double offset_m = initial.offset_m / initial.normal.norm();
  BeamPlaneFit fit;
  int iterations = 0;
  for (int round = 0; round < options.rounds; ++round) {
    std::vector<BeamReturn> returns;
    returns.reserve(candidates.size());
    for (const int i : candidates) {
      CHECK(i >= 0 && i < static_cast<int>(points_in_cloud.size()))
          << "candidate " << i << " is no point";
      CHECK(range_sigmas_m[i] > 0) << "range sigma must be positive";
      const Eigen::Vector3d& p = points_in_cloud[i];
      BeamReturn b;
      b.range_m = p.norm();
      if (!(b.range_m > 0)) continue;  // no ray
      b.ray_in_cloud = p / b.range_m;
      const double cosine = normal.dot(b.ray_in_cloud);
      if (std::abs(cosine) < options.min_abs_cosine) continue;
      const double plane_range_m = -offset_m / cosine;
      const double measured_sigma_m = noise.Sigma(b.range_m);
      b.range_sigma_m = plane_range_m > 0 && measured_sigma_m > 0
                            ? range_sigmas_m[i] * noise.Sigma(plane_range_m) /
                                  measured_sigma_m
                            : range_sigmas_m[i];
      if (round > 0 && std::abs(b.range_m - plane_range_m) >
                           options.reject_k_sigma * b.range_sigma_m) {
        continue;
      }
      returns.push_back(b);
    }
    if (static_cast<int>(returns.size()) < options.min_points) {
      return Failed("a plane fit along the beams needs at least " +
                    std::to_string(options.min_points) + " returns, got " +
                    std::to_string(returns.size()));
    }
    fit = BeamPlaneFit();
    GaussNewton(returns, options, normal, offset_m, &fit);
    iterations += fit.iterations;
    if (!fit.ok) return fit;
    normal = fit.normal_in_cloud;
    offset_m = fit.offset_m;
  }
  fit.num_candidates = static_cast<int>(candidates.size());
  fit.iterations = iterations;
  return fit;
}

bool FirstHitOptions::Check(std::string* why) const {
  std::string problem;
  if (!(patch_radius_m > 0.0)) {
    problem = "patch_radius_m must be > 0";
  } else if (!(k_sigma > 0.0)) {
    problem = "k_sigma must be > 0";
  } else if (min_plane_points < 1) {
    problem = "min_plane_points must be >= 1";
  } else if (num_threads < 0) {
    problem = "num_threads must be >= 0";
  } else if (!(junction_patch_radius_m > 0.0)) {
    problem = "junction_patch_radius_m must be > 0";
  }
  if (why != nullptr) *why = problem;
  return problem.empty();
}

std::vector<int> SelectFirstHitReturns(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const RangeNoiseModel& noise,
    const std::vector<SegmentedPlane>& planes, int plane,
    const FirstHitOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(plane >= 0 && plane < static_cast<int>(planes.size()));
  CHECK_EQ(range_sigmas_m.size(), points_in_cloud.size());
  // Each plane's patch (patch_grid.h): near its inliers.
  std::vector<int> used;  // planes that can occlude or claim a beam
  std::vector<std::unique_ptr<PatchGrid>> patches(planes.size()),
      wide(planes.size());
  for (size_t q = 0; q < planes.size(); ++q) {
    if (static_cast<int>(q) != plane &&
        static_cast<int>(planes[q].inliers.size()) < options.min_plane_points) {
      continue;
    }
    patches[q] = std::make_unique<PatchGrid>(points_in_cloud, planes[q].inliers,
                                             2.0 * options.patch_radius_m);
    if (options.exclude_junctions && static_cast<int>(q) != plane) {
      wide[q] =
          std::make_unique<PatchGrid>(points_in_cloud, planes[q].inliers,
                                      2.0 * options.junction_patch_radius_m);
    }
    used.push_back(static_cast<int>(q));
  }
  Eigen::AlignedBox3d box;
  for (const int i : planes[plane].inliers) box.extend(points_in_cloud[i]);
  const Eigen::Vector3d margin =
      Eigen::Vector3d::Constant(options.patch_radius_m);
  box = Eigen::AlignedBox3d(box.min() - margin, box.max() + margin);
  const Plane3d& own = planes[plane].plane;
  const auto first_hit = [&](size_t i) {
    const Eigen::Vector3d& p = points_in_cloud[i];
    if (!box.contains(p)) return false;
    const double r = p.norm();
    if (!(r > 0.0)) return false;
    const Eigen::Vector3d u = p / r;
    const double nu = own.normal.dot(u);
    if (nu == 0.0) return false;
    const double rhat = -own.offset_m / nu;
    if (!(rhat > 0.0)) return false;
    const double sigma = range_sigmas_m[i] * noise.Sigma(rhat) / noise.Sigma(r);
    if (!(std::abs(r - rhat) <= options.k_sigma * sigma)) return false;
    if (!patches[plane]->Near(rhat * u)) return false;
    for (const int q : used) {
      if (q == plane) continue;
      const double nq = planes[q].plane.normal.dot(u);
      if (nq == 0.0) continue;
      const double rq = -planes[q].plane.offset_m / nq;
      if (rq > 0.0 && rq < rhat && patches[q]->Near(rq * u)) return false;
      // A junction: the beam meets plane q within the two windows' reach, so
      // a return of either surface could fall into this window, and which
      // plane comes first there depends on patches that may end short of
      // the junction. Left out by the noise-free ranges alone.
      if (options.exclude_junctions && rq > 0.0 &&
          std::abs(rq - rhat) <= 2.0 * options.k_sigma * sigma &&
          wide[q]->Near(rq * u))
        return false;
    }
    return true;
  };
  // In chunks, merged in order.
  constexpr size_t kChunk = 1 << 16;
  const size_t n = points_in_cloud.size();
  const int chunks = static_cast<int>((n + kChunk - 1) / kChunk);
  std::vector<std::vector<int>> per_chunk(chunks);
  ParallelFor(chunks, ResolveThreadCount(options.num_threads), [&](int c) {
    const size_t end = std::min(n, (c + 1) * kChunk);
    for (size_t i = c * kChunk; i < end; ++i) {
      if (first_hit(i)) per_chunk[c].push_back(static_cast<int>(i));
    }
  });
  std::vector<int> selected;
  for (const std::vector<int>& part : per_chunk) {
    selected.insert(selected.end(), part.begin(), part.end());
  }
  return selected;
}

bool FlatnessOptions::Check(std::string* why) const {
  std::string problem;
  if (!(disc_radius_m > 0.0)) {
    problem = "disc_radius_m must be > 0";
  } else if (!(max_z > 0.0)) {
    problem = "max_z must be > 0";
  } else if (min_disc_points < 1) {
    problem = "min_disc_points must be >= 1";
  } else if (rounds < 1) {
    problem = "rounds must be >= 1";
  }
  if (why != nullptr) *why = problem;
  return problem.empty();
}

namespace {

// Which candidates lie in a disc whose normalised mean range error
// against `plane` exceeds options.max_z (LeaveOutUnevenDiscs). A return
// belongs to the disc where its beam meets the plane (noise-free): a disc
// taken over the measured points would gather the long returns of beams
// that pass beside it wherever the density of beams changes (the servo's
// poles), and see unevenness in the noise.
std::vector<char> UnevenDiscMembers(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const Plane3d& plane,
    const std::vector<int>& candidates, const FlatnessOptions& options) {
  const Eigen::Vector3d n = plane.normal.normalized();
  const size_t m = candidates.size();
  std::vector<Eigen::Vector3d> feet(m);
  std::vector<double> error(m), weight(m);
  for (size_t k = 0; k < m; ++k) {
    const Eigen::Vector3d& p = points_in_cloud[candidates[k]];
    const double r = p.norm();
    const Eigen::Vector3d u = p / r;
    const double nu = n.dot(u);
    const double rhat = std::abs(nu) > 1e-9 ? -plane.offset_m / nu : r;
    feet[k] = rhat * u;
    error[k] = r - rhat;
    weight[k] =
        1.0 / (range_sigmas_m[candidates[k]] * range_sigmas_m[candidates[k]]);
  }
  // Disc centres: the mean foot of each cell of half a radius.
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  const double cell = 0.5 * options.disc_radius_m;
  std::map<std::pair<int64_t, int64_t>, std::pair<Eigen::Vector3d, int>> cells;
  for (size_t k = 0; k < m; ++k) {
    const auto key = std::make_pair(
        static_cast<int64_t>(std::floor(feet[k].dot(e1) / cell)),
        static_cast<int64_t>(std::floor(feet[k].dot(e2) / cell)));
    auto& c = cells[key];
    if (c.second == 0) c.first.setZero();
    c.first += feet[k];
    ++c.second;
  }
  const KdTree3d tree(feet);
  std::vector<char> uneven(m, 0);
  for (const auto& [key, c] : cells) {
    const std::vector<int> disc =
        tree.WithinRadius(c.first / c.second, options.disc_radius_m);
    if (static_cast<int>(disc.size()) < options.min_disc_points) continue;
    double sum_ew = 0.0, sum_w = 0.0;
    for (const int k : disc) {
      sum_ew += error[k] * weight[k];
      sum_w += weight[k];
    }
    if (std::abs(sum_ew / std::sqrt(sum_w)) <= options.max_z) continue;
    for (const int k : disc) uneven[k] = 1;
  }
  return uneven;
}

}  // namespace

std::vector<int> LeaveOutUnevenDiscs(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const RangeNoiseModel& noise,
    const Plane3d& plane, const std::vector<int>& candidates,
    const FlatnessOptions& options, int* left_out) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_EQ(range_sigmas_m.size(), points_in_cloud.size());
  // The heights are taken against the plane refitted on the flat part: the
  // given plane carries the uneven part's pull, which would make discs far
  // from its centroid look uneven.
  Plane3d reference = plane;
  std::vector<char> uneven;
  std::vector<int> kept;
  for (int round = 0; round < options.rounds; ++round) {
    std::vector<char> now = UnevenDiscMembers(points_in_cloud, range_sigmas_m,
                                              reference, candidates, options);
    if (round > 0 && now == uneven) break;
    uneven.swap(now);
    kept.clear();
    for (size_t k = 0; k < candidates.size(); ++k)
      if (!uneven[k]) kept.push_back(candidates[k]);
    const BeamPlaneFit fit = FitPlaneAlongBeams(points_in_cloud, range_sigmas_m,
                                                noise, kept, reference);
    if (!fit.ok) break;
    reference = Plane3d{fit.normal_in_cloud, fit.offset_m};
  }
  if (left_out != nullptr)
    *left_out = static_cast<int>(candidates.size() - kept.size());
  return kept;
}

}  // namespace mmcal
