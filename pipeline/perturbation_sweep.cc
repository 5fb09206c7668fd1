#include "pipeline/perturbation_sweep.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>

#include <Eigen/Cholesky>
#include <ceres/jet.h>
#include <ceres/rotation.h>
#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/cloud/cloud_evaluation.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"
#include "calib/core/text.h"
#include "calib/io/svg_plot.h"
#include "calib/io/yaml_util.h"
#include "calib/lidar/lidar_model.h"
#include "datasets/colour_truth.h"
#include "pipeline/colour_stage.h"
#include "pipeline/dataset_inputs.h"
#include "pipeline/lidar_stage.h"
#include "pipeline/monte_carlo.h"
#include "residuals/point_to_plane.h"
#include "solvers/axis_report.h"
#include "solvers/extrinsic_report.h"
#include "solvers/stereo_report.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// --- Parameter names
// ----------------------------------------------------------

constexpr const char* kIntrinsicNames[BrownConradyModel::kNumParams] = {
    "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
constexpr const char* kTangentNames[6] = {"rx", "ry", "rz", "tx", "ty", "tz"};

// The spec's name resolved: which file, which coordinate of its block.
bool ResolveName(const std::string& name, std::string* file,
                 std::string* coordinate) {
  const size_t dot = name.find('.');
  if (dot == std::string::npos) return false;
  *file = name.substr(0, dot);
  std::string c = name.substr(dot + 1);
  if (*file == "stereo") {
    for (const char* camera : {"left_", "right_"}) {
      for (const char* p : kIntrinsicNames) {
        if (c == std::string(camera) + p) {
          *coordinate = c;
          return true;
        }
      }
    }
    for (const char* p : kTangentNames) {
      if (c == std::string("right_from_left_") + p) {
        *coordinate = c;
        return true;
      }
    }
    return false;
  }
  if (*file == "axis") {
    for (const char* p : kAxisParamNames) {
      if (c == p) {
        *coordinate = c;
        return true;
      }
    }
    return false;
  }
  if (*file == "extrinsic") {
    if (c == "yaw") c = "ry";
    if (c == "pitch") c = "rx";
    if (c == "roll") c = "rz";
    if (c.rfind("left_from_cloud_", 0) == 0) c = c.substr(16);
    for (const char* p : kTangentNames) {
      if (c == p) {
        *coordinate = std::string("left_from_cloud_") + p;
        return true;
      }
    }
  }
  return false;
}

// The SI unit of a coordinate ("px", "", "rad", "m").
std::string UnitOf(const std::string& file, const std::string& coordinate) {
  if (file == "axis") {
    for (int k = 0; k < kNumAxisParams; ++k) {
      if (coordinate == kAxisParamNames[k]) return kAxisParamUnits[k];
    }
  }
  const std::string tail = coordinate.substr(coordinate.size() - 2);
  if (tail[0] == 'r' &&
      (file != "stereo" || coordinate.find("_from_") != std::string::npos))
    return "rad";
  if (tail[0] == 't') return "m";
  if (tail == "fx" || tail == "fy" || tail == "cx" || tail == "cy") return "px";
  return "";
}

std::string PathBesideSpec(const std::string& spec, const std::string& path) {
  const fs::path p(path);
  return p.is_absolute() ? path : (fs::path(spec).parent_path() / p).string();
}

// --- The calibrated run
// ----------------------------------------------------------

struct CalibratedRun {
  DatasetInputs inputs;
  std::string stereo_path, axis_path, extrinsic_path;
  StereoRig rig;
  std::optional<CovarianceReport> stereo_covariance;
  AxisCalibrationFile axis;
  ExtrinsicFile extrinsic;
  LidarCloud cloud;  // under the calibrated mount
};

CalibratedRun LoadCalibratedRun(const PerturbationSweepSpec& spec) {
  CalibratedRun run;
  DatasetLoadOptions load;
  load.board_images = false;
  run.inputs = LoadDatasetInputs(spec.dataset, load);
  const fs::path calib(spec.calibration);
  run.stereo_path = (calib / "stereo" / "stereo.yaml").string();
  if (!fs::exists(run.stereo_path))
    run.stereo_path = (calib / "stereo.yaml").string();
  run.axis_path = (calib / "axis.yaml").string();
  run.extrinsic_path = (calib / "extrinsic.yaml").string();
  run.rig = ReadStereoCalibrationYaml(run.stereo_path);
  std::string why;
  run.stereo_covariance = ReadStereoUncertainty(run.stereo_path, &why);
  run.axis = ReadAxisCalibrationYaml(run.axis_path);
  run.extrinsic = ReadExtrinsicYaml(run.extrinsic_path);
  std::string sweep_path;
  CloudOptions cloud;
  cloud.paper_mode = false;
  cloud.servo_from_lidar = run.axis.servo_from_lidar;
  cloud.noise = AxisCalibrationOptions().noise;
  run.cloud =
      BuildLidarCloud(run.inputs.sweep, cloud, run.inputs.layout.sweep_file);
  if (!CheckColorizeInputs(run.inputs.scene_left, run.rig.left, &why)) {
    throw InputError(run.inputs.layout.scene_left_image, "image",
                     "an image the calibrated left camera can colour from",
                     why);
  }
  return run;
}

// A resolved coordinate: which block of the rig it moves and its index
// there (intrinsics: BrownConradyModel's order; poses: rx .. tz; the axis
// block: tilt_x .. offset_z), found once from the file's and the
// coordinate's names.
struct Located {
  enum class Block { kLeft, kRight, kRightFromLeft, kAxis, kExtrinsic };
  Block block = Block::kExtrinsic;
  int index = -1;  // -1: not a coordinate ResolveName gives
};

Located Locate(const std::string& file, const std::string& coordinate) {
  using Block = Located::Block;
  const auto find = [&](Block block, const std::string& prefix,
                        const char* const* names, int n) -> Located {
    for (int k = 0; k < n; ++k) {
      if (coordinate == prefix + names[k]) return {block, k};
    }
    return {block, -1};
  };
  if (file == "axis")
    return find(Block::kAxis, "", kAxisParamNames, kNumAxisParams);
  if (file != "stereo")
    return find(Block::kExtrinsic, "left_from_cloud_", kTangentNames, 6);
  for (const Located& l :
       {find(Block::kLeft, "left_", kIntrinsicNames,
             BrownConradyModel::kNumParams),
        find(Block::kRight, "right_", kIntrinsicNames,
             BrownConradyModel::kNumParams),
        find(Block::kRightFromLeft, "right_from_left_", kTangentNames, 6)}) {
    if (l.index >= 0) return l;
  }
  return {Block::kLeft, -1};
}

// The calibrated value (SI) and sigma (SI; NaN without a covariance).
void CalibratedValue(const CalibratedRun& run, const std::string& file,
                     const std::string& coordinate, double* value,
                     double* sigma) {
  using Block = Located::Block;
  const Located at = Locate(file, coordinate);
  *sigma = std::nan("");
  *value = 0.0;  // poses: the offset is a tangent, 0 at the estimate
  const CovarianceReport* cov = nullptr;
  switch (at.block) {
    case Block::kLeft:
    case Block::kRight:
      *value = (at.block == Block::kLeft ? run.rig.left : run.rig.right)
                   .params[at.index];
      [[fallthrough]];
    case Block::kRightFromLeft:
      cov = run.stereo_covariance ? &*run.stereo_covariance : nullptr;
      break;
    case Block::kAxis:
      *value = run.axis.params[at.index];
      *sigma = run.axis.sigmas[at.index];
      return;
    case Block::kExtrinsic:
      cov = &run.extrinsic.covariance;
      break;
  }
  if (cov != nullptr && cov->ok) {
    const int i = cov->IndexOf(coordinate);
    if (i >= 0) *sigma = std::sqrt(cov->covariance(i, i));
  }
}

// Where the truth lies from the calibrated value, in the parameter's
// coordinate (SI; the left tangent for rotations): NaN without a truth.
double TruthOffset(const CalibratedRun& run, const std::string& file,
                   const std::string& coordinate) {
  using Block = Located::Block;
  if (!run.inputs.truth) return std::nan("");
  const RigConfig& truth = run.inputs.truth->rig;
  const Located at = Locate(file, coordinate);
  switch (at.block) {
    case Block::kLeft:
      return truth.stereo.left.params[at.index] - run.rig.left.params[at.index];
    case Block::kRight:
      return truth.stereo.right.params[at.index] -
             run.rig.right.params[at.index];
    case Block::kRightFromLeft:  // true = Exp(delta) * calibrated
      return LeftTangentError(truth.stereo.right_from_left,
                              run.rig.right_from_left)[at.index];
    case Block::kAxis:
      return AxisParamsFromServoFromLidar(truth.servo_from_lidar)[at.index] -
             run.axis.params[at.index];
    case Block::kExtrinsic:
      return LeftTangentError(truth.left_from_cloud,
                              run.extrinsic.left_from_cloud)[at.index];
  }
  return std::nan("");
}

// --- A state of the parameters
// ---------------------------------------------------

struct RigState {
  StereoRig rig;
  std::array<double, kNumAxisParams> axis{};
  Rigid3d left_from_cloud;
};

Rigid3d MoveByLeftTangent(const Rigid3d& pose, int k, double delta) {
  Rigid3d out = pose;
  if (k < 3) {
    if (delta != 0.0) {
      out.rotation =
          (Eigen::AngleAxisd(std::abs(delta), Eigen::Vector3d::Unit(k) *
                                                  (delta > 0 ? 1.0 : -1.0)) *
           pose.rotation)
              .normalized();
    }
  } else {
    out.translation[k - 3] += delta;
  }
  return out;
}

// The state with one coordinate moved by delta (SI).
RigState Moved(const RigState& base, const std::string& file,
               const std::string& coordinate, double delta) {
  using Block = Located::Block;
  const Located at = Locate(file, coordinate);
  RigState s = base;
  switch (at.block) {
    case Block::kLeft:
      s.rig.left.params[at.index] += delta;
      break;
    case Block::kRight:
      s.rig.right.params[at.index] += delta;
      break;
    case Block::kRightFromLeft:
      s.rig.right_from_left =
          MoveByLeftTangent(s.rig.right_from_left, at.index, delta);
      break;
    case Block::kAxis:
      s.axis[at.index] += delta;
      break;
    case Block::kExtrinsic:
      s.left_from_cloud = MoveByLeftTangent(s.left_from_cloud, at.index, delta);
      break;
  }
  return s;
}

// --- The metrics
// ------------------------------------------------------------------

// Bilinear colour (B, G, R as doubles) at pixel (u, v), pixel centres at
// integers; false outside the 4-pixel support. *d_du, *d_dv (may be null):
// its derivative in the cell.
bool SampleBilinear(const cv::Mat& bgr, double u, double v, Eigen::Vector3d* c,
                    Eigen::Vector3d* d_du = nullptr,
                    Eigen::Vector3d* d_dv = nullptr) {
  const int x0 = static_cast<int>(std::floor(u));
  const int y0 = static_cast<int>(std::floor(v));
  if (!(x0 >= 0 && y0 >= 0 && x0 + 1 < bgr.cols && y0 + 1 < bgr.rows))
    return false;
  const double fx = u - x0, fy = v - y0;
  const auto px = [&](int x, int y) {
    const cv::Vec3b& p = bgr.at<cv::Vec3b>(y, x);
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  const Eigen::Vector3d c00 = px(x0, y0), c10 = px(x0 + 1, y0);
  const Eigen::Vector3d c01 = px(x0, y0 + 1), c11 = px(x0 + 1, y0 + 1);
  *c =
      (1 - fy) * ((1 - fx) * c00 + fx * c10) + fy * ((1 - fx) * c01 + fx * c11);
  if (d_du) *d_du = (1 - fy) * (c10 - c00) + fy * (c11 - c01);
  if (d_dv) *d_dv = (1 - fx) * (c01 - c00) + fx * (c11 - c10);
  return true;
}

constexpr int kJetIntrinsics = kPixelJacobianIntrinsics;
constexpr int kJetAxis = kPixelJacobianAxis;
constexpr int kJetExtrinsic = kPixelJacobianExtrinsic;
constexpr int kJetSize = kPixelJacobianColumns;

// The column of the Jacobian a coordinate moves (-1: none, it does not
// change the left image's pixels).
int JetColumn(const std::string& file, const std::string& coordinate) {
  using Block = Located::Block;
  const Located at = Locate(file, coordinate);
  switch (at.block) {
    case Block::kLeft:
      return kJetIntrinsics + at.index;
    case Block::kAxis:
      return kJetAxis + at.index;
    case Block::kExtrinsic:
      return kJetExtrinsic + at.index;
    default:
      return -1;
  }
}

std::vector<int> SeededSample(int n, int count, uint64_t seed) {
  std::vector<int> all(n);
  for (int i = 0; i < n; ++i) all[i] = i;
  std::mt19937_64 rng(seed);
  const int k = std::min(n, count);
  for (int i = 0; i < k; ++i) {
    const int j = i + static_cast<int>(rng() % static_cast<uint64_t>(n - i));
    std::swap(all[i], all[j]);
  }
  all.resize(k);
  std::sort(all.begin(), all.end());
  return all;
}

struct Metrics {
  double cloud_rmse_m = std::nan("");
  double wrong_colour_share = std::nan("");
  double ball_reprojection_px = std::nan("");
  double pixel_shift_px = std::nan("");
  double colour_change_levels = std::nan("");
};

// Everything prepared once from the calibrated run; Evaluate() gives the
// metrics of a state.
class MetricEvaluator {
 public:
  MetricEvaluator(const CalibratedRun& run, const PerturbationSweepSpec& spec,
                  int threads, std::vector<std::string>* notes);
  RigState Calibrated() const { return calibrated_; }
  Metrics Evaluate(const RigState& state) const;
  // Mean |J_k| (px per SI unit) and mean over channels of |grad . J_k|
  // (levels per SI unit) over the fixed points, at the calibrated state.
  void Sensitivity(int column, double* pixel, double* colour) const;

 private:
  // The cloud re-projected under the state's mount.
  std::vector<Eigen::Vector3d> Positions(const RigState& state) const;

  const CalibratedRun& run_;
  int threads_;
  RigState calibrated_;
  std::vector<Eigen::Vector3d> calibrated_positions_;  // run_.cloud's
  std::vector<int> sample_;  // RMSE and wrong-colour points
  // Where each sample point's return truly hit (synthetic datasets): what
  // the wrong-colour judge compares with (datasets/colour_truth.h).
  std::vector<std::optional<Eigen::Vector3d>> sample_truly_hit_;
  std::vector<int> fixed_;  // pixel-shift and colour points
  std::vector<Eigen::Vector2d> fixed_uv_;
  std::vector<Eigen::Vector3d> fixed_colour_;
  std::vector<PixelJacobian> fixed_jacobian_;
  std::vector<Eigen::Vector3d> fixed_d_du_, fixed_d_dv_;
  std::vector<std::vector<int>> ball_points_;  // cloud points near each ball
  std::unique_ptr<EvaluationReference> reference_;
  Rigid3d ref_from_left_;
  bool judge_colours_ = false;
};

MetricEvaluator::MetricEvaluator(const CalibratedRun& run,
                                 const PerturbationSweepSpec& spec, int threads,
                                 std::vector<std::string>* notes)
    : run_(run), threads_(threads) {
  calibrated_.rig = run.rig;
  calibrated_.axis = run.axis.params;
  calibrated_.left_from_cloud = run.extrinsic.left_from_cloud;
  calibrated_positions_ = run.cloud.Positions();
  const int n = static_cast<int>(run.cloud.points.size());
  CHECK_GT(n, 0);
  sample_ = SeededSample(n, spec.rmse_points, spec.seed);
  ColorizeOptions colour;
  colour.num_threads = threads;
  const ColourStage stage =
      ColourCloud(FloatPositions(run.cloud), run.inputs.scene_left,
                  run.rig.left, calibrated_.left_from_cloud, nullptr, colour);
  const ScalarField* flag = stage.cloud.FindScalar("flag");
  CHECK(flag != nullptr);
  std::vector<int> coloured;
  for (int i = 0; i < n; ++i) {
    if (flag->Value(i) == 0) coloured.push_back(i);
  }
  for (int i : SeededSample(static_cast<int>(coloured.size()),
                            spec.fixed_points, spec.seed + 1)) {
    const int p = coloured[i];
    Eigen::Vector2d uv;
    PixelJacobian j;
    if (!LeftPixelOfReturn(run.cloud.points[p], calibrated_.rig.left,
                           calibrated_.axis, run.axis.gauge,
                           calibrated_.left_from_cloud, &uv, &j))
      continue;
    Eigen::Vector3d c, du, dv;
    if (!SampleBilinear(run.inputs.scene_left, uv.x(), uv.y(), &c, &du, &dv))
      continue;
    fixed_.push_back(p);
    fixed_uv_.push_back(uv);
    fixed_colour_.push_back(c);
    fixed_jacobian_.push_back(j);
    fixed_d_du_.push_back(du);
    fixed_d_dv_.push_back(dv);
  }
  for (const ExtrinsicFileBall& b : run.extrinsic.measured_balls) {
    std::vector<int> near;
    for (int i = 0; i < n; ++i) {
      if ((run.cloud.points[i].p_in_cloud - b.centre_in_cloud_m).norm() < 0.035)
        near.push_back(i);
    }
    ball_points_.push_back(near);
  }
  if (run.extrinsic.measured_balls.empty()) {
    notes->push_back(
        "ball_reprojection_px: extrinsic.yaml has no measurements block");
  }
  judge_colours_ = run.inputs.truth && run.inputs.scene;
  if (judge_colours_) {
    std::vector<CloudPoint> sampled;
    for (int i : sample_) sampled.push_back(run.cloud.points[i]);
    sample_truly_hit_ = TrueReturnPoints(
        run.inputs.scene->scene, *run.inputs.truth, sampled, nullptr, threads);
  } else {
    notes->push_back("wrong_colour_share: the dataset has no truth and scene");
  }
  if (!run.inputs.reference) {
    notes->push_back("cloud_rmse_m: the dataset has no reference cloud");
    return;
  }
  reference_ = std::make_unique<EvaluationReference>(*run.inputs.reference);
  if (run.inputs.truth) {
    ref_from_left_ = run.inputs.truth->ref_from_cloud *
                     Inverse(run.inputs.truth->rig.left_from_cloud);
    return;
  }
  // No truth: the reference registered to the calibrated cloud by ICP.
  PointCloud cloud;
  cloud.xyz = FloatPositions(run.cloud);
  const CloudEvaluation ev =
      RegisterAndEvaluate(cloud, reference_.get(), Rigid3d(), IcpOptions(),
                          CloudEvaluationOptions());
  ref_from_left_ = ev.ref_from_cloud * Inverse(calibrated_.left_from_cloud);
  notes->push_back(
      "cloud_rmse_m: no truth, the reference placed by ICP of the calibrated "
      "cloud, so its minimum is the calibrated value by construction");
}

std::vector<Eigen::Vector3d> MetricEvaluator::Positions(
    const RigState& state) const {
  LidarCloud moved = run_.cloud;
  ReprojectCloud(ServoFromLidarFromAxisParams(state.axis, run_.axis.gauge),
                 &moved);
  return moved.Positions();
}

Metrics MetricEvaluator::Evaluate(const RigState& state) const {
  Metrics m;
  // The cloud under the state's mount (the calibrated cloud, not copied,
  // when the mount is the calibrated one).
  const bool mount_moved = state.axis != calibrated_.axis;
  const std::vector<Eigen::Vector3d> moved_positions =
      mount_moved ? Positions(state) : std::vector<Eigen::Vector3d>();
  const std::vector<Eigen::Vector3d>& positions =
      mount_moved ? moved_positions : calibrated_positions_;
  const std::vector<Eigen::Vector3d>& calibrated_positions =
      calibrated_positions_;
  // The fixed points.
  double shift = 0, change = 0;
  int used = 0;
  for (size_t i = 0; i < fixed_.size(); ++i) {
    const Eigen::Vector3d p_left = state.left_from_cloud * positions[fixed_[i]];
    Eigen::Vector2d uv;
    Eigen::Vector3d c;
    if (!BrownConradyModel::Project(state.rig.left.params.data(), p_left.data(),
                                    uv.data()) ||
        !SampleBilinear(run_.inputs.scene_left, uv.x(), uv.y(), &c))
      continue;
    shift += (uv - fixed_uv_[i]).norm();
    change += (c - fixed_colour_[i]).cwiseAbs().mean();
    ++used;
  }
  if (used > 0) {
    m.pixel_shift_px = shift / used;
    m.colour_change_levels = change / used;
  }
  // The balls, moved with their points when the mount moves.
  double sum_sq = 0;
  int residuals = 0;
  const std::vector<ExtrinsicFileBall>& balls = run_.extrinsic.measured_balls;
  for (size_t j = 0; j < balls.size(); ++j) {
    Eigen::Vector3d centre = balls[j].centre_in_cloud_m;
    if (!ball_points_[j].empty() && mount_moved) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      for (int i : ball_points_[j]) d += positions[i] - calibrated_positions[i];
      centre += d / static_cast<double>(ball_points_[j].size());
    }
    const Eigen::Vector3d in_left = state.left_from_cloud * centre;
    const Eigen::Vector3d in_right = state.rig.right_from_left * in_left;
    Eigen::Vector2d uv;
    if (balls[j].centre_left_px &&
        BrownConradyModel::Project(state.rig.left.params.data(), in_left.data(),
                                   uv.data())) {
      sum_sq += (uv - *balls[j].centre_left_px).squaredNorm();
      ++residuals;
    }
    if (balls[j].centre_right_px &&
        BrownConradyModel::Project(state.rig.right.params.data(),
                                   in_right.data(), uv.data())) {
      sum_sq += (uv - *balls[j].centre_right_px).squaredNorm();
      ++residuals;
    }
  }
  if (residuals > 0) m.ball_reprojection_px = std::sqrt(sum_sq / residuals);
  // The sample: colours (with the occlusion test of the whole cloud) and
  // distances to the reference through the camera.
  std::vector<Eigen::Vector3f> xyz(positions.size());
  for (size_t i = 0; i < positions.size(); ++i)
    xyz[i] = positions[i].cast<float>();
  if (judge_colours_) {
    ColorizeOptions colour;
    colour.num_threads = threads_;
    const ColourStage stage =
        ColourCloud(xyz, run_.inputs.scene_left, state.rig.left,
                    state.left_from_cloud, nullptr, colour);
    const ScalarField* flag = stage.cloud.FindScalar("flag");
    std::vector<Eigen::Vector3d> points;
    std::vector<bool> coloured;
    for (int i : sample_) {
      points.push_back(positions[i]);
      coloured.push_back(flag->Value(i) == 0);
    }
    ColourTruthOptions o;
    o.num_threads = threads_;
    m.wrong_colour_share =
        JudgeColours(run_.inputs.scene->scene, *run_.inputs.truth,
                     state.rig.left, state.left_from_cloud, points, coloured, o,
                     &sample_truly_hit_)
            .WrongShare();
  }
  if (reference_) {
    PointCloud sample;
    for (int i : sample_) sample.xyz.push_back(xyz[i]);
    CloudEvaluationOptions o;
    o.num_threads = threads_;
    o.density_samples = 1;
    const CloudEvaluation ev = EvaluateCloud(
        sample, reference_.get(), ref_from_left_ * state.left_from_cloud, o);
    m.cloud_rmse_m = ev.point_to_plane.rmse_m;
  }
  return m;
}

void MetricEvaluator::Sensitivity(int column, double* pixel,
                                  double* colour) const {
  *pixel = 0;
  *colour = 0;
  if (column < 0 || fixed_.empty()) return;
  for (size_t i = 0; i < fixed_.size(); ++i) {
    const Eigen::Vector2d j = fixed_jacobian_[i].col(column);
    *pixel += j.norm();
    *colour +=
        (fixed_d_du_[i] * j.x() + fixed_d_dv_[i] * j.y()).cwiseAbs().mean();
  }
  *pixel /= fixed_.size();
  *colour /= fixed_.size();
}

// --- Offsets, runs and their rows
// ----------------------------------------------

constexpr const char* kMetricNames[5] = {
    "cloud_rmse_m", "wrong_colour_share", "ball_reprojection_px",
    "pixel_shift_px", "colour_change_levels"};
constexpr const char* kMetricUnits[5] = {"m", "-", "px", "px", "levels"};

double MetricValue(const Metrics& m, int k) {
  const double v[5] = {m.cloud_rmse_m, m.wrong_colour_share,
                       m.ball_reprojection_px, m.pixel_shift_px,
                       m.colour_change_levels};
  return v[k];
}

// A parameter as the run uses it: resolved, its calibrated value and sigma
// (printed unit) and the offsets (printed unit, sorted, with 0 and +-sigma).
struct ParameterPlan {
  PerturbedParameter spec;
  std::string unit;  // SI
  double scale = 1;  // printed = scale * SI
  double calibrated = 0, sigma = std::nan("");
  double truth_offset = std::nan("");  // printed unit; NaN: no truth
  std::vector<double> offsets;
  std::string stem;  // OUT/runs/<stem>.csv
};

ParameterPlan PlanParameter(const PerturbationSweepSpec& spec, size_t index,
                            const CalibratedRun& run) {
  ParameterPlan plan;
  plan.spec = spec.parameters[index];
  const PerturbedParameter& p = plan.spec;
  plan.unit = UnitOf(p.file, p.coordinate);
  plan.scale = PrintedScale(plan.unit);
  double value = 0, sigma = 0;
  CalibratedValue(run, p.file, p.coordinate, &value, &sigma);
  plan.calibrated = value * plan.scale;
  plan.sigma = sigma * plan.scale;
  plan.truth_offset = TruthOffset(run, p.file, p.coordinate) * plan.scale;
  const std::string field = "parameters[" + std::to_string(index) + "]";
  const std::string printed = PrintedUnit(plan.unit);
  double lo = p.lo, hi = p.hi;
  if (p.in_sigmas) {
    if (!(plan.sigma > 0)) {
      throw InputError(spec.path, field + ".range_sigmas",
                       "a parameter with a 1-sigma in its calibration file (" +
                           p.name + " has none: give range instead)");
    }
    lo *= plan.sigma;
    hi *= plan.sigma;
  }
  // Physical limits: focal lengths stay positive, rotations within 90 deg,
  // translations within 1 m, distortion within +-1.
  const auto fail = [&](const std::string& expected) {
    throw InputError(spec.path,
                     field + (p.in_sigmas ? ".range_sigmas" : ".range"),
                     expected, Sprintf("[%g, %g] %s", lo, hi, printed.c_str()));
  };
  const std::string tail = p.coordinate.substr(p.coordinate.size() - 2);
  if ((tail == "fx" || tail == "fy") && !(plan.calibrated + lo > 0))
    fail(Sprintf("offsets that keep %s > 0 px (calibrated %g)", p.name.c_str(),
                 plan.calibrated));
  if (plan.unit == "rad" && !(std::abs(lo) <= 90 && std::abs(hi) <= 90))
    fail("rotation offsets within +-90 deg");
  if (plan.unit == "m" && !(std::abs(lo) <= 1000 && std::abs(hi) <= 1000))
    fail("translation offsets within +-1000 mm");
  if (plan.unit.empty() && !(std::abs(lo) <= 1 && std::abs(hi) <= 1))
    fail("distortion offsets within +-1");
  for (int i = 0; i < p.steps; ++i) {
    const double x = lo + (hi - lo) * i / (p.steps - 1);
    // A rounding residue of lo + ... that should be the calibrated value.
    plan.offsets.push_back(std::abs(x) <= 1e-9 * (hi - lo) ? 0.0 : x);
  }
  plan.offsets.push_back(0.0);
  if (plan.sigma > 0) {
    plan.offsets.push_back(-plan.sigma);
    plan.offsets.push_back(plan.sigma);
  }
  std::sort(plan.offsets.begin(), plan.offsets.end());
  plan.offsets.erase(std::unique(plan.offsets.begin(), plan.offsets.end(),
                                 [&](double a, double b) {
                                   return std::abs(a - b) <= 1e-12 * (hi - lo);
                                 }),
                     plan.offsets.end());
  plan.stem = p.name;
  return plan;
}

std::string Row(const std::string& property, const std::string& value,
                uint64_t seed, const std::string& metric, double v,
                const std::string& unit) {
  return property + "," + value + "," + std::to_string(seed) + "," + metric +
         "," + RoundTripText(v) + "," + unit + "\n";
}

// One parameter's rows: its calibrated value and sigma, the analytic
// sensitivities, then every metric at every offset (offsets in the
// printed unit; metrics in theirs).
std::string RunParameter(const ParameterPlan& plan,
                         const MetricEvaluator& evaluator, uint64_t seed) {
  const std::string& name = plan.spec.name;
  const std::string printed = PrintedUnit(plan.unit);
  std::string rows;
  rows += Row(name, "0", seed, "calibrated", plan.calibrated, printed);
  rows += Row(name, "0", seed, "sigma", plan.sigma, printed);
  rows += Row(name, "0", seed, "truth_offset", plan.truth_offset, printed);
  double pixel = 0, colour = 0;
  evaluator.Sensitivity(JetColumn(plan.spec.file, plan.spec.coordinate), &pixel,
                        &colour);
  rows += Row(name, "0", seed, "pixel_shift_analytic", pixel / plan.scale,
              "px/" + printed);
  rows += Row(name, "0", seed, "colour_change_analytic", colour / plan.scale,
              "levels/" + printed);
  for (double offset : plan.offsets) {
    const RigState state = Moved(evaluator.Calibrated(), plan.spec.file,
                                 plan.spec.coordinate, offset / plan.scale);
    const Metrics m = evaluator.Evaluate(state);
    for (int k = 0; k < 5; ++k) {
      rows += Row(name, RoundTripText(offset), seed, kMetricNames[k],
                  MetricValue(m, k), kMetricUnits[k]);
    }
  }
  return rows;
}

// The joint draws' blocks: every parameter of the three files at once, from
// each file's covariance (independent files: block-diagonal). A file
// without a usable covariance stays at its estimate (a note says so).
struct JointBlock {
  std::string file;
  std::vector<std::string> names;
  Eigen::MatrixXd lower;  // Cholesky factor of the covariance (SI)
};

std::vector<JointBlock> JointBlocks(const CalibratedRun& run,
                                    std::vector<std::string>* notes) {
  std::vector<JointBlock> blocks;
  const auto add = [&](const std::string& file, const CovarianceReport* cov,
                       const std::vector<std::string>& names) {
    Eigen::MatrixXd c;
    std::string why = "no covariance";
    if (cov == nullptr || !cov->SubCovariance(names, &c, &why)) {
      notes->push_back("joint draws: " + file + " kept at its estimate (" +
                       why + ")");
      return;
    }
    Eigen::LLT<Eigen::MatrixXd> llt(c);
    if (llt.info() != Eigen::Success) {
      notes->push_back("joint draws: " + file +
                       " kept at its estimate (covariance not positive)");
      return;
    }
    blocks.push_back({file, names, llt.matrixL()});
  };
  std::vector<std::string> stereo_names;
  if (run.stereo_covariance) {
    for (const std::string& n : run.stereo_covariance->names) {
      std::string f, c;
      if (ResolveName("stereo." + n, &f, &c)) stereo_names.push_back(n);
    }
  }
  add("stereo", run.stereo_covariance ? &*run.stereo_covariance : nullptr,
      stereo_names);
  CovarianceReport axis;
  axis.ok = true;
  for (int k = 0; k < kNumAxisParams; ++k)
    axis.names.push_back(kAxisParamNames[k]);
  axis.units.assign(kAxisParamUnits, kAxisParamUnits + kNumAxisParams);
  axis.values = Eigen::Map<const Eigen::Vector4d>(run.axis.params.data());
  axis.covariance = run.axis.covariance;
  add("axis", &axis, axis.names);
  add("extrinsic", &run.extrinsic.covariance,
      {"left_from_cloud_rx", "left_from_cloud_ry", "left_from_cloud_rz",
       "left_from_cloud_tx", "left_from_cloud_ty", "left_from_cloud_tz"});
  return blocks;
}

// The rows of the joint draws (property "joint", value the draw's number).
std::string RunJointDraws(const std::vector<JointBlock>& blocks,
                          const MetricEvaluator& evaluator,
                          const PerturbationSweepSpec& spec) {
  std::mt19937_64 rng(spec.seed + 2);
  const auto normal = [&]() {  // Box-Muller: the same bits on every library
    const double u1 = (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53;
    return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
  };
  std::string rows;
  for (int d = 1; d <= spec.joint_draws; ++d) {
    RigState state = evaluator.Calibrated();
    for (const JointBlock& b : blocks) {
      Eigen::VectorXd z(b.names.size());
      for (int i = 0; i < z.size(); ++i) z[i] = normal();
      const Eigen::VectorXd delta = b.lower * z;
      for (int i = 0; i < z.size(); ++i)
        state = Moved(state, b.file, b.names[i], delta[i]);
    }
    const Metrics m = evaluator.Evaluate(state);
    for (int k = 0; k < 5; ++k) {
      rows += Row("joint", std::to_string(d), spec.seed, kMetricNames[k],
                  MetricValue(m, k), kMetricUnits[k]);
    }
  }
  return rows;
}

// --- Reading the rows back and the report
// ----------------------------------------

struct ParsedRow {
  std::string property, value, metric, unit;
  double number = 0;
};

std::vector<ParsedRow> ParseRows(const std::string& csv,
                                 const std::string& path) {
  std::vector<ParsedRow> rows;
  std::istringstream in(csv);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::string field;
    std::istringstream l(line);
    while (std::getline(l, field, ',')) f.push_back(field);
    char* end = nullptr;
    const double v = f.size() == 6 ? std::strtod(f[4].c_str(), &end) : 0.0;
    if (f.size() != 6 || end == f[4].c_str()) {
      throw InputError(path, "line " + std::to_string(n),
                       "property,property_value,seed,metric,value,unit",
                       "'" + line + "'");
    }
    rows.push_back({f[0], f[1], f[3], f[5], v});
  }
  return rows;
}

// The value of `metric` at offset x, by linear interpolation between the
// sweep's points (NaN outside).
double Interpolate(const std::vector<double>& x, const std::vector<double>& y,
                   double at) {
  for (size_t i = 0; i + 1 < x.size(); ++i) {
    if (at >= x[i] && at <= x[i + 1]) {
      const double t = x[i + 1] > x[i] ? (at - x[i]) / (x[i + 1] - x[i]) : 0;
      return y[i] + t * (y[i + 1] - y[i]);
    }
  }
  return std::nan("");
}

ParameterResponse ResponseOf(const std::string& name,
                             const std::vector<ParsedRow>& rows) {
  ParameterResponse r;
  r.name = name;
  std::map<std::string, std::map<double, double>> by_metric;
  for (const ParsedRow& row : rows) {
    if (row.metric == "calibrated") {
      r.calibrated = row.number;
      r.unit = row.unit;
    } else if (row.metric == "sigma") {
      r.sigma = row.number;
    } else if (row.metric == "truth_offset") {
      r.truth_offset = row.number;
    } else if (row.metric == "pixel_shift_analytic") {
      r.pixel_shift_analytic = row.number;
    } else if (row.metric == "colour_change_analytic") {
      r.colour_change_analytic = row.number;
    } else {
      by_metric[row.metric][std::strtod(row.value.c_str(), nullptr)] =
          row.number;
    }
  }
  for (const char* metric : kMetricNames) {
    std::vector<double> values;
    const std::map<double, double>& m = by_metric[metric];
    if (r.offsets.empty()) {
      for (const auto& [x, y] : m) r.offsets.push_back(x);
    }
    for (double x : r.offsets) {
      const auto it = m.find(x);
      values.push_back(it == m.end() ? std::nan("") : it->second);
    }
    r.metrics.push_back({metric, values});
  }
  const std::vector<double>& x = r.offsets;
  const auto metric = [&](const char* name) -> const std::vector<double>& {
    for (const auto& [n, v] : r.metrics) {
      if (n == name) return v;
    }
    LOG(FATAL) << name;
  };
  // The RMSE's minimum: a parabola through the lowest point and its
  // neighbours.
  const std::vector<double>& rmse = metric("cloud_rmse_m");
  int best = -1;
  for (size_t i = 0; i < rmse.size(); ++i) {
    if (std::isfinite(rmse[i]) && (best < 0 || rmse[i] < rmse[best]))
      best = static_cast<int>(i);
  }
  // A parameter that does not move the cloud (the stereo pair's) leaves
  // the RMSE flat: no minimum.
  double lowest = kInf, highest = -kInf;
  for (double v : rmse) {
    if (!std::isfinite(v)) continue;
    lowest = std::min(lowest, v);
    highest = std::max(highest, v);
  }
  if (!(highest > lowest)) best = -1;
  r.rmse_min_offset = best >= 0 ? x[best] : std::nan("");
  r.rmse_min_at_edge = best == 0 || best + 1 == static_cast<int>(x.size());
  if (best > 0 && best + 1 < static_cast<int>(x.size())) {
    const double x0 = x[best - 1], x1 = x[best], x2 = x[best + 1];
    const double y0 = rmse[best - 1], y1 = rmse[best], y2 = rmse[best + 1];
    const double num =
        (x1 - x0) * (x1 - x0) * (y1 - y2) - (x1 - x2) * (x1 - x2) * (y1 - y0);
    const double den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0);
    if (den != 0 && std::isfinite(num / den))
      r.rmse_min_offset = x1 - 0.5 * num / den;
  }
  r.rmse_min_sigmas = r.rmse_min_offset / r.sigma;
  for (const char* name :
       {"cloud_rmse_m", "wrong_colour_share", "ball_reprojection_px"}) {
    const std::vector<double>& y = metric(name);
    const double at0 = Interpolate(x, y, 0.0);
    r.rise.push_back({name,
                      {Interpolate(x, y, -r.sigma) - at0,
                       Interpolate(x, y, r.sigma) - at0}});
  }
  // The sweep's slopes at the smallest offsets either side of 0.
  const auto slope = [&](const std::vector<double>& y) {
    double sum = 0;
    int n = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      if (x[i] != 0) continue;
      if (i > 0 && std::isfinite(y[i - 1])) {
        sum += y[i - 1] / std::abs(x[i - 1]);
        ++n;
      }
      if (i + 1 < x.size() && std::isfinite(y[i + 1])) {
        sum += y[i + 1] / std::abs(x[i + 1]);
        ++n;
      }
    }
    return n > 0 ? sum / n : std::nan("");
  };
  r.pixel_shift_sweep = slope(metric("pixel_shift_px"));
  r.colour_change_sweep = slope(metric("colour_change_levels"));
  return r;
}

