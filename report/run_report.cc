#include "report/run_report.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <Eigen/Geometry>
#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_model.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/core/atomic_file.h"
#include "calib/core/eigen_solvers.h"
#include "calib/core/input_error.h"
#include "calib/core/kdtree.h"
#include "calib/io/svg_plot.h"
#include "report/html_page.h"
#include "report/report_plots.h"

namespace mmcal {
namespace fs = std::filesystem;
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
// The projection-uncertainty map's grid (cells across and down the image).
constexpr int kUncertaintyCellsU = 32, kUncertaintyCellsV = 20;
// The largest image side and histogram count a run's file is taken at.
constexpr int kMaxImageSidePx = 100000;
constexpr int kMaxBinCount = 1000000000;
// Overlay images wider than this are shrunk for the page (px).
constexpr int kMaxOverlayWidthPx = 1280;

// --- Reading the run's files: every read tolerates a missing key (the
// report shows what is there).

struct RunFiles {
  fs::path dir;
  fs::path Path(const std::string& name) const { return dir / name; }
  bool Has(const std::string& name) const {
    return fs::is_regular_file(dir / name);
  }
};

// The YAML map of `name` in the run, or an undefined node (false) with
// *why when it is missing, not YAML or not a map.
YAML::Node LoadYaml(const RunFiles& run, const std::string& name,
                    std::string* why) {
  const YAML::Node none(YAML::NodeType::Undefined);
  if (!run.Has(name)) {
    *why = name + " not found";
    return none;
  }
  try {
    const YAML::Node root = YAML::LoadFile(run.Path(name).string());
    if (!root.IsMap()) {
      *why = name + ": not a YAML map";
      return none;
    }
    return root;
  } catch (const YAML::Exception& e) {
    *why = name + ": not YAML (" + e.what() + ")";
    return none;
  }
}

// The child `key` of map `n`, or an undefined node when `n` is not a map
// or has no such key: chained reads of a partial file never throw.
YAML::Node At(const YAML::Node& n, const std::string& key) {
  if (!n || !n.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  const YAML::Node child = n[key];
  if (!child) return YAML::Node(YAML::NodeType::Undefined);
  return child;
}

double Num(const YAML::Node& n, double fallback = std::nan("")) {
  if (!n || !n.IsScalar()) return fallback;
  try {
    return n.as<double>();
  } catch (const YAML::Exception&) {
    return fallback;
  }
}

// A count or size read from a run's file: a number rounded down into
// [0, max]; 0 for a missing, non-numeric or NaN value (a file another
// tool or a damaged disk wrote cannot overflow the conversion).
int Count(const YAML::Node& n, int max) {
  const double v = Num(n, 0.0);
  if (!(v > 0)) return 0;
  return v >= max ? max : static_cast<int>(v);
}

std::string Str(const YAML::Node& n, const std::string& fallback = "") {
  if (!n || !n.IsScalar()) return fallback;
  return n.as<std::string>();
}

bool Bool(const YAML::Node& n, bool fallback = false) {
  if (!n || !n.IsScalar()) return fallback;
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    return fallback;
  }
}

// The numbers of a sequence, nested sequences (a matrix's rows) flattened.
std::vector<double> Nums(const YAML::Node& n) {
  std::vector<double> out;
  if (!n || !n.IsSequence()) return out;
  for (const YAML::Node& v : n) {
    if (v.IsSequence()) {
      const std::vector<double> row = Nums(v);
      out.insert(out.end(), row.begin(), row.end());
    } else {
      out.push_back(Num(v));
    }
  }
  return out;
}

std::vector<std::string> Strs(const YAML::Node& n) {
  std::vector<std::string> out;
  if (!n || !n.IsSequence()) return out;
  for (const YAML::Node& v : n) out.push_back(Str(v));
  return out;
}

Eigen::Vector3d Vec3(const YAML::Node& n) {
  const std::vector<double> v = Nums(n);
  if (v.size() != 3) return Eigen::Vector3d::Constant(std::nan(""));
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

std::string Missing(const std::string& why) {
  return "<p class=\"missing\">" + BadgeHtml(Status::kSkipped, "not in run") +
         " " + HtmlEscape(why) + "</p>\n";
}

// A stage's verdict from the map holding its `usable` and `message` (the
// shared summary head, solvers/solve_summary.h): a badge and the message.
std::string VerdictLine(const YAML::Node& summary) {
  const bool usable = Bool(At(summary, "usable"));
  return "<p>" + BadgeHtml(usable ? Status::kOk : Status::kFailed) + " " +
         HtmlEscape(Str(At(summary, "message"))) + "</p>\n";
}

std::string Para(const std::string& text) {
  return "<p>" + HtmlEscape(text) + "</p>\n";
}

// A parameter table: name, value, 1-sigma, unit.
struct ParameterRow {
  std::string name;
  double value = std::nan(""), sigma = std::nan("");
  std::string unit;
};

std::string ParameterTable(const std::vector<ParameterRow>& rows,
                           const std::string& caption) {
  HtmlTable t;
  t.caption = caption;
  t.headers = {"parameter", "value", "1-sigma", "unit"};
  t.numeric = {false, true, true, false};
  for (const ParameterRow& r : rows) {
    t.rows.push_back({HtmlEscape(r.name), FormatNumber(r.value, 6),
                      FormatNumber(r.sigma, 3), HtmlEscape(r.unit)});
  }
  return t.Render();
}

// The covariance block's names, units, sigmas and correlation.
struct Uncertainty {
  bool ok = false;
  std::string message;
  std::vector<std::string> names, units;
  std::vector<double> sigma;
  Eigen::MatrixXd covariance, correlation;
  int IndexOf(const std::string& name) const {
    const auto it = std::find(names.begin(), names.end(), name);
    return it == names.end() ? -1 : static_cast<int>(it - names.begin());
  }
};

Eigen::MatrixXd Square(const std::vector<double>& v, std::size_t n) {
  if (v.size() != n * n) return Eigen::MatrixXd();
  Eigen::MatrixXd m(n, n);
  for (std::size_t r = 0; r < n; ++r) {
    for (std::size_t c = 0; c < n; ++c) m(r, c) = v[r * n + c];
  }
  return m;
}

Uncertainty ReadUncertainty(const YAML::Node& n) {
  Uncertainty u;
  if (!n || !n.IsMap()) {
    u.message = "no uncertainty block";
    return u;
  }
  u.ok = Bool(At(n, "ok"));
  u.message = Str(At(n, "message"));
  u.names = Strs(At(n, "names"));
  u.units = Strs(At(n, "units"));
  u.sigma = Nums(At(n, "sigma"));
  u.covariance = Square(Nums(At(n, "covariance_row_major")), u.names.size());
  u.correlation = Square(Nums(At(n, "correlation_row_major")), u.names.size());
  return u;
}

// A pose map's rotation vector (deg) and translation (mm) as parameter
// rows `prefix`rx .. `prefix`tz, with the sigmas of `u` under those names.
std::vector<ParameterRow> PoseParameters(const YAML::Node& pose,
                                         const std::string& prefix,
                                         const Uncertainty& u) {
  std::vector<ParameterRow> rows;
  const Eigen::Vector3d rv = Vec3(At(pose, "rotation_vector_rad"));
  const Eigen::Vector3d t = Vec3(At(pose, "translation_m"));
  const char* axes = "xyz";
  for (const bool rotation : {true, false}) {
    for (int k = 0; k < 3; ++k) {
      ParameterRow r;
      r.name = prefix + (rotation ? "r" : "t") + axes[k];
      const double scale = rotation ? kRadToDeg : 1e3;
      r.value = scale * (rotation ? rv(k) : t(k));
      r.unit = rotation ? "deg" : "mm";
      const int i = u.IndexOf(r.name);
      if (i >= 0 && i < static_cast<int>(u.sigma.size())) {
        r.sigma = scale * u.sigma[i];
      }
      rows.push_back(r);
    }
  }
  return rows;
}

// --- Summary: run.yaml (pipeline/run_summary.h), or what the folder holds.

Status StageStatus(const std::string& s) {
  return s == "ok"       ? Status::kOk
         : s == "failed" ? Status::kFailed
                         : Status::kSkipped;
}

std::string ResultsTable(const YAML::Node& results) {
  HtmlTable t;
  t.caption =
      "The results table (the paper's Table 5 shape): the coloured cloud "
      "against the reference.";
  t.headers = {"method",
               HeaderWithUnit("RMSE", "mm"),
               HeaderWithUnit("MAE", "mm"),
               HeaderWithUnit("STD", "mm"),
               HeaderWithUnit("density", "points/m^2"),
               HeaderWithUnit("density within 1 m", "points/m^2"),
               HeaderWithUnit("wrong colour", "%"),
               "status"};
  t.numeric = {false, true, true, true, true, true, true, false};
  for (const YAML::Node& r : results) {
    const bool ok = Bool(At(r, "ok"));
    t.rows.push_back({HtmlEscape(Str(At(r, "method"))),
                      FormatNumber(1e3 * Num(At(r, "rmse_m"))),
                      FormatNumber(1e3 * Num(At(r, "mae_m"))),
                      FormatNumber(1e3 * Num(At(r, "std_m"))),
                      FormatNumber(Num(At(r, "density_all_per_m2")), 5),
                      FormatNumber(Num(At(r, "density_near_per_m2")), 5),
                      FormatNumber(100 * Num(At(r, "wrong_colour_share")), 3),
                      ok ? BadgeHtml(Status::kOk)
                         : BadgeHtml(Status::kFailed, "failed") + " " +
                               HtmlEscape(Str(At(r, "failed_stage")) + ": " +
                                          Str(At(r, "message")))});
  }
  return t.Render();
}

std::string SummarySection(const YAML::Node& summary, RunReportSummary* out) {
  std::string html;
  if (!summary) {
    out->missing.push_back("summary: run.yaml not found");
    html += Missing(
        "run.yaml not found: this folder was not written by mmcal calibrate "
        "or mmcal demo of this version; the stages below are shown from "
        "their own files.");
    return html;
  }
  HtmlTable inputs;
  inputs.headers = {"item", "value"};
  inputs.rows = {
      {"dataset", HtmlEscape(Str(At(summary, "dataset")))},
      {"software", HtmlEscape(Str(At(At(summary, "software"), "name")) + " " +
                              Str(At(At(summary, "software"), "version")))},
      {"date (UTC)", HtmlEscape(Str(At(summary, "date_utc")))},
      {"threads", HtmlEscape(Str(At(summary, "threads")))},
      {"total time",
       HtmlEscape(FormatNumber(Num(At(summary, "total_time_s")), 3) + " s")}};
  html += inputs.Render();
  HtmlTable stages;
  stages.caption =
      "Each stage in the order it ran; a stage after a failed "
      "one is skipped.";
  stages.headers = {"stage", "status", HeaderWithUnit("time", "s"), "note"};
  stages.numeric = {false, false, true, false};
  for (const YAML::Node& s : At(summary, "stages")) {
    const std::string status = Str(At(s, "status"), "skipped");
    stages.rows.push_back({HtmlEscape(Str(At(s, "name"))),
                           BadgeHtml(StageStatus(status), status),
                           FormatNumber(Num(At(s, "time_s")), 3),
                           HtmlEscape(Str(At(s, "message")))});
  }
  html += stages.Render();
  if (At(summary, "results") && At(summary, "results").size() > 0) {
    html += ResultsTable(At(summary, "results"));
  }
  if (Num(At(summary, "status"), 0) != 0) {
    html += "<p>" + BadgeHtml(Status::kFailed, "run failed") + " at " +
            HtmlEscape(Str(At(summary, "failed_stage")) + ": " +
                       Str(At(summary, "message"))) +
            "</p>\n";
  }
  return html;
}

// --- Stereo: stereo/stereo.yaml and corner_residuals.csv.

struct CornerRow {
  std::string view, camera;
  Eigen::Vector2d px, residual_px;
  bool inlier = true;
};

// corner_residuals.csv (docs/formats.md); rows that do not parse are
// skipped and counted.
std::vector<CornerRow> ReadCornerResiduals(const fs::path& path,
                                           int* bad_rows) {
  std::vector<CornerRow> rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) f.push_back(cell);
    try {
      if (f.size() < 8) throw std::invalid_argument("short row");
      CornerRow r;
      r.view = f[0];
      r.camera = f[1];
      r.px = Eigen::Vector2d(std::stod(f[3]), std::stod(f[4]));
      r.residual_px = Eigen::Vector2d(std::stod(f[5]), std::stod(f[6]));
      r.inlier = f[7] == "1";
      rows.push_back(r);
    } catch (const std::exception&) {
      ++*bad_rows;
    }
  }
  return rows;
}

