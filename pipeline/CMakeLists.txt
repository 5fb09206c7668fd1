# pipeline/: the calibration chain as a library (docs/architecture.md): the
# dataset's inputs read once, each stage in memory and in its file form, and
# the whole chain that `mmcal calibrate`, `mmcal demo` and the tests run
# in-process. The commands in tools/ are thin wrappers over it.
add_library(mmcal_pipeline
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
                      mmcal_report)

mmcal_add_test(pipeline_monte_carlo_test SOURCES monte_carlo_test.cc
  LIBS mmcal_pipeline)
mmcal_add_test(pipeline_design_sweep_test SOURCES design_sweep_test.cc
  LIBS mmcal_pipeline)
mmcal_add_test(pipeline_perturbation_sweep_test
  SOURCES perturbation_sweep_test.cc LIBS mmcal_pipeline)
mmcal_add_test(pipeline_run_summary_test SOURCES run_summary_test.cc
  LIBS mmcal_pipeline)
