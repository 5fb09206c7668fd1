// Ceres refinement of lidar spheres and balls on walls (solvers/sphere_fit.h).
#include "solvers/sphere_fit.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <ceres/ceres.h>
#include <ceres/sphere_manifold.h>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"
#include "calib/core/stats.h"
#include "residuals/sphere_point.h"
#include "solvers/solver_common.h"

namespace mmcal {
namespace {

// |cos| between a point's ray and a surface normal, floored.
double IncidenceCosine(const Eigen::Vector3d& p, const Eigen::Vector3d& normal,
                       const Eigen::Vector3d& sensor, double floor) {
  const Eigen::Vector3d ray = p - sensor;
  const double n = ray.norm() * normal.norm();
  if (!(n > 0)) return 1.0;
  return std::max(floor, std::abs(ray.dot(normal)) / n);
}

// The sigma of point i's distance to a surface whose normal at the point is
// `normal`: its range sigma, times IncidenceCosine when
// options.whiten_by_incidence. Shared by the sphere fit and the
// ball-with-wall fit.
template <typename Options>
double SurfaceSigma(const std::vector<Eigen::Vector3d>& points,
                    const std::vector<double>& range_sigmas_m, int i,
                    const Eigen::Vector3d& normal, const Options& options) {
  double sigma = range_sigmas_m[i];
  if (options.whiten_by_incidence)
    sigma *= IncidenceCosine(points[i], normal, options.sensor_in_cloud,
                             options.min_incidence_cosine);
  return sigma;
}

ceres::Solver::Options SolverOptions(int max_iterations) {
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = max_iterations;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  o.function_tolerance = 1e-10;
  o.parameter_tolerance = 1e-10;
  return o;
}

// The robust loss rho(s) of a squared whitened residual s, as Ceres's
// losses define it (cost = rho / 2).
double Rho(const std::string& loss, double scale, double s) {
  const double a2 = scale * scale;
  if (loss == "huber") return s <= a2 ? s : 2.0 * scale * std::sqrt(s) - a2;
  if (loss == "cauchy") return a2 * std::log1p(s / a2);
  return s;
}

double CovarianceScale(CovarianceScaling scaling, double variance_factor) {
  switch (scaling) {
    case CovarianceScaling::kNone:
      return 1.0;
    case CovarianceScaling::kVarianceFactor:
      return variance_factor;
    case CovarianceScaling::kVarianceFactorAbove1:
      return std::max(1.0, variance_factor);
  }
  return 1.0;
}

// The report of the centre (and radius) blocks.
CovarianceReport CentreCovariance(ceres::Problem* problem, double* centre,
                                  double* radius, bool radius_free,
                                  double scale) {
  std::vector<CovarianceBlock> blocks;
  CovarianceBlock c;
  c.block = centre;
  c.names = {"centre_x", "centre_y", "centre_z"};
  c.units = {"m", "m", "m"};
  c.free_indices = {0, 1, 2};
  blocks.push_back(c);
  if (radius_free) {
    CovarianceBlock r;
    r.block = radius;
    r.names = {"radius"};
    r.units = {"m"};
    r.free_indices = {0};
    blocks.push_back(r);
  }
  return ComputeCovarianceReport(problem, blocks, scale, 1);
}

bool CheckCommon(const std::string& loss, double loss_scale, double outlier_k,
                 double min_cos, const Eigen::Vector3d& sensor,
                 int max_iterations, std::ostringstream* s) {
  if (!IsKnownLoss(loss)) {
    *s << "loss must be trivial, huber or cauchy, got '" << loss << "'";
  } else if (!(loss_scale > 0 && std::isfinite(loss_scale))) {
    *s << "loss_scale must be > 0";
  } else if (!(outlier_k > 0)) {
    *s << "outlier_k_sigma must be > 0";
  } else if (!(min_cos > 0 && min_cos <= 1)) {
    *s << "min_incidence_cosine must be in (0, 1]";
  } else if (!sensor.allFinite()) {
    *s << "sensor_in_cloud must be finite";
  } else if (max_iterations < 1) {
    *s << "max_iterations must be >= 1";
  }
  return s->str().empty();
}

}  // namespace

bool SphereFitOptions::Check(std::string* why) const {
  std::ostringstream s;
  CheckCommon(loss, loss_scale, outlier_k_sigma, min_incidence_cosine,
              sensor_in_cloud, max_iterations, &s);
  if (why) *why = s.str();
  return s.str().empty();
}
// The end of a usable fit: the centre's covariance (and the radius's sigma
// when it is estimated), or not usable with the reason. Shared by the free
// sphere fit and the ball-with-wall fit.
template <typename Options, typename Result>
void FinishWithCovariance(ceres::Problem* problem, double* centre,
                          double* radius, const Options& options,
                          Result* result) {
  if (options.compute_covariance) {
    result->covariance = CentreCovariance(
        problem, centre, radius, options.estimate_radius,
        CovarianceScale(options.covariance_scaling, result->variance_factor));
    if (!result->covariance.ok) {
      result->message = "covariance: " + result->covariance.message;
      return;
    }
    result->centre_covariance_m2 =
        result->covariance.covariance.template topLeftCorner<3, 3>();
    if (options.estimate_radius)
      result->radius_sigma_m = std::sqrt(result->covariance.covariance(3, 3));
  }
  result->usable = true;
  result->message = "ok";
}

SphereFitResult FitSphereToPoints(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<double>& range_sigmas_m,
                                  const std::vector<int>& indices,
                                  const Sphere3d& initial,
                                  const SphereFitOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_EQ(range_sigmas_m.size(), points.size());
  SphereFitResult result;
  result.sphere = initial;
  const int num_unknowns = options.estimate_radius ? 4 : 3;
  if (static_cast<int>(indices.size()) <= num_unknowns) {
    std::ostringstream s;
    s << "too few points for a sphere fit: " << indices.size();
    result.message = s.str();
    return result;
  }
  double centre[3] = {initial.centre.x(), initial.centre.y(),
                      initial.centre.z()};
  double radius[1] = {initial.radius_m};
  auto current = [&]() {
    return Sphere3d{Eigen::Vector3d(centre[0], centre[1], centre[2]),
                    radius[0]};
  };
  auto sigma_of = [&](int i, const Sphere3d& s) {
    return SurfaceSigma(points, range_sigmas_m, i, points[i] - s.centre,
                        options);
  };
  // One solve over `set` with the loss; the problem is returned for the
  // covariance.
  auto solve = [&](const std::vector<int>& set, const std::string& loss,
                   ceres::Solver::Summary* summary) {
    auto problem = std::make_unique<ceres::Problem>();
    const Sphere3d s = current();
    for (int i : set) {
      problem->AddResidualBlock(
          SpherePointResidual::Create(points[i], sigma_of(i, s)),
          MakeLoss(loss, options.loss_scale), centre, radius);
    }
    if (!options.estimate_radius) problem->SetParameterBlockConstant(radius);
    ceres::Solve(SolverOptions(options.max_iterations), problem.get(), summary);
    return problem;
  };
  ceres::Solver::Summary summary;
  solve(indices, options.loss, &summary);
  result.iterations += static_cast<int>(summary.iterations.size());
  // Outliers at the robust estimate, then the least-squares solve.
  {
    const Sphere3d s = current();
    for (int i : indices) {
      const double e = s.SignedDistance(points[i]) / sigma_of(i, s);
      (std::abs(e) > options.outlier_k_sigma ? result.outliers : result.inliers)
          .push_back(i);
    }
  }
  if (static_cast<int>(result.inliers.size()) <= num_unknowns) {
    result.message = "too few inliers after the robust fit";
    result.sphere = current();
    return result;
  }
  std::unique_ptr<ceres::Problem> problem =
      solve(result.inliers, "trivial", &summary);
  result.iterations += static_cast<int>(summary.iterations.size());
  result.termination = ceres::TerminationTypeToString(summary.termination_type);
  result.sphere = current();
  const int m = static_cast<int>(result.inliers.size());
  result.degrees_of_freedom = m - num_unknowns;
  result.variance_factor = 2.0 * summary.final_cost / result.degrees_of_freedom;
  double sum2 = 0.0;
  for (int i : result.inliers)
    sum2 += std::pow(result.sphere.SignedDistance(points[i]), 2);
  result.rms_m = std::sqrt(sum2 / m);
  result.rms_whitened = std::sqrt(2.0 * summary.final_cost / m);
  if (!summary.IsSolutionUsable()) {
    result.message = "the solve failed: " + summary.message;
    return result;
  }
  if (!result.sphere.centre.allFinite() || !(result.sphere.radius_m > 0)) {
    result.message = "the fit diverged";
    return result;
  }
  FinishWithCovariance(problem.get(), centre, radius, options, &result);
  return result;
}

bool BallWallFitOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (CheckCommon(loss, loss_scale, outlier_k_sigma, min_incidence_cosine,
                  sensor_in_cloud, max_iterations, &s)) {
    if (!(contact_sigma_m > 0 && std::isfinite(contact_sigma_m))) {
      s << "contact_sigma_m must be > 0";
    } else if (max_assignment_rounds < 1) {
      s << "max_assignment_rounds must be >= 1";
    } else if (min_ball_points < 1) {
      s << "min_ball_points must be >= 1";
    } else if (!(min_delta_chi2 >= 0)) {
      s << "min_delta_chi2 must be >= 0";
    } else if (!(max_centre_shift_radii > 0)) {
      s << "max_centre_shift_radii must be > 0";
    } else if (!(max_contact_error_m > 0)) {
      s << "max_contact_error_m must be > 0";
    } else if (!(max_ball_rms_whitened > 0)) {
      s << "max_ball_rms_whitened must be > 0";
    } else if (!(beam_divergence_rad >= 0 && beam_divergence_rad < 1)) {
      s << "beam_divergence_rad must be in [0, 1)";
    } else if (!(mixed_pixel_threshold_m >= 0)) {
      s << "mixed_pixel_threshold_m must be >= 0";
    } else if (!(mixed_pixel_sigma_factor >= 1)) {
      s << "mixed_pixel_sigma_factor must be >= 1";
    } else if (restart_starts < 0 || !(restart_trigger_radii >= 0) ||
               !(restart_offset_radii > 0)) {
      s << "restart_starts must be >= 0, restart_trigger_radii >= 0 and "
           "restart_offset_radii > 0";
    } else if (!(max_ball_centroid_offset_radii > 0) ||
               !(min_ball_isotropy >= 0 && min_ball_isotropy <= 1)) {
      s << "max_ball_centroid_offset_radii must be > 0 and "
           "min_ball_isotropy in [0, 1]";
    }
  }
  if (why) *why = s.str();
  return s.str().empty();
}

