// The rotating-lidar simulator: ray-casts a Hokuyo URG-04LX turned by an
// MX-28T servo through a Scene and records what the sensor would send, as a
// Sweep (calib/lidar/sweep.h).
//
// The servo steps through encoder counts from sweep_start_rad to
// sweep_end_rad (stop-and-go, optionally several scans a stop) or turns at a
// constant rate while scanning (continuous). Every beam casts its centre ray
// and, with a beam divergence, four more rays at the edge of its footprint;
// a footprint split across a depth edge returns a power-weighted mix of the
// ranges (a "mixed pixel"). Surfaces add their material's range bias; dark
// surfaces, returns beyond range_max and below range_min become Hokuyo error
// codes. Gaussian noise follows RangeNoiseModel, then ranges are quantised to
// 1 mm. Scans run on several threads; each scan draws from its own generator
// seeded by (seed, scan index), so the result does not depend on the thread
// count. The timing and mixing models are in docs/dataset-format.md, "Lidar
// simulator".
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "calib/core/rigid.h"
#include "calib/lidar/lidar_model.h"
#include "calib/lidar/sweep.h"
#include "datasets/scene.h"

namespace mmcal {

struct LidarSimOptions {
  LidarSpec lidar;                     // the scanner
  RangeNoiseModel noise;               // range noise (used when add_noise)
  ServoSpec servo;                     // the encoder
  double sweep_start_rad = -M_PI / 2;  // first servo angle (rounded to counts)
  double sweep_end_rad = M_PI / 2;     // last servo angle, >= start
  int step_counts = 2;         // encoder counts between stops (or per scan when
                               // continuous); 2 counts = 0.176 deg
  int scans_per_stop = 1;      // stop-and-go: repeated scans at one angle
  bool continuous = false;     // the servo turns during each scan
  double settle_time_s = 0.2;  // stop-and-go: time to move and settle between
                               // stops (timestamps only)
  bool add_noise = true;       // Gaussian range noise per RangeNoiseModel
  bool quantise_mm = true;     // round ranges to 1 mm, as the sensor does
  double beam_divergence_rad = 0.01;      // full angle of the footprint; 0: one
                                          // ray a beam, no mixed pixels
  double mixed_pixel_threshold_m = 0.05;  // sub-ray range spread beyond which
                                          // a beam returns a mixed range
  uint64_t seed = 1;                      // noise generator seed
  int num_threads = 0;  // 0: std::thread::hardware_concurrency()
  bool Check(std::string* why) const;
};

// What happened to one beam (the simulator's truth, not in the file).
enum class BeamOutcome : uint8_t {
  kValid,         // one surface: true range + bias + noise
  kMixed,         // footprint across a depth edge: mixed range + noise
  kNoEcho,        // nothing within range_max: code 0
  kLowIntensity,  // dark surface or too little of the footprint returned:
                  // code 1
  kTooNear,       // measured range below range_min: code 19
};

struct BeamTruth {
  double servo_angle_rad = 0.0;  // true beta at the beam's instant
  double range_m = 0.0;  // geometric range of the centre ray; inf: no hit
  int material = -1;     // material of the centre ray's hit, -1: none
  BeamOutcome outcome = BeamOutcome::kNoEcho;
};

struct SweepTruth {
  std::vector<std::vector<BeamTruth>> scans;  // [scan][beam]
};

// Simulates a sweep of the rig standing at world_from_cloud with the scanner
// at servo_from_lidar (true values). CHECK-fails on invalid options. When
// `truth` is given it receives every beam's truth.
Sweep SimulateSweep(const Scene& scene, const Rigid3d& world_from_cloud,
                    const Rigid3d& servo_from_lidar,
                    const LidarSimOptions& options,
                    SweepTruth* truth = nullptr);

}  // namespace mmcal