CameraIntrinsics ReadCamera(const YAML::Node& n) {
  CameraIntrinsics c;
  c.width = Count(At(n, "image_width"), kMaxImageSidePx);
  c.height = Count(At(n, "image_height"), kMaxImageSidePx);
  const std::vector<double> p = Nums(At(n, "intrinsics"));
  for (std::size_t k = 0; k < p.size() && k < c.params.size(); ++k) {
    c.params[k] = p[k];
  }
  return c;
}

// The stereo parameters with their sigmas: intrinsics in their own units,
// the rotation in deg and the translation in mm for people.
std::vector<ParameterRow> StereoParameters(const YAML::Node& stereo,
                                           const Uncertainty& u) {
  const std::vector<std::string> order = {"fx", "fy", "cx", "cy", "k1",
                                          "k2", "p1", "p2", "k3"};
  std::vector<ParameterRow> rows;
  for (const char* side : {"left", "right"}) {
    const std::vector<double> p =
        Nums(At(At(At(stereo, "cameras"), side), "intrinsics"));
    for (std::size_t k = 0; k < order.size() && k < p.size(); ++k) {
      ParameterRow r{std::string(side) + "_" + order[k], p[k], std::nan(""),
                     k < 4 ? "px" : "unitless"};
      const int i = u.IndexOf(r.name);
      if (i >= 0 && i < static_cast<int>(u.sigma.size())) r.sigma = u.sigma[i];
      rows.push_back(r);
    }
  }
  const std::vector<ParameterRow> pose =
      PoseParameters(At(stereo, "right_from_left"), "right_from_left_", u);
  rows.insert(rows.end(), pose.begin(), pose.end());
  return rows;
}

