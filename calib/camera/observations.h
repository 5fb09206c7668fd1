// Detected calibration-target corners in one image, and stereo views.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

namespace mmcal {

// Corners found in one image. corner_ids index
// TargetSpec::CornerPointsInBoard(); pixels follow the pixel-centre convention
// of docs/conventions.md.
struct CornerObservations {
  std::vector<int> corner_ids;
  std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>>
      pixels;

  size_t size() const { return corner_ids.size(); }
  bool empty() const { return corner_ids.empty(); }
  void Add(int id, const Eigen::Vector2d& uv) {
    corner_ids.push_back(id);
    pixels.push_back(uv);
  }
};

// One pose of the board seen by the left and/or right camera. Either side may
// be empty: a view seen by one camera still serves that camera's intrinsics.
struct StereoView {
  std::string name;  // e.g. the left image's file name
  CornerObservations left;
  CornerObservations right;
};

}  // namespace mmcal
