// End-to-end axis-offset calibration on the synthetic lab
// (configs/scenes/lab_static.yaml, configs/rig_paper.yaml: the scanner 9.5 mm
// along x and -7.3 mm along z off the servo axis, tilted 0.8 deg about x and
// -1.2 deg about z). Checks (docs/method.md, "Targets"):
//  1. every parameter within 3 reported sigma of the truth; with 4 scans a
//     stop, 1-sigma <= 3 mm (offsets) and <= 0.05 deg (tilts), k = 1
//     reported too; planarity RMS after calibration within 10 % of the
//     modelled range noise of the points used (before: printed);
//  2. mean NEES (4 dof) over 30 seeds inside the chi-square 95 % band;
//  3. a single wall and a sweep too narrow: unobservable parameters named,
//     the result flagged unusable;
//  4. averaging k = 1, 4, 16 scans a stop lowers the planarity RMS by
//     sqrt(k) within kAveragingTolerance.
//
// Sweeps: the lab is ray-cast once per geometry by SimulateSweep without
// noise and quantisation (the beam footprint, mixed pixels and material
// biases stay), then each seed adds the simulator's own range noise
// (RangeNoiseModel, Gaussian, then 1 mm quantisation and the range limits:
// datasets/lidar_simulator.cc) per scan, so 30 seeds or 16 repeated scans a
// stop cost one ray cast. Checks 1 and 4 use the full sweep (180 deg in
// 2-count steps, 1025 stops); the NEES loop uses 8-count steps (257 stops,
// a quarter of the points) to keep the run near a minute. Planarity is
// compared with the modelled sigma of the very points used (range sigma x
// incidence / sqrt(n averaged)): the lab's planes are plaster, wallpaper,
// floor tiles and ceiling, whose range bias is 0; the black case (8 mm bias)
// and the balls are too small to become planes, and a mixed pixel or a ball
// point on a wall lies within the noise or is rejected. Label "system".
#include "solvers/axis_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "calib/core/chi_square.h"
#include "calib/core/parallel.h"
#include "calib/lidar/lidar_cloud.h"
#include "datasets/lidar_simulator.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "solvers/axis_report.h"

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;
// Check 1.
constexpr double kMaxSigmas = 3.0;
constexpr double kMaxOffsetSigmaM = 0.003;
constexpr double kMaxTiltSigmaRad = 0.05 * kDeg;
constexpr double kPlanarityTolerance = 0.10;  // |after / modelled - 1|
// Check 2.
constexpr int kNeesDraws = 30;
// Check 4: |(RMS(1) / RMS(k)) / sqrt(k) - 1|.
constexpr double kAveragingTolerance = 0.10;

struct Lab {
  RigConfig rig;
  SceneConfig scene;
};

const Lab& TheLab() {
  static const Lab* lab = [] {
    const std::string root = MMCAL_SOURCE_DIR;
    auto* l = new Lab;
    l->rig = LoadRig(root + "/configs/rig_paper.yaml");
    l->scene =
        LoadSceneConfig(root + "/configs/scenes/lab_static.yaml", l->rig);
    return l;
  }();
  return *lab;
}

LidarSimOptions NoiseFreeOptions(const Lab& lab, int step_counts) {
  LidarSimOptions o;
  o.lidar = lab.rig.lidar;
  o.servo = lab.rig.servo;
  o.step_counts = step_counts;
  o.add_noise = false;
  o.quantise_mm = false;
  o.num_threads = 2;
  return o;
}