// --- Files
// -----------------------------------------------------------------------

fs::path ParameterRunFile(const std::string& out, const std::string& stem) {
  return fs::path(out) / "runs" / (stem + ".csv");
}

std::string FileStem(const std::string& name) {
  std::string s = name;
  for (char& c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.'))
      c = '_';
  }
  return s;
}

std::string PlotOf(const ParameterResponse& r, size_t k) {
  SvgPlot plot;
  const std::string& metric = r.metrics[k].first;
  const std::string unit = kMetricUnits[k];
  const double scale = PrintedScale(unit);
  plot.title = r.name + ": " + metric + " against its offset";
  plot.x_label = r.name + " offset (" + r.unit + ")";
  plot.y_label = metric + " (" + PrintedUnit(unit) + ")";
  SvgSeries s;
  s.label = metric;
  s.line = true;
  s.x = r.offsets;
  for (double v : r.metrics[k].second) s.y.push_back(v * scale);
  plot.series.push_back(s);
  if (r.sigma > 0) {
    SvgXBand band;
    band.x_lo = -r.sigma;
    band.x_hi = r.sigma;
    band.label = "calibrated +- 1 sigma";
    plot.x_bands.push_back(band);
  }
  SvgVLine at;
  at.x = 0;
  at.label = "calibrated";
  plot.vlines.push_back(at);
  if (std::isfinite(r.truth_offset)) {
    SvgVLine truth;
    truth.x = r.truth_offset;
    truth.label = "truth";
    truth.colour = "#2ca02c";
    plot.vlines.push_back(truth);
  }
  return RenderSvgPlot(plot);
}

