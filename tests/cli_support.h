// Running the mmcal program from a test as a user runs it (the binary built
// by tools/, path in MMCAL_BINARY): the command line is shell-quoted, stdout
// and stderr are captured together, and the exit code is returned (128 +
// signal when the program was killed by one).
#pragma once

#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/lidar/sweep.h"

#include <sys/wait.h>

#ifndef MMCAL_BINARY
#error "MMCAL_BINARY must be the path of the mmcal program"
#endif

namespace mmcal {
namespace testing_cli {

// Exit codes of docs/cli.md.
constexpr int kExitBadInput = 1;
constexpr int kExitBadFlags = 2;
constexpr int kExitSolveRefused = 3;

struct RunResult {
  int exit_code = -1;  // 128 + signal when killed by one
  std::string output;  // stdout and stderr, interleaved
};

inline std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (const char c : s) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
}

// Runs `mmcal <command> args...`.
inline RunResult RunMmcal(const std::string& command,
                          const std::vector<std::string>& args) {
  std::string line = ShellQuote(MMCAL_BINARY) + " " + command;
  for (const std::string& a : args) line += " " + ShellQuote(a);
  line += " 2>&1";
  RunResult result;
  FILE* pipe = popen(line.c_str(), "r");
  if (pipe == nullptr) {
    ADD_FAILURE() << "popen failed: " << line;
    return result;
  }
  std::array<char, 4096> buffer;
  size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) {
    result.output.append(buffer.data(), n);
  }
  const int status = pclose(pipe);
  if (WIFEXITED(status)) {
    result.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    result.exit_code = 128 + WTERMSIG(status);
  }
  return result;
}

inline bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// A small stop-and-go sweep: `scans` scans of `beams` beams, one a stop,
// `step_counts` encoder counts apart (4096 a turn), 0.1 s apart, beams from
// angle_min_rad in steps of increment_rad, range_m(beam angle) per beam.
inline Sweep StopAndGoSweep(int scans, int beams, int step_counts,
                            double angle_min_rad, double increment_rad,
                            const std::function<float(double)>& range_m) {
  Sweep s;
  for (int k = 0; k < scans; ++k) {
    SweepScan scan;
    scan.timestamp_s = 0.1 * k;
    scan.servo_counts_start = scan.servo_counts_end = step_counts * k;
    scan.servo_angle_start_rad = scan.servo_angle_end_rad =
        step_counts * k * 2 * M_PI / 4096;
    scan.angle_min_rad = angle_min_rad;
    scan.angle_increment_rad = increment_rad;
    for (int b = 0; b < beams; ++b) {
      scan.ranges_m.push_back(range_m(scan.BeamAngle(b)));
    }
    s.scans.push_back(scan);
  }
  return s;
}

// One test's scratch directory (under the system temporary directory,
// named after the test and the process), removed afterwards.
class ScratchDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    // One folder, also for parameterised tests (whose names hold '/').
    std::string name = "mmcal_" + std::string(info->test_suite_name()) + "_" +
                       std::string(info->name()) + "_" +
                       std::to_string(::getpid());
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    root_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(root_);
    ASSERT_TRUE(std::filesystem::create_directories(root_));
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(root_, ec);
  }
  std::filesystem::path root_;
};

}  // namespace testing_cli
}  // namespace mmcal
