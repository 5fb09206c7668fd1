#include "pipeline/design_sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/io/svg_plot.h"
#include "calib/io/yaml_util.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

std::string ValueText(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%g", v);
  return b;
}

const DesignProperty* FindProperty(const std::string& name) {
  for (const DesignProperty& p : DesignSweepProperties()) {
    if (name == p.name) return &p;
  }
  return nullptr;
}

std::string PropertyNames() {
  std::string names;
  for (const DesignProperty& p : DesignSweepProperties()) {
    names += (names.empty() ? "" : ", ") + std::string(p.name);
  }
  return names;
}

// A path of the spec, relative to the spec file's folder.
std::string BesideSpec(const std::string& spec, const std::string& path) {
  const fs::path p(path);
  return p.is_absolute() ? path : (fs::path(spec).parent_path() / p).string();
}

// --- One value's design ------------------------------------------------------

struct ValueDesign {
  double value = 0.0;
  std::string label;  // "<property>=<value>"
  CaptureDesign design;
  // When the value changes the scene or the rig: both, to be written into
  // OUT/designs/<label>/ (design's paths point there).
  bool own_files = false;
  SceneConfig scene;
  RigConfig rig;
};

// The wall a ball rests on: the rectangle whose plane lies its radius
// (within 2 mm) from the centre, with the centre over the rectangle; the
// nearest to touching when several do; -1 for a ball that rests on none.
int SupportingWall(const Scene& scene, const Sphere& ball) {
  constexpr double kTouchToleranceM = 0.002;
  int best = -1;
  double best_gap = kTouchToleranceM;
  for (size_t i = 0; i < scene.rectangles.size(); ++i) {
    const Rectangle& wall = scene.rectangles[i];
    const Eigen::Vector3d q = ball.centre_in_world - wall.centre_in_world;
    const double gap = std::abs(std::abs(q.dot(wall.Normal())) - ball.radius_m);
    if (gap <= best_gap && std::abs(q.dot(wall.u_axis)) <= wall.half_u_m &&
        std::abs(q.dot(wall.v_axis)) <= wall.half_v_m) {
      best = static_cast<int>(i);
      best_gap = gap;
    }
  }
  return best;
}

// The unit normal of `wall` on the side of `p`.
Eigen::Vector3d NormalTowards(const Rectangle& wall, const Eigen::Vector3d& p) {
  const Eigen::Vector3d n = wall.Normal().normalized();
  return n.dot(p - wall.centre_in_world) >= 0 ? n : Eigen::Vector3d(-n);
}

// Every ball given the radius `radius_m`, each still touching the wall it
// rests on (its centre moved along the wall's normal).
void SetBallRadius(double radius_m, Scene* scene) {
  for (Sphere& ball : scene->spheres) {
    const int wall = SupportingWall(*scene, ball);
    if (wall >= 0) {
      ball.centre_in_world +=
          (radius_m - ball.radius_m) *
          NormalTowards(scene->rectangles[wall], ball.centre_in_world);
    }
    ball.radius_m = radius_m;
  }
}

// The balls of each wall spread `scale` times as far from their centroid,
// in the wall's plane (balls on no wall stay); the wall a ball would leave
// named in *left_wall.
void SpreadBalls(double scale, Scene* scene, std::string* left_wall) {
  std::map<int, std::vector<int>> by_wall;
  for (size_t i = 0; i < scene->spheres.size(); ++i) {
    const int wall = SupportingWall(*scene, scene->spheres[i]);
    if (wall >= 0) by_wall[wall].push_back(static_cast<int>(i));
  }
  for (const auto& [w, balls] : by_wall) {
    const Rectangle& wall = scene->rectangles[w];
    const Eigen::Vector3d n = wall.Normal().normalized();
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (int i : balls) centroid += scene->spheres[i].centre_in_world;
    centroid /= static_cast<double>(balls.size());
    for (int i : balls) {
      Sphere& ball = scene->spheres[i];
      Eigen::Vector3d offset = ball.centre_in_world - centroid;
      const double along_normal = offset.dot(n);
      offset -= along_normal * n;  // in the plane
      ball.centre_in_world = centroid + along_normal * n + scale * offset;
      const Eigen::Vector3d q = ball.centre_in_world - wall.centre_in_world;
      if (left_wall->empty() &&
          (std::abs(q.dot(wall.u_axis)) > wall.half_u_m - ball.radius_m ||
           std::abs(q.dot(wall.v_axis)) > wall.half_v_m - ball.radius_m)) {
        *left_wall = "spheres[" + std::to_string(i) + "] would leave its wall";
      }
    }
  }
}

