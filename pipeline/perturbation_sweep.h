// Perturbation sweeps (`mmcal sweep` with `kind: perturbation`,
// docs/sensitivity.md, "Perturbation sweeps"): a calibrated run (a dataset
// and the stereo.yaml, axis.yaml and extrinsic.yaml calibrated from it) with
// one calibrated parameter moved over a range of offsets, the others kept,
// and how the products respond:
//   cloud_rmse_m          the point-to-plane RMSE of a fixed sample of the
//                         cloud against the reference, the cloud placed in
//                         the reference's frame THROUGH THE CAMERA (no
//                         ICP): ref_from_cloud = ref_from_left *
//                         left_from_cloud, ref_from_left from the truth
//                         (synthetic: truth ref_from_cloud * true
//                         cloud_from_left) or, without a truth, from ICP of
//                         the calibrated cloud (then the minimum sits at the
//                         calibrated value by construction);
//   wrong_colour_share    of a fixed sample of coloured points (synthetic
//                         datasets only, datasets/colour_truth.h);
//   ball_reprojection_px  RMS over the balls of extrinsic.yaml's
//                         measurements and both cameras of |projection of
//                         the lidar centre - image centre|;
//   pixel_shift_px        mean over a fixed set of points (seeded, coloured
//                         at the calibrated values) of |uv - uv_calibrated|
//                         in the left image;
//   colour_change_levels  mean over the same points of the mean |dR|, |dG|,
//                         |dB| (8-bit levels) of the bilinear colour.
// The calibration minimises the first three at its estimate (their rise at
// +-1 sigma is reported); the last two it does not, and for them the
// report gives the first-order sensitivity in the metric's unit per the
// parameter's printed unit two ways: from the sweep (the metric at the
// smallest offsets +-h, over h) and from the analytic Jacobian of each
// point's pixel (ceres::Jet through the lidar model, the extrinsic and the
// Brown-Conrady projection; the colour through the bilinear image
// gradient).
//
// Parameters by name, each of a calibration file's uncertainty block:
//   stereo.<name>     left_fx .. left_k3, right_fx .. right_k3,
//                     right_from_left_rx .. tz (stereo.yaml)
//   axis.<name>       tilt_x, tilt_z, offset_x, offset_z (axis.yaml)
//   extrinsic.<name>  left_from_cloud_rx .. tz, or rx .. tz, with yaw = ry,
//                     pitch = rx, roll = rz (the left camera's axes)
// Rotations move by the left tangent (R <- Exp(dr) R), the rest additively,
// as the files' covariances are written. Offsets are in the printed unit
// (deg for rad, mm for m, px, unitless).
//
// The spec (YAML; paths relative to the spec file):
//   kind: perturbation
//   dataset: ../../out/demo/dataset
//   calibration: ../../out/demo/calib    # stereo/stereo.yaml (or
//                                        # stereo.yaml), axis.yaml,
//                                        # extrinsic.yaml
//   parameters:
//     - {name: extrinsic.yaw, range: [-1, 1], steps: 41}
//     - {name: stereo.left_fx, range_sigmas: [-3, 3], steps: 25}
//   joint_draws: 0       # optional: draws of every parameter at once from
//                        # the files' covariances (block-diagonal)
//   fixed_points: 1000   # optional: the pixel-shift and colour points
//   rmse_points: 20000   # optional: the RMSE and wrong-colour sample
//   seed: 1              # optional: the samples and the joint draws
//
// Files (OUT):
//   OUT/runs/<parameter>.csv   one parameter's rows, written when it ends (a
//                              rerun skips it; --shard I/N takes the
//                              parameters at positions I, I + N, ...)
//   OUT/sweep.csv              every present parameter's rows (tidy:
//                              property,property_value,seed,metric,value,unit)
//   OUT/summary.yaml           per parameter the report below
//   OUT/<parameter>_<metric>.svg  the response with the 1-sigma band
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"
#include "calib/lidar/lidar_cloud.h"
#include "residuals/point_to_plane.h"