namespace {

// `wall` with its normal towards the sensor.
Plane3d FacingSensor(const Plane3d& wall, const Eigen::Vector3d& sensor) {
  Plane3d facing = wall;
  if (facing.SignedDistance(sensor) < 0) {
    facing.normal = -facing.normal;
    facing.offset_m = -facing.offset_m;
  }
  return facing;
}

// Whitened distances of a point to the ball and to the wall.
struct BallWallDistances {
  double ball, wall;
};

// How the ball's points cover its disc, seen along the wall normal.
struct DiscCoverage {
  double centroid_offset_m = 0.0;  // of their centroid from the centre
  double isotropy = 0.0;  // smaller over larger eigenvalue of their spread
};

// One fit of a ball and its wall to a neighbourhood, in the steps
// FitBallWithWallFrom runs: the estimate lives in the Ceres parameter blocks
// (ball centre and radius, wall normal and offset); per point, its weight on
// the ball (0/1, or the posterior when soft), whether it is masked as a
// mixed pixel and whether it is an outlier.
class BallWallFit {
 public:
  // `wall0`: the initial wall, its normal towards the sensor.
  BallWallFit(const std::vector<Eigen::Vector3d>& points,
              const std::vector<double>& range_sigmas_m,
              const std::vector<int>& neighbourhood,
              const Sphere3d& initial_ball, const Plane3d& wall0,
              const BallWallFitOptions& options)
      : points_(points),
        range_sigmas_m_(range_sigmas_m),
        neighbourhood_(neighbourhood),
        options_(options),
        sensor_(options.sensor_in_cloud),
        wall0_(wall0),
        n_(static_cast<int>(neighbourhood.size())),
        on_ball_(n_, 0.0),
        mixed_(n_, 0),
        outlier_(n_, 0) {
    centre_[0] = initial_ball.centre.x();
    centre_[1] = initial_ball.centre.y();
    centre_[2] = initial_ball.centre.z();
    radius_[0] = initial_ball.radius_m;
    normal_[0] = wall0.normal.x();
    normal_[1] = wall0.normal.y();
    normal_[2] = wall0.normal.z();
    offset_[0] = wall0.offset_m;
  }

