// A whole synthetic dataset in the on-disk layout of datasets/dataset_io.h,
// from a scene file and a rig file: what `mmcal simulate` runs, and what
// the tests and bench/simulate_bench call.
//
// Steps, each timed (SimulateTimings) and reported through `progress`:
//  1. board pairs: BoardPosesInWorld, RenderBoardImage for the left and the
//     right camera, PNG; the views are shared among num_threads threads;
//  2. scene pair: RenderSceneImage for both cameras;
//  3. lidar sweep: SimulateSweep (default -90 to +90 deg in 2-count steps);
//  4. reference cloud: SimulateReferenceCloud from the left camera centre,
//     in the ref frame (ref_from_cloud);
//  5. ball distances: every pair of balls (the scene's spheres), true
//     centre distance plus Gaussian tape noise;
//  6. truth.yaml, then dataset.yaml and target.yaml.
//
// Reproducible: every random stream is seeded from `seed` (and the scene
// file's own board-pose seed), never from the clock or the thread count,
// so the same options give the same bytes in every file.
//
// All-or-nothing: everything is written into a staging directory beside
// the output (`<out>.tmp.<pid>`), which replaces `out_dir` by a rename at
// the end; on any failure the staging directory is removed and `out_dir`
// is left as it was. An existing `out_dir` is replaced only when it is
// empty or holds a dataset (a dataset.yaml); anything else is refused, as
// replacing it would delete files that are not ours.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "calib/core/rigid.h"
#include "datasets/board_renderer.h"
#include "datasets/lidar_simulator.h"
#include "datasets/reference_cloud.h"
#include "datasets/scene_renderer.h"

namespace mmcal {

struct SimulateOptions {
  std::string scene_path = "configs/scenes/lab_static.yaml";  // scene file
  std::string rig_path = "configs/rig_paper.yaml";            // rig file
  std::string out_dir;  // the dataset directory to create (required)
  uint64_t seed = 1;    // master seed of every random stream
  int num_threads = 2;  // threads of every step (0: all cores)

  // Board pairs: the first max_board_views of the scene's poses (-1: all).
  int max_board_views = -1;
  // Its seed is replaced per image, its realism and print by the rig
  // file's camera_realism and board_print (rig_config.h, so that
  // truth.yaml, which embeds the rig, records them).
  BoardRenderOptions board_render;
  // Scene pair: its seed and num_threads are replaced, its realism by the
  // rig file's camera_realism.
  SceneRenderOptions scene_render;
  // Lidar sweep. The scanner (lidar) and the encoder (servo) are replaced
  // by the rig's, the seed and num_threads by the above; the rest (sweep
  // range, step, noise, divergence, mode) is used as given.
  LidarSimOptions lidar;
  // Reference cloud (its seed and num_threads are replaced); off: no
  // reference/ directory and contents.reference_cloud: false.
  bool reference_cloud = true;
  ReferenceCloudOptions reference;
  // p_in_ref = ref_from_cloud * p_in_cloud: the reference cloud's frame
  // (the default is 2-4 deg and 3-5 cm off the cloud frame).
  Rigid3d ref_from_cloud =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.035, -0.052, 0.070),
                             Eigen::Vector3d(0.045, -0.030, 0.025));
  // Standard deviation of the tape measurements, metres.
  double ball_distance_sigma_m = 0.001;
  // One line per step ("[3/7] lidar sweep: ... in 1.6 s"); null: quiet.
  std::function<void(const std::string&)> progress;

  // True when every field is in range; else false and *why says which.
  bool Check(std::string* why) const;
};

// Wall time of each step, seconds, and what was made.
struct SimulateTimings {
  double load_s = 0;            // reading the scene and rig files
  double boards_s = 0;          // rendering + PNG + writing the board pairs
  double scene_s = 0;           // the scene pair
  double sweep_s = 0;           // simulating and writing the sweep
  double reference_s = 0;       // the reference cloud
  double ball_distances_s = 0;  // the tape measurements
  double truth_s = 0;           // truth.yaml
  double finish_s = 0;          // dataset.yaml, target.yaml, the rename
  double total_s = 0;
  int board_pairs = 0;
  int64_t sweep_beams = 0;       // scans x beams
  int64_t reference_points = 0;  // points of the reference cloud
  int64_t bytes_written = 0;     // all files of the dataset
};

// Simulates the dataset of options.scene_path and options.rig_path into
// options.out_dir (see above). Throws InputError for a bad scene or rig
// file (from their loaders), a scene with fewer than two spheres (balls) or
// balls of different radii, an out_dir that exists and is neither empty
// nor a dataset, and any write failure; nothing is left behind then.
// CHECK-fails on options that fail Check().
void SimulateDataset(const SimulateOptions& options,
                     SimulateTimings* timings = nullptr);

// What SimulateDataset(options) renders its board pairs from, as text (a
// YAML document): the seed, the render options, both cameras with the
// rig's camera realism and board print, the target and each view's
// left_from_board. Two options with equal keys give the same board images
// byte for byte, whatever else of the scene (the balls, the room) or the
// rig (the lidar, the servo, the mounts) differs: the design sweeps share
// one stereo calibration among such runs (pipeline/monte_carlo.h). Reads
// the scene and rig files; throws InputError as SimulateDataset does for
// them.
std::string BoardPairsKey(const SimulateOptions& options);
// BoardPairsKey for each of `seeds` in place of options.seed, the files
// read and the views placed once (a sweep's runs of one design).
std::vector<std::string> BoardPairsKeys(const SimulateOptions& options,
                                        const std::vector<uint64_t>& seeds);

}  // namespace mmcal
