# Cross-module end-to-end tests ("system" label: Release CI only, too heavy
# for the sanitizer build).
mmcal_add_test(stereo_calibration_test SOURCES stereo_calibration_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)

# The mmcal program run as a user runs it (bad inputs, a rendered capture).
mmcal_add_test(cli_test SOURCES cli_test.cc LIBS mmcal_datasets LABEL system)
target_compile_definitions(cli_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(cli_test mmcal)
mmcal_add_test(lab_stereo_test SOURCES lab_stereo_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)

# PLY / PCD files of mmcal against Open3D (/usr/bin/python3 with
# python3-open3d, tests/open3d_read_cloud.py): issue 6, acceptance 5.
mmcal_add_test(open3d_reader_test SOURCES open3d_reader_test.cc
  LIBS mmcal_calib LABEL system)

# axis: the axis-offset calibration on the synthetic lab, issue 4's
# acceptance 1-4 (docs/axis-calibration.md).
mmcal_add_test(axis_calibration_test SOURCES axis_calibration_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)

# `mmcal calibrate-axis` and `mmcal cloud` run as a user runs them: bad
# sweeps (issue 4, acceptance 6) and a simulated lab sweep.
mmcal_add_test(cli_lidar_test SOURCES cli_lidar_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)
target_compile_definitions(cli_lidar_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(cli_lidar_test mmcal)
