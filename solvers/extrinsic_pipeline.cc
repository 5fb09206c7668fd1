// The extrinsic pipeline (extrinsic_pipeline.h): detection in both sensors,
// unlabelled matching, Horn, the corner walls in both sensors, the solve.
#include "solvers/extrinsic_pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <glog/logging.h>

#include "calib/core/eigen_solvers.h"
#include "calib/core/stats.h"
#include "calib/lidar/beam_plane_fit.h"

namespace mmcal {
namespace {

// An isotropic sigma for a 3D covariance: the RMS of its axes.
double IsotropicSigma(const Eigen::Matrix3d& covariance) {
  return std::sqrt(std::max(0.0, covariance.trace() / 3.0));
}

// The larger axis of a 2D covariance's ellipse (px): a conservative
// isotropic sigma for an image point.
double LargerSigma(const Eigen::Matrix2d& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig =
      SymmetricEigen<Eigen::Matrix2d>(covariance);
  return std::sqrt(std::max(0.0, eig.eigenvalues()(1)));
}

// A camera-side ball: a stereo match, or a left-only detection placed by
// its known radius.
struct CameraBall {
  Eigen::Vector3d centre_in_left = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance_m2 = Eigen::Matrix3d::Identity();
  int left = -1, right = -1, stereo = -1;
};

std::vector<CameraBall> CameraBalls(const SphereDetectionResult& left,
                                    const StereoSphereResult& stereo) {
  std::vector<CameraBall> balls;
  for (size_t m = 0; m < stereo.matches.size(); ++m) {
    const StereoSphereMatch& s = stereo.matches[m];
    CameraBall b;
    b.centre_in_left = s.centre_in_left;
    b.covariance_m2 = s.centre_covariance_m2;
    b.left = s.left;
    b.right = s.right;
    b.stereo = static_cast<int>(m);
    balls.push_back(b);
  }
  for (const int l : stereo.unmatched_left) {
    const SphereImageFit& fit = left.detections[l].fit;
    if (!fit.usable || !fit.centre_in_cam) continue;
    CameraBall b;
    b.centre_in_left = *fit.centre_in_cam;
    b.covariance_m2 = fit.centre_covariance_m2;
    b.left = l;
    balls.push_back(b);
  }
  return balls;
}

// Orients a lidar wall's normal towards the sensor (the cloud origin),
// which looks into the room.
ExtrinsicWall WallFacingSensor(const Plane3d& plane) {
  ExtrinsicWall w;
  const double norm = plane.normal.norm();
  w.normal_in_cloud = plane.normal / norm;
  w.offset_m = plane.offset_m / norm;
  if (w.offset_m < 0) {  // the origin's signed distance is the offset
    w.normal_in_cloud = -w.normal_in_cloud;
    w.offset_m = -w.offset_m;
  }
  return w;
}

// The wall refitted from the lidar on `returns` (WallRefitReturns), along
// the beams in the range noise model (calib/lidar/beam_plane_fit.h): the
// returns beyond grazing incidence left out, each range sigma re-evaluated
// at the range where its beam meets the plane, rejecting beyond
// reject_k_sigma and refitting; the covariance is the fit's own, unscaled.
// The segmentation's own least-squares refit takes balls, mixed returns
// and the corner's edges with it: tenths of a degree that a plane
// correspondence, which pins the rotation, cannot absorb. A
// total-least-squares fit across the plane (sigmas range sigma x |cos
// incidence|), which this refit was before, takes the along-beam noise as
// normal to the wall and tilts the normal of a wall seen at grazing
// incidence (docs/extrinsic-calibration.md, "The chain", step 4).
PlaneMeasurement RefitLidarWall(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<double>& range_sigmas_m,
                                const RangeNoiseModel& noise,
                                const std::vector<int>& returns,
                                const Plane3d& initial, double reject_k_sigma) {
  BeamPlaneFitOptions fit_options;
  fit_options.reject_k_sigma = reject_k_sigma;
  const BeamPlaneFit fit = FitPlaneAlongBeams(points, range_sigmas_m, noise,
                                              returns, initial, fit_options);
  // PlaneMeasurement's fields named "left" hold the cloud frame here.
  PlaneMeasurement m;
  m.ok = fit.ok;
  m.message = fit.message;
  if (!fit.ok) return m;
  m.normal_in_left = fit.normal_in_cloud;
  m.offset_m = fit.offset_m;
  m.centroid_in_left = fit.centroid_in_cloud;
  m.covariance = fit.covariance;
  m.tangent_1 = fit.tangent_1_in_cloud;
  m.tangent_2 = fit.tangent_2_in_cloud;
  m.num_candidates = fit.num_candidates;
  m.num_inliers = fit.num_points;
  m.rms_m = fit.rms_distance_m;
  m.variance_factor = fit.variance_factor;
  m.angle_sigma_rad = fit.angle_sigma_rad;
  m.offset_sigma_m = fit.offset_sigma_m;
  return m;
}

// The covariance of a plane correspondence's residual (t1 . n, t2 . n,
// n . c + d) at the stereo measurement: the stereo plane's own covariance
// plus the lidar plane's, carried into the stereo tangent basis (rotated by
// left_from_cloud) and to the stereo centroid (the offset's sigma grows
// with the distance from the lidar centroid along the tilts).
Eigen::Matrix3d CorrespondenceCovariance(const PlaneMeasurement& stereo,
                                         const PlaneMeasurement& lidar,
                                         const Rigid3d& left_from_cloud) {
  const Eigen::Matrix3d r = left_from_cloud.rotation.toRotationMatrix();
  const Eigen::Vector3d lt1 = r * lidar.tangent_1, lt2 = r * lidar.tangent_2;
  // Lidar tangent parameters (b1, b2, s) to the residual: the normal tilts
  // by b1 lt1 + b2 lt2; the offset at the stereo centroid changes by s +
  // (c - c0) . (tilt) with c0 the lidar centroid in the left frame.
  const Eigen::Vector3d arm =
      stereo.centroid_in_left - left_from_cloud * lidar.centroid_in_left;
  Eigen::Matrix3d j = Eigen::Matrix3d::Zero();
  j(0, 0) = stereo.tangent_1.dot(lt1);
  j(0, 1) = stereo.tangent_1.dot(lt2);
  j(1, 0) = stereo.tangent_2.dot(lt1);
  j(1, 1) = stereo.tangent_2.dot(lt2);
  j(2, 0) = arm.dot(lt1);
  j(2, 1) = arm.dot(lt2);
  j(2, 2) = 1.0;
  return stereo.covariance + j * lidar.covariance * j.transpose();
}

}  // namespace

ExtrinsicPipelineOptions ExtrinsicPipelineOptions::PingPongBalls(
    double radius_m) {
  ExtrinsicPipelineOptions o;
  o.ball_radius_m = radius_m;
  o.lidar = LidarSphereFinderOptions::BallsOnWalls(radius_m);
  o.image = PingPongBallOptions(radius_m);
  // A ball or two may hide from one sensor (a single pass of the Hokuyo
  // misses a 20 mm ball now and then); 6 of 8 still determine the match.
  o.matching.max_unmatched = 2;
  return o;
}

bool ExtrinsicPipelineOptions::Check(std::string* why) const {
  std::ostringstream s;
  std::string sub;
  if (!(ball_radius_m > 0)) {
    s << "ball_radius_m must be > 0";
  } else if (!lidar.Check(&sub)) {
    s << "lidar: " << sub;
  } else if (!image.Check(&sub)) {
    s << "image: " << sub;
  } else if (!stereo_match.Check(&sub)) {
    s << "stereo_match: " << sub;
  } else if (!matching.Check(&sub)) {
    s << "matching: " << sub;
  } else if (min_balls_per_wall < 1) {
    s << "min_balls_per_wall must be >= 1";
  } else if (min_ball_free_wall_returns < 0) {
    s << "min_ball_free_wall_returns must be >= 0";
  } else if (!planes.Check(&sub)) {
    s << "planes: " << sub;
  } else if (min_pairs_with_tape < 0 ||
             (min_pairs_with_tape > 0 && min_pairs_with_tape < 3)) {
    s << "min_pairs_with_tape must be 0 or >= 3";
  } else if (!wall_returns.Check(&sub)) {
    s << "wall_returns: " << sub;
  } else if (!wall_flatness.Check(&sub)) {
    s << "wall_flatness: " << sub;
  } else if (!(camera_plane_variance_factor >= 1)) {
    s << "camera_plane_variance_factor must be >= 1";
  } else if (!(plane_band_m > 0) || !(ball_exclusion_radii >= 1)) {
    s << "plane_band_m must be > 0 and ball_exclusion_radii >= 1";
  } else if (!config.Check(&sub)) {
    s << "config: " << sub;
  } else if (!solver.Check(&sub)) {
    s << "solver: " << sub;
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

namespace {

// Marks `out` as stopped at `stage` for `message`.
void Fail(const std::string& stage, const std::string& message,
          ExtrinsicPipelineResult* out) {
  out->ok = false;
  out->stage = stage;
  out->message = message;
}

// Step 1: the balls in the lidar cloud. False (and `out` failed) with
// fewer than 3.
bool FindCloudBalls(const std::vector<Eigen::Vector3d>& points_in_cloud,
                    const std::vector<double>& range_sigmas_m,
                    const ExtrinsicPipelineOptions& options,
                    ExtrinsicPipelineResult* out) {
  const SteadyTime t = Now();
  out->lidar = FindLidarSpheres(points_in_cloud, range_sigmas_m, options.lidar);
  out->lidar_time_s = SecondsSince(t);
  if (out->lidar.spheres.size() >= 3) return true;
  Fail("lidar",
       "found " + std::to_string(out->lidar.spheres.size()) +
           " balls in the lidar cloud; at least 3 are needed",
       out);
  return false;
}

// Step 2 (the image side, detected before): the camera balls. False (and
// `out` failed) with fewer than 3.
bool TakeImageBalls(const ImageBalls& image, ExtrinsicPipelineResult* out,
                    std::vector<CameraBall>* camera) {
  out->left = image.left;
  out->right = image.right;
  out->stereo = image.stereo;
  out->image_time_s = image.time_s;
  *camera = CameraBalls(out->left, out->stereo);
  if (camera->size() >= 3) return true;
  Fail("images",
       "found " + std::to_string(camera->size()) + " balls in the images (" +
           std::to_string(out->left.detections.size()) + " left, " +
           std::to_string(out->right.detections.size()) + " right, " +
           std::to_string(out->stereo.matches.size()) +
           " stereo matches); at least 3 are needed",
       out);
  return false;
}

// A cloud built with the servo angles' sign flipped is the mirror image of
// the true one: Rservo(-beta) = M Rservo(beta) M with M = diag(1, 1, -1),
// and M leaves the scan plane's points (z = 0) alone, so the cloud becomes
// (x, y, -z) (docs/dataset-format.md, "servo"; exactly so for
// servo_from_lidar = identity, to the mount's millimetres otherwise). Its
// balls' pairwise distances still match the camera's but no rotation
// aligns the sets. When the plain matching fails, the mirrored lidar set is
// tried; if it matches, that is the diagnosis. A coplanar ball layout is its
// own mirror image up to a rotation and cannot tell (the mirrored set then
// fails like the plain one).
std::string MirrorDiagnosis(const SphereCentreSet& lidar,
                            const SphereCentreSet& camera,
                            const SphereMatchingOptions& matching,
                            const BallTape* tape) {
  SphereCentreSet mirrored = lidar;
  for (Eigen::Vector3d& c : mirrored.centres) c.z() = -c.z();
  const SphereMatchingResult m = MatchSpheres(mirrored, camera, matching, tape);
  if (!m.ok || !m.horn.ok) return "";
  char rms[32];
  std::snprintf(rms, sizeof(rms), "%.1f", 1e3 * m.horn.rms);
  return std::string(
             ". They do match as a mirror image (the cloud's z negated, Horn "
             "RMS ") +
         rms +
         " mm): the sweep's servo angles have the wrong sign. Record the "
         "servo angle (servo_counts_*, servo_angle_*_rad of every scan) with "
         "the opposite sign, so that a positive angle turns the scanner as "
         "docs/dataset-format.md, \"servo\" defines (Z = r cos(alpha) "
         "sin(beta)), then calibrate the axis offset again: its tilt_x and "
         "offset_z are flipped too";
}

// Step 3: lidar balls against camera balls by their pairwise distances,
// and Horn's closed form on the pairs. False (and `out` failed) when they
// cannot be matched or aligned.
bool MatchBallSets(const std::vector<CameraBall>& camera, const BallTape* tape,
                   const ExtrinsicPipelineOptions& options,
                   ExtrinsicPipelineResult* out) {
  SphereCentreSet lidar_set, camera_set;
  for (const LidarSphere& s : out->lidar.spheres) {
    lidar_set.centres.push_back(s.sphere.centre);
    lidar_set.sigmas_m.push_back(IsotropicSigma(s.centre_covariance_m2));
  }
  for (const CameraBall& b : camera) {
    camera_set.centres.push_back(b.centre_in_left);
    camera_set.sigmas_m.push_back(IsotropicSigma(b.covariance_m2));
  }
  SphereMatchingOptions matching = options.matching;
  if (tape != nullptr && !tape->distances.empty() &&
      options.min_pairs_with_tape > 0) {
    const int larger = static_cast<int>(
        std::max(lidar_set.centres.size(), camera_set.centres.size()));
    matching.max_unmatched =
        std::max(matching.max_unmatched, larger - options.min_pairs_with_tape);
  }
  out->matching = MatchSpheres(lidar_set, camera_set, matching, tape);
  if (!out->matching.ok) {
    Fail("matching",
         "the " + std::to_string(lidar_set.centres.size()) +
             " lidar balls and the " +
             std::to_string(camera_set.centres.size()) +
             " camera balls could not be matched: " + out->matching.message +
             MirrorDiagnosis(lidar_set, camera_set, matching, tape),
         out);
    return false;
  }
  if (!out->matching.horn.ok) {
    Fail("horn", out->matching.horn.message, out);
    return false;
  }
  out->stages.horn = out->matching.horn.b_from_a;
  out->stages.horn_rms_m = out->matching.horn.rms;
  return true;
}

// Step 4: the problem's balls, in matching order, each with its lidar points
// and image centres, and the tapes between balls both sensors saw.
void BuildProblemBalls(const std::vector<Eigen::Vector3d>& points_in_cloud,
                       const std::vector<double>& range_sigmas_m,
                       const std::vector<CameraBall>& camera,
                       const StereoRig& rig, const BallTape* tape,
                       const ExtrinsicPipelineOptions& options,
                       ExtrinsicPipelineResult* out) {
  ExtrinsicProblem& problem = out->problem;
  problem.stereo = rig;
  problem.ball_radius_m = options.ball_radius_m;
  problem.left_from_cloud_initial = out->stages.horn;
  std::map<int, int> problem_ball_of_id;
  for (const SphereMatch& pair : out->matching.pairs) {
    const LidarSphere& lidar = out->lidar.spheres[pair.index_a];
    const CameraBall& cam = camera[pair.index_b];
    ExtrinsicBall ball;
    ExtrinsicBallSource source;
    source.lidar = pair.index_a;
    source.left = cam.left;
    source.right = cam.right;
    source.stereo = cam.stereo;
    source.ball_id = pair.ball_id;
    ball.name = pair.ball_id >= 0
                    ? "ball " + std::to_string(pair.ball_id)
                    : "lidar ball " + std::to_string(pair.index_a);
    const SphereImageFit& left_fit = out->left.detections[cam.left].fit;
    ball.centre_left_px = left_fit.centre_px;
    ball.centre_left_sigma_px = LargerSigma(left_fit.centre_covariance_px2);
    if (cam.right >= 0) {
      const SphereImageFit& right_fit = out->right.detections[cam.right].fit;
      ball.centre_right_px = right_fit.centre_px;
      ball.centre_right_sigma_px = LargerSigma(right_fit.centre_covariance_px2);
    }
    ball.centre_in_cloud = lidar.sphere.centre;
    ball.centre_covariance_m2 = lidar.centre_covariance_m2;
    for (const int i : lidar.points) {
      ball.points_in_cloud.push_back(points_in_cloud[i]);
      ball.point_sigmas_m.push_back(range_sigmas_m.empty()
                                        ? out->lidar.range_sigmas_m[i]
                                        : range_sigmas_m[i]);
    }
    if (pair.ball_id >= 0) {
      problem_ball_of_id[pair.ball_id] = static_cast<int>(problem.balls.size());
    }
    problem.balls.push_back(std::move(ball));
    out->sources.push_back(source);
  }
  if (tape == nullptr) return;
  for (const TapeDistance& d : tape->distances) {
    const auto a = problem_ball_of_id.find(d.ball_i);
    const auto b = problem_ball_of_id.find(d.ball_j);
    if (a == problem_ball_of_id.end() || b == problem_ball_of_id.end()) {
      continue;  // a ball the sensors did not both see
    }
    TapeDistance mapped = d;
    mapped.ball_i = a->second;
    mapped.ball_j = b->second;
    problem.tapes.push_back(mapped);
  }
}

// How many of `indices` project into the left image through
// left_from_cloud.
int NumInLeftImage(const std::vector<Eigen::Vector3d>& points_in_cloud,
                   const std::vector<int>& indices,
                   const CameraIntrinsics& left,
                   const Rigid3d& left_from_cloud) {
  int n = 0;
  for (const int i : indices) {
    const std::optional<Eigen::Vector2d> uv =
        left.Project(left_from_cloud * points_in_cloud[i]);
    n += uv.has_value() && uv->x() >= 0 && uv->y() >= 0 &&
         uv->x() < left.width && uv->y() < left.height;
  }
  return n;
}

// Step 5a: the lidar walls that carry at least min_balls_per_wall matched
// balls, refitted away from the balls, then the ball-free planes the left
// camera sees (min_ball_free_wall_returns).
// Returns each problem wall's segmented plane index.
std::vector<int> RefitWalls(const std::vector<Eigen::Vector3d>& points_in_cloud,
                            const std::vector<double>& range_sigmas_m,
                            const StereoRig& rig,
                            const ExtrinsicPipelineOptions& options,
                            ExtrinsicPipelineResult* out) {
  std::map<int, int> balls_on_wall;
  for (const ExtrinsicBallSource& s : out->sources) {
    const int wall = out->lidar.spheres[s.lidar].wall;
    if (wall >= 0) ++balls_on_wall[wall];
  }
  std::vector<int> wall_plane_index;  // per problem wall: lidar plane
  const std::vector<double>& sigmas =
      range_sigmas_m.empty() ? out->lidar.range_sigmas_m : range_sigmas_m;
  std::vector<int> chosen;  // lidar planes: those carrying balls first
  for (const auto& [plane, count] : balls_on_wall) {
    if (count >= options.min_balls_per_wall) chosen.push_back(plane);
  }
  const size_t num_carrying = chosen.size();
  if (options.min_ball_free_wall_returns > 0) {
    for (size_t p = 0; p < out->lidar.planes.size(); ++p) {
      if (balls_on_wall.count(static_cast<int>(p)) == 0) {
        chosen.push_back(static_cast<int>(p));
      }
    }
  }
  for (size_t c = 0; c < chosen.size(); ++c) {
    const int plane = chosen[c];
    const SegmentedPlane& segmented = out->lidar.planes[plane];
    std::vector<int> returns =
        WallRefitReturns(points_in_cloud, sigmas, out->lidar, plane, options);
    if (c >= num_carrying &&
        NumInLeftImage(points_in_cloud, returns, rig.left, out->stages.horn) <
            options.min_ball_free_wall_returns) {
      continue;  // a ball-free plane the left camera hardly sees
    }
    const ExtrinsicWall facing = WallFacingSensor(segmented.plane);
    Plane3d initial;
    initial.normal = facing.normal_in_cloud;
    initial.offset_m = facing.offset_m;
    out->wall_returns.push_back(std::move(returns));
    PlaneMeasurement refit = RefitLidarWall(
        points_in_cloud, sigmas, options.lidar.detection.noise,
        out->wall_returns.back(), initial, options.wall_reject_k_sigma);
    // The refit is oriented like the initial plane: towards the sensor.
    ExtrinsicWall wall = facing;
    if (refit.ok) {
      wall.normal_in_cloud = refit.normal_in_left;
      wall.offset_m = refit.offset_m;
    }
    out->problem.walls.push_back(wall);
    out->lidar_walls.push_back(refit);
    wall_plane_index.push_back(plane);
  }
  return wall_plane_index;
}

// Step 5b: each problem wall measured by dense stereo, found through Horn's
// estimate (a band around the lidar wall, boxed by its points), without the
// image discs of the balls; each becomes a plane correspondence.
void MeasureCameraWalls(const std::vector<Eigen::Vector3d>& points_in_cloud,
                        const std::vector<int>& wall_plane_index,
                        const cv::Mat& left_image, const cv::Mat& right_image,
                        const StereoRig& rig,
                        const ExtrinsicPipelineOptions& options,
                        ExtrinsicPipelineResult* out) {
  ExtrinsicProblem& problem = out->problem;
  const Rigid3d& left_from_cloud = out->stages.horn;
  std::vector<PlanePrior> priors;
  for (size_t w = 0; w < problem.walls.size(); ++w) {
    const ExtrinsicWall& wall = problem.walls[w];
    PlanePrior prior;
    prior.name = "wall " + std::to_string(w);
    prior.normal_in_left = left_from_cloud.rotation * wall.normal_in_cloud;
    prior.offset_m =
        wall.offset_m - prior.normal_in_left.dot(left_from_cloud.translation);
    prior.band_m = options.plane_band_m;
    Eigen::AlignedBox3d box;
    const std::vector<int>& inliers =
        out->lidar.planes[wall_plane_index[w]].inliers;
    const size_t step = std::max<size_t>(1, inliers.size() / 20000);
    for (size_t k = 0; k < inliers.size(); k += step) {
      box.extend(left_from_cloud * points_in_cloud[inliers[k]]);
    }
    const Eigen::Vector3d margin = Eigen::Vector3d::Constant(0.05);
    prior.box_in_left =
        Eigen::AlignedBox3d(box.min() - margin, box.max() + margin);
    priors.push_back(prior);
  }
  std::vector<ImageDisc> excluded;
  for (const SphereDetection& d : out->left.detections) {
    ImageDisc disc;
    disc.centre_px = d.fit.ellipse_centre_px;
    disc.radius_px =
        options.ball_exclusion_radii * d.fit.ellipse_undistorted.semi_major_px;
    excluded.push_back(disc);
  }
  const StereoPlanesResult planes = MeasureStereoPlanes(
      rig, left_image, right_image, priors, excluded, options.planes);
  out->camera_planes = planes.planes;
  for (size_t w = 0; w < planes.planes.size(); ++w) {
    const PlaneMeasurement& m = planes.planes[w];
    if (!m.ok) continue;
    ExtrinsicCameraPlane cp;
    cp.wall = static_cast<int>(w);
    cp.normal_in_left = m.normal_in_left;
    cp.centroid_in_left = m.centroid_in_left;
    PlaneMeasurement stereo = m;
    stereo.covariance *= options.camera_plane_variance_factor;
    const PlaneMeasurement& lidar = out->lidar_walls[w];
    cp.covariance =
        lidar.ok ? CorrespondenceCovariance(stereo, lidar, left_from_cloud)
                 : stereo.covariance;
    problem.camera_planes.push_back(cp);
  }
}

// Step 6: the solves: balls only (for comparison), then everything.
void SolveProblem(const ExtrinsicPipelineOptions& options,
                  ExtrinsicPipelineResult* out) {
  const SteadyTime t = Now();
  if (options.balls_only_stage) {
    ExtrinsicCalibrationConfig balls_only = options.config;
    balls_only.use_walls = false;
    balls_only.use_tapes = false;
    balls_only.use_camera_planes = false;
    ExtrinsicCalibrationOptions quick = options.solver;
    quick.compute_covariance = false;
    const ExtrinsicCalibrationResult r =
        CalibrateExtrinsic(out->problem, balls_only, quick);
    out->stages.balls_only = r.left_from_cloud;
    out->stages.balls_only_valid = r.summary.usable;
  }
  out->result =
      CalibrateExtrinsic(out->problem, options.config, options.solver);
  out->solve_time_s = SecondsSince(t);
}

// Steps 1-3, shared by MatchAndAlign and the full pipeline.
bool RunToHorn(const std::vector<Eigen::Vector3d>& points_in_cloud,
               const std::vector<double>& range_sigmas_m,
               const ImageBalls& image, const BallTape* tape,
               const ExtrinsicPipelineOptions& options,
               ExtrinsicPipelineResult* out, std::vector<CameraBall>* camera) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  return FindCloudBalls(points_in_cloud, range_sigmas_m, options, out) &&
         TakeImageBalls(image, out, camera) &&
         MatchBallSets(*camera, tape, options, out);
}

}  // namespace

std::vector<int> WallRefitReturns(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const LidarSphereResult& lidar,
    int plane, const ExtrinsicPipelineOptions& options) {
  const Plane3d& wall = lidar.planes[plane].plane;
  const double exclusion_m =
      options.wall_ball_exclusion_radii * options.ball_radius_m;
  std::vector<int> returns;
  for (const int i : SelectFirstHitReturns(
           points_in_cloud, range_sigmas_m, options.lidar.detection.noise,
           lidar.planes, plane, options.wall_returns)) {
    // Near a ball by where the beam meets the plane, not by the noisy point
    // (which would leave out more short returns than long ones).
    const Eigen::Vector3d u = points_in_cloud[i].normalized();
    const Eigen::Vector3d on_plane = (-wall.offset_m / wall.normal.dot(u)) * u;
    bool near_ball = false;
    for (const LidarSphere& b : lidar.spheres) {
      near_ball |= (on_plane - b.sphere.centre).norm() < exclusion_m;
    }
    if (!near_ball) returns.push_back(i);
  }
  return LeaveOutUnevenDiscs(points_in_cloud, range_sigmas_m,
                             options.lidar.detection.noise, wall, returns,
                             options.wall_flatness);
}

namespace {

// Whether the stereo matches `a` beat `b`: more matched balls, then fewer
// detections left without a partner.
bool PairsBetter(const StereoSphereResult& a, const StereoSphereResult& b) {
  if (a.matches.size() != b.matches.size()) {
    return a.matches.size() > b.matches.size();
  }
  return a.unmatched_left.size() + a.unmatched_right.size() <
         b.unmatched_left.size() + b.unmatched_right.size();
}

}  // namespace

ImageBalls DetectImageBalls(const cv::Mat& left_image,
                            const cv::Mat& right_image, const StereoRig& rig,
                            const ExtrinsicPipelineOptions& options) {
  const SteadyTime t = Now();
  SphereImageOptions image_options = options.image;
  image_options.radius_m = options.ball_radius_m;
  // One encoding for the pair, chosen by the stereo matches it gives: a
  // wrong tone curve can give one image more detections than the right
  // one (false ones on bright walls), but they seldom pair up across the
  // two cameras at a distance their apparent radii agree with.
  ImageBalls best;
  for (size_t k = 0; k < options.image.image_gammas.size(); ++k) {
    image_options.image_gammas = {options.image.image_gammas[k]};
    ImageBalls balls;
    balls.left = DetectSpheres(left_image, rig.left, image_options);
    balls.right = DetectSpheres(right_image, rig.right, image_options);
    balls.stereo =
        MatchStereoSpheres(balls.left.detections, balls.right.detections, rig,
                           options.stereo_match);
    if (k == 0 || PairsBetter(balls.stereo, best.stereo)) {
      best = std::move(balls);
    }
  }
  best.time_s = SecondsSince(t);
  return best;
}

ExtrinsicPipelineResult MatchAndAlign(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const ImageBalls& image,
    const BallTape* tape, const ExtrinsicPipelineOptions& options) {
  ExtrinsicPipelineResult out;
  std::vector<CameraBall> camera;
  if (!RunToHorn(points_in_cloud, range_sigmas_m, image, tape, options, &out,
                 &camera)) {
    return out;
  }
  out.ok = true;
  out.message = "ok (Horn's closed form only)";
  return out;
}

ExtrinsicPipelineResult RunExtrinsicPipeline(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const ImageBalls& image,
    const cv::Mat& left_image, const cv::Mat& right_image, const StereoRig& rig,
    const BallTape* tape, const ExtrinsicPipelineOptions& options,
    const CloudAxis* axis, const Eigen::MatrixXd* stereo_covariance) {
  CHECK(axis == nullptr || axis->returns.size() == points_in_cloud.size())
      << "one return per cloud point";
  ExtrinsicPipelineResult out;
  std::vector<CameraBall> camera;
  if (!RunToHorn(points_in_cloud, range_sigmas_m, image, tape, options, &out,
                 &camera)) {
    return out;
  }
  BuildProblemBalls(points_in_cloud, range_sigmas_m, camera, rig, tape, options,
                    &out);
  const SteadyTime t = Now();
  const std::vector<int> wall_plane_index =
      RefitWalls(points_in_cloud, range_sigmas_m, rig, options, &out);
  out.wall_planes = wall_plane_index;
  if (options.measure_camera_planes && !out.problem.walls.empty()) {
    MeasureCameraWalls(points_in_cloud, wall_plane_index, left_image,
                       right_image, rig, options, &out);
  }
  out.planes_time_s = SecondsSince(t);
  SolveProblem(options, &out);
  if (!out.result.summary.usable) {
    Fail("solve", out.result.summary.message, &out);
    return out;
  }
  if (axis != nullptr) {
    CarryAxisUncertainty(*axis, range_sigmas_m, options, &out);
  }
  if (stereo_covariance != nullptr) {
    CarryStereoUncertainty(*stereo_covariance, options, &out);
  }
  out.ok = true;
  out.message = "ok";
  return out;
}

ExtrinsicPipelineResult RunExtrinsicPipeline(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const cv::Mat& left_image,
    const cv::Mat& right_image, const StereoRig& rig, const BallTape* tape,
    const ExtrinsicPipelineOptions& options, const CloudAxis* axis,
    const Eigen::MatrixXd* stereo_covariance) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const ImageBalls image =
      DetectImageBalls(left_image, right_image, rig, options);
  return RunExtrinsicPipeline(points_in_cloud, range_sigmas_m, image,
                              left_image, right_image, rig, tape, options, axis,
                              stereo_covariance);
}

namespace {

// A return's point in the cloud under servo_from_lidar.
Eigen::Vector3d PointUnder(const CloudReturn& r,
                           const Rigid3d& servo_from_lidar) {
  return PointInCloud(r.range_m, r.alpha_rad, r.beta_rad, servo_from_lidar);
}

// The change (a1, a2, s) of a plane fitted along the beams
// (calib/lidar/beam_plane_fit.h) when its points move by `moves`: the
// weighted least-squares fit of n . dp_i + a1 t1 . p_i + a2 t2 . p_i + s = 0
// with the fit's weights 1 / (sigma_i n . u_i)^2, first order in the moves.
// Returns the moved plane.
ExtrinsicWall MovedWall(const ExtrinsicWall& wall,
                        const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector3d>& moves,
                        const std::vector<double>& sigmas_m) {
  Eigen::Vector3d t1, t2;
  PlaneTangentBasis(wall.normal_in_cloud, &t1, &t2);
  Eigen::Matrix3d normal_matrix = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < points.size(); ++i) {
    const double cosine =
        wall.normal_in_cloud.dot(points[i]) / points[i].norm();
    if (!(std::abs(cosine) >= 0.2)) continue;  // the fit's grazing cut
    const double w = 1.0 / std::pow(sigmas_m[i] * cosine, 2);
    const Eigen::Vector3d row(t1.dot(points[i]), t2.dot(points[i]), 1.0);
    normal_matrix += w * row * row.transpose();
    rhs -= w * row * wall.normal_in_cloud.dot(moves[i]);
  }
  const Eigen::Vector3d x = normal_matrix.ldlt().solve(rhs);
  ExtrinsicWall moved;
  const Eigen::Vector3d n = wall.normal_in_cloud + x(0) * t1 + x(1) * t2;
  // (n + dn) . p + d + s = 0 to first order; renormalise.
  moved.normal_in_cloud = n.normalized();
  moved.offset_m = (wall.offset_m + x(2)) / n.norm();
  return moved;
}

// The problem with its lidar measurements moved to the cloud under
// `moved_axis`: each ball's points re-projected and its lidar centre moved
// by their mean move (weights 1 / sigma^2), each wall by MovedWall over
// wall_points (per problem wall, indices into the cloud).
ExtrinsicProblem ProblemUnderAxis(
    const ExtrinsicPipelineResult& out, const CloudAxis& axis,
    const Rigid3d& moved_axis, const std::vector<double>& sigmas,
    const std::vector<std::vector<int>>& wall_points) {
  const Rigid3d base = ServoFromLidarFromAxisParams(axis.params, axis.gauge);
  ExtrinsicProblem problem = out.problem;
  for (size_t b = 0; b < problem.balls.size(); ++b) {
    ExtrinsicBall& ball = problem.balls[b];
    const std::vector<int>& idx =
        out.lidar.spheres[out.sources[b].lidar].points;
    Eigen::Vector3d mean_move = Eigen::Vector3d::Zero();
    double weight_sum = 0.0;
    for (size_t i = 0; i < idx.size(); ++i) {
      const CloudReturn& r = axis.returns[idx[i]];
      const Eigen::Vector3d move =
          PointUnder(r, moved_axis) - PointUnder(r, base);
      ball.points_in_cloud[i] += move;
      const double w = 1.0 / (sigmas[idx[i]] * sigmas[idx[i]]);
      mean_move += w * move;
      weight_sum += w;
    }
    if (weight_sum > 0.0) ball.centre_in_cloud += mean_move / weight_sum;
  }
  for (size_t w = 0; w < problem.walls.size(); ++w) {
    std::vector<Eigen::Vector3d> points, moves;
    std::vector<double> wall_sigmas;
    for (const int i : wall_points[w]) {
      const CloudReturn& r = axis.returns[i];
      const Eigen::Vector3d p = PointUnder(r, base);
      points.push_back(p);
      moves.push_back(PointUnder(r, moved_axis) - p);
      wall_sigmas.push_back(sigmas[i]);
    }
    problem.walls[w] = MovedWall(problem.walls[w], points, moves, wall_sigmas);
  }
  return problem;
}

}  // namespace

