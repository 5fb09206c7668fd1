// The axis-offset calibration: subsample, segment, assign, robust solves,
// final least squares, covariance and observability
// (solvers/axis_calibration.h).
#include "solvers/axis_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>
#include <thread>
#include <unordered_set>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <ceres/ceres.h>
#include <ceres/crs_matrix.h>
#include <ceres/sphere_manifold.h>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"
#include "calib/core/kdtree.h"
#include "calib/core/stats.h"
#include "calib/core/text.h"
#include "calib/lidar/patch_grid.h"
#include "calib/spheres/sphere_cloud.h"

namespace mmcal {
namespace {

// Beam direction in the cloud at servo angle beta under the mount rotation
// r (matrix of servo_from_lidar.rotation).
Eigen::Vector3d BeamInCloud(const Eigen::Matrix3d& r, double alpha_rad,
                            double beta_rad) {
  const Eigen::Vector3d u =
      std::cos(alpha_rad) * r.col(0) + std::sin(alpha_rad) * r.col(1);
  const double cb = std::cos(beta_rad), sb = std::sin(beta_rad);
  return Eigen::Vector3d(cb * u.x() - sb * u.z(), u.y(),
                         sb * u.x() + cb * u.z());
}

// A plane's parameter blocks.
struct PlaneBlock {
  std::array<double, 3> normal{0, 0, 1};
  double offset_m = 0.0;
  Plane3d AsPlane() const {
    Plane3d p;
    p.normal = Eigen::Vector3d(normal[0], normal[1], normal[2]);
    p.offset_m = offset_m;
    return p;
  }
  static PlaneBlock From(const Plane3d& p) {
    PlaneBlock b;
    const Eigen::Vector3d n = p.normal.normalized();
    b.normal = {n.x(), n.y(), n.z()};
    b.offset_m = p.offset_m;
    return b;
  }
};

// Which plane each point of the solve subsample belongs to, and its sigma.
struct Assignment {
  std::vector<std::vector<int>> members;  // per plane: point indices, asc.
  std::vector<std::vector<double>> range_sigma_m;  // at the plane's range
  std::vector<std::vector<double>> cos_incidence;  // |n . u|
  int grazing = 0;        // near a plane (distance) but too oblique
  int near_junction = 0;  // left out near a junction of two planes
};

// Which plane each point's beam meets, by casting the beam (its direction
// and origin from the current model, free of the range noise) against the
// planes, each limited to its patch: the first plane the beam meets at a
// point near that plane's patch (PatchGrid) is the point's plane, and
// the point is kept when its measured range is within assign_k_sigma of the
// range there. Assigning by the measured point instead (the plane it is
// nearest to) biases the planes: near a corner, a point goes to the other
// plane depending on its own noise, which truncates each plane's residuals
// one-sidedly (0.3 mm in offset_x, 3 sigma, in the lab). Selecting on the
// noise-free hit and then on |range error| keeps the noise symmetric.
Assignment Assign(const LidarCloud& sub, const std::vector<PlaneBlock>& planes,
                  const std::vector<std::unique_ptr<PatchGrid>>& patches,
                  const Rigid3d& servo_from_lidar,
                  const AxisCalibrationOptions& options) {
  const int n = static_cast<int>(sub.points.size());
  const int num_planes = static_cast<int>(planes.size());
  const Eigen::Matrix3d r = servo_from_lidar.rotation.toRotationMatrix();
  const double cos_max = std::cos(options.max_incidence_deg * M_PI / 180);
  std::vector<Plane3d> p(num_planes);
  for (int j = 0; j < num_planes; ++j) p[j] = planes[j].AsPlane();
  std::vector<int> label(n, -1);
  std::vector<double> sigma(n, 0.0), cosine(n, 1.0);
  std::vector<char> grazing(n, 0), near_junction(n, 0);
  auto work = [&](int begin, int end) {
    std::vector<std::pair<double, int>> hits;  // (range to the plane, plane)
    for (int i = begin; i < end; ++i) {
      const CloudPoint& q = sub.points[i];
      const Eigen::Vector3d u = BeamInCloud(r, q.alpha_rad, q.beta_rad);
      hits.clear();
      for (int j = 0; j < num_planes; ++j) {
        const double nu = p[j].normal.dot(u);
        if (nu == 0.0) continue;
        // r - D / (n . u): the range at which the beam meets the plane.
        const double r_plane =
            q.range_m - p[j].SignedDistance(q.p_in_cloud) / nu;
        if (r_plane > 0) hits.push_back({r_plane, j});
      }
      std::sort(hits.begin(), hits.end());
      for (const auto& [r_plane, j] : hits) {
        const Eigen::Vector3d hit = q.p_in_cloud + (r_plane - q.range_m) * u;
        if (!patches[j]->Near(hit)) continue;
        const double c = std::abs(p[j].normal.dot(u));
        if (c < cos_max) {
          grazing[i] = 1;
          break;
        }
        // The range sigma at the plane's range, free of the noise (see
        // residuals/point_to_plane.h).
        const double range_sigma = q.range_sigma_m *
                                   options.noise.Sigma(r_plane) /
                                   options.noise.Sigma(q.range_m);
        // Near a junction the beam meets another plane within the two
        // windows' reach: a return there could fall into either window,
        // and which plane comes first depends on patches that end short of
        // the junction (each segmentation gives the band to one of them).
        // Left out, by the noise-free ranges alone.
        bool junction = false;
        if (options.exclude_junctions) {
          for (const auto& [r_other, other] : hits) {
            junction |=
                other != j && std::abs(r_other - r_plane) <=
                                  2 * options.assign_k_sigma * range_sigma;
          }
        }
        if (junction) {
          near_junction[i] = 1;
        } else if (std::abs(q.range_m - r_plane) <=
                   options.assign_k_sigma * range_sigma) {
          label[i] = j;
          sigma[i] = range_sigma;
          cosine[i] = c;
        }
        break;
      }
    }
  };
  const int threads = std::max(1, std::min(options.num_threads, 8));
  if (threads == 1 || n < 10000) {
    work(0, n);
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back(work, static_cast<int>(int64_t{n} * t / threads),
                        static_cast<int>(int64_t{n} * (t + 1) / threads));
    }
    for (std::thread& t : pool) t.join();
  }
  Assignment a;
  a.members.resize(num_planes);
  a.range_sigma_m.resize(num_planes);
  a.cos_incidence.resize(num_planes);
  for (int i = 0; i < n; ++i) {
    if (label[i] >= 0) {
      a.members[label[i]].push_back(i);
      a.range_sigma_m[label[i]].push_back(sigma[i]);
      a.cos_incidence[label[i]].push_back(cosine[i]);
    }
    a.grazing += grazing[i];
    a.near_junction += near_junction[i];
  }
  return a;
}

// Keeps the planes with at least min_points members and, when max_whitened
// is given, a whitened RMS at most that (order kept). Returns whether any
// was dropped; nothing moves otherwise (the problem's blocks point into
// *planes).
bool DropPlanes(int min_points, const std::vector<double>* whitened_rms,
                double max_whitened, std::vector<PlaneBlock>* planes,
                std::vector<std::unique_ptr<PatchGrid>>* patches,
                Assignment* a) {
  auto keep = [&](size_t j) {
    return static_cast<int>(a->members[j].size()) >= min_points &&
           (whitened_rms == nullptr || (*whitened_rms)[j] <= max_whitened);
  };
  bool all = true;
  for (size_t j = 0; j < planes->size(); ++j) all = all && keep(j);
  if (all) return false;
  std::vector<PlaneBlock> kept_planes;
  std::vector<std::unique_ptr<PatchGrid>> kept_patches;
  Assignment kept;
  kept.grazing = a->grazing;
  for (size_t j = 0; j < planes->size(); ++j) {
    if (!keep(j)) {
      VLOG(1) << "plane dropped: " << a->members[j].size() << " points"
              << (whitened_rms
                      ? ", whitened RMS " + std::to_string((*whitened_rms)[j])
                      : std::string());
      continue;
    }
    kept_planes.push_back((*planes)[j]);
    kept_patches.push_back(std::move((*patches)[j]));
    kept.members.push_back(std::move(a->members[j]));
    kept.range_sigma_m.push_back(std::move(a->range_sigma_m[j]));
    kept.cos_incidence.push_back(std::move(a->cos_incidence[j]));
  }
  *planes = std::move(kept_planes);
  *patches = std::move(kept_patches);
  *a = std::move(kept);
  return true;
}

// Whitened RMS of each plane's members at the current positions.
std::vector<double> WhitenedRms(const LidarCloud& sub,
                                const std::vector<PlaneBlock>& planes,
                                const Assignment& a) {
  std::vector<double> out(planes.size(), 0.0);
  for (size_t j = 0; j < planes.size(); ++j) {
    const Plane3d p = planes[j].AsPlane();
    double sum = 0.0;
    for (size_t k = 0; k < a.members[j].size(); ++k) {
      const double w =
          p.SignedDistance(sub.points[a.members[j][k]].p_in_cloud) /
          (a.range_sigma_m[j][k] * a.cos_incidence[j][k]);
      sum += w * w;
    }
    out[j] = std::sqrt(sum / std::max<size_t>(1, a.members[j].size()));
  }
  return out;
}

// The limit of a plane's whitened RMS: max_ratio times the (upper) median
// over the planes, or times 1 (the noise model) when that is larger. A plane
// that is no plane, or a mixture of surfaces, stands out against the others,
// and a noise model too small overall does not drop them all.
double WhitenedLimit(std::vector<double> rms, double max_ratio) {
  if (rms.empty()) return 0.0;
  // The upper median (for an even count the larger of the two middle
  // values), as this limit has always been taken; calib/core/stats.h's
  // Median averages the two and could drop other planes.
  std::nth_element(rms.begin(), rms.begin() + rms.size() / 2, rms.end());
  return max_ratio * std::max(1.0, rms[rms.size() / 2]);
}

PointRobustifier MakeRobustifier(const std::string& loss, double scale) {
  PointRobustifier r;
  r.scale = scale;
  if (loss == "huber") r.kernel = PointRobustifier::Kernel::kHuber;
  if (loss == "cauchy") r.kernel = PointRobustifier::Kernel::kCauchy;
  return r;
}

struct AxisPrior {
  std::array<double, kNumAxisParams> centre{};
  std::array<double, kNumAxisParams> sigma{};
};

// One Ceres problem over the axis block and the planes.
class AxisProblem {
 public:
  // `prior` (may be null): the weak prior's centre and sigmas.
  AxisProblem(const LidarCloud& sub, const Assignment& a,
              const AxisGauge& gauge, const PointRobustifier& robust,
              int batch_size, const AxisPrior* prior,
              std::array<double, kNumAxisParams>* axis,
              std::vector<PlaneBlock>* planes)
      : axis_(axis), planes_(planes) {
    problem_.AddParameterBlock(axis->data(), kNumAxisParams);
    if (prior != nullptr) {
      prior_block_ = problem_.AddResidualBlock(
          AxisPriorError::Create(prior->centre, prior->sigma), nullptr,
          axis->data());
    }
    for (size_t j = 0; j < planes->size(); ++j) {
      PlaneBlock& b = (*planes)[j];
      problem_.AddParameterBlock(b.normal.data(), 3,
                                 new ceres::SphereManifold<3>());
      problem_.AddParameterBlock(&b.offset_m, 1);
      const std::vector<int>& m = a.members[j];
      for (size_t start = 0; start < m.size(); start += batch_size) {
        const size_t end = std::min(m.size(), start + batch_size);
        std::vector<PlanePointMeasurement> batch;
        batch.reserve(end - start);
        for (size_t k = start; k < end; ++k) {
          const CloudPoint& q = sub.points[m[k]];
          batch.push_back(
              {q.range_m, q.alpha_rad, q.beta_rad, a.range_sigma_m[j][k]});
        }
        data_blocks_.push_back(problem_.AddResidualBlock(
            new LidarPlanePointsCost(batch, gauge, robust), nullptr,
            axis->data(), b.normal.data(), &b.offset_m));
        num_residuals_ += static_cast<int>(end - start);
      }
    }
  }

