// The tape-measured distances between the calibration balls: one type for
// the ball_distances.yaml file (datasets/dataset_io.h), the matching of
// unlabelled ball sets (calib/spheres/sphere_matching.h) and the tape
// residuals of the extrinsic (solvers/extrinsic_calibration.h).
#pragma once

#include <vector>

namespace mmcal {

// One tape measurement: the distance between the centres of balls ball_i
// and ball_j (ids of the tape's numbering, 0 .. num_balls - 1, ball_i !=
// ball_j), metres, with its standard deviation.
struct TapeDistance {
  int ball_i = 0;
  int ball_j = 1;
  double distance_m = 0.0;  // centre to centre, > 0
  double sigma_m = 0.001;   // > 0
};

// The tape measurements of one capture. In a synthetic dataset ball i is the
// scene's spheres[i] (truth.yaml balls[i]).
struct BallTape {
  int num_balls = 0;  // ids are 0 .. num_balls - 1
  std::vector<TapeDistance> distances;
};

}  // namespace mmcal
