#include "solvers/stereo_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <tuple>

#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_io.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/core/input_error.h"
#include "calib/core/io_counters.h"
#include "calib/core/text.h"
#include "calib/io/yaml_util.h"
#include "solvers/covariance_yaml.h"
#include "solvers/solve_summary.h"

namespace mmcal {
namespace {

constexpr double kStrongCorrelation = 0.9;
// The largest image side a stereo.yaml may give: the colouring and overlay
// buffers are image-sized, and no camera mmcal meets comes near.
constexpr int kMaxImageSidePx = 65536;

constexpr const char* kParameterOrder[9] = {"fx", "fy", "cx", "cy", "k1",
                                            "k2", "p1", "p2", "k3"};

void EmitCamera(YAML::Emitter& out, const CameraIntrinsics& c) {
  out << YAML::BeginMap;
  out << YAML::Key << "image_width" << YAML::Value << c.width;
  out << YAML::Key << "image_height" << YAML::Value << c.height;
  out << YAML::Key << "intrinsics" << YAML::Value << YAML::Flow
      << YAML::BeginSeq;
  for (double p : c.params) out << p;
  out << YAML::EndSeq << YAML::EndMap;
}

// One camera map {image_width, image_height, intrinsics: 9 numbers}.
CameraIntrinsics ReadCamera(const YamlMapReader& map) {
  CameraIntrinsics c;
  const std::string size_expected =
      "an integer number of pixels in [1, " + StreamText(kMaxImageSidePx) + "]";
  c.width = map.Get<int>("image_width", size_expected);
  c.height = map.Get<int>("image_height", size_expected);
  if (c.width <= 0 || c.width > kMaxImageSidePx) {
    map.Fail("image_width", size_expected, StreamText(c.width));
  }
  if (c.height <= 0 || c.height > kMaxImageSidePx) {
    map.Fail("image_height", size_expected, StreamText(c.height));
  }
  const std::string expected =
      "9 finite numbers [fx fy cx cy k1 k2 p1 p2 k3] with fx, fy > 0";
  const std::vector<double> p = map.GetDoubles("intrinsics", 9, 9, expected);
  for (size_t i = 0; i < 9; ++i) c.params[i] = p[i];
  if (!(c.fx() > 0 && c.fy() > 0)) {
    map.Fail("intrinsics", expected,
             "fx " + StreamText(c.fx()) + ", fy " + StreamText(c.fy()));
  }
  RequireMonotonicLens(c, map.file(), map.PathOf("intrinsics"));
  return c;
}

}  // namespace

std::string StereoCalibrationYaml(const StereoCalibrationResult& result,
                                  const StereoInputs& inputs) {
  const StereoCalibrationSummary& s = result.summary;
  const CovarianceReport& cov = s.covariance;
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::Comment(
      "mmcal stereo calibration; keys are documented in docs/formats.md");
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kStereoFormatName;
  out << YAML::Key << "format_version" << YAML::Value << kStereoFormatVersion;
  out << YAML::Key << "model" << YAML::Value << BrownConradyModel::kName;
  out << YAML::Key << "parameter_order" << YAML::Value << YAML::Flow
      << YAML::BeginSeq;
  for (const char* n : kParameterOrder) out << n;
  out << YAML::EndSeq;
  out << YAML::Key << "pixel_convention" << YAML::Value
      << "pixel centres at integer coordinates, (0,0) = centre of the top-left "
         "pixel";
  out << YAML::Key << "cameras" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "left" << YAML::Value;
  EmitCamera(out, result.rig.left);
  out << YAML::Key << "right" << YAML::Value;
  EmitCamera(out, result.rig.right);
  out << YAML::EndMap;
  const Rigid3d& r = result.rig.right_from_left;
  out << YAML::Key << "right_from_left" << YAML::Value << YAML::BeginMap;
  EmitPoseKeys(out, r, PoseKeys{/*quaternion=*/true});
  out << YAML::Key << "baseline_m" << YAML::Value << r.translation.norm();
  out << YAML::EndMap;
  if (cov.IndexOf("board_warp_x") >= 0 ||
      result.board_warp_m != Eigen::Vector2d::Zero()) {
    // Estimated only (StereoCalibrationConfig::estimate_board_warp); the
    // readers of stereo.yaml do not need it.
    out << YAML::Key << "board_warp" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "warp_x_m" << YAML::Value << result.board_warp_m.x();
    out << YAML::Key << "warp_y_m" << YAML::Value << result.board_warp_m.y();
    out << YAML::Key << "centre_deflection_m" << YAML::Value
        << result.board_warp_m.sum();
    out << YAML::EndMap;
  }

  out << YAML::Key << "uncertainty" << YAML::Value;
  EmitCovarianceReport(
      out, cov,
      "intrinsics: the parameters themselves; right_from_left: rx ry rz = "
      "left full-angle rotation vector (rad) of the correction R <- Exp(r) R, "
      "tx ty tz additive (m); Ceres's half-angle quaternion tangent "
      "converted (x2)",
      "variance_factor_px2", s.variance_factor);

  out << YAML::Key << "solve" << YAML::Value << YAML::BeginMap;
  EmitSolveSummary(out, s);
  out << YAML::Key << "covariance_time_s" << YAML::Value << s.covariance_time_s;
  if (s.shared_errors.estimated) {
    const SharedCornerErrors& e = s.shared_errors;
    out << YAML::Key << "shared_errors" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "corner_sigma_px" << YAML::Value << e.corner_sigma_px;
    out << YAML::Key << "board_flex_sigma_m" << YAML::Value
        << e.board_flex_sigma_m;
    out << YAML::Key << "print_sigma_m" << YAML::Value << e.print_sigma_m;
    out << YAML::Key << "image_cell_sigma_px" << YAML::Value
        << e.image_cell_sigma_px;
    out << YAML::EndMap;
  }
  out << YAML::Key << "num_views" << YAML::Value << s.num_views_total;
  out << YAML::Key << "num_views_left" << YAML::Value << s.num_views_left;
  out << YAML::Key << "num_views_right" << YAML::Value << s.num_views_right;
  out << YAML::Key << "num_views_both" << YAML::Value << s.num_views_both;
  out << YAML::Key << "num_corners_used" << YAML::Value << s.num_corners_used;
  out << YAML::Key << "num_corners_rejected" << YAML::Value
      << s.num_corners_rejected;
  out << YAML::Key << "rms_reproj_px_per_point" << YAML::Value
      << s.rms_reproj_px_per_point;
  out << YAML::Key << "rms_reproj_px_per_coordinate" << YAML::Value
      << s.rms_reproj_px_per_coordinate;
  out << YAML::Key << "rms_reproj_px_per_point_left" << YAML::Value
      << s.rms_reproj_px_per_point_left;
  out << YAML::Key << "rms_reproj_px_per_point_right" << YAML::Value
      << s.rms_reproj_px_per_point_right;
  out << YAML::Key << "per_view" << YAML::Value << YAML::BeginSeq;
  for (const ViewStatistics& v : s.views) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "view" << YAML::Value
        << v.name << YAML::Key << "camera" << YAML::Value << v.camera
        << YAML::Key << "corners" << YAML::Value << v.num_corners << YAML::Key
        << "rejected" << YAML::Value << v.num_rejected << YAML::Key
        << "rms_reproj_px" << YAML::Value << v.rms_reproj_px << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "rejected_corners" << YAML::Value << YAML::BeginSeq;
  for (const RejectedCorner& c : s.rejected) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "view" << YAML::Value
        << (c.view < static_cast<int>(inputs.view_names.size())
                ? inputs.view_names[c.view]
                : std::to_string(c.view))
        << YAML::Key << "camera" << YAML::Value << (c.right ? "right" : "left")
        << YAML::Key << "corner_id" << YAML::Value << c.corner_id << YAML::Key
        << "residual_px" << YAML::Value << c.residual_px << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::EndMap;

  out << YAML::Key << "inputs" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "left" << YAML::Value << inputs.left;
  out << YAML::Key << "right" << YAML::Value << inputs.right;
  out << YAML::Key << "target" << YAML::Value << inputs.target;
  out << YAML::Key << "views" << YAML::Value << YAML::Flow << inputs.view_names;
  out << YAML::EndMap;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

StereoRig ReadStereoCalibrationYaml(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "an mmcal stereo.yaml");
  if (!root.IsMap()) {
    throw InputError(path, "(file)", "an mmcal stereo.yaml mapping",
                     YamlDescribe(root));
  }
  const YamlMapReader doc(path, root, "", "an mmcal stereo.yaml mapping");
  const std::string format = doc.Get<std::string>("format", "a string");
  if (format != kStereoFormatName) {
    doc.Fail("format", std::string("'") + kStereoFormatName + "'",
             "'" + format + "'");
  }
  const int version = doc.Get<int>("format_version", "an integer");
  if (version != kStereoFormatVersion) {
    doc.Fail("format_version", StreamText(kStereoFormatVersion),
             StreamText(version));
  }
  const std::string model = doc.Get<std::string>("model", "a string");
  if (model != BrownConradyModel::kName) {
    doc.Fail("model", std::string("'") + BrownConradyModel::kName + "'",
             "'" + model + "'");
  }
  const YamlMapReader cameras =
      doc.Map("cameras", "a map {left, right} of camera maps");
  StereoRig rig;
  const std::string camera_expected =
      "a camera map {image_width, image_height, intrinsics}";
  rig.left = ReadCamera(cameras.Map("left", camera_expected));
  rig.right = ReadCamera(cameras.Map("right", camera_expected));
  const YamlMapReader pose = doc.Map(
      "right_from_left", "a pose map {quaternion_xyzw, translation_m, ...}");
  rig.right_from_left.rotation = ReadCalibrationRotation(pose);
  rig.right_from_left.translation =
      pose.GetVector3("translation_m", "3 finite numbers (m)");
  RequireBaselineInRange(rig.right_from_left.translation, path,
                         "right_from_left.translation_m");
  return rig;
}

std::string StereoCornerResidualsCsv(const StereoCalibrationResult& result,
                                     const StereoInputs& inputs) {
  std::ostringstream o;
  o << "view,camera,corner_id,u_px,v_px,du_px,dv_px,inlier\n";
  for (const CornerResidual& c : result.summary.corner_residuals) {
    const std::string view = c.view < static_cast<int>(inputs.view_names.size())
                                 ? inputs.view_names[c.view]
                                 : std::to_string(c.view);
    o << view << "," << (c.right ? "right" : "left") << "," << c.corner_id
      << Sprintf(",%.6f,%.6f,%.6f,%.6f,%d\n", c.observed_px.x(),
                 c.observed_px.y(), c.residual_px.x(), c.residual_px.y(),
                 c.inlier ? 1 : 0);
  }
  return o.str();
}

std::string FormatStereoReport(const StereoCalibrationResult& result) {
  const StereoCalibrationSummary& s = result.summary;
  const CovarianceReport& cov = s.covariance;
  const Eigen::VectorXd sig = cov.ok ? cov.Sigmas() : Eigen::VectorXd();
  std::ostringstream o;
  o << "Stereo calibration: " << SolveStatusText(s) << "\n";
  o << "  views " << s.num_views_total << " (left " << s.num_views_left
    << ", right " << s.num_views_right << ", both " << s.num_views_both
    << "), corners used " << s.num_corners_used << ", rejected "
    << s.num_corners_rejected << " in " << s.outlier_rounds << " rounds\n";
  o << "  RMS reprojection: "
    << Sprintf("%.4f px per point, %.4f px per coordinate",
               s.rms_reproj_px_per_point, s.rms_reproj_px_per_coordinate)
    << Sprintf(" (left %.4f, right %.4f per point)\n",
               s.rms_reproj_px_per_point_left, s.rms_reproj_px_per_point_right);
  o << "  solve "
    << Sprintf("%.3f s, covariance %.3f s", s.solve_time_s, s.covariance_time_s)
    << ", " << s.iterations << " iterations, " << s.termination
    << Sprintf(", sigma0 %.4f px\n", std::sqrt(s.variance_factor))
    << (s.shared_errors.estimated
            ? Sprintf(
                  "  errors the corners share (1-sigma, in the covariance): "
                  "own %.4f px, board flex %.3f mm a view, print %.3f mm, "
                  "image cell %.4f px\n",
                  s.shared_errors.corner_sigma_px,
                  1e3 * s.shared_errors.board_flex_sigma_m,
                  1e3 * s.shared_errors.print_sigma_m,
                  s.shared_errors.image_cell_sigma_px)
            : std::string("  covariance of independent corners\n"));
  o << "\n  Intrinsics (value +- 1-sigma)      left                        "
       "right\n";
  for (int i = 0; i < 9; ++i) {
    const std::string n = kParameterOrder[i];
    const int li = cov.IndexOf("left_" + n), ri = cov.IndexOf("right_" + n);
    auto cell = [&](double v, int idx) {
      if (idx < 0) return Sprintf("%14.6f %-12s", v, "(fixed)");
      if (!cov.ok) return Sprintf("%14.6f %-12s", v, "+- ?");
      return Sprintf("%14.6f +- %-9.6f", v, sig(idx));
    };
    o << "  " << n << std::string(30 - n.size(), ' ')
      << cell(result.rig.left.params[i], li) << "  "
      << cell(result.rig.right.params[i], ri) << "\n";
  }
  o << "\n  right_from_left (x_right = R x_left + T)\n";
  const Eigen::Vector3d w =
      QuaternionToRotationVector(result.rig.right_from_left.rotation);
  const char* rot_names[3] = {"omega (rx)", "phi (ry)", "kappa (rz)"};
  const char* t_names[3] = {"X (tx)", "Y (ty)", "Z (tz)"};
  const int r0 = cov.IndexOf("right_from_left_rx");
  for (int k = 0; k < 3; ++k) {
    const double sr = (cov.ok && r0 >= 0) ? sig(r0 + k) : std::nan("");
    o << "  " << rot_names[k]
      << std::string(18 - std::string(rot_names[k]).size(), ' ')
      << Sprintf("%12.6f +- %-9.6f rad", w(k), sr)
      << Sprintf("   %10.5f +- %.5f deg\n", w(k) * 180 / M_PI, sr * 180 / M_PI);
  }
  for (int k = 0; k < 3; ++k) {
    const double st = (cov.ok && r0 >= 0) ? sig(r0 + 3 + k) : std::nan("");
    o << "  " << t_names[k]
      << std::string(18 - std::string(t_names[k]).size(), ' ')
      << Sprintf("%12.4f +- %-9.4f mm\n",
                 1e3 * result.rig.right_from_left.translation(k), 1e3 * st);
  }
  o << Sprintf("  baseline          %12.4f mm\n",
               1e3 * result.rig.right_from_left.translation.norm());
  const int w0 = cov.IndexOf("board_warp_x");
  if (w0 >= 0) {
    o << "\n  board warp (board +z at the grid's centre = warp_x + warp_y)\n";
    for (int k = 0; k < 2; ++k) {
      const double sw = cov.ok ? sig(w0 + k) : std::nan("");
      o << Sprintf("  warp_%c            %12.4f +- %-9.4f mm\n", "xy"[k],
                   1e3 * result.board_warp_m(k), 1e3 * sw);
    }
  }
  if (cov.ok) {
    // The strongest correlations: the pairs the data barely tell apart.
    const Eigen::MatrixXd corr = cov.Correlation();
    std::vector<std::tuple<double, int, int>> strong;
    for (int i = 0; i < corr.rows(); ++i) {
      for (int j = i + 1; j < corr.cols(); ++j) {
        if (std::abs(corr(i, j)) >= kStrongCorrelation) {
          strong.emplace_back(std::abs(corr(i, j)), i, j);
        }
      }
    }
    std::sort(strong.rbegin(), strong.rend());
    o << "\n  correlations |rho| >= " << kStrongCorrelation
      << " (full matrix in stereo.yaml):";
    if (strong.empty()) o << " none";
    for (size_t k = 0; k < std::min<size_t>(8, strong.size()); ++k) {
      const auto [a, i, j] = strong[k];
      o << (k ? "," : "") << " " << cov.names[i] << "~" << cov.names[j]
        << Sprintf(" %+.3f", corr(i, j));
    }
    o << "\n";
  }
  if (!cov.unobservable.empty()) {
    o << "  unobservable:";
    for (const auto& u : cov.unobservable) o << " " << u << ";";
    o << "\n";
  }
  // The worst views, so a bad one stands out.
  std::vector<ViewStatistics> views = s.views;
  std::sort(views.begin(), views.end(),
            [](const ViewStatistics& a, const ViewStatistics& b) {
              return a.rms_reproj_px > b.rms_reproj_px;
            });
  o << "\n  worst views (RMS per point):";
  for (size_t i = 0; i < std::min<size_t>(5, views.size()); ++i) {
    o << " " << views[i].name << "/" << views[i].camera
      << Sprintf(" %.3f px (%d rejected)", views[i].rms_reproj_px,
                 views[i].num_rejected)
      << (i + 1 < std::min<size_t>(5, views.size()) ? "," : "");
  }
  o << "\n";
  return o.str();
}

bool IsOpenCvStereoYaml(const std::string& path) {
  const std::string bytes = ReadFileBytes(path);
  return bytes.rfind("%YAML:", 0) == 0 ||
         bytes.find("opencv-matrix") != std::string::npos;
}

StereoRig ReadStereoRigFile(const std::string& path) {
  Count(&GlobalIoCounters().stereo_file_reads);
  return IsOpenCvStereoYaml(path) ? ReadOpenCvStereoYaml(path)
                                  : ReadStereoCalibrationYaml(path);
}

std::optional<CovarianceReport> ReadStereoUncertainty(const std::string& path,
                                                      std::string* why) {
  if (IsOpenCvStereoYaml(path)) {
    *why = "an OpenCV stereo YAML has no covariance";
    return std::nullopt;
  }
  const YamlMapReader doc(path, LoadYamlFile(path, "an mmcal stereo.yaml"), "",
                          "an mmcal stereo.yaml mapping");
  if (!doc.Has("uncertainty")) {
    *why = "no uncertainty block";
    return std::nullopt;
  }
  return ReadCovarianceReport(doc.Node("uncertainty"), path, "uncertainty",
                              "variance_factor_px2");
}

}  // namespace mmcal
