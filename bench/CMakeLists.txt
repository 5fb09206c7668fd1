# bench: Google Benchmark programs (only when libbenchmark is installed; the
# top-level CMakeLists finds it QUIET before add_subdirectory(bench)).
if(benchmark_FOUND)
  # stereo_bench: mmcal's CalibrateStereo against OpenCV's calibrateCamera x2
  # + stereoCalibrate on the same synthetic corners (docs/benchmarks.md).
  add_executable(stereo_bench stereo_bench.cc)
  target_link_libraries(stereo_bench PRIVATE
    mmcal_solvers mmcal_datasets benchmark::benchmark
    opencv_core opencv_calib3d)
  target_include_directories(stereo_bench PRIVATE ${OpenCV_INCLUDE_DIRS})
else()
  message(STATUS "Google Benchmark not found: bench/ is skipped")
endif()

# simulate_bench: each step of SimulateDataset on the default lab (a plain
# program; docs/benchmarks.md, "Synthetic dataset generation").
add_executable(simulate_bench simulate_bench.cc)
target_link_libraries(simulate_bench PRIVATE mmcal_datasets)
target_compile_definitions(simulate_bench PRIVATE
  MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# axis_bench: each stage of the axis-offset calibration on a >= 1 M-point
# sweep of the default lab (a plain program; docs/axis-calibration.md).
add_executable(axis_bench axis_bench.cc)
target_link_libraries(axis_bench PRIVATE mmcal_solvers mmcal_datasets)
target_compile_definitions(axis_bench PRIVATE
  MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# evaluate_bench: RegisterAndEvaluate of 1 M against 1 M points, each
# stage's time (a plain program; docs/evaluation.md, "Figures").
add_executable(evaluate_bench evaluate_bench.cc)
target_link_libraries(evaluate_bench PRIVATE mmcal_cloud)

# colorize_bench: the colouriser on a 2 M-point cloud of the default lab,
# with the occlusion test, against cv::projectPoints + a nearest-pixel loop
# in the same run (a plain program; docs/evaluation.md, "Colouring" >
# "Speed").
add_executable(colorize_bench colorize_bench.cc)
target_link_libraries(colorize_bench PRIVATE mmcal_datasets opencv_calib3d)
target_compile_definitions(colorize_bench PRIVATE
  MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
