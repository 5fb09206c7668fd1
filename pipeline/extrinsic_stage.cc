// The extrinsic stage (pipeline/extrinsic_stage.h):
// every input is read and checked before the detection, and the outputs are
// rendered in full before the first file is written.
#include "pipeline/extrinsic_stage.h"

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"
#include "calib/core/text.h"
#include "calib/io/ros_export.h"
#include "datasets/dataset_io.h"
#include "pipeline/image_file.h"
#include "pipeline/lidar_stage.h"
#include "solvers/axis_report.h"
#include "solvers/extrinsic_report.h"
#include "solvers/image_pair_check.h"
#include "solvers/stereo_report.h"

namespace mmcal {
namespace {

// The ROS forms of the job's calibrations (calib/io/ros_export.h) for
// `ros_dir`: the stereo file's right_from_left, the axis file's mount (the
// identity without one: the cloud was then built with the scanner on the
// axis, paper mode) and the estimate.
std::vector<std::pair<std::string, std::string>> RosFilesOf(
    const ExtrinsicJobOptions& o, const StereoRig& rig,
    const std::optional<AxisCalibrationFile>& axis,
    const Rigid3d& left_from_cloud, const std::string& ros_dir) {
  RosRigTransforms t;
  t.right_from_left = rig.right_from_left;
  t.right_from_left_source = o.stereo;
  t.servo_from_lidar = axis ? axis->servo_from_lidar : Rigid3d();
  t.servo_from_lidar_source =
      axis ? o.axis : "no axis calibration: the identity, paper mode";
  t.left_from_cloud = left_from_cloud;
  t.left_from_cloud_source = o.out;
  return RosExportFiles(t, ros_dir);
}

}  // namespace

std::string FormatPipeline(const ExtrinsicPipelineResult& r) {
  std::ostringstream s;
  s << "lidar: " << r.lidar.spheres.size() << " balls ("
    << r.lidar.num_candidates << " candidates) in " << r.lidar_time_s
    << " s; images: " << r.left.detections.size() << " left, "
    << r.right.detections.size() << " right, " << r.stereo.matches.size()
    << " stereo matches in " << r.image_time_s << " s\n";
  s << "matching: " << r.matching.pairs.size() << " pairs"
    << (r.matching.labelled ? ", labelled by the tape" : ", not labelled")
    << ", Horn alignment RMS " << MillimetreText(r.stages.horn_rms_m, 1)
    << " mm\n";
  s << "walls: " << r.problem.walls.size() << " lidar walls carrying balls, "
    << r.problem.camera_planes.size() << " measured by stereo ("
    << r.planes_time_s << " s)\n";
  for (const PlaneMeasurement& m : r.camera_planes) {
    s << "  " << m.name << ": " << (m.ok ? "ok" : m.message);
    if (m.ok) {
      s << ", " << m.num_inliers << " points, normal 1-sigma "
        << m.angle_sigma_rad * 180 / M_PI << " deg, offset 1-sigma "
        << MillimetreText(m.offset_sigma_m, 1) << " mm";
    }
    s << "\n";
  }
  if (!r.result.balls_in_cloud.empty()) {
    s << "  ball            lidar centre - estimate (mm)   left px   right "
         "px\n";
    for (size_t b = 0; b < r.problem.balls.size(); ++b) {
      const ExtrinsicBall& ball = r.problem.balls[b];
      const Eigen::Vector3d d =
          ball.centre_in_cloud - r.result.balls_in_cloud[b];
      char line[160];
      std::snprintf(line, sizeof(line),
                    "  %-14s  %+6.1f %+6.1f %+6.1f (|%.1f|)   %6.2f   %6.2f\n",
                    ball.name.c_str(), 1e3 * d.x(), 1e3 * d.y(), 1e3 * d.z(),
                    1e3 * d.norm(), ball.centre_left_sigma_px,
                    ball.centre_right_px ? ball.centre_right_sigma_px : 0.0);
      s << line;
    }
  }
  if (r.ok) s << FormatUncertaintyShares(r);
  return s.str();
}

namespace {

// One line: `what`'s share of the extrinsic's 1-sigma, or why not carried.
std::string FormatShare(const char* what, bool carried,
                        const std::string& message,
                        const Eigen::Matrix<double, 6, 6>& share) {
  if (!carried) {
    return std::string(what) + "'s uncertainty: not carried (" + message +
           ")\n";
  }
  const Eigen::Matrix<double, 6, 1> sigma = share.diagonal().cwiseSqrt();
  char line[200];
  std::snprintf(line, sizeof(line),
                "%s's share of the extrinsic's 1-sigma (included in it): "
                "rotation (%.4f %.4f %.4f) deg, translation (%.2f %.2f %.2f) "
                "mm\n",
                what, sigma(0) * 180 / M_PI, sigma(1) * 180 / M_PI,
                sigma(2) * 180 / M_PI, 1e3 * sigma(3), 1e3 * sigma(4),
                1e3 * sigma(5));
  return line;
}

}  // namespace

std::string FormatUncertaintyShares(const ExtrinsicPipelineResult& r) {
  return FormatShare("axis offset", r.axis_propagated, r.axis_message,
                     r.axis_covariance) +
         FormatShare("stereo pair", r.stereo_propagated, r.stereo_message,
                     r.stereo_covariance);
}

namespace {

// The image with the ball detections and the lidar's ball points projected
// through left_from_cloud (and right_from_left for the right image).
std::string OverlayPng(const cv::Mat& image, const CameraIntrinsics& camera,
                       const SphereDetectionResult& detections,
                       const Rigid3d& cam_from_cloud,
                       const std::vector<ExtrinsicBall>& balls) {
  std::vector<Eigen::Vector2d> lidar_px;
  for (const ExtrinsicBall& ball : balls) {
    for (const Eigen::Vector3d& p : ball.points_in_cloud) {
      const std::optional<Eigen::Vector2d> uv =
          camera.Project(cam_from_cloud * p);
      if (uv) lidar_px.push_back(*uv);
    }
  }
  cv::Mat canvas = image.clone();
  DrawSphereDetections(&canvas, camera, detections.detections, lidar_px);
  std::vector<uchar> png;
  cv::imencode(".png", canvas, png);
  return std::string(png.begin(), png.end());
}

}  // namespace

ExtrinsicPipelineOptions ResolvePipelineOptions(
    const ExtrinsicStageOptions& options) {
  ExtrinsicPipelineOptions pipeline = options.pipeline;
  pipeline.ball_radius_m = options.ball_radius_m;
  pipeline.lidar =
      LidarSphereFinderOptions::BallsOnWalls(options.ball_radius_m);
  pipeline.image.radius_m = options.ball_radius_m;
  std::string why;
  if (!pipeline.Check(&why)) throw InputError("options: " + why);
  return pipeline;
}

void CloudPointsAndSigmas(const LidarCloud& cloud,
                          std::vector<Eigen::Vector3d>* points_in_cloud,
                          std::vector<double>* range_sigmas_m) {
  *points_in_cloud = cloud.Positions();
  *range_sigmas_m = cloud.RangeSigmas();
}

ExtrinsicPipelineResult RunExtrinsicStage(
    const LidarCloud& cloud, const ImageBalls& image, const cv::Mat& left,
    const cv::Mat& right, const StereoRig& rig, const BallTape& tape,
    const ExtrinsicPipelineOptions& options, const CloudAxis* axis,
    const CovarianceReport* stereo) {
  std::vector<Eigen::Vector3d> points;
  std::vector<double> sigmas;
  CloudPointsAndSigmas(cloud, &points, &sigmas);
  Eigen::MatrixXd stereo_covariance;
  std::string why;
  const bool carry_stereo =
      stereo != nullptr &&
      StereoCalibrationCovariance(*stereo, &stereo_covariance, &why);
  ExtrinsicPipelineResult r = RunExtrinsicPipeline(
      points, sigmas, image, left, right, rig, &tape, options, axis,
      carry_stereo ? &stereo_covariance : nullptr);
  if (stereo != nullptr && !carry_stereo) {
    r.stereo_message = StereoNotCarriedMessage(why);
  }
  return r;
}

CloudAxis CloudAxisOf(const LidarCloud& cloud,
                      const std::array<double, kNumAxisParams>& params,
                      const AxisGauge& gauge,
                      const Eigen::Matrix4d& covariance) {
  CloudAxis axis;
  axis.params = params;
  axis.gauge = gauge;
  axis.covariance = covariance;
  axis.returns.reserve(cloud.points.size());
  for (const CloudPoint& p : cloud.points) {
    axis.returns.push_back({p.range_m, p.alpha_rad, p.beta_rad});
  }
  return axis;
}

std::optional<CloudAxis> CloudAxisOf(const LidarCloud& cloud,
                                     const AxisCalibrationResult& axis) {
  Eigen::MatrixXd covariance;
  std::string why_not;
  if (!axis.summary.covariance.SubCovariance(
          std::vector<std::string>(kAxisParamNames,
                                   kAxisParamNames + kNumAxisParams),
          &covariance, &why_not)) {
    return std::nullopt;
  }
  return CloudAxisOf(cloud, axis.params, axis.gauge, covariance);
}

ExtrinsicCalibrationResult HornOnlyResult(const Rigid3d& horn_left_from_cloud) {
  ExtrinsicCalibrationResult horn;
  horn.left_from_cloud = horn_left_from_cloud;
  horn.summary.usable = true;
  horn.summary.covariance = CovarianceReport();
  horn.summary.covariance.message =
      "Horn's closed form on the ball centres: no covariance";
  horn.summary.message = "Horn's closed form only (paper-mode comparison)";
  return horn;
}

std::vector<std::pair<std::string, std::string>> ExtrinsicFiles(
    const ExtrinsicPipelineResult& r, const cv::Mat& left, const cv::Mat& right,
    const StereoRig& rig, const ExtrinsicInputs& inputs, const std::string& out,
    const std::string& overlay_dir, const std::string& horn_out) {
  namespace fs = std::filesystem;
  const Rigid3d right_from_cloud =
      rig.right_from_left * r.result.left_from_cloud;
  std::vector<std::pair<std::string, std::string>> files = {
      {out, ExtrinsicCalibrationYaml(r.result, r.stages, inputs, r,
                                     ExtrinsicMeasured::kBallsAndWalls)},
      {(fs::path(overlay_dir) / "left.png").string(),
       OverlayPng(left, rig.left, r.left, r.result.left_from_cloud,
                  r.problem.balls)},
      {(fs::path(overlay_dir) / "right.png").string(),
       OverlayPng(right, rig.right, r.right, right_from_cloud,
                  r.problem.balls)}};
  if (!horn_out.empty()) {
    files.push_back({horn_out, ExtrinsicCalibrationYaml(
                                   HornOnlyResult(r.stages.horn), r.stages,
                                   inputs, r, ExtrinsicMeasured::kBalls)});
  }
  return files;
}

std::string ScenePairDegeneracy(const cv::Mat& left,
                                const std::string& left_path,
                                const cv::Mat& right,
                                const std::string& right_path) {
  const ImagePairDifference d = CompareImagePair(left, right);
  if (!d.nearly_identical) return "";
  return "degenerate scene pair: " + left_path + " and " + right_path +
         " are one view imaged twice (" + DescribeImagePairDifference(d) +
         "): without parallax nothing in them can be triangulated";
}

int RunExtrinsicJob(const ExtrinsicJobOptions& options,
                    ExtrinsicPipelineResult* result_out) {
  namespace fs = std::filesystem;
  try {
    if (options.out.empty()) {
      throw InputError("--out: expected the extrinsic.yaml file to write");
    }
    if (options.stereo.empty()) {
      throw InputError(
          "--stereo: expected the stereo.yaml of "
          "`mmcal calibrate-stereo`");
    }
    // Every output path checked before any work.
    const std::string overlay_dir =
        options.overlay_dir.empty()
            ? (fs::path(options.out).parent_path() / "extrinsic_overlays")
                  .string()
            : options.overlay_dir;
    const std::string ros_dir =
        (fs::path(options.out).parent_path() / "ros").string();
    RequireOutputFilePath(options.out);
    RequireOutputDirectoryPath(overlay_dir);
    RequireOutputDirectoryPath(ros_dir);
    if (!options.horn_out.empty()) RequireOutputFilePath(options.horn_out);
    const SteadyTime start = Now();
    const Dataset dataset = ReadDatasetLayout(options.dataset);
    const StereoRig rig = ReadStereoRigFile(options.stereo);
    std::string no_stereo_uncertainty;
    const std::optional<CovarianceReport> stereo_uncertainty =
        ReadStereoUncertainty(options.stereo, &no_stereo_uncertainty);
    const cv::Mat left = ReadColourImage(dataset.scene_left_image);
    const cv::Mat right = ReadColourImage(dataset.scene_right_image);
    RequireSceneImageSizes(left, dataset.scene_left_image, right,
                           dataset.scene_right_image, rig, options.stereo);
    CloudOptions cloud_options;
    std::optional<AxisCalibrationFile> axis_file;
    if (options.axis.empty()) {
      cloud_options.paper_mode = true;
      std::cerr << "mmcal: no --axis: the cloud is built in paper mode (the "
                   "scanner on the servo axis)\n";
    } else {
      axis_file = ReadAxisCalibrationYaml(options.axis);
      cloud_options.servo_from_lidar = axis_file->servo_from_lidar;
    }
    const BallTape tape = ReadBallDistances(dataset.ball_distances_file);
    const Sweep sweep = ReadSweep(dataset.sweep_file);
    const LidarCloud cloud =
        BuildLidarCloud(sweep, cloud_options, dataset.sweep_file);
    if (options.stage.progress) {
      std::cerr << "cloud: " << DescribeCloud(cloud) << "\n"
                << "finding the balls in the cloud and the images, matching, "
                   "Horn, walls, solve\n";
    }
    const ExtrinsicPipelineOptions pipeline =
        ResolvePipelineOptions(options.stage);
    // Every input read and checked: now the data itself.
    const std::string degenerate = ScenePairDegeneracy(
        left, dataset.scene_left_image, right, dataset.scene_right_image);
    if (!degenerate.empty()) {
      std::cerr << "mmcal: " << degenerate << "\nmmcal: no output written\n";
      return 3;
    }
    const ImageBalls image = DetectImageBalls(left, right, rig, pipeline);
    std::optional<CloudAxis> axis;
    if (axis_file) {
      axis = CloudAxisOf(cloud, axis_file->params, axis_file->gauge,
                         axis_file->covariance);
    }
    ExtrinsicPipelineResult r = RunExtrinsicStage(
        cloud, image, left, right, rig, tape, pipeline, axis ? &*axis : nullptr,
        stereo_uncertainty ? &*stereo_uncertainty : nullptr);
    if (!stereo_uncertainty) {
      r.stereo_message = StereoNotCarriedMessage(options.stereo + ": " +
                                                 no_stereo_uncertainty);
    }
    std::cout << FormatPipeline(r);
    if (!r.ok) {
      std::cerr << "mmcal: extrinsic calibration failed at the " << r.stage
                << " stage: " << r.message << "\nmmcal: no output written\n";
      if (result_out) *result_out = std::move(r);
      return 3;
    }
    std::cout << FormatExtrinsicReport(r.result, r.stages);
    auto files = ExtrinsicFiles(r, left, right, rig,
                                {options.dataset, options.stereo, options.axis},
                                options.out, overlay_dir, options.horn_out);
    for (auto& file : RosFilesOf(options, rig, axis_file,
                                 r.result.left_from_cloud, ros_dir)) {
      files.push_back(std::move(file));
    }
    EnsureParentDirectory(options.out);
    if (!options.horn_out.empty()) EnsureParentDirectory(options.horn_out);
    EnsureDirectory(overlay_dir);
    EnsureDirectory(ros_dir);
    WriteFilesAtomically(files);
    char seconds[32];
    std::snprintf(seconds, sizeof(seconds), "%.1f", SecondsSince(start));
    std::cout << "\nwrote " << options.out << ", " << overlay_dir
              << "/{left.png, right.png} and " << ros_dir
              << "/{static_transforms.sh, rig.urdf} in " << seconds << " s\n";
    if (result_out) *result_out = std::move(r);
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace mmcal
