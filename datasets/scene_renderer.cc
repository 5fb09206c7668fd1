// Ray-traces the synthetic lab's camera images (scene_renderer.h): bands of
// 16 rows shared out among threads, the true lens's rays interpolated
// between pixel corners, Lambertian shading with shadow rays, and the two
// culls (camera rays per tile, shadow rays per cell of a grid across the
// light) that make a 1280 x 720 image of a ~30-primitive room take about a
// second of one core.
#include "datasets/scene_renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include <Eigen/Geometry>
#include <glog/logging.h>

#include "calib/core/parallel.h"
#include "calib/core/stats.h"
#include "datasets/camera_realism.h"
#include "datasets/lens_rays.h"

namespace mmcal {
namespace {

// Side of a tile (and height of a band), pixels.
constexpr int kTilePx = 16;
// A shadow ray starts this far off the surface along its normal, metres.
constexpr double kShadowOffsetM = 1e-6;
// Safety margins of the culls, far above the rounding of their tests:
// bounding spheres are enlarged by kBoundMarginM, ray cones by
// kConeMarginRad.
constexpr double kBoundMarginM = 1e-6;
constexpr double kConeMarginRad = 1e-6;
// The shadow grid has at most this many cells along each side.
constexpr int kShadowGridCells = 128;

// k with k * k = samples, or 0 when samples is not such a square.
int SamplesPerSide(int samples) {
  for (int k = 1; k * k <= samples; ++k) {
    if (k * k == samples) return k;
  }
  return 0;
}

// A sphere containing a primitive (world frame, metres).
struct Bound {
  Eigen::Vector3d centre_in_world;
  double radius_m;
};

Bound BoundOf(const Rectangle& r) {
  return {r.centre_in_world,
          std::hypot(r.half_u_m, r.half_v_m) + kBoundMarginM};
}
Bound BoundOf(const Box& b) {
  return {b.world_from_box.translation,
          b.half_extents_m.norm() + kBoundMarginM};
}
Bound BoundOf(const Sphere& s) {
  return {s.centre_in_world, s.radius_m + kBoundMarginM};
}
Bound BoundOf(const Cylinder& c) {
  return {c.base_in_world + 0.5 * c.height_m * c.axis,
          std::hypot(c.radius_m, 0.5 * c.height_m) + kBoundMarginM};
}

// One primitive of the scene and its bound, in Intersect's order.
struct Primitive {
  PrimitiveKind kind;
  int index;
  Bound bound;
};

std::vector<Primitive> Primitives(const Scene& scene, bool rectangles) {
  std::vector<Primitive> out;
  if (rectangles) {
    for (size_t i = 0; i < scene.rectangles.size(); ++i) {
      out.push_back({PrimitiveKind::kRectangle, static_cast<int>(i),
                     BoundOf(scene.rectangles[i])});
    }
  }
  for (size_t i = 0; i < scene.boxes.size(); ++i) {
    out.push_back(
        {PrimitiveKind::kBox, static_cast<int>(i), BoundOf(scene.boxes[i])});
  }
  for (size_t i = 0; i < scene.spheres.size(); ++i) {
    out.push_back({PrimitiveKind::kSphere, static_cast<int>(i),
                   BoundOf(scene.spheres[i])});
  }
  for (size_t i = 0; i < scene.cylinders.size(); ++i) {
    out.push_back({PrimitiveKind::kCylinder, static_cast<int>(i),
                   BoundOf(scene.cylinders[i])});
  }
  return out;
}

// The primitives keep[] points to (in order, so kinds keep Intersect's
// order), without the materials: Intersect does not read them and the
// shading looks a hit's material up in the full scene. A ray's nearest hit
// in it is the same as in the full scene as long as the dropped primitives
// are ones the ray misses (only Hit::index differs).
Scene SubScene(const Scene& scene, const std::vector<const Primitive*>& keep) {
  Scene out;
  for (const Primitive* p : keep) {
    switch (p->kind) {
      case PrimitiveKind::kRectangle:
        out.rectangles.push_back(scene.rectangles[p->index]);
        break;
      case PrimitiveKind::kBox:
        out.boxes.push_back(scene.boxes[p->index]);
        break;
      case PrimitiveKind::kSphere:
        out.spheres.push_back(scene.spheres[p->index]);
        break;
      case PrimitiveKind::kCylinder:
        out.cylinders.push_back(scene.cylinders[p->index]);
        break;
    }
  }
  return out;
}

// The shadow rays' cull. Every shadow ray runs along the light direction l,
// so the ray from a point p can only meet a primitive whose bound's disk,
// projected along l onto a plane across it, covers p's projection. The
// plane is cut into a grid of square cells, each with the (deduplicated)
// sub-scene of the primitives whose disk meets the cell.
class ShadowCaster {
 public:
  ShadowCaster(const Scene& scene, const Eigen::Vector3d& light_in_world,
               bool rectangles)
      : light_(light_in_world) {
    // An orthonormal basis (e1, e2) of the plane across the light.
    const Eigen::Vector3d seed = std::abs(light_.x()) < 0.9
                                     ? Eigen::Vector3d::UnitX()
                                     : Eigen::Vector3d::UnitY();
    e1_ = light_.cross(seed).normalized();
    e2_ = light_.cross(e1_);
    const std::vector<Primitive> primitives = Primitives(scene, rectangles);
    if (primitives.empty()) return;
    double max1 = -kInf, max2 = -kInf;
    min1_ = min2_ = kInf;
    for (const Primitive& p : primitives) {
      const double c1 = e1_.dot(p.bound.centre_in_world);
      const double c2 = e2_.dot(p.bound.centre_in_world);
      min1_ = std::min(min1_, c1 - p.bound.radius_m);
      min2_ = std::min(min2_, c2 - p.bound.radius_m);
      max1 = std::max(max1, c1 + p.bound.radius_m);
      max2 = std::max(max2, c2 + p.bound.radius_m);
    }
    cell_m_ = std::max(max1 - min1_, max2 - min2_) / kShadowGridCells;
    n1_ = std::clamp(static_cast<int>(std::ceil((max1 - min1_) / cell_m_)), 1,
                     kShadowGridCells);
    n2_ = std::clamp(static_cast<int>(std::ceil((max2 - min2_) / cell_m_)), 1,
                     kShadowGridCells);
    std::vector<std::vector<int>> lists(static_cast<size_t>(n1_) * n2_);
    for (size_t k = 0; k < primitives.size(); ++k) {
      const Bound& b = primitives[k].bound;
      const double c1 = e1_.dot(b.centre_in_world);
      const double c2 = e2_.dot(b.centre_in_world);
      const int i_lo = CellOf(c1 - b.radius_m, min1_, n1_);
      const int i_hi = CellOf(c1 + b.radius_m, min1_, n1_);
      const int j_lo = CellOf(c2 - b.radius_m, min2_, n2_);
      const int j_hi = CellOf(c2 + b.radius_m, min2_, n2_);
      for (int i = i_lo; i <= i_hi; ++i) {
        for (int j = j_lo; j <= j_hi; ++j) {
          // The disk meets the cell when its centre is within the radius of
          // the cell's nearest point.
          const double lo1 = min1_ + i * cell_m_, lo2 = min2_ + j * cell_m_;
          const double d1 = c1 - std::clamp(c1, lo1, lo1 + cell_m_);
          const double d2 = c2 - std::clamp(c2, lo2, lo2 + cell_m_);
          if (d1 * d1 + d2 * d2 <= b.radius_m * b.radius_m) {
            lists[static_cast<size_t>(i) * n2_ + j].push_back(k);
          }
        }
      }
    }
    std::map<std::vector<int>, int> scene_of_list;
    cell_scene_.assign(lists.size(), -1);
    for (size_t c = 0; c < lists.size(); ++c) {
      if (lists[c].empty()) continue;
      auto [it, added] =
          scene_of_list.emplace(lists[c], static_cast<int>(scenes_.size()));
      if (added) {
        std::vector<const Primitive*> keep;
        for (int k : lists[c]) keep.push_back(&primitives[k]);
        scenes_.push_back(SubScene(scene, keep));
      }
      cell_scene_[c] = it->second;
    }
  }