  double* centre() { return centre_; }
  double* radius() { return radius_; }
  // Of the last solve of SolveRounds.
  const ceres::Solver::Summary& summary() const { return summary_; }

  // The robust stages. Stage 1 without the mixed-pixel mask; stage 2 with
  // the mask predicted from stage 1's estimate and then held (a mask that
  // followed the estimate could hide the very points that contradict it)
  // and, for kFirstHitObjective, the first-hit objective itself.
  void SolveRobust(BallWallFitResult* result) {
    Assign();
    SolveRounds(false, options_.loss, result);
    if (options_.beam_divergence_rad > 0) {
      for (int k = 0; k < n_; ++k)
        mixed_[k] = MayBeMixed(points_[neighbourhood_[k]]) ? 1 : 0;
      update_mask_ = options_.mixed_pixel_mask_follows;
    }
    if (options_.beam_divergence_rad > 0 ||
        options_.assignment == BallWallAssignment::kFirstHitObjective) {
      first_hit_objective_ = true;
      Assign();
      SolveRounds(false, options_.loss, result);
    }
  }

  // Assignment rounds until the weights settle: build, solve, re-assign.
  // The problem of the last round is returned (for the covariance).
  std::unique_ptr<ceres::Problem> SolveRounds(bool drop,
                                              const std::string& loss,
                                              BallWallFitResult* result) {
    constexpr double kSettled = 1e-3;
    std::unique_ptr<ceres::Problem> problem;
    for (int round = 0; round < options_.max_assignment_rounds; ++round) {
      ++result->assignment_rounds;
      problem = BuildProblem(drop, loss);
      ceres::Solve(SolverOptions(options_.max_iterations), problem.get(),
                   &summary_);
      result->iterations += static_cast<int>(summary_.iterations.size());
      if (Assign() < kSettled) break;
    }
    return problem;
  }

  // The evidence: the robust cost of "ball and wall" (each point by the
  // surface nearer in sigmas) against "wall only", same points and loss.
  double DeltaChi2() const {
    double joint_rho = 0.0;
    for (int k = 0; k < n_; ++k) {
      if (mixed_[k]) continue;
      const BallWallDistances d = Distances(neighbourhood_[k]);
      joint_rho += Rho(options_.loss, options_.loss_scale,
                       std::min(d.ball * d.ball, d.wall * d.wall));
    }
    return WallOnlyRho() - joint_rho;
  }

  // Outliers at the current (robust) estimate: points far from both
  // surfaces.
  void MarkOutliers() {
    for (int k = 0; k < n_; ++k) {
      const BallWallDistances d = Distances(neighbourhood_[k]);
      outlier_[k] = std::min(std::abs(d.ball), std::abs(d.wall)) >
                            options_.outlier_k_sigma
                        ? 1
                        : 0;
    }
  }

