#include "calib/spheres/sphere_matching.h"

#include <algorithm>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

// Detection noise of the centres (per coordinate) in the noisy cases: about
// what the lidar and the stereo camera give for a ping-pong ball at 1.7 m.
constexpr double kCentreNoiseM = 0.004;
// The Horn fit of a correct match recovers the motion to a few noise sigmas:
// the relative noise of a pair is sqrt(2) * 4 mm = 5.7 mm a coordinate; over
// 8 balls ~0.3 m from their centroid that is ~2 mm of translation and ~7
// mrad of rotation (~3 mm at the outer balls), per coordinate: 3-D transfer
// errors reach ~1.3 cm in 160 ball-seeds, so 2 cm.
constexpr double kRotationToleranceRad = 0.03;
constexpr double kTransferToleranceM = 0.02;
// A correct match's transform is exactly Horn's on the true pairs.
constexpr double kSameHornRad = 1e-12;

// The 8 ping-pong balls of configs/scenes/lab_static.yaml (world frame, m):
// two walls of a room corner, no two inter-ball distances alike.
std::vector<Eigen::Vector3d> LabBalls() {
  return {{3.98, 2.30, 1.45}, {3.98, 2.55, 0.98}, {3.98, 2.82, 1.32},
          {3.98, 2.65, 1.62}, {3.78, 2.98, 1.55}, {3.48, 2.98, 1.05},
          {3.22, 2.98, 1.38}, {3.62, 2.98, 0.72}};
}

// The balls in two frames: a = cloud, b = left (a made-up rig pose), each
// with seeded noise, b permuted.
struct TwoSets {
  SphereCentreSet a, b;
  std::vector<int> b_to_truth;  // b index -> ball index
  Rigid3d b_from_a;
};

TwoSets MakeSets(const std::vector<Eigen::Vector3d>& balls_in_world,
                 double noise_m, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, noise_m);
  auto jitter = [&]() {
    return noise_m > 0 ? Eigen::Vector3d(g(rng), g(rng), g(rng))
                       : Eigen::Vector3d::Zero();
  };
  TwoSets s;
  const Rigid3d a_from_world = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.1, 0.2, -0.785), Eigen::Vector3d(-2.6, -1.6, -1.05));
  s.b_from_a = Rigid3d::FromAngleAxis(Eigen::Vector3d(1.2, -1.2, 1.2),
                                      Eigen::Vector3d(0.05, -0.1, 0.02));
  const int n = static_cast<int>(balls_in_world.size());
  s.b_to_truth.resize(n);
  std::iota(s.b_to_truth.begin(), s.b_to_truth.end(), 0);
  std::shuffle(s.b_to_truth.begin(), s.b_to_truth.end(), rng);
  for (int i = 0; i < n; ++i)
    s.a.centres.push_back(a_from_world * balls_in_world[i] + jitter());
  for (int j = 0; j < n; ++j) {
    const Eigen::Vector3d p_in_a =
        a_from_world * balls_in_world[s.b_to_truth[j]];
    s.b.centres.push_back(s.b_from_a * p_in_a + jitter());
  }
  return s;
}

// a index i is ball i; checks every pair.
void ExpectCorrectPairs(const SphereMatchingResult& r, const TwoSets& s) {
  for (const SphereMatch& m : r.pairs) {
    EXPECT_EQ(s.b_to_truth[m.index_b], m.index_a)
        << "a " << m.index_a << " matched to b " << m.index_b;
  }
}

// The rotation, and the motion where it matters: at the balls (the frame
// origins are metres away, where a small rotation error moves a lot).
void ExpectMotion(const SphereMatchingResult& r, const TwoSets& s) {
  EXPECT_LT(RotationAngleBetween(r.horn.b_from_a.rotation, s.b_from_a.rotation),
            kRotationToleranceRad);
  for (const Eigen::Vector3d& p_in_a : s.a.centres) {
    EXPECT_LT((r.horn.b_from_a * p_in_a - s.b_from_a * p_in_a).norm(),
              kTransferToleranceM);
  }
}

