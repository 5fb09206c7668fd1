// mmcal calibrate-extrinsic-single: the single-camera lidar extrinsic
// (the single-camera mode of docs/single-camera-extrinsic.md,
// solvers/single_camera_extrinsic.h) from N
// scenes of one large sphere moved around, each scene one lidar cloud and
// one image of ONE camera with known intrinsics (the SphereCalib captures).
//
// Problem: camera_from_lidar (p_in_camera = R p_in_lidar + t) from the
// sphere's centre in each cloud (a sphere fit, refitted with the scenes'
// common radius) and the exact image of that centre in each image; Horn's
// closed form, then one Ceres problem (docs/single-camera-extrinsic.md).
// Optional leave-one-scene-out: solve on the others, predict the held-out
// sphere's image centre from its lidar centre.
//
// Inputs: --camera "fx,fy,cx,cy,width,height[,k1,k2,p1,p2[,k3]]" (pixel
// centres at integer coordinates, docs/conventions.md: subtract 1 from a
// MATLAB principal point), the clouds (.xyz/.ply/.pcd, metres, lidar frame)
// and the images, each a glob or a directory, paired in sorted order (digit
// runs compared as numbers: S2 before S10). Every input is read and checked
// before the first fit; the YAML and one overlay PNG per image are rendered
// in full, then written together atomically. Exit codes (docs/cli.md): 0 ok,
// 1 bad input, 2 bad flags (a bad --camera string among them), 3 fewer than
// 3 scenes or a solve that is degenerate or fails (nothing written).
// Frames: `lidar` (the clouds'), `camera` (x right, y down, z forward).
// Units: metres, radians and pixels in the file; mm and degrees in the
// printed report only.
#include <glob.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_model.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/core/atomic_file.h"
#include "calib/core/file_list.h"
#include "calib/core/input_error.h"
#include "calib/io/yaml_util.h"
#include "calib/spheres/sphere_image.h"
#include "pipeline/image_file.h"
#include "solvers/covariance_yaml.h"
#include "solvers/single_camera_extrinsic.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

constexpr const char* kCommand = "calibrate-extrinsic-single";
constexpr const char* kFormatName = "mmcal-single-camera-extrinsic";
constexpr int kFormatVersion = 1;
constexpr const char* kTangent =
    "camera_from_lidar: rx ry rz = left full-angle rotation vector (rad) of "
    "the correction R <- Exp(r) R, tx ty tz additive (m); Ceres's half-angle "
    "quaternion tangent converted (x2)";
constexpr const char* kVarianceFactorKey = "variance_factor";
constexpr int kMinScenes = 3;

struct SingleJobOptions {
  std::string camera;       // the --camera string
  std::string clouds;       // glob or directory of clouds
  std::string images;       // glob or directory of images
  std::string out;          // the YAML to write
  std::string overlay_dir;  // empty: beside out, "single_camera_overlays"
  bool leave_one_out = false;
  SingleCameraOptions solver;
};

// ---- The --camera string ----------------------------------------------------

bool ParseNumber(const std::string& item, double* value) {
  const size_t b = item.find_first_not_of(" \t");
  const size_t e = item.find_last_not_of(" \t");
  if (b == std::string::npos) return false;
  const std::string s = item.substr(b, e - b + 1);
  char* end = nullptr;
  *value = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*value);
}

