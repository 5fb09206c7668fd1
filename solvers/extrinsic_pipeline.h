// The lidar-camera extrinsic from the measurements to the estimate
// (docs/extrinsic-calibration.md):
// the balls found in the lidar cloud and in both images, matched without
// hand labels, Horn's closed form, the room corner's walls measured by both
// sensors, and the Ceres problem of solvers/extrinsic_calibration.h, with the
// comparison stages (Horn only, balls only) beside the full estimate.
//
//   cloud (cloud frame, m) --FindLidarSpheres--> ball centres + covariance,
//                                                the walls they rest on
//   left, right images --DetectSpheres, MatchStereoSpheres--> ball centres'
//                                                image points, triangulated
//                                                centres (left frame)
//   MatchSpheres(lidar centres, camera centres, tape) --> pairs, ball ids
//   Horn(pairs) --> left_from_cloud initial
//   MeasureStereoPlanes(walls through the initial) --> camera planes
//   CalibrateExtrinsic(balls, walls, tapes, camera planes)
//
// Frames: `cloud` (the lidar cloud, built under the calibrated axis model),
// `left` and `right` (the calibrated stereo pair, held fixed). Units: metres,
// pixels, radians.
//
// Expected failures (fewer than 3 balls, sets that cannot be matched,
// collinear balls, a solve that does not converge) come back as ok = false
// with the stage and the reason; nothing CHECK-fails on data.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calib/camera/stereo_planes.h"
#include "calib/camera/stereo_rig.h"
#include "calib/spheres/sphere_image.h"
#include "calib/spheres/sphere_matching.h"
#include "solvers/extrinsic_calibration.h"
#include "solvers/extrinsic_report.h"
#include "solvers/sphere_fit.h"

namespace mmcal {

struct ExtrinsicPipelineOptions {
  double ball_radius_m = 0.02;  // known radius of every ball
  LidarSphereFinderOptions lidar = LidarSphereFinderOptions::BallsOnWalls();
  SphereImageOptions image;  // radius_m is set from ball_radius_m
  StereoSphereOptions stereo_match;
  SphereMatchingOptions matching;
  // Walls: a lidar wall carrying at least this many matched balls is used
  // for the ball-on-wall residuals and measured by stereo.
  int min_balls_per_wall = 2;
  // The lidar walls are refitted without the points within this many ball
  // radii of a ball, rejecting beyond wall_reject_k_sigma.
  double wall_ball_exclusion_radii = 3.0;
  double wall_reject_k_sigma = 3.0;
  // Model error of a lidar wall refit, added in quadrature to its
  // covariance (each normal angle, and the offset at its centroid): what
  // the cloud's geometry leaves beyond the range noise (the axis
  // calibration's error warps the cloud; a residual pull of the offset
  // towards the sensor). Measured over 30 seeds of the lab against the true
  // walls: errors of 0.0022-0.0028 deg RMS per angle and 0.06 mm in offset
  // against noise-only sigmas of 0.0009-0.0016 deg and 0.015 mm
  // (docs/extrinsic-calibration.md).
  double wall_angle_floor_sigma_rad = 0.0022 * M_PI / 180.0;
  double wall_offset_floor_sigma_m = 0.00006;
  bool measure_camera_planes = true;
  StereoPlanesOptions planes;
  // The stereo planes' covariance is multiplied by this (a variance
  // factor): their photometric covariance is 15-20 % optimistic in sigma
  // (docs/stereo-planes.md) and 1.4-1.6 times in variance against the true
  // walls over 30 seeds of the lab (docs/extrinsic-calibration.md).
  double camera_plane_variance_factor = 1.5;
  double plane_band_m = 0.10;         // stereo points within this of the prior
  double ball_exclusion_radii = 2.0;  // image discs of this many radii
                                      // around the balls are not wall
  ExtrinsicCalibrationConfig config;
  ExtrinsicCalibrationOptions solver;
  bool balls_only_stage = true;  // also solve without walls, tapes, planes

  // Orange and white ping-pong balls of the given radius in a Hokuyo cloud
  // and 8-bit colour images.
  static ExtrinsicPipelineOptions PingPongBalls(double radius_m = 0.02);
  bool Check(std::string* why) const;
};

// Which measurement of each sensor a problem ball came from.
struct ExtrinsicBallSource {
  int lidar = -1;    // index into lidar.spheres
  int left = -1;     // index into left.detections
  int right = -1;    // index into right.detections (-1: none)
  int stereo = -1;   // index into stereo.matches
  int ball_id = -1;  // tape id (-1: not labelled)
};

struct ExtrinsicPipelineResult {
  bool ok = false;
  std::string stage;    // where it stopped: "lidar", "images", "matching",
                        // "horn", "solve" (empty when ok)
  std::string message;  // "ok" or why not
  LidarSphereResult lidar;
  SphereDetectionResult left, right;
  StereoSphereResult stereo;
  SphereMatchingResult matching;
  std::vector<ExtrinsicBallSource> sources;  // parallel to problem.balls
  // One per problem wall, as measured (without
  // camera_plane_variance_factor; problem.camera_planes carry it).
  std::vector<PlaneMeasurement> camera_planes;
  // The lidar's refit of each problem wall (cloud frame, despite the
  // field names of PlaneMeasurement), with its covariance (the wall floors
  // of the options included).
  std::vector<PlaneMeasurement> lidar_walls;
  ExtrinsicProblem problem;
  ExtrinsicStages stages;
  ExtrinsicCalibrationResult result;
  // Wall times (s).
  double lidar_time_s = 0.0, image_time_s = 0.0, planes_time_s = 0.0,
         solve_time_s = 0.0;
};

// The image side of the pipeline: the balls detected in both images and
// matched left to right. It depends only on the images, the rig and the
// image options, so the chain detects once and gives the same detections
// to the full pipeline and to the paper-mode alignment.
struct ImageBalls {
  SphereDetectionResult left, right;
  StereoSphereResult stereo;
  double time_s = 0.0;  // wall time of the detection and the stereo match
};

ImageBalls DetectImageBalls(const cv::Mat& left_image,
                            const cv::Mat& right_image, const StereoRig& rig,
                            const ExtrinsicPipelineOptions& options);

// The steps up to Horn's closed form only: the balls in the cloud, the
// given image balls, the unlabelled matching and Horn (the paper-mode
// comparison). ok means Horn succeeded: stages.horn holds left_from_cloud;
// problem, walls and result are left empty.
ExtrinsicPipelineResult MatchAndAlign(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const ImageBalls& image,
    const BallTape* tape, const ExtrinsicPipelineOptions& options);

// Runs the pipeline on image balls detected before (DetectImageBalls on the
// same images, rig and options). `range_sigmas_m` is empty (the lidar
// options' noise model) or one per point. `tape` may be null (no tape
// measurements; the balls are then not labelled). The images must be of the
// rig's sizes (callers check user input first; CHECK otherwise).
ExtrinsicPipelineResult RunExtrinsicPipeline(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const ImageBalls& image,
    const cv::Mat& left_image, const cv::Mat& right_image, const StereoRig& rig,
    const BallTape* tape, const ExtrinsicPipelineOptions& options);

// The same, detecting the image balls first.
ExtrinsicPipelineResult RunExtrinsicPipeline(
    const std::vector<Eigen::Vector3d>& points_in_cloud,
    const std::vector<double>& range_sigmas_m, const cv::Mat& left_image,
    const cv::Mat& right_image, const StereoRig& rig, const BallTape* tape,
    const ExtrinsicPipelineOptions& options);

}  // namespace mmcal
