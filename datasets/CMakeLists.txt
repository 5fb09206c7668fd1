add_library(mmcal_datasets
  board_renderer.cc
  camera_realism.cc
  scene.cc
  synthetic_boards.cc
)
target_link_libraries(mmcal_datasets PUBLIC mmcal_camera mmcal_lidar mmcal_cloud)

mmcal_add_test(datasets_board_renderer_test SOURCES board_renderer_test.cc
  LIBS mmcal_datasets)
mmcal_add_test(datasets_scene_test SOURCES scene_test.cc LIBS mmcal_datasets)
# Camera realism (camera_realism.h): each effect rendered on and off and
# measured against its model.
mmcal_add_test(datasets_camera_realism_test SOURCES camera_realism_test.cc
  LIBS mmcal_datasets)

# Rotating lidar: sensor model, the .sweep file, the simulator.
# The sensor model and the .sweep file live in calib/ (the cloud builder
# and the solvers read them too).
target_sources(mmcal_datasets PRIVATE lidar_simulator.cc)
target_link_libraries(mmcal_datasets PUBLIC Threads::Threads)
mmcal_add_test(datasets_lidar_simulator_test SOURCES lidar_simulator_test.cc
  LIBS mmcal_datasets)
# A full 180-deg sweep at 2-count steps in a ~30-primitive lab; prints its
# run time (not asserted), so it is in the heavier "system" set.
mmcal_add_test(datasets_lidar_sweep_timing_test SOURCES
  lidar_sweep_timing_test.cc LIBS mmcal_datasets LABEL system)

# Scene and rig files (scene_config.h, rig_config.h); the tests read the
# shipped configs/ through MMCAL_SOURCE_DIR.
target_sources(mmcal_datasets PRIVATE rig_config.cc scene_config.cc
  board_poses.cc)
mmcal_add_test(datasets_scene_config_test SOURCES scene_config_test.cc
  LIBS mmcal_datasets)
mmcal_add_test(datasets_rig_config_test SOURCES rig_config_test.cc
  LIBS mmcal_datasets)

# Camera images of the scene (scene_renderer.h) through the true lens's rays
# (lens_rays.h, shared with board_renderer.cc).
target_sources(mmcal_datasets PRIVATE lens_rays.cc scene_renderer.cc)
# COST: the longest unit suite under the sanitizers (about 50 s), started
# first with the folder's others.
mmcal_add_test(datasets_scene_renderer_test SOURCES scene_renderer_test.cc
  LIBS mmcal_datasets COST 300)
# The lab's left and right images at full size from the shipped configs:
# writes them as PNG, prints the render times (not asserted); "system".
mmcal_add_test(datasets_scene_renderer_lab_test SOURCES
  scene_renderer_lab_test.cc LIBS mmcal_datasets LABEL system)

# The on-disk dataset (dataset_io.h), the reference cloud, truth.yaml and
# SimulateDataset (what `mmcal simulate` runs).
target_sources(mmcal_datasets PRIVATE dataset_io.cc reference_cloud.cc
  truth.cc simulate.cc)
mmcal_add_test(datasets_dataset_io_test SOURCES dataset_io_test.cc
  LIBS mmcal_datasets)
mmcal_add_test(datasets_reference_cloud_test SOURCES reference_cloud_test.cc
  LIBS mmcal_datasets)
mmcal_add_test(datasets_truth_test SOURCES truth_test.cc LIBS mmcal_datasets)
# Whole small datasets generated and compared byte for byte; renders
# 1280 x 720 images, so "system".
mmcal_add_test(datasets_simulate_test SOURCES simulate_test.cc
  LIBS mmcal_datasets LABEL system COST 50)

# Whether each coloured point took its colour from its own surface, for
# the evaluation of synthetic datasets (docs/evaluation.md, "Colour error").
target_sources(mmcal_datasets PRIVATE colour_truth.cc)
mmcal_add_test(datasets_colour_truth_test SOURCES colour_truth_test.cc
  LIBS mmcal_datasets)
