// How good is a (coloured) lidar cloud: its distances to a reference
// cloud after registration, its surface density, its colour error against
// the truth, and a picture of the errors (docs/evaluation.md).
//
// Frames: the cloud is in `cloud` (the lidar's 3D frame, metres), the
// reference in `ref`; ref_from_cloud maps the first into the second (found
// by point-to-plane ICP, calib/cloud/registration.h, from an initial guess).
//
// The reference is prepared once (EvaluationReference): a KD-tree over
// all its points, and its voxel-downsampled copy (one centroid per
// voxel_m = 1 cm cube, noise averaged) with a plane at each centroid (PCA
// over its 12 nearest centroids, ~2 cm around), which serves both the ICP
// and the point-to-plane distance. Per point p of the cloud (moved into
// ref), against the reference:
// - nearest-neighbour distance: |p - q| for the nearest reference point q
//   (unsigned; CloudCompare's "C2C"), against the full reference;
// - point-to-plane distance: n . (p - c) for the plane (unit normal n,
//   centroid c) of the nearest voxel centroid t's neighbourhood, n turned
//   towards the sensor (sensor_in_cloud moved into ref), so a positive
//   distance is a point in front of the surface (a short range) and the
//   mean is the range bias. Normals from a ~2 cm patch are good to ~1 deg
//   on a 1 mm-noise survey; fitted to the few nearest points of a 2 mm
//   survey they would tilt by ~15 deg and shrink every distance by ~3 %
//   (cos 15 deg). The plane goes through the patch's centroid, not through
//   t: the nearest t is preferentially one whose own noise leans towards
//   p (calib/cloud/registration.h). On a surface of radius R the plane is off
//   by about the patch's sagitta (r^2 / (4 R) for a patch of radius r: ~3 mm on
//   a 20 mm ball, nothing on walls).
// Points whose nearest reference point is farther than max_distance_m are
// outliers (no reference surface there, or gross errors): counted and
// reported as outlier_share, not in the statistics. Each distance gets
// RMSE = sqrt(mean d^2), MAE = mean |d|, mean (the bias; = MAE for the
// unsigned distance), STD = sqrt(mean (d - mean)^2) and the 50/90/99 %
// percentiles and maximum of |d| (nearest rank: the value at position
// ceil(p n) of the sorted |d|).
//
// Surface density, points per m^2, of the cloud itself (its own frame, no
// reference needed), at a seeded sample of density_samples points of a
// region: for each sampled point, the tangent plane is the PCA plane of the
// cloud points within density_normal_radius_m; the density there is the
// number of cloud points whose projection onto that plane lies within
// density_radius_m of the point's and whose distance from the plane is at
// most density_half_thickness_m (the lidar's range noise makes the surface
// a slab), divided by pi density_radius_m^2. The region's density is the
// median over the samples (the 10th and 90th percentiles beside it; points
// at edges see half a disc, hence the median). Regions: the whole cloud,
// and the points within near_sensor_radius_m of sensor_in_cloud (the
// paper's "surfaces within 1 m of the lidar").
//
// Colour (when the cloud has colours and a truth callback is given): for
// each evaluated point, truth(p_in_ref) is the colour a perfect colouriser
// would give it (each channel in [0, 1]; nullopt: unknown there, the point
// is not compared). The point's colour error is the mean over R, G, B of
// |rgb - 255 truth| in 8-bit levels; colour MAE is its mean over the
// compared points, and a point is wrongly coloured when its error exceeds
// wrong_colour_threshold * 255 (default 0.10: 25.5 levels, far above
// sensor noise and bilinear blur, well below the contrast between
// surfaces).
//
// Units: a reference in millimetres against a cloud in metres would
// register to nonsense, so a scale check comes first: the robust extent
// (diagonal of the 1-99 % percentile box of a sample) and the median
// nearest-neighbour spacing of both clouds; a ratio beyond
// max_extent_ratio or max_spacing_ratio is reported with the likely unit
// (x1000: millimetres, x100: centimetres, x39.4: inches, x3.28: feet).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/cloud/registration.h"
#include "calib/core/kdtree.h"
#include "calib/core/rigid.h"

