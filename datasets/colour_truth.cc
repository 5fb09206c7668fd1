#include "datasets/colour_truth.h"

#include <atomic>
#include <cmath>
#include <sstream>

#include <glog/logging.h>

#include "calib/core/parallel.h"
#include "calib/lidar/lidar_model.h"
#include "datasets/reference_cloud.h"

namespace mmcal {

bool ColourTruthOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(max_surface_distance_m > 0) || !(max_point_to_surface_m > 0)) {
    s << "max_surface_distance_m and max_point_to_surface_m must be > 0";
  } else if (num_threads < 0) {
    s << "num_threads must be >= 0";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

std::optional<Hit> TrueReturnHit(const Scene& scene, const DatasetTruth& truth,
                                 double alpha_rad, double beta_rad) {
  const Rigid3d world_from_lidar =
      truth.world_from_cloud *
      CloudFromLidar(beta_rad, truth.rig.servo_from_lidar);
  return Intersect(scene, world_from_lidar.translation,
                   world_from_lidar.rotation * BeamDirectionInLidar(alpha_rad));
}

std::vector<std::optional<Eigen::Vector3d>> TrueReturnPoints(
    const Scene& scene, const DatasetTruth& truth,
    const std::vector<CloudPoint>& returns, const std::vector<bool>* wanted,
    int num_threads) {
  if (wanted != nullptr) CHECK_EQ(wanted->size(), returns.size());
  std::vector<std::optional<Eigen::Vector3d>> points(returns.size());
  ParallelChunks(
      static_cast<int64_t>(returns.size()), ResolveThreadCount(num_threads),
      [&](int64_t begin, int64_t end) {
        for (int64_t i = begin; i < end; ++i) {
          if (wanted != nullptr && !(*wanted)[i]) continue;
          const CloudPoint& r = returns[i];
          if (const std::optional<Hit> hit =
                  TrueReturnHit(scene, truth, r.alpha_rad, r.beta_rad)) {
            points[i] = hit->point_in_world;
          }
        }
      });
  return points;
}

ColourTruthSummary JudgeColours(
    const Scene& scene, const DatasetTruth& truth,
    const CameraIntrinsics& estimated_left,
    const Rigid3d& estimated_left_from_cloud,
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<bool>& coloured, const ColourTruthOptions& options,
    const std::vector<std::optional<Eigen::Vector3d>>* true_points_in_world) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_EQ(points.size(), coloured.size());
  if (true_points_in_world != nullptr) {
    CHECK_EQ(true_points_in_world->size(), points.size());
  }
  const CameraIntrinsics& true_left = truth.rig.stereo.left;
  const double fold = FoldRadius(true_left);
  const Rigid3d world_from_left = truth.WorldFromLeft();
  const int n = static_cast<int>(points.size());
  constexpr int kBlock = 4096;
  std::atomic<int64_t> judged{0}, wrong{0}, unknown{0};
  ParallelFor(
      (n + kBlock - 1) / kBlock, ResolveThreadCount(options.num_threads),
      [&](int block) {
        int64_t j = 0, w = 0, u = 0;
        const int end = std::min(n, (block + 1) * kBlock);
        for (int i = block * kBlock; i < end; ++i) {
          if (!coloured[i]) continue;
          const Eigen::Vector3d p_in_left =
              estimated_left_from_cloud * points[i];
          std::optional<Eigen::Vector2d> uv;
          if (options.paper_mode) {
            if (p_in_left.z() > 0) {
              const double* k = estimated_left.params.data();
              uv = Eigen::Vector2d(k[0] * p_in_left.x() / p_in_left.z() + k[2],
                                   k[1] * p_in_left.y() / p_in_left.z() + k[3]);
            }
          } else {
            uv = estimated_left.Project(p_in_left);
          }
          std::optional<Eigen::Vector3d> own;
          if (true_points_in_world != nullptr) {
            own = (*true_points_in_world)[i];
          } else if (const std::optional<SurfacePoint> nearest =
                         NearestSurfacePoint(scene,
                                             truth.world_from_cloud * points[i],
                                             options.max_point_to_surface_m)) {
            own = nearest->point_in_world;
          }
          if (!uv || !own) {
            ++u;
            continue;
          }
          const Eigen::Vector2d pixel(std::round(uv->x()), std::round(uv->y()));
          const std::optional<Eigen::Vector2d> xy =
              true_left.Unproject(pixel, fold);
          if (!xy) {
            ++u;
            continue;
          }
          const Eigen::Vector3d ray_in_world =
              world_from_left.rotation *
              Eigen::Vector3d(xy->x(), xy->y(), 1.0).normalized();
          const std::optional<Hit> hit =
              Intersect(scene, world_from_left.translation, ray_in_world);
          ++j;
          if (!hit || (hit->point_in_world - *own).norm() >
                          options.max_surface_distance_m) {
            ++w;
          }
        }
        judged += j;
        wrong += w;
        unknown += u;
      });
  ColourTruthSummary s;
  s.judged = judged;
  s.wrong = wrong;
  s.unknown = unknown;
  return s;
}

}  // namespace mmcal