  // Whether the ray from p_in_world towards the light meets a primitive.
  bool Blocked(const Eigen::Vector3d& p_in_world) const {
    if (scenes_.empty()) return false;
    const double c1 = e1_.dot(p_in_world) - min1_;
    const double c2 = e2_.dot(p_in_world) - min2_;
    // Outside the grid no disk covers the point (also for NaN).
    if (!(c1 >= 0 && c2 >= 0 && c1 < n1_ * cell_m_ && c2 < n2_ * cell_m_)) {
      return false;
    }
    const int i = std::min(static_cast<int>(c1 / cell_m_), n1_ - 1);
    const int j = std::min(static_cast<int>(c2 / cell_m_), n2_ - 1);
    const int s = cell_scene_[static_cast<size_t>(i) * n2_ + j];
    return s >= 0 && Intersect(scenes_[s], p_in_world, light_).has_value();
  }

 private:
  // The cell along one axis of the plane coordinate x, clamped to the grid.
  int CellOf(double x, double min, int n) const {
    return std::clamp(static_cast<int>(std::floor((x - min) / cell_m_)), 0,
                      n - 1);
  }

  Eigen::Vector3d light_, e1_, e2_;
  double min1_ = 0.0, min2_ = 0.0, cell_m_ = 1.0;
  int n1_ = 0, n2_ = 0;
  std::vector<int> cell_scene_;  // cell i * n2_ + j -> scenes_, -1: none
  std::vector<Scene> scenes_;
};

// Renders bands of kTilePx rows into the image.
class Renderer {
 public:
  Renderer(const Scene& scene, const CameraIntrinsics& camera,
           const Rigid3d& cam_from_world, const SceneRenderOptions& options)
      : scene_(scene),
        options_(options),
        lens_(camera),
        width_(camera.width),
        height_(camera.height),
        k_(SamplesPerSide(options.samples_per_pixel)),
        light_(options.light_direction_in_world.normalized()),
        primitives_(Primitives(scene, true)) {
    const Rigid3d world_from_cam = Inverse(cam_from_world);
    world_from_cam_r_ = world_from_cam.rotation.toRotationMatrix();
    origin_in_world_ = world_from_cam.translation;
    if (options.shadows) {
      shadows_.emplace(scene, light_, options.rectangles_cast_shadows);
    }
  }