void EmitResponse(YAML::Emitter* out, const ParameterResponse& r) {
  YAML::Emitter& y = *out;
  y << YAML::BeginMap;
  y << YAML::Key << "name" << YAML::Value << r.name;
  y << YAML::Key << "unit" << YAML::Value << r.unit;
  y << YAML::Key << "calibrated" << YAML::Value << r.calibrated;
  y << YAML::Key << "sigma" << YAML::Value << r.sigma;
  y << YAML::Key << "truth_offset" << YAML::Value << r.truth_offset;
  y << YAML::Key << "cloud_rmse_minimum_offset" << YAML::Value
    << r.rmse_min_offset;
  y << YAML::Key << "cloud_rmse_minimum_sigmas" << YAML::Value
    << r.rmse_min_sigmas;
  y << YAML::Key << "cloud_rmse_minimum_at_edge" << YAML::Value
    << r.rmse_min_at_edge;
  y << YAML::Key << "rise_at_minus_plus_sigma" << YAML::Value << YAML::BeginMap;
  for (const auto& [metric, rise] : r.rise) {
    y << YAML::Key << metric << YAML::Value << YAML::Flow << YAML::BeginSeq
      << rise.first << rise.second << YAML::EndSeq;
  }
  y << YAML::EndMap;
  y << YAML::Key << "pixel_shift_px_per_unit" << YAML::Value << YAML::BeginMap
    << YAML::Key << "sweep" << YAML::Value << r.pixel_shift_sweep << YAML::Key
    << "analytic" << YAML::Value << r.pixel_shift_analytic << YAML::EndMap;
  y << YAML::Key << "colour_change_levels_per_unit" << YAML::Value
    << YAML::BeginMap << YAML::Key << "sweep" << YAML::Value
    << r.colour_change_sweep << YAML::Key << "analytic" << YAML::Value
    << r.colour_change_analytic << YAML::EndMap;
  y << YAML::EndMap;
}