// The 1-sigma (px, the larger axis) of the reprojection of a fixed ray
// through each cell's centre under the camera's intrinsics covariance
// `cov` (9 x 9, parameter order), as mrcal maps its projection
// uncertainty; NaN where the lens does not invert.
std::vector<double> ProjectionSigmaMap(const CameraIntrinsics& camera,
                                       const Eigen::Matrix<double, 9, 9>& cov) {
  std::vector<double> map;
  const double fold = FoldRadius(camera);
  for (int r = 0; r < kUncertaintyCellsV; ++r) {
    for (int c = 0; c < kUncertaintyCellsU; ++c) {
      const Eigen::Vector2d q(
          (c + 0.5) * camera.width / kUncertaintyCellsU - 0.5,
          (r + 0.5) * camera.height / kUncertaintyCellsV - 0.5);
      const std::optional<Eigen::Vector2d> xy = camera.Unproject(q, fold);
      if (!xy) {
        map.push_back(std::nan(""));
        continue;
      }
      const Eigen::Vector3d ray(xy->x(), xy->y(), 1.0);
      Eigen::Matrix<double, 2, 9> jac;
      bool ok = true;
      for (int k = 0; k < 9 && ok; ++k) {
        const double h = 1e-6 * std::max(1.0, std::abs(camera.params[k]));
        CameraIntrinsics plus = camera, minus = camera;
        plus.params[k] += h;
        minus.params[k] -= h;
        const auto a = plus.Project(ray), b = minus.Project(ray);
        ok = a && b;
        if (ok) jac.col(k) = (*a - *b) / (2 * h);
      }
      if (!ok) {
        map.push_back(std::nan(""));
        continue;
      }
      const Eigen::Matrix2d c2 = jac * cov * jac.transpose();
      const auto eig = SymmetricEigen<Eigen::Matrix2d>(c2);
      map.push_back(std::sqrt(std::max(eig.eigenvalues()(1), 0.0)));
    }
  }
  return map;
}

std::string StereoResidualPlots(const std::vector<CornerRow>& corners,
                                const YAML::Node& stereo) {
  std::string html;
  std::vector<double> du, dv;
  std::map<std::string, std::pair<double, int>> sums[2];  // left, right
  std::vector<std::string> views;
  for (const CornerRow& c : corners) {
    if (std::find(views.begin(), views.end(), c.view) == views.end()) {
      views.push_back(c.view);
    }
    if (!c.inlier) continue;
    du.push_back(c.residual_px.x());
    dv.push_back(c.residual_px.y());
    auto& s = sums[c.camera == "right"][c.view];
    s.first += c.residual_px.squaredNorm();
    s.second += 1;
  }
  html += FigureHtml(
      AsPlot(HistogramSvg("Corner residuals, u", "du (px)", du, 60, true)),
      "The used corners' residual along u with the normal of their mean and "
      "sigma: good is a bell centred on 0 whose sigma is the corner noise "
      "(a few tenths of a px on real images); heavy tails mean outliers.");
  html += FigureHtml(
      AsPlot(HistogramSvg("Corner residuals, v", "dv (px)", dv, 60, true)),
      "The same along v: it should match u's.");
  std::vector<BarSeries> series(2);
  series[0].label = "left";
  series[1].label = "right";
  for (const std::string& v : views) {
    for (int cam = 0; cam < 2; ++cam) {
      const auto it = sums[cam].find(v);
      series[cam].values.push_back(
          it == sums[cam].end() || it->second.second == 0
              ? std::nan("")
              : std::sqrt(it->second.first / it->second.second));
    }
  }
  html += FigureHtml(
      AsPlot(BarsSvg("RMS residual per view", "board view (left image name)",
                     "RMS per point (px)", views, series)),
      "Each board view's RMS per point in each camera: good is every bar of "
      "about the same height; one tall bar is a view to look at (blur, a "
      "bent board, a wrong detection).");
  for (const char* side : {"left", "right"}) {
    const CameraIntrinsics camera = ReadCamera(At(At(stereo, "cameras"), side));
    std::vector<ImagePoint> points;
    for (const CornerRow& c : corners) {
      if (c.camera != side) continue;
      points.push_back({c.px, c.residual_px, !c.inlier});
    }
    html += FigureHtml(
        AsPlot(VectorsOverImageSvg(
            std::string("Residual vectors, ") + side + " camera", camera.width,
            camera.height, points, 200)),
        "Each corner's residual (predicted minus observed), magnified: good "
        "is short arrows pointing every way; arrows that line up in a region "
        "are a lens model that does not fit there. Red: rejected corners.");
    html += FigureHtml(
        AsPlot(CoverageSvg(std::string("Board coverage, ") + side + " camera",
                           camera.width, camera.height, points)),
        "Where corners were seen: good is the whole image covered, corners "
        "included (the distortion is only known where corners were); red "
        "crosses are the rejected corners.");
  }
  return html;
}

