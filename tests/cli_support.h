// Running the mmcal program from a test as a user runs it (the binary built
// by tools/, path in MMCAL_BINARY): the command line is shell-quoted, stdout
// and stderr are captured together, and the exit code is returned (128 +
// signal when the program was killed by one).
#pragma once

#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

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

// One test's scratch directory (under the system temporary directory,
// named after the test and the process), removed afterwards.
class ScratchDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = std::filesystem::temp_directory_path() /
            ("mmcal_" + std::string(info->test_suite_name()) + "_" +
             std::string(info->name()) + "_" + std::to_string(::getpid()));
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