// Each metric's mean, median and 95th percentile (nearest rank) over the
// joint draws.
std::vector<JointMetricSummary> JointSummary(
    const std::vector<ParsedRow>& rows) {
  std::vector<JointMetricSummary> out;
  for (int k = 0; k < 5; ++k) {
    std::vector<double> v;
    for (const ParsedRow& row : rows) {
      if (row.metric == kMetricNames[k] && std::isfinite(row.number))
        v.push_back(row.number);
    }
    JointMetricSummary j;
    j.metric = kMetricNames[k];
    j.unit = kMetricUnits[k];
    j.draws = static_cast<int>(v.size());
    if (!v.empty()) {
      std::sort(v.begin(), v.end());
      double sum = 0;
      for (double x : v) sum += x;
      j.mean = sum / v.size();
      j.median = Median(v);
      const size_t rank = static_cast<size_t>(std::ceil(0.95 * v.size()));
      j.p95 = v[std::max<size_t>(rank, 1) - 1];
    }
    out.push_back(j);
  }
  return out;
}

// Every present parameter's rows into the result and the files.
PerturbationSweepResult Summarise(const PerturbationSweepOptions& o,
                                  const std::vector<ParameterPlan>& plans,
                                  bool joint_present,
                                  std::vector<std::string> notes) {
  PerturbationSweepResult result;
  result.notes = std::move(notes);
  std::string csv = kRunCsvHeader;
  std::map<std::string, std::string> files;
  for (const ParameterPlan& plan : plans) {
    const fs::path path = ParameterRunFile(o.out_dir, FileStem(plan.stem));
    if (!fs::exists(path)) continue;
    const std::string text = ReadFileBytes(path.string());
    csv += text;
    const ParameterResponse r =
        ResponseOf(plan.spec.name, ParseRows(text, path.string()));
    for (size_t k = 0; k < r.metrics.size(); ++k) {
      files[FileStem(r.name) + "_" + r.metrics[k].first + ".svg"] =
          PlotOf(r, k);
    }
    result.parameters.push_back(r);
  }
  if (joint_present) {
    const std::string path = ParameterRunFile(o.out_dir, "joint").string();
    const std::string text = ReadFileBytes(path);
    csv += text;
    result.joint = JointSummary(ParseRows(text, path));
  }
  files["sweep.csv"] = csv;
  YAML::Emitter y;
  y.SetDoublePrecision(8);
  y << YAML::BeginMap;
  y << YAML::Key << "kind" << YAML::Value << "perturbation";
  y << YAML::Key << "dataset" << YAML::Value << o.spec.dataset;
  y << YAML::Key << "calibration" << YAML::Value << o.spec.calibration;
  y << YAML::Key << "notes" << YAML::Value << result.notes;
  y << YAML::Key << "parameters" << YAML::Value << YAML::BeginSeq;
  for (const ParameterResponse& r : result.parameters) EmitResponse(&y, r);
  y << YAML::EndSeq;
  if (!result.joint.empty()) {
    y << YAML::Key << "joint_draws" << YAML::Value << YAML::BeginSeq;
    for (const JointMetricSummary& j : result.joint) {
      y << YAML::BeginMap << YAML::Key << "metric" << YAML::Value << j.metric
        << YAML::Key << "unit" << YAML::Value << j.unit << YAML::Key << "draws"
        << YAML::Value << j.draws << YAML::Key << "mean" << YAML::Value
        << j.mean << YAML::Key << "median" << YAML::Value << j.median
        << YAML::Key << "p95" << YAML::Value << j.p95 << YAML::EndMap;
    }
    y << YAML::EndSeq;
  }
  y << YAML::EndMap;
  files["summary.yaml"] = std::string(y.c_str()) + "\n";
  for (const auto& [name, contents] : files) {
    WriteFileAtomically((fs::path(o.out_dir) / name).string(), contents);
    result.written.push_back(name);
  }
  return result;
}

}  // namespace