  ceres::Solver::Summary Solve(const AxisCalibrationOptions& options) {
    ceres::Solver::Options o;
    o.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    o.max_num_iterations = options.max_iterations;
    o.num_threads = options.num_threads;
    o.minimizer_progress_to_stdout = options.verbose;
    // Tight enough that the estimate sits at the minimum well below its
    // sigma (the NEES test checks it).
    o.function_tolerance = 1e-10;
    o.parameter_tolerance = 1e-10;
    o.gradient_tolerance = 1e-12;
    ceres::Solver::Summary s;
    ceres::Solve(o, &problem_, &s);
    VLOG(1) << "axis solve: " << s.BriefReport() << ", "
            << s.total_time_in_seconds << " s";
    return s;
  }

  // Information of the axis block with the planes marginalised (Schur
  // complement of J^T J in tangent coordinates).
  Eigen::Matrix4d MarginalInformation() {
    std::vector<double*> blocks = {axis_->data()};
    for (PlaneBlock& b : *planes_) {
      blocks.push_back(b.normal.data());
      blocks.push_back(&b.offset_m);
    }
    ceres::Problem::EvaluateOptions eval;
    eval.parameter_blocks = blocks;
    eval.residual_blocks = data_blocks_;  // the data's, without the prior
    eval.apply_loss_function = false;
    ceres::CRSMatrix crs;
    double cost = 0.0;
    CHECK(problem_.Evaluate(eval, &cost, nullptr, nullptr, &crs));
    Eigen::MatrixXd h = Eigen::MatrixXd::Zero(crs.num_cols, crs.num_cols);
    for (int r = 0; r < crs.num_rows; ++r) {
      for (int a = crs.rows[r]; a < crs.rows[r + 1]; ++a) {
        for (int b = a; b < crs.rows[r + 1]; ++b) {
          const int ca = crs.cols[a], cb = crs.cols[b];
          h(std::min(ca, cb), std::max(ca, cb)) +=
              crs.values[a] * crs.values[b];
        }
      }
    }
    h = h.selfadjointView<Eigen::Upper>();
    const int np = crs.num_cols - kNumAxisParams;
    const Eigen::Matrix4d haa = h.topLeftCorner<4, 4>();
    if (np == 0) return haa;
    const Eigen::MatrixXd hap = h.topRightCorner(4, np);
    const Eigen::MatrixXd hpp = h.bottomRightCorner(np, np);
    // Pseudo-inverse of the (block-diagonal) plane part: a degenerate plane
    // is not the axis' business.
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig =
        SymmetricEigen<Eigen::MatrixXd>(hpp);
    const double max_ev = std::max(eig.eigenvalues().maxCoeff(), 0.0);
    Eigen::VectorXd inv = eig.eigenvalues();
    for (int i = 0; i < inv.size(); ++i)
      inv(i) = inv(i) > 1e-12 * max_ev ? 1.0 / inv(i) : 0.0;
    const Eigen::MatrixXd hpp_inv =
        eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
    return haa - hap * hpp_inv * hap.transpose();
  }

