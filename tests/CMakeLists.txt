# Cross-module end-to-end tests ("system" label: Release CI only, too heavy
# for the sanitizer build). COST: the seconds a suite of the file took
# (2026-12-25, AMD EPYC family 26), so that ctest -j2 starts the longest
# first (mmcal_add_test in ../CMakeLists.txt).

# The hostile-input corpus: `mmcal` over a table of malformed inputs (symlink
# loops, over-long names, directories for files, scalars for maps, duplicate
# keys, NaN numbers, bad rotations, huge counts, every YAML kind, PLY, PCD,
# XYZ, sweeps, bad flags, degenerate data): the documented exit code, a
# message naming the file or flag, and nothing written. LABEL corpus: CI
# runs it in the sanitizer build (MMCAL_BUILD_CORPUS, docs/testing.md), in
# two shards of one process each (a start of the ASan binary per case would
# cost more than the case).
if(MMCAL_BUILD_CORPUS)
  mmcal_add_test(hostile_input_test SOURCES hostile_input_test.cc
    LIBS mmcal_solvers mmcal_datasets LABEL corpus SHARDS 2)
  target_compile_definitions(hostile_input_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
  add_dependencies(hostile_input_test mmcal)
endif()
if(NOT MMCAL_BUILD_SYSTEM)
  return()  # MMCAL_BUILD_CORPUS alone: the corpus only
endif()

mmcal_add_test(stereo_calibration_test SOURCES stereo_calibration_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system COST 115)

# The mmcal program run as a user runs it (bad inputs, a rendered capture).
mmcal_add_test(cli_test SOURCES cli_test.cc LIBS mmcal_datasets LABEL system)
target_compile_definitions(cli_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(cli_test mmcal)
mmcal_add_test(lab_stereo_test SOURCES lab_stereo_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)
# The default lab's board session (datasets/board_poses.h): the generator's
# 30 poses inside the room, found by both cameras with the detector's
# defaults, covering both images; a DISABLED_ measurement of every scene.
mmcal_add_test(lab_boards_test SOURCES lab_boards_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)
# A measurement, DISABLED_ (run by hand): the lab's board captures through
# the camera realism (datasets/camera_realism.h) and their stereo RMS.
mmcal_add_test(lab_realism_test SOURCES lab_realism_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)
# A measurement, DISABLED_ (run by hand): the stereo calibration's NEES
# over seeded captures of the lab's board session.
mmcal_add_test(lab_stereo_study_test SOURCES lab_stereo_study_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)

# stereowall: the lab's corner walls measured by dense stereo in the left
# camera frame against truth (docs/stereo-planes.md).
mmcal_add_test(stereo_planes_lab_test SOURCES stereo_planes_lab_test.cc
  LIBS mmcal_datasets LABEL system COST 40)

# PLY / PCD files of mmcal against Open3D (/usr/bin/python3 with
# python3-open3d, tests/open3d_read_cloud.py): each reads the other's files
# as written.
mmcal_add_test(open3d_reader_test SOURCES open3d_reader_test.cc
  LIBS mmcal_cloud mmcal_lidar LABEL system)

# axis: the axis-offset calibration on the synthetic lab: accuracy against
# the reported sigmas, NEES, observability, averaging
# (docs/axis-calibration.md).
mmcal_add_test(axis_calibration_test SOURCES axis_calibration_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system COST 60)

# spherelidar: spheres in the SphereCalib clouds (each centre within 1 cm
# of the given truth) and the 8 lab balls in a simulated Hokuyo sweep.
mmcal_add_test(spherecalib_example1_test SOURCES spherecalib_example1_test.cc
  LIBS mmcal_solvers LABEL system)
mmcal_add_test(lidar_balls_lab_test SOURCES lidar_balls_lab_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)

# `mmcal calibrate-axis` and `mmcal cloud` run as a user runs them: bad
# sweeps refused with the file and the field named, and a simulated lab
# sweep.
mmcal_add_test(cli_lidar_test SOURCES cli_lidar_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)
target_compile_definitions(cli_lidar_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(cli_lidar_test mmcal)

# The lidar-camera extrinsic on the simulated lab, end to end: within 3 mm
# and 0.1 deg of the truth (docs/extrinsic-calibration.md).
mmcal_add_test(extrinsic_lab_test SOURCES extrinsic_lab_test.cc
  LIBS mmcal_pipeline mmcal_datasets LABEL system COST 115)

# sphereimg: the lab's 8 balls found in the rendered scene pair, centre
# image points against the true projections, stereo triangulation.
mmcal_add_test(sphere_image_lab_test SOURCES sphere_image_lab_test.cc
  LIBS mmcal_spheres mmcal_datasets LABEL system)

# The lab's balls found in scene images through camera realism (blur,
# defocus, photon noise, vignetting, gamma, JPEG).
mmcal_add_test(sphere_image_realism_test SOURCES sphere_image_realism_test.cc
  LIBS mmcal_spheres mmcal_solvers mmcal_datasets LABEL system)

# singlecam: single-camera extrinsics on the real SphereCalib example3
# captures, leave-one-scene-out (docs/single-camera-extrinsic.md).
mmcal_add_test(spherecalib_example3_extrinsic_test
  SOURCES spherecalib_example3_extrinsic_test.cc LIBS mmcal_solvers LABEL system)

# `mmcal calibrate-extrinsic` on bad and degenerate input: a message naming
# the file and the field, nothing written.
mmcal_add_test(cli_extrinsic_test SOURCES cli_extrinsic_test.cc
  LIBS mmcal_datasets LABEL system)
target_compile_definitions(cli_extrinsic_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(cli_extrinsic_test mmcal)

# extrinsic.yaml's `measurements` block against the pipeline run it records
# (the lab, 1 scan a stop), and the file still read by ReadExtrinsicYaml.
mmcal_add_test(extrinsic_file_test SOURCES extrinsic_file_test.cc
  LIBS mmcal_pipeline LABEL system)

# `mmcal colorize` and `mmcal evaluate` on bad input and one good run each:
# a message naming the file and the field, nothing written.
mmcal_add_test(cli_colour_test SOURCES cli_colour_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)
target_compile_definitions(cli_colour_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(cli_colour_test mmcal)

# `mmcal calibrate-extrinsic-single` on bad input and on the SphereCalib
# example3 captures, camera 1 (docs/single-camera-extrinsic.md).
mmcal_add_test(cli_single_camera_test SOURCES cli_single_camera_test.cc
  LIBS mmcal_solvers LABEL system)
target_compile_definitions(cli_single_camera_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(cli_single_camera_test mmcal)

# The calibration chain as a library (pipeline/chain.h): the whole chain
# in-process against the truth, what one run reads, and `mmcal calibrate`
# on the default simulation.
mmcal_add_test(chain_test SOURCES chain_test.cc LIBS mmcal_pipeline LABEL system COST 135)
# ROS bags (docs/bags.md, "Importing a capture"): simulate -> bag ->
# import -> calibrate on a reduced lab, stop-and-go in every container and
# continuous with a servo clock offset, against the direct dataset in
# sigmas; bad bags through `mmcal import` (exit 1, nothing written);
# DISABLED_ studies of the default lab and of a 2 GB bag's memory.
mmcal_add_test(bag_round_trip_test SOURCES bag_round_trip_test.cc
  LIBS mmcal_pipeline LABEL system COST 60)
target_compile_definitions(bag_round_trip_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(bag_round_trip_test mmcal)
target_compile_definitions(chain_test PRIVATE MMCAL_BINARY="$<TARGET_FILE:mmcal>")
add_dependencies(chain_test mmcal)

