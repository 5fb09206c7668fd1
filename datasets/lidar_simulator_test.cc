// Tests of the rotating-lidar simulator in a small room (six walls, a sphere
// and a box) with the scanner 12 mm off the servo axis and tilted 1 deg:
// exact geometry without noise, the noise model per range band, determinism
// across seeds and thread counts, error codes, and mixed pixels.
#include "datasets/lidar_simulator.h"

#include <cmath>
#include <cstdio>
#include <map>

#include <gtest/gtest.h>

#include "calib/lidar/sweep.h"

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;

Rectangle Wall(const Eigen::Vector3d& centre, const Eigen::Vector3d& u,
               const Eigen::Vector3d& v, double half_u, double half_v,
               int material) {
  Rectangle r;
  r.centre_in_world = centre;
  r.u_axis = u;
  r.v_axis = v;
  // A centimetre beyond the corners so that no ray slips between two walls.
  r.half_u_m = half_u + 0.01;
  r.half_v_m = half_v + 0.01;
  r.material = material;
  return r;
}

enum : int { kPlain = 0, kFloor = 1, kDark = 2, kBoxMaterial = 3 };

// x in [-1.5, 5.5], y in [-1.8, 2.4], z in [0, 2.7]; the wall y = -1.8 is
// dark; the far corners are beyond 5.6 m from the rig.
Scene TestRoom() {
  Scene s;
  s.materials.resize(4);
  s.materials[kPlain].name = "plain";
  s.materials[kFloor].name = "floor";
  s.materials[kFloor].range_bias_m = 0.004;
  s.materials[kDark].name = "dark";
  s.materials[kDark].lidar_dark = true;
  s.materials[kBoxMaterial].name = "box";
  s.materials[kBoxMaterial].range_bias_m = -0.003;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(),
                        y = Eigen::Vector3d::UnitY(),
                        z = Eigen::Vector3d::UnitZ();
  s.rectangles.push_back(Wall({2, 0.3, 0}, x, y, 3.5, 2.1, kFloor));
  s.rectangles.push_back(Wall({2, 0.3, 2.7}, x, y, 3.5, 2.1, kPlain));
  s.rectangles.push_back(Wall({-1.5, 0.3, 1.35}, y, z, 2.1, 1.35, kPlain));
  s.rectangles.push_back(Wall({5.5, 0.3, 1.35}, y, z, 2.1, 1.35, kPlain));
  s.rectangles.push_back(Wall({2, -1.8, 1.35}, x, z, 3.5, 1.35, kDark));
  s.rectangles.push_back(Wall({2, 2.4, 1.35}, x, z, 3.5, 1.35, kPlain));
  Sphere ball;
  ball.centre_in_world = Eigen::Vector3d(1.0, -0.4, 1.0);
  ball.radius_m = 0.15;
  s.spheres.push_back(ball);
  Box box;
  box.world_from_box = Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0, 20 * kDeg),
                                              Eigen::Vector3d(0.9, 0.6, 0.6));
  box.half_extents_m = Eigen::Vector3d(0.2, 0.15, 0.25);
  box.material = kBoxMaterial;
  s.boxes.push_back(box);
  return s;
}

Scene WithoutBias(Scene s) {
  for (Material& m : s.materials) m.range_bias_m = 0.0;
  return s;
}

// The rig at (0.3, 0.2, 1.2), turned 10 deg about the vertical: cloud x
// forward, y left (the servo axis, horizontal), z up.
Rigid3d WorldFromCloud() {
  return Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0, 10 * kDeg),
                                Eigen::Vector3d(0.3, 0.2, 1.2));
}

// 12 mm off the axis (and 4 mm along it), 1 deg tilts.
Rigid3d ServoFromLidar() {
  return Rigid3d::FromAngleAxis(
      Eigen::Vector3d(1.0 * kDeg, 0.5 * kDeg, -1.0 * kDeg),
      Eigen::Vector3d(0.012, 0.004, -0.003));
}

LidarSimOptions Exact() {
  LidarSimOptions o;
  o.add_noise = false;
  o.quantise_mm = false;
  o.beam_divergence_rad = 0.0;
  o.step_counts = 8;  // 0.7 deg: 257 stops keep the tests quick
  return o;
}