std::string StereoSection(const RunFiles& run, RunReportSummary* out) {
  std::string why;
  const YAML::Node stereo = LoadYaml(run, "stereo/stereo.yaml", &why);
  if (!stereo) {
    out->missing.push_back("stereo: " + why);
    return Missing(why + ": the stereo stage did not run or did not finish.");
  }
  std::string html;
  const YAML::Node solve = At(stereo, "solve");
  html += VerdictLine(solve);
  HtmlTable figures;
  figures.headers = {"figure", "value", "unit"};
  figures.numeric = {false, true, false};
  const std::vector<std::tuple<const char*, const char*, const char*>> keys = {
      {"views (left / right / both)", "", ""},
      {"corners used", "num_corners_used", ""},
      {"corners rejected", "num_corners_rejected", ""},
      {"RMS per point, both cameras", "rms_reproj_px_per_point", "px"},
      {"RMS per point, left", "rms_reproj_px_per_point_left", "px"},
      {"RMS per point, right", "rms_reproj_px_per_point_right", "px"},
      {"solve time", "solve_time_s", "s"},
      {"covariance time", "covariance_time_s", "s"}};
  for (const auto& [label, key, unit] : keys) {
    const std::string value =
        std::string(key).empty() ? Str(At(solve, "num_views_left")) + " / " +
                                       Str(At(solve, "num_views_right")) +
                                       " / " + Str(At(solve, "num_views_both"))
        : std::string(unit).empty() ? Str(At(solve, key), "-")
                                    : FormatNumber(Num(At(solve, key)), 4);
    figures.rows.push_back({label, HtmlEscape(value), unit});
  }
  html += figures.Render();
  const Uncertainty u = ReadUncertainty(At(stereo, "uncertainty"));
  html += ParameterTable(
      StereoParameters(stereo, u),
      "The stereo pair's parameters with their 1-sigma from the "
      "calibration's covariance" +
          std::string(u.ok ? "." : " (no covariance: " + u.message + ")."));
  if (u.ok && u.correlation.rows() > 0) {
    html += FigureHtml(
        AsPlot(CorrelationHeatmapSvg("Correlation of the stereo parameters",
                                     u.names, u.correlation)),
        "Good is a pale matrix off the diagonal: strong colours are "
        "parameters the boards did not separate (fx with fy is expected; "
        "k1 with k2 with k3 is common).");
    // Projection uncertainty of each camera from its intrinsics' block.
    for (const char* side : {"left", "right"}) {
      const int i0 = u.IndexOf(std::string(side) + "_fx");
      if (i0 < 0 || i0 + 9 > u.covariance.rows()) continue;
      const CameraIntrinsics camera =
          ReadCamera(At(At(stereo, "cameras"), side));
      if (camera.width <= 0 || camera.height <= 0) continue;
      const Eigen::Matrix<double, 9, 9> cov = u.covariance.block<9, 9>(i0, i0);
      html += FigureHtml(
          AsPlot(ScalarMapSvg(
              std::string("Projection uncertainty, ") + side + " camera",
              camera.width, camera.height, kUncertaintyCellsU,
              kUncertaintyCellsV, ProjectionSigmaMap(camera, cov), "px")),
          "The 1-sigma (larger axis) of where a fixed ray in the camera's "
          "frame lands in the image, from this camera's intrinsics "
          "covariance alone (the focal lengths' and principal point's sigmas "
          "set its floor): good is small and even; it grows where no board "
          "corner was seen, usually the image's corners.");
    }
  }
  if (!run.Has("stereo/corner_residuals.csv")) {
    out->missing.push_back("stereo: stereo/corner_residuals.csv not found");
    html +=
        Missing("stereo/corner_residuals.csv not found: no residual plots.");
  } else {
    int bad_rows = 0;
    const std::vector<CornerRow> corners =
        ReadCornerResiduals(run.Path("stereo/corner_residuals.csv"), &bad_rows);
    if (bad_rows > 0) {
      html += Para(std::to_string(bad_rows) +
                   " rows of corner_residuals.csv could not be read.");
    }
    html += StereoResidualPlots(corners, stereo);
  }
  if (At(At(stereo, "solve"), "rejected_corners") &&
      At(At(stereo, "solve"), "rejected_corners").size() > 0) {
    HtmlTable rejected;
    rejected.caption = "The corners the k-sigma rejection left out.";
    rejected.headers = {"view", "camera", "corner id",
                        HeaderWithUnit("residual", "px")};
    rejected.numeric = {false, false, true, true};
    for (const YAML::Node& c : At(At(stereo, "solve"), "rejected_corners")) {
      rejected.rows.push_back({HtmlEscape(Str(At(c, "view"))),
                               HtmlEscape(Str(At(c, "camera"))),
                               HtmlEscape(Str(At(c, "corner_id"))),
                               FormatNumber(Num(At(c, "residual_px")), 3)});
    }
    html += rejected.Render();
  }
  return html;
}

// --- Axis offset: axis.yaml (docs/axis-calibration.md).