  int NumBands() const { return (height_ + kTilePx - 1) / kTilePx; }

  // Renders rows [16 band, 16 band + 16) of the ideal image: each pixel's
  // mean colour as linear grey levels (BGR), and what the realism needs of
  // its centre ray.
  void RenderBand(int band, IdealImage* ideal) const {
    const int v0 = band * kTilePx;
    const int v1 = std::min(v0 + kTilePx, height_);  // rows [v0, v1)
    const int stride = width_ + 1;
    // Corner rows v0 .. v1.
    std::vector<Eigen::Vector2d> corners(static_cast<size_t>(v1 - v0 + 1) *
                                         stride);
    for (int i = v0; i <= v1; ++i) {
      lens_.CornerRow(i, &corners[static_cast<size_t>(i - v0) * stride]);
    }
    const CameraRealism& realism = options_.realism;
    for (int u0 = 0; u0 < width_; u0 += kTilePx) {
      const int u1 = std::min(u0 + kTilePx, width_);
      const std::optional<Scene> culled =
          TileScene(corners.data(), stride, u0, u1, v1 - v0);
      const Scene& tile_scene = culled ? *culled : scene_;
      for (int v = v0; v < v1; ++v) {
        const Eigen::Vector2d* top =
            &corners[static_cast<size_t>(v - v0) * stride];
        const Eigen::Vector2d* bottom = top + stride;
        for (int u = u0; u < u1; ++u) {
          const size_t p = static_cast<size_t>(v) * width_ + u;
          double depth_m = 0.0;
          const Eigen::Vector3d rgb =
              ShadePixel(tile_scene, top, bottom, u, v,
                         realism.NeedsDepth() ? &depth_m : nullptr);
          for (int ch = 0; ch < 3; ++ch) {  // B, G, R
            ideal->level[3 * p + ch] = 255.0 * rgb(2 - ch);
          }
          if (realism.NeedsDepth()) {
            ideal->depth_m[p] = static_cast<float>(depth_m);
          }
          if (realism.NeedsRayAngles()) {
            ideal->ray_tan2[p] = static_cast<float>(
                lens_.Sample(top, bottom, u, v, 0.5, 0.5).squaredNorm());
          }
        }
      }
    }
  }