// Every valid return, rebuilt with the true servo angle and offset, lies on
// a surface; returns how many there were.
int CheckOnSurfaces(const Scene& scene, const Sweep& sweep,
                    const SweepTruth& truth, double tolerance_m,
                    double* worst_m) {
  const Rigid3d world_from_cloud = WorldFromCloud();
  const Rigid3d servo_from_lidar = ServoFromLidar();
  int valid = 0;
  *worst_m = 0;
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    const SweepScan& scan = sweep.scans[k];
    for (size_t i = 0; i < scan.ranges_m.size(); ++i) {
      const float r = scan.ranges_m[i];
      if (!sweep.IsValidRange(r)) continue;
      const BeamTruth& bt = truth.scans[k][i];
      if (bt.outcome != BeamOutcome::kValid) continue;
      const Eigen::Vector3d p_in_world =
          world_from_cloud * PointInCloud(r, scan.BeamAngle(i),
                                          bt.servo_angle_rad, servo_from_lidar);
      const double d = DistanceToScene(scene, p_in_world);
      *worst_m = std::max(*worst_m, d);
      EXPECT_LE(d, tolerance_m) << "scan " << k << " beam " << i;
      ++valid;
    }
  }
  return valid;
}

TEST(LidarSimulator, ExactReturnsLieOnTheSurfaces) {
  const Scene scene = WithoutBias(TestRoom());
  LidarSimOptions options = Exact();
  SweepTruth truth;
  const Sweep sweep =
      SimulateSweep(scene, WorldFromCloud(), ServoFromLidar(), options, &truth);
  ASSERT_EQ(sweep.scans.size(), 257u);
  const int total = 257 * 683;
  // Stop-and-go: the recorded angle is the encoder reading and the truth.
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    const SweepScan& s = sweep.scans[k];
    EXPECT_EQ(s.servo_counts_start, -1024 + 8 * static_cast<int>(k));
    EXPECT_EQ(s.servo_angle_start_rad, s.servo_angle_end_rad);
    EXPECT_EQ(s.servo_angle_start_rad,
              options.servo.CountsToRad(s.servo_counts_start));
    EXPECT_EQ(truth.scans[k][0].servo_angle_rad, s.servo_angle_start_rad);
    EXPECT_EQ(truth.scans[k][682].servo_angle_rad, s.servo_angle_start_rad);
  }
  double worst = 0;
  const int valid = CheckOnSurfaces(scene, sweep, truth, 1e-6, &worst);
  std::printf("stop-and-go: %d of %d beams valid, worst distance %.2e m\n",
              valid, total, worst);
  EXPECT_GT(valid, total / 2);

  // Continuous: the servo turns during the scan; each beam's true angle is
  // linear in its time, and the recorded ends are the encoder's readings.
  options.continuous = true;
  const Sweep cont =
      SimulateSweep(scene, WorldFromCloud(), ServoFromLidar(), options, &truth);
  ASSERT_EQ(cont.scans.size(), 257u);
  const double count_rad = options.servo.CountsToRad(1);
  for (size_t k = 0; k < cont.scans.size(); ++k) {
    const SweepScan& s = cont.scans[k];
    EXPECT_EQ(s.timestamp_s, 0.1 * k);
    // 8 counts a 100 ms scan; the 683 beams take 66.7 ms: 5.3 counts.
    EXPECT_EQ(s.servo_counts_end - s.servo_counts_start, 5);
    EXPECT_NEAR(truth.scans[k][0].servo_angle_rad, s.servo_angle_start_rad,
                0.5 * count_rad + 1e-12);
    EXPECT_NEAR(truth.scans[k][682].servo_angle_rad, s.servo_angle_end_rad,
                0.5 * count_rad + 1e-12);
    EXPECT_NEAR(
        truth.scans[k][682].servo_angle_rad - truth.scans[k][0].servo_angle_rad,
        8 * count_rad / 0.1 * 682 * options.lidar.BeamTime(), 1e-12);
  }
  const int valid_cont = CheckOnSurfaces(scene, cont, truth, 1e-6, &worst);
  std::printf("continuous: %d of %d beams valid, worst distance %.2e m\n",
              valid_cont, total, worst);
  EXPECT_GT(valid_cont, total / 2);
}

