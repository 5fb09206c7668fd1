// Times a full sweep of the simulator: 180 deg at 2-count steps (1025 scans
// x 683 beams = 0.7 M beams, five rays each) in a lab of 30 primitives (room,
// table with legs, objects, a board, twelve balls on the walls), on one
// thread and on all cores. Prints the times and the outcome counts; asserts
// only that the sweep is sane, never the time. Label "system".
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "calib/lidar/sweep.h"
#include "datasets/lidar_simulator.h"

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;

Rectangle Rect(const Eigen::Vector3d& c, const Eigen::Vector3d& u,
               const Eigen::Vector3d& v, double hu, double hv, int material) {
  Rectangle r;
  r.centre_in_world = c;
  r.u_axis = u;
  r.v_axis = v;
  r.half_u_m = hu;
  r.half_v_m = hv;
  r.material = material;
  return r;
}

Box MakeBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& half,
            double yaw_rad, int material) {
  Box b;
  b.world_from_box =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0, yaw_rad), centre);
  b.half_extents_m = half;
  b.material = material;
  return b;
}

Cylinder MakeCylinder(const Eigen::Vector3d& base, double radius, double height,
                      int material) {
  Cylinder c;
  c.base_in_world = base;
  c.radius_m = radius;
  c.height_m = height;
  c.material = material;
  return c;
}

// A 6 x 4.5 x 2.7 m room corner lab: 6 walls, a table (top + 4 legs), 4
// boxes, 2 cylinders, a board, 12 balls: 30 primitives.
Scene Lab() {
  Scene s;
  s.materials.resize(4);
  s.materials[0].name = "wall";
  s.materials[1].name = "floor";
  s.materials[1].range_bias_m = 0.003;
  s.materials[2].name = "black";
  s.materials[2].lidar_dark = true;
  s.materials[3].name = "wood";
  s.materials[3].range_bias_m = -0.002;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(),
                        y = Eigen::Vector3d::UnitY(),
                        z = Eigen::Vector3d::UnitZ();
  s.rectangles.push_back(Rect({2, 0, 0}, x, y, 3.01, 2.26, 1));
  s.rectangles.push_back(Rect({2, 0, 2.7}, x, y, 3.01, 2.26, 0));
  s.rectangles.push_back(Rect({-1, 0, 1.35}, y, z, 2.26, 1.36, 0));
  s.rectangles.push_back(Rect({5, 0, 1.35}, y, z, 2.26, 1.36, 0));
  s.rectangles.push_back(Rect({2, -2.25, 1.35}, x, z, 3.01, 1.36, 0));
  s.rectangles.push_back(Rect({2, 2.25, 1.35}, x, z, 3.01, 1.36, 0));
  s.rectangles.push_back(Rect({4.98, 0.8, 1.4}, y, z, 0.3, 0.2, 2));   // board
  s.boxes.push_back(MakeBox({2.5, 0, 0.74}, {0.6, 0.4, 0.02}, 0, 3));  // top
  for (int i = 0; i < 4; ++i) {
    const double dx = (i & 1) ? 0.55 : -0.55, dy = (i & 2) ? 0.35 : -0.35;
    s.cylinders.push_back(MakeCylinder({2.5 + dx, dy, 0}, 0.025, 0.72, 3));
  }
  s.boxes.push_back(MakeBox({2.3, 0.1, 0.86}, {0.1, 0.08, 0.1}, 0.3, 0));
  s.boxes.push_back(MakeBox({2.8, -0.2, 0.81}, {0.15, 0.1, 0.05}, -0.5, 2));
  s.boxes.push_back(MakeBox({4.6, -1.8, 0.5}, {0.3, 0.3, 0.5}, 0, 3));
  s.boxes.push_back(MakeBox({0.5, 1.9, 0.4}, {0.4, 0.25, 0.4}, 0.1, 0));
  s.cylinders.push_back(MakeCylinder({2.6, 0.2, 0.76}, 0.04, 0.2, 0));
  s.cylinders.push_back(MakeCylinder({1.2, -1.6, 0}, 0.15, 1.1, 0));
  for (int i = 0; i < 12; ++i) {
    Sphere ball;
    ball.radius_m = 0.02;
    const double h = 0.6 + 0.3 * (i % 4);
    if (i < 4)
      ball.centre_in_world = {4.98, -1.0 + 0.5 * i, h};
    else if (i < 8)
      ball.centre_in_world = {1.0 + 0.8 * (i - 4), 2.23, h};
    else
      ball.centre_in_world = {1.0 + 0.8 * (i - 8), -2.23, h};
    s.spheres.push_back(ball);
  }
  return s;
}

TEST(LidarSweepTiming, Full180DegreeSweepAt2Counts) {
  const Scene scene = Lab();
  const int primitives = scene.rectangles.size() + scene.boxes.size() +
                         scene.spheres.size() + scene.cylinders.size();
  EXPECT_EQ(primitives, 30);
  const Rigid3d world_from_cloud = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0, 0, 15 * kDeg), Eigen::Vector3d(0.2, 0.3, 1.0));
  const Rigid3d servo_from_lidar =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(1.0 * kDeg, 0.8 * kDeg, 0.0),
                             Eigen::Vector3d(0.012, 0.0, -0.008));
  LidarSimOptions options;  // 180 deg, 2 counts, noise, 10 mrad divergence
  double seconds[2] = {0, 0};
  std::string bytes[2];
  SweepTruth truth;
  for (int run = 0; run < 2; ++run) {
    options.num_threads = run == 0 ? 1 : 0;
    const auto t0 = std::chrono::steady_clock::now();
    const Sweep sweep = SimulateSweep(scene, world_from_cloud, servo_from_lidar,
                                      options, &truth);
    seconds[run] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
            .count();
    bytes[run] = SerializeSweep(sweep);
    EXPECT_EQ(sweep.scans.size(), 1025u);
  }
  EXPECT_EQ(bytes[0], bytes[1]);
  long count[5] = {0, 0, 0, 0, 0};
  for (const auto& scan : truth.scans)
    for (const BeamTruth& b : scan) ++count[static_cast<int>(b.outcome)];
  const long beams = 1025L * 683;
  std::printf(
      "full sweep, %d primitives, %ld beams x 5 rays: %.2f s on 1 thread, "
      "%.2f s on %u threads\n",
      primitives, beams, seconds[0], seconds[1],
      std::thread::hardware_concurrency());
  std::printf(
      "outcomes: valid %ld, mixed %ld, no echo %ld, low intensity %ld, too "
      "near %ld\n",
      count[0], count[1], count[2], count[3], count[4]);
  EXPECT_GT(count[0], beams / 2);

  const std::string path =
      (std::filesystem::temp_directory_path() /
       ("mmcal_timing_" + std::to_string(::getpid()) + ".sweep"))
          .string();
  const auto t0 = std::chrono::steady_clock::now();
  const Sweep read = [&] {
    const Sweep s = ParseSweep(bytes[0], "memory");
    WriteSweep(path, s);
    return ReadSweep(path);
  }();
  const double io_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
          .count();
  EXPECT_EQ(SerializeSweep(read), bytes[0]);
  std::printf("sweep file %zu bytes; parse + write + read %.3f s\n",
              bytes[0].size(), io_s);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace mmcal
