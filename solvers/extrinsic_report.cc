#include "solvers/extrinsic_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/input_error.h"
#include "calib/io/yaml_util.h"
#include "solvers/covariance_yaml.h"
#include "solvers/extrinsic_pipeline.h"
#include "solvers/solve_summary.h"

namespace mmcal {
namespace {

constexpr const char* kTangent =
    "left_from_cloud: rx ry rz = left full-angle rotation vector (rad) of the "
    "correction R <- Exp(r) R, tx ty tz additive (m); Ceres's half-angle "
    "quaternion tangent converted (x2); ball<j>_x..z: the centre in the cloud "
    "frame (m)";
constexpr const char* kVarianceFactorKey = "variance_factor";

// Extrinsic poses carry every rotation form (other tools' readers).
void EmitRigid(YAML::Emitter& out, const Rigid3d& b_from_a) {
  EmitPose(out, b_from_a,
           PoseKeys{/*quaternion=*/true, /*rotation_matrix=*/true});
}

constexpr const char* kPlaneTangent =
    "tangent_covariance: covariance of (a1, a2, s): the normal's angles about "
    "tangent_1 and tangent_2 (rad) and the plane's offset along the normal "
    "at the centroid (m)";

void EmitVector2(YAML::Emitter& out, const Eigen::Vector2d& v) {
  out << YAML::Flow << YAML::BeginSeq << v.x() << v.y() << YAML::EndSeq;
}

// Three rows, like a pose's rotation_matrix.
void EmitMatrix3(YAML::Emitter& out, const Eigen::Matrix3d& m) {
  out << YAML::BeginSeq;
  for (int i = 0; i < 3; ++i) EmitVector(out, m.row(i).transpose());
  out << YAML::EndSeq;
}

// A plane fit's centroid, tangent basis, covariance and inliers; `frame`
// ("cloud", "left") names the frame its vectors are in (PlaneMeasurement
// says "left" for either).
void EmitPlaneFit(YAML::Emitter& out, const PlaneMeasurement& fit,
                  const std::string& frame) {
  out << YAML::Key << "centroid_in_" + frame + "_m" << YAML::Value;
  EmitVector(out, fit.centroid_in_left);
  out << YAML::Key << "tangent_1_in_" + frame << YAML::Value;
  EmitVector(out, fit.tangent_1);
  out << YAML::Key << "tangent_2_in_" + frame << YAML::Value;
  EmitVector(out, fit.tangent_2);
  out << YAML::Key << "tangent_covariance" << YAML::Value;
  EmitMatrix3(out, fit.covariance);
  out << YAML::Key << "num_inliers" << YAML::Value << fit.num_inliers;
}

// Each problem wall as the solve used it (the lidar's refit, or the
// segmentation's plane when the refit failed) and the refit's statistics.
void EmitLidarWalls(YAML::Emitter& out, const ExtrinsicPipelineResult& r) {
  CHECK_EQ(r.lidar_walls.size(), r.problem.walls.size());
  out << YAML::Key << "lidar_walls" << YAML::Value << YAML::BeginSeq;
  for (size_t w = 0; w < r.problem.walls.size(); ++w) {
    const ExtrinsicWall& wall = r.problem.walls[w];
    const PlaneMeasurement& refit = r.lidar_walls[w];
    out << YAML::BeginMap;
    out << YAML::Key << "wall" << YAML::Value << static_cast<int>(w);
    // Balls resting on it in the solve (0: one of the room's other planes,
    // a plane correspondence only).
    const std::vector<int>& ball_wall = r.result.summary.ball_wall;
    out << YAML::Key << "balls" << YAML::Value
        << static_cast<int>(std::count(ball_wall.begin(), ball_wall.end(),
                                       static_cast<int>(w)));
    out << YAML::Key << "ok" << YAML::Value << refit.ok;
    out << YAML::Key << "message" << YAML::Value
        << (refit.ok ? std::string("ok") : refit.message);
    out << YAML::Key << "normal_in_cloud" << YAML::Value;
    EmitVector(out, wall.normal_in_cloud);
    out << YAML::Key << "offset_m" << YAML::Value << wall.offset_m;
    if (refit.ok) {
      EmitPlaneFit(out, refit, "cloud");
      out << YAML::Key << "rms_m" << YAML::Value << refit.rms_m;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
}

// Each problem wall as stereo measured it (without the pipeline's
// camera_plane_variance_factor) and, when it became a plane
// correspondence, the covariance the solve weighed that with.
void EmitCameraWalls(YAML::Emitter& out, const ExtrinsicPipelineResult& r) {
  out << YAML::Key << "camera_walls" << YAML::Value << YAML::BeginSeq;
  for (size_t w = 0; w < r.camera_planes.size(); ++w) {
    const PlaneMeasurement& m = r.camera_planes[w];
    out << YAML::BeginMap;
    out << YAML::Key << "wall" << YAML::Value << static_cast<int>(w);
    out << YAML::Key << "ok" << YAML::Value << m.ok;
    out << YAML::Key << "message" << YAML::Value << m.message;
    if (m.ok) {
      out << YAML::Key << "normal_in_left" << YAML::Value;
      EmitVector(out, m.normal_in_left);
      out << YAML::Key << "offset_m" << YAML::Value << m.offset_m;
      EmitPlaneFit(out, m, "left");
      // A photometric plane's points lie on it: its residual is the
      // images'.
      if (m.method == PlaneMethod::kPhotometric) {
        out << YAML::Key << "method" << YAML::Value << "photometric";
        out << YAML::Key << "photometric_rms_grey" << YAML::Value
            << m.photometric_rms;
        // The brightness model I_left = G I_right + bias it fitted
        // (calib/camera/stereo_planes.h, PhotometricPlaneOptions).
        out << YAML::Key << "gain" << YAML::Value << m.gain;
        out << YAML::Key << "bias_grey" << YAML::Value << m.bias;
        out << YAML::Key << "gain_field" << YAML::Value << YAML::Flow
            << m.gain_field;
        out << YAML::Key << "vignetting_ratio" << YAML::Value << YAML::Flow
            << std::vector<double>{m.vignetting_ratio.x(),
                                   m.vignetting_ratio.y()};
      } else {
        out << YAML::Key << "method" << YAML::Value << "stereo_points";
        out << YAML::Key << "rms_m" << YAML::Value << m.rms_m;
      }
    }
    for (const ExtrinsicCameraPlane& cp : r.problem.camera_planes) {
      if (cp.wall != static_cast<int>(w)) continue;
      out << YAML::Key << "correspondence_covariance" << YAML::Value;
      EmitMatrix3(out, cp.covariance);
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
}

// Each problem ball: the lidar's centre, the image centres, Horn's residual
// and, when `result` has them, the estimated centre.
void EmitBalls(YAML::Emitter& out, const ExtrinsicPipelineResult& r,
               const ExtrinsicCalibrationResult& result) {
  const std::vector<ExtrinsicBall>& balls = r.problem.balls;
  CHECK_EQ(r.sources.size(), balls.size());
  // One pair a ball, in order (BuildProblemBalls).
  const bool paired = r.matching.pairs.size() == balls.size();
  const bool estimated = result.balls_in_cloud.size() == balls.size();
  out << YAML::Key << "balls" << YAML::Value << YAML::BeginSeq;
  for (size_t j = 0; j < balls.size(); ++j) {
    const ExtrinsicBall& ball = balls[j];
    out << YAML::BeginMap;
    out << YAML::Key << "index" << YAML::Value << static_cast<int>(j);
    out << YAML::Key << "name" << YAML::Value << ball.name;
    out << YAML::Key << "ball_id" << YAML::Value << r.sources[j].ball_id;
    out << YAML::Key << "centre_in_cloud_m" << YAML::Value;
    EmitVector(out, ball.centre_in_cloud);
    out << YAML::Key << "covariance_m2" << YAML::Value;
    EmitMatrix3(out, ball.centre_covariance_m2);
    out << YAML::Key << "num_lidar_points" << YAML::Value
        << static_cast<int>(ball.points_in_cloud.size());
    if (ball.centre_left_px) {
      out << YAML::Key << "centre_left_px" << YAML::Value;
      EmitVector2(out, *ball.centre_left_px);
      out << YAML::Key << "centre_left_sigma_px" << YAML::Value
          << ball.centre_left_sigma_px;
    }
    if (ball.centre_right_px) {
      out << YAML::Key << "centre_right_px" << YAML::Value;
      EmitVector2(out, *ball.centre_right_px);
      out << YAML::Key << "centre_right_sigma_px" << YAML::Value
          << ball.centre_right_sigma_px;
    }
    if (paired) {
      out << YAML::Key << "horn_residual_m" << YAML::Value
          << r.matching.pairs[j].residual;
    }
    if (estimated) {
      out << YAML::Key << "estimated_centre_in_cloud_m" << YAML::Value;
      EmitVector(out, result.balls_in_cloud[j]);
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
}

// A share of the uncertainty block (CarryAxisUncertainty,
// CarryStereoUncertainty; solvers/extrinsic_pipeline.h): whether it was
// carried, and the 6 x 6 share in the uncertainty's tangent, row-major.
void EmitShare(YAML::Emitter& out, const char* key, bool carried,
               const std::string& message,
               const Eigen::Matrix<double, 6, 6>& share) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "carried" << YAML::Value << carried;
  out << YAML::Key << "message" << YAML::Value << message;
  if (carried) {
    out << YAML::Key << "share_covariance" << YAML::Value << YAML::Flow
        << YAML::BeginSeq;
    for (int i = 0; i < 6; ++i) {
      for (int j = 0; j < 6; ++j) out << share(i, j);
    }
    out << YAML::EndSeq;
  }
  out << YAML::EndMap;
}

void EmitUncertaintyShares(YAML::Emitter& out,
                           const ExtrinsicPipelineResult& r) {
  EmitShare(out, "axis_uncertainty", r.axis_propagated, r.axis_message,
            r.axis_covariance);
  EmitShare(out, "stereo_uncertainty", r.stereo_propagated, r.stereo_message,
            r.stereo_covariance);
}

// What `result` was computed from (docs/formats.md, "extrinsic.yaml").
void EmitMeasurements(YAML::Emitter& out, const ExtrinsicPipelineResult& r,
                      const ExtrinsicCalibrationResult& result,
                      ExtrinsicMeasured what) {
  out << YAML::Key << "measurements" << YAML::Value << YAML::BeginMap;
  if (what == ExtrinsicMeasured::kBallsAndWalls) {
    out << YAML::Key << "plane_tangent" << YAML::Value << kPlaneTangent;
    EmitLidarWalls(out, r);
    EmitCameraWalls(out, r);
    EmitUncertaintyShares(out, r);
  }
  EmitBalls(out, r, result);
  out << YAML::EndMap;
}

// The file; the measurements block when `measured` is set.
std::string ExtrinsicYaml(const ExtrinsicCalibrationResult& result,
                          const ExtrinsicStages& stages,
                          const ExtrinsicInputs& inputs,
                          const ExtrinsicPipelineResult* measured,
                          ExtrinsicMeasured what) {
  const ExtrinsicCalibrationSummary& s = result.summary;
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::Comment(
      "mmcal lidar-camera extrinsic: p_in_left = left_from_cloud * "
      "p_in_cloud (docs/formats.md)");
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kExtrinsicFormatName;
  out << YAML::Key << "format_version" << YAML::Value
      << kExtrinsicFormatVersion;
  out << YAML::Key << "left_from_cloud" << YAML::Value;
  EmitRigid(out, result.left_from_cloud);
  out << YAML::Key << "cloud_from_left" << YAML::Value;
  EmitRigid(out, Inverse(result.left_from_cloud));
  out << YAML::Key << "balls_in_cloud_m" << YAML::Value << YAML::BeginSeq;
  for (const Eigen::Vector3d& b : result.balls_in_cloud) EmitVector(out, b);
  out << YAML::EndSeq;
  out << YAML::Key << "uncertainty" << YAML::Value;
  EmitCovarianceReport(out, s.covariance, kTangent, kVarianceFactorKey,
                       s.variance_factor);

  out << YAML::Key << "solve" << YAML::Value << YAML::BeginMap;
  EmitSolveSummary(out, s);
  out << YAML::Key << "num_balls" << YAML::Value << s.num_balls;
  out << YAML::Key << "num_image_points_left" << YAML::Value
      << s.num_image_points_left;
  out << YAML::Key << "num_image_points_right" << YAML::Value
      << s.num_image_points_right;
  out << YAML::Key << "num_lidar_residuals" << YAML::Value
      << s.num_lidar_residuals;
  out << YAML::Key << "num_wall_contacts" << YAML::Value << s.num_wall_contacts;
  out << YAML::Key << "num_plane_correspondences" << YAML::Value
      << s.num_plane_correspondences;
  out << YAML::Key << "ball_wall" << YAML::Value << YAML::Flow << s.ball_wall;
  out << YAML::Key << "rms_image_left_px" << YAML::Value << s.rms_image_left_px;
  out << YAML::Key << "rms_image_right_px" << YAML::Value
      << s.rms_image_right_px;
  out << YAML::Key << "rms_lidar_m" << YAML::Value << s.rms_lidar_m;
  out << YAML::Key << "rms_wall_m" << YAML::Value << s.rms_wall_m;
  out << YAML::Key << "rms_tape_m" << YAML::Value << s.rms_tape_m;
  out << YAML::Key << "degrees_of_freedom" << YAML::Value
      << s.degrees_of_freedom;
  out << YAML::Key << "tape_residuals" << YAML::Value << YAML::BeginSeq;
  for (const TapeResidual& t : s.tape_residuals) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "balls" << YAML::Value
        << YAML::Flow << YAML::BeginSeq << t.ball_a << t.ball_b << YAML::EndSeq
        << YAML::Key << "taped_m" << YAML::Value << t.taped_m << YAML::Key
        << "estimated_m" << YAML::Value << t.estimated_m << YAML::Key
        << "residual_m" << YAML::Value << t.residual_m << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::EndMap;

  out << YAML::Key << "stages" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "horn_left_from_cloud" << YAML::Value;
  EmitRigid(out, stages.horn);
  out << YAML::Key << "horn_rms_m" << YAML::Value << stages.horn_rms_m;
  if (stages.balls_only_valid) {
    out << YAML::Key << "balls_only_left_from_cloud" << YAML::Value;
    EmitRigid(out, stages.balls_only);
  }
  out << YAML::EndMap;

  out << YAML::Key << "inputs" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "dataset" << YAML::Value << inputs.dataset;
  out << YAML::Key << "stereo" << YAML::Value << inputs.stereo;
  out << YAML::Key << "axis" << YAML::Value << inputs.axis;
  out << YAML::EndMap;
  if (measured != nullptr) EmitMeasurements(out, *measured, result, what);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace

std::string ExtrinsicCalibrationYaml(const ExtrinsicCalibrationResult& result,
                                     const ExtrinsicStages& stages,
                                     const ExtrinsicInputs& inputs) {
  return ExtrinsicYaml(result, stages, inputs, nullptr,
                       ExtrinsicMeasured::kBallsAndWalls);
}

std::string ExtrinsicCalibrationYaml(const ExtrinsicCalibrationResult& result,
                                     const ExtrinsicStages& stages,
                                     const ExtrinsicInputs& inputs,
                                     const ExtrinsicPipelineResult& measured,
                                     ExtrinsicMeasured what) {
  return ExtrinsicYaml(result, stages, inputs, &measured, what);
}

ExtrinsicFile ReadExtrinsicYaml(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "an mmcal extrinsic.yaml");
  const YamlMapReader doc(path, root, "", "an mmcal extrinsic.yaml mapping");
  const std::string format = doc.Get<std::string>("format", "a string");
  if (format != kExtrinsicFormatName) {
    throw InputError(path, "format",
                     std::string("'") + kExtrinsicFormatName + "'",
                     "'" + format + "'");
  }
  const int version = doc.Get<int>("format_version", "an integer");
  if (version != kExtrinsicFormatVersion) {
    throw InputError(path, "format_version",
                     std::to_string(kExtrinsicFormatVersion),
                     std::to_string(version));
  }
  const YamlMapReader pose(path, doc.Node("left_from_cloud"), "left_from_cloud",
                           "a pose map");
  ExtrinsicFile file;
  const std::vector<double> t =
      pose.GetDoubles("translation_m", 3, 3, "3 numbers (m)");
  file.left_from_cloud.rotation = ReadCalibrationRotation(pose);
  file.left_from_cloud.translation = Eigen::Vector3d(t[0], t[1], t[2]);
  if (!doc.Has("uncertainty")) {
    throw InputError(path, "uncertainty", "the uncertainty block", "missing");
  }
  file.covariance = ReadCovarianceReport(doc.Node("uncertainty"), path,
                                         "uncertainty", kVarianceFactorKey);
  if (doc.Has("measurements")) {
    const YamlMapReader measurements =
        doc.Map("measurements", "the measurements map");
    for (const YamlMapReader& ball : measurements.MapList(
             "balls", false, "a list of balls", "a ball map")) {
      ExtrinsicFileBall b;
      b.centre_in_cloud_m =
          ball.GetVector3("centre_in_cloud_m", "3 numbers (m)");
      const auto image_point = [&](const char* key) {
        const std::vector<double> uv =
            ball.GetDoubles(key, 2, 2, "2 numbers (px)");
        return Eigen::Vector2d(uv[0], uv[1]);
      };
      if (ball.Has("centre_left_px"))
        b.centre_left_px = image_point("centre_left_px");
      if (ball.Has("centre_right_px"))
        b.centre_right_px = image_point("centre_right_px");
      file.measured_balls.push_back(b);
    }
  }
  return file;
}

std::string FormatExtrinsicReport(const ExtrinsicCalibrationResult& result,
                                  const ExtrinsicStages& stages) {
  const ExtrinsicCalibrationSummary& s = result.summary;
  std::ostringstream o;
  char line[256];
  o << "Lidar-camera extrinsic (left_from_cloud): " << s.message << "\n";
  const Eigen::Vector3d w =
      QuaternionToRotationVector(result.left_from_cloud.rotation);
  const Eigen::Vector3d& t = result.left_from_cloud.translation;
  const CovarianceReport& cov = s.covariance;
  const char* names[6] = {"rx", "ry", "rz", "tx", "ty", "tz"};
  const double values[6] = {w.x(), w.y(), w.z(), t.x(), t.y(), t.z()};
  const Eigen::VectorXd sigma =
      cov.ok ? cov.Sigmas() : Eigen::VectorXd::Zero(cov.names.size());
  for (int k = 0; k < 6; ++k) {
    const int i = cov.IndexOf(std::string("left_from_cloud_") + names[k]);
    const bool rot = k < 3;
    const double scale = rot ? 180.0 / M_PI : 1e3;
    std::snprintf(line, sizeof(line), "  %s %12.4f +- %8.4f %s\n", names[k],
                  values[k] * scale, i >= 0 ? sigma(i) * scale : NAN,
                  rot ? "deg (rotation vector)" : "mm");
    o << line;
  }
  std::snprintf(line, sizeof(line),
                "  residual RMS: left %.3f px, right %.3f px, lidar %.2f mm, "
                "walls %.2f mm (%d balls on walls), tapes %.2f mm (%d)\n",
                s.rms_image_left_px, s.rms_image_right_px, 1e3 * s.rms_lidar_m,
                1e3 * s.rms_wall_m, s.num_wall_contacts, 1e3 * s.rms_tape_m,
                s.num_tapes);
  o << line;
  std::snprintf(line, sizeof(line),
                "  variance factor %.3f (%d dof), %d iterations, %.3f s, %s\n",
                s.variance_factor, s.degrees_of_freedom, s.iterations,
                s.solve_time_s, s.termination.c_str());
  o << line;
  double worst = 0.0;
  for (const TapeResidual& r : s.tape_residuals) {
    worst = std::max(worst, std::abs(r.residual_m));
  }
  if (!s.tape_residuals.empty()) {
    std::snprintf(line, sizeof(line),
                  "  tape residuals: largest |estimated - taped| %.2f mm\n",
                  1e3 * worst);
    o << line;
  }
  const auto compare = [&](const char* label, const Rigid3d& other) {
    const Eigen::Matrix<double, 6, 1> d =
        LeftTangentError(other, result.left_from_cloud);
    std::snprintf(line, sizeof(line), "  %-22s differs by %.4f deg, %.2f mm\n",
                  label, d.head<3>().norm() * 180.0 / M_PI,
                  1e3 * d.tail<3>().norm());
    o << line;
  };
  std::snprintf(line, sizeof(line),
                "  Horn (closed form): alignment RMS %.2f mm\n",
                1e3 * stages.horn_rms_m);
  o << line;
  compare("Horn", stages.horn);
  if (stages.balls_only_valid)
    compare("balls-only refinement", stages.balls_only);
  return o.str();
}

}  // namespace mmcal