namespace mmcal {

// The true colour at a point of the reference frame, channels in [0, 1];
// nullopt where it is unknown. Called from several threads at once (unless
// num_threads == 1): it must be safe for that.
using TruthColourFn =
    std::function<std::optional<Eigen::Vector3d>(const Eigen::Vector3d&)>;

struct ScaleCheckOptions {
  // Largest accepted ratio (either way) of the two clouds' robust extents.
  double max_extent_ratio = 10.0;
  // Largest accepted ratio (either way) of their median point spacings.
  double max_spacing_ratio = 100.0;
  int samples = 2000;  // points of each cloud used
  bool Check(std::string* why) const;
};

struct ScaleCheck {
  bool ok = true;
  double cloud_extent_m = 0.0, reference_extent_m = 0.0;
  double cloud_spacing_m = 0.0, reference_spacing_m = 0.0;
  double extent_ratio = 1.0;   // reference / cloud
  double spacing_ratio = 1.0;  // reference / cloud
  std::string message;         // the finding, when !ok
};

// Compares the two clouds' extents and spacings (trees over each cloud's
// points, any frames). An empty cloud fails with a message.
ScaleCheck CompareCloudScales(const KdTree3d& cloud, const KdTree3d& reference,
                              const ScaleCheckOptions& options,
                              uint64_t seed = 1);
// Throws InputError(reference_file, "units", ...) with check.message when
// !check.ok.
void RequireSameScale(const ScaleCheck& check,
                      const std::string& reference_file);

// The reference cloud prepared for registration and evaluation (see
// above). Builds its trees over the points in Z-order (SpatialOrder).
class EvaluationReference {
 public:
  // voxel_m: the downsampling of the ICP / plane copy (0: none, the full
  // points); normal_neighbours: the k of its planes.
  explicit EvaluationReference(const PointCloud& reference,
                               double voxel_m = 0.01,
                               int normal_neighbours = 12);
  const KdTree3d& points() const { return full_; }   // every point
  RegistrationTarget* planes() { return &planes_; }  // the voxel copy
  double voxel_m() const { return voxel_m_; }
  int size() const { return full_.size(); }