// The scene and rig of `v` changed for its value; throws InputError naming
// the spec's value when the scene cannot take it.
void ChangeSceneOrRig(const DesignSweepSpec& spec, const std::string& field,
                      ValueDesign* v) {
  const std::string& p = spec.property;
  RigConfig& rig = v->rig;
  SceneConfig& scene = v->scene;
  if (p == "num_balls") {
    const int n = static_cast<int>(v->value);
    const int have = static_cast<int>(scene.scene.spheres.size());
    if (n > have) {
      throw InputError(spec.path, field,
                       "at most " + std::to_string(have) +
                           " balls (the scene's: " + spec.base.scene_path + ")",
                       ValueText(v->value));
    }
    scene.scene.spheres.resize(n);
  } else if (p == "axis_offset_m") {
    Eigen::Vector3d& t = rig.servo_from_lidar.translation;
    const Eigen::Vector3d u = t.norm() > 0 ? Eigen::Vector3d(t.normalized())
                                           : Eigen::Vector3d::UnitX();
    t = v->value * u;
  } else if (p == "axis_mount_scale") {
    // The whole mount (offset and tilt) scaled: 0 is the paper's eq. 2
    // exactly true, 1 the rig file's mount.
    Rigid3d& mount = rig.servo_from_lidar;
    mount = Rigid3d::FromAngleAxis(
        v->value * QuaternionToRotationVector(mount.rotation),
        v->value * mount.translation);
  } else if (p == "lens_blur_px") {
    CameraRealism& r = rig.camera_realism;
    const double ratio = r.blur_sigma_centre_px > 0
                             ? r.blur_sigma_corner_px / r.blur_sigma_centre_px
                             : 1.0;
    r.blur_sigma_centre_px = v->value;
    r.blur_sigma_corner_px = ratio * v->value;
  } else if (p == "ball_radius_m") {
    SetBallRadius(v->value, &scene.scene);
  } else if (p == "ball_spread_scale") {
    std::string left_wall;
    SpreadBalls(v->value, &scene.scene, &left_wall);
    if (!left_wall.empty()) {
      throw InputError(
          spec.path, field,
          "a spread whose balls stay on their walls (" + left_wall + ")",
          ValueText(v->value));
    }
  } else if (p == "image_noise_scale") {
    // The photon model's noise at every grey level scaled by s: gain s^2
    // and read noise 1 / s (variance g L + (g r)^2 times s^2), and the full
    // well 1 / s^2 so that the sensor saturates at the same level.
    CameraRealism& r = rig.camera_realism;
    if (r.sensor_noise != SensorNoiseModel::kPhoton) {
      throw InputError(spec.path, "property",
                       "a rig with photon sensor noise for image_noise_scale "
                       "(camera_realism.sensor.model: photon; the rig's: " +
                           spec.base.rig_path + ")",
                       "image_noise_scale");
    }
    const double s2 = v->value * v->value;
    r.gain_dn_per_e *= s2;
    r.read_noise_e /= v->value;
    r.full_well_e /= s2;
    std::string why;
    if (!r.Check(&why)) {
      throw InputError(spec.path, field,
                       "a scale the sensor model can take (" + why + ")",
                       ValueText(v->value));
    }
  } else if (p == "rig_distance_m") {
    // Back from the corner along the left camera's optical axis.
    const Rigid3d world_from_left =
        scene.world_from_cloud * Inverse(rig.left_from_cloud);
    scene.world_from_cloud.translation -=
        v->value * (world_from_left.rotation * Eigen::Vector3d::UnitZ());
  } else {
    LOG(FATAL) << "property " << p << " has no design";
  }
  // The checks LoadSceneConfig(path, rig) makes of the written files, and
  // the board poses' placement, before anything is written.
  std::vector<Eigen::Vector3d> sensors;
  std::vector<std::string> names;
  for (const SensorCentre& c :
       SensorCentresInWorld(rig, scene.world_from_cloud)) {
    sensors.push_back(c.p_in_world);
    names.push_back(c.name);
  }
  SceneGeometryOptions options;
  options.sensor_names = names;
  std::vector<std::string> findings =
      ValidateSceneGeometry(scene.scene, sensors, options);
  if (findings.empty()) {
    try {
      BoardPosesInWorld(scene, rig);
    } catch (const InputError& e) {
      findings.push_back(e.what());
    }
  }
  if (!findings.empty()) {
    throw InputError(spec.path, field,
                     "a capture the scene can hold (" + findings.front() + ")",
                     ValueText(v->value));
  }
}

