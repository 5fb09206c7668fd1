// The reference cloud of the synthetic lab: what the paper's photogrammetric
// survey gives, simulated. Dense coloured points on the surfaces the rig's
// left camera sees, expressed in a `ref` frame of their own, which differs
// from the lidar `cloud` frame by a known transform of a few cm and degrees
// (ref_from_cloud, recorded in truth.yaml), with Gaussian noise along the
// surface normal and each point's true colour (AlbedoAt). The evaluation
// compares the calibrated, coloured lidar cloud with it.
//
// Generation casts rays from the camera centre over the image's field of
// view in two passes. A coarse grid of cells in normalised image
// coordinates (x/z, y/z) is cast first; each cell is then split into
// nu x nv sub-rays so that neighbouring hits lie at most max_spacing_m apart
// on the surface (from the distances between the hits of the cell's four
// corners when they meet one flat face, else the larger of that and an
// estimate from the range and the angle of incidence), capped at
// max_subdivision a side (grazing surfaces far
// away are then sampled more coarsely). The point spacing therefore adapts
// to the distance: every surface gets <= max_spacing_m whatever its range,
// and no surface is sampled much finer than it needs. Rays run over the
// coarse rows on several threads; each row draws its noise from its own
// generator seeded by (seed, row), so the bytes do not depend on the thread
// count.
//
// On disk the cloud is a binary little-endian PLY: `x y z` float32 (metres,
// ref frame) and `red green blue` uchar per vertex, readable by
// CloudCompare, MeshLab, Open3D and PCL (docs/dataset-format.md, "Reference
// cloud"). TrueColourAt answers the true colour at any surface point for the
// evaluation of a coloured cloud.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"
#include "datasets/scene.h"

namespace mmcal {

struct ReferenceCloudOptions {
  // Largest spacing between neighbouring points on a surface, metres.
  double max_spacing_m = 0.002;
  // Gaussian noise along the surface normal, metres (0: none), truncated
  // at noise_truncation_sigmas (redrawn beyond), so that no point lies
  // farther than that many sigma off its surface.
  double noise_sigma_m = 0.001;
  double noise_truncation_sigmas = 4.0;
  // Coarse grid step in normalised image coordinates (~radians near the
  // centre); each cell is subdivided to reach max_spacing_m.
  double coarse_step = 0.01;
  // Cap on the sub-rays per coarse cell side.
  int max_subdivision = 64;
  // Where the corners of a cell meet different surfaces, the incidence is
  // taken as at least this cosine for the subdivision estimate (so an edge
  // cell of a grazing surface is not split max_subdivision^2 times).
  double min_incidence_cosine = 0.25;
  // Hits farther than this from the camera are dropped, metres.
  double max_range_m = 20.0;
  uint64_t seed = 1;    // noise generator seed
  int num_threads = 0;  // 0: std::thread::hardware_concurrency()
  // True when every field is in range; else false and *why names the field.
  bool Check(std::string* why) const;
};

struct ReferenceCloud {
  std::vector<Eigen::Vector3f> points_in_ref;  // metres, `ref` frame
  std::vector<std::array<uint8_t, 3>> rgb;     // true albedo * 255, rounded
  size_t size() const { return points_in_ref.size(); }
};

// What the generation did (not written to any file).
struct ReferenceCloudStats {
  int coarse_cells = 0;        // cells with at least one ray in the image
  int capped_cells = 0;        // cells whose subdivision hit the cap
  int64_t rays = 0;            // sub-rays cast
  int64_t points = 0;          // hits kept
  double max_subdivision = 0;  // largest nu or nv used
};

// The reference cloud of `scene` seen from a camera at world_from_camera
// (its centre is the rays' origin; its intrinsics and image size bound the
// field of view: a ray is cast when the true lens projects it inside the
// image), expressed in `ref` by ref_from_world. CHECK-fails on invalid
// options or a camera without an image size.
ReferenceCloud SimulateReferenceCloud(const Scene& scene,
                                      const CameraIntrinsics& camera,
                                      const Rigid3d& world_from_camera,
                                      const Rigid3d& ref_from_world,
                                      const ReferenceCloudOptions& options,
                                      ReferenceCloudStats* stats = nullptr);

// The PLY file's bytes: header ("format binary_little_endian 1.0", one
// `element vertex N` with float x, y, z and uchar red, green, blue), then
// 15 bytes a point. CHECK-fails when the colour and point counts differ.
std::string SerializePly(const ReferenceCloud& cloud);

// Parses a PLY in exactly that layout (calib/cloud/point_cloud_io.h parses it,
// the project's one PLY implementation; this layer checks the layout);
// `file` names it in errors. Throws InputError (file, field, expected) for
// a missing or bad magic, a format other than binary_little_endian 1.0, an
// element other than `vertex`, properties other than x y z float then red
// green blue uchar, a bad vertex count, a missing end_header, data shorter
// or longer than the count says, or a non-finite coordinate.
ReferenceCloud ParsePly(const std::string& bytes, const std::string& file);

// Writes atomically (WriteFileAtomically) / reads and parses a PLY file.
void WriteReferenceCloud(const std::string& path, const ReferenceCloud& cloud);
ReferenceCloud ReadReferenceCloud(const std::string& path);

// The point of the scene's surfaces nearest to a point, with its true
// colour: for evaluating a coloured cloud against the truth.
struct SurfacePoint {
  Eigen::Vector3d point_in_world;  // on the surface
  Eigen::Vector3d rgb;             // AlbedoAt there, each in [0, 1]
  double distance_m = 0.0;         // from the query point
  int material = 0;
  PrimitiveKind kind = PrimitiveKind::kRectangle;
  int index = 0;  // into the scene's vector of that kind
};

// The nearest surface point of any primitive (closest point on a rectangle,
// sphere, box or capped cylinder, inside or out); nullopt when the scene
// has no primitive within max_distance_m.
std::optional<SurfacePoint> NearestSurfacePoint(
    const Scene& scene, const Eigen::Vector3d& p_in_world,
    double max_distance_m = 0.01);

// NearestSurfacePoint(...)->rgb: the true colour of the surface at (or
// within max_distance_m of) p_in_world, rgb in [0, 1].
std::optional<Eigen::Vector3d> TrueColourAt(const Scene& scene,
                                            const Eigen::Vector3d& p_in_world,
                                            double max_distance_m = 0.01);

}  // namespace mmcal