void CarryAxisUncertainty(const CloudAxis& axis,
                          const std::vector<double>& range_sigmas_m,
                          const ExtrinsicPipelineOptions& options,
                          ExtrinsicPipelineResult* out) {
  out->axis_propagated = false;
  out->axis_covariance.setZero();
  out->axis_steps.setZero();
  out->axis_response.setZero();
  CovarianceReport& report = out->result.summary.covariance;
  const int i0 = report.IndexOf("left_from_cloud_rx");
  if (!out->result.summary.usable || !report.ok || i0 < 0) {
    out->axis_message = "the extrinsic has no covariance to add to";
    return;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig =
      SymmetricEigen<Eigen::Matrix4d>(axis.covariance);
  if (!axis.covariance.allFinite() || eig.eigenvalues().minCoeff() < 0.0 ||
      eig.eigenvalues().maxCoeff() <= 0.0) {
    out->axis_message =
        "the axis covariance is not positive semi-definite and non-zero: "
        "the covariance stays conditional on the axis offset";
    return;
  }
  const std::vector<double>& sigmas =
      range_sigmas_m.empty() ? out->lidar.range_sigmas_m : range_sigmas_m;
  if (out->wall_returns.size() != out->problem.walls.size()) {
    out->axis_message =
        "the walls' refit returns are not recorded: the covariance stays "
        "conditional on the axis offset";
    return;
  }
  // Each wall's refit returns, evenly thinned to at most 20000.
  constexpr size_t kMaxWallPoints = 20000;
  std::vector<std::vector<int>> wall_points;
  for (const std::vector<int>& returns : out->wall_returns) {
    const size_t step = std::max<size_t>(1, returns.size() / kMaxWallPoints);
    std::vector<int> kept;
    for (size_t k = 0; k < returns.size(); k += step) {
      kept.push_back(returns[k]);
    }
    wall_points.push_back(std::move(kept));
  }
  ExtrinsicCalibrationOptions quick = options.solver;
  quick.compute_covariance = false;
  const Rigid3d& estimate = out->result.left_from_cloud;
  Eigen::Matrix<double, 6, 6> share = Eigen::Matrix<double, 6, 6>::Zero();
  for (int k = 0; k < kNumAxisParams; ++k) {
    const double lambda = eig.eigenvalues()(k);
    if (lambda <= 0.0) continue;
    const Eigen::Vector4d step = std::sqrt(lambda) * eig.eigenvectors().col(k);
    Rigid3d moved_estimate[2];
    for (int side = 0; side < 2; ++side) {
      std::array<double, kNumAxisParams> params = axis.params;
      for (int j = 0; j < kNumAxisParams; ++j) {
        params[j] += (side == 0 ? 1.0 : -1.0) * step(j);
      }
      ExtrinsicProblem problem = ProblemUnderAxis(
          *out, axis, ServoFromLidarFromAxisParams(params, axis.gauge), sigmas,
          wall_points);
      problem.left_from_cloud_initial = estimate;
      const ExtrinsicCalibrationResult r =
          CalibrateExtrinsic(problem, options.config, quick);
      if (!r.summary.usable) {
        out->axis_steps.setZero();
        out->axis_response.setZero();
        out->axis_message =
            "a re-solve under the axis offset moved by one "
            "sigma failed (" +
            r.summary.message +
            "): the covariance stays conditional on the axis";
        return;
      }
      moved_estimate[side] = r.left_from_cloud;
    }
    const Eigen::Matrix<double, 6, 1> j =
        0.5 * LeftTangentError(moved_estimate[0], moved_estimate[1]);
    share += j * j.transpose();
    out->axis_steps.col(k) = step;
    out->axis_response.col(k) = j;
  }
  out->axis_covariance = share;
  report.covariance.block<6, 6>(i0, i0) += share;
  out->axis_propagated = true;
  out->axis_message = "ok";
}

std::string StereoNotCarriedMessage(const std::string& why) {
  return why + ": the covariance is conditional on the stereo pair";
}

bool StereoCalibrationCovariance(const CovarianceReport& report,
                                 Eigen::MatrixXd* covariance,
                                 std::string* why) {
  if (!report.ok) {
    *why = "the stereo uncertainty is not ok: " + report.message;
    return false;
  }
  const std::vector<std::string> names = PlaneRigSensitivity::Names();
  std::vector<int> index(names.size(), -1);
  int found = 0;
  for (size_t k = 0; k < names.size(); ++k) {
    index[k] = report.IndexOf(names[k]);
    found += index[k] >= 0;
  }
  if (found == 0) {
    *why = "the stereo uncertainty names none of left_fx .. right_from_left_tz";
    return false;
  }
  covariance->setZero(kStereoCalibrationSize, kStereoCalibrationSize);
  for (int a = 0; a < kStereoCalibrationSize; ++a) {
    for (int b = 0; b < kStereoCalibrationSize; ++b) {
      if (index[a] >= 0 && index[b] >= 0) {
        (*covariance)(a, b) = report.covariance(index[a], index[b]);
      }
    }
  }
  if (!covariance->allFinite()) {
    *why = "the stereo covariance is not finite";
    return false;
  }
  return true;
}

namespace {

// The problem under the stereo pair moved by q: the rig, and each camera
// plane moved by its sensitivity (G q in its angles and offset; the plane
// passes through centroid - s n after the move, see
// PlaneSensitivityToStereoCalibration).
ExtrinsicProblem ProblemUnderStereo(
    const ExtrinsicProblem& base,
    const std::vector<PlaneRigSensitivity>& sensitivities,
    const Eigen::Matrix<double, kStereoCalibrationSize, 1>& q) {
  ExtrinsicProblem problem = base;
  problem.stereo = PerturbedStereoRig(base.stereo, q);
  for (size_t k = 0; k < problem.camera_planes.size(); ++k) {
    ExtrinsicCameraPlane& cp = problem.camera_planes[k];
    const Eigen::Vector3d move = sensitivities[k].jacobian * q;
    Eigen::Vector3d t1, t2;
    PlaneTangentBasis(cp.normal_in_left, &t1, &t2);
    cp.normal_in_left =
        (cp.normal_in_left + move(0) * t1 + move(1) * t2).normalized();
    cp.centroid_in_left -= move(2) * cp.normal_in_left;
  }
  return problem;
}

}  // namespace

void CarryStereoUncertainty(const Eigen::MatrixXd& stereo_covariance,
                            const ExtrinsicPipelineOptions& options,
                            ExtrinsicPipelineResult* out) {
  out->stereo_propagated = false;
  out->stereo_covariance.setZero();
  out->stereo_steps.resize(kStereoCalibrationSize, 0);
  out->stereo_response.resize(6, 0);
  CovarianceReport& report = out->result.summary.covariance;
  const int i0 = report.IndexOf("left_from_cloud_rx");
  if (!out->result.summary.usable || !report.ok || i0 < 0) {
    out->stereo_message = "the extrinsic has no covariance to add to";
    return;
  }
  // (stereo_steps and stereo_response are filled only on success.)
  const auto conditional = [&](const std::string& why) {
    out->stereo_message = StereoNotCarriedMessage(why);
  };
  if (stereo_covariance.rows() != kStereoCalibrationSize ||
      stereo_covariance.cols() != kStereoCalibrationSize ||
      !stereo_covariance.allFinite()) {
    conditional("the stereo covariance is not a finite 24 x 24 matrix");
    return;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig =
      SymmetricEigen<Eigen::MatrixXd>(
          0.5 * (stereo_covariance + stereo_covariance.transpose()));
  const double largest = eig.eigenvalues().maxCoeff();
  if (!(largest > 0.0) || eig.eigenvalues().minCoeff() < -1e-9 * largest) {
    conditional("the stereo covariance is not positive semi-definite");
    return;
  }
  // Each camera plane's response to the calibration (its support pixels'
  // matches held).
  std::vector<PlaneRigSensitivity> sensitivities;
  for (const ExtrinsicCameraPlane& cp : out->problem.camera_planes) {
    sensitivities.push_back(PlaneSensitivityToStereoCalibration(
        out->problem.stereo, out->camera_planes[cp.wall]));
    if (!sensitivities.back().ok) {
      conditional("wall " + std::to_string(cp.wall) +
                  "'s sensitivity to the stereo calibration: " +
                  sensitivities.back().message);
      return;
    }
  }
  ExtrinsicCalibrationOptions quick = options.solver;
  quick.compute_covariance = false;
  const Rigid3d& estimate = out->result.left_from_cloud;
  Eigen::Matrix<double, 6, 6> share = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<Eigen::Matrix<double, kStereoCalibrationSize, 1>> steps;
  std::vector<Eigen::Matrix<double, 6, 1>> responses;
  for (int k = 0; k < kStereoCalibrationSize; ++k) {
    const double lambda = eig.eigenvalues()(k);
    if (lambda <= 1e-12 * largest) continue;
    const Eigen::Matrix<double, kStereoCalibrationSize, 1> step =
        std::sqrt(lambda) * eig.eigenvectors().col(k);
    Rigid3d moved[2];
    for (int side = 0; side < 2; ++side) {
      ExtrinsicProblem problem = ProblemUnderStereo(
          out->problem, sensitivities, side == 0 ? step : (-step).eval());
      problem.left_from_cloud_initial = estimate;
      const ExtrinsicCalibrationResult r =
          CalibrateExtrinsic(problem, options.config, quick);
      if (!r.summary.usable) {
        conditional(
            "a re-solve under the stereo pair moved by one sigma "
            "failed (" +
            r.summary.message + ")");
        return;
      }
      moved[side] = r.left_from_cloud;
    }
    const Eigen::Matrix<double, 6, 1> j =
        0.5 * LeftTangentError(moved[0], moved[1]);
    share += j * j.transpose();
    steps.push_back(step);
    responses.push_back(j);
  }
  out->stereo_steps.resize(kStereoCalibrationSize,
                           static_cast<int>(steps.size()));
  out->stereo_response.resize(6, static_cast<int>(steps.size()));
  for (size_t k = 0; k < steps.size(); ++k) {
    out->stereo_steps.col(static_cast<int>(k)) = steps[k];
    out->stereo_response.col(static_cast<int>(k)) = responses[k];
  }
  out->stereo_covariance = share;
  report.covariance.block<6, 6>(i0, i0) += share;
  out->stereo_propagated = true;
  out->stereo_message = "ok";
}

}  // namespace mmcal