std::string AxisSection(const RunFiles& run, RunReportSummary* out) {
  std::string why;
  const YAML::Node axis = LoadYaml(run, "axis.yaml", &why);
  if (!axis) {
    out->missing.push_back("axis: " + why);
    return Missing(why + ": the axis stage did not run or did not finish.");
  }
  std::string html;
  html += VerdictLine(axis);
  std::vector<ParameterRow> rows;
  for (const YAML::Node& p : At(axis, "estimated")) {
    rows.push_back({Str(At(p, "name")), Num(At(p, "display_value")),
                    Num(At(p, "display_sigma")), Str(At(p, "display_unit"))});
  }
  for (const YAML::Node& p : At(axis, "fixed")) {
    rows.push_back({Str(At(p, "name")) + " (fixed: " + Str(At(p, "why")) + ")",
                    Num(At(p, "value")), std::nan(""), Str(At(p, "unit"))});
  }
  html += ParameterTable(rows,
                         "The lidar's mount on the servo axis, 1-sigma from "
                         "the calibration's covariance; the gauge's "
                         "parameters are fixed.");
  const YAML::Node planarity = At(axis, "planarity");
  if (planarity && At(planarity, "planes")) {
    std::vector<std::string> names;
    std::vector<BarSeries> series(3);
    series[0].label = "before (eq. 2 cloud)";
    series[1].label = "after (calibrated)";
    series[2].label = "expected from the range noise";
    int k = 0;
    for (const YAML::Node& p : At(planarity, "planes")) {
      names.push_back("plane " + std::to_string(k++) + " (" +
                      Str(At(p, "points")) + " pts)");
      series[0].values.push_back(1e3 * Num(At(p, "rms_before_m")));
      series[1].values.push_back(1e3 * Num(At(p, "rms_after_m")));
      series[2].values.push_back(1e3 * Num(At(p, "expected_rms_m")));
    }
    html += FigureHtml(
        AsPlot(BarsSvg("Planarity of the room's planes", "plane (its returns)",
                       "RMS distance (mm)", names, series)),
        "Each plane's RMS distance of its returns before and after the axis "
        "calibration: good is 'after' down at the range noise's expected "
        "RMS; 'after' well above it is a plane that is not flat or a mount "
        "the model does not hold.");
  }
  // Each plane's distances before and after (axis.yaml's per-plane
  // histograms, when the file has them).
  int k = 0;
  for (const YAML::Node& p : At(planarity, "planes")) {
    const YAML::Node h = At(p, "residual_histogram");
    const double lo_m = Num(At(h, "lo_m")), bin_m = Num(At(h, "bin_m"));
    ++k;
    if (!h || !std::isfinite(lo_m) || !(bin_m > 0)) continue;
    const auto counts = [&](const char* key) {
      std::vector<int> c;
      for (const YAML::Node& v : At(h, key))
        c.push_back(Count(v, kMaxBinCount));
      return c;
    };
    html += FigureHtml(
        AsPlot(BinnedHistogramSvg(
            "Plane " + std::to_string(k - 1) + ": distances to the plane",
            "signed distance (mm)", 1e3 * lo_m, 1e3 * bin_m,
            {{"before (eq. 2 cloud)", counts("before")},
             {"after (calibrated)", counts("after")}})),
        "The plane's returns' signed distances before and after the axis "
        "calibration: good is 'after' one narrow bell centred on 0; a "
        "bell that is wide, skewed or split before and not after is the "
        "mount's error the calibration removed.");
  }
  const std::vector<double> eigenvalues =
      Nums(At(At(axis, "observability"), "eigenvalues_per_m2"));
  if (!eigenvalues.empty()) {
    SvgPlot plot;
    plot.title = "Information spectrum of the axis parameters";
    plot.x_label = "eigenvector (by ascending eigenvalue)";
    for (std::size_t k = 0; k < eigenvalues.size(); ++k) {
      plot.x_tick_labels.push_back(std::to_string(k + 1));
    }
    plot.y_label = "eigenvalue (1/m^2, log)";
    plot.log_y = true;
    plot.width_px = 640;
    plot.height_px = 300;
    SvgSeries s;
    s.label = "eigenvalue";
    for (std::size_t k = 0; k < eigenvalues.size(); ++k) {
      s.x.push_back(static_cast<double>(k));
      s.y.push_back(eigenvalues[k]);
    }
    plot.series.push_back(s);
    html += FigureHtml(
        AsPlot(RenderSvgPlot(plot)),
        "The eigenvalues of the axis problem's information matrix: good is "
        "every one well above zero (each direction determined); one many "
        "decades below the others is a combination the scene cannot fix, "
        "named in axis.yaml's observability.unobservable.");
  }
  return html;
}

// --- Extrinsic: extrinsic.yaml and extrinsic_overlays/.

// A PNG of the run as an <img>, shrunk to kMaxOverlayWidthPx.
std::string ImageHtml(const fs::path& path, const std::string& alt) {
  cv::Mat image = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (image.empty()) return Missing(path.filename().string() + " unreadable");
  if (image.cols > kMaxOverlayWidthPx) {
    const double f = static_cast<double>(kMaxOverlayWidthPx) / image.cols;
    cv::resize(image, image, cv::Size(), f, f, cv::INTER_AREA);
  }
  std::vector<uint8_t> png;
  cv::imencode(".png", image, png);
  return "<img class=\"overlay\" alt=\"" + HtmlEscape(alt) +
         "\" src=\"data:image/png;base64," + Base64(png.data(), png.size()) +
         "\">";
}

std::string BallsTable(const YAML::Node& balls) {
  HtmlTable t;
  t.caption = "Each matched ball as the two sensors found it.";
  t.headers = {"ball",
               HeaderWithUnit("lidar centre (x, y, z)", "m"),
               HeaderWithUnit("lidar 1-sigma (largest)", "mm"),
               "lidar returns",
               HeaderWithUnit("left image centre (u, v)", "px"),
               HeaderWithUnit("left 1-sigma", "px"),
               HeaderWithUnit("right image centre (u, v)", "px"),
               HeaderWithUnit("Horn residual", "mm")};
  t.numeric = {false, true, true, true, true, true, true, true};
  const auto triple = [](const Eigen::Vector3d& v) {
    return FormatNumber(v.x(), 5) + ", " + FormatNumber(v.y(), 5) + ", " +
           FormatNumber(v.z(), 5);
  };
  const auto pair = [](const std::vector<double>& v) {
    return v.size() == 2 ? FormatNumber(v[0], 5) + ", " + FormatNumber(v[1], 5)
                         : std::string("-");
  };
  for (const YAML::Node& b : balls) {
    const std::vector<double> cov = Nums(At(b, "covariance_m2"));
    double sigma_mm = std::nan("");
    if (cov.size() == 9) {
      const Eigen::Matrix3d c = Square(cov, 3);
      const auto eig = SymmetricEigen<Eigen::Matrix3d>(c);
      sigma_mm = 1e3 * std::sqrt(std::max(eig.eigenvalues()(2), 0.0));
    }
    t.rows.push_back({HtmlEscape(Str(At(b, "name"))),
                      triple(Vec3(At(b, "centre_in_cloud_m"))),
                      FormatNumber(sigma_mm, 3),
                      HtmlEscape(Str(At(b, "num_lidar_points"))),
                      pair(Nums(At(b, "centre_left_px"))),
                      FormatNumber(Num(At(b, "centre_left_sigma_px")), 3),
                      pair(Nums(At(b, "centre_right_px"))),
                      FormatNumber(1e3 * Num(At(b, "horn_residual_m")), 3)});
  }
  return t.Render();
}

