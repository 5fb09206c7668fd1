# Sourced by the build scripts: GENERATOR_ARGS for `cmake -S . -B DIR`.
# Ninja when it is installed (scripts/setup.sh installs ninja-build): it
# schedules the two cores better than make's recursive makefiles. A build
# folder that already exists keeps the generator it was made with.
cmake_generator_args() {
  local dir=$1
  GENERATOR_ARGS=()
  if [ ! -f "$dir/CMakeCache.txt" ] && command -v ninja > /dev/null; then
    GENERATOR_ARGS=(-G Ninja)
  fi
}