TEST(SphereMatching, PermutedNoisySetsOverSeeds) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const TwoSets s = MakeSets(LabBalls(), kCentreNoiseM, seed);
    const SphereMatchingResult r =
        MatchSpheres(s.a, s.b, SphereMatchingOptions());
    ASSERT_TRUE(r.ok) << "seed " << seed << ": " << r.message;
    EXPECT_EQ(r.pairs.size(), 8u);
    EXPECT_TRUE(r.unmatched_a.empty() && r.unmatched_b.empty());
    EXPECT_FALSE(r.ambiguous);
    ExpectCorrectPairs(r, s);
    ExpectMotion(r, s);
    EXPECT_EQ(r.num_equal_size_candidates, 1) << "seed " << seed;
    std::vector<Eigen::Vector3d> b_in_a_order(8);
    for (int j = 0; j < 8; ++j) b_in_a_order[s.b_to_truth[j]] = s.b.centres[j];
    const HornResult direct = AbsoluteOrientation(s.a.centres, b_in_a_order);
    EXPECT_NEAR(RotationAngleBetween(direct.b_from_a.rotation,
                                     r.horn.b_from_a.rotation),
                0, kSameHornRad);
  }
}

TEST(SphereMatching, ExactSetsGiveExactMotion) {
  const TwoSets s = MakeSets(LabBalls(), 0.0, 3);
  const SphereMatchingResult r =
      MatchSpheres(s.a, s.b, SphereMatchingOptions());
  ASSERT_TRUE(r.ok) << r.message;
  ExpectCorrectPairs(r, s);
  EXPECT_LT(r.horn.rms, 1e-12);
  EXPECT_LT(r.max_distance_disagreement_m, 1e-12);
}

TEST(SphereMatching, OneMissingOnEitherSide) {
  for (int missing = 0; missing < 8; ++missing) {
    TwoSets s = MakeSets(LabBalls(), kCentreNoiseM, 100 + missing);
    // Drop from b the entry showing ball `missing`.
    const int j = static_cast<int>(
        std::find(s.b_to_truth.begin(), s.b_to_truth.end(), missing) -
        s.b_to_truth.begin());
    s.b.centres.erase(s.b.centres.begin() + j);
    s.b_to_truth.erase(s.b_to_truth.begin() + j);
    const SphereMatchingResult r =
        MatchSpheres(s.a, s.b, SphereMatchingOptions());
    ASSERT_TRUE(r.ok) << r.message;
    ASSERT_EQ(r.pairs.size(), 7u);
    ASSERT_EQ(r.unmatched_a.size(), 1u);
    EXPECT_EQ(r.unmatched_a[0], missing);
    ExpectCorrectPairs(r, s);
    ExpectMotion(r, s);
    // The same with the roles swapped (a lacks the ball).
    const SphereMatchingResult back =
        MatchSpheres(s.b, s.a, SphereMatchingOptions());
    ASSERT_TRUE(back.ok) << back.message;
    ASSERT_EQ(back.unmatched_b.size(), 1u);
    EXPECT_EQ(back.unmatched_b[0], missing);
  }
}

// An extra detection (a round lamp, a head) 0.3 m off the wall.
TEST(SphereMatching, OneExtraDetection) {
  TwoSets s = MakeSets(LabBalls(), kCentreNoiseM, 7);
  const Eigen::Vector3d extra_in_b =
      s.b_from_a * (s.a.centres[0] + Eigen::Vector3d(-0.3, 0.2, 0.1));
  s.b.centres.insert(s.b.centres.begin() + 3, extra_in_b);
  s.b_to_truth.insert(s.b_to_truth.begin() + 3, -1);
  const SphereMatchingResult r =
      MatchSpheres(s.a, s.b, SphereMatchingOptions());
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.pairs.size(), 8u);
  ASSERT_EQ(r.unmatched_b.size(), 1u);
  EXPECT_EQ(r.unmatched_b[0], 3);
  ExpectCorrectPairs(r, s);
  // A missing ball on a and an extra one on b at once.
  // (two unmatched on b: beyond the default max_unmatched = 1).
  TwoSets t = s;
  t.a.centres.erase(t.a.centres.begin() + 5);
  EXPECT_FALSE(MatchSpheres(t.a, t.b, SphereMatchingOptions()).ok);
  SphereMatchingOptions two;
  two.max_unmatched = 2;
  const SphereMatchingResult both = MatchSpheres(t.a, t.b, two);
  ASSERT_TRUE(both.ok) << both.message;
  EXPECT_EQ(both.pairs.size(), 7u);
  EXPECT_EQ(both.unmatched_a.size(), 0u);
  EXPECT_EQ(both.unmatched_b.size(), 2u);
}

TEST(SphereMatching, TooManyUnmatchedIsReported) {
  TwoSets s = MakeSets(LabBalls(), kCentreNoiseM, 9);
  s.b.centres.resize(5);
  const SphereMatchingResult r =
      MatchSpheres(s.a, s.b, SphereMatchingOptions());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("max_unmatched"), std::string::npos) << r.message;
}