std::string ExtrinsicPlots(const YAML::Node& e) {
  std::string html;
  const YAML::Node balls = At(At(e, "measurements"), "balls");
  std::vector<std::string> names;
  std::vector<BarSeries> series(2);
  series[0].label = "solve: estimated centre - lidar centre";
  series[1].label = "Horn: camera centre - lidar centre";
  for (const YAML::Node& b : balls) {
    names.push_back(Str(At(b, "name")));
    series[0].values.push_back(1e3 *
                               (Vec3(At(b, "estimated_centre_in_cloud_m")) -
                                Vec3(At(b, "centre_in_cloud_m")))
                                   .norm());
    series[1].values.push_back(1e3 * Num(At(b, "horn_residual_m")));
  }
  if (!names.empty()) {
    html += FigureHtml(
        AsPlot(BarsSvg("Alignment residual per ball", "ball", "distance (mm)",
                       names, series)),
        "How far each ball's lidar centre is from where the solve (and "
        "Horn's closed form) puts it: good is every bar within a few mm and "
        "none standing out; one tall bar is a bad detection or a wrong "
        "match.");
  }
  const YAML::Node tapes = At(At(e, "solve"), "tape_residuals");
  if (tapes && tapes.size() > 0) {
    std::vector<std::string> pairs;
    BarSeries residual{"|estimated - taped|", {}};
    for (const YAML::Node& t : tapes) {
      const YAML::Node ab = At(t, "balls");
      pairs.push_back(ab && ab.size() == 2 ? Str(ab[0]) + "-" + Str(ab[1])
                                           : "?");
      residual.values.push_back(1e3 * std::abs(Num(At(t, "residual_m"))));
    }
    html += FigureHtml(
        AsPlot(BarsSvg("Tape residuals (ball pairs)", "ball pair (tape ids)",
                       "residual (mm)", pairs, {residual})),
        "Each tape-measured ball distance against the solve's: good is "
        "within the tape's 1 mm; more is a misread tape or a wrong ball "
        "label.");
  }
  return html;
}

std::string ExtrinsicSection(const RunFiles& run, RunReportSummary* out) {
  std::string why;
  const YAML::Node e = LoadYaml(run, "extrinsic.yaml", &why);
  if (!e) {
    out->missing.push_back("extrinsic: " + why);
    return Missing(why +
                   ": the extrinsic stage did not run or failed (see "
                   "the stages above).");
  }
  std::string html;
  const YAML::Node solve = At(e, "solve");
  html += VerdictLine(solve);
  const Uncertainty u = ReadUncertainty(At(e, "uncertainty"));
  html += ParameterTable(
      PoseParameters(At(e, "left_from_cloud"), "left_from_cloud_", u),
      "left_from_cloud (p_in_left = R p_in_cloud + t) with its 1-sigma" +
          std::string(u.ok ? " (the axis's and the stereo pair's shares "
                             "carried when measurements say so)."
                           : " (no covariance)."));
  HtmlTable rms;
  rms.headers = {"residual", "RMS", "unit"};
  rms.numeric = {false, true, false};
  rms.rows = {{"ball image centres, left",
               FormatNumber(Num(At(solve, "rms_image_left_px"))), "px"},
              {"ball image centres, right",
               FormatNumber(Num(At(solve, "rms_image_right_px"))), "px"},
              {"lidar ball centres",
               FormatNumber(1e3 * Num(At(solve, "rms_lidar_m"))), "mm"},
              {"balls on their walls",
               FormatNumber(1e3 * Num(At(solve, "rms_wall_m"))), "mm"},
              {"tape distances",
               FormatNumber(1e3 * Num(At(solve, "rms_tape_m"))), "mm"}};
  html += rms.Render();
  if (At(At(e, "measurements"), "balls"))
    html += BallsTable(At(At(e, "measurements"), "balls"));
  html += ExtrinsicPlots(e);
  for (const char* side : {"left", "right"}) {
    const std::string name = std::string("extrinsic_overlays/") + side + ".png";
    if (!run.Has(name)) continue;
    html += FigureHtml(
        ImageHtml(run.Path(name), side),
        std::string("The balls drawn over the ") + side +
            " scene image: where the image detector found them and where "
            "the lidar's centres project through the extrinsic; good is the "
            "two marks on each other.");
  }
  return html;
}

// --- Colour and evaluation: coloured.ply, evaluation.yaml.

// Float32 little-endian bytes of `values` (x86-64 and ARM64 are little
// endian; the viewer reads them so).
template <typename T>
std::string Base64Of(const std::vector<T>& values) {
  return Base64(values.data(), values.size() * sizeof(T));
}

// The distance of each of `points` (cloud frame) to the nearest reference
// point under ref_from_cloud; empty when the reference cannot be read.
std::vector<float> ReferenceDistances(
    const std::vector<Eigen::Vector3f>& points, const YAML::Node& evaluation,
    const RunFiles& run, std::string* note) {
  std::string reference = Str(At(At(evaluation, "inputs"), "reference"));
  if (reference.empty()) {
    *note = "evaluation.yaml names no reference";
    return {};
  }
  if (!fs::exists(reference) && fs::exists(run.dir / reference)) {
    reference = (run.dir / reference).string();
  }
  if (!fs::is_regular_file(reference)) {
    *note = "the reference " + reference + " is not there";
    return {};
  }
  const YAML::Node pose = At(evaluation, "ref_from_cloud");
  const Eigen::Vector3d rv = Vec3(At(pose, "rotation_vector_rad"));
  const Eigen::Vector3d t = Vec3(At(pose, "translation_m"));
  if (!rv.allFinite() || !t.allFinite()) {
    *note = "evaluation.yaml has no ref_from_cloud";
    return {};
  }
  const Eigen::Matrix3d r =
      rv.norm() > 0 ? Eigen::AngleAxisd(rv.norm(), rv.normalized()).matrix()
                    : Eigen::Matrix3d::Identity();
  PointCloud ref;
  try {
    ref = ReadPointCloud(reference);
  } catch (const InputError& e) {
    *note = std::string("the reference could not be read: ") + e.what();
    return {};
  }
  const KdTree3d tree(ref.PointsAsDouble());
  std::vector<float> out(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    double d2 = 0;
    tree.Nearest(r * points[i].cast<double>() + t, &d2);
    out[i] = static_cast<float>(std::sqrt(d2));
  }
  *note = "nearest-neighbour distance to " + reference +
          " after the evaluation's registration";
  return out;
}