// "fx,fy,cx,cy,width,height[,k1,k2,p1,p2[,k3]]": 6, 10 or 11 numbers.
bool ParseCameraString(const std::string& text, CameraIntrinsics* camera,
                       std::string* why) {
  std::vector<double> v;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    double x = 0;
    if (!ParseNumber(item, &x)) {
      *why = "item " + std::to_string(v.size() + 1) + " '" + item +
             "' is not a finite number";
      return false;
    }
    v.push_back(x);
  }
  if (!text.empty() && text.back() == ',') {
    *why = "a trailing comma";
    return false;
  }
  if (v.size() != 6 && v.size() != 10 && v.size() != 11) {
    *why = std::to_string(v.size()) +
           " numbers; expected 6 (fx,fy,cx,cy,width,height), 10 (and "
           "k1,k2,p1,p2) or 11 (and k3)";
    return false;
  }
  if (!(v[0] > 0 && v[1] > 0)) {
    *why = "fx and fy must be > 0 (pixels)";
    return false;
  }
  for (int i : {4, 5}) {
    if (!(v[i] >= 1 && v[i] <= 100000 && v[i] == std::floor(v[i]))) {
      *why = std::string(i == 4 ? "width" : "height") +
             " must be a positive whole number of pixels";
      return false;
    }
  }
  camera->width = static_cast<int>(v[4]);
  camera->height = static_cast<int>(v[5]);
  camera->params = {v[0], v[1], v[2], v[3], 0, 0, 0, 0, 0};
  for (size_t i = 6; i < v.size(); ++i) camera->params[i - 2] = v[i];
  const LensMonotonicity lens = CheckMonotonicity(*camera);
  if (!lens.monotonic_over_image) {
    *why = "the distortion is not invertible over the image: " + lens.message;
    return false;
  }
  return true;
}

// ---- Listing the inputs -----------------------------------------------------

bool IsCloudFile(const fs::path& p) {
  try {
    FormatFromPath(p.string());
    return true;
  } catch (const InputError&) {
    return false;
  }
}

// The clouds of a glob or a directory (.xyz .txt .asc .ply .pcd).
std::vector<std::string> ListClouds(const std::string& dir_or_glob) {
  return ListFiles(dir_or_glob, "clouds",
                   {"clouds",
                    "a directory of clouds or a glob such as "
                    "'scans/L1_S*.xyz'",
                    ".xyz, .ply or .pcd files", IsCloudFile});
}

// ---- Reading ----------------------------------------------------------------

std::vector<Eigen::Vector3d> ReadCloud(const std::string& path) {
  PointCloudReadOptions options;
  options.drop_non_finite_points = true;  // organised PCD files mark misses
  PointCloudFileInfo info;
  const PointCloud cloud = ReadPointCloud(path, options, &info);
  if (cloud.size() == 0) {
    throw InputError(path, "points", "a cloud with points", "none");
  }
  if (info.dropped_non_finite > 0) {
    std::cerr << "mmcal: " << path << ": " << info.dropped_non_finite
              << " points without a finite position skipped\n";
  }
  return cloud.PointsAsDouble();
}

cv::Mat ReadImage(const std::string& path, const CameraIntrinsics& camera) {
  const cv::Mat image = ReadColourImage(path);
  RequireImageSize(image, path, camera, "the size given in --camera",
                   "intrinsics of another image size do not apply");
  return image;
}

// ---- Output -----------------------------------------------------------------

// The 6 coordinates of camera_from_lidar out of the solve's joint report
// (which also holds the sphere centres), renamed.
CovarianceReport PoseCovarianceReport(const SingleCameraExtrinsicResult& r) {
  const CovarianceReport& full = r.summary.covariance;
  CovarianceReport out;
  out.ok = full.ok;
  out.message = full.message;
  out.variance_factor = full.variance_factor;
  const char* coordinates[6] = {"rx", "ry", "rz", "tx", "ty", "tz"};
  const Eigen::Vector3d w =
      QuaternionToRotationVector(r.camera_from_lidar.rotation);
  out.values.resize(6);
  out.values << w, r.camera_from_lidar.translation;
  for (int i = 0; i < 6; ++i) {
    out.names.push_back(std::string("camera_from_lidar_") + coordinates[i]);
    out.units.push_back(i < 3 ? "rad" : "m");
  }
  out.covariance = r.covariance;
  const std::string prefix = "left_from_cloud_";
  for (const std::string& u : full.unobservable) {
    if (u.rfind(prefix, 0) == 0) {
      out.unobservable.push_back("camera_from_lidar_" +
                                 u.substr(prefix.size()));
    }
  }
  if (full.IndexOf(prefix + "rx") < 0) {
    out.ok = false;
    if (out.message.empty()) out.message = "no covariance computed";
  }
  return out;
}