  // The estimate, the points of each kind and the statistics of the final
  // solve into `result`.
  void Summarise(int num_unknowns, BallWallFitResult* result) const {
    result->termination =
        ceres::TerminationTypeToString(summary_.termination_type);
    result->ball = Ball();
    result->wall = Wall();
    double sum_b = 0.0, sum_w = 0.0, sum_bm = 0.0;
    int num_used = 0;
    for (int k = 0; k < n_; ++k) {
      const int i = neighbourhood_[k];
      if (outlier_[k]) {
        result->outliers.push_back(i);
        continue;
      }
      ++num_used;
      if (mixed_[k]) {
        result->mixed_pixels.push_back(i);
        continue;
      }
      const BallWallDistances d = Distances(i);
      if (on_ball_[k] >= 0.5) {
        result->ball_points.push_back(i);
        sum_b += d.ball * d.ball;
        sum_bm += std::pow(result->ball.SignedDistance(points_[i]), 2);
      } else {
        result->wall_points.push_back(i);
        sum_w += d.wall * d.wall;
      }
    }
    const int nb = static_cast<int>(result->ball_points.size());
    const int nw = static_cast<int>(result->wall_points.size());
    result->rms_ball_whitened = nb > 0 ? std::sqrt(sum_b / nb) : 0.0;
    result->rms_wall_whitened = nw > 0 ? std::sqrt(sum_w / nw) : 0.0;
    result->rms_ball_m = nb > 0 ? std::sqrt(sum_bm / nb) : 0.0;
    const int m = num_used + (options_.use_contact_prior ? 1 : 0);
    result->degrees_of_freedom = m - num_unknowns;
    result->variance_factor =
        result->degrees_of_freedom > 0
            ? 2.0 * summary_.final_cost / result->degrees_of_freedom
            : 0.0;
    result->contact_distance_m =
        result->wall.SignedDistance(result->ball.centre);
  }

