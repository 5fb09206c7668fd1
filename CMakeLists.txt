# mmcal: calibration and bundle adjustment for a rotating-2D-lidar + stereo rig.
cmake_minimum_required(VERSION 3.19)  # cmake_language(DEFER): Debian 12 has 3.25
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
# The hostile-input corpus (tests/hostile_input_test.cc, LABEL corpus) and
# the tool it runs, even with MMCAL_BUILD_SYSTEM=OFF: CI's sanitizer build
# runs the corpus against an ASan+UBSan mmcal, and its Release build, which
# does not run it, leaves it out (docs/testing.md).
option(MMCAL_BUILD_CORPUS "Build the tool and the corpus test (label corpus)" ON)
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

# mmcal_add_test(NAME SOURCES... LIBS lib... [LABEL l] [SHARDS n] [COST c])
# registers a gtest file with ctest. LABEL lets CI pick subsets ("unit", the
# default, runs under the sanitizers; "system" is the heavier end-to-end set;
# "corpus" the hostile-input table).
#
# A unit test joins its folder's one test executable (calib/camera's files
# build calib_camera_unit_tests, and so on; NAME is then only a label in the
# CMake files): a link of the libraries under ASan costs seconds, and a
# folder's files share one start (docs/testing.md, "Time"). A system or
# corpus test is an executable of its own.
#
# Each test suite becomes a ctest test, NAME.Suite, that runs the suite's
# TESTs in one process (--gtest_filter): a suite's tests share what they
# build once (the simulated labs in tests/), the binary starts once per
# suite instead of once per TEST (0.3 s a start under ASan), and nothing
# runs the binaries at build time to list them (gtest_discover_tests did).
# The suites are read from the sources (TEST, TEST_F, TEST_P; CMake re-reads
# a test file when it changes); a suite whose every TEST is DISABLED_ is not
# registered. One TEST alone: the binary with --gtest_filter=Suite.Name.
# SHARDS n registers n ctest tests NAME_shard_i instead, each running its
# share of the binary's TESTs (gtest's GTEST_TOTAL_SHARDS): for one suite of
# many cases (the hostile-input corpus).
function(mmcal_add_test name)
  cmake_parse_arguments(ARG "" "LABEL;SHARDS;COST" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_LABEL)
    if(NOT MMCAL_BUILD_UNIT_TESTS)
      return()
    endif()
    mmcal_join_unit_tests("${ARG_SOURCES}" "${ARG_LIBS}" "${ARG_COST}")
    return()
  endif()
  if(NOT MMCAL_BUILD_SYSTEM AND "${ARG_LABEL}" STREQUAL "system")
    return()
  endif()
  mmcal_test_executable(${name} "${ARG_SOURCES}" "${ARG_LIBS}")
  mmcal_register_test(${name} ${ARG_LABEL} "${ARG_SHARDS}" "${ARG_COST}"
                      "${ARG_SOURCES}")
endfunction()

# The executable of a test: gtest's main, the tests' precompiled header, and
# the source tree's path (tests find the shipped configs/ and data through it).
function(mmcal_test_executable name sources libs)
  add_executable(${name} ${sources})
  target_compile_definitions(${name} PRIVATE
                             MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ${libs} GTest::gtest GTest::gmock GTest::gtest_main)
  target_precompile_headers(${name} REUSE_FROM mmcal_test_pch)
  # File by file, not in unity batches: a batch of a folder's test files
  # compiled slower than the files one by one (calib/cloud's five: 134 s of
  # CPU against 100 s under the sanitizers, the same load), and their
  # helpers would clash.
  set_target_properties(${name} PROPERTIES UNITY_BUILD OFF)
endfunction()

