// The third-party captures under ../shared/data (its README.md), as the
// system tests find and read them.
#pragma once

#include <fstream>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mmcal {
namespace testing_data {

// ../shared/data beside the source tree.
inline std::string SharedDataDir() {
  return std::string(MMCAL_SOURCE_DIR) + "/../shared/data";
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