// The simulator's noise on a noise-free stop-and-go sweep (one scan a
// stop), k scans a stop, timestamped as SimulateSweep does: scan r at stop
// j at j * (settle + k * scan_time) + r * scan_time.
Sweep NoisyRepeats(const Sweep& clean, const LidarSimOptions& sim, int k,
                   uint64_t seed) {
  Sweep out = clean;
  out.scans.clear();
  out.scans.reserve(clean.scans.size() * k);
  const double stop_period = sim.settle_time_s + k * sim.lidar.scan_time_s;
  for (size_t j = 0; j < clean.scans.size(); ++j) {
    for (int r = 0; r < k; ++r) {
      SweepScan s = clean.scans[j];
      s.timestamp_s = j * stop_period + r * sim.lidar.scan_time_s;
      std::mt19937_64 rng(SplitMix64(seed ^ SplitMix64(j * k + r)));
      std::normal_distribution<double> normal(0.0, 1.0);
      for (float& range : s.ranges_m) {
        if (!clean.IsValidRange(range)) continue;  // an error code stays
        double noisy = range + sim.noise.Sigma(range) * normal(rng);
        noisy = std::round(noisy * 1000.0) / 1000.0;
        if (noisy < sim.lidar.range_min_m) {
          range = ErrorCodeRange(kErrorTooNearMm);
        } else if (noisy > sim.lidar.range_max_m) {
          range = ErrorCodeRange(kErrorNoEchoMm);
        } else {
          range = static_cast<float>(noisy);
        }
      }
      out.scans.push_back(std::move(s));
    }
  }
  return out;
}

const Sweep& CleanLabSweep(int step_counts) {
  static std::map<int, Sweep>* cache = new std::map<int, Sweep>;
  auto it = cache->find(step_counts);
  if (it == cache->end()) {
    const Lab& lab = TheLab();
    it =
        cache
            ->emplace(step_counts,
                      SimulateSweep(lab.scene.scene, lab.scene.world_from_cloud,
                                    lab.rig.servo_from_lidar,
                                    NoiseFreeOptions(lab, step_counts)))
            .first;
  }
  return it->second;
}

std::array<double, 4> Truth() {
  return AxisParamsFromServoFromLidar(TheLab().rig.servo_from_lidar);
}

AxisCalibrationResult CalibrateLab(
    int step_counts, int k, uint64_t seed,
    const AxisCalibrationOptions& options = AxisCalibrationOptions()) {
  const Lab& lab = TheLab();
  const Sweep sweep = NoisyRepeats(CleanLabSweep(step_counts),
                                   NoiseFreeOptions(lab, step_counts), k, seed);
  return CalibrateAxisFromSweep(sweep, CloudOptions(), AxisCalibrationConfig(),
                                options);
}

double Nees(const AxisCalibrationResult& r) {
  const std::array<double, 4> truth = Truth();
  Eigen::Vector4d e;
  for (int i = 0; i < 4; ++i) e(i) = r.params[i] - truth[i];
  const Eigen::Matrix4d c = r.summary.covariance.covariance;
  return e.dot(c.ldlt().solve(e));
}

void PrintResult(const char* label, const AxisCalibrationResult& r) {
  const std::array<double, 4> truth = Truth();
  const AxisCalibrationSummary& s = r.summary;
  const Eigen::VectorXd sig = s.covariance.Sigmas();
  std::printf("%s: %s, %d points in %zu planes, %.2f s\n", label,
              s.usable ? "usable" : "NOT USABLE", s.num_points_used,
              s.planes.size(), s.total_time_s);
  const double scale[4] = {1 / kDeg, 1 / kDeg, 1e3, 1e3};
  const char* unit[4] = {"deg", "deg", "mm", "mm"};
  for (int k = 0; k < 4; ++k) {
    std::printf("  %-9s %9.4f +- %.4f %s, truth %.4f, error %+.2f sigma\n",
                kAxisParamNames[k], r.params[k] * scale[k], sig(k) * scale[k],
                unit[k], truth[k] * scale[k],
                (r.params[k] - truth[k]) / sig(k));
  }
  std::printf(
      "  planarity RMS before %.2f mm, after %.2f mm, modelled %.2f mm "
      "(after / modelled %.4f), sigma0^2 %.4f\n",
      1e3 * s.rms_before_m, 1e3 * s.rms_after_m, 1e3 * s.expected_rms_m,
      s.rms_after_m / s.expected_rms_m, s.variance_factor);
}

void ExpectWithinSigmas(const AxisCalibrationResult& r) {
  const std::array<double, 4> truth = Truth();
  ASSERT_TRUE(r.summary.covariance.ok) << r.summary.covariance.message;
  const Eigen::VectorXd sig = r.summary.covariance.Sigmas();
  for (int k = 0; k < 4; ++k) {
    EXPECT_LE(std::abs(r.params[k] - truth[k]), kMaxSigmas * sig(k))
        << kAxisParamNames[k];
  }
}

