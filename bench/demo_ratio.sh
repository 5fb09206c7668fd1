#!/usr/bin/env bash
# The wall time of `mmcal demo` of two builds, measured in one run on one
# machine, alternating (old, new, old, new, ...) so that both see the same
# load: prints each run, the medians and the ratio new / old, and the
# processor. Both simulate the same dataset (same seed) and run the whole
# chain on it.
#   bench/demo_ratio.sh OLD_MMCAL NEW_MMCAL [RUNS] [extra demo flags...]
# e.g. bench/demo_ratio.sh /work/old-build/tools/mmcal build/tools/mmcal 3
set -euo pipefail
old=${1:?old mmcal binary}
new=${2:?new mmcal binary}
runs=${3:-3}
shift $(( $# < 3 ? $# : 3 ))
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
echo "processor: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//'), $(nproc) cores"
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
declare -a old_s new_s
for i in $(seq 1 "$runs"); do
  for which in old new; do
    bin=$old; [ "$which" = new ] && bin=$new
    out="$scratch/$which$i"
    start=$(date +%s.%N)
    "$bin" demo --out "$out" "$@" > "$out.log" 2> "$out.err" || { echo "$which run $i failed:"; tail -20 "$out.err"; exit 1; }
    end=$(date +%s.%N)
    s=$(awk -v a="$start" -v b="$end" 'BEGIN {printf "%.3f", b - a}')
    printf "run %d %-3s %7.2f s\n" "$i" "$which" "$s"
    if [ "$which" = old ]; then old_s+=("$s"); else new_s+=("$s"); fi
    # The stereo table and the results table of the last run of each.
    { sed -n '/^Stereo calibration against the truth/,/^stereo rotation error/p' "$out.log"; sed -n '/^Results/,/^wrong-colour share/p' "$out.log"; } > "$scratch/$which.table"
    rm -rf "$out"
  done
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
mo=$(median "${old_s[@]}"); mn=$(median "${new_s[@]}")
printf "median old %.2f s, new %.2f s, ratio new/old %.3f\n" "$mo" "$mn" "$(awk -v a="$mn" -v b="$mo" 'BEGIN {print a / b}')"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
if diff -q "$scratch/old.table" "$scratch/new.table" > /dev/null; then
  echo "results tables: identical"
else
  echo "results tables differ (old < , new >):"
  diff "$scratch/old.table" "$scratch/new.table" || true
fi