TEST(LidarSimulator, NoiseMatchesTheModelPerRangeBand) {
  const Scene scene = TestRoom();
  LidarSimOptions options;  // noise, 1 mm quantisation, divergence 0.01 rad
  options.step_counts = 8;
  SweepTruth truth;
  const Sweep sweep =
      SimulateSweep(scene, WorldFromCloud(), ServoFromLidar(), options, &truth);
  const double bands[][2] = {{0.3, 1.0}, {1.0, 2.0}, {2.0, 3.0}, {3.0, 5.0}};
  for (const auto& band : bands) {
    double sum_e2 = 0, sum_s2 = 0, sum_z2 = 0, sum_e = 0;
    long n = 0;
    for (size_t k = 0; k < sweep.scans.size(); ++k) {
      for (size_t i = 0; i < sweep.scans[k].ranges_m.size(); ++i) {
        const BeamTruth& bt = truth.scans[k][i];
        if (bt.outcome != BeamOutcome::kValid) continue;
        const double biased =
            bt.range_m + scene.materials[bt.material].range_bias_m;
        if (!(biased >= band[0] && biased < band[1])) continue;
        const double e = sweep.scans[k].ranges_m[i] - biased;
        const double sigma = options.noise.Sigma(biased);
        sum_e += e;
        sum_e2 += e * e;
        sum_s2 += sigma * sigma;
        sum_z2 += (e / sigma) * (e / sigma);
        ++n;
      }
    }
    ASSERT_GT(n, 1000) << "band " << band[0];
    const double rms = std::sqrt(sum_e2 / n), model = std::sqrt(sum_s2 / n);
    const double z_rms = std::sqrt(sum_z2 / n);
    std::printf(
        "band [%.1f, %.1f) m: n = %ld, RMS %.2f mm, model %.2f mm (ratio "
        "%.3f), RMS of e/sigma %.3f, mean %+.3f mm\n",
        band[0], band[1], n, 1e3 * rms, 1e3 * model, rms / model, z_rms,
        1e3 * sum_e / n);
    EXPECT_NEAR(rms / model, 1.0, 0.10);
    EXPECT_NEAR(z_rms, 1.0, 0.10);
    EXPECT_LT(std::abs(sum_e / n), 4 * model / std::sqrt(n));
  }
}

TEST(LidarSimulator, DeterministicAcrossRunsAndThreads) {
  const Scene scene = TestRoom();
  LidarSimOptions options;
  options.step_counts = 32;
  options.scans_per_stop = 2;
  options.num_threads = 1;
  const std::string one = SerializeSweep(
      SimulateSweep(scene, WorldFromCloud(), ServoFromLidar(), options));
  EXPECT_EQ(one, SerializeSweep(SimulateSweep(scene, WorldFromCloud(),
                                              ServoFromLidar(), options)));
  for (int threads : {2, 3, 0}) {
    options.num_threads = threads;
    EXPECT_EQ(one, SerializeSweep(SimulateSweep(scene, WorldFromCloud(),
                                                ServoFromLidar(), options)))
        << threads << " threads";
  }
  options.seed = 2;
  EXPECT_NE(one, SerializeSweep(SimulateSweep(scene, WorldFromCloud(),
                                              ServoFromLidar(), options)));
  // Repeated scans at a stop see independent noise.
  const Sweep sweep = ParseSweep(one, "one");
  ASSERT_EQ(sweep.scans.size() % 2, 0u);
  EXPECT_EQ(sweep.scans[0].servo_angle_start_rad,
            sweep.scans[1].servo_angle_start_rad);
  EXPECT_LT(sweep.scans[0].timestamp_s, sweep.scans[1].timestamp_s);
  EXPECT_NE(sweep.scans[0].ranges_m, sweep.scans[1].ranges_m);
}