namespace mmcal {

// The columns of LeftPixelJacobian: the left intrinsics fx .. k3 (9), the
// axis block tilt_x .. offset_z (4) and left_from_cloud's left tangent
// rx .. tz (6).
inline constexpr int kPixelJacobianIntrinsics = 0;
inline constexpr int kPixelJacobianAxis = 9;
inline constexpr int kPixelJacobianExtrinsic = 13;
inline constexpr int kPixelJacobianColumns = 19;
using PixelJacobian = Eigen::Matrix<double, 2, kPixelJacobianColumns>;

// A lidar return's pixel in the left image (pixel centres at integers)
// under the given left camera, mount (axis block and gauge) and
// left_from_cloud, and its derivative with respect to the columns above
// (SI units: px, rad, m), by ceres::Jet through the lidar model
// (calib/lidar/lidar_model.h), the extrinsic and the Brown-Conrady
// projection. False for a point at or behind the camera.
bool LeftPixelOfReturn(const CloudPoint& point, const CameraIntrinsics& left,
                       const std::array<double, kNumAxisParams>& axis,
                       const AxisGauge& gauge, const Rigid3d& left_from_cloud,
                       Eigen::Vector2d* uv, PixelJacobian* jacobian);

struct PerturbedParameter {
  std::string name;        // as given in the spec (an alias kept)
  std::string file;        // "stereo", "axis", "extrinsic"
  std::string coordinate;  // the covariance block's name (left_fx, ...)
  // Offsets from the calibrated value, printed unit; either given directly
  // (range) or in sigmas (range_sigmas) and converted when the calibration
  // is read.
  double lo = 0, hi = 0;
  bool in_sigmas = false;
  int steps = 21;
};

struct PerturbationSweepSpec {
  std::string path;
  std::string dataset, calibration;
  std::vector<PerturbedParameter> parameters;
  int joint_draws = 0;
  int fixed_points = 1000;
  int rmse_points = 20000;
  uint64_t seed = 1;
};

// The names a spec may use (for messages and --help).
std::string PerturbationParameterNames();

// Reads and checks a spec (not yet against the calibration: see
// RunPerturbationSweep). Throws InputError naming the spec file, the key
// and what was expected.
PerturbationSweepSpec LoadPerturbationSweepSpec(const std::string& path);

// The spec's kind ("design" or "perturbation"; design when absent), for the
// command that dispatches on it. Throws InputError for another.
std::string SweepSpecKind(const std::string& path);

struct PerturbationSweepOptions {
  PerturbationSweepSpec spec;
  std::string out_dir;
  int threads = 2;
  int shard_index = 0, shard_count = 1;
  std::function<void(const std::string&)> progress;
  bool Check(std::string* why) const;
};

// One parameter's report.
struct ParameterResponse {
  std::string name, unit;  // printed unit
  double calibrated = 0;   // printed unit
  double sigma = 0;        // printed unit (NaN: no covariance)
  // Synthetic datasets: the truth's offset from the calibrated value
  // (printed unit, the parameter's coordinate); NaN without a truth.
  double truth_offset = 0;
  std::vector<double> offsets;
  // metric -> values per offset (NaN where not measured).
  std::vector<std::pair<std::string, std::vector<double>>> metrics;
  // The RMSE curve's minimum (parabola through the lowest point and its
  // neighbours), printed unit and in sigmas.
  // NaN when the RMSE is flat (a parameter that does not move the cloud).
  double rmse_min_offset = 0, rmse_min_sigmas = 0;
  bool rmse_min_at_edge = false;  // at the range's first or last offset
  // The rise of each minimised metric at -sigma and +sigma over offset 0.
  std::vector<std::pair<std::string, std::pair<double, double>>> rise;
  // First-order sensitivity per printed unit: from the sweep and analytic.
  double pixel_shift_sweep = 0, pixel_shift_analytic = 0;
  double colour_change_sweep = 0, colour_change_analytic = 0;
};

// One metric over the joint draws (every parameter drawn at once).
struct JointMetricSummary {
  std::string metric, unit;
  int draws = 0;  // with a finite value
  double mean = 0, median = 0, p95 = 0;
};

struct PerturbationSweepResult {
  std::vector<ParameterResponse> parameters;  // those present
  std::vector<JointMetricSummary> joint;      // when the draws are present
  std::vector<std::string> notes;             // what was not measured, why
  std::vector<std::string> written;           // relative to OUT
};

// Reads the dataset and the calibration (InputError naming the file), checks
// every parameter's range against the calibration (a focal length that
// would reach 0, a parameter without a sigma given in sigmas) before any
// file is written, runs this shard's missing parameters and writes the
// files above from every parameter present.
PerturbationSweepResult RunPerturbationSweep(
    const PerturbationSweepOptions& options);

// The table `mmcal sweep` prints.
std::string FormatPerturbationSweep(const PerturbationSweepResult& result);

}  // namespace mmcal
