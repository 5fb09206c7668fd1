#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (-DMMCAL_FUZZ=ON: clang,
# -fsanitize=fuzzer,address,undefined) in build-fuzz/ and runs each for
# SECONDS (default 60) over its seed corpus fuzz/corpus/<target>/, one target
# at a time at nice 19, then prints per target the executions per second,
# libFuzzer's final coverage (cov: edges, ft: features), the corpus size and
# the findings (docs/testing.md, "Fuzzing").
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]     (TARGET: ply, pcd, scene_yaml, ...)
#
# New inputs go to build-fuzz/corpus/<target>/ (the committed seeds are only
# read), findings to build-fuzz/artifacts/<target>/ (crash-*, leak-*,
# timeout-*, oom-*), each run's output to build-fuzz/logs/<target>.log.
# Exit status 1 when any target has a finding. FUZZ_NO_BUILD=1 runs the
# targets as built (while another build goes on in the folder).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-60}
shift || true
ALL=(ply pcd xyz sweep target_yaml dataset_yaml ball_distances_yaml rig_yaml
  scene_yaml truth_yaml stereo_yaml extrinsic_yaml axis_yaml)
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=("${ALL[@]}")
BUILD=${FUZZ_BUILD_DIR:-build-fuzz}
JOBS=${JOBS:-2}

# -O1 -g1 as the sanitizer build of CI, asserts kept (Eigen's index checks).
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
if [ -z "${FUZZ_NO_BUILD:-}" ]; then
  bash scripts/setup.sh --fuzz
  source scripts/cmake_generator.sh
  cmake_generator_args "$BUILD"
  CC=clang CXX=clang++ cmake -S . -B "$BUILD" "${GENERATOR_ARGS[@]}" "${launcher[@]}" \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
    -DMMCAL_FUZZ=ON -DMMCAL_BUILD_SYSTEM=OFF -DMMCAL_BUILD_UNIT_TESTS=OFF \
    -DMMCAL_BUILD_BENCH=OFF > /dev/null
  nice -n 15 cmake --build "$BUILD" -j"$JOBS" --target "${TARGETS[@]/#/fuzz_}"
fi

# -timeout: an input taking 10 s is a hang; -rss_limit_mb: 2 GB is an OOM.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
findings_total=0
rows=()
for t in "${TARGETS[@]}"; do
  corpus=$BUILD/corpus/$t
  artifacts=$BUILD/artifacts/$t
  log=$BUILD/logs/$t.log
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  echo "== fuzz_$t for ${SECONDS_PER_TARGET} s (log: $log)"
  start=$SECONDS
  status=0
  nice -n 19 "$BUILD/fuzz/fuzz_$t" -max_total_time="$SECONDS_PER_TARGET" \
    -print_final_stats=1 -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$artifacts/" "$corpus" "fuzz/corpus/$t" > "$log" 2>&1 ||
    status=$?
  ran=$((SECONDS - start))
  last=$(grep -E '^#[0-9]+.*cov: ' "$log" | tail -1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<< "$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<< "$last")
  execs=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  files=$(find "$corpus" -type f | wc -l)
  findings=$(find "$artifacts" -type f | wc -l)
  findings_total=$((findings_total + findings))
  rows+=("$(printf '%-20s %6s %8s %6s %6s %7s %8s %6s' "$t" "$ran" \
    "${execs:-?}" "${cov:-?}" "${ft:-?}" "$files" "$findings" "$status")")
  tail -n 12 "$log" | grep -E 'DONE|cov:|stat::|ERROR|SUMMARY|Test unit written' || true
done
echo
printf '%-20s %6s %8s %6s %6s %7s %8s %6s\n' target seconds exec/s cov ft corpus findings exit
printf '%s\n' "${rows[@]}"
[ "$findings_total" -eq 0 ]