// --- The spec
// ---------------------------------------------------------------------

std::string PerturbationParameterNames() {
  std::string s =
      "stereo.{left,right}_{fx,fy,cx,cy,k1,k2,p1,p2,k3}, "
      "stereo.right_from_left_{rx,ry,rz,tx,ty,tz}, axis.{";
  for (int k = 0; k < kNumAxisParams; ++k)
    s += std::string(k ? "," : "") + kAxisParamNames[k];
  return s + "}, extrinsic.{rx,ry,rz,tx,ty,tz,yaw,pitch,roll}";
}

std::string SweepSpecKind(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "sweep spec");
  const YamlMapReader m(path, root, "", "a sweep spec map");
  const std::string kind =
      m.Has("kind") ? m.Get<std::string>("kind", "design or perturbation")
                    : "design";
  if (kind != "design" && kind != "perturbation")
    m.Fail("kind", "design or perturbation", "'" + kind + "'");
  return kind;
}

PerturbationSweepSpec LoadPerturbationSweepSpec(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "sweep spec");
  const YamlMapReader m(path, root, "", "a sweep spec map");
  m.RejectUnknownKeys({"kind", "dataset", "calibration", "parameters",
                       "joint_draws", "fixed_points", "rmse_points", "seed"});
  if (m.Get<std::string>("kind", "perturbation") != "perturbation")
    m.Fail("kind", "perturbation", "'" + m.Get<std::string>("kind", "") + "'");
  PerturbationSweepSpec spec;
  spec.path = path;
  spec.dataset =
      PathBesideSpec(path, m.Get<std::string>("dataset", "a dataset folder"));
  spec.calibration = PathBesideSpec(
      path, m.Get<std::string>("calibration", "a calibration folder"));
  for (const YamlMapReader& p :
       m.MapList("parameters", false, "a list of parameters",
                 "a map {name, range or range_sigmas, steps}")) {
    p.RejectUnknownKeys({"name", "range", "range_sigmas", "steps"});
    PerturbedParameter q;
    q.name = p.Get<std::string>("name", "a parameter name");
    if (!ResolveName(q.name, &q.file, &q.coordinate))
      p.Fail("name", "one of " + PerturbationParameterNames(),
             "'" + q.name + "'");
    q.in_sigmas = p.Has("range_sigmas");
    if (q.in_sigmas == p.Has("range"))
      p.FailSelf("exactly one of range and range_sigmas", "both or neither");
    const char* key = q.in_sigmas ? "range_sigmas" : "range";
    const std::vector<double> r = p.GetDoubles(key, 2, 2, "[lo, hi], lo < hi");
    if (!(r[0] < r[1]))
      p.Fail(key, "[lo, hi] with lo < hi", Sprintf("[%g, %g]", r[0], r[1]));
    q.lo = r[0];
    q.hi = r[1];
    q.steps = p.GetOr<int>("steps", 21, "an integer in [3, 2001]");
    if (!(q.steps >= 3 && q.steps <= 2001))
      p.Fail("steps", "an integer in [3, 2001]", std::to_string(q.steps));
    for (const PerturbedParameter& other : spec.parameters) {
      if (other.file == q.file && other.coordinate == q.coordinate)
        p.Fail("name", "a parameter not already in the list",
               "'" + q.name + "'");
    }
    spec.parameters.push_back(q);
  }
  spec.joint_draws =
      m.GetOr<int>("joint_draws", 0, "an integer in [0, 100000]");
  if (!(spec.joint_draws >= 0 && spec.joint_draws <= 100000))
    m.Fail("joint_draws", "an integer in [0, 100000]",
           std::to_string(spec.joint_draws));
  if (spec.parameters.empty() && spec.joint_draws == 0)
    m.Fail("parameters", "at least one parameter (or joint_draws > 0)",
           "an empty list");
  spec.fixed_points =
      m.GetOr<int>("fixed_points", 1000, "an integer in [1, 1000000]");
  if (!(spec.fixed_points >= 1 && spec.fixed_points <= 1000000))
    m.Fail("fixed_points", "an integer in [1, 1000000]",
           std::to_string(spec.fixed_points));
  spec.rmse_points =
      m.GetOr<int>("rmse_points", 20000, "an integer in [100, 10000000]");
  if (!(spec.rmse_points >= 100 && spec.rmse_points <= 10000000))
    m.Fail("rmse_points", "an integer in [100, 10000000]",
           std::to_string(spec.rmse_points));
  spec.seed = m.GetOr<uint64_t>("seed", 1, "a seed (an integer)");
  return spec;
}

