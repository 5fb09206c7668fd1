// A dataset's inputs read once (docs/architecture.md, "The chain"): the
// layout and dataset.yaml, the board target and image lists, the scene pair,
// the sweep, the tape-measured ball distances, and the optional reference
// cloud and truth. Every stage of the chain (pipeline/chain.h) takes what
// it needs from here, so one `mmcal calibrate` run parses each file once.
//
// Frames and units: the images are as read (8-bit BGR); the sweep is the
// raw .sweep (calib/lidar/sweep.h); the reference is in its own `ref` frame,
// metres. Readers throw InputError naming the file, the field and what was
// expected (datasets/dataset_io.h); nothing is written.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "calib/camera/target.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/lidar/sweep.h"
#include "calib/spheres/sphere_matching.h"
#include "datasets/dataset_io.h"
#include "datasets/scene_config.h"
#include "datasets/truth.h"

namespace mmcal {

struct DatasetLoadOptions {
  bool board_images = true;     // list the board pairs (the stereo stage)
  bool reference_cloud = true;  // read the reference when the dataset has one
  bool truth = true;            // read truth.yaml and the scene when present
};

struct DatasetInputs {
  Dataset layout;  // paths, and dataset.yaml as parsed
  // Board pairs (empty when the dataset has none or they were not asked
  // for): the target and the image paths, paired by index.
  std::optional<TargetSpec> target;
  std::vector<std::string> board_left_images, board_right_images;
  cv::Mat scene_left, scene_right;  // the scene pair, 8-bit BGR
  Sweep sweep;
  BallTape tape;                        // ball_distances.yaml
  std::optional<PointCloud> reference;  // reference/reference.ply
  // Synthetic datasets: the truth and the scene it was simulated from
  // (for the wrong-colour share, datasets/colour_truth.h).
  std::optional<DatasetTruth> truth;
  std::optional<SceneConfig> scene;
  std::string scene_note;  // why the scene could not be loaded, if not
};

// Reads DIR's layout and every file the options ask for. Throws InputError.
DatasetInputs LoadDatasetInputs(const std::string& dir,
                                const DatasetLoadOptions& options = {});

}  // namespace mmcal