// The design of the spec's value `index`: the base's knobs changed, or its
// scene or rig (ChangeSceneOrRig; written later, WriteDesignFiles).
ValueDesign DesignOf(const DesignSweepSpec& spec, int index,
                     const std::string& out_dir) {
  ValueDesign v;
  v.value = spec.values[index];
  v.label = spec.property + "=" + ValueText(v.value);
  v.design = spec.base;
  CaptureDesign& d = v.design;
  const std::string& p = spec.property;
  if (p == "scans_per_stop") {
    d.scans_per_stop = static_cast<int>(v.value);
  } else if (p == "board_views") {
    d.max_board_views = static_cast<int>(v.value);
  } else if (p == "servo_step_counts") {
    d.servo_step_counts = static_cast<int>(v.value);
  } else if (p == "range_noise_scale") {
    d.range_noise_scale = v.value;
  } else if (p == "tape_sigma_m") {
    d.tape_sigma_m = v.value;
  } else {
    v.own_files = true;
    v.rig = LoadRig(spec.base.rig_path);
    v.scene = LoadSceneConfig(spec.base.scene_path, v.rig);
    ChangeSceneOrRig(spec, "values[" + std::to_string(index) + "]", &v);
    const fs::path dir = fs::path(out_dir) / "designs" / v.label;
    d.scene_path = (dir / "scene.yaml").string();
    d.rig_path = (dir / "rig.yaml").string();
  }
  return v;
}

void WriteDesignFiles(const ValueDesign& v) {
  if (!v.own_files) return;
  EnsureDirectory(fs::path(v.design.scene_path).parent_path().string());
  SaveRig(v.rig, v.design.rig_path);
  SaveScene(v.scene, v.design.scene_path);
}

std::vector<SeededRun> RunsOf(const DesignSweepSpec& spec,
                              const ValueDesign& v) {
  std::vector<SeededRun> runs;
  for (int k = 0; k < spec.seeds; ++k) {
    SeededRun r;
    r.property = spec.property;
    r.value = ValueText(v.value);
    r.seed = spec.first_seed + static_cast<uint64_t>(k);
    r.stem = v.label + "_seed_" + std::to_string(r.seed);
    r.design = v.design;
    runs.push_back(r);
  }
  return runs;
}

// --- Plots -------------------------------------------------------------------

std::string NeesPlot(const DesignSweepSpec& spec, const DesignSweepResult& r,
                     const std::string& block) {
  SvgPlot p;
  const DesignProperty* prop = FindProperty(spec.property);
  p.title = block + ": mean NEES against " + spec.property;
  p.x_label = spec.property + " (" + prop->unit + ")";
  p.y_label = "mean NEES";
  SvgSeries mean;
  mean.label = "mean NEES";
  mean.line = true;
  int dof = 0, runs = 0;
  double lo = 0, hi = 0;
  for (const auto& [value, s] : r.per_value) {
    for (const BlockSummary& b : s.blocks) {
      if (b.block != block || b.runs == 0) continue;
      mean.x.push_back(value);
      mean.y.push_back(b.mean_nees);
      if (b.runs > runs) {
        runs = b.runs;
        dof = b.dof;
        lo = b.band_low;
        hi = b.band_high;
      }
    }
  }
  p.series.push_back(mean);
  p.bands.push_back(
      {lo, hi, "95 % band of a mean over " + std::to_string(runs) + " runs",
       ""});
  p.hlines.push_back({static_cast<double>(dof), "dof (expected)", "", true});
  return RenderSvgPlot(p);
}