bool PerturbationSweepOptions::Check(std::string* why) const {
  const auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (out_dir.empty()) return fail("out_dir: an output directory is required");
  if (!(threads >= 1 && threads <= 1024))
    return fail("threads must lie in [1, 1024]");
  if (!(shard_count >= 1 && shard_index >= 0 && shard_index < shard_count))
    return fail("shard: index I of N needs 0 <= I < N");
  if (spec.parameters.empty() && spec.joint_draws == 0)
    return fail("spec: no parameter and no joint draws");
  return true;
}

PerturbationSweepResult RunPerturbationSweep(
    const PerturbationSweepOptions& o) {
  std::string why;
  CHECK(o.Check(&why)) << why;
  RequireOutputDirectoryPath(o.out_dir);
  const auto progress = [&](const std::string& line) {
    if (o.progress) o.progress(line);
  };
  progress("reading " + o.spec.dataset + " and " + o.spec.calibration);
  const CalibratedRun run = LoadCalibratedRun(o.spec);
  std::vector<ParameterPlan> plans;
  for (size_t i = 0; i < o.spec.parameters.size(); ++i)
    plans.push_back(PlanParameter(o.spec, i, run));
  std::vector<std::string> notes;
  const MetricEvaluator evaluator(run, o.spec, o.threads, &notes);
  std::vector<JointBlock> blocks;
  if (o.spec.joint_draws > 0) blocks = JointBlocks(run, &notes);
  EnsureDirectory((fs::path(o.out_dir) / "runs").string());
  const size_t jobs = plans.size() + (o.spec.joint_draws > 0 ? 1 : 0);
  for (size_t i = 0; i < jobs; ++i) {
    if (static_cast<int>(i % o.shard_count) != o.shard_index) continue;
    const bool joint = i == plans.size();
    const std::string stem = joint ? "joint" : FileStem(plans[i].stem);
    const fs::path file = ParameterRunFile(o.out_dir, stem);
    if (fs::exists(file)) {
      progress(stem + ": done before, kept");
      continue;
    }
    const SteadyTime start = Now();
    const std::string rows =
        joint ? RunJointDraws(blocks, evaluator, o.spec)
              : RunParameter(plans[i], evaluator, o.spec.seed);
    WriteFileAtomically(file.string(), rows);
    progress(Sprintf("%s: %zu values in %.1f s", stem.c_str(),
                     joint ? static_cast<size_t>(o.spec.joint_draws)
                           : plans[i].offsets.size(),
                     SecondsSince(start)));
  }
  return Summarise(o, plans,
                   o.spec.joint_draws > 0 &&
                       fs::exists(ParameterRunFile(o.out_dir, "joint")),
                   notes);
}