  // The cost of the data alone (the final cost minus the prior's).
  double DataCost(double total_cost) {
    if (prior_block_ == nullptr) return total_cost;
    double prior_cost = 0.0;
    problem_.EvaluateResidualBlock(prior_block_, false, &prior_cost, nullptr,
                                   nullptr);
    return total_cost - prior_cost;
  }

  ceres::Problem* problem() { return &problem_; }
  int num_residuals() const { return num_residuals_; }
  int num_free_params() const {
    return kNumAxisParams + 3 * static_cast<int>(planes_->size());
  }

 private:
  ceres::Problem problem_;
  std::array<double, kNumAxisParams>* axis_;
  std::vector<PlaneBlock>* planes_;
  std::vector<ceres::ResidualBlockId> data_blocks_;
  ceres::ResidualBlockId prior_block_ = nullptr;
  int num_residuals_ = 0;
};

// Eigen-decomposition of the axis information with the tilts scaled by the
// reference range, and the directions whose eigenvalue is below
// min_relative_information times the largest (indices into the ascending
// eigenvalues).
struct ScaledSpectrum {
  Eigen::Vector4d eigenvalues;
  Eigen::Matrix4d eigenvectors;
  std::vector<int> weak;
};

ScaledSpectrum Spectrum(const Eigen::Matrix4d& information,
                        const AxisCalibrationOptions& options) {
  const Eigen::Vector4d scale(options.reference_range_m,
                              options.reference_range_m, 1.0, 1.0);
  const Eigen::Matrix4d scaled = scale.cwiseInverse().asDiagonal() *
                                 information *
                                 scale.cwiseInverse().asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig =
      SymmetricEigen<Eigen::Matrix4d>(scaled);
  ScaledSpectrum out;
  out.eigenvalues = eig.eigenvalues();
  out.eigenvectors = eig.eigenvectors();
  const double max_ev = std::max(out.eigenvalues.maxCoeff(), 0.0);
  for (int i = 0; i < 4; ++i) {
    if (!(out.eigenvalues(i) >= options.min_relative_information * max_ev) ||
        max_ev == 0.0)
      out.weak.push_back(i);
  }
  return out;
}

std::vector<int> WeakDirections(const Eigen::Matrix4d& information,
                                const AxisCalibrationOptions& options) {
  return Spectrum(information, options).weak;
}

// Step 1's nested random subsamples (docs/axis-calibration.md): the solve
// subsample `sub`, re-projected with the prior; the rounds' `rsub` within
// it; and the segmentation's points within that (prefixes of random
// permutations).
struct AxisSubsamples {
  std::vector<int> order;  // sub's points as indices into the cloud, asc.
  LidarCloud sub;
  std::vector<Eigen::Vector3d> nominal;  // sub's positions under the prior
  LidarCloud rsub;
  std::vector<int> seg_index;  // into rsub, ascending
};

AxisSubsamples Subsample(const LidarCloud& cloud, const Rigid3d& prior_model,
                         const AxisCalibrationOptions& options) {
  AxisSubsamples s;
  std::mt19937_64 rng(options.seed);
  const int n_cloud = static_cast<int>(cloud.points.size());
  s.order.resize(n_cloud);
  std::iota(s.order.begin(), s.order.end(), 0);
  const int n_sub =
      options.max_points > 0 ? std::min(n_cloud, options.max_points) : n_cloud;
  for (int k = 0; k < n_sub && n_sub < n_cloud; ++k) {
    std::swap(s.order[k], s.order[k + static_cast<int>(rng() % (n_cloud - k))]);
  }
  s.order.resize(n_sub);
  std::sort(s.order.begin(), s.order.end());
  s.sub.points.reserve(n_sub);
  for (int i : s.order) s.sub.points.push_back(cloud.points[i]);
  ReprojectCloud(prior_model, &s.sub);
  s.nominal = s.sub.Positions();
  std::vector<int> permutation(n_sub);
  std::iota(permutation.begin(), permutation.end(), 0);
  std::shuffle(permutation.begin(), permutation.end(), rng);
  const int n_round = options.round_max_points > 0
                          ? std::min(n_sub, options.round_max_points)
                          : n_sub;
  std::vector<int> round_index(permutation.begin(),
                               permutation.begin() + n_round);
  std::sort(round_index.begin(), round_index.end());
  s.rsub.points.reserve(n_round);
  for (int i : round_index) s.rsub.points.push_back(s.sub.points[i]);
  s.seg_index.resize(n_round);
  std::iota(s.seg_index.begin(), s.seg_index.end(), 0);
  std::shuffle(s.seg_index.begin(), s.seg_index.end(), rng);
  s.seg_index.resize(std::min(n_round, options.segmentation_max_points));
  std::sort(s.seg_index.begin(), s.seg_index.end());
  return s;
}

// What the rounds and the final stage refine: the 4 parameters (the gauge
// held), the planes with their patches and assigned points, and the last
// solve's Ceres summary. Problems point into axis and planes.
struct AxisState {
  std::array<double, kNumAxisParams> axis{};
  AxisGauge gauge;
  std::vector<PlaneBlock> planes;
  std::vector<std::unique_ptr<PatchGrid>> patches;
  Assignment assignment;
  ceres::Solver::Summary ceres_summary;
  Rigid3d Model() const { return ServoFromLidarFromAxisParams(axis, gauge); }
};

// The losses and the weak prior every solve shares.
struct AxisSolveSetup {
  PointRobustifier robust;  // the rounds' loss
  AxisPrior prior;
  bool use_prior = false;
  const AxisPrior* Prior() const { return use_prior ? &prior : nullptr; }
};

AxisSolveSetup MakeSetup(const std::array<double, kNumAxisParams>& axis,
                         const AxisCalibrationOptions& options) {
  AxisSolveSetup setup;
  setup.robust = MakeRobustifier(options.loss, options.loss_scale);
  setup.prior.centre = axis;
  setup.prior.sigma = {
      options.prior_tilt_sigma_rad, options.prior_tilt_sigma_rad,
      options.prior_offset_sigma_m, options.prior_offset_sigma_m};
  setup.use_prior =
      options.prior_tilt_sigma_rad > 0 && options.prior_offset_sigma_m > 0;
  return setup;
}

// Builds the problem over `cloud`'s assigned points (residual blocks, plane
// manifolds, the prior) and solves it; its iterations are added to the
// summary. The problem is returned for the covariance.
std::unique_ptr<AxisProblem> SolveAxis(const LidarCloud& cloud,
                                       const PointRobustifier& robust,
                                       const AxisPrior* prior,
                                       const AxisCalibrationOptions& options,
                                       AxisState* state,
                                       AxisCalibrationSummary* summary) {
  auto problem = std::make_unique<AxisProblem>(
      cloud, state->assignment, state->gauge, robust, options.batch_size, prior,
      &state->axis, &state->planes);
  state->ceres_summary = problem->Solve(options);
  summary->iterations +=
      static_cast<int>(state->ceres_summary.iterations.size());
  return problem;
}

// Planes a round segmented, with their patches.
struct PlaneCandidates {
  std::vector<PlaneBlock> planes;
  std::vector<std::unique_ptr<PatchGrid>> patches;
  int num_segmented = 0;
};

// SegmentPlanes on the segmentation subsample of the current cloud.
PlaneCandidates SegmentRound(const LidarCloud& rsub,
                             const std::vector<int>& seg_index, int round,
                             const AxisCalibrationOptions& options) {
  std::vector<Eigen::Vector3d> seg_points;
  seg_points.reserve(seg_index.size());
  for (int i : seg_index) seg_points.push_back(rsub.points[i].p_in_cloud);
  PlaneSegmentationOptions seg = options.segmentation;
  seg.seed = options.seed + round;
  const std::vector<SegmentedPlane> segmented = SegmentPlanes(seg_points, seg);
  PlaneCandidates c;
  c.num_segmented = static_cast<int>(segmented.size());
  for (const SegmentedPlane& s : segmented) {
    c.planes.push_back(PlaneBlock::From(s.plane));
    c.patches.push_back(std::make_unique<PatchGrid>(seg_points, s.inliers,
                                                    options.assign_max_gap_m));
  }
  return c;
}

// The round's planes and assignment replace the state's; each plane starts
// from the least-squares fit of its points.
void AdoptPlanes(const LidarCloud& rsub, PlaneCandidates* candidates,
                 Assignment* assignment, AxisState* state) {
  state->planes = std::move(candidates->planes);
  state->patches = std::move(candidates->patches);
  state->assignment = std::move(*assignment);
  const std::vector<Eigen::Vector3d> positions = rsub.Positions();
  for (size_t j = 0; j < state->planes.size(); ++j)
    state->planes[j] =
        PlaneBlock::From(FitPlane(positions, state->assignment.members[j]));
}

// How a robust round ended.
enum class RoundEnd {
  kNext,    // go on with the next round
  kStop,    // the rounds end here; the final stage follows
  kFailed,  // the calibration cannot go on (*why says why)
};

// Step 2, one round: segment the current cloud, assign, solve robustly;
// planes far less planar than the others (mixtures of surfaces: a table top
// with what stands on it, a slab through several objects) are dropped and
// the problem re-solved. The rounds stop when the scene cannot determine
// some direction (no use in more rounds: the prior holds it; the final
// stage reports it).
RoundEnd RobustRound(int round, const std::vector<int>& seg_index,
                     const AxisSolveSetup& setup,
                     const AxisCalibrationOptions& options, LidarCloud* rsub,
                     AxisState* state, AxisCalibrationSummary* summary,
                     std::string* why) {
  SteadyTime t = Now();
  PlaneCandidates candidates = SegmentRound(*rsub, seg_index, round, options);
  summary->segmentation_time_s += SecondsSince(t);
  t = Now();
  Assignment assignment = Assign(*rsub, candidates.planes, candidates.patches,
                                 state->Model(), options);
  DropPlanes(options.min_plane_points, nullptr, 0.0, &candidates.planes,
             &candidates.patches, &assignment);
  summary->assignment_time_s += SecondsSince(t);
  if (candidates.planes.empty()) {
    if (round > 0) {
      // Keep the previous round's planes (the final stage re-assigns).
      summary->warnings.push_back(
          "round " + std::to_string(round) +
          " found no plane; the previous round's planes are kept");
      return RoundEnd::kStop;
    }
    *why = "no plane with at least " +
           std::to_string(options.min_plane_points) + " points was found (" +
           std::to_string(candidates.num_segmented) + " segmented)";
    return RoundEnd::kFailed;
  }
  AdoptPlanes(*rsub, &candidates, &assignment, state);
  t = Now();
  SolveAxis(*rsub, setup.robust, setup.Prior(), options, state, summary);
  summary->solve_time_s += SecondsSince(t);
  ReprojectCloud(state->Model(), rsub);
  const std::vector<double> whitened =
      WhitenedRms(*rsub, state->planes, state->assignment);
  if (DropPlanes(options.min_plane_points, &whitened,
                 WhitenedLimit(whitened, options.max_plane_rms_ratio),
                 &state->planes, &state->patches, &state->assignment)) {
    if (state->planes.empty()) {
      *why = "no plane is planar enough";
      return RoundEnd::kFailed;
    }
    t = Now();
    SolveAxis(*rsub, setup.robust, setup.Prior(), options, state, summary);
    summary->solve_time_s += SecondsSince(t);
    ReprojectCloud(state->Model(), rsub);
  }
  summary->rounds = round + 1;
  {
    AxisProblem check(*rsub, state->assignment, state->gauge, setup.robust,
                      options.batch_size, nullptr, &state->axis,
                      &state->planes);
    if (!WeakDirections(check.MarginalInformation(), options).empty()) {
      VLOG(1) << "round " << round << ": weak directions, rounds stop";
      return RoundEnd::kStop;
    }
  }
  const std::array<double, kNumAxisParams>& axis = state->axis;
  VLOG(1) << "round " << round << ": " << state->planes.size() << " planes, "
          << state->ceres_summary.num_residuals << " points, axis " << axis[0]
          << " " << axis[1] << " " << axis[2] << " " << axis[3];
  return RoundEnd::kNext;
}

// Keeps plane j's assigned points for which keep(point index, its range
// sigma, its |cos| of incidence) holds, with their sigmas and cosines;
// returns how many were dropped.
template <typename Keep>
int KeepMembers(size_t j, const Keep& keep, Assignment* assignment) {
  std::vector<int> members;
  std::vector<double> sigmas, cosines;
  int dropped = 0;
  for (size_t m = 0; m < assignment->members[j].size(); ++m) {
    const int i = assignment->members[j][m];
    const double s = assignment->range_sigma_m[j][m];
    const double c = assignment->cos_incidence[j][m];
    if (!keep(i, s, c)) {
      ++dropped;
      continue;
    }
    members.push_back(i);
    sigmas.push_back(s);
    cosines.push_back(c);
  }
  assignment->members[j].swap(members);
  assignment->range_sigma_m[j].swap(sigmas);
  assignment->cos_incidence[j].swap(cosines);
  return dropped;
}

// Drops the assigned points whose whitened residual at the current estimate
// exceeds k; returns how many.
int RejectOutliers(const LidarCloud& sub, double k,
                   const std::vector<PlaneBlock>& planes,
                   Assignment* assignment) {
  int rejected = 0;
  for (size_t j = 0; j < planes.size(); ++j) {
    const Plane3d plane = planes[j].AsPlane();
    rejected += KeepMembers(
        j,
        [&](int i, double s, double c) {
          return std::abs(plane.SignedDistance(sub.points[i].p_in_cloud) /
                          (s * c)) <= k;
        },
        assignment);
  }
  return rejected;
}

// The balls on the planes (AxisCalibrationOptions::ball_radius_m): bumps
// found on each plane's assigned points and the cloud's unassigned ones at
// the current model, and the assigned returns whose beam (origin and
// direction from the model, free of the range noise) meets their plane
// within ball_exclusion_radii radii of a bump's centre left out. Returns
// how many were.
int ExcludeBalls(const LidarCloud& sub, const Rigid3d& servo_from_lidar,
                 const std::vector<PlaneBlock>& planes,
                 const AxisCalibrationOptions& options, Assignment* assignment,
                 AxisCalibrationSummary* summary) {
  if (options.ball_radius_m <= 0) return 0;
  std::vector<SegmentedPlane> segmented(planes.size());
  for (size_t j = 0; j < planes.size(); ++j) {
    segmented[j].plane = planes[j].AsPlane();
    segmented[j].inliers = assignment->members[j];
  }
  const std::vector<double> sigmas = sub.RangeSigmas();
  LidarSphereDetectionOptions detection =
      LidarSphereDetectionOptions::BallsOnWalls(options.ball_radius_m);
  detection.noise = options.noise;
  const LidarSphereDetection found = DetectWallBumpsOnPlanes(
      sub.Positions(), sigmas, std::move(segmented), detection);
  const Eigen::Matrix3d r = servo_from_lidar.rotation.toRotationMatrix();
  const double exclusion_m =
      options.ball_exclusion_radii * options.ball_radius_m;
  int excluded = 0;
  for (size_t j = 0; j < planes.size(); ++j) {
    std::vector<Eigen::Vector3d> centres;
    for (const LidarSphereCandidate& c : found.candidates)
      if (c.wall == static_cast<int>(j)) centres.push_back(c.sphere.centre);
    if (centres.empty()) continue;
    const Plane3d plane = planes[j].AsPlane();
    excluded += KeepMembers(
        j,
        [&](int i, double, double) {
          const CloudPoint& q = sub.points[i];
          const Eigen::Vector3d u = BeamInCloud(r, q.alpha_rad, q.beta_rad);
          const Eigen::Vector3d origin = q.p_in_cloud - q.range_m * u;
          const Eigen::Vector3d on_plane =
              origin - (plane.SignedDistance(origin) / plane.normal.dot(u)) * u;
          for (const Eigen::Vector3d& c : centres)
            if ((on_plane - c).norm() < exclusion_m) return false;
          return true;
        },
        assignment);
  }
  summary->ball_centres_in_cloud.clear();
  for (const LidarSphereCandidate& c : found.candidates)
    summary->ball_centres_in_cloud.push_back(c.sphere.centre);
  return excluded;
}

// Each plane's assigned points without the discs where the surface is not
// flat (LeaveOutUnevenDiscs at the current positions); returns how many
// were left out.
int LeaveOutUneven(const LidarCloud& sub, const std::vector<PlaneBlock>& planes,
                   const AxisCalibrationOptions& options,
                   Assignment* assignment) {
  if (!options.leave_out_uneven) return 0;
  const std::vector<Eigen::Vector3d> positions = sub.Positions();
  const std::vector<double> sigmas = sub.RangeSigmas();
  std::vector<char> flat(sub.points.size(), 0);
  int left_out = 0;
  for (size_t j = 0; j < planes.size(); ++j) {
    for (const int i : LeaveOutUnevenDiscs(
             positions, sigmas, options.noise, planes[j].AsPlane(),
             assignment->members[j], options.flatness)) {
      flat[i] = 1;
    }
    left_out += KeepMembers(
        j, [&](int i, double, double) { return flat[i] != 0; }, assignment);
    for (const int i : assignment->members[j]) flat[i] = 0;
  }
  return left_out;
}

// Step 3: the whole solve subsample re-assigned with the refined model and
// the last planes (their patches from the rounds' points), the balls' returns
// left out (ExcludeBalls), then the uneven discs (LeaveOutUneven), points
// beyond
// outlier_k_sigma rejected, least squares (trivial loss), repeated until no
// point is rejected. Returns the final problem, or null with *why.
std::unique_ptr<AxisProblem> FinalSolve(const LidarCloud& rsub,
                                        const AxisSolveSetup& setup,
                                        const AxisCalibrationOptions& options,
                                        LidarCloud* sub, AxisState* state,
                                        AxisCalibrationSummary* summary,
                                        std::string* why) {
  const SteadyTime t = Now();
  {
    const std::vector<Eigen::Vector3d> positions = rsub.Positions();
    for (size_t j = 0; j < state->planes.size(); ++j)
      state->patches[j] = std::make_unique<PatchGrid>(
          positions, state->assignment.members[j], options.assign_max_gap_m);
  }
  ReprojectCloud(state->Model(), sub);
  state->assignment =
      Assign(*sub, state->planes, state->patches, state->Model(), options);
  summary->num_points_grazing = state->assignment.grazing;
  summary->num_points_near_junctions = state->assignment.near_junction;
  summary->num_points_near_balls =
      ExcludeBalls(*sub, state->Model(), state->planes, options,
                   &state->assignment, summary);
  summary->num_points_uneven =
      LeaveOutUneven(*sub, state->planes, options, &state->assignment);
  const PointRobustifier trivial;
  std::unique_ptr<AxisProblem> problem;
  for (int pass = 0; pass < 3; ++pass) {
    const int rejected = RejectOutliers(*sub, options.outlier_k_sigma,
                                        state->planes, &state->assignment);
    summary->num_points_rejected += rejected;
    const bool dropped =
        DropPlanes(options.min_plane_points, nullptr, 0.0, &state->planes,
                   &state->patches, &state->assignment);
    if (state->planes.empty()) {
      *why = "every plane lost its points to the rejection";
      return nullptr;
    }
    if (pass > 0 && rejected == 0 && !dropped) break;
    problem = SolveAxis(*sub, trivial, setup.Prior(), options, state, summary);
    ReprojectCloud(state->Model(), sub);
  }
  summary->solve_time_s += SecondsSince(t);
  return problem;
}

// Termination, points used, degrees of freedom and the variance factor of
// the final solve (of the data, without the prior).
void SummariseFinalSolve(const ceres::Solver::Summary& ceres_summary,
                         AxisProblem* problem,
                         AxisCalibrationSummary* summary) {
  summary->termination =
      ceres::TerminationTypeToString(ceres_summary.termination_type);
  summary->num_points_used = problem->num_residuals();
  summary->degrees_of_freedom =
      problem->num_residuals() - problem->num_free_params();
  summary->variance_factor =
      summary->degrees_of_freedom > 0
          ? 2.0 * problem->DataCost(ceres_summary.final_cost) /
                summary->degrees_of_freedom
          : 0.0;
}

// Each final plane's points as indices into the input cloud, ascending.
std::vector<std::vector<int>> PlanePointIndices(const std::vector<int>& order,
                                                const Assignment& assignment) {
  std::vector<std::vector<int>> out;
  for (const std::vector<int>& m : assignment.members) {
    std::vector<int> in_cloud;
    in_cloud.reserve(m.size());
    for (int i : m) in_cloud.push_back(order[i]);
    out.push_back(std::move(in_cloud));
  }
  return out;
}

// The plane's signed distances before (the points under the prior against
// their own plane `before`) and after, binned over +-4 times the larger
// RMS (AxisPlaneStatistics::residuals_before, residuals_after).
void ResidualHistograms(const LidarCloud& sub,
                        const std::vector<Eigen::Vector3d>& nominal,
                        const std::vector<int>& members, const Plane3d& before,
                        AxisPlaneStatistics* st) {
  const double half_m =
      4.0 * std::max({st->rms_before_m, st->rms_after_m, 1e-6});
  st->residual_lo_m = -half_m;
  st->residual_bin_m = 2.0 * half_m / kAxisResidualBins;
  st->residuals_before.assign(kAxisResidualBins, 0);
  st->residuals_after.assign(kAxisResidualBins, 0);
  const auto bin = [&](double d) {
    const int k = static_cast<int>(
        std::floor((d - st->residual_lo_m) / st->residual_bin_m));
    return std::clamp(k, 0, kAxisResidualBins - 1);
  };
  for (const int i : members) {
    ++st->residuals_before[bin(before.SignedDistance(nominal[i]))];
    ++st->residuals_after[bin(
        st->plane.SignedDistance(sub.points[i].p_in_cloud))];
  }
}

// Planarity per plane and pooled: the points under the prior against their
// own least-squares plane (before), under the estimate against the
// estimated plane (after), the modelled distance sigmas and the whitened
// RMS.
void PlanarityStatistics(const LidarCloud& sub,
                         const std::vector<Eigen::Vector3d>& nominal,
                         const std::vector<PlaneBlock>& planes,
                         const Assignment& assignment,
                         AxisCalibrationSummary* summary) {
  double sum_before = 0, sum_after = 0, sum_expected = 0;
  int64_t count = 0;
  for (size_t j = 0; j < planes.size(); ++j) {
    const std::vector<int>& m = assignment.members[j];
    AxisPlaneStatistics st;
    st.plane = planes[j].AsPlane();
    st.num_points = static_cast<int>(m.size());
    const Plane3d before = FitPlane(nominal, m);
    double b2 = 0, a2 = 0, e2 = 0, w2 = 0;
    for (size_t k = 0; k < m.size(); ++k) {
      const Eigen::Vector3d& p = sub.points[m[k]].p_in_cloud;
      st.centroid_in_cloud += p;
      const double db = before.SignedDistance(nominal[m[k]]);
      const double da = st.plane.SignedDistance(p);
      // The distance sigma of the point: its range sigma x incidence.
      const double s =
          assignment.range_sigma_m[j][k] * assignment.cos_incidence[j][k];
      b2 += db * db;
      a2 += da * da;
      e2 += s * s;
      w2 += (da / s) * (da / s);
    }
    const double n = std::max<size_t>(1, m.size());
    st.centroid_in_cloud /= n;
    st.rms_before_m = std::sqrt(b2 / n);
    st.rms_after_m = std::sqrt(a2 / n);
    st.expected_rms_m = std::sqrt(e2 / n);
    st.whitened_rms = std::sqrt(w2 / n);
    ResidualHistograms(sub, nominal, m, before, &st);
    sum_before += b2;
    sum_after += a2;
    sum_expected += e2;
    count += m.size();
    summary->planes.push_back(st);
  }
  summary->rms_before_m = std::sqrt(sum_before / std::max<int64_t>(1, count));
  summary->rms_after_m = std::sqrt(sum_after / std::max<int64_t>(1, count));
  summary->expected_rms_m =
      std::sqrt(sum_expected / std::max<int64_t>(1, count));
}

// Step 4: the covariance of the 4 parameters (planes marginalised, scaled by
// the variance factor) and their information with the planes marginalised.
void AxisCovariance(AxisProblem* problem,
                    std::array<double, kNumAxisParams>* axis,
                    const AxisCalibrationOptions& options,
                    AxisCalibrationSummary* summary) {
  CovarianceBlock block;
  block.block = axis->data();
  block.is_pose = false;
  for (int k = 0; k < kNumAxisParams; ++k) {
    block.names.push_back(kAxisParamNames[k]);
    block.units.push_back(kAxisParamUnits[k]);
    block.free_indices.push_back(k);
  }
  summary->covariance =
      ComputeCovarianceReport(problem->problem(), {block},
                              summary->variance_factor, options.num_threads);
  summary->information = problem->MarginalInformation();
}

// A warning for each direction of the spectrum the scene does not
// determine; the parameters that carry it (|component| >= 0.3) are flagged
// in *weak.
void WarnWeakDirections(const ScaledSpectrum& spectrum,
                        const AxisCalibrationOptions& options,
                        std::vector<bool>* weak,
                        AxisCalibrationSummary* summary) {
  const double max_ev = std::max(spectrum.eigenvalues.maxCoeff(), 0.0);
  for (int i : spectrum.weak) {
    const double ev = spectrum.eigenvalues(i);
    const Eigen::Vector4d v = spectrum.eigenvectors.col(i);
    std::ostringstream s;
    s << "the scene does not determine the direction";
    for (int k = 0; k < 4; ++k) {
      if (std::abs(v(k)) < 0.1) continue;
      s << " " << (v(k) < 0 ? "-" : "+") << Sprintf("%.2f", std::abs(v(k)))
        << " " << kAxisParamNames[k];
      if (std::abs(v(k)) >= 0.3) (*weak)[k] = true;
    }
    s << " (relative information "
      << Sprintf("%.2g", max_ev > 0 ? ev / max_ev : 0.0) << " < "
      << options.min_relative_information << ")";
    summary->warnings.push_back(s.str());
  }
}

// A warning for each parameter whose 1-sigma exceeds its limit (or is
// undetermined), flagged in *weak.
void WarnLargeSigmas(const Eigen::VectorXd& sigmas,
                     const AxisCalibrationOptions& options,
                     std::vector<bool>* weak, AxisCalibrationSummary* summary) {
  for (int k = 0; k < kNumAxisParams; ++k) {
    const bool is_tilt = k < 2;
    const double limit =
        is_tilt ? options.max_tilt_sigma_rad : options.max_offset_sigma_m;
    const double sk = sigmas(k);
    if (!(sk <= limit)) {
      (*weak)[k] = true;
      std::ostringstream s;
      s << kAxisParamNames[k] << ": 1-sigma ";
      if (std::isfinite(sk)) {
        s << (is_tilt ? Sprintf("%.3f deg", sk * 180 / M_PI)
                      : Sprintf("%.1f mm", sk * 1e3));
      } else {
        s << "undetermined";
      }
      s << " exceeds the limit "
        << (is_tilt ? Sprintf("%.3f deg", limit * 180 / M_PI)
                    : Sprintf("%.1f mm", limit * 1e3));
      summary->warnings.push_back(s.str());
    }
  }
}

// Step 4's observability: the information spectrum, the warnings, the
// parameters the scene cannot determine, and the 6 components of
// servo_from_lidar with their sigmas.
void Observability(const std::array<double, kNumAxisParams>& axis,
                   const AxisGauge& gauge,
                   const AxisCalibrationOptions& options,
                   AxisCalibrationSummary* summary) {
  const ScaledSpectrum spectrum = Spectrum(summary->information, options);
  summary->information_eigenvalues = spectrum.eigenvalues;
  summary->information_eigenvectors = spectrum.eigenvectors;
  std::vector<bool> weak(kNumAxisParams, false);
  WarnWeakDirections(spectrum, options, &weak, summary);
  const Eigen::VectorXd sigmas = summary->covariance.ok
                                     ? summary->covariance.Sigmas()
                                     : Eigen::VectorXd::Constant(4, NAN);
  WarnLargeSigmas(sigmas, options, &weak, summary);
  for (int k = 0; k < kNumAxisParams; ++k) {
    if (weak[k]) summary->unobservable.push_back(kAxisParamNames[k]);
  }
  for (int k = 0; k < kNumAxisParams; ++k) {
    AxisParameterEstimate e;
    e.name = kAxisParamNames[k];
    e.unit = kAxisParamUnits[k];
    e.value = axis[k];
    e.sigma = sigmas(k);
    e.observable = !weak[k];
    summary->parameters.push_back(e);
  }
  summary->parameters.push_back(
      {"rotation_y", "rad", gauge.rotation_y_rad, 0.0, true, false});
  summary->parameters.push_back(
      {"translation_y", "m", gauge.translation_y_m, 0.0, true, false});
}

// Why the final result is not usable (no convergence, no redundancy,
// unobservable parameters, no covariance); empty when it is.
std::string UnusableReason(const ceres::Solver::Summary& ceres_summary,
                           const AxisCalibrationSummary& summary,
                           size_t num_planes) {
  if (ceres_summary.termination_type != ceres::CONVERGENCE) {
    return "the solver did not converge: " + ceres_summary.message;
  }
  if (summary.degrees_of_freedom <= 0) {
    return "no redundancy: fewer points than parameters";
  }
  if (!summary.unobservable.empty()) {
    std::ostringstream s;
    s << "the scene cannot determine";
    for (size_t k = 0; k < summary.unobservable.size(); ++k)
      s << (k ? ", " : " ") << summary.unobservable[k];
    if (num_planes == 1) {
      // One wall: its points slide within it under the offsets (and, seen
      // from its side, under tilt_x); the room corner's other walls are
      // what pin them (docs/axis-calibration.md, "Observability").
      s << " (a single plane was found: one wall cannot fix the axis "
           "offset; the scene needs two or more walls of different normals, "
           "as at a room corner; see the warnings)";
    } else {
      s << " (" << num_planes << " planes; see the warnings)";
    }
    return s.str();
  }
  if (!summary.covariance.ok) {
    return "covariance: " + summary.covariance.message;
  }
  return "";
}

}  // namespace

