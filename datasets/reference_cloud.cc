// The simulated reference cloud (two-pass adaptive ray casting from the
// camera centre), its binary PLY file, and the nearest-surface colour query
// (reference_cloud.h, docs/dataset-format.md "Reference cloud").
#include "datasets/reference_cloud.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <random>
#include <sstream>
#include <thread>

#include <glog/logging.h>

#include "calib/cloud/point_cloud_io.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/parallel.h"
#include "calib/core/stats.h"

namespace mmcal {
namespace {

// One corner ray of the coarse grid.
struct CornerHit {
  bool valid = false;
  Hit hit;
};

bool SamePrimitive(const Hit& a, const Hit& b) {
  return a.kind == b.kind && a.index == b.index;
}

uint8_t ToByte(double v) {
  return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

// Closest point of each primitive's surface to p (inside or outside).
Eigen::Vector3d ClosestOnRectangle(const Rectangle& r,
                                   const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p - r.centre_in_world;
  const double u = std::clamp(q.dot(r.u_axis), -r.half_u_m, r.half_u_m);
  const double v = std::clamp(q.dot(r.v_axis), -r.half_v_m, r.half_v_m);
  return r.centre_in_world + u * r.u_axis + v * r.v_axis;
}

Eigen::Vector3d ClosestOnSphere(const Sphere& s, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - s.centre_in_world;
  const double n = d.norm();
  if (n < 1e-12)
    return s.centre_in_world + s.radius_m * Eigen::Vector3d::UnitZ();
  return s.centre_in_world + (s.radius_m / n) * d;
}

Eigen::Vector3d ClosestOnBox(const Box& b, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = Inverse(b.world_from_box) * p;
  const Eigen::Vector3d& h = b.half_extents_m;
  Eigen::Vector3d c = q;
  const bool inside = (q.cwiseAbs().array() <= h.array()).all();
  if (!inside) {
    c = q.cwiseMax(-h).cwiseMin(h);
  } else {
    int k = 0;
    (h - q.cwiseAbs()).minCoeff(&k);
    c[k] = q[k] >= 0 ? h[k] : -h[k];
  }
  return b.world_from_box * c;
}

Eigen::Vector3d ClosestOnCylinder(const Cylinder& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d rel = p - c.base_in_world;
  const double a = rel.dot(c.axis);
  const Eigen::Vector3d radial = rel - a * c.axis;
  const double rho = radial.norm();
  Eigen::Vector3d dir;
  if (rho > 1e-12) {
    dir = radial / rho;
  } else {
    dir = c.axis.unitOrthogonal();
  }
  const bool inside = a >= 0 && a <= c.height_m && rho <= c.radius_m;
  if (!inside) {
    // The closest point of the solid lies on its surface.
    return c.base_in_world + std::clamp(a, 0.0, c.height_m) * c.axis +
           std::min(rho, c.radius_m) * dir;
  }
  const double to_side = c.radius_m - rho;
  const double to_bottom = a;
  const double to_top = c.height_m - a;
  if (to_side <= to_bottom && to_side <= to_top) {
    return c.base_in_world + a * c.axis + c.radius_m * dir;
  }
  if (to_bottom <= to_top) return c.base_in_world + radial;
  return c.base_in_world + c.height_m * c.axis + radial;
}

}  // namespace

bool ReferenceCloudOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(max_spacing_m > 0) || !std::isfinite(max_spacing_m)) {
    s << "max_spacing_m must be > 0 (got " << max_spacing_m << ")";
  } else if (!(noise_sigma_m >= 0) || !std::isfinite(noise_sigma_m)) {
    s << "noise_sigma_m must be >= 0 (got " << noise_sigma_m << ")";
  } else if (!(noise_truncation_sigmas >= 1) ||
             !std::isfinite(noise_truncation_sigmas)) {
    s << "noise_truncation_sigmas must be >= 1 (got " << noise_truncation_sigmas
      << ")";
  } else if (!(coarse_step > 0) || coarse_step > 0.5) {
    s << "coarse_step must be in (0, 0.5] (got " << coarse_step << ")";
  } else if (max_subdivision < 1 || max_subdivision > 1024) {
    s << "max_subdivision must be in [1, 1024] (got " << max_subdivision << ")";
  } else if (!(min_incidence_cosine > 0) || min_incidence_cosine > 1) {
    s << "min_incidence_cosine must be in (0, 1] (got " << min_incidence_cosine
      << ")";
  } else if (!(max_range_m > 0) || !std::isfinite(max_range_m)) {
    s << "max_range_m must be > 0 (got " << max_range_m << ")";
  } else if (num_threads < 0) {
    s << "num_threads must be >= 0 (got " << num_threads << ")";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

ReferenceCloud SimulateReferenceCloud(const Scene& scene,
                                      const CameraIntrinsics& camera,
                                      const Rigid3d& world_from_camera,
                                      const Rigid3d& ref_from_world,
                                      const ReferenceCloudOptions& options,
                                      ReferenceCloudStats* stats) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_GT(camera.width, 0);
  CHECK_GT(camera.height, 0);
  const double fold = FoldRadius(camera);
  const double u_max = camera.width - 0.5, v_max = camera.height - 0.5;

  // Field of view: the bounding box of the image border's rays in
  // normalised coordinates.
  double x_lo = kInf, x_hi = -kInf, y_lo = kInf, y_hi = -kInf;
  auto extend = [&](double u, double v) {
    const auto xy = camera.Unproject(Eigen::Vector2d(u, v), fold);
    if (!xy) return;
    x_lo = std::min(x_lo, xy->x());
    x_hi = std::max(x_hi, xy->x());
    y_lo = std::min(y_lo, xy->y());
    y_hi = std::max(y_hi, xy->y());
  };
  const int border_samples = 256;
  for (int k = 0; k <= border_samples; ++k) {
    const double u = -0.5 + (u_max + 0.5) * k / border_samples;
    const double v = -0.5 + (v_max + 0.5) * k / border_samples;
    extend(u, -0.5);
    extend(u, v_max);
    extend(-0.5, v);
    extend(u_max, v);
  }
  CHECK(x_lo < x_hi && y_lo < y_hi) << "no pixel of the image has a ray";
  const double step = options.coarse_step;
  const int nx = static_cast<int>(std::ceil((x_hi - x_lo) / step));
  const int ny = static_cast<int>(std::ceil((y_hi - y_lo) / step));

  const Eigen::Vector3d origin = world_from_camera.translation;
  const Eigen::Matrix3d world_from_camera_r =
      world_from_camera.rotation.toRotationMatrix();
  auto ray = [&](double x, double y) {
    return (world_from_camera_r * Eigen::Vector3d(x, y, 1.0)).normalized();
  };
  auto in_image = [&](double x, double y) {
    if (x * x + y * y >= fold * fold) return false;
    const auto uv = camera.Project(Eigen::Vector3d(x, y, 1.0));
    return uv && uv->x() >= -0.5 && uv->x() <= u_max && uv->y() >= -0.5 &&
           uv->y() <= v_max;
  };
  const int threads =
      options.num_threads > 0
          ? options.num_threads
          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  // Pass 1: the grid's corner rays.
  std::vector<CornerHit> corners(static_cast<size_t>(nx + 1) * (ny + 1));
  ParallelFor(ny + 1, threads, [&](int j) {
    for (int i = 0; i <= nx; ++i) {
      const auto hit =
          Intersect(scene, origin, ray(x_lo + i * step, y_lo + j * step), 1e-9,
                    options.max_range_m);
      CornerHit& c = corners[static_cast<size_t>(j) * (nx + 1) + i];
      c.valid = hit.has_value();
      if (hit) c.hit = *hit;
    }
  });

  // Pass 2: each cell's sub-rays, one coarse row per task.
  struct RowOut {
    std::vector<Eigen::Vector3f> points;
    std::vector<std::array<uint8_t, 3>> rgb;
    int cells = 0, capped = 0, max_n = 0;
    int64_t rays = 0;
  };
  std::vector<RowOut> rows(ny);
  const double s = options.max_spacing_m;
  ParallelFor(ny, threads, [&](int j) {
    RowOut& out = rows[j];
    std::mt19937_64 rng(SplitMix64(options.seed ^ SplitMix64(j)));
    std::normal_distribution<double> noise(0.0, 1.0);
    for (int i = 0; i < nx; ++i) {
      const double x0 = x_lo + i * step, y0 = y_lo + j * step;
      const CornerHit* c[4] = {
          &corners[static_cast<size_t>(j) * (nx + 1) + i],
          &corners[static_cast<size_t>(j) * (nx + 1) + i + 1],
          &corners[static_cast<size_t>(j + 1) * (nx + 1) + i],
          &corners[static_cast<size_t>(j + 1) * (nx + 1) + i + 1]};
      // Subdivision: the range-and-incidence estimate from every corner
      // that hit, and the measured footprint where all four meet one
      // primitive.
      double fallback = 0.0;
      int hits = 0;
      for (int k = 0; k < 4; ++k) {
        if (!c[k]->valid) continue;
        ++hits;
        const double cosine =
            std::max(options.min_incidence_cosine,
                     std::abs(c[k]->hit.normal_in_world.dot(
                         (c[k]->hit.point_in_world - origin).normalized())));
        fallback = std::max(fallback, c[k]->hit.t * step / (s * cosine));
      }
      if (hits == 0) continue;
      double need_u = fallback, need_v = fallback;
      const bool one_primitive = hits == 4 &&
                                 SamePrimitive(c[0]->hit, c[1]->hit) &&
                                 SamePrimitive(c[0]->hit, c[2]->hit) &&
                                 SamePrimitive(c[0]->hit, c[3]->hit);
      if (one_primitive) {
        const auto& p00 = c[0]->hit.point_in_world;
        const auto& p10 = c[1]->hit.point_in_world;
        const auto& p01 = c[2]->hit.point_in_world;
        const auto& p11 = c[3]->hit.point_in_world;
        const double chord_u =
            std::max((p10 - p00).norm(), (p11 - p01).norm()) / s;
        const double chord_v =
            std::max((p01 - p00).norm(), (p11 - p10).norm()) / s;
        // One flat face (a rectangle, a box's face, a cylinder's cap): all
        // four normals agree.
        bool flat = c[0]->hit.kind != PrimitiveKind::kSphere;
        for (int k = 1; k < 4 && flat; ++k) {
          flat = c[k]->hit.normal_in_world.dot(c[0]->hit.normal_in_world) >
                 1.0 - 1e-9;
        }
        if (flat) {
          // The corners' footprint is exact.
          need_u = chord_u;
          need_v = chord_v;
        } else {
          // Curved, or folded over an edge: never below either estimate.
          need_u = std::max(chord_u, fallback);
          need_v = std::max(chord_v, fallback);
        }
      }
      const int cap = options.max_subdivision;
      const int nu = std::clamp(static_cast<int>(std::ceil(need_u)), 1, cap);
      const int nv = std::clamp(static_cast<int>(std::ceil(need_v)), 1, cap);
      bool any = false;
      for (int b = 0; b < nv; ++b) {
        const double y = y0 + (b + 0.5) * step / nv;
        for (int a = 0; a < nu; ++a) {
          const double x = x0 + (a + 0.5) * step / nu;
          if (!in_image(x, y)) continue;
          any = true;
          ++out.rays;
          const auto hit =
              Intersect(scene, origin, ray(x, y), 1e-9, options.max_range_m);
          if (!hit) continue;
          const Eigen::Vector3d rgb = AlbedoAt(scene, *hit);
          double z = 0.0;
          if (options.noise_sigma_m > 0) {
            do {
              z = noise(rng);
            } while (std::abs(z) > options.noise_truncation_sigmas);
          }
          const double offset = options.noise_sigma_m * z;
          const Eigen::Vector3d p_in_world =
              hit->point_in_world + offset * hit->normal_in_world;
          out.points.push_back((ref_from_world * p_in_world).cast<float>());
          out.rgb.push_back(
              {ToByte(rgb.x()), ToByte(rgb.y()), ToByte(rgb.z())});
        }
      }
      if (any) {
        ++out.cells;
        if (std::ceil(need_u) > cap || std::ceil(need_v) > cap) ++out.capped;
        out.max_n = std::max(out.max_n, std::max(nu, nv));
      }
    }
  });

  ReferenceCloud cloud;
  size_t total = 0;
  for (const RowOut& r : rows) total += r.points.size();
  cloud.points_in_ref.reserve(total);
  cloud.rgb.reserve(total);
  ReferenceCloudStats st;
  for (RowOut& r : rows) {
    cloud.points_in_ref.insert(cloud.points_in_ref.end(), r.points.begin(),
                               r.points.end());
    cloud.rgb.insert(cloud.rgb.end(), r.rgb.begin(), r.rgb.end());
    st.coarse_cells += r.cells;
    st.capped_cells += r.capped;
    st.rays += r.rays;
    st.max_subdivision = std::max<double>(st.max_subdivision, r.max_n);
    r = RowOut();
  }
  st.points = static_cast<int64_t>(total);
  if (stats != nullptr) *stats = st;
  return cloud;
}

// The reference cloud's file is a PLY of a fixed layout written and read
// by calib/cloud/point_cloud_io.h (the project's one PLY implementation); this
// layer only insists on that layout, so that a reference file with other
// properties or another encoding is refused with the property named.
std::string SerializePly(const ReferenceCloud& cloud) {
  CHECK_EQ(cloud.points_in_ref.size(), cloud.rgb.size());
  PointCloud c;
  c.xyz = cloud.points_in_ref;
  c.rgb = cloud.rgb;
  c.rgb_declared = true;
  PlyWriteOptions options;
  options.comments = {
      "mmcal reference cloud: metres, frame ref (docs/dataset-format.md)"};
  return EncodePly(c, options);
}

ReferenceCloud ParsePly(const std::string& bytes, const std::string& file) {
  const PlyHeader header = ParsePlyHeader(bytes, file);
  if (header.format != "binary_little_endian") {
    throw InputError(file, "format", "'format binary_little_endian 1.0'",
                     "'format " + header.format + " " + header.version + "'");
  }
  if (header.elements.size() != 1 || header.elements[0].name != "vertex") {
    std::string got;
    for (const PlyElement& e : header.elements) got += " '" + e.name + "'";
    throw InputError(file, "element", "one element 'vertex' (element vertex N)",
                     got.empty() ? "no element" : "elements" + got);
  }
  static const char* kNames[6] = {"x", "y", "z", "red", "green", "blue"};
  const std::vector<PlyProperty>& props = header.elements[0].properties;
  for (size_t k = 0; k < std::min<size_t>(props.size(), 6); ++k) {
    const bool is_float = k < 3;
    const std::string& t = props[k].type;
    const bool type_ok =
        !props[k].is_list && (is_float ? (t == "float" || t == "float32")
                                       : (t == "uchar" || t == "uint8"));
    if (!type_ok || props[k].name != kNames[k]) {
      throw InputError(
          file, "element vertex.property[" + std::to_string(k) + "]",
          std::string("'property ") + (is_float ? "float " : "uchar ") +
              kNames[k] + "' (x y z float, then red green blue uchar)",
          "'property " + (props[k].is_list ? "list " : std::string()) + t +
              " " + props[k].name + "'");
    }
  }
  if (props.size() != 6) {
    throw InputError(file, "element vertex",
                     "six properties (x y z float, red green blue uchar)",
                     std::to_string(props.size()));
  }
  PointCloud c = DecodePly(bytes, file);
  ReferenceCloud cloud;
  cloud.points_in_ref = std::move(c.xyz);
  cloud.rgb = std::move(c.rgb);
  return cloud;
}

void WriteReferenceCloud(const std::string& path, const ReferenceCloud& cloud) {
  WriteFileAtomically(path, SerializePly(cloud));
}

ReferenceCloud ReadReferenceCloud(const std::string& path) {
  return ParsePly(ReadFileBytes(path), path);
}

std::optional<SurfacePoint> NearestSurfacePoint(
    const Scene& scene, const Eigen::Vector3d& p_in_world,
    double max_distance_m) {
  std::optional<SurfacePoint> best;
  auto consider = [&](const Eigen::Vector3d& q, int material,
                      PrimitiveKind kind, size_t index) {
    const double d = (q - p_in_world).norm();
    if (d > max_distance_m || (best && d >= best->distance_m)) return;
    best = SurfacePoint{q,    Eigen::Vector3d::Zero(), d, material,
                        kind, static_cast<int>(index)};
  };
  for (size_t i = 0; i < scene.rectangles.size(); ++i) {
    consider(ClosestOnRectangle(scene.rectangles[i], p_in_world),
             scene.rectangles[i].material, PrimitiveKind::kRectangle, i);
  }
  for (size_t i = 0; i < scene.boxes.size(); ++i) {
    consider(ClosestOnBox(scene.boxes[i], p_in_world), scene.boxes[i].material,
             PrimitiveKind::kBox, i);
  }
  for (size_t i = 0; i < scene.spheres.size(); ++i) {
    consider(ClosestOnSphere(scene.spheres[i], p_in_world),
             scene.spheres[i].material, PrimitiveKind::kSphere, i);
  }
  for (size_t i = 0; i < scene.cylinders.size(); ++i) {
    consider(ClosestOnCylinder(scene.cylinders[i], p_in_world),
             scene.cylinders[i].material, PrimitiveKind::kCylinder, i);
  }
  if (best) {
    Hit hit;
    hit.point_in_world = best->point_in_world;
    hit.material = best->material;
    hit.kind = best->kind;
    hit.index = best->index;
    best->rgb = AlbedoAt(scene, hit);
  }
  return best;
}

std::optional<Eigen::Vector3d> TrueColourAt(const Scene& scene,
                                            const Eigen::Vector3d& p_in_world,
                                            double max_distance_m) {
  const auto s = NearestSurfacePoint(scene, p_in_world, max_distance_m);
  if (!s) return std::nullopt;
  return s->rgb;
}

}  // namespace mmcal
