// Correspondence between two unlabelled sets of sphere centres, e.g. the ball
// centres the lidar found (frame a = `cloud`) and those the stereo camera
// triangulated (frame b = `left`), from the rigid invariants alone: the
// distance between two balls is the same in both frames.
//
// Method (an interpretation tree, Grimson & Lozano-Perez 1987): a depth-first
// search assigns each centre of a to a centre of b or to nothing, pruning an
// assignment as soon as one pairwise distance disagrees, |d_a(i, k) -
// d_b(j, l)| > tol. Up to max_unmatched centres may stay unmatched on EACH
// side (a ball one sensor missed, or an extra detection). Every complete
// assignment with the most pairs is then checked by Horn's absolute
// orientation (calib/core/horn.h): distances cannot tell a set from its mirror
// image, a proper rotation can, so a mirror assignment fails on its residuals.
// The best assignment has the most pairs, then the smallest Horn RMS. It is
// AMBIGUOUS when another assignment with as many pairs, differing in at least
// one pair, fits nearly as well (a symmetric layout: a square, a regular
// polygon, evenly spaced balls): the result is then not ok and says so.
//
// Tape-measured distances (datasets/dataset_io.h ball_distances: ball ids
// 0 .. num_balls - 1, centre-to-centre metres with a sigma) give each matched
// pair its ball id by the same search over the tape's (possibly incomplete)
// distance graph, and break a tie between equally good correspondences: an
// assignment whose centres the tape cannot label as well as another's is
// dropped.
//
// Units: metres. A centre's sigma is its isotropic standard deviation per
// coordinate (so a distance between two centres has variance s1^2 + s2^2).
// Failure (too few centres, nothing consistent, ambiguity, collinear or
// otherwise degenerate matched sets, an exhausted search budget) is an
// expected runtime outcome: ok = false and `message` says why.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/horn.h"
#include "calib/core/rigid.h"
#include "calib/spheres/ball_tape.h"

namespace mmcal {

struct SphereMatchingOptions {
  // Two pairwise distances agree when they differ by at most
  //   max(distance_tolerance_m, distance_k_sigma * sqrt(sum of the four
  //   centres' sigma^2))
  // (the second term only when sigmas are given).
  double distance_tolerance_m = 0.03;
  double distance_k_sigma = 4.0;
  // Centres that may stay unmatched on each side (a missing ball, an extra
  // detection).
  int max_unmatched = 1;
  int min_pairs = 3;  // fewer matched pairs is a failure (Horn needs 3)
  // Horn check of a candidate: every matched pair's residual |b - R a - t|
  // at most max(max_pair_residual_m, distance_k_sigma * sqrt(sa^2 + sb^2)).
  double max_pair_residual_m = 0.03;
  // Another valid assignment with as many pairs and a Horn RMS below
  // ambiguity_rms_ratio * (best RMS) + ambiguity_rms_floor_m makes the match
  // ambiguous.
  double ambiguity_rms_ratio = 2.0;
  double ambiguity_rms_floor_m = 0.002;
  // Tape labelling: a tape distance agrees with a pair of centres when they
  // differ by at most max(tape_tolerance_m, distance_k_sigma * sqrt(tape
  // sigma^2 + both centres' sigma^2)), on both sides.
  double tape_tolerance_m = 0.02;
  // Nodes of the depth-first search before it gives up (a highly symmetric
  // or very large set).
  long max_search_nodes = 2000000;
  HornOptions horn;  // for the final transform and the degeneracy check
  bool Check(std::string* why) const;
};

// A set of centres and, optionally, their isotropic sigmas (empty: none).
struct SphereCentreSet {
  std::vector<Eigen::Vector3d> centres;
  std::vector<double> sigmas_m;  // empty or one per centre
};

struct SphereMatch {
  int index_a = -1;     // into the a set
  int index_b = -1;     // into the b set
  int ball_id = -1;     // tape id, -1 when not labelled
  double residual = 0;  // Horn residual |b - R a - t|, metres
};

struct SphereMatchingResult {
  bool ok = false;                 // false: see message
  std::string message;             // "ok" or why not
  std::vector<SphereMatch> pairs;  // sorted by index_a
  std::vector<int> unmatched_a;
  std::vector<int> unmatched_b;
  HornResult horn;  // b_from_a of the matched centres (when computed)
  // Largest |d_a - d_b| over the matched pairs of pairs, metres.
  double max_distance_disagreement_m = 0.0;
  // Valid assignments with as many pairs as the best, the best included.
  int num_equal_size_candidates = 0;
  // Horn RMS of the best other equal-size assignment (infinite: none).
  double runner_up_rms_m = 0.0;
  bool ambiguous = false;
  // Tape labelling (only when a tape is given).
  bool labelled = false;        // every pair got an id, uniquely
  bool tape_broke_tie = false;  // the tape removed equal-size alternatives
  double tape_rms_m = 0.0;      // RMS of (distance of a-centres - tape)
  long search_nodes = 0;
};

// Matches a to b. CHECK-fails on invalid options or sigma vectors of the
// wrong size; tape entries naming ids outside [0, num_balls) CHECK-fail too
// (the dataset reader validates the file).
SphereMatchingResult MatchSpheres(const SphereCentreSet& a,
                                  const SphereCentreSet& b,
                                  const SphereMatchingOptions& options,
                                  const BallTape* tape = nullptr);

}  // namespace mmcal