  // Every effect off: rows [16 band, 16 band + 16) with the noise of
  // before, 8 bits, row by row from each row's own generator.
  void QuantiseBand(int band, const IdealImage& ideal, cv::Mat* image) const {
    const int v0 = band * kTilePx;
    const int v1 = std::min(v0 + kTilePx, height_);
    for (int v = v0; v < v1; ++v) {
      std::mt19937_64 rng(
          SplitMix64(SplitMix64(options_.seed) ^ static_cast<uint64_t>(v)));
      std::normal_distribution<double> unit_noise(0.0, 1.0);
      uint8_t* row = image->ptr<uint8_t>(v);
      const double* level = &ideal.level[static_cast<size_t>(v) * width_ * 3];
      for (int i = 0; i < 3 * width_; ++i) {
        double noisy = level[i];
        if (options_.noise_sigma > 0.0) {
          noisy += options_.noise_sigma * unit_noise(rng);
        }
        row[i] = static_cast<uint8_t>(
            std::clamp(std::lround(noisy), long{0}, long{255}));
      }
    }
  }

 private:
  // The scene culled to the primitives the camera rays of pixels [u0, u1) x
  // band rows can hit, or nullopt (use the whole scene) when one of their
  // corners has no ray. Every sample ray of a pixel lies in the convex cone
  // of its corners' rays (it is a convex combination of them in the image
  // plane z = 1), hence in the circular cone about the corners' mean
  // direction that holds all the corners; a ray in that cone (half-angle
  // theta about a) can only meet a sphere seen from the camera at angle beta
  // from a with angular radius alpha when beta <= theta + alpha.
  std::optional<Scene> TileScene(const Eigen::Vector2d* corners, int stride,
                                 int u0, int u1, int rows) const {
    std::vector<Eigen::Vector3d> dirs;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i = 0; i <= rows; ++i) {
      for (int j = u0; j <= u1; ++j) {
        const Eigen::Vector2d& r = corners[static_cast<size_t>(i) * stride + j];
        if (!LensRays::Valid(r)) return std::nullopt;
        dirs.push_back(Eigen::Vector3d(r.x(), r.y(), 1.0).normalized());
        sum += dirs.back();
      }
    }
    const Eigen::Vector3d axis_in_cam = sum.normalized();
    double min_cos = 1.0;
    for (const Eigen::Vector3d& d : dirs) {
      min_cos = std::min(min_cos, axis_in_cam.dot(d));
    }
    const double theta = std::acos(std::clamp(min_cos, -1.0, 1.0));
    const Eigen::Vector3d axis_in_world = world_from_cam_r_ * axis_in_cam;
    std::vector<const Primitive*> keep;
    for (const Primitive& p : primitives_) {
      const Eigen::Vector3d to_centre =
          p.bound.centre_in_world - origin_in_world_;
      const double distance = to_centre.norm();
      if (distance <= p.bound.radius_m) {
        keep.push_back(&p);
        continue;
      }
      const double beta = std::acos(
          std::clamp(axis_in_world.dot(to_centre) / distance, -1.0, 1.0));
      const double alpha = std::asin(p.bound.radius_m / distance);
      if (beta <= theta + alpha + kConeMarginRad) keep.push_back(&p);
    }
    return SubScene(scene_, keep);
  }

  // The pixel's mean colour; with depth_m, also the mean camera z of its
  // samples' hits (+inf when none hits).
  Eigen::Vector3d ShadePixel(const Scene& tile_scene,
                             const Eigen::Vector2d* top,
                             const Eigen::Vector2d* bottom, int u, int v,
                             double* depth_m = nullptr) const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double depth_sum = 0.0;
    int hits = 0;
    const double step = 1.0 / k_;
    for (int si = 0; si < k_; ++si) {
      const double b = (si + 0.5) * step;
      for (int sj = 0; sj < k_; ++sj) {
        const double c = (sj + 0.5) * step;
        const Eigen::Vector2d ray = lens_.Sample(top, bottom, u, v, c, b);
        if (!LensRays::Valid(ray)) continue;  // beyond the fold: black
        const Eigen::Vector3d dir_in_world =
            world_from_cam_r_ *
            Eigen::Vector3d(ray.x(), ray.y(), 1.0).normalized();
        double hit_z_m = 0.0;
        sum += ShadeRay(tile_scene, dir_in_world, depth_m ? &hit_z_m : nullptr);
        if (depth_m && hit_z_m > 0.0) {
          depth_sum += hit_z_m;
          ++hits;
        }
      }
    }
    if (depth_m) {
      *depth_m =
          hits > 0 ? depth_sum / hits : std::numeric_limits<double>::infinity();
    }
    return sum / (k_ * k_);
  }