std::string FormatPerturbationSweep(const PerturbationSweepResult& result) {
  std::ostringstream s;
  s << "Perturbation sweep: each parameter moved alone, the others at their "
       "calibrated values\n";
  for (const ParameterResponse& r : result.parameters) {
    s << Sprintf("%s: calibrated %.6g %s, sigma %.3g %s\n", r.name.c_str(),
                 r.calibrated, r.unit.c_str(), r.sigma, r.unit.c_str());
    if (std::isfinite(r.rmse_min_offset)) {
      s << Sprintf("  cloud RMSE minimum at %+.4g %s (%+.2f sigma%s)",
                   r.rmse_min_offset, r.unit.c_str(), r.rmse_min_sigmas,
                   r.rmse_min_at_edge ? ", at the edge of the range" : "");
    } else {
      s << "  cloud RMSE: flat (the parameter does not move the cloud)";
    }
    if (std::isfinite(r.truth_offset)) {
      s << Sprintf("; the truth at %+.4g %s (%+.2f sigma)", r.truth_offset,
                   r.unit.c_str(), r.truth_offset / r.sigma);
    }
    s << "\n";
    for (const auto& [metric, rise] : r.rise) {
      const std::string unit = metric == "cloud_rmse_m"           ? "mm"
                               : metric == "ball_reprojection_px" ? "px"
                                                                  : "";
      const double scale = metric == "cloud_rmse_m" ? 1e3 : 1.0;
      s << Sprintf("  %s rise at -/+ 1 sigma: %+.4g / %+.4g %s\n",
                   metric.c_str(), scale * rise.first, scale * rise.second,
                   unit.c_str());
    }
    const auto ratio = [](double a, double b) {
      return b != 0 ? a / b : std::nan("");
    };
    if (r.pixel_shift_analytic == 0) {
      s << "  pixel shift and colour change: none (the parameter does not "
           "move the left image)\n";
      continue;
    }
    s << Sprintf(
        "  pixel shift %.4g px/%s (analytic %.4g, ratio %.3f); colour change "
        "%.4g levels/%s (analytic %.4g, ratio %.3f)\n",
        r.pixel_shift_sweep, r.unit.c_str(), r.pixel_shift_analytic,
        ratio(r.pixel_shift_sweep, r.pixel_shift_analytic),
        r.colour_change_sweep, r.unit.c_str(), r.colour_change_analytic,
        ratio(r.colour_change_sweep, r.colour_change_analytic));
  }
  if (!result.joint.empty()) {
    s << "Joint draws (every parameter at once from the files' "
         "covariances):\n";
    for (const JointMetricSummary& j : result.joint) {
      const double scale = PrintedScale(j.unit);
      const std::string unit = PrintedUnit(j.unit);
      s << Sprintf("  %-22s %d draws: mean %.4g, median %.4g, 95 %% %.4g %s\n",
                   j.metric.c_str(), j.draws, scale * j.mean, scale * j.median,
                   scale * j.p95, unit.c_str());
    }
  }
  for (const std::string& n : result.notes) s << "note: " << n << "\n";
  return s.str();
}