function(mmcal_register_test name label shards cost sources)
  # COST: an executable holding a long test starts first (ctest runs the
  # costliest first; a clean clone has no timing history), so that the long
  # one does not run alone at the end of a parallel ctest.
  if(NOT cost)
    set(cost 0)
  endif()
  if(shards)
    math(EXPR last "${shards} - 1")
    foreach(shard RANGE ${last})
      add_test(NAME ${name}_shard_${shard} COMMAND ${name})
      set_tests_properties(${name}_shard_${shard} PROPERTIES
        LABELS ${label} COST 1000
        ENVIRONMENT "GTEST_TOTAL_SHARDS=${shards};GTEST_SHARD_INDEX=${shard}")
    endforeach()
    return()
  endif()
  mmcal_test_suites(suites "${sources}")
  foreach(suite IN LISTS suites)
    # A TEST_P suite's tests are Instantiation/Suite.Name/i.
    add_test(NAME ${name}.${suite}
             COMMAND ${name} --gtest_filter=${suite}.*:*/${suite}.*)
    set_tests_properties(${name}.${suite} PROPERTIES LABELS ${label} COST ${cost})
  endforeach()
endfunction()

# The suites of the gtest sources with at least one enabled TEST, in order.
function(mmcal_test_suites out sources)
  set(suites "")
  foreach(source IN LISTS sources)
    if(NOT IS_ABSOLUTE "${source}")
      set(source "${CMAKE_CURRENT_SOURCE_DIR}/${source}")
    endif()
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${source}")
    file(READ "${source}" text)
    string(REGEX MATCHALL
           "(^|[^A-Za-z0-9_])TEST(_F|_P)?\\([ \t\r\n]*[A-Za-z0-9_]+[ \t\r\n]*,[ \t\r\n]*[A-Za-z0-9_]+"
           tests "${text}")
    foreach(test IN LISTS tests)
      string(REGEX REPLACE "^[^T]*TEST(_F|_P)?\\([ \t\r\n]*" "" test "${test}")
      string(REGEX REPLACE "[ \t\r\n]*,[ \t\r\n]*" ";" test "${test}")
      list(GET test 0 suite)
      list(GET test 1 case)
      if(NOT case MATCHES "^DISABLED_" AND NOT suite MATCHES "^DISABLED_")
        list(APPEND suites ${suite})
      endif()
    endforeach()
  endforeach()
  list(REMOVE_DUPLICATES suites)
  set(${out} "${suites}" PARENT_SCOPE)
endfunction()

# Adds a unit test file to its folder's executable, which is made when CMake
# has read the folder's CMakeLists.txt (a deferred call).
function(mmcal_join_unit_tests sources libs cost)
  file(RELATIVE_PATH folder ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  string(REPLACE "/" "_" group "${folder}_unit_tests")
  list(TRANSFORM sources PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/")
  get_property(known GLOBAL PROPERTY ${group}_SOURCES SET)
  if(NOT known)
    # A deferred call's arguments are evaluated when it runs: EVAL fixes the
    # group's name now.
    cmake_language(EVAL CODE
                   "cmake_language(DEFER CALL mmcal_make_unit_tests [[${group}]])")
  endif()
  set_property(GLOBAL APPEND PROPERTY ${group}_SOURCES ${sources})
  set_property(GLOBAL APPEND PROPERTY ${group}_LIBS ${libs})
  if(cost)
    set_property(GLOBAL APPEND PROPERTY ${group}_COST ${cost})
  endif()
endfunction()

function(mmcal_make_unit_tests group)
  get_property(sources GLOBAL PROPERTY ${group}_SOURCES)
  get_property(libs GLOBAL PROPERTY ${group}_LIBS)
  get_property(costs GLOBAL PROPERTY ${group}_COST)
  list(REMOVE_DUPLICATES libs)
  set(cost 0)
  foreach(c IN LISTS costs)
    if(c GREATER cost)
      set(cost ${c})
    endif()
  endforeach()
  mmcal_test_executable(${group} "${sources}" "${libs}")
  mmcal_register_test(${group} unit "" "${cost}" "${sources}")
endfunction()

include_directories(${PROJECT_SOURCE_DIR})

add_subdirectory(calib)
add_subdirectory(residuals)
add_subdirectory(datasets)
add_subdirectory(solvers)
add_subdirectory(report)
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