  // The colour a ray brings back; with hit_z_m, the camera z of its hit
  // (left at 0 when it hits nothing).
  Eigen::Vector3d ShadeRay(const Scene& tile_scene,
                           const Eigen::Vector3d& dir_in_world,
                           double* hit_z_m = nullptr) const {
    const std::optional<Hit> hit =
        Intersect(tile_scene, origin_in_world_, dir_in_world);
    if (!hit) return Eigen::Vector3d::Zero();
    if (hit_z_m) {
      *hit_z_m =
          world_from_cam_r_.col(2).dot(hit->point_in_world - origin_in_world_);
    }
    // The hit's material indexes scene_.materials (SubScene keeps it).
    const Eigen::Vector3d albedo = AlbedoAt(scene_, *hit);
    const double cos_light = hit->normal_in_world.dot(light_);
    double light = options_.ambient;
    if (cos_light > 0.0 &&
        !(shadows_ &&
          shadows_->Blocked(hit->point_in_world +
                            kShadowOffsetM * hit->normal_in_world))) {
      light += options_.light_intensity * cos_light;
    }
    return light * albedo;
  }

  const Scene& scene_;
  const SceneRenderOptions& options_;
  const LensRays lens_;
  const int width_, height_;
  const int k_;                  // samples per pixel side
  const Eigen::Vector3d light_;  // unit, towards the light, world frame
  const std::vector<Primitive> primitives_;
  Eigen::Matrix3d world_from_cam_r_;
  Eigen::Vector3d origin_in_world_;  // the camera's centre
  std::optional<ShadowCaster> shadows_;
};

}  // namespace

bool SceneRenderOptions::Check(std::string* why) const {
  std::ostringstream s;
  const int k = SamplesPerSide(samples_per_pixel);
  if (k < 2 || k > 16) {
    s << "samples_per_pixel must be k * k with k in [2, 16], got "
      << samples_per_pixel;
  } else if (!InClosedRange(ambient, 0, 1)) {
    s << "ambient must be in [0, 1], got " << ambient;
  } else if (!light_direction_in_world.allFinite() ||
             !(light_direction_in_world.norm() > 1e-12)) {
    s << "light_direction_in_world must be a finite non-zero vector";
  } else if (!InClosedRange(light_intensity, 0, 1)) {
    s << "light_intensity must be in [0, 1], got " << light_intensity;
  } else if (!InClosedRange(noise_sigma, 0, 100)) {
    s << "noise_sigma must be in [0, 100] grey levels, got " << noise_sigma;
  } else if (num_threads < 0) {
    s << "num_threads must be >= 0 (0: all cores), got " << num_threads;
  } else if (std::string sub; !realism.Check(&sub)) {
    s << "realism: " << sub;
  }
  if (why) *why = s.str();
  return s.str().empty();
}

cv::Mat RenderSceneImage(const Scene& scene, const CameraIntrinsics& camera,
                         const Rigid3d& cam_from_world,
                         const SceneRenderOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const Renderer renderer(scene, camera, cam_from_world, options);  // checks
  const int threads = ResolveThreadCount(options.num_threads);
  const size_t pixels = static_cast<size_t>(camera.width) * camera.height;
  IdealImage ideal;
  ideal.width = camera.width;
  ideal.height = camera.height;
  ideal.channels = 3;
  ideal.level.resize(3 * pixels);
  if (options.realism.NeedsDepth()) ideal.depth_m.resize(pixels);
  if (options.realism.NeedsRayAngles()) ideal.ray_tan2.resize(pixels);
  const int bands = renderer.NumBands();
  ParallelFor(bands, threads,
              [&](int band) { renderer.RenderBand(band, &ideal); });
  if (options.realism.Active()) {
    return FinishImage(ideal, camera, options.realism, options.noise_sigma,
                       options.seed, threads);
  }
  cv::Mat image(camera.height, camera.width, CV_8UC3);
  ParallelFor(bands, threads,
              [&](int band) { renderer.QuantiseBand(band, ideal, &image); });
  return image;
}

}  // namespace mmcal
