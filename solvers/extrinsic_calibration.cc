// The lidar-camera extrinsic (solvers/extrinsic_calibration.h).

#include "solvers/extrinsic_calibration.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <ceres/ceres.h>
#include <glog/logging.h>

#include "calib/camera_model.h"
#include "calib/eigen_solvers.h"
#include "residuals/ball_constraints.h"
#include "residuals/plane_correspondence.h"
#include "residuals/sphere_centre_projection.h"
#include "residuals/sphere_point.h"
#include "solvers/solver_common.h"

namespace mmcal {
namespace {

using Model = BrownConradyModel;

// The spread of a point set: the two largest standard deviations of its
// principal axes, metres.
Eigen::Vector2d LargestSpreads(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - mean) * (p - mean).transpose();
  scatter /= static_cast<double>(points.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig =
      SymmetricEigen<Eigen::Matrix3d>(scatter);
  const Eigen::Vector3d values = eig.eigenvalues().cwiseMax(0.0);  // ascending
  return {std::sqrt(values[2]), std::sqrt(values[1])};
}

// Balls usable for the extrinsic: a lidar centre and at least one image.
bool HasImage(const ExtrinsicBall& ball) {
  return ball.centre_left_px.has_value() || ball.centre_right_px.has_value();
}

double Rms(double sum_sq, int count) {
  return count > 0 ? std::sqrt(sum_sq / count) : 0.0;
}

}  // namespace

bool ExtrinsicCalibrationConfig::Check(std::string* why) const {
  (void)why;
  return true;
}

bool ExtrinsicCalibrationOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!IsKnownLoss(loss)) {
    s << "loss must be trivial, huber or cauchy, got '" << loss << "'";
  } else if (!(loss_scale > 0)) {
    s << "loss_scale must be positive";
  } else if (!(wall_contact_tolerance_m > 0) || !(wall_sigma_m > 0)) {
    s << "wall_contact_tolerance_m and wall_sigma_m must be positive";
  } else if (max_iterations < 1 || num_threads < 1) {
    s << "max_iterations >= 1 and num_threads >= 1";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

std::vector<int> AssignBallsToWalls(const std::vector<ExtrinsicBall>& balls,
                                    const std::vector<ExtrinsicWall>& walls,
                                    double radius_m, double tolerance_m) {
  std::vector<int> assignment(balls.size(), -1);
  for (size_t j = 0; j < balls.size(); ++j) {
    double best = tolerance_m;
    for (size_t w = 0; w < walls.size(); ++w) {
      const double off =
          std::abs(walls[w].normal_in_cloud.dot(balls[j].centre_in_cloud) +
                   walls[w].offset_m - radius_m);
      if (off <= best) {
        best = off;
        assignment[j] = static_cast<int>(w);
      }
    }
  }
  return assignment;
}

ExtrinsicCalibrationResult CalibrateExtrinsic(
    const ExtrinsicProblem& input, const ExtrinsicCalibrationConfig& config,
    const ExtrinsicCalibrationOptions& options) {
  std::string why;
  CHECK(config.Check(&why)) << why;
  CHECK(options.Check(&why)) << why;
  CHECK_GT(input.ball_radius_m, 0.0);
  for (const ExtrinsicCameraPlane& plane : input.camera_planes) {
    CHECK(plane.wall >= 0 && plane.wall < static_cast<int>(input.walls.size()));
  }
  for (const TapeDistance& tape : input.tapes) {
    CHECK(tape.ball_i >= 0 &&
          tape.ball_i < static_cast<int>(input.balls.size()));
    CHECK(tape.ball_j >= 0 &&
          tape.ball_j < static_cast<int>(input.balls.size()));
    CHECK_NE(tape.ball_i, tape.ball_j);
  }

  ExtrinsicCalibrationResult result;
  result.left_from_cloud = input.left_from_cloud_initial;
  ExtrinsicCalibrationSummary& summary = result.summary;
  summary.num_balls = static_cast<int>(input.balls.size());
  for (const ExtrinsicBall& ball : input.balls) {
    result.balls_in_cloud.push_back(ball.centre_in_cloud);
  }

  // Degenerate input: the extrinsic needs >= 3 non-collinear balls seen by
  // both sensors.
  std::vector<Eigen::Vector3d> seen_by_both;
  for (const ExtrinsicBall& ball : input.balls) {
    if (HasImage(ball)) seen_by_both.push_back(ball.centre_in_cloud);
  }
  if (seen_by_both.size() < 3) {
    std::ostringstream s;
    s << "degenerate: " << seen_by_both.size()
      << " ball(s) seen by both the lidar and a camera; the extrinsic needs "
         "at least 3";
    summary.message = s.str();
    return result;
  }
  constexpr double kMinSecondSpreadM = 0.01;  // collinear below 1 cm
  const Eigen::Vector2d spreads = LargestSpreads(seen_by_both);
  if (spreads[1] < kMinSecondSpreadM) {
    std::ostringstream s;
    s << "degenerate: the balls seen by both sensors are collinear (their "
         "spread across the line is "
      << spreads[1] * 1000 << " mm, need at least " << kMinSecondSpreadM * 1000
      << " mm): the rotation about that line cannot be determined";
    summary.message = s.str();
    return result;
  }

  const auto solve_start = std::chrono::steady_clock::now();
  std::array<double, 7> left_from_cloud =
      input.left_from_cloud_initial.ToParams();
  std::vector<std::array<double, 3>> balls(input.balls.size());
  for (size_t j = 0; j < balls.size(); ++j) {
    for (int i = 0; i < 3; ++i) balls[j][i] = input.balls[j].centre_in_cloud[i];
  }
  summary.ball_wall =
      config.use_walls
          ? AssignBallsToWalls(input.balls, input.walls, input.ball_radius_m,
                               options.wall_contact_tolerance_m)
          : std::vector<int>(input.balls.size(), -1);

  // Constants of the problem, as parameter blocks held constant: the ball
  // radius and the lidar's wall planes (the residual families of
  // residuals/sphere_point.h take them as blocks).
  double radius_m = input.ball_radius_m;
  std::vector<std::array<double, 3>> wall_normals(input.walls.size());
  std::vector<double> wall_offsets(input.walls.size());
  for (size_t w = 0; w < input.walls.size(); ++w) {
    const Eigen::Vector3d n = input.walls[w].normal_in_cloud.normalized();
    wall_normals[w] = {n.x(), n.y(), n.z()};
    wall_offsets[w] =
        input.walls[w].offset_m / input.walls[w].normal_in_cloud.norm();
  }

  // Builds and solves the problem with `loss` over the current estimate; the
  // problem is kept for the covariance.
  std::unique_ptr<ceres::Problem> problem;
  int num_residuals = 0;
  ceres::Solver::Summary ceres_summary;
  auto build_and_solve = [&](const std::string& loss) {
    problem = std::make_unique<ceres::Problem>();
    num_residuals = 0;
    problem->AddParameterBlock(left_from_cloud.data(), 7, new PoseManifold);
    for (size_t j = 0; j < balls.size(); ++j) {
      problem->AddParameterBlock(balls[j].data(), 3);
    }
    problem->AddParameterBlock(&radius_m, 1);
    problem->SetParameterBlockConstant(&radius_m);
    for (size_t w = 0; w < input.walls.size(); ++w) {
      problem->AddParameterBlock(wall_normals[w].data(), 3);
      problem->SetParameterBlockConstant(wall_normals[w].data());
      problem->AddParameterBlock(&wall_offsets[w], 1);
      problem->SetParameterBlockConstant(&wall_offsets[w]);
    }
    for (size_t j = 0; j < balls.size(); ++j) {
      const ExtrinsicBall& ball = input.balls[j];
      if (ball.centre_left_px) {
        problem->AddResidualBlock(
            SphereCentreProjectionError<Model>::Create(
                input.stereo.left, Rigid3d(), *ball.centre_left_px,
                ball.centre_left_sigma_px),
            MakeLoss(loss, options.loss_scale), left_from_cloud.data(),
            balls[j].data());
        num_residuals += 2;
      }
      if (ball.centre_right_px && config.use_right_image) {
        problem->AddResidualBlock(
            SphereCentreProjectionError<Model>::Create(
                input.stereo.right, input.stereo.right_from_left,
                *ball.centre_right_px, ball.centre_right_sigma_px),
            MakeLoss(loss, options.loss_scale), left_from_cloud.data(),
            balls[j].data());
        num_residuals += 2;
      }
      if (config.lidar == LidarResiduals::kCentre) {
        problem->AddResidualBlock(
            BallCentreMeasurementError::Create(ball.centre_in_cloud,
                                               ball.centre_covariance_m2),
            MakeLoss(loss, options.loss_scale), balls[j].data());
        num_residuals += 3;
      } else {
        CHECK_EQ(ball.points_in_cloud.size(), ball.point_sigmas_m.size());
        for (size_t k = 0; k < ball.points_in_cloud.size(); ++k) {
          problem->AddResidualBlock(
              SpherePointResidual::Create(ball.points_in_cloud[k],
                                          ball.point_sigmas_m[k]),
              MakeLoss(loss, options.loss_scale), balls[j].data(), &radius_m);
          ++num_residuals;
        }
      }
      if (summary.ball_wall[j] >= 0) {
        const int w = summary.ball_wall[j];
        problem->AddResidualBlock(
            SphereOnPlanePrior::Create(options.wall_sigma_m),
            MakeLoss(loss, options.loss_scale), balls[j].data(), &radius_m,
            wall_normals[w].data(), &wall_offsets[w]);
        ++num_residuals;
      }
    }
    if (config.use_camera_planes) {
      for (const ExtrinsicCameraPlane& plane : input.camera_planes) {
        const ExtrinsicWall& wall = input.walls[plane.wall];
        problem->AddResidualBlock(
            PlaneCorrespondenceError::Create(
                wall.normal_in_cloud, wall.offset_m, plane.normal_in_left,
                plane.centroid_in_left, plane.covariance),
            MakeLoss(loss, options.loss_scale), left_from_cloud.data());
        num_residuals += 3;
      }
    }
    if (config.use_tapes) {
      for (const TapeDistance& tape : input.tapes) {
        problem->AddResidualBlock(
            TapeDistanceError::Create(tape.distance_m, tape.sigma_m),
            MakeLoss(loss, options.loss_scale), balls[tape.ball_i].data(),
            balls[tape.ball_j].data());
        ++num_residuals;
      }
    }
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_SCHUR;
    solver_options.max_num_iterations = options.max_iterations;
    solver_options.num_threads = options.num_threads;
    solver_options.minimizer_progress_to_stdout = options.verbose;
    solver_options.function_tolerance = 1e-12;
    solver_options.parameter_tolerance = 1e-12;
    solver_options.gradient_tolerance = 1e-14;
    ceres::Solve(solver_options, problem.get(), &ceres_summary);
    summary.iterations += static_cast<int>(ceres_summary.iterations.size());
  };
  if (options.loss != "trivial") build_and_solve(options.loss);
  build_and_solve("trivial");
  summary.termination =
      ceres::TerminationTypeToString(ceres_summary.termination_type);
  summary.solve_time_s = std::chrono::duration<double>(
                             std::chrono::steady_clock::now() - solve_start)
                             .count();

  result.left_from_cloud = Rigid3d::FromParams(left_from_cloud.data());
  for (size_t j = 0; j < balls.size(); ++j) {
    result.balls_in_cloud[j] =
        Eigen::Map<const Eigen::Vector3d>(balls[j].data());
  }

  // Residual statistics in each kind's unit.
  double left_sq = 0, right_sq = 0, lidar_sq = 0, wall_sq = 0, tape_sq = 0;
  int lidar_count = 0, wall_count = 0;
  for (size_t j = 0; j < balls.size(); ++j) {
    const ExtrinsicBall& ball = input.balls[j];
    const Eigen::Vector3d& centre = result.balls_in_cloud[j];
    const Eigen::Vector3d in_left = result.left_from_cloud * centre;
    if (ball.centre_left_px) {
      ++summary.num_image_points_left;
      const auto uv = input.stereo.left.Project(in_left);
      if (uv) left_sq += (*uv - *ball.centre_left_px).squaredNorm();
    }
    if (ball.centre_right_px && config.use_right_image) {
      ++summary.num_image_points_right;
      const auto uv =
          input.stereo.right.Project(input.stereo.right_from_left * in_left);
      if (uv) right_sq += (*uv - *ball.centre_right_px).squaredNorm();
    }
    if (config.lidar == LidarResiduals::kCentre) {
      lidar_sq += (centre - ball.centre_in_cloud).squaredNorm();
      ++lidar_count;
      summary.num_lidar_residuals += 3;
    } else {
      for (const Eigen::Vector3d& p : ball.points_in_cloud) {
        const double r = (p - centre).norm() - input.ball_radius_m;
        lidar_sq += r * r;
        ++lidar_count;
      }
      summary.num_lidar_residuals +=
          static_cast<int>(ball.points_in_cloud.size());
    }
    if (summary.ball_wall[j] >= 0) {
      const ExtrinsicWall& wall = input.walls[summary.ball_wall[j]];
      const double r = wall.normal_in_cloud.dot(centre) + wall.offset_m -
                       input.ball_radius_m;
      wall_sq += r * r;
      ++wall_count;
      ++summary.num_wall_contacts;
    }
  }
  if (config.use_camera_planes) {
    summary.num_plane_correspondences =
        static_cast<int>(input.camera_planes.size());
  }
  if (config.use_tapes) {
    for (const TapeDistance& tape : input.tapes) {
      TapeResidual t;
      t.ball_a = tape.ball_i;
      t.ball_b = tape.ball_j;
      t.taped_m = tape.distance_m;
      t.estimated_m = (result.balls_in_cloud[tape.ball_i] -
                       result.balls_in_cloud[tape.ball_j])
                          .norm();
      t.residual_m = t.estimated_m - t.taped_m;
      tape_sq += t.residual_m * t.residual_m;
      summary.tape_residuals.push_back(t);
    }
    summary.num_tapes = static_cast<int>(input.tapes.size());
  }
  summary.rms_image_left_px = Rms(left_sq, summary.num_image_points_left);
  summary.rms_image_right_px = Rms(right_sq, summary.num_image_points_right);
  summary.rms_lidar_m = Rms(lidar_sq, lidar_count);
  summary.rms_wall_m = Rms(wall_sq, wall_count);
  summary.rms_tape_m = Rms(tape_sq, summary.num_tapes);

  const int num_parameters = 6 + 3 * static_cast<int>(balls.size());
  summary.degrees_of_freedom = num_residuals - num_parameters;
  summary.variance_factor =
      summary.degrees_of_freedom > 0
          ? 2.0 * ceres_summary.final_cost / summary.degrees_of_freedom
          : 0.0;
  if (!ceres_summary.IsSolutionUsable()) {
    summary.message = "the solve failed: " + ceres_summary.message;
    return result;
  }
  summary.usable = true;
  summary.message = "ok";

  if (options.compute_covariance) {
    std::vector<CovarianceBlock> blocks;
    CovarianceBlock pose;
    pose.block = left_from_cloud.data();
    pose.is_pose = true;
    pose.pose_prefix = "left_from_cloud_";
    blocks.push_back(pose);
    for (size_t j = 0; j < balls.size(); ++j) {
      CovarianceBlock b;
      b.block = balls[j].data();
      for (int i = 0; i < 3; ++i) {
        b.names.push_back("ball" + std::to_string(j) + "_" + "xyz"[i]);
        b.units.push_back("m");
        b.free_indices.push_back(i);
      }
      blocks.push_back(b);
    }
    // The residuals are whitened: sigma0^2 ~ 1 when the sigmas are right.
    // Scale by it only when the residuals say the sigmas were too small.
    const double scale = std::max(1.0, summary.variance_factor);
    summary.covariance = ComputeCovarianceReport(problem.get(), blocks, scale,
                                                 options.num_threads);
    if (!summary.covariance.ok) {
      summary.usable = false;
      summary.message =
          "the extrinsic is not determined: " + summary.covariance.message;
    }
  }
  return result;
}

}  // namespace mmcal
