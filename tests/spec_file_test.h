// A gtest fixture for spec readers (the sweep specs of pipeline/): a
// temporary folder holding one spec.yaml, and the message of the
// InputError the reader gives for a text. A test fixture derives from it
// and says how to read (Load).
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {

class SpecFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("mmcal_spec_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Reads the spec at `path` (throws InputError for a bad one).
  virtual void Load(const std::string& path) = 0;

  // Writes `text` to DIR/spec.yaml and returns its path.
  std::string Write(const std::string& text) {
    const std::filesystem::path p = dir_ / "spec.yaml";
    std::ofstream(p) << text;
    return p.string();
  }

  // The message of the InputError reading `text` gives ("" when none).
  std::string Refusal(const std::string& text) {
    try {
      Load(Write(text));
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }

  // Reading `text` is refused with a message naming the spec file, the key
  // (quoted) and `expected`.
  void ExpectRefusal(const std::string& text, const std::string& key,
                     const std::string& expected) {
    const std::string what = Refusal(text);
    EXPECT_NE(what.find((dir_ / "spec.yaml").string()), std::string::npos)
        << text << " -> " << what;
    EXPECT_NE(what.find("'" + key + "'"), std::string::npos)
        << text << " -> " << what;
    EXPECT_NE(what.find(expected), std::string::npos) << text << " -> " << what;
  }

  std::filesystem::path dir_;
};

}  // namespace mmcal