 private:
  double voxel_m_;
  KdTree3d full_;
  RegistrationTarget planes_;
};

struct CloudEvaluationOptions {
  // Points farther than this from the nearest reference point are
  // outliers, metres.
  double max_distance_m = 0.10;
  // Where the sensor is, cloud frame: orients the normals (sign of the
  // point-to-plane distance) and centres the near-sensor density region.
  Eigen::Vector3d sensor_in_cloud = Eigen::Vector3d::Zero();
  double density_radius_m = 0.025;         // the counting disc's radius
  double density_normal_radius_m = 0.08;   // neighbourhood of the tangent plane
  double density_half_thickness_m = 0.05;  // slab half-thickness
  int density_samples = 5000;              // sampled points per region
  double near_sensor_radius_m = 1.0;       // the near-sensor region
  // Colour error beyond this share of full scale (mean |dR|,|dG|,|dB| over
  // 255) makes a point wrongly coloured.
  double wrong_colour_threshold = 0.10;
  ScaleCheckOptions scale;
  // RegisterAndEvaluate's EvaluationReference voxel, metres (0: none).
  double reference_voxel_m = 0.01;
  uint64_t seed = 1;    // the density samples
  int num_threads = 0;  // 0: all cores
  bool Check(std::string* why) const;
};

struct DistanceStats {
  int64_t count = 0;
  double rmse_m = 0.0, mae_m = 0.0, mean_m = 0.0, std_m = 0.0;
  double p50_m = 0.0, p90_m = 0.0, p99_m = 0.0, max_m = 0.0;  // of |d|
};
// The statistics of a set of distances (definitions above); count 0 and
// zeros for none.
DistanceStats ComputeDistanceStats(const std::vector<double>& distances_m);

struct SurfaceDensity {
  int64_t region_points = 0;  // cloud points in the region
  int samples = 0;            // of them, measured
  double median_points_per_m2 = 0.0;
  double p10_points_per_m2 = 0.0, p90_points_per_m2 = 0.0;
  bool valid() const { return samples > 0; }
};
// The density (definition above) at a seeded sample of `region` (indices
// into tree.points()).
SurfaceDensity ComputeSurfaceDensity(const KdTree3d& tree,
                                     const std::vector<int>& region,
                                     const CloudEvaluationOptions& options);

struct ColourStats {
  int64_t compared = 0;      // points with a colour and a known truth
  int64_t no_truth = 0;      // evaluated points whose truth was unknown
  double mae_levels = 0.0;   // mean colour error, 8-bit levels
  double p90_levels = 0.0;   // its 90th percentile
  int64_t wrong = 0;         // points beyond the threshold
  double wrong_share = 0.0;  // wrong / compared
  double threshold_levels = 0.0;
};

// Wall-clock and process CPU time (all threads) of a stage, seconds. On a
// busy machine the wall time grows with the other load; the CPU time
// barely does.
struct StageTime {
  double wall_s = 0.0;
  double cpu_s = 0.0;
};
struct EvaluationTimings {
  StageTime reference;  // EvaluationReference: sorting, voxels, trees
  StageTime cloud_tree, scale_check, registration;
  StageTime distances;  // with the planes computed on first use
  StageTime density, colour;
  StageTime total;
};

struct CloudEvaluation {
  bool usable = false;  // scale ok, registration converged, points evaluated
  std::string message;  // why not, or notes
  ScaleCheck scale;
  std::optional<IcpSummary> registration;  // when RegisterAndEvaluate ran ICP
  Rigid3d ref_from_cloud;                  // the transform evaluated
  int64_t points = 0;                      // in the cloud
  int64_t included = 0;        // of them, in the include mask (all without one)
  int64_t evaluated = 0;       // included and within max_distance_m
  int64_t outliers = 0;        // included and beyond max_distance_m
  double outlier_share = 0.0;  // outliers / included
  DistanceStats nearest_neighbour, point_to_plane;
  SurfaceDensity density_all, density_near_sensor;
  std::optional<ColourStats> colour;
  // Per cloud point: the distances (NaN for points not included; outliers
  // keep theirs).
  std::vector<float> nn_distance_m, plane_distance_m;
  EvaluationTimings timings;
};

// Distances, statistics, density and colour of `cloud` for a given
// ref_from_cloud. include (optional, one entry a point, nonzero = use):
// e.g. only the coloured points. density_tree (optional): a tree over the
// included points in cloud frame, built here when null. CHECK-fails on
// invalid options or an include mask of the wrong size.
CloudEvaluation EvaluateCloud(const PointCloud& cloud,
                              EvaluationReference* reference,
                              const Rigid3d& ref_from_cloud,
                              const CloudEvaluationOptions& options,
                              const TruthColourFn& truth = nullptr,
                              const std::vector<uint8_t>* include = nullptr,
                              const KdTree3d* density_tree = nullptr);

// The whole evaluation: the EvaluationReference, the included points'
// tree, the scale check (stops there when it fails: usable false, the
// message says why), ICP of the included points from
// initial_ref_from_cloud to the reference's voxel copy, then EvaluateCloud
// at the result. Timings of every stage in the result.
CloudEvaluation RegisterAndEvaluate(
    const PointCloud& cloud, const PointCloud& reference,
    const Rigid3d& initial_ref_from_cloud, const IcpOptions& icp_options,
    const CloudEvaluationOptions& options, const TruthColourFn& truth = nullptr,
    const std::vector<uint8_t>* include = nullptr);

// The same against a reference prepared once (with voxel_m ==
// options.reference_voxel_m), for a caller that evaluates several clouds
// against one reference (the chain: the calibrated and the paper-mode
// clouds). The reference's planes are computed on first use and kept; each
// depends on its point's neighbourhood only, so the figures are those of a
// fresh reference. timings.reference is zero.
CloudEvaluation RegisterAndEvaluate(
    const PointCloud& cloud, EvaluationReference* reference,
    const Rigid3d& initial_ref_from_cloud, const IcpOptions& icp_options,
    const CloudEvaluationOptions& options, const TruthColourFn& truth = nullptr,
    const std::vector<uint8_t>* include = nullptr);

struct ErrorImageOptions {
  double max_error_m = 0.05;  // top of the colour scale (beyond: saturated)
  bool signed_error = false;  // diverging scale over [-max, max] (blue-red)
  int point_radius_px = 1;    // each point a (2r+1)^2 square, z-buffered
  bool colour_bar = true;     // a legend strip on the right, labelled in mm
  cv::Vec3b background = cv::Vec3b(255, 255, 255);  // BGR
  cv::Vec3b no_error = cv::Vec3b(160, 160, 160);    // points with NaN error
  bool Check(std::string* why) const;
};
// The points (cloud frame) seen by `camera` at camera_from_cloud, coloured
// by error_m (one value a point, metres, NaN: no value) with a viridis
// scale (or blue-white-red when signed), the nearest point winning each
// pixel; CV_8UC3 BGR of the camera's size (plus the legend strip).
// Projection with the camera's distortion.
cv::Mat RenderErrorImage(const std::vector<Eigen::Vector3f>& points_in_cloud,
                         const std::vector<float>& error_m,
                         const CameraIntrinsics& camera,
                         const Rigid3d& camera_from_cloud,
                         const ErrorImageOptions& options = {});
// PNG-encodes and writes atomically; InputError when it cannot.
void WritePngImage(const std::string& path, const cv::Mat& image);
// The PNG bytes WritePngImage writes (`path` names the file in the error).
std::string EncodePngImage(const std::string& path, const cv::Mat& image);

}  // namespace mmcal
