# mmcal: calibration and bundle adjustment for a rotating-2D-lidar + stereo rig.
cmake_minimum_required(VERSION 3.18)
project(mmcal VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MMCAL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MMCAL_BUILD_BENCH "Build the benchmarks in bench/" ON)
# OFF builds the libraries and their unit tests only (the sanitizer build in
# CI): no tools/, no tests/ and no test registered with LABEL system.
option(MMCAL_BUILD_SYSTEM "Build the tool, system tests and benchmarks" ON)
# With MMCAL_BUILD_SYSTEM=OFF: the tool and the hostile-input corpus
# (tests/hostile_input_test.cc, LABEL corpus) all the same, so that CI's
# sanitizer build runs the corpus against an ASan+UBSan mmcal.
option(MMCAL_BUILD_CORPUS "Build the tool and the corpus test (label corpus)" OFF)
# OFF leaves out the unit tests (label unit): CI's Release build, whose unit
# tests run in the sanitizer build instead (docs/testing.md).
option(MMCAL_BUILD_UNIT_TESTS "Build the unit tests" ON)
# The libFuzzer targets in fuzz/, one per parser (clang only; implies the
# sanitizers; scripts/fuzz.sh builds and runs them, docs/testing.md).
option(MMCAL_FUZZ "Build the libFuzzer targets in fuzz/ (clang)" OFF)
if(MMCAL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MMCAL_FUZZ needs clang: CC=clang CXX=clang++ cmake ...")
  endif()
  set(MMCAL_SANITIZE ON)
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# gold (part of binutils) links the ~60 test executables about twice as
# fast as the default ld.bfd (docs/testing.md).
include(CheckLinkerFlag)
check_linker_flag(CXX "-fuse-ld=gold" MMCAL_LINKER_GOLD)
if(MMCAL_LINKER_GOLD)
  add_link_options(-fuse-ld=gold)
endif()
if(MMCAL_SANITIZE)
  # UBSan without its alignment and null checks: they instrument every
  # pointer and reference use, which in Eigen-heavy code doubles the compile
  # time of the sanitizer build (calib/camera/zhang.cc: 28.5 s -> 14.8 s of CPU);
  # ASan itself reports a null dereference (SEGV), and x86-64 has no
  # alignment faults for the scalar accesses that check guards. Every other
  # UBSan check stays (docs/testing.md).
  add_compile_options(-fsanitize=address,undefined
                      -fno-sanitize=alignment,null -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined -fno-sanitize=alignment,null)
  # Eigen assumes an unaligned malloc under ASan and switches to its own
  # aligned allocator, while the Debian Ceres library (built without ASan)
  # uses plain malloc: Eigen objects freed across that boundary then read
  # outside their block. glibc's and ASan's malloc are 16-byte aligned on
  # x86_64, so keep Eigen's usual assumption in the sanitizer build.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
if(MMCAL_FUZZ)
  # Coverage instrumentation for every library; the fuzz targets alone link
  # libFuzzer's main (-fsanitize=fuzzer, fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Ceres 2.1 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(yaml-cpp REQUIRED)
find_package(apriltag REQUIRED)
find_package(gflags REQUIRED)
find_package(glog REQUIRED)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)

enable_testing()
include(GoogleTest)

# One precompiled header for every test (gtest, Eigen, Ceres, glog, OpenCV's
# core), built once per build folder and reused by each test target: a test
# file's compile time is mostly these headers (docs/testing.md, "Time").
add_library(mmcal_test_pch STATIC ${PROJECT_SOURCE_DIR}/tests/test_pch.cc)
target_link_libraries(mmcal_test_pch PUBLIC Ceres::ceres Eigen3::Eigen
                      opencv_core GTest::gtest GTest::gmock)
target_compile_definitions(mmcal_test_pch PRIVATE
                           MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_precompile_headers(mmcal_test_pch PRIVATE
  <gtest/gtest.h> <gmock/gmock.h> <Eigen/Core> <Eigen/Geometry>
  <ceres/ceres.h> <glog/logging.h> <opencv2/core.hpp>
  <filesystem> <string> <vector>)

# mmcal_add_test(NAME SOURCES... LIBS lib... [LABEL l] [SHARDS n]) builds one
# gtest binary and registers every TEST in it with ctest. LABELS lets CI pick
# subsets ("unit" runs under the sanitizers, "system" is the heavier
# end-to-end set). SHARDS n registers n ctest tests instead, NAME_shard_i,
# each running its share of the binary's TESTs in one process (gtest's
# GTEST_TOTAL_SHARDS): for a table of many short cases, where starting the
# binary once per TEST costs more than the cases (the hostile-input corpus
# under ASan: 0.5 s a start, docs/testing.md).
function(mmcal_add_test name)
  cmake_parse_arguments(ARG "" "LABEL;SHARDS;COST" "SOURCES;LIBS" ${ARGN})
  if(NOT MMCAL_BUILD_SYSTEM AND "${ARG_LABEL}" STREQUAL "system")
    return()
  endif()
  if(NOT MMCAL_BUILD_UNIT_TESTS AND NOT ARG_LABEL)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  # Tests find the shipped configs/ and test data through the source tree.
  target_compile_definitions(${name} PRIVATE
                             MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_precompile_headers(${name} REUSE_FROM mmcal_test_pch)
  if(NOT ARG_LABEL)
    set(ARG_LABEL unit)
  endif()
  if(ARG_SHARDS)
    math(EXPR last "${ARG_SHARDS} - 1")
    foreach(shard RANGE ${last})
      add_test(NAME ${name}_shard_${shard} COMMAND ${name})
      # COST: started before the short unit tests, so that a shard does not
      # run alone at the end of a parallel ctest.
      set_tests_properties(${name}_shard_${shard} PROPERTIES
        LABELS ${ARG_LABEL} COST 1000
        ENVIRONMENT "GTEST_TOTAL_SHARDS=${ARG_SHARDS};GTEST_SHARD_INDEX=${shard}")
    endforeach()
    return()
  endif()
  # COST: a test executable holding one long test starts its tests first
  # (ctest runs the costliest first; a clean clone has no timing history),
  # so that the long one does not run alone at the end of a parallel ctest.
  if(NOT ARG_COST)
    set(ARG_COST 0)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${ARG_LABEL} COST ${ARG_COST}
                       DISCOVERY_TIMEOUT 60)
endfunction()

include_directories(${PROJECT_SOURCE_DIR})

add_subdirectory(calib)
add_subdirectory(residuals)
add_subdirectory(datasets)
add_subdirectory(solvers)
add_subdirectory(pipeline)
if(MMCAL_BUILD_SYSTEM OR MMCAL_BUILD_CORPUS)
  add_subdirectory(tools)
  add_subdirectory(tests)
endif()
if(MMCAL_FUZZ)
  add_subdirectory(fuzz)
endif()
if(MMCAL_BUILD_SYSTEM AND MMCAL_BUILD_BENCH)
  find_package(benchmark QUIET)
  add_subdirectory(bench)
endif()
