# pipeline/: the calibration chain as a library (docs/architecture.md): the
# dataset's inputs read once, each stage in memory and in its file form, and
# the whole chain that `mmcal calibrate`, `mmcal demo` and the tests run
# in-process. The commands in tools/ are thin wrappers over it.
add_library(mmcal_pipeline
  bag_export.cc
  bag_frames.cc
  bag_import.cc
  bag_info.cc
  bag_sweep.cc
  chain.cc
  colour_stage.cc
  dataset_inputs.cc
  design_sweep.cc
  evaluate_stage.cc
  extrinsic_stage.cc
  image_file.cc
  lidar_stage.cc
  monte_carlo.cc
  perturbation_sweep.cc
  run_summary.cc
  stereo_stage.cc
  truth_errors.cc
)
target_link_libraries(mmcal_pipeline PUBLIC mmcal_solvers mmcal_datasets
                      mmcal_report mmcal_bag)

mmcal_add_test(pipeline_monte_carlo_test SOURCES monte_carlo_test.cc
  LIBS mmcal_pipeline)
mmcal_add_test(pipeline_design_sweep_test SOURCES design_sweep_test.cc
  LIBS mmcal_pipeline)
mmcal_add_test(pipeline_perturbation_sweep_test
  SOURCES perturbation_sweep_test.cc LIBS mmcal_pipeline)
mmcal_add_test(pipeline_run_summary_test SOURCES run_summary_test.cc
  LIBS mmcal_pipeline)
# ROS bags to datasets and back (bag_import.h, bag_export.h; docs/bags.md,
# "Importing a capture"): the sweep's servo interpolation, stops and error
# codes, the still board frames and their pairing, the import's bad bags
# (each an InputError naming the file and the topic, nothing written), and
# a bag written by python3-rosbag (scripts/rosbag_fixture.py; skipped
# without it).
mmcal_add_test(pipeline_bag_import_test SOURCES bag_import_test.cc
  LIBS mmcal_pipeline)
