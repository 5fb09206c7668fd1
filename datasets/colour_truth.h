// Whether each point of a coloured cloud of a synthetic dataset took its
// colour from its own surface (docs/evaluation.md, "Colour error": the
// share of wrongly coloured points). The scene is known, so no colour
// comparison is needed (the rendered image is shaded, the scene's albedo is
// not): a point coloured from pixel (u, v) of the left image is right when the
// TRUE camera's ray through (u, v) first meets the scene within
// max_surface_distance_m of the point's own surface point (the nearest scene
// surface to the point, placed in the world by the true world_from_cloud). A
// point coloured through a wrong extrinsic, a wrong lens model or past an
// occluder meets another surface, or the same one far away.
//
// The pixel is found as the colouriser finds it, with the ESTIMATED camera
// and left_from_cloud (paper mode: pinhole, no distortion), rounded to the
// nearest pixel centre. Frames: cloud, left (estimated and true), world.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"
#include "calib/lidar/lidar_cloud.h"
#include "datasets/scene.h"
#include "datasets/truth.h"

namespace mmcal {

struct ColourTruthOptions {
  double max_surface_distance_m = 0.02;  // right within this of its surface
  double max_point_to_surface_m = 0.05;  // farther points: not judged
  bool paper_mode = false;  // the pixel without distortion (paper mode)
  int num_threads = 2;
  bool Check(std::string* why) const;
};

struct ColourTruthSummary {
  int64_t judged = 0;   // coloured points with a surface within reach
  int64_t wrong = 0;    // coloured from another surface (or far along)
  int64_t unknown = 0;  // coloured points left unjudged
  double WrongShare() const {
    return judged > 0 ? static_cast<double>(wrong) / judged : 0.0;
  }
};

// The first scene surface the true beam of a lidar return meets (world
// frame): beam angle alpha_rad, servo angle beta_rad, the scanner under the
// true mount (truth.rig.servo_from_lidar). nullopt when it meets nothing.
std::optional<Hit> TrueReturnHit(const Scene& scene, const DatasetTruth& truth,
                                 double alpha_rad, double beta_rad);

// TrueReturnHit's point of each return (world frame; nullopt where it meets
// nothing), on `num_threads` threads; where `wanted` is given, only of the
// returns it marks (the others nullopt).
std::vector<std::optional<Eigen::Vector3d>> TrueReturnPoints(
    const Scene& scene, const DatasetTruth& truth,
    const std::vector<CloudPoint>& returns, const std::vector<bool>* wanted,
    int num_threads);

// `coloured[i]` says whether point i was coloured (flag 0 of the
// colouriser); the others are skipped. With `true_points_in_world` (one per
// point, TrueReturnPoints of its return; nullopt: not judged), a point's own
// surface point is where its return truly hit, not the nearest surface to
// the point: a cloud whose geometry is wrong as a whole (the axis offset
// ignored, paper mode) but whose colours come from the right surfaces is
// judged right, as a user of its colours would.
ColourTruthSummary JudgeColours(
    const Scene& scene, const DatasetTruth& truth,
    const CameraIntrinsics& estimated_left,
    const Rigid3d& estimated_left_from_cloud,
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<bool>& coloured, const ColourTruthOptions& options,
    const std::vector<std::optional<Eigen::Vector3d>>* true_points_in_world =
        nullptr);

}  // namespace mmcal
