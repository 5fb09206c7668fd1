// The extent of a plane's patch (calib/lidar): the voxels of half a gap
// that its points fall in, dilated by one voxel, so that Near() holds
// within half the gap of a patch point and never beyond sqrt(3) gaps. One
// hash lookup a query: a nearest-neighbour query per beam and plane costs
// as much as the solve that uses it. Shared by the axis calibration's
// assignment (solvers/axis_calibration.cc) and the wall returns' selection
// (beam_plane_fit.h, SelectFirstHitReturns).
#pragma once

#include <cstdint>
#include <unordered_set>
#include <vector>

#include <Eigen/Core>

namespace mmcal {

class PatchGrid {
 public:
  PatchGrid(const std::vector<Eigen::Vector3d>& points,
            const std::vector<int>& indices, double gap_m)
      : cell_(0.5 * gap_m) {
    std::unordered_set<int64_t> occupied;
    occupied.reserve(indices.size() / 4 + 16);
    for (int i : indices) occupied.insert(Key(Cell(points[i])));
    cells_.reserve(occupied.size() * 8);
    for (int64_t key : occupied) {
      const Eigen::Vector3i c = Unkey(key);
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz)
            cells_.insert(Key(c + Eigen::Vector3i(dx, dy, dz)));
    }
  }
  bool Near(const Eigen::Vector3d& p) const {
    return cells_.count(Key(Cell(p))) > 0;
  }

 private:
  static constexpr int64_t kBias = 1 << 20;  // 21 bits a coordinate
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return (p / cell_).array().floor().cast<int>().matrix();
  }
  static int64_t Key(const Eigen::Vector3i& c) {
    return ((c.x() + kBias) << 42) | ((c.y() + kBias) << 21) | (c.z() + kBias);
  }
  static Eigen::Vector3i Unkey(int64_t k) {
    const int64_t mask = (int64_t{1} << 21) - 1;
    return Eigen::Vector3i(static_cast<int>(((k >> 42) & mask) - kBias),
                           static_cast<int>(((k >> 21) & mask) - kBias),
                           static_cast<int>((k & mask) - kBias));
  }
  double cell_;
  std::unordered_set<int64_t> cells_;
};

}  // namespace mmcal