// Per coordinate of `block` in `unit`: the empirical and predicted sigma
// against the value, in printed units.
std::string SigmaPlot(const DesignSweepSpec& spec, const DesignSweepResult& r,
                      const std::string& block, const std::string& unit) {
  SvgPlot p;
  const DesignProperty* prop = FindProperty(spec.property);
  p.title = block + ": error spread and predicted sigma";
  p.x_label = spec.property + " (" + prop->unit + ")";
  p.y_label = "1-sigma (" + PrintedUnit(unit) + ")";
  std::map<std::string, std::pair<SvgSeries, SvgSeries>> series;
  std::vector<std::string> order;
  const double k = PrintedScale(unit);
  for (const auto& [value, s] : r.per_value) {
    for (const BlockSummary& b : s.blocks) {
      if (b.block != block) continue;
      for (const CoordinateSummary& c : b.coordinates) {
        if (c.unit != unit) continue;
        if (!series.count(c.name)) order.push_back(c.name);
        auto& [empirical, predicted] = series[c.name];
        empirical.label = c.name + " empirical";
        empirical.line = true;
        predicted.label = c.name + " predicted";
        predicted.line = true;
        predicted.markers = false;
        empirical.x.push_back(value);
        empirical.y.push_back(k * c.empirical_sigma);
        predicted.x.push_back(value);
        predicted.y.push_back(k * c.predicted_sigma);
      }
    }
  }
  static const char* kColours[] = {"#1f77b4", "#ff7f0e", "#2ca02c",
                                   "#d62728", "#9467bd", "#8c564b"};
  for (size_t i = 0; i < order.size(); ++i) {
    auto& [empirical, predicted] = series[order[i]];
    empirical.colour = predicted.colour = kColours[i % 6];
    p.series.push_back(empirical);
    p.series.push_back(predicted);
  }
  return RenderSvgPlot(p);
}

// The two methods of compare_offset_model's products.* rows.
constexpr const char* kProductMethods[2] = {"with_offset_model",
                                            "without_offset_model"};

// products.<method>.<metric> of a value's summary; null when absent.
const ProductSummary* FindProduct(const MonteCarloSummary& s,
                                  const std::string& method,
                                  const std::string& metric) {
  const std::string name = "products." + method + "." + metric;
  for (const ProductSummary& p : s.products) {
    if (p.metric == name) return &p;
  }
  return nullptr;
}

// The products' metric (cloud_rmse, wrong_colour_share) of each method
// against the value, with the standard error of each mean.
std::string ProductPlot(const DesignSweepSpec& spec, const DesignSweepResult& r,
                        const std::string& metric) {
  SvgPlot p;
  const DesignProperty* prop = FindProperty(spec.property);
  const bool share = metric == "wrong_colour_share";
  p.title = (share ? std::string("wrong-colour share") : "cloud RMSE") +
            " with and without the offset model";
  p.x_label = spec.property + " (" + prop->unit + ")";
  p.y_label = share ? "wrong-colour share (%)" : "cloud RMSE (mm)";
  const double k = share ? 100.0 : 1e3;
  for (const char* method : kProductMethods) {
    SvgSeries series;
    series.label = std::string(method) == kProductMethods[0]
                       ? "with the offset model (mmcal)"
                       : "without it (the paper's eq. 2)";
    series.line = true;
    for (const auto& [value, s] : r.per_value) {
      if (const ProductSummary* ps = FindProduct(s, method, metric)) {
        series.x.push_back(value);
        series.y.push_back(k * ps->mean);
        series.y_error.push_back(k * ps->standard_error);
      }
    }
    p.series.push_back(series);
  }
  return RenderSvgPlot(p);
}

std::string SummaryYaml(const DesignSweepSpec& spec,
                        const DesignSweepResult& r) {
  YAML::Emitter y;
  y.SetDoublePrecision(10);
  y << YAML::BeginMap;
  y << YAML::Key << "spec" << YAML::Value << spec.path;
  y << YAML::Key << "property" << YAML::Value << spec.property;
  y << YAML::Key << "seeds" << YAML::Value << spec.seeds;
  y << YAML::Key << "first_seed" << YAML::Value << spec.first_seed;
  y << YAML::Key << "values" << YAML::Value << YAML::BeginSeq;
  for (const auto& [value, s] : r.per_value) {
    y << YAML::BeginMap << YAML::Key << "value" << YAML::Value << value;
    EmitMonteCarloSummary(&y, s);
    y << YAML::EndMap;
  }
  y << YAML::EndSeq << YAML::EndMap;
  return std::string(y.c_str()) + "\n";
}

