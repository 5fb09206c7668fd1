#!/usr/bin/env bash
# The main job: install what is missing, build mmcal (Release, -j2) and run
# `mmcal demo` on the embedded default. Extra arguments go to `mmcal demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/cmake_generator.sh
cmake_generator_args build
cmake -S . -B build "${GENERATOR_ARGS[@]}" -DCMAKE_BUILD_TYPE=Release -DMMCAL_BUILD_BENCH=OFF > build-configure.log 2>&1 \
  || { cat build-configure.log >&2; exit 1; }
rm -f build-configure.log
cmake --build build -j2 --target mmcal
exec ./build/tools/mmcal demo --out out/demo "$@"