TEST(SphereMatching, UnrelatedSetsCannotBeMatched) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  SphereCentreSet a, b;
  for (int i = 0; i < 6; ++i) {
    a.centres.emplace_back(u(rng), u(rng), u(rng));
    b.centres.emplace_back(u(rng), u(rng), u(rng));
  }
  const SphereMatchingResult r = MatchSpheres(a, b, SphereMatchingOptions());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("cannot be matched"), std::string::npos)
      << r.message;
}

TEST(SphereMatching, FewerThanThreeSpheresIsReported) {
  SphereCentreSet a, b;
  a.centres = {{0, 0, 0}, {1, 0, 0}};
  b.centres = a.centres;
  const SphereMatchingResult r = MatchSpheres(a, b, SphereMatchingOptions());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("too few"), std::string::npos) << r.message;
}

// Balls on a line: distances match, but the rotation about the line is free.
TEST(SphereMatching, CollinearSpheresAreReported) {
  SphereCentreSet a, b;
  a.centres = {{0, 0, 0}, {0.3, 0, 0}, {0.75, 0, 0}, {1.4, 0, 0}};
  const Rigid3d b_from_a = Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0, 0.5),
                                                  Eigen::Vector3d(1, 0, 0));
  for (const auto& p : a.centres) b.centres.push_back(b_from_a * p);
  const SphereMatchingResult r = MatchSpheres(a, b, SphereMatchingOptions());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("collinear"), std::string::npos) << r.message;
}

// A square: its 8 symmetries all preserve the distances (the planar mirror
// images are rotations in 3-D), so which ball is which cannot be told.
TEST(SphereMatching, SymmetricSquareIsAmbiguous) {
  SphereCentreSet a, b;
  a.centres = {{0, 0, 0}, {0.4, 0, 0}, {0.4, 0.4, 0}, {0, 0.4, 0}};
  const Rigid3d b_from_a = Rigid3d::FromAngleAxis(Eigen::Vector3d(0.3, 0, 0.2),
                                                  Eigen::Vector3d(0, 1, 0));
  for (const auto& p : a.centres) b.centres.push_back(b_from_a * p);
  const SphereMatchingResult r = MatchSpheres(a, b, SphereMatchingOptions());
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.ambiguous);
  EXPECT_NE(r.message.find("ambiguous"), std::string::npos) << r.message;
  EXPECT_EQ(r.num_equal_size_candidates, 8);
}

// Evenly spaced balls on a circle (a regular pentagon) with noise.
TEST(SphereMatching, RegularPentagonIsAmbiguous) {
  SphereCentreSet a, b;
  for (int k = 0; k < 5; ++k) {
    const double t = 2 * M_PI * k / 5;
    a.centres.emplace_back(0.3 * std::cos(t), 0.3 * std::sin(t), 1.0);
  }
  std::mt19937_64 rng(8);
  std::normal_distribution<double> g(0.0, 0.001);
  for (const auto& p : a.centres)
    b.centres.push_back(p + Eigen::Vector3d(g(rng), g(rng), g(rng)));
  const SphereMatchingResult r = MatchSpheres(a, b, SphereMatchingOptions());
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.ambiguous) << r.message;
}

// A mirror image has all distances right but no proper rotation maps it.
TEST(SphereMatching, MirrorImageIsRejected) {
  TwoSets s = MakeSets(LabBalls(), 0.0, 5);
  for (auto& p : s.b.centres) p.x() = -p.x();
  const SphereMatchingResult r =
      MatchSpheres(s.a, s.b, SphereMatchingOptions());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("mirror"), std::string::npos) << r.message;
}

// Per-centre sigmas widen the distance tolerance: 12 mm detection noise on
// one side fails a 1 cm tolerance but matches with the sigmas given.
TEST(SphereMatching, SigmasWidenTheTolerance) {
  TwoSets s = MakeSets(LabBalls(), 0.0, 12);
  std::mt19937_64 rng(12);
  std::normal_distribution<double> g(0.0, 0.012);
  for (auto& p : s.b.centres) p += Eigen::Vector3d(g(rng), g(rng), g(rng));
  SphereMatchingOptions options;
  options.distance_tolerance_m = 0.01;
  options.max_pair_residual_m = 0.01;
  const SphereMatchingResult tight = MatchSpheres(s.a, s.b, options);
  EXPECT_FALSE(tight.ok && tight.pairs.size() == 8u);
  s.b.sigmas_m.assign(8, 0.012);
  s.a.sigmas_m.assign(8, 0.001);
  const SphereMatchingResult r = MatchSpheres(s.a, s.b, options);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.pairs.size(), 8u);
  ExpectCorrectPairs(r, s);
}