// RMS over the runs of the norm of `block`'s coordinates in `unit` (from
// each coordinate's bias and spread).
double RmsNorm(const BlockSummary& b, const std::string& unit) {
  double sq = 0;
  for (const CoordinateSummary& c : b.coordinates) {
    if (c.unit != unit || c.runs == 0) continue;
    const double n = c.runs;
    const double spread =
        c.runs > 1 ? c.empirical_sigma * c.empirical_sigma * (n - 1) / n : 0;
    sq += c.bias * c.bias + spread;
  }
  return std::sqrt(sq);
}

// The products' table: per value, each method's mean cloud RMSE and
// wrong-colour share (+- the standard error of the mean).
std::string FormatProducts(const DesignSweepResult& r) {
  std::ostringstream out;
  out << "products, mean +- standard error over the runs: cloud RMSE (mm), "
         "wrong-colour share (%)\n";
  char line[256];
  std::snprintf(line, sizeof(line), "%10s  %-34s %-34s\n", "value",
                "with the offset model", "without it");
  out << line;
  for (const auto& [value, s] : r.per_value) {
    std::string cells[2];
    for (int m = 0; m < 2; ++m) {
      const ProductSummary* rmse =
          FindProduct(s, kProductMethods[m], "cloud_rmse");
      const ProductSummary* share =
          FindProduct(s, kProductMethods[m], "wrong_colour_share");
      char cell[96] = "-";
      if (rmse != nullptr && share != nullptr) {
        std::snprintf(cell, sizeof(cell), "%.2f +- %.2f, %.2f +- %.2f (%d)",
                      1e3 * rmse->mean, 1e3 * rmse->standard_error,
                      100 * share->mean, 100 * share->standard_error,
                      rmse->runs);
      }
      cells[m] = cell;
    }
    std::snprintf(line, sizeof(line), "%10g  %-34s %-34s\n", value,
                  cells[0].c_str(), cells[1].c_str());
    out << line;
  }
  return out.str();
}

}  // namespace

const std::vector<DesignProperty>& DesignSweepProperties() {
  static const std::vector<DesignProperty> kProperties = {
      {"num_balls", "balls", "the scene's first N balls kept", 3, 1000, true},
      {"scans_per_stop", "scans", "lidar scans averaged at each servo stop", 1,
       100, true},
      {"board_views", "views", "the scene's first N board poses", 3, 1000,
       true},
      {"servo_step_counts", "counts",
       "encoder counts between servo stops (0.088 deg each)", 1, 64, true},
      {"range_noise_scale", "x",
       "the simulated range noise over the sensor model's (the calibration "
       "keeps its model)",
       0, 10, false},
      {"tape_sigma_m", "m", "noise of the tape-measured ball distances", 0,
       0.05, false},
      {"axis_offset_m", "m",
       "the true lidar-to-axis offset's length (its direction kept)", 0, 0.05,
       false},
      {"axis_mount_scale", "x",
       "the true lidar-to-axis mount (offset and tilt) scaled (0: on the axis)",
       0, 5, false},
      {"ball_radius_m", "m",
       "every ball's radius, each still touching the wall it rests on", 0.005,
       0.2, false},
      {"ball_spread_scale", "x",
       "the balls of each wall spread that many times as far from their "
       "centroid, in the wall's plane",
       0.1, 3, false},
      {"image_noise_scale", "x",
       "the cameras' photon noise at every grey level scaled (gain s^2, read "
       "noise 1/s, full well 1/s^2)",
       0.1, 10, false},
      {"lens_blur_px", "px",
       "the lens blur's sigma at the image centre (the corner's in "
       "proportion)",
       0, 5, false},
      {"rig_distance_m", "m",
       "the rig moved back from the corner along the left camera's optical "
       "axis (negative: nearer)",
       -2, 2, false},
  };
  return kProperties;
}

