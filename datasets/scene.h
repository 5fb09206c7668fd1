// The synthetic lab's scene: primitives in the `world` frame that both the
// renderer and the lidar simulator ray-trace, each with a material.
//
// Primitives: finite rectangles (walls, floor, ceiling, table tops), boxes,
// spheres (ping-pong balls) and capped cylinders. Everything is in metres in
// the world frame (x, y, z right-handed, z up). A ray is p(t) = origin + t *
// direction with a unit direction; Intersect returns the nearest hit with
// t > t_min.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"

namespace mmcal {

// How a surface looks and how the lidar sees it.
struct Material {
  std::string name;
  enum class Texture { kSolid, kChecker, kNoise } texture = Texture::kSolid;
  Eigen::Vector3d rgb = Eigen::Vector3d(0.7, 0.7, 0.7);  // albedo in [0, 1]
  Eigen::Vector3d rgb2 =
      Eigen::Vector3d(0.3, 0.3, 0.3);  // checker / noise second colour
  double texture_scale_m = 0.1;        // checker square or noise feature size
  // Lidar: range bias added to every return from this surface (URG ranges
  // shift with colour and incidence), and whether it is too dark to return.
  double range_bias_m = 0.0;
  bool lidar_dark = false;
};

struct Rectangle {
  Eigen::Vector3d centre_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d u_axis = Eigen::Vector3d::UnitX();  // unit, in the plane
  Eigen::Vector3d v_axis = Eigen::Vector3d::UnitY();  // unit, in the plane, ⟂ u
  double half_u_m = 0.5;
  double half_v_m = 0.5;
  int material = 0;
  Eigen::Vector3d Normal() const { return u_axis.cross(v_axis); }
};

struct Box {
  Rigid3d world_from_box;  // box centred at the origin of its frame
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Constant(0.1);
  int material = 0;
};

struct Sphere {
  Eigen::Vector3d centre_in_world = Eigen::Vector3d::Zero();
  double radius_m = 0.02;
  int material = 0;
};

struct Cylinder {
  Eigen::Vector3d base_in_world =
      Eigen::Vector3d::Zero();                      // centre of the bottom cap
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // unit
  double radius_m = 0.05;
  double height_m = 0.2;
  int material = 0;
};

struct Scene {
  std::vector<Material> materials;
  std::vector<Rectangle> rectangles;
  std::vector<Box> boxes;
  std::vector<Sphere> spheres;
  std::vector<Cylinder> cylinders;
};

enum class PrimitiveKind { kRectangle, kBox, kSphere, kCylinder };

struct Hit {
  double t = 0.0;                   // distance along the unit ray, metres
  Eigen::Vector3d point_in_world;   // origin + t * direction
  Eigen::Vector3d normal_in_world;  // unit, facing the ray's origin
  int material = 0;
  PrimitiveKind kind = PrimitiveKind::kRectangle;
  int index = 0;  // into the scene's vector of that kind
};

// Nearest intersection with t in (t_min, t_max); direction must be unit.
std::optional<Hit> Intersect(const Scene& scene, const Eigen::Vector3d& origin,
                             const Eigen::Vector3d& direction,
                             double t_min = 1e-9, double t_max = 1e9);

// Albedo (rgb in [0, 1]) of a hit from its material and texture.
Eigen::Vector3d AlbedoAt(const Scene& scene, const Hit& hit);

// Signed distance from a point to the surface of one primitive (outside
// positive), used by tests and the scene validator.
double DistanceToRectangle(const Rectangle& r,
                           const Eigen::Vector3d& p_in_world);
double DistanceToSphere(const Sphere& s, const Eigen::Vector3d& p_in_world);
double DistanceToBox(const Box& b, const Eigen::Vector3d& p_in_world);
double DistanceToCylinder(const Cylinder& c, const Eigen::Vector3d& p_in_world);

// Distance from a point to the nearest surface of the scene.
double DistanceToScene(const Scene& scene, const Eigen::Vector3d& p_in_world);

}  // namespace mmcal
