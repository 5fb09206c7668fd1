#!/usr/bin/env bash
# The test command (README; .ci/run calls it): installs what is missing,
# checks formatting, builds the tool and the system tests in Release and runs
# them, then builds the unit tests, the tool and the hostile-input corpus
# with AddressSanitizer + UndefinedBehaviorSanitizer and runs them
# (docs/testing.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --tests
source scripts/cmake_generator.sh
JOBS=${JOBS:-2}
START=$SECONDS
phase() { echo "== $1 (at $((SECONDS - START)) s)"; }

phase "clang-format check"
files=$(git ls-files '*.h' '*.cc' 2>/dev/null || find calib residuals solvers tools datasets tests bench -name '*.h' -o -name '*.cc')
clang-format --dry-run --Werror $files

phase "function lengths"
# No function over 150 lines in the libraries (docs/architecture.md).
python3 scripts/function_lengths.py --max 150 --top 5 calib solvers pipeline report

phase "Release build"
# The tool and the system tests. The benchmarks are measurement programs,
# not tests (docs/benchmarks.md builds and runs them); the unit tests are
# built and run once, in the sanitizer build below (docs/testing.md: CI's
# 25-minute budget on 2 cores).
# Unity builds (CMAKE_UNITY_BUILD: up to 8 of a library's files compiled as
# one) parse Eigen, Ceres and OpenCV once per batch instead of once per file:
# about a third less compile time for the libraries (docs/testing.md).
UNITY=(-DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=8)
cmake_generator_args build
cmake -S . -B build "${GENERATOR_ARGS[@]}" -DCMAKE_BUILD_TYPE=Release -DMMCAL_BUILD_BENCH=OFF \
  -DMMCAL_BUILD_UNIT_TESTS=OFF -DMMCAL_BUILD_CORPUS=OFF "${UNITY[@]}" > /dev/null
cmake --build build -j"$JOBS"
phase "Release tests"
# The hostile-input corpus (label corpus) is built and run in the sanitizer
# build only.
ctest --test-dir build --output-on-failure -j"$JOBS"

phase "ASan+UBSan build of the unit tests, the tool and the corpus"
# -O1 -g1 (line tables only): the sanitizers' reports keep file and line, and
# it compiles faster than -O2 -g. MMCAL_BUILD_CORPUS: the mmcal tool and the
# hostile-input corpus too (no other system test).
cmake_generator_args build-asan
cmake -S . -B build-asan "${GENERATOR_ARGS[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMMCAL_SANITIZE=ON -DMMCAL_BUILD_SYSTEM=OFF \
  -DMMCAL_BUILD_CORPUS=ON -DMMCAL_BUILD_BENCH=OFF -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  "${UNITY[@]}" > /dev/null
cmake --build build-asan -j"$JOBS"
phase "ASan+UBSan unit tests and corpus"
# The corpus's mmcal runs inherit these options: a sanitizer report aborts
# the run, which its case reports as a wrong exit code.
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan -L "unit|corpus" --output-on-failure -j"$JOBS"
phase "done"
