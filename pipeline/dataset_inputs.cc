// A dataset's inputs read once (pipeline/dataset_inputs.h).
#include "pipeline/dataset_inputs.h"

#include "calib/core/input_error.h"
#include "pipeline/image_file.h"

namespace mmcal {

DatasetInputs LoadDatasetInputs(const std::string& dir,
                                const DatasetLoadOptions& options) {
  DatasetInputs in;
  in.layout = ReadDatasetLayout(dir);
  const Dataset& d = in.layout;
  if (options.board_images && d.info.board_pairs > 0) {
    in.target = LoadTargetSpec(d.target_file);
    in.board_left_images = d.board_left_images;
    in.board_right_images = d.board_right_images;
  }
  in.scene_left = ReadColourImage(d.scene_left_image);
  in.scene_right = ReadColourImage(d.scene_right_image);
  in.sweep = ReadSweep(d.sweep_file);
  in.tape = ReadBallDistances(d.ball_distances_file);
  if (options.reference_cloud && !d.reference_cloud_file.empty()) {
    in.reference = ReadPointCloud(d.reference_cloud_file);
    if (in.reference->size() == 0) {
      throw InputError(d.reference_cloud_file, "points", "at least one point",
                       "an empty cloud");
    }
  }
  if (options.truth && !d.truth_file.empty()) {
    in.truth = ReadTruth(d.truth_file);
    if (!d.info.scene_file.empty()) {
      // The scene file as the simulator was given it: a dataset moved
      // away from its scene file still calibrates, without the
      // wrong-colour share.
      try {
        in.scene = LoadSceneConfig(d.info.scene_file, in.truth->rig);
      } catch (const InputError& e) {
        in.scene_note = e.what();
      }
    }
  }
  return in;
}

}  // namespace mmcal
