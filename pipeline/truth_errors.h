// A chain run's calibrated blocks against a synthetic dataset's truth
// (truth.yaml): each block's error, its reported covariance and its NEES,
// for Monte Carlo validation (pipeline/monte_carlo.h) and design sweeps.
//
// Blocks (names as in the CSV files, docs/sensitivity.md):
//   stereo_left_intrinsics    fx fy cx cy (px), of the left camera
//   stereo_left_distortion    k1 k2 p1 p2 (unitless)
//   stereo_right_intrinsics, stereo_right_distortion   the same, right
//   stereo_right_from_left    rx ry rz (rad) tx ty tz (m): the left tangent
//                             error (calib/core/rigid.h, LeftTangentError)
//   axis_offset               tilt_x tilt_z (rad) offset_x offset_z (m)
//   extrinsic_left_from_cloud rx ry rz (rad) tx ty tz (m), the covariance
//                             with the axis's and the stereo pair's shares
//                             carried (docs/extrinsic-calibration.md)
// A block is left out when its stage did not run or its covariance is not
// ok (BlockTruthError::covariance_ok false: error kept, no NEES).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "datasets/truth.h"
#include "pipeline/chain.h"

namespace mmcal {

struct BlockTruthError {
  std::string block;               // see above
  std::vector<std::string> names;  // one per coordinate
  std::vector<std::string> units;  // "px", "", "rad", "m"
  Eigen::VectorXd error;           // estimate - truth
  Eigen::MatrixXd covariance;      // as reported (same order)
  bool covariance_ok = false;
  double nees = 0.0;  // error^T covariance^-1 error, when covariance_ok
  int Dof() const { return static_cast<int>(error.size()); }
};

// The blocks the chain calibrated, in the order above.
std::vector<BlockTruthError> BlockErrorsAgainstTruth(const ChainResult& chain,
                                                     const DatasetTruth& truth);

}  // namespace mmcal