void EmitRigid(YAML::Emitter& out, const Rigid3d& b_from_a) {
  EmitPose(out, b_from_a, PoseKeys{/*quaternion=*/true});
}

void EmitVector2(YAML::Emitter& out, const Eigen::Vector2d& v) {
  out << YAML::Flow << YAML::BeginSeq << v.x() << v.y() << YAML::EndSeq;
}

void EmitMatrix3RowMajor(YAML::Emitter& out, const Eigen::Matrix3d& m) {
  out << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out << m(i, j);
  }
  out << YAML::EndSeq;
}

struct SceneFiles {
  std::string cloud, image, overlay;
};

std::string SingleCameraYaml(
    const SingleCameraExtrinsicResult& r,
    const std::vector<SingleCameraMeasurement>& measurements,
    const std::vector<SceneFiles>& files, const LeaveOneOutResult* loo,
    const CameraIntrinsics& camera, const SingleJobOptions& o) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::Comment(
      "mmcal single-camera lidar extrinsic: p_in_camera = camera_from_lidar "
      "* p_in_lidar (docs/single-camera-extrinsic.md)");
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kFormatName;
  out << YAML::Key << "format_version" << YAML::Value << kFormatVersion;
  out << YAML::Key << "camera_from_lidar" << YAML::Value;
  EmitRigid(out, r.camera_from_lidar);
  out << YAML::Key << "uncertainty" << YAML::Value;
  EmitCovarianceReport(out, PoseCovarianceReport(r), kTangent,
                       kVarianceFactorKey, r.summary.variance_factor);
  out << YAML::Key << "camera_in_lidar_m" << YAML::Value;
  EmitVector(out, r.camera_in_lidar);
  out << YAML::Key << "camera_in_lidar_sigma_m" << YAML::Value;
  EmitVector(
      out,
      r.camera_in_lidar_covariance_m2.diagonal().cwiseMax(0.0).cwiseSqrt());
  out << YAML::Key << "camera_in_lidar_covariance_m2_row_major" << YAML::Value;
  EmitMatrix3RowMajor(out, r.camera_in_lidar_covariance_m2);
  out << YAML::Key << "radius_m" << YAML::Value << r.radius_m;
  out << YAML::Key << "radius_source" << YAML::Value
      << (o.solver.radius_m > 0 ? "given (--radius_m)"
                                : "estimated (median of the lidar fits)");
  out << YAML::Key << "image_radius_m" << YAML::Value << r.image_radius_m;

  out << YAML::Key << "solve" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "message" << YAML::Value << r.message;
  out << YAML::Key << "num_scenes" << YAML::Value
      << static_cast<int>(measurements.size());
  out << YAML::Key << "num_scenes_used" << YAML::Value << r.num_scenes_used;
  out << YAML::Key << "rms_px" << YAML::Value << r.rms_px;
  out << YAML::Key << "horn_rms_m" << YAML::Value << r.horn_rms_m;
  out << YAML::Key << "variance_factor" << YAML::Value
      << r.summary.variance_factor;
  out << YAML::Key << "degrees_of_freedom" << YAML::Value
      << r.summary.degrees_of_freedom;
  out << YAML::Key << "iterations" << YAML::Value << r.summary.iterations;
  out << YAML::Key << "termination" << YAML::Value << r.summary.termination;
  out << YAML::Key << "horn_camera_from_lidar" << YAML::Value;
  EmitRigid(out, r.horn_camera_from_lidar);
  out << YAML::EndMap;

  out << YAML::Key << "camera" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "width" << YAML::Value << camera.width;
  out << YAML::Key << "height" << YAML::Value << camera.height;
  out << YAML::Key << "params_fx_fy_cx_cy_k1_k2_p1_p2_k3" << YAML::Value
      << YAML::Flow << YAML::BeginSeq;
  for (double p : camera.params) out << p;
  out << YAML::EndSeq;
  out << YAML::EndMap;

  out << YAML::Key << "scenes" << YAML::Value << YAML::BeginSeq;
  for (size_t k = 0; k < measurements.size(); ++k) {
    const SingleCameraMeasurement& m = measurements[k];
    const SingleCameraSceneResult& s = r.scenes[k];
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << m.name;
    out << YAML::Key << "cloud" << YAML::Value << files[k].cloud;
    out << YAML::Key << "image" << YAML::Value << files[k].image;
    out << YAML::Key << "overlay" << YAML::Value << files[k].overlay;
    out << YAML::Key << "used" << YAML::Value << s.used;
    out << YAML::Key << "message" << YAML::Value << s.message;
    out << YAML::Key << "lidar_found" << YAML::Value << m.lidar.found;
    if (m.lidar.found) {
      out << YAML::Key << "lidar_centre_m" << YAML::Value;
      EmitVector(out, m.lidar.centre_in_lidar);
      out << YAML::Key << "lidar_free_radius_m" << YAML::Value
          << s.lidar_radius_m;
      out << YAML::Key << "lidar_points" << YAML::Value << m.lidar.num_points;
    } else {
      out << YAML::Key << "lidar_message" << YAML::Value << m.lidar.message;
    }
    out << YAML::Key << "image_found" << YAML::Value << m.image.found;
    if (m.image.found) {
      out << YAML::Key << "image_centre_px" << YAML::Value;
      EmitVector2(out, m.image.detection.fit.centre_px);
    } else {
      out << YAML::Key << "image_message" << YAML::Value << m.image.message;
    }
    if (m.lidar.found) {
      out << YAML::Key << "predicted_px" << YAML::Value;
      EmitVector2(out, s.predicted_px);
    }
    if (m.Usable()) {
      out << YAML::Key << "residual_px" << YAML::Value;
      EmitVector2(out, s.residual_px);
      out << YAML::Key << "residual_norm_px" << YAML::Value
          << s.residual_px.norm();
      out << YAML::Key << "horn_residual_m" << YAML::Value << s.horn_residual_m;
      out << YAML::Key << "image_radius_m" << YAML::Value << s.image_radius_m;
      out << YAML::Key << "distance_m" << YAML::Value << s.distance_m;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;

  if (loo != nullptr) {
    out << YAML::Key << "leave_one_out" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "num_usable" << YAML::Value << loo->num_usable;
    out << YAML::Key << "mean_error_px" << YAML::Value << loo->mean_error_px;
    out << YAML::Key << "max_error_px" << YAML::Value << loo->max_error_px;
    out << YAML::Key << "rms_error_px" << YAML::Value << loo->rms_error_px;
    out << YAML::Key << "scenes" << YAML::Value << YAML::BeginSeq;
    for (const LeaveOneOutScene& s : loo->scenes) {
      out << YAML::BeginMap;
      out << YAML::Key << "name" << YAML::Value << s.name;
      out << YAML::Key << "usable" << YAML::Value << s.usable;
      if (s.usable) {
        out << YAML::Key << "error_px" << YAML::Value << s.error_px;
        out << YAML::Key << "predicted_sigma_px" << YAML::Value
            << s.predicted_sigma_px;
        out << YAML::Key << "predicted_px" << YAML::Value;
        EmitVector2(out, s.predicted_px);
        out << YAML::Key << "measured_px" << YAML::Value;
        EmitVector2(out, s.measured_px);
        out << YAML::Key << "radius_m" << YAML::Value << s.radius_m;
      } else {
        out << YAML::Key << "message" << YAML::Value << s.message;
      }
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
    out << YAML::EndMap;
  }

  out << YAML::Key << "inputs" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "camera" << YAML::Value << o.camera;
  out << YAML::Key << "clouds" << YAML::Value << o.clouds;
  out << YAML::Key << "images" << YAML::Value << o.images;
  out << YAML::EndMap;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

// The image with the detected outline and centre, and the lidar's sphere
// points projected through camera_from_lidar.
std::string OverlayPng(const cv::Mat& image, const CameraIntrinsics& camera,
                       const SingleCameraMeasurement& m,
                       const std::vector<Eigen::Vector3d>& cloud,
                       const Rigid3d& camera_from_lidar) {
  std::vector<Eigen::Vector2d> lidar_px;
  if (m.lidar.found) {
    for (int i : m.lidar.points) {
      const std::optional<Eigen::Vector2d> uv =
          camera.Project(camera_from_lidar * cloud[i]);
      if (uv) lidar_px.push_back(*uv);
    }
  }
  std::vector<SphereDetection> detections;
  if (m.image.found) detections.push_back(m.image.detection);
  cv::Mat canvas = image.clone();
  DrawSphereDetections(&canvas, camera, detections, lidar_px);
  std::vector<uchar> png;
  cv::imencode(".png", canvas, png);
  return std::string(png.begin(), png.end());
}

// ---- The report -------------------------------------------------------------

std::string FormatReport(
    const SingleCameraExtrinsicResult& r,
    const std::vector<SingleCameraMeasurement>& measurements) {
  std::ostringstream o;
  char line[320];
  o << "scene            lidar centre (m)          image centre (px)    "
       "residual (px)  status\n";
  for (size_t k = 0; k < measurements.size(); ++k) {
    const SingleCameraMeasurement& m = measurements[k];
    const SingleCameraSceneResult& s = r.scenes[k];
    std::string lidar = "-", image = "-", residual = "-";
    if (m.lidar.found) {
      std::snprintf(line, sizeof(line), "(%7.3f %7.3f %7.3f)",
                    m.lidar.centre_in_lidar.x(), m.lidar.centre_in_lidar.y(),
                    m.lidar.centre_in_lidar.z());
      lidar = line;
    }
    if (m.image.found) {
      std::snprintf(line, sizeof(line), "(%8.2f %8.2f)",
                    m.image.detection.fit.centre_px.x(),
                    m.image.detection.fit.centre_px.y());
      image = line;
    }
    if (m.Usable() && r.usable) {
      std::snprintf(line, sizeof(line), "%6.2f", s.residual_px.norm());
      residual = line;
    }
    std::snprintf(
        line, sizeof(line), "%-16s %-25s %-20s %-14s %s\n", m.name.c_str(),
        lidar.c_str(), image.c_str(), residual.c_str(),
        s.used ? "used" : (s.message.empty() ? "not used" : s.message.c_str()));
    o << line;
  }
  if (!r.usable) return o.str();
  o << "\ncamera_from_lidar (" << r.num_scenes_used << " of "
    << measurements.size() << " scenes): " << r.message << "\n";
  const Eigen::Vector3d w =
      QuaternionToRotationVector(r.camera_from_lidar.rotation);
  const Eigen::Vector3d& t = r.camera_from_lidar.translation;
  const Eigen::Matrix<double, 6, 1> sigma =
      r.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
  const char* names[6] = {"rx", "ry", "rz", "tx", "ty", "tz"};
  const double values[6] = {w.x(), w.y(), w.z(), t.x(), t.y(), t.z()};
  for (int i = 0; i < 6; ++i) {
    const bool rot = i < 3;
    const double scale = rot ? 180.0 / M_PI : 1e3;
    std::snprintf(line, sizeof(line), "  %s %12.4f +- %8.4f %s\n", names[i],
                  values[i] * scale, sigma[i] * scale,
                  rot ? "deg (rotation vector)" : "mm");
    o << line;
  }
  const Eigen::Vector3d c_sigma =
      r.camera_in_lidar_covariance_m2.diagonal().cwiseMax(0.0).cwiseSqrt();
  std::snprintf(line, sizeof(line),
                "  camera in the lidar frame: (%.1f %.1f %.1f) mm +- (%.1f "
                "%.1f %.1f) mm\n",
                1e3 * r.camera_in_lidar.x(), 1e3 * r.camera_in_lidar.y(),
                1e3 * r.camera_in_lidar.z(), 1e3 * c_sigma.x(),
                1e3 * c_sigma.y(), 1e3 * c_sigma.z());
  o << line;
  std::snprintf(line, sizeof(line),
                "  image RMS %.3f px, Horn RMS %.1f mm, variance factor %.3f "
                "(%d dof), %d iterations\n",
                r.rms_px, 1e3 * r.horn_rms_m, r.summary.variance_factor,
                r.summary.degrees_of_freedom, r.summary.iterations);
  o << line;
  std::snprintf(line, sizeof(line),
                "  radius %.4f m (lidar), %.4f m implied by the images "
                "through the estimate\n",
                r.radius_m, r.image_radius_m);
  o << line;
  if (!r.summary.covariance.ok) {
    o << "  covariance: " << r.summary.covariance.message << "\n";
  }
  return o.str();
}

std::string FormatLeaveOneOut(const LeaveOneOutResult& loo) {
  std::ostringstream o;
  char line[320];
  o << "\nleave-one-scene-out (solve on the others, predict this scene's "
       "image centre):\n";
  o << "scene            error (px)  predicted 1-sigma (px)\n";
  for (const LeaveOneOutScene& s : loo.scenes) {
    if (s.usable) {
      std::snprintf(line, sizeof(line), "%-16s %10.2f  %10.2f\n",
                    s.name.c_str(), s.error_px, s.predicted_sigma_px);
    } else {
      std::snprintf(line, sizeof(line), "%-16s %10s  %s\n", s.name.c_str(), "-",
                    s.message.c_str());
    }
    o << line;
  }
  std::snprintf(line, sizeof(line),
                "mean %.2f px, max %.2f px, RMS %.2f px over %d scenes\n",
                loo.mean_error_px, loo.max_error_px, loo.rms_error_px,
                loo.num_usable);
  o << line;
  return o.str();
}

// ---- The job ----------------------------------------------------------------

int RunJob(const SingleJobOptions& o, const CameraIntrinsics& camera) {
  try {
    const auto start = std::chrono::steady_clock::now();
    // Every output path checked before any work.
    RequireOutputFilePath(o.out);
    RequireOutputDirectoryPath(
        o.overlay_dir.empty()
            ? (fs::path(o.out).parent_path() / "single_camera_overlays")
                  .string()
            : o.overlay_dir);
    const std::vector<std::string> cloud_paths = ListClouds(o.clouds);
    const std::vector<std::string> image_paths = ListImages(o.images, "images");
    if (cloud_paths.size() != image_paths.size()) {
      throw InputError("--clouds " + o.clouds + " matches " +
                       std::to_string(cloud_paths.size()) +
                       " files but --images " + o.images + " matches " +
                       std::to_string(image_paths.size()) +
                       " (expected one image per cloud, paired in sorted "
                       "order)");
    }
    const int n = static_cast<int>(cloud_paths.size());
    const std::string overlay_dir =
        o.overlay_dir.empty()
            ? (fs::path(o.out).parent_path() / "single_camera_overlays")
                  .string()
            : o.overlay_dir;
    // Scene names and overlay files from the images' names.
    std::vector<SceneFiles> files(n);
    std::map<std::string, std::string> overlay_of;
    for (int k = 0; k < n; ++k) {
      files[k].cloud = cloud_paths[k];
      files[k].image = image_paths[k];
      const std::string stem = fs::path(image_paths[k]).stem().string();
      files[k].overlay = (fs::path(overlay_dir) / (stem + ".png")).string();
      const auto [it, fresh] = overlay_of.emplace(stem, image_paths[k]);
      if (!fresh) {
        throw InputError("--images " + o.images + ": " + it->second + " and " +
                         image_paths[k] + " share the name '" + stem +
                         "' (expected distinct names: each gives its overlay "
                         "file)");
      }
    }
    // Read and check every input before the first fit.
    std::vector<std::vector<Eigen::Vector3d>> clouds(n);
    std::vector<cv::Mat> images(n);
    for (int k = 0; k < n; ++k) {
      clouds[k] = ReadCloud(cloud_paths[k]);
      images[k] = ReadImage(image_paths[k], camera);
    }
    if (n < kMinScenes) {
      std::cerr << "mmcal: single-camera extrinsic refused: " << n
                << " scene(s) (--clouds " << o.clouds << ", --images "
                << o.images << "); the extrinsic needs at least " << kMinScenes
                << " scenes of the sphere\nmmcal: no output written\n";
      return 3;
    }

    // Measure: the lidar spheres (then one common radius), the images.
    std::vector<LidarSphereMeasurement> lidar(n);
    for (int k = 0; k < n; ++k) {
      lidar[k] = MeasureLidarSphere(clouds[k], o.solver);
    }
    if (o.solver.refit_with_common_radius) {
      RefitLidarWithCommonRadius(clouds, o.solver, &lidar);
    }
    std::vector<SingleCameraMeasurement> measurements(n);
    for (int k = 0; k < n; ++k) {
      SingleCameraMeasurement& m = measurements[k];
      m.name = fs::path(image_paths[k]).stem().string();
      m.lidar = lidar[k];
      m.image = MeasureImageSphere(images[k], camera, o.solver);
      std::cerr << "scene " << k + 1 << "/" << n << " " << m.name << ": lidar "
                << (m.lidar.found
                        ? "sphere of " + std::to_string(m.lidar.num_points) +
                              " points"
                        : m.lidar.message)
                << ", image "
                << (m.image.found ? "sphere (" +
                                        std::to_string(
                                            m.image.detection.fit.num_inliers) +
                                        " edge inliers)"
                                  : m.image.message)
                << "\n";
    }

    const SingleCameraExtrinsicResult result =
        SolveSingleCamera(camera, measurements, o.solver);
    std::cout << FormatReport(result, measurements);
    if (!result.usable) {
      std::cerr << "mmcal: single-camera extrinsic not usable: "
                << result.message << "\nmmcal: no output written\n";
      return 3;
    }
    LeaveOneOutResult loo;
    if (o.leave_one_out) {
      loo = LeaveOneOut(camera, measurements, o.solver);
      std::cout << FormatLeaveOneOut(loo);
    }

    // Render everything, then write it in one step.
    std::vector<std::pair<std::string, std::string>> outputs;
    outputs.emplace_back(
        o.out, SingleCameraYaml(result, measurements, files,
                                o.leave_one_out ? &loo : nullptr, camera, o));
    for (int k = 0; k < n; ++k) {
      outputs.emplace_back(files[k].overlay,
                           OverlayPng(images[k], camera, measurements[k],
                                      clouds[k], result.camera_from_lidar));
    }
    EnsureParentDirectory(o.out);
    EnsureDirectory(overlay_dir);
    WriteFilesAtomically(outputs);
    const double elapsed_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    char seconds[32];
    std::snprintf(seconds, sizeof(seconds), "%.1f", elapsed_s);
    std::cout << "\nwrote " << o.out << " and " << n << " overlays in "
              << overlay_dir << " in " << seconds << " s\n";
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace

int RunCalibrateExtrinsicSingle(int argc, char** argv) {
  SingleJobOptions o;
  FlagSet flags(
      kCommand,
      "--camera fx,fy,cx,cy,width,height[,k1,k2,p1,p2[,k3]] --clouds "
      "'scans/L1_S*.xyz' --images 'images/C1_S*.png' --out "
      "camera_extrinsic.yaml",
      "Calibrates one camera's extrinsic to a lidar, camera_from_lidar, from "
      "N >= 3 scenes\n"
      "of one large sphere moved around (the SphereCalib captures): the "
      "sphere fitted in\n"
      "each cloud (then refitted with the scenes' common radius) and the "
      "exact image of\n"
      "its centre in each image, Horn's closed form, then one Ceres problem. "
      "Clouds and\n"
      "images are paired in sorted order (digit runs as numbers). --camera "
      "takes pixel\n"
      "centres at integer coordinates (OpenCV's; subtract 1 from a MATLAB "
      "principal\n"
      "point). Writes the YAML (docs/single-camera-extrinsic.md) and one "
      "overlay PNG per\n"
      "image (the detected outline and the lidar sphere points projected).");
  flags.Add("camera", &o.camera,
            "intrinsics fx,fy,cx,cy,width,height[,k1,k2,p1,p2[,k3]] (px; "
            "OpenCV's distortion order)");
  flags.Add("clouds", &o.clouds,
            "lidar clouds (.xyz/.ply/.pcd, metres): a glob or a directory");
  flags.Add("images", &o.images, "images of the camera: a glob or a directory");
  flags.Add("out", &o.out, "the extrinsic YAML to write");
  flags.Add("overlay_dir", &o.overlay_dir,
            "where the overlay PNGs go (default: single_camera_overlays/ "
            "beside --out)");
  flags.Add("radius_m", &o.solver.radius_m,
            "the sphere's radius, metres (0: the median of the lidar fits)",
            FlagRange::Between(0, 10));
  flags.Add("leave_one_out", &o.leave_one_out,
            "also solve without each scene in turn and predict it");
  flags.Add("common_radius", &o.solver.refit_with_common_radius,
            "refit every lidar sphere with the common radius");
  flags.Add("image_centre_floor_sigma_px",
            &o.solver.image_centre_floor_sigma_px,
            "added in quadrature to the image centre's sigma, px",
            FlagRange::Between(0, 1000));
  flags.Add("lidar_centre_floor_sigma_m", &o.solver.lidar_centre_floor_sigma_m,
            "added in quadrature to the lidar centre's sigma, m",
            FlagRange::Between(0, 10));
  flags.Add("max_horn_residual_m", &o.solver.max_horn_residual_m,
            "leave out a scene whose Horn residual exceeds this, m (0: no "
            "gate)",
            FlagRange::Between(0, 1000));
  flags.Add("loss", &o.solver.solver.loss,
            "robust loss of the first solve: trivial, huber or cauchy");
  flags.Add("loss_scale", &o.solver.solver.loss_scale,
            "scale of the robust loss, in sigmas", FlagRange::Positive());
  flags.Add("threads", &o.solver.solver.num_threads, "Ceres threads",
            FlagRange::Between(1, kMaxFlagThreads));
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.camera.empty() || o.clouds.empty() || o.images.empty() ||
      o.out.empty()) {
    std::fprintf(stderr,
                 "mmcal %s: --camera, --clouds, --images and --out are "
                 "required\n\n%s",
                 kCommand, flags.Help().c_str());
    return 2;
  }
  CameraIntrinsics camera;
  std::string why;
  if (!ParseCameraString(o.camera, &camera, &why)) {
    std::fprintf(stderr,
                 "mmcal %s: --camera '%s': %s (expected "
                 "fx,fy,cx,cy,width,height[,k1,k2,p1,p2[,k3]])\n",
                 kCommand, o.camera.c_str(), why.c_str());
    return 2;
  }
  if (!o.solver.Check(&why)) {
    std::fprintf(stderr, "mmcal %s: bad option: %s\n", kCommand, why.c_str());
    return 2;
  }
  return RunJob(o, camera);
}

}  // namespace mmcal
