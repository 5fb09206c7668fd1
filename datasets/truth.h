// truth.yaml: every true parameter of a synthetic dataset, the values
// each calibration and the evaluation are scored against
// (docs/dataset-format.md, "Truth file"). Versioned (format: mmcal-truth,
// format_version: 1), written with 17 significant digits so that it reads
// back to the same doubles (poses to ~1e-16 through their rotation
// vectors), read strictly: an unknown, missing or wrong-typed field is an
// InputError naming the file and the key path.
//
// Frames (docs/conventions.md): the true rig (both cameras,
// right_from_left, the scanner, servo_from_lidar, left_from_cloud) is
// embedded in the rig file's form under `rig`; world_from_cloud places the
// rig in the scene; ref_from_cloud maps the lidar cloud frame into the
// reference cloud's frame; left_from_board is the board pose of each board
// pair, in file order.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"
#include "calib/lidar/lidar_model.h"
#include "datasets/rig_config.h"

namespace mmcal {

inline constexpr char kTruthFormat[] = "mmcal-truth";
inline constexpr int kTruthFormatVersion = 1;

// One ping-pong ball (a sphere of the scene; ball i = spheres[i]).
struct BallTruth {
  Eigen::Vector3d centre_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d centre_in_cloud = Eigen::Vector3d::Zero();
  double radius_m = 0.02;
  std::string material;  // the scene material's name
};

// How the lidar sees one material (datasets/scene.h, Material).
struct LidarMaterialTruth {
  std::string name;
  double range_bias_m = 0.0;  // added to every range off this material
  bool lidar_dark = false;    // no return (Hokuyo error code 1)
};

struct DatasetTruth {
  uint64_t seed = 0;  // the simulation seed
  // The true rig: both cameras, right_from_left, the scanner and servo,
  // servo_from_lidar and left_from_cloud.
  RigConfig rig;
  Rigid3d world_from_cloud;  // where the rig stands in the scene
  Rigid3d ref_from_cloud;    // p_in_ref = ref_from_cloud * p_in_cloud
  // The balls; ball_radius_m is their common radius.
  double ball_radius_m = 0.02;
  std::vector<BallTruth> balls;
  // p_in_left = left_from_board[i] * p_in_board for board pair i.
  std::vector<Rigid3d> left_from_board;
  // The lidar model the sweep was simulated with
  // (datasets/lidar_simulator.h).
  RangeNoiseModel lidar_noise;
  bool lidar_noise_added = true;
  double lidar_range_quantum_m = 0.001;  // ranges rounded to this; 0: none
  double lidar_beam_divergence_rad = 0.01;
  double lidar_mixed_pixel_threshold_m = 0.05;
  std::vector<LidarMaterialTruth> materials;  // every scene material
  // The servo schedule of the sweep.
  int sweep_start_counts = 0;
  int sweep_end_counts = 0;
  int sweep_step_counts = 2;
  int sweep_scans_per_stop = 1;
  bool sweep_continuous = false;
  // The reference cloud's noise along the normal (a Gaussian truncated at
  // that many sigma) and largest spacing.
  double reference_noise_sigma_m = 0.001;
  double reference_noise_truncation_sigmas = 4.0;
  double reference_max_spacing_m = 0.002;
  // The tape's standard deviation (every ball distance).
  double ball_distance_sigma_m = 0.001;
  // Gaussian sensor noise of the images, grey levels.
  double board_image_noise_sigma = 2.0;
  double scene_image_noise_sigma = 1.5;

  Rigid3d WorldFromLeft() const {
    return world_from_cloud * Inverse(rig.left_from_cloud);
  }
  Rigid3d RefFromWorld() const {
    return ref_from_cloud * Inverse(world_from_cloud);
  }
};

// The YAML text of truth.yaml (17 significant digits).
std::string SerializeTruth(const DatasetTruth& truth);
// Writes atomically.
void WriteTruth(const std::string& path, const DatasetTruth& truth);
// Reads truth.yaml. Throws InputError (file, key path, expected) for
// another format or version, a missing, unknown or wrong-typed field, a rig
// that LoadRig would refuse, and a ball whose centre_in_cloud does not
// match world_from_cloud and centre_in_world (1e-9 m).
DatasetTruth ReadTruth(const std::string& path);

}  // namespace mmcal
