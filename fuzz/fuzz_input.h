// What every fuzz target shares (docs/testing.md, "Fuzzing"): the input as a
// file, for the readers that take a path, and the rule that an InputError
// (calib/core/input_error.h) is the documented outcome of a bad input. Any
// other exception escapes to libFuzzer, which reports it as a finding, as it
// does a crash, a CHECK, a sanitizer report or a timeout.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "calib/core/input_error.h"

namespace mmcal::fuzz {

// The folder of this process's input files: $TMPDIR (else /tmp) /
// mmcal-fuzz-<pid>, made on first use and removed at exit.
inline const std::filesystem::path& InputDir() {
  static const std::filesystem::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::filesystem::path d = std::filesystem::path(tmp ? tmp : "/tmp") /
                              ("mmcal-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(InputDir(), ignored);
    });
    return d;
  }();
  return dir;
}

// Writes the input to InputDir()/name (replacing the last input) and returns
// its path.
inline std::string WriteInputFile(const uint8_t* data, size_t size,
                                  const std::string& name) {
  const std::string path = (InputDir() / name).string();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data),
            static_cast<std::streamsize>(size));
  out.close();
  if (!out) std::abort();  // the harness's own failure, not the reader's
  return path;
}

inline std::string Bytes(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// Runs `read`; an InputError is a normal outcome.
template <typename Read>
void ExpectInputErrorOnly(Read&& read) {
  try {
    read();
  } catch (const InputError&) {
  }
}

}  // namespace mmcal::fuzz