  // How the ball's points of `result` (Summarise) cover its disc; zero
  // with fewer than 2 points on the ball.
  DiscCoverage Coverage(const BallWallFitResult& result) const {
    DiscCoverage coverage;
    if (result.ball_points.size() < 2) return coverage;
    const Eigen::Vector3d& nw_dir = result.wall.normal;
    const Eigen::Vector3d e1 = nw_dir.unitOrthogonal();
    const Eigen::Vector3d e2 = nw_dir.cross(e1);
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    std::vector<Eigen::Vector2d> flat;
    // Every point on the ball, the masked mixed pixels included (the mask
    // takes one side of the silhouette).
    for (int k = 0; k < n_; ++k) {
      if (outlier_[k] || on_ball_[k] < 0.5) continue;
      const Eigen::Vector3d d = points_[neighbourhood_[k]] - result.ball.centre;
      flat.emplace_back(d.dot(e1), d.dot(e2));
      mean += flat.back();
    }
    mean /= static_cast<double>(flat.size());
    Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
    for (const Eigen::Vector2d& f : flat)
      spread += (f - mean) * (f - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig =
        SymmetricEigen<Eigen::Matrix2d>(spread);
    coverage.centroid_offset_m = mean.norm();
    coverage.isotropy = eig.eigenvalues()(1) > 0
                            ? eig.eigenvalues()(0) / eig.eigenvalues()(1)
                            : 0.0;
    return coverage;
  }

 private:
  Sphere3d Ball() const {
    return Sphere3d{Eigen::Vector3d(centre_[0], centre_[1], centre_[2]),
                    radius_[0]};
  }

  Plane3d Wall() const {
    Plane3d p;
    p.normal = Eigen::Vector3d(normal_[0], normal_[1], normal_[2]).normalized();
    p.offset_m = offset_[0];
    return p;
  }

  double BallSigma(int i, const Sphere3d& b) const {
    return SurfaceSigma(points_, range_sigmas_m_, i, points_[i] - b.centre,
                        options_);
  }

  double WallSigma(int i, const Plane3d& w) const {
    return SurfaceSigma(points_, range_sigmas_m_, i, w.normal, options_);
  }

  // Whitened distances of point i to both surfaces at the current estimate.
  BallWallDistances Distances(int i) const {
    const Sphere3d b = Ball();
    const Plane3d w = Wall();
    return BallWallDistances{b.SignedDistance(points_[i]) / BallSigma(i, b),
                             w.SignedDistance(points_[i]) / WallSigma(i, w)};
  }

  // Whether the ray from the sensor through p meets the ball (it lies in
  // front of the wall, so first).
  bool RayHitsBall(const Eigen::Vector3d& p) const {
    const Sphere3d b = Ball();
    const Eigen::Vector3d u = (p - sensor_).normalized();
    const Eigen::Vector3d to_centre = b.centre - sensor_;
    const double along = u.dot(to_centre);
    return along > 0 &&
           to_centre.squaredNorm() - along * along <= b.radius_m * b.radius_m;
  }

  // Whether the beam through p may have blended ball and wall (see
  // BallWallFitOptions::beam_divergence_rad).
  bool MayBeMixed(const Eigen::Vector3d& p) const {
    if (!(options_.beam_divergence_rad > 0)) return false;
    const Sphere3d b = Ball();
    const Plane3d w = Wall();
    const Eigen::Vector3d ray = p - sensor_;
    const Eigen::Vector3d u = ray.normalized();
    const Eigen::Vector3d to_centre = b.centre - sensor_;
    const double along = u.dot(to_centre);
    const double miss =
        std::sqrt(std::max(0.0, to_centre.squaredNorm() - along * along));
    const double footprint = 0.5 * options_.beam_divergence_rad * ray.norm();
    if (std::abs(miss - b.radius_m) > footprint) return false;
    const double denom = w.normal.dot(u);
    if (std::abs(denom) < 1e-9) return false;
    // The wall's range along the ray, plus its spread over the footprint
    // at the wall's incidence (footprint * tan(theta)).
    const double cos_wall = std::abs(denom);
    const double wall_range =
        -w.SignedDistance(sensor_) / denom +
        footprint * std::sqrt(std::max(0.0, 1.0 - cos_wall * cos_wall)) /
            cos_wall;
    // The nearest ball surface the footprint meets.
    const double closest = std::max(0.0, miss - footprint);
    const double ball_range =
        along -
        std::sqrt(std::max(0.0, b.radius_m * b.radius_m - closest * closest));
    return wall_range - ball_range > options_.mixed_pixel_threshold_m;
  }

  // Whether the point's weight follows the first-hit model (stage 2 of
  // kFirstHitObjective, or kFirstHit).
  bool AssignsByFirstHit() const {
    return options_.assignment == BallWallAssignment::kFirstHit ||
           (options_.assignment == BallWallAssignment::kFirstHitObjective &&
            first_hit_objective_);
  }

  // Re-assigns every point (and, when the mask follows the estimate,
  // re-predicts the mask); returns the largest change of a weight or mask.
  double Assign() {
    double change = 0.0;
    for (int k = 0; k < n_; ++k) {
      const int i = neighbourhood_[k];
      if (update_mask_) {
        const char m = MayBeMixed(points_[i]) ? 1 : 0;
        if (m != mixed_[k]) change = 1.0;
        mixed_[k] = m;
      }
      double w = 0.0;
      if (AssignsByFirstHit()) {
        w = RayHitsBall(points_[i]) ? 1.0 : 0.0;
      } else {
        const BallWallDistances d = Distances(i);
        if (options_.assignment == BallWallAssignment::kSmallerDistance ||
            options_.assignment == BallWallAssignment::kFirstHitObjective) {
          w = std::abs(d.ball) < std::abs(d.wall) ? 1.0 : 0.0;
        } else {
          // Equal priors: P(ball) = 1 / (1 + exp((e_b^2 - e_w^2) / 2)).
          const double x = 0.5 * (d.ball * d.ball - d.wall * d.wall);
          w = x > 50 ? 0.0 : 1.0 / (1.0 + std::exp(x));
        }
      }
      change = std::max(change, std::abs(w - on_ball_[k]));
      on_ball_[k] = w;
    }
    return change;
  }

  // The joint problem over the points not masked (nor, when `drop`, the
  // outliers): the parameter blocks (the wall normal on SphereManifold<3>,
  // the radius constant unless estimated), then one residual block a point
  // (a point weighted w enters as sigma / sqrt(w)) and the contact prior.
  std::unique_ptr<ceres::Problem> BuildProblem(bool drop,
                                               const std::string& loss) {
    auto problem = std::make_unique<ceres::Problem>();
    const Sphere3d b = Ball();
    const Plane3d w = Wall();
    problem->AddParameterBlock(centre_, 3);
    problem->AddParameterBlock(radius_, 1);
    problem->AddParameterBlock(normal_, 3, new ceres::SphereManifold<3>());
    problem->AddParameterBlock(offset_, 1);
    constexpr double kMinWeight = 1e-4;
    for (int k = 0; k < n_; ++k) {
      if (drop && outlier_[k]) continue;
      const int i = neighbourhood_[k];
      const double inflate =
          mixed_[k] ? options_.mixed_pixel_sigma_factor : 1.0;
      if (options_.assignment == BallWallAssignment::kFirstHitObjective &&
          first_hit_objective_) {
        ceres::CostFunction* cost =
            options_.range_residuals
                ? BallOrWallRangeResidual::Create(points_[i], sensor_,
                                                  inflate * range_sigmas_m_[i])
                : BallOrWallPointResidual::Create(points_[i], sensor_,
                                                  inflate * BallSigma(i, b),
                                                  inflate * WallSigma(i, w));
        problem->AddResidualBlock(cost, MakeLoss(loss, options_.loss_scale),
                                  centre_, radius_, normal_, offset_);
        continue;
      }
      if (on_ball_[k] > kMinWeight) {
        problem->AddResidualBlock(
            SpherePointResidual::Create(
                points_[i], inflate * BallSigma(i, b) / std::sqrt(on_ball_[k])),
            MakeLoss(loss, options_.loss_scale), centre_, radius_);
      }
      if (1.0 - on_ball_[k] > kMinWeight) {
        problem->AddResidualBlock(
            PlanePointResidual::Create(
                points_[i],
                inflate * WallSigma(i, w) / std::sqrt(1.0 - on_ball_[k])),
            MakeLoss(loss, options_.loss_scale), normal_, offset_);
      }
    }
    if (options_.use_contact_prior) {
      problem->AddResidualBlock(
          SphereOnPlanePrior::Create(options_.contact_sigma_m), nullptr,
          centre_, radius_, normal_, offset_);
    }
    if (!options_.estimate_radius) problem->SetParameterBlockConstant(radius_);
    return problem;
  }

  // 2 x the robust cost of the wall alone (from wall0) on the points not
  // masked.
  double WallOnlyRho() const {
    double n2[3] = {wall0_.normal.x(), wall0_.normal.y(), wall0_.normal.z()};
    double d2[1] = {wall0_.offset_m};
    ceres::Problem problem;
    problem.AddParameterBlock(n2, 3, new ceres::SphereManifold<3>());
    problem.AddParameterBlock(d2, 1);
    for (int k = 0; k < n_; ++k) {
      if (mixed_[k]) continue;
      const int i = neighbourhood_[k];
      problem.AddResidualBlock(
          PlanePointResidual::Create(points_[i], WallSigma(i, wall0_)),
          MakeLoss(options_.loss, options_.loss_scale), n2, d2);
    }
    ceres::Solver::Summary s;
    ceres::Solve(SolverOptions(options_.max_iterations), &problem, &s);
    return 2.0 * s.final_cost;
  }

  const std::vector<Eigen::Vector3d>& points_;
  const std::vector<double>& range_sigmas_m_;
  const std::vector<int>& neighbourhood_;
  const BallWallFitOptions& options_;
  const Eigen::Vector3d& sensor_;
  const Plane3d wall0_;
  const int n_;
  // The parameter blocks. ceres::Problem::GetParameterBlocks lists blocks by
  // address, and so sets the order in which the covariance
  // (solvers/covariance.cc) takes the blocks outside the report; declared
  // in this order, the wall offset comes before its normal there, as it
  // did when these were locals of FitBallWithWallFrom, which keeps the
  // covariance bit-identical.
  double radius_[1];
  double offset_[1];
  double centre_[3];
  double normal_[3];
  std::vector<double> on_ball_;
  std::vector<char> mixed_, outlier_;
  bool update_mask_ = false;  // stage 2: the mask follows the estimate
  // kFirstHitObjective: stage 1 assigns by the smaller distance, stage 2
  // minimises the first-hit objective directly.
  bool first_hit_objective_ = false;
  ceres::Solver::Summary summary_;
};

// Why a fit (summarised in `result`) is no ball resting on its wall, or
// empty when it is accepted.
std::string RejectionReason(const ceres::Solver::Summary& summary,
                            const BallWallFitResult& result,
                            const DiscCoverage& coverage,
                            double initial_radius_m,
                            const Eigen::Vector3d& candidate_centre,
                            const BallWallFitOptions& options) {
  std::ostringstream reason;
  const int nb = static_cast<int>(result.ball_points.size());
  const double r = result.ball.radius_m;
  const double shift = (result.ball.centre - candidate_centre).norm();
  if (!summary.IsSolutionUsable()) {
    reason << "the solve failed: " << summary.message;
  } else if (!result.ball.centre.allFinite() || !(r > 0)) {
    reason << "the fit diverged";
  } else if (nb < options.min_ball_points) {
    reason << nb << " points on the ball (< " << options.min_ball_points << ")";
  } else if (result.delta_chi2 < options.min_delta_chi2) {
    reason << "delta chi2 " << result.delta_chi2 << " < "
           << options.min_delta_chi2 << " (no better than a bare wall)";
  } else if (shift > options.max_centre_shift_radii * initial_radius_m) {
    reason << "centre moved " << shift * 1e3 << " mm from the candidate";
  } else if (std::abs(result.contact_distance_m - r) >
             options.max_contact_error_m) {
    reason << "centre " << result.contact_distance_m * 1e3
           << " mm from the wall, radius " << r * 1e3
           << " mm: not resting on it";
  } else if (result.rms_ball_whitened > options.max_ball_rms_whitened) {
    reason << "ball points' whitened RMS " << result.rms_ball_whitened << " > "
           << options.max_ball_rms_whitened;
  } else if (coverage.centroid_offset_m >
             options.max_ball_centroid_offset_radii * r) {
    reason << "the ball's points are off its centre by "
           << coverage.centroid_offset_m * 1e3 << " mm";
  } else if (coverage.isotropy < options.min_ball_isotropy) {
    reason << "the ball's points form a streak (isotropy " << coverage.isotropy
           << " < " << options.min_ball_isotropy << ")";
  }
  return reason.str();
}

// One fit of FitBallWithWall from `initial_ball`; the acceptance's centre
// shift is measured from `candidate_centre`.
BallWallFitResult FitBallWithWallFrom(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<double>& range_sigmas_m,
    const std::vector<int>& neighbourhood, const Sphere3d& initial_ball,
    const Eigen::Vector3d& candidate_centre, const Plane3d& initial_wall,
    const BallWallFitOptions& options) {
  BallWallFitResult result;
  result.ball = initial_ball;
  result.wall = initial_wall;
  const int num_unknowns = (options.estimate_radius ? 4 : 3) + 3;
  if (static_cast<int>(neighbourhood.size()) <= num_unknowns) {
    result.message = "too few points in the neighbourhood";
    return result;
  }
  BallWallFit fit(points, range_sigmas_m, neighbourhood, initial_ball,
                  FacingSensor(initial_wall, options.sensor_in_cloud), options);
  fit.SolveRobust(&result);
  result.delta_chi2 = fit.DeltaChi2();
  // Outliers at the robust estimate, then least squares on the inliers.
  fit.MarkOutliers();
  std::unique_ptr<ceres::Problem> problem =
      fit.SolveRounds(true, "trivial", &result);
  fit.Summarise(num_unknowns, &result);
  const std::string reason =
      RejectionReason(fit.summary(), result, fit.Coverage(result),
                      initial_ball.radius_m, candidate_centre, options);
  if (!reason.empty()) {
    result.message = reason;
    return result;
  }
  FinishWithCovariance(problem.get(), fit.centre(), fit.radius(), options,
                       &result);
  return result;
}

}  // namespace

BallWallFitResult FitBallWithWall(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<double>& range_sigmas_m,
                                  const std::vector<int>& neighbourhood,
                                  const Sphere3d& initial_ball,
                                  const Plane3d& initial_wall,
                                  const BallWallFitOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_EQ(range_sigmas_m.size(), points.size());
  BallWallFitResult best =
      FitBallWithWallFrom(points, range_sigmas_m, neighbourhood, initial_ball,
                          initial_ball.centre, initial_wall, options);
  best.starts = 1;
  const double r = initial_ball.radius_m;
  const double moved = (best.ball.centre - initial_ball.centre).norm();
  if (!best.usable || options.restart_starts == 0 ||
      moved <= options.restart_trigger_radii * r)
    return best;
  // The fit slid far from the candidate: the first-hit objective has local
  // minima where the ball sits on a noise bulge beside its true place. Try
  // starts around the candidate, in the wall, and keep the strongest
  // evidence among the usable fits.
  Plane3d wall = initial_wall;
  const Eigen::Vector3d n = wall.normal.normalized();
  const Eigen::Vector3d e1 = n.unitOrthogonal();
  const Eigen::Vector3d e2 = n.cross(e1);
  const int starts = options.restart_starts;
  for (int k = 0; k < starts; ++k) {
    const double a = 2.0 * M_PI * k / starts;
    Sphere3d start = initial_ball;
    start.centre += options.restart_offset_radii * r *
                    (std::cos(a) * e1 + std::sin(a) * e2);
    BallWallFitResult fit =
        FitBallWithWallFrom(points, range_sigmas_m, neighbourhood, start,
                            initial_ball.centre, initial_wall, options);
    if (fit.usable && fit.delta_chi2 > best.delta_chi2) {
      const int tried = best.starts;
      best = std::move(fit);
      best.starts = tried;
    }
    ++best.starts;
  }
  return best;
}

LidarSphereFinderOptions LidarSphereFinderOptions::BallsOnWalls(
    double radius_m) {
  LidarSphereFinderOptions o;
  o.detection = LidarSphereDetectionOptions::BallsOnWalls(radius_m);
  // The URG-04LX's footprint and the depth step beyond which it blends two
  // surfaces (the defaults of datasets/lidar_simulator.h).
  o.ball_wall.beam_divergence_rad = 0.01;
  o.ball_wall.mixed_pixel_threshold_m = 0.05;
  return o;
}

LidarSphereFinderOptions LidarSphereFinderOptions::FreeSpheres(
    double min_radius_m, double max_radius_m, const RangeNoiseModel& noise) {
  LidarSphereFinderOptions o;
  o.detection = LidarSphereDetectionOptions::FreeSpheres(min_radius_m,
                                                         max_radius_m, noise);
  o.sphere_fit.estimate_radius = o.detection.radius_m == 0;
  // A large sphere's rim is where its surface departs most from the model
  // (a tessellated target, the beam footprint): |cos| whitening would weigh
  // rim points up to 1 / 0.3^2 = 11 times; floor it at 0.8 (1.6 times).
  o.sphere_fit.min_incidence_cosine = 0.8;
  return o;
}

bool LidarSphereFinderOptions::Check(std::string* why) const {
  std::ostringstream s;
  std::string sub;
  if (!detection.Check(&sub)) {
    s << "detection: " << sub;
  } else if (!sphere_fit.Check(&sub)) {
    s << "sphere_fit: " << sub;
  } else if (!ball_wall.Check(&sub)) {
    s << "ball_wall: " << sub;
  } else if (min_sphere_points < 5) {
    s << "min_sphere_points must be >= 5";
  } else if (!(max_rms_whitened > 0)) {
    s << "max_rms_whitened must be > 0";
  } else if (max_spheres < 0) {
    s << "max_spheres must be >= 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

namespace {

// A wall bump refined as a ball with its wall into *s; false with the
// reason when the fit rejects it.
bool RefineWallBump(const std::vector<Eigen::Vector3d>& points,
                    const std::vector<double>& sigmas,
                    const LidarSphereCandidate& c,
                    const LidarSphereFinderOptions& options, LidarSphere* s,
                    std::string* rejection) {
  BallWallFitOptions o = options.ball_wall;
  o.sensor_in_cloud = options.detection.sensor_in_cloud;
  const BallWallFitResult fit = FitBallWithWall(points, sigmas, c.neighbourhood,
                                                c.sphere, c.wall_plane, o);
  if (!fit.usable) {
    *rejection = fit.message;
    return false;
  }
  s->sphere = fit.ball;
  s->centre_covariance_m2 = fit.centre_covariance_m2;
  s->radius_sigma_m = fit.radius_sigma_m;
  s->points = fit.ball_points;
  s->wall = c.wall;
  s->wall_plane = fit.wall;
  s->contact_distance_m = fit.contact_distance_m;
  s->score = fit.delta_chi2;
  s->rms_whitened = fit.rms_ball_whitened;
  s->variance_factor = fit.variance_factor;
  return true;
}

// An off-plane cluster refined as a sphere into *s; false with the reason
// when the fit fails or the sphere is not accepted (too few inliers, too
// large a whitened RMS, a radius out of range).
bool RefineCluster(const std::vector<Eigen::Vector3d>& points,
                   const std::vector<double>& sigmas,
                   const LidarSphereCandidate& c,
                   const LidarSphereFinderOptions& options, LidarSphere* s,
                   std::string* rejection) {
  SphereFitOptions o = options.sphere_fit;
  o.sensor_in_cloud = options.detection.sensor_in_cloud;
  const SphereFitResult fit =
      FitSphereToPoints(points, sigmas, c.support, c.sphere, o);
  std::ostringstream reason;
  if (!fit.usable) {
    reason << fit.message;
  } else if (static_cast<int>(fit.inliers.size()) < options.min_sphere_points) {
    reason << fit.inliers.size() << " inliers (< " << options.min_sphere_points
           << ")";
  } else if (fit.rms_whitened > options.max_rms_whitened) {
    reason << "whitened RMS " << fit.rms_whitened << " > "
           << options.max_rms_whitened;
  } else if (options.detection.radius_m == 0 &&
             (fit.sphere.radius_m < options.detection.min_radius_m ||
              fit.sphere.radius_m > options.detection.max_radius_m)) {
    reason << "radius " << fit.sphere.radius_m << " m out of range";
  }
  if (!reason.str().empty()) {
    *rejection = reason.str();
    return false;
  }
  s->sphere = fit.sphere;
  s->centre_covariance_m2 = fit.centre_covariance_m2;
  s->radius_sigma_m = fit.radius_sigma_m;
  s->points = fit.inliers;
  s->score = static_cast<double>(fit.inliers.size());
  s->rms_whitened = fit.rms_whitened;
  s->variance_factor = fit.variance_factor;
  return true;
}

// The accepted spheres into out->spheres, best first; a sphere
// interpenetrating a better one is the same object (a rejection).
void KeepDistinctSpheres(std::vector<LidarSphere> found,
                         const LidarSphereFinderOptions& options,
                         LidarSphereResult* out) {
  std::stable_sort(found.begin(), found.end(),
                   [](const LidarSphere& a, const LidarSphere& b) {
                     return a.score > b.score;
                   });
  for (LidarSphere& s : found) {
    bool duplicate = false;
    for (const LidarSphere& t : out->spheres) {
      const double gap = (s.sphere.centre - t.sphere.centre).norm();
      duplicate =
          duplicate || gap < 0.9 * (s.sphere.radius_m + t.sphere.radius_m);
    }
    if (duplicate) {
      std::ostringstream m;
      m << "sphere at (" << s.sphere.centre.transpose()
        << ") overlaps a better one";
      out->rejections.push_back(m.str());
      continue;
    }
    out->spheres.push_back(std::move(s));
    if (options.max_spheres > 0 &&
        static_cast<int>(out->spheres.size()) >= options.max_spheres)
      break;
  }
}

}  // namespace

LidarSphereResult FindLidarSpheres(const std::vector<Eigen::Vector3d>& points,
                                   const std::vector<double>& range_sigmas_m,
                                   const LidarSphereFinderOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const SteadyTime start = Now();
  LidarSphereResult out;
  LidarSphereDetection detection =
      DetectLidarSphereCandidates(points, range_sigmas_m, options.detection);
  out.time_detection_s = SecondsSince(start);
  out.planes = std::move(detection.planes);
  out.range_sigmas_m = std::move(detection.range_sigmas_m);
  out.rejections = std::move(detection.rejections);
  out.num_candidates = static_cast<int>(detection.candidates.size());
  const std::vector<double>& sigmas = out.range_sigmas_m;
  std::vector<LidarSphere> found;
  for (size_t k = 0; k < detection.candidates.size(); ++k) {
    const LidarSphereCandidate& c = detection.candidates[k];
    LidarSphere s;
    s.source = c.source;
    std::string rejection;
    const bool accepted =
        c.source == LidarSphereSource::kWallBump
            ? RefineWallBump(points, sigmas, c, options, &s, &rejection)
            : RefineCluster(points, sigmas, c, options, &s, &rejection);
    if (!accepted) {
      std::ostringstream name;
      name << "candidate " << k << " at (" << c.sphere.centre.transpose()
           << ")";
      out.rejections.push_back(name.str() + ": " + rejection);
      continue;
    }
    found.push_back(std::move(s));
  }
  KeepDistinctSpheres(std::move(found), options, &out);
  out.time_total_s = SecondsSince(start);
  return out;
}

}  // namespace mmcal
