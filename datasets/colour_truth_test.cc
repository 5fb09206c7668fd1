// JudgeColours on a wall with a box in front of it, seen by a camera at
// the world origin looking along +x: with the true calibration every
// coloured point is right; with left_from_cloud turned by kTurnRad the
// points near the box's silhouette take the other surface's pixel, and
// paper mode (no distortion) on a distorting lens misplaces the points far
// from the image centre.
#include "datasets/colour_truth.h"

#include <cmath>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "calib/lidar/lidar_model.h"

namespace mmcal {
namespace {

constexpr double kTurnRad = 2.0 * M_PI / 180;  // a wrong extrinsic
constexpr double kMaxWrongShareWhenTrue = 0.0;
constexpr double kMinWrongShareWhenTurned = 0.02;

Scene WallAndBox() {
  Scene s;
  s.materials.push_back(Material{});
  Rectangle wall;  // x = 3, facing -x
  wall.centre_in_world = Eigen::Vector3d(3, 0, 0);
  wall.u_axis = Eigen::Vector3d::UnitZ();
  wall.v_axis = Eigen::Vector3d::UnitY();
  wall.half_u_m = 3;
  wall.half_v_m = 3;
  s.rectangles.push_back(wall);
  Box box;
  box.world_from_box.translation = Eigen::Vector3d(1.5, 0, 0);
  box.half_extents_m = Eigen::Vector3d(0.1, 0.2, 0.2);
  s.boxes.push_back(box);
  return s;
}

// The camera: left at the world origin, z along world +x (x right = world
// -y, y down = world -z); the cloud frame is the world.
DatasetTruth Truth(const CameraIntrinsics& camera) {
  DatasetTruth t;
  t.rig.stereo.left = camera;
  Eigen::Matrix3d left_from_world;
  left_from_world << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  t.rig.left_from_cloud.rotation = Eigen::Quaterniond(left_from_world);
  t.world_from_cloud = Rigid3d();
  return t;
}

CameraIntrinsics Camera(double k1) {
  CameraIntrinsics c;
  c.width = 640;
  c.height = 480;
  c.params = {500, 500, 319.5, 239.5, k1, 0, 0, 0, 0};
  return c;
}

// What the camera sees: the visible surface points of a pixel grid.
std::vector<Eigen::Vector3d> VisiblePoints(const Scene& scene,
                                           const DatasetTruth& truth) {
  std::vector<Eigen::Vector3d> points;
  const CameraIntrinsics& c = truth.rig.stereo.left;
  const Rigid3d world_from_left = truth.WorldFromLeft();
  for (int v = 0; v < c.height; v += 8) {
    for (int u = 0; u < c.width; u += 8) {
      const auto xy = c.Unproject(Eigen::Vector2d(u, v));
      if (!xy) continue;
      const Eigen::Vector3d ray =
          world_from_left.rotation *
          Eigen::Vector3d(xy->x(), xy->y(), 1).normalized();
      const auto hit = Intersect(scene, world_from_left.translation, ray);
      if (hit) points.push_back(hit->point_in_world);
    }
  }
  return points;
}

double WrongShare(const Scene& scene, const DatasetTruth& truth,
                  const CameraIntrinsics& camera, const Rigid3d& estimate,
                  bool paper_mode) {
  const std::vector<Eigen::Vector3d> points = VisiblePoints(scene, truth);
  ColourTruthOptions o;
  o.paper_mode = paper_mode;
  const ColourTruthSummary s =
      JudgeColours(scene, truth, camera, estimate, points,
                   std::vector<bool>(points.size(), true), o);
  // Points whose pixel leaves the lens's range are not judged; with the
  // true calibration every point is.
  if (estimate.rotation.isApprox(truth.rig.left_from_cloud.rotation) &&
      !paper_mode) {
    EXPECT_EQ(s.unknown, 0);
    EXPECT_EQ(s.judged, static_cast<int64_t>(points.size()));
  }
  return s.WrongShare();
}

TEST(JudgeColours, TrueCalibrationColoursEveryPointRight) {
  const Scene scene = WallAndBox();
  for (const double k1 : {0.0, -0.2}) {
    const DatasetTruth truth = Truth(Camera(k1));
    EXPECT_LE(
        WrongShare(scene, truth, Camera(k1), truth.rig.left_from_cloud, false),
        kMaxWrongShareWhenTrue)
        << "k1 " << k1;
  }
}

TEST(JudgeColours, WrongExtrinsicOrLensColoursPointsWrong) {
  const Scene scene = WallAndBox();
  const DatasetTruth truth = Truth(Camera(-0.2));
  Rigid3d turned = truth.rig.left_from_cloud;
  turned.rotation = Eigen::Quaterniond(
                        Eigen::AngleAxisd(kTurnRad, Eigen::Vector3d::UnitY())) *
                    turned.rotation;
  EXPECT_GE(WrongShare(scene, truth, Camera(-0.2), turned, false),
            kMinWrongShareWhenTurned);
  // Paper mode ignores the lens: points far from the centre are misplaced.
  EXPECT_GE(
      WrongShare(scene, truth, Camera(-0.2), truth.rig.left_from_cloud, true),
      kMinWrongShareWhenTurned);
}

// A cloud displaced as a whole (5 cm along the wall) and coloured through
// an extrinsic that undoes the displacement: every colour comes from the
// point's own surface point. Judged against where each return truly hit,
// every point is right; against the nearest surface to the displaced
// point, the old reference, most are called wrong.
TEST(JudgeColours, DisplacedCloudWithMatchingExtrinsicIsRightAtItsTrueHits) {
  constexpr double kShiftM = 0.05;
  constexpr double kMinWrongShareOfNearestSurface = 0.5;
  const Scene scene = WallAndBox();
  const DatasetTruth truth = Truth(Camera(-0.2));
  const std::vector<Eigen::Vector3d> hits = VisiblePoints(scene, truth);
  const Eigen::Vector3d shift(0, kShiftM, 0);
  std::vector<Eigen::Vector3d> displaced;
  std::vector<std::optional<Eigen::Vector3d>> truly_hit;
  for (const Eigen::Vector3d& p : hits) {
    displaced.push_back(p + shift);
    truly_hit.push_back(p);
  }
  const Rigid3d estimate =
      truth.rig.left_from_cloud *
      Rigid3d(Eigen::Quaterniond::Identity(), -shift);  // undoes the shift
  const std::vector<bool> coloured(hits.size(), true);
  const ColourTruthOptions o;
  const ColourTruthSummary at_true_hits = JudgeColours(
      scene, truth, Camera(-0.2), estimate, displaced, coloured, o, &truly_hit);
  EXPECT_EQ(at_true_hits.judged, static_cast<int64_t>(hits.size()));
  EXPECT_EQ(at_true_hits.wrong, 0);
  const ColourTruthSummary nearest = JudgeColours(
      scene, truth, Camera(-0.2), estimate, displaced, coloured, o);
  EXPECT_GE(nearest.WrongShare(), kMinWrongShareOfNearestSurface);
}

// TrueReturnHit: with the cloud origin 0.5 m in front of the world's
// (identity mount), a beam meets the wall x = 3 m at 2.5 m / cos along its
// direction.
TEST(JudgeColours, TrueReturnPointIsTheBeamsFirstHit) {
  constexpr double kExactM = 1e-12;
  const Scene scene = WallAndBox();
  DatasetTruth truth = Truth(Camera(0));
  truth.rig.servo_from_lidar = Rigid3d();
  truth.world_from_cloud.translation = Eigen::Vector3d(0.5, 0, 0);
  for (const double alpha : {0.3, -0.4}) {
    const Eigen::Vector3d d =
        CloudFromLidar(0.0, Rigid3d()).rotation * BeamDirectionInLidar(alpha);
    ASSERT_GT(d.x(), 0.5) << "a beam towards the wall, alpha " << alpha;
    const std::optional<Hit> hit = TrueReturnHit(scene, truth, alpha, 0.0);
    ASSERT_TRUE(hit.has_value()) << alpha;
    const Eigen::Vector3d expected =
        truth.world_from_cloud.translation + (2.5 / d.x()) * d;
    EXPECT_LT((hit->point_in_world - expected).norm(), kExactM) << alpha;
  }
}

}  // namespace
}  // namespace mmcal
