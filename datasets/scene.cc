#include "datasets/scene.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "calib/core/stats.h"

namespace mmcal {
namespace {

struct RayHit {
  double t = kInf;
  Eigen::Vector3d normal;
};

void IntersectRectangle(const Rectangle& r, const Eigen::Vector3d& o,
                        const Eigen::Vector3d& d, double t_min, RayHit* best) {
  const Eigen::Vector3d n = r.Normal();
  const double denom = n.dot(d);
  if (std::abs(denom) < 1e-15) return;
  const double t = n.dot(r.centre_in_world - o) / denom;
  if (!(t > t_min && t < best->t)) return;
  const Eigen::Vector3d q = o + t * d - r.centre_in_world;
  if (std::abs(q.dot(r.u_axis)) > r.half_u_m ||
      std::abs(q.dot(r.v_axis)) > r.half_v_m)
    return;
  best->t = t;
  best->normal = denom < 0 ? n : -n;
}

void IntersectSphere(const Sphere& s, const Eigen::Vector3d& o,
                     const Eigen::Vector3d& d, double t_min, RayHit* best) {
  const Eigen::Vector3d oc = o - s.centre_in_world;
  const double b = oc.dot(d);
  const double c = oc.squaredNorm() - s.radius_m * s.radius_m;
  const double disc = b * b - c;
  if (disc < 0) return;
  const double root = std::sqrt(disc);
  for (double t : {-b - root, -b + root}) {
    if (t > t_min && t < best->t) {
      best->t = t;
      best->normal = (o + t * d - s.centre_in_world) / s.radius_m;
      if (best->normal.dot(d) > 0) best->normal = -best->normal;
      return;
    }
  }
}

// Slab test in the box frame.
void IntersectBox(const Box& b, const Eigen::Vector3d& o,
                  const Eigen::Vector3d& d, double t_min, RayHit* best) {
  const Rigid3d box_from_world = Inverse(b.world_from_box);
  const Eigen::Vector3d ob = box_from_world * o;
  const Eigen::Vector3d db = box_from_world.rotation * d;
  double t0 = -kInf, t1 = kInf;
  int axis0 = -1, axis1 = -1;
  for (int k = 0; k < 3; ++k) {
    const double h = b.half_extents_m(k);
    if (std::abs(db(k)) < 1e-15) {
      if (std::abs(ob(k)) > h) return;
      continue;
    }
    double ta = (-h - ob(k)) / db(k), tb = (h - ob(k)) / db(k);
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) {
      t0 = ta;
      axis0 = k;
    }
    if (tb < t1) {
      t1 = tb;
      axis1 = k;
    }
    if (t0 > t1) return;
  }
  double t = t0;
  int axis = axis0;
  if (!(t > t_min)) {
    t = t1;
    axis = axis1;
  }
  if (!(t > t_min && t < best->t) || axis < 0) return;
  Eigen::Vector3d nb = Eigen::Vector3d::Zero();
  nb(axis) = (ob(axis) + t * db(axis)) > 0 ? 1.0 : -1.0;
  Eigen::Vector3d n = b.world_from_box.rotation * nb;
  if (n.dot(d) > 0) n = -n;
  best->t = t;
  best->normal = n;
}

void IntersectCylinder(const Cylinder& c, const Eigen::Vector3d& o,
                       const Eigen::Vector3d& d, double t_min, RayHit* best) {
  const Eigen::Vector3d a = c.axis;
  const Eigen::Vector3d oc = o - c.base_in_world;
  // Side: |(oc + t d) - ((oc + t d).a) a|^2 = r^2.
  const Eigen::Vector3d dp = d - d.dot(a) * a;
  const Eigen::Vector3d op = oc - oc.dot(a) * a;
  const double qa = dp.squaredNorm();
  if (qa > 1e-15) {
    const double qb = op.dot(dp);
    const double qc = op.squaredNorm() - c.radius_m * c.radius_m;
    const double disc = qb * qb - qa * qc;
    if (disc >= 0) {
      const double root = std::sqrt(disc);
      for (double t : {(-qb - root) / qa, (-qb + root) / qa}) {
        if (!(t > t_min && t < best->t)) continue;
        const double h = (oc + t * d).dot(a);
        if (h < 0 || h > c.height_m) continue;
        Eigen::Vector3d n = (op + t * dp) / c.radius_m;
        if (n.dot(d) > 0) n = -n;
        best->t = t;
        best->normal = n;
        break;
      }
    }
  }
  // Caps.
  const double da = d.dot(a);
  if (std::abs(da) > 1e-15) {
    for (double h : {0.0, c.height_m}) {
      const double t = (h - oc.dot(a)) / da;
      if (!(t > t_min && t < best->t)) continue;
      const Eigen::Vector3d q = oc + t * d - h * a;
      if (q.squaredNorm() > c.radius_m * c.radius_m) continue;
      best->t = t;
      best->normal = da < 0 ? a : -a;
    }
  }
}

// Deterministic value noise on a 3D lattice (smooth, seedless).
double Hash(int64_t x, int64_t y, int64_t z) {
  uint64_t h = static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ull ^
               static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full ^
               static_cast<uint64_t>(z) * 0x165667B19E3779F9ull;
  h ^= h >> 31;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 29;
  return static_cast<double>(h >> 11) / static_cast<double>(1ull << 53);
}

double ValueNoise(const Eigen::Vector3d& p) {
  const Eigen::Vector3d f = p.array().floor();
  const Eigen::Vector3d w = p - f;
  const Eigen::Vector3d s = w.array() * w.array() * (3.0 - 2.0 * w.array());
  double v = 0.0;
  for (int i = 0; i < 8; ++i) {
    const int dx = i & 1, dy = (i >> 1) & 1, dz = (i >> 2) & 1;
    const double weight = (dx ? s.x() : 1 - s.x()) * (dy ? s.y() : 1 - s.y()) *
                          (dz ? s.z() : 1 - s.z());
    v += weight * Hash(static_cast<int64_t>(f.x()) + dx,
                       static_cast<int64_t>(f.y()) + dy,
                       static_cast<int64_t>(f.z()) + dz);
  }
  return v;
}

}  // namespace

