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