bool AxisCalibrationConfig::Check(std::string* why) const {
  std::ostringstream s;
  if (!(prior_servo_from_lidar.translation.allFinite() &&
        prior_servo_from_lidar.rotation.coeffs().allFinite())) {
    s << "prior_servo_from_lidar must be finite";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

bool AxisCalibrationOptions::Check(std::string* why) const {
  std::ostringstream s;
  std::string sub;
  if (max_points < 0 || round_max_points < 0) {
    s << "max_points and round_max_points must be >= 0 (0: all)";
  } else if (segmentation_max_points < 100) {
    s << "segmentation_max_points must be >= 100";
  } else if (!segmentation.Check(&sub)) {
    s << "segmentation: " << sub;
  } else if (!(assign_k_sigma > 0 && assign_max_gap_m > 0)) {
    s << "assign_k_sigma and assign_max_gap_m must be > 0";
  } else if (min_plane_points < 10) {
    s << "min_plane_points must be >= 10";
  } else if (!(max_plane_rms_ratio > 1)) {
    s << "max_plane_rms_ratio must exceed 1";
  } else if (!(max_incidence_deg > 0 && max_incidence_deg < 90)) {
    s << "max_incidence_deg must be in (0, 90)";
  } else if (!(ball_radius_m >= 0 && ball_radius_m <= 10)) {
    s << "ball_radius_m must be in [0, 10] (0: no balls)";
  } else if (!(ball_exclusion_radii > 1)) {
    s << "ball_exclusion_radii must be > 1 (a ball's beams meet its wall "
         "at least one radius from its centre)";
  } else if (std::string f; !flatness.Check(&f)) {
    s << "flatness." << f;
  } else if (loss != "trivial" && loss != "huber" && loss != "cauchy") {
    s << "loss must be trivial, huber or cauchy, got '" << loss << "'";
  } else if (!(loss_scale > 0)) {
    s << "loss_scale must be > 0";
  } else if (rounds < 1) {
    s << "rounds must be >= 1";
  } else if (!(outlier_k_sigma > 1)) {
    s << "outlier_k_sigma must exceed 1";
  } else if (max_iterations < 1 || num_threads < 1 || batch_size < 1) {
    s << "max_iterations, num_threads and batch_size must be >= 1";
  } else if (!(reference_range_m > 0)) {
    s << "reference_range_m must be > 0";
  } else if (!(min_relative_information > 0 && min_relative_information < 1)) {
    s << "min_relative_information must be in (0, 1)";
  } else if (!(prior_tilt_sigma_rad >= 0 && prior_offset_sigma_m >= 0)) {
    s << "prior_tilt_sigma_rad and prior_offset_sigma_m must be >= 0";
  } else if (!(max_offset_sigma_m > 0 && max_tilt_sigma_rad > 0)) {
    s << "max_offset_sigma_m and max_tilt_sigma_rad must be > 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

AxisCalibrationResult CalibrateAxis(const LidarCloud& cloud,
                                    const AxisCalibrationConfig& config,
                                    const AxisCalibrationOptions& options) {
  std::string why;
  CHECK(config.Check(&why)) << why;
  CHECK(options.Check(&why)) << why;
  const SteadyTime start = Now();
  AxisCalibrationResult result;
  AxisCalibrationSummary& summary = result.summary;
  summary.num_cloud_points = static_cast<int64_t>(cloud.points.size());
  summary.dropped = cloud.dropped;
  summary.reference_range_m = options.reference_range_m;
  AxisState state;
  state.axis = AxisParamsFromServoFromLidar(config.prior_servo_from_lidar,
                                            &result.gauge);
  state.gauge = result.gauge;
  auto finish = [&](bool usable, const std::string& message) {
    summary.usable = usable;
    summary.message = message;
    result.params = state.axis;
    result.servo_from_lidar = state.Model();
    summary.total_time_s = SecondsSince(start);
    return result;
  };

  // 1. The solve subsample, re-projected with the prior.
  const SteadyTime t = Now();
  AxisSubsamples s = Subsample(cloud, state.Model(), options);
  const int n_sub = static_cast<int>(s.sub.points.size());
  summary.num_points_subsampled = n_sub;
  summary.subsample_time_s = SecondsSince(t);
  if (n_sub < options.min_plane_points) {
    return finish(
        false, "too few points in the cloud (" + std::to_string(n_sub) + ")");
  }

  // 2. Rounds: segment, assign, robust solve.
  const AxisSolveSetup setup = MakeSetup(state.axis, options);
  for (int round = 0; round < options.rounds; ++round) {
    const RoundEnd end = RobustRound(round, s.seg_index, setup, options,
                                     &s.rsub, &state, &summary, &why);
    if (end == RoundEnd::kFailed) return finish(false, why);
    if (end == RoundEnd::kStop) break;
  }

  // 3. Final assignment, k-sigma rejection, least squares.
  const std::unique_ptr<AxisProblem> problem =
      FinalSolve(s.rsub, setup, options, &s.sub, &state, &summary, &why);
  if (problem == nullptr) return finish(false, why);
  SummariseFinalSolve(state.ceres_summary, problem.get(), &summary);
  result.plane_point_indices = PlanePointIndices(s.order, state.assignment);
  PlanarityStatistics(s.sub, s.nominal, state.planes, state.assignment,
                      &summary);

  // 4. Covariance and observability.
  const SteadyTime t_covariance = Now();
  AxisCovariance(problem.get(), &state.axis, options, &summary);
  summary.covariance_time_s = SecondsSince(t_covariance);
  Observability(state.axis, state.gauge, options, &summary);

  const std::string reason =
      UnusableReason(state.ceres_summary, summary, state.planes.size());
  return reason.empty() ? finish(true, "ok") : finish(false, reason);
}

AxisCalibrationResult CalibrateAxisFromSweep(
    const Sweep& sweep, const CloudOptions& cloud_options,
    const AxisCalibrationConfig& config, const AxisCalibrationOptions& options,
    const std::string& source) {
  CloudOptions c = cloud_options;
  c.paper_mode = false;
  c.servo_from_lidar = config.prior_servo_from_lidar;
  const LidarCloud cloud = BuildLidarCloud(sweep, c, source);
  return CalibrateAxis(cloud, config, options);
}

}  // namespace mmcal