std::optional<Hit> Intersect(const Scene& scene, const Eigen::Vector3d& origin,
                             const Eigen::Vector3d& direction, double t_min,
                             double t_max) {
  RayHit best;
  best.t = t_max;
  Hit hit;
  bool found = false;
  auto take = [&](double before, PrimitiveKind kind, int index, int material) {
    if (best.t < before) {
      hit.kind = kind;
      hit.index = index;
      hit.material = material;
      found = true;
    }
  };
  for (size_t i = 0; i < scene.rectangles.size(); ++i) {
    const double before = best.t;
    IntersectRectangle(scene.rectangles[i], origin, direction, t_min, &best);
    take(before, PrimitiveKind::kRectangle, i, scene.rectangles[i].material);
  }
  for (size_t i = 0; i < scene.boxes.size(); ++i) {
    const double before = best.t;
    IntersectBox(scene.boxes[i], origin, direction, t_min, &best);
    take(before, PrimitiveKind::kBox, i, scene.boxes[i].material);
  }
  for (size_t i = 0; i < scene.spheres.size(); ++i) {
    const double before = best.t;
    IntersectSphere(scene.spheres[i], origin, direction, t_min, &best);
    take(before, PrimitiveKind::kSphere, i, scene.spheres[i].material);
  }
  for (size_t i = 0; i < scene.cylinders.size(); ++i) {
    const double before = best.t;
    IntersectCylinder(scene.cylinders[i], origin, direction, t_min, &best);
    take(before, PrimitiveKind::kCylinder, i, scene.cylinders[i].material);
  }
  if (!found) return std::nullopt;
  hit.t = best.t;
  hit.point_in_world = origin + best.t * direction;
  hit.normal_in_world = best.normal.normalized();
  return hit;
}

Eigen::Vector3d AlbedoAt(const Scene& scene, const Hit& hit) {
  const Material& m = scene.materials.at(hit.material);
  const Eigen::Vector3d p = hit.point_in_world / m.texture_scale_m;
  switch (m.texture) {
    case Material::Texture::kSolid:
      return m.rgb;
    case Material::Texture::kChecker: {
      // Offset so that a surface lying on a lattice plane is not on a seam.
      const Eigen::Vector3d q = p.array() + 0.25;
      const int64_t parity = static_cast<int64_t>(std::floor(q.x())) +
                             static_cast<int64_t>(std::floor(q.y())) +
                             static_cast<int64_t>(std::floor(q.z()));
      return (parity & 1) ? m.rgb2 : m.rgb;
    }
    case Material::Texture::kNoise: {
      const double v = 0.6 * ValueNoise(p) + 0.3 * ValueNoise(2.1 * p) +
                       0.1 * ValueNoise(4.3 * p);
      return m.rgb + v * (m.rgb2 - m.rgb);
    }
  }
  return m.rgb;
}

double DistanceToRectangle(const Rectangle& r, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p - r.centre_in_world;
  const double du = std::max(0.0, std::abs(q.dot(r.u_axis)) - r.half_u_m);
  const double dv = std::max(0.0, std::abs(q.dot(r.v_axis)) - r.half_v_m);
  const double dn = q.dot(r.Normal());
  return std::sqrt(du * du + dv * dv + dn * dn);
}

double DistanceToSphere(const Sphere& s, const Eigen::Vector3d& p) {
  return (p - s.centre_in_world).norm() - s.radius_m;
}

double DistanceToBox(const Box& b, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q =
      (Inverse(b.world_from_box) * p).cwiseAbs() - b.half_extents_m;
  const double outside = q.cwiseMax(0.0).norm();
  const double inside = std::min(q.maxCoeff(), 0.0);
  return outside + inside;
}

double DistanceToCylinder(const Cylinder& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p - c.base_in_world;
  const double h = q.dot(c.axis);
  const double radial = (q - h * c.axis).norm() - c.radius_m;
  const double axial = std::max(-h, h - c.height_m);
  const double outside =
      Eigen::Vector2d(std::max(radial, 0.0), std::max(axial, 0.0)).norm();
  return outside + std::min(std::max(radial, axial), 0.0);
}

double DistanceToScene(const Scene& scene, const Eigen::Vector3d& p) {
  double d = kInf;
  for (const auto& r : scene.rectangles)
    d = std::min(d, std::abs(DistanceToRectangle(r, p)));
  for (const auto& b : scene.boxes)
    d = std::min(d, std::abs(DistanceToBox(b, p)));
  for (const auto& s : scene.spheres)
    d = std::min(d, std::abs(DistanceToSphere(s, p)));
  for (const auto& c : scene.cylinders)
    d = std::min(d, std::abs(DistanceToCylinder(c, p)));
  return d;
}

}  // namespace mmcal