BallTape TapeOf(const std::vector<Eigen::Vector3d>& balls, double sigma_m) {
  BallTape tape;
  tape.num_balls = static_cast<int>(balls.size());
  for (int i = 0; i < tape.num_balls; ++i)
    for (int j = i + 1; j < tape.num_balls; ++j)
      tape.distances.push_back({i, j, (balls[i] - balls[j]).norm(), sigma_m});
  return tape;
}

TEST(SphereMatching, TapeLabelsEveryBall) {
  TwoSets s = MakeSets(LabBalls(), kCentreNoiseM, 21);
  // The a set in another order than the tape ids: a index k shows ball
  // order[k].
  const std::vector<int> order = {3, 0, 7, 5, 1, 6, 2, 4};
  SphereCentreSet a;
  for (int k = 0; k < 8; ++k) a.centres.push_back(s.a.centres[order[k]]);
  const BallTape tape = TapeOf(LabBalls(), 0.001);
  const SphereMatchingResult r =
      MatchSpheres(a, s.b, SphereMatchingOptions(), &tape);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_TRUE(r.labelled) << r.message;
  for (const SphereMatch& m : r.pairs) {
    EXPECT_EQ(m.ball_id, order[m.index_a]);
    EXPECT_EQ(s.b_to_truth[m.index_b], order[m.index_a]);
  }
  EXPECT_LT(r.tape_rms_m, 3 * kCentreNoiseM);
  // A missing ball leaves its id unused; the others are still labelled.
  SphereCentreSet a7 = a;
  a7.centres.erase(a7.centres.begin() + 2);  // ball 7
  const SphereMatchingResult r7 =
      MatchSpheres(a7, s.b, SphereMatchingOptions(), &tape);
  ASSERT_TRUE(r7.ok) << r7.message;
  EXPECT_TRUE(r7.labelled);
  for (const SphereMatch& m : r7.pairs) EXPECT_NE(m.ball_id, 7);
}

// A nearly symmetric rectangle (one corner 12 mm off) seen with detections
// declared noisy (2 cm ambiguity floor): the camera cannot tell the
// correspondence, the 1 mm tape can.
TEST(SphereMatching, TapeBreaksATie) {
  const std::vector<Eigen::Vector3d> balls = {
      {0, 0, 2}, {0.5, 0, 2}, {0.5, 0.3, 2}, {0.012, 0.3, 2}};
  SphereCentreSet a, b;
  a.centres = balls;
  const Rigid3d b_from_a = Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0.4, 0),
                                                  Eigen::Vector3d(0.1, 0, 0));
  const std::vector<int> b_order = {2, 0, 3, 1};
  for (int k : b_order) b.centres.push_back(b_from_a * balls[k]);
  SphereMatchingOptions options;
  options.ambiguity_rms_ratio = 1.0;
  options.ambiguity_rms_floor_m = 0.02;
  options.tape_tolerance_m = 0.005;
  const SphereMatchingResult without = MatchSpheres(a, b, options);
  EXPECT_FALSE(without.ok);
  EXPECT_TRUE(without.ambiguous) << without.message;
  const BallTape tape = TapeOf(balls, 0.001);
  const SphereMatchingResult with = MatchSpheres(a, b, options, &tape);
  ASSERT_TRUE(with.ok) << with.message;
  EXPECT_TRUE(with.tape_broke_tie);
  EXPECT_TRUE(with.labelled);
  for (const SphereMatch& m : with.pairs) {
    EXPECT_EQ(b_order[m.index_b], m.index_a);
    EXPECT_EQ(m.ball_id, m.index_a);
  }
}

// The tape shares the square's symmetry, so it cannot help there.
TEST(SphereMatching, TapeCannotBreakATrueSymmetry) {
  SphereCentreSet a, b;
  a.centres = {{0, 0, 0}, {0.4, 0, 0}, {0.4, 0.4, 0}, {0, 0.4, 0}};
  b.centres = a.centres;
  const BallTape tape = TapeOf(a.centres, 0.001);
  const SphereMatchingResult r =
      MatchSpheres(a, b, SphereMatchingOptions(), &tape);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.ambiguous);
  EXPECT_NE(r.message.find("even with the tape"), std::string::npos);
}

TEST(SphereMatching, OptionsCheck) {
  SphereMatchingOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why)) << why;
  o.min_pairs = 2;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("min_pairs"), std::string::npos);
  o = SphereMatchingOptions();
  o.distance_tolerance_m = -1;
  EXPECT_FALSE(o.Check(&why));
}

}  // namespace
}  // namespace mmcal