std::string EvaluationTable(const YAML::Node& evaluation) {
  HtmlTable t;
  t.caption = "The coloured cloud against the reference (evaluation.yaml).";
  t.headers = {"distances",
               "points",
               HeaderWithUnit("RMSE", "mm"),
               HeaderWithUnit("MAE", "mm"),
               HeaderWithUnit("STD", "mm"),
               HeaderWithUnit("bias", "mm"),
               HeaderWithUnit("p90", "mm"),
               HeaderWithUnit("max", "mm")};
  t.numeric = {false, true, true, true, true, true, true, true};
  for (const auto& kv : evaluation) {
    const YAML::Node d = kv.second;
    if (!d.IsMap() || !At(d, "rmse_m")) continue;
    t.rows.push_back({HtmlEscape(Str(kv.first, "?")),
                      HtmlEscape(Str(At(d, "count"))),
                      FormatNumber(1e3 * Num(At(d, "rmse_m"))),
                      FormatNumber(1e3 * Num(At(d, "mae_m"))),
                      FormatNumber(1e3 * Num(At(d, "std_m"))),
                      FormatNumber(1e3 * Num(At(d, "bias_m"))),
                      FormatNumber(1e3 * Num(At(d, "p90_m"))),
                      FormatNumber(1e3 * Num(At(d, "max_m")))});
  }
  std::string html = t.Render();
  const YAML::Node density = At(evaluation, "density");
  if (density) {
    HtmlTable dt;
    dt.caption =
        "Surface density (points per m^2 in a disc on the local "
        "tangent plane, median over a seeded sample).";
    dt.headers = {"region", HeaderWithUnit("median", "points/m^2"),
                  HeaderWithUnit("p10", "points/m^2"),
                  HeaderWithUnit("p90", "points/m^2"), "samples"};
    dt.numeric = {false, true, true, true, true};
    for (const auto& kv : density) {
      const YAML::Node d = kv.second;
      if (!d.IsMap() || !At(d, "median_points_per_m2")) continue;
      dt.rows.push_back({HtmlEscape(Str(kv.first, "?")),
                         FormatNumber(Num(At(d, "median_points_per_m2")), 5),
                         FormatNumber(Num(At(d, "p10_points_per_m2")), 5),
                         FormatNumber(Num(At(d, "p90_points_per_m2")), 5),
                         HtmlEscape(Str(At(d, "samples")))});
    }
    html += dt.Render();
  }
  return html;
}

std::string ColourSection(const RunFiles& run, const RunReportOptions& options,
                          RunReportSummary* out) {
  if (!run.Has("coloured.ply")) {
    out->missing.push_back("colour: coloured.ply not found");
    return Missing("coloured.ply not found: the colour stage did not run.");
  }
  PointCloud cloud;
  try {
    cloud = ReadPointCloud(run.Path("coloured.ply").string());
  } catch (const InputError& e) {
    out->missing.push_back(std::string("colour: ") + e.what());
    return Missing(std::string("coloured.ply could not be read: ") + e.what());
  }
  // The view shows the points the camera coloured (flag 0; every point of
  // a cloud without the colouriser's flag), a regular subsample of them.
  const std::size_t n = cloud.size();
  const ScalarField* sigma_field = cloud.FindScalar("sigma");
  const ScalarField* flag_field = cloud.FindScalar("flag");
  std::vector<std::size_t> coloured;
  for (std::size_t i = 0; i < n; ++i) {
    if (cloud.xyz[i].allFinite() &&
        (!flag_field || flag_field->Value(i) == 0)) {
      coloured.push_back(i);
    }
  }
  const std::size_t stride = std::max<std::size_t>(
      1, (coloured.size() + options.max_cloud_points - 1) /
             options.max_cloud_points);
  std::vector<Eigen::Vector3f> shown;
  std::vector<float> positions, sigma;
  std::vector<uint8_t> rgb;
  for (std::size_t j = 0; j < coloured.size(); j += stride) {
    const std::size_t i = coloured[j];
    shown.push_back(cloud.xyz[i]);
    for (int k = 0; k < 3; ++k) positions.push_back(cloud.xyz[i](k));
    if (cloud.has_rgb() && i < cloud.rgb.size()) {
      rgb.insert(rgb.end(), cloud.rgb[i].begin(), cloud.rgb[i].end());
    }
    if (sigma_field) sigma.push_back(static_cast<float>(sigma_field->Value(i)));
  }
  std::string why;
  const YAML::Node evaluation = LoadYaml(run, "evaluation.yaml", &why);
  std::string error_note = why;
  std::vector<float> errors;
  if (evaluation && options.point_errors) {
    errors = ReferenceDistances(shown, evaluation, run, &error_note);
  }
  std::string json = "{\"count\": " + std::to_string(shown.size()) +
                     ", \"positions\": \"" + Base64Of(positions) + "\"";
  if (rgb.size() == 3 * shown.size())
    json += ", \"rgb\": \"" + Base64Of(rgb) + "\"";
  if (errors.size() == shown.size()) {
    json += ", \"error_m\": \"" + Base64Of(errors) + "\"";
  }
  if (sigma.size() == shown.size()) {
    json += ", \"sigma_px\": \"" + Base64Of(sigma) + "\"";
  }
  json += ", \"frame\": \"cloud\", \"units\": \"m\"}";
  std::string html = FigureHtml(
      "<div class=\"cloud-view\" data-cloud=\"cloud-coloured\"></div>",
      "The points the camera coloured (" + std::to_string(shown.size()) +
          " shown of " + std::to_string(coloured.size()) + ", every " +
          std::to_string(stride) + (stride == 1 ? "" : "-th") +
          " point; the cloud has " + std::to_string(n) +
          "): drag to orbit, scroll to zoom; colour by RGB, by the error "
          "against the reference or by each point's colour sigma. Good is "
          "colours on the right surfaces, edges included.");
  html += "<script type=\"application/json\" id=\"cloud-coloured\">" + json +
          "</script>\n";
  ++out->num_views;
  if (!errors.empty()) {
    std::vector<double> mm;
    for (const float e : errors) mm.push_back(1e3 * e);
    // The histogram up to the 99th percentile: a few far points (the
    // evaluation's outliers) would squeeze the rest into one bin.
    std::vector<double> sorted = mm;
    std::sort(sorted.begin(), sorted.end());
    const double p99 = sorted.empty() ? 0 : sorted[sorted.size() * 99 / 100];
    mm.erase(
        std::remove_if(mm.begin(), mm.end(), [&](double v) { return v > p99; }),
        mm.end());
    html += FigureHtml(
        AsPlot(HistogramSvg("Distance to the reference (coloured points)",
                            "nearest-neighbour distance (mm)", mm, 60, false)),
        "Each shown coloured point's distance to the reference cloud, up to "
        "the 99th percentile (" +
            error_note +
            "): good is a peak near the lidar's range noise and a short "
            "tail; a second bump is a misplaced surface.");
  } else {
    html += Para("No per-point errors: " + error_note + ".");
  }
  if (evaluation) {
    html += EvaluationTable(evaluation);
  } else {
    out->missing.push_back("evaluation: " + why);
    html += Missing(why + ": the run had no reference cloud to evaluate.");
  }
  return html;
}