DesignSweepSpec LoadDesignSweepSpec(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "sweep spec");
  const YamlMapReader m(path, root, "", "a sweep spec map");
  m.RejectUnknownKeys({"kind", "scene", "rig", "property", "values", "seeds",
                       "first_seed", "scans_per_stop", "views",
                       "compare_offset_model"});
  const std::string kind = m.Get<std::string>("kind", "design");
  if (kind != "design") {
    m.Fail("kind",
           "design (or perturbation, read by LoadPerturbationSweepSpec)",
           "'" + kind + "'");
  }
  DesignSweepSpec spec;
  spec.path = path;
  spec.base.scene_path =
      BesideSpec(path, m.Get<std::string>("scene", "a scene file path"));
  spec.base.rig_path =
      BesideSpec(path, m.Get<std::string>("rig", "a rig file path"));
  spec.base.scans_per_stop =
      m.GetOr<int>("scans_per_stop", 4, "an integer in [1, 100]");
  spec.base.max_board_views =
      m.GetOr<int>("views", -1, "an integer in [-1, 1000]");
  spec.base.compare_offset_model =
      m.GetOr<bool>("compare_offset_model", false, "true or false");
  std::string why;
  if (!spec.base.Check(&why)) m.FailSelf("a valid base capture", why);
  spec.property = m.Get<std::string>("property", "a property name");
  const DesignProperty* prop = FindProperty(spec.property);
  if (prop == nullptr) {
    m.Fail("property", "one of " + PropertyNames(), "'" + spec.property + "'");
  }
  char range[96];
  std::snprintf(range, sizeof(range), "%s in [%g, %g] (%s)",
                prop->integer ? "integers" : "numbers", prop->min, prop->max,
                prop->unit);
  spec.values =
      m.GetDoubles("values", 1, 1000, std::string("1 to 1000 ") + range);
  for (size_t i = 0; i < spec.values.size(); ++i) {
    const double v = spec.values[i];
    if (!(v >= prop->min && v <= prop->max) ||
        (prop->integer && v != std::round(v))) {
      throw InputError(path, "values[" + std::to_string(i) + "]", range,
                       ValueText(v));
    }
  }
  spec.seeds = m.GetOr<int>("seeds", 10, "an integer in [1, 10000]");
  if (!(spec.seeds >= 1 && spec.seeds <= 10000)) {
    m.Fail("seeds", "an integer in [1, 10000]", std::to_string(spec.seeds));
  }
  spec.first_seed = m.GetOr<uint64_t>("first_seed", 1, "a seed (an integer)");
  return spec;
}

DesignFiles DesignFilesOf(const DesignSweepSpec& spec, int index) {
  ValueDesign v = DesignOf(spec, index, "");
  if (!v.own_files) {
    v.rig = LoadRig(spec.base.rig_path);
    v.scene = LoadSceneConfig(spec.base.scene_path, v.rig);
  }
  return {v.scene, v.rig};
}

bool DesignSweepOptions::Check(std::string* why) const {
  const auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (out_dir.empty()) return fail("out_dir: an output directory is required");
  if (!(jobs >= 1 && jobs <= 1024)) return fail("jobs must lie in [1, 1024]");
  if (!(shard_count >= 1 && shard_index >= 0 && shard_index < shard_count))
    return fail("shard: index I of N needs 0 <= I < N");
  if (FindProperty(spec.property) == nullptr || spec.values.empty())
    return fail("spec: a property and values (LoadDesignSweepSpec)");
  return spec.base.Check(why);
}

