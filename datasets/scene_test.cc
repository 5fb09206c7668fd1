#include "datasets/scene.h"

#include <random>

#include <gtest/gtest.h>

namespace mmcal {
namespace {

constexpr double kTol = 1e-12;

Scene OneOfEach() {
  Scene s;
  s.materials.push_back({"grey"});
  Rectangle wall;  // the plane x = 3, 2 m x 2 m around (3, 0, 1), facing -x
  wall.centre_in_world = Eigen::Vector3d(3, 0, 1);
  wall.u_axis = Eigen::Vector3d::UnitY();
  wall.v_axis = Eigen::Vector3d::UnitZ();
  wall.half_u_m = wall.half_v_m = 1.0;
  s.rectangles.push_back(wall);
  Sphere ball;
  ball.centre_in_world = Eigen::Vector3d(2, 0.5, 1);
  ball.radius_m = 0.02;
  s.spheres.push_back(ball);
  Box box;
  box.world_from_box =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(2, -0.5, 1));
  box.half_extents_m = Eigen::Vector3d(0.1, 0.2, 0.3);
  s.boxes.push_back(box);
  Cylinder cyl;
  cyl.base_in_world = Eigen::Vector3d(1.5, 0, 0.5);
  cyl.radius_m = 0.05;
  cyl.height_m = 0.2;
  s.cylinders.push_back(cyl);
  return s;
}

TEST(Scene, HandComputedIntersections) {
  const Scene s = OneOfEach();
  const Eigen::Vector3d o(0, 0, 1);
  // Straight along +x at z = 1: misses the cylinder (z 0.5..0.7), hits the wall
  // at t = 3.
  auto hit = Intersect(s, o, Eigen::Vector3d::UnitX());
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->kind, PrimitiveKind::kRectangle);
  EXPECT_NEAR(hit->t, 3.0, kTol);
  EXPECT_NEAR((hit->normal_in_world - Eigen::Vector3d(-1, 0, 0)).norm(), 0,
              kTol);
  // Towards the ball centre: t = distance - radius.
  const Eigen::Vector3d to_ball = (Eigen::Vector3d(2, 0.5, 1) - o).normalized();
  hit = Intersect(s, o, to_ball);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->kind, PrimitiveKind::kSphere);
  EXPECT_NEAR(hit->t, std::sqrt(4.25) - 0.02, 1e-12);
  // Towards the box's centre: its near face is x = 1.9.
  const Eigen::Vector3d to_box = (Eigen::Vector3d(2, -0.5, 1) - o).normalized();
  hit = Intersect(s, o, to_box);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->kind, PrimitiveKind::kBox);
  EXPECT_NEAR(hit->point_in_world.x(), 1.9, 1e-12);
  EXPECT_NEAR((hit->normal_in_world - Eigen::Vector3d(-1, 0, 0)).norm(), 0,
              kTol);
  // Along +x at z = 0.6: the cylinder's side at x = 1.45.
  hit = Intersect(s, Eigen::Vector3d(0, 0, 0.6), Eigen::Vector3d::UnitX());
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->kind, PrimitiveKind::kCylinder);
  EXPECT_NEAR(hit->t, 1.45, 1e-12);
  // Straight down onto the cylinder's top cap at z = 0.7.
  hit = Intersect(s, Eigen::Vector3d(1.5, 0.01, 2), -Eigen::Vector3d::UnitZ());
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->kind, PrimitiveKind::kCylinder);
  EXPECT_NEAR(hit->point_in_world.z(), 0.7, 1e-12);
  // Away from everything.
  EXPECT_FALSE(Intersect(s, o, -Eigen::Vector3d::UnitX()));
}

// Every hit lies on the surface it reports (distance ~ 0), for random rays.
TEST(Scene, HitsLieOnTheirSurfaces) {
  const Scene s = OneOfEach();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  int hits = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d d =
        Eigen::Vector3d(std::abs(g(rng)) + 0.5, 0.5 * g(rng), 0.5 * g(rng))
            .normalized();
    const auto hit = Intersect(s, Eigen::Vector3d(0, 0, 0.9), d);
    if (!hit) continue;
    ++hits;
    EXPECT_LT(DistanceToScene(s, hit->point_in_world), 1e-9);
  }
  EXPECT_GT(hits, 5000);
}

TEST(Scene, SignedDistances) {
  const Scene s = OneOfEach();
  EXPECT_NEAR(DistanceToSphere(s.spheres[0], Eigen::Vector3d(2, 0.5, 1)), -0.02,
              kTol);
  EXPECT_NEAR(DistanceToBox(s.boxes[0], Eigen::Vector3d(2, -0.5, 1)), -0.1,
              kTol);
  EXPECT_NEAR(DistanceToBox(s.boxes[0], Eigen::Vector3d(2.5, -0.5, 1)), 0.4,
              kTol);
  EXPECT_NEAR(DistanceToCylinder(s.cylinders[0], Eigen::Vector3d(1.5, 0, 0.6)),
              -0.05, kTol);
  EXPECT_NEAR(DistanceToRectangle(s.rectangles[0], Eigen::Vector3d(2, 0, 1)),
              1.0, kTol);
}

TEST(Scene, CheckerAndNoiseTexturesAreDeterministic) {
  Scene s = OneOfEach();
  s.materials[0].texture = Material::Texture::kChecker;
  s.materials[0].rgb = Eigen::Vector3d(1, 1, 1);
  s.materials[0].rgb2 = Eigen::Vector3d(0, 0, 0);
  s.materials[0].texture_scale_m = 0.1;
  Hit h;
  h.material = 0;
  h.point_in_world = Eigen::Vector3d(3, 0.01, 1.01);
  const Eigen::Vector3d a = AlbedoAt(s, h);
  h.point_in_world = Eigen::Vector3d(3, 0.11, 1.01);  // one square over
  const Eigen::Vector3d b = AlbedoAt(s, h);
  EXPECT_NEAR((a - b).norm(), std::sqrt(3.0), kTol);
  s.materials[0].texture = Material::Texture::kNoise;
  const Eigen::Vector3d n1 = AlbedoAt(s, h);
  EXPECT_EQ(n1, AlbedoAt(s, h));
  EXPECT_GE(n1.minCoeff(), 0.0);
  EXPECT_LE(n1.maxCoeff(), 1.0);
}

}  // namespace
}  // namespace mmcal