bool LeftPixelOfReturn(const CloudPoint& point, const CameraIntrinsics& left,
                       const std::array<double, kNumAxisParams>& axis_params,
                       const AxisGauge& gauge, const Rigid3d& left_from_cloud,
                       Eigen::Vector2d* uv, PixelJacobian* jacobian) {
  using Jet = ceres::Jet<double, kJetSize>;
  Jet intr[BrownConradyModel::kNumParams];
  for (int k = 0; k < BrownConradyModel::kNumParams; ++k)
    intr[k] = Jet(left.params[k], kJetIntrinsics + k);
  Jet axis[kNumAxisParams];
  for (int k = 0; k < kNumAxisParams; ++k)
    axis[k] = Jet(axis_params[k], kJetAxis + k);
  // servo_from_lidar = (Exp(tilt_x, rotation_y, tilt_z), (offset_x,
  // translation_y, offset_z)), residuals/point_to_plane.h.
  const Jet w[3] = {axis[0], Jet(gauge.rotation_y_rad), axis[1]};
  const Jet p_lidar[3] = {Jet(point.range_m * std::cos(point.alpha_rad)),
                          Jet(point.range_m * std::sin(point.alpha_rad)),
                          Jet(0.0)};
  Jet p_servo[3];
  ceres::AngleAxisRotatePoint(w, p_lidar, p_servo);
  p_servo[0] += axis[2];
  p_servo[1] += Jet(gauge.translation_y_m);
  p_servo[2] += axis[3];
  // p_in_cloud = Rservo(beta) p_servo; then R of left_from_cloud.
  const Eigen::Matrix3d rs = left_from_cloud.rotation.toRotationMatrix() *
                             ServoRotation(point.beta_rad).toRotationMatrix();
  Jet p_rotated[3];
  for (int i = 0; i < 3; ++i) {
    p_rotated[i] =
        rs(i, 0) * p_servo[0] + rs(i, 1) * p_servo[1] + rs(i, 2) * p_servo[2];
  }
  // The left tangent Exp(dr) at dr = 0, and the translation.
  const Jet dr[3] = {Jet(0.0, kJetExtrinsic + 0), Jet(0.0, kJetExtrinsic + 1),
                     Jet(0.0, kJetExtrinsic + 2)};
  Jet p_left[3];
  ceres::AngleAxisRotatePoint(dr, p_rotated, p_left);
  for (int i = 0; i < 3; ++i) {
    p_left[i] += Jet(left_from_cloud.translation[i], kJetExtrinsic + 3 + i);
  }
  Jet out[2];
  if (!BrownConradyModel::Project(intr, p_left, out)) return false;
  for (int i = 0; i < 2; ++i) {
    (*uv)[i] = out[i].a;
    jacobian->row(i) = out[i].v.transpose();
  }
  return true;
}

}  // namespace mmcal
