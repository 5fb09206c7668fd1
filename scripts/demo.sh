#!/usr/bin/env bash
# The main job: install what is missing, build mmcal (Release, -j2) and run
# `mmcal demo` on the embedded default. Extra arguments go to `mmcal demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/cmake_generator.sh
cmake_generator_args build
# The configuration of scripts/test.sh's Release build (unity batches of 8
# files; no unit tests or corpus there), so that either script reuses the
# other's objects in build/.
cmake -S . -B build "${GENERATOR_ARGS[@]}" -DCMAKE_BUILD_TYPE=Release -DMMCAL_BUILD_BENCH=OFF \
  -DMMCAL_BUILD_UNIT_TESTS=OFF -DMMCAL_BUILD_CORPUS=OFF \
  -DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=8 > build-configure.log 2>&1 \
  || { cat build-configure.log >&2; exit 1; }
rm -f build-configure.log
cmake --build build -j2 --target mmcal
exec ./build/tools/mmcal demo --out out/demo "$@"