DesignSweepResult RunDesignSweep(const DesignSweepOptions& o) {
  std::string why;
  CHECK(o.Check(&why)) << why;
  LoadSceneConfig(o.spec.base.scene_path, LoadRig(o.spec.base.rig_path));
  RequireOutputDirectoryPath(o.out_dir);
  // Every value's design checked before the first file is written.
  std::vector<ValueDesign> designs;
  for (size_t i = 0; i < o.spec.values.size(); ++i) {
    designs.push_back(DesignOf(o.spec, static_cast<int>(i), o.out_dir));
  }
  for (const ValueDesign& v : designs) WriteDesignFiles(v);
  std::vector<SeededRun> all, mine;
  for (const ValueDesign& v : designs) {
    for (const SeededRun& r : RunsOf(o.spec, v)) all.push_back(r);
  }
  for (size_t i = 0; i < all.size(); ++i) {
    if (static_cast<int>(i % o.shard_count) == o.shard_index) {
      mine.push_back(all[i]);
    }
  }
  SeededRunOptions run;
  run.out_dir = o.out_dir;
  run.jobs = o.jobs;
  run.keep_datasets = o.keep_datasets;
  run.share_stereo = o.share_stereo;
  run.progress = o.progress;
  RunSeededRuns(mine, run);

  DesignSweepResult r;
  std::string csv = kRunCsvHeader;
  for (const ValueDesign& v : designs) {
    const std::vector<MonteCarloRunFile> files =
        ReadSeededRuns(RunsOf(o.spec, v), o.out_dir);
    for (const MonteCarloRunFile& f : files) csv += f.csv;
    r.per_value.emplace_back(v.value,
                             SummariseMonteCarloRuns(files, o.spec.seeds));
  }
  std::vector<std::pair<std::string, std::string>> outputs = {
      {"sweep.csv", csv}, {"summary.yaml", SummaryYaml(o.spec, r)}};
  std::vector<std::pair<std::string, std::string>> block_units;
  for (const auto& [value, s] : r.per_value) {
    for (const BlockSummary& b : s.blocks) {
      for (const CoordinateSummary& c : b.coordinates) {
        const std::pair<std::string, std::string> key(b.block, c.unit);
        if (std::find(block_units.begin(), block_units.end(), key) ==
            block_units.end()) {
          block_units.push_back(key);
        }
      }
    }
  }
  std::string last_block;
  for (const auto& [block, unit] : block_units) {
    if (block != last_block) {
      outputs.emplace_back(block + "_nees.svg", NeesPlot(o.spec, r, block));
      last_block = block;
    }
    outputs.emplace_back(
        block + "_" +
            (unit.empty() ? std::string("unitless") : PrintedUnit(unit)) +
            ".svg",
        SigmaPlot(o.spec, r, block, unit));
  }
  if (o.spec.base.compare_offset_model) {
    for (const char* metric : {"cloud_rmse", "wrong_colour_share"}) {
      outputs.emplace_back(std::string("products_") + metric + ".svg",
                           ProductPlot(o.spec, r, metric));
    }
  }
  for (const auto& [name, contents] : outputs) {
    WriteFileAtomically((fs::path(o.out_dir) / name).string(), contents);
    r.written.push_back(name);
  }
  return r;
}

std::string FormatDesignSweep(const DesignSweepSpec& spec,
                              const DesignSweepResult& r) {
  std::ostringstream out;
  char line[512];
  std::vector<std::string> blocks;
  for (const auto& [value, s] : r.per_value) {
    for (const BlockSummary& b : s.blocks) {
      if (std::find(blocks.begin(), blocks.end(), b.block) == blocks.end()) {
        blocks.push_back(b.block);
      }
    }
  }
  out << spec.property << ": mean NEES per block (* outside its 95 % band), "
      << "the extrinsic's RMS rotation and translation errors over the runs\n";
  std::snprintf(line, sizeof(line), "%10s %5s %6s", "value", "runs", "failed");
  out << line;
  for (const std::string& b : blocks) {
    std::snprintf(line, sizeof(line), " %14.14s", b.c_str());
    out << line;
  }
  out << "  extrinsic rot (deg) / trans (mm)\n";
  for (const auto& [value, s] : r.per_value) {
    std::snprintf(line, sizeof(line), "%10g %5d %6d", value, s.present,
                  s.failed);
    out << line;
    std::string extrinsic = "-";
    for (const std::string& name : blocks) {
      const BlockSummary* found = nullptr;
      for (const BlockSummary& b : s.blocks) {
        if (b.block == name) found = &b;
      }
      if (found == nullptr || found->runs == 0) {
        std::snprintf(line, sizeof(line), " %14s", "-");
      } else {
        std::snprintf(line, sizeof(line), " %13.2f%s", found->mean_nees,
                      found->InBand() ? " " : "*");
        if (name == "extrinsic_left_from_cloud") {
          char e[64];
          std::snprintf(e, sizeof(e), "%.4f / %.2f",
                        PrintedScale("rad") * RmsNorm(*found, "rad"),
                        PrintedScale("m") * RmsNorm(*found, "m"));
          extrinsic = e;
        }
      }
      out << line;
    }
    out << "  " << extrinsic << "\n";
  }
  if (spec.base.compare_offset_model) out << FormatProducts(r);
  return out.str();
}

}  // namespace mmcal