void ExpectPlanarityMatchesNoise(const AxisCalibrationResult& r) {
  const AxisCalibrationSummary& s = r.summary;
  EXPECT_NEAR(s.rms_after_m / s.expected_rms_m, 1.0, kPlanarityTolerance);
  for (const AxisPlaneStatistics& p : s.planes) {
    EXPECT_NEAR(p.rms_after_m / p.expected_rms_m, 1.0, kPlanarityTolerance)
        << "plane " << p.plane.normal.transpose() << " " << p.plane.offset_m;
  }
  // The uncorrected cloud is visibly worse.
  EXPECT_GT(s.rms_before_m, (1 + kPlanarityTolerance) * s.rms_after_m);
}

// Check 1 (and the sqrt(k) of check 4 for k = 1, 4, 16).
TEST(AxisCalibrationLab, RecoversTheMountAndAveragingLowersPlanarity) {
  double rms[3] = {0, 0, 0};
  const int ks[3] = {1, 4, 16};
  for (int i = 0; i < 3; ++i) {
    const int k = ks[i];
    const AxisCalibrationResult r = CalibrateLab(2, k, 100 + k);
    char label[64];
    std::snprintf(label, sizeof label, "lab, 2-count steps, k = %d", k);
    PrintResult(label, r);
    ASSERT_TRUE(r.summary.usable) << r.summary.message;
    ExpectWithinSigmas(r);
    ExpectPlanarityMatchesNoise(r);
    if (k == 4) {
      const Eigen::VectorXd sig = r.summary.covariance.Sigmas();
      EXPECT_LE(sig(0), kMaxTiltSigmaRad);
      EXPECT_LE(sig(1), kMaxTiltSigmaRad);
      EXPECT_LE(sig(2), kMaxOffsetSigmaM);
      EXPECT_LE(sig(3), kMaxOffsetSigmaM);
      std::printf("%s\n", FormatAxisReport(r).c_str());
    }
    rms[i] = r.summary.rms_after_m;
  }
  for (int i = 1; i < 3; ++i) {
    const double ratio = rms[0] / rms[i];
    std::printf(
        "averaging k = %d: planarity RMS %.3f mm, k = 1 / k = %.3f "
        "(sqrt(k) = %.3f, ratio / sqrt(k) = %.4f)\n",
        ks[i], 1e3 * rms[i], ratio, std::sqrt(ks[i]), ratio / std::sqrt(ks[i]));
    EXPECT_NEAR(ratio / std::sqrt(ks[i]), 1.0, kAveragingTolerance)
        << "k = " << ks[i];
  }
}

// Check 2: the covariance is honest.
TEST(AxisCalibrationLab, MeanNeesInsideTheChiSquareBand) {
  double sum = 0.0;
  int within3 = 0;
  for (int d = 0; d < kNeesDraws; ++d) {
    const AxisCalibrationResult r = CalibrateLab(8, 1, 1000 + d);
    ASSERT_TRUE(r.summary.usable) << "draw " << d << ": " << r.summary.message;
    const double nees = Nees(r);
    sum += nees;
    within3 += nees < 16.25;  // chi2(4) 99.7 %
    if (d == 0) PrintResult("lab, 8-count steps, k = 1, draw 0", r);
  }
  const double mean = sum / kNeesDraws;
  const auto band = MeanNeesBand95(kNeesDraws, 4);
  std::printf(
      "mean NEES over %d draws (8-count steps, k = 1): %.3f (band "
      "%.3f..%.3f), %d draws inside chi2(4) 99.7 %%\n",
      kNeesDraws, mean, band.first, band.second, within3);
  RecordProperty("mean_nees_axis", std::to_string(mean));
  EXPECT_GT(mean, band.first);
  EXPECT_LT(mean, band.second);
}

