#!/usr/bin/env bash
# Installs mmcal's build dependencies (Debian 12 packages) where missing.
# Used by scripts/demo.sh and scripts/test.sh; safe to run again.
#   scripts/setup.sh          what the build and `mmcal demo` need
#   scripts/setup.sh --tests  also what the tests need (Open3D's Python
#                             reader, the independent check of our PLY/PCD;
#                             Chromium, which opens the HTML report;
#                             python3-rosbag and python3-sensor-msgs, the
#                             independent writer and reader of ROS 1 bags)
#   scripts/setup.sh --fuzz   also clang and its runtime libraries, libFuzzer
#                             among them (scripts/fuzz.sh, docs/testing.md)
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config clang-format
  libceres-dev libeigen3-dev libsuitesparse-dev
  libgoogle-glog-dev libgflags-dev
  libopencv-dev libapriltag-dev libyaml-cpp-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libnanoflann-dev
  libjs-three
  libsqlite3-dev libzstd-dev liblz4-dev libbz2-dev
)
if [ "${1:-}" = "--tests" ]; then
  PACKAGES+=(python3-open3d chromium python3-rosbag python3-sensor-msgs)
fi
if [ "${1:-}" = "--fuzz" ]; then
  # libclang-rt-14-dev holds libclang_rt.fuzzer (Debian's libfuzzer-14-dev
  # is only needed to link libFuzzer without clang's -fsanitize=fuzzer).
  PACKAGES+=(clang libclang-rt-14-dev)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "mmcal setup: installing ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