TEST(LidarSimulator, ErrorCodesAreNeverValidPoints) {
  const Scene scene = TestRoom();
  LidarSimOptions options;
  options.step_counts = 8;
  options.beam_divergence_rad = 0.0;
  SweepTruth truth;
  Sweep sweep =
      SimulateSweep(scene, WorldFromCloud(), ServoFromLidar(), options, &truth);
  std::map<BeamOutcome, long> count;
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    for (size_t i = 0; i < sweep.scans[k].ranges_m.size(); ++i) {
      const float r = sweep.scans[k].ranges_m[i];
      const BeamTruth& bt = truth.scans[k][i];
      ++count[bt.outcome];
      const bool valid = bt.outcome == BeamOutcome::kValid ||
                         bt.outcome == BeamOutcome::kMixed;
      EXPECT_EQ(sweep.IsValidRange(r), valid) << k << " " << i;
      if (bt.outcome == BeamOutcome::kNoEcho) {
        EXPECT_EQ(r, 0.000f);
      }
      if (bt.outcome == BeamOutcome::kLowIntensity) {
        EXPECT_EQ(r, 0.001f);
      }
      if (bt.outcome == BeamOutcome::kTooNear) {
        EXPECT_EQ(r, 0.019f);
      }
      // A centre ray on the dark wall within range never returns.
      if (bt.material == kDark && bt.range_m < options.lidar.range_max_m) {
        EXPECT_EQ(bt.outcome, BeamOutcome::kLowIntensity);
      }
      // Far corners: beyond range_max is "no echo" (up to noise at the edge).
      if (bt.range_m > options.lidar.range_max_m + 0.2) {
        EXPECT_EQ(bt.outcome, BeamOutcome::kNoEcho);
      }
    }
  }
  std::printf("default range limits: valid %ld, no echo %ld, dark %ld\n",
              count[BeamOutcome::kValid], count[BeamOutcome::kNoEcho],
              count[BeamOutcome::kLowIntensity]);
  EXPECT_GT(count[BeamOutcome::kNoEcho], 100);
  EXPECT_GT(count[BeamOutcome::kLowIntensity], 1000);
  EXPECT_EQ(count[BeamOutcome::kMixed], 0);  // divergence 0

  // A near limit of 0.8 m turns the box and the ball (0.5-0.9 m) into code
  // 19.
  options.lidar.range_min_m = 0.8;
  sweep =
      SimulateSweep(scene, WorldFromCloud(), ServoFromLidar(), options, &truth);
  long near = 0;
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    for (size_t i = 0; i < sweep.scans[k].ranges_m.size(); ++i) {
      const float r = sweep.scans[k].ranges_m[i];
      if (truth.scans[k][i].outcome == BeamOutcome::kTooNear) {
        ++near;
        EXPECT_EQ(r, 0.019f);
        EXPECT_FALSE(sweep.IsValidRange(r));
      } else if (sweep.IsValidRange(r)) {
        EXPECT_GE(r, 0.8f);
      }
    }
  }
  std::printf("range_min 0.8 m: too near %ld\n", near);
  EXPECT_GT(near, 1000);
}

TEST(LidarSimulator, MixedPixelsAtDepthEdges) {
  const Scene scene = WithoutBias(TestRoom());
  LidarSimOptions options = Exact();
  options.beam_divergence_rad = 0.01;
  SweepTruth truth;
  const Sweep sweep =
      SimulateSweep(scene, WorldFromCloud(), ServoFromLidar(), options, &truth);
  double worst = 0;
  const int valid = CheckOnSurfaces(scene, sweep, truth, 1e-6, &worst);
  long mixed = 0, flying = 0;
  double farthest = 0;
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    const SweepScan& scan = sweep.scans[k];
    for (size_t i = 0; i < scan.ranges_m.size(); ++i) {
      const BeamTruth& bt = truth.scans[k][i];
      if (bt.outcome != BeamOutcome::kMixed) continue;
      ++mixed;
      const Eigen::Vector3d p =
          WorldFromCloud() * PointInCloud(scan.ranges_m[i], scan.BeamAngle(i),
                                          bt.servo_angle_rad, ServoFromLidar());
      const double d = DistanceToScene(scene, p);
      farthest = std::max(farthest, d);
      if (d > 0.01) ++flying;
    }
  }
  std::printf(
      "divergence 10 mrad: %d single-surface returns, %ld mixed (%.2f %%), "
      "%ld of them > 10 mm off every surface, farthest %.3f m\n",
      valid, mixed, 100.0 * mixed / (valid + mixed), flying, farthest);
  EXPECT_GT(flying, 10);                   // the ball's and box's rims
  EXPECT_LT(mixed, (valid + mixed) / 20);  // but only at edges
}

TEST(LidarSimulator, OptionsCheck) {
  LidarSimOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why)) << why;
  o.step_counts = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("step_counts"), std::string::npos);
  o = LidarSimOptions();
  o.continuous = true;
  o.scans_per_stop = 3;
  EXPECT_FALSE(o.Check(&why));
  o = LidarSimOptions();
  o.sweep_end_rad = o.sweep_start_rad - 0.1;
  EXPECT_FALSE(o.Check(&why));
  o = LidarSimOptions();
  o.lidar.range_min_m = 0.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("lidar: range_min_m"), std::string::npos);
}

}  // namespace
}  // namespace mmcal