// --- Sweeps and Monte Carlo runs: their summary and the plots they drew.

bool IsStudyFolder(const RunFiles& run) {
  return run.Has("summary.yaml") &&
         (run.Has("sweep.csv") || run.Has("montecarlo.csv"));
}

std::string StudySection(const RunFiles& run, RunReportSummary* out) {
  std::string html;
  std::vector<fs::path> svgs;
  for (const fs::directory_entry& e : fs::directory_iterator(run.dir)) {
    if (e.is_regular_file() && e.path().extension() == ".svg") {
      svgs.push_back(e.path());
    }
  }
  std::sort(svgs.begin(), svgs.end());
  const std::string kind =
      run.Has("montecarlo.csv") ? "Monte Carlo run" : "sweep";
  html += Para(
      "This folder is a " + kind + " (" +
      std::string(run.Has("montecarlo.csv") ? "montecarlo.csv" : "sweep.csv") +
      ", summary.yaml; docs/sensitivity.md). Its " +
      std::to_string(svgs.size()) + " plots follow.");
  for (const fs::path& p : svgs) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    std::string svg = ss.str();
    const std::size_t start = svg.find("<svg");
    if (start == std::string::npos) continue;
    html += FigureHtml(
        AsPlot(svg.substr(start)),
        p.filename().string() +
            ": each value's runs (errors, sigmas or NEES against its "
            "chi-square band); good is the NEES inside its band and the "
            "errors within the sigmas.");
  }
  if (svgs.empty()) out->missing.push_back("study: no plots in the folder");
  return html;
}

}  // namespace

bool RunReportOptions::Check(std::string* why) const {
  const auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (run_dir.empty()) return fail("run_dir: expected a run folder");
  if (max_cloud_points < 1000) {
    return fail("max_cloud_points: expected at least 1000");
  }
  return true;
}

std::string RunReportHtml(const RunReportOptions& options,
                          RunReportSummary* summary) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  if (!fs::is_directory(options.run_dir)) {
    throw InputError(options.run_dir, "RUN_DIR",
                     "a folder written by mmcal calibrate, demo, sweep or "
                     "montecarlo",
                     fs::exists(options.run_dir) ? "not a folder"
                                                 : "nothing (no such folder)");
  }
  RunFiles run{fs::path(options.run_dir)};
  ReportPage page;
  page.title = "mmcal report: " + fs::absolute(run.dir).filename().string();
  page.meta.push_back(
      {"run folder", HtmlEscape(fs::absolute(run.dir).string())});
  if (IsStudyFolder(run)) {
    page.sections.push_back({"Study", StudySection(run, summary)});
  } else {
    std::string summary_why;
    const YAML::Node run_yaml = LoadYaml(run, "run.yaml", &summary_why);
    if (run_yaml) {
      page.meta.push_back(
          {"status",
           Num(At(run_yaml, "status"), 0) == 0
               ? BadgeHtml(Status::kOk)
               : BadgeHtml(Status::kFailed,
                           "failed: " + Str(At(run_yaml, "failed_stage")))});
    }
    page.sections.push_back({"Summary", SummarySection(run_yaml, summary)});
    page.sections.push_back(
        {"Stereo calibration", StereoSection(run, summary)});
    page.sections.push_back({"Axis offset", AxisSection(run, summary)});
    page.sections.push_back(
        {"Lidar-camera extrinsic", ExtrinsicSection(run, summary)});
    page.sections.push_back(
        {"Colour and evaluation", ColourSection(run, options, summary)});
    page.has_cloud_view = summary->num_views > 0;
  }
  for (const ReportSection& s : page.sections) {
    summary->sections.push_back(s.title);
    summary->num_plots += CountPlots(s.html);
  }
  return page.Render();
}

RunReportSummary WriteRunReport(const RunReportOptions& options) {
  RunReportSummary summary;
  const std::string html = RunReportHtml(options, &summary);
  summary.out_path = options.out_path.empty()
                         ? (fs::path(options.run_dir) / "report.html").string()
                         : options.out_path;
  EnsureParentDirectory(summary.out_path);
  WriteFileAtomically(summary.out_path, html);
  summary.bytes = html.size();
  summary.ok = true;
  summary.message = "wrote " + summary.out_path + " (" +
                    std::to_string(summary.num_plots) + " plots, " +
                    std::to_string(summary.num_views) + " 3D view" +
                    (summary.num_views == 1 ? "" : "s") + ", " +
                    FormatNumber(summary.bytes / 1e6, 3) + " MB)";
  return summary;
}

}  // namespace mmcal