// A room of one wall (6 x 6 m, 1.5 m from the servo axis; cloud frame =
// world), swept 180 deg in 4-count steps with noise.
AxisCalibrationResult CalibrateSingleWall(const Eigen::Vector3d& centre,
                                          const Eigen::Vector3d& u_axis,
                                          const Eigen::Vector3d& v_axis) {
  Scene scene;
  scene.materials.resize(1);
  scene.materials[0].name = "wall";
  Rectangle wall;
  wall.centre_in_world = centre;
  wall.u_axis = u_axis;
  wall.v_axis = v_axis;
  wall.half_u_m = 3.0;
  wall.half_v_m = 3.0;
  scene.rectangles.push_back(wall);
  const Lab& lab = TheLab();
  LidarSimOptions sim = NoiseFreeOptions(lab, 4);
  sim.add_noise = true;
  sim.quantise_mm = true;
  const Sweep sweep =
      SimulateSweep(scene, Rigid3d(), lab.rig.servo_from_lidar, sim);
  return CalibrateAxisFromSweep(sweep, CloudOptions(), AxisCalibrationConfig(),
                                AxisCalibrationOptions());
}

void ExpectFlagged(const AxisCalibrationResult& r,
                   const std::vector<std::string>& must_name) {
  EXPECT_FALSE(r.summary.usable);
  EXPECT_FALSE(r.summary.warnings.empty());
  for (const std::string& name : must_name) {
    EXPECT_NE(std::find(r.summary.unobservable.begin(),
                        r.summary.unobservable.end(), name),
              r.summary.unobservable.end())
        << name << " not named";
  }
  for (const std::string& name : r.summary.unobservable) {
    EXPECT_NE(r.summary.message.find(name), std::string::npos) << name;
  }
}

// Check 3a: a single wall the scanner's side faces (normal along the
// servo axis y). Its points come from the beams near the axis, whose y
// does not depend on the offsets (they slide the points within the wall)
// and, to first order, not on tilt_x: offset_x, offset_z and tilt_x are
// undetermined.
TEST(AxisCalibrationObservability, SingleSideWallIsFlagged) {
  const AxisCalibrationResult r =
      CalibrateSingleWall(Eigen::Vector3d(0, 1.5, 0), Eigen::Vector3d::UnitX(),
                          Eigen::Vector3d::UnitZ());  // normal -y
  std::printf("single wall across the servo axis:\n%s\n",
              FormatAxisReport(r).c_str());
  ExpectFlagged(r, {"offset_x", "offset_z"});
}

// A single wall in front (normal along the scanner's x at servo 0) is NOT
// degenerate for a scanner swept 180 deg: the offsets bend it by
// t (1 - cos beta) and the tilts twist it. Either way the answer must not
// be confidently wrong: flagged, or within 3 sigma of the truth.
TEST(AxisCalibrationObservability, SingleFrontWallIsNotConfidentlyWrong) {
  const AxisCalibrationResult r =
      CalibrateSingleWall(Eigen::Vector3d(1.5, 0, 0), Eigen::Vector3d::UnitZ(),
                          Eigen::Vector3d::UnitY());  // normal -x
  PrintResult("single wall in front", r);
  std::printf("%s\n", FormatAxisReport(r).c_str());
  if (r.summary.usable) {
    ExpectWithinSigmas(r);
  } else {
    EXPECT_FALSE(r.summary.unobservable.empty());
  }
}

// Check 3b: the lab seen through a sweep of 4 deg.
TEST(AxisCalibrationObservability, NarrowSweepIsFlagged) {
  const Lab& lab = TheLab();
  LidarSimOptions sim = NoiseFreeOptions(lab, 2);
  sim.sweep_start_rad = -2 * kDeg;
  sim.sweep_end_rad = 2 * kDeg;
  sim.add_noise = true;
  sim.quantise_mm = true;
  sim.scans_per_stop = 4;
  const Sweep sweep = SimulateSweep(lab.scene.scene, lab.scene.world_from_cloud,
                                    lab.rig.servo_from_lidar, sim);
  const AxisCalibrationResult r = CalibrateAxisFromSweep(
      sweep, CloudOptions(), AxisCalibrationConfig(), AxisCalibrationOptions());
  std::printf("lab through a 4 deg sweep:\n%s\n", FormatAxisReport(r).c_str());
  ExpectFlagged(r, {"offset_x", "offset_z"});
}

}  // namespace
}  // namespace mmcal
