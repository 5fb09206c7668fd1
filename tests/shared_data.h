// The third-party captures of the workspace's shared/data folder (its
// README.md lists them: the SphereCalib examples 1 and 3), as the tests
// find and read them. The folder sits beside the repository,
// <repository>/../shared/data; MMCAL_SHARED_DATA=/path overrides that. A
// clone without it skips the tests that need it (docs/testing.md, "Shared
// data"): each calls MMCAL_SKIP_WITHOUT_SHARED_DATA first.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

namespace mmcal {
namespace testing_data {

// $MMCAL_SHARED_DATA when it is set and not empty.
inline const char* SharedDataOverride() {
  const char* dir = std::getenv("MMCAL_SHARED_DATA");
  return dir != nullptr && dir[0] != '\0' ? dir : nullptr;
}

// The override, else ../shared/data beside the source tree.
inline std::string SharedDataDir() {
  if (const char* dir = SharedDataOverride()) return dir;
  return std::string(MMCAL_SOURCE_DIR) + "/../shared/data";
}

// "" when SharedDataDir()/subdir is a folder; else what is missing, where
// it was looked for and how to get it (the skip message).
inline std::string MissingSharedData(const std::string& subdir) {
  const std::string dir = SharedDataDir() + "/" + subdir;
  std::error_code error;
  if (std::filesystem::is_directory(dir, error)) return "";
  return "needs the third-party captures '" + subdir + "', not found at " +
         dir + (SharedDataOverride() ? " (from MMCAL_SHARED_DATA)" : "") +
         ". To run it, put the workspace's shared/data folder (its README.md "
         "lists the captures and their source) beside the repository, at " +
         std::string(MMCAL_SOURCE_DIR) +
         "/../shared/data, or set MMCAL_SHARED_DATA=/path/to/data "
         "(docs/testing.md, \"Shared data\").";
}

// The SphereCalib .xyz clouds: x y z per line, whitespace-separated, read
// as doubles (the files' digits kept; ReadPointCloud stores floats). Stops
// at the first token that is not a number; empty when the file cannot be
// opened (the tests assert the counts).
inline std::vector<Eigen::Vector3d> ReadXyzDoubles(const std::string& path) {
  std::ifstream in(path);
  std::vector<Eigen::Vector3d> points;
  double x, y, z;
  while (in >> x >> y >> z) points.emplace_back(x, y, z);
  return points;
}

}  // namespace testing_data
}  // namespace mmcal

// The first statement of every test that reads the shared data: skips the
// test (GTEST_SKIP with MissingSharedData's message) when the folder
// `subdir` of SharedDataDir() is missing; otherwise the test runs as it
// is. A macro because GTEST_SKIP must return from the test body itself.
#define MMCAL_SKIP_WITHOUT_SHARED_DATA(subdir)            \
  do {                                                    \
    const std::string mmcal_missing_shared_data =         \
        ::mmcal::testing_data::MissingSharedData(subdir); \
    if (!mmcal_missing_shared_data.empty()) {             \
      GTEST_SKIP() << mmcal_missing_shared_data;          \
    }                                                     \
  } while (false)
