// Colorizer against known truth. The scene (datasets/scene.h, world = cloud
// frame): a textured wall 3 m ahead of the lidar and a box 1.5 m in front
// of it. The left camera sits to the side of and above the lidar (as on
// the rig), so the lidar sees wall points that the box hides from the
// camera. The
// image is rendered here, one ray per pixel centre through the TRUE lens
// (CameraIntrinsics::Unproject), coloured by a smooth known function of the
// 3D hit point (no shading, no noise), so a correctly projected and
// bilinearly sampled point recovers the colour function at itself to about
// a grey level. The cloud is a grid of lidar rays 12 x 6 mrad apart (4.6 x
// 2.3 px at f = 380 px, the pixel spacing of the real Hokuyo sweep seen by
// the D1000) hitting the same scene. Occlusion truth: the segment from the
// camera centre to the point meets a surface (Intersect).
#include "calib/cloud/colorizer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "calib/camera/camera_model.h"
#include "calib/core/eigen_solvers.h"
#include "calib/core/rigid.h"
#include "datasets/scene.h"

namespace mmcal {
namespace {

// A correctly coloured point: every channel within this of the colour
// function at the point (bilinear error of the texture + 2 roundings).
constexpr int kColourTolerance = 3;
// A point is "wrongly coloured" when its blue channel is this far off
// (wall blue is in [160, 240], box blue in [20, 60]).
constexpr int kWrongColourLevels = 50;
// Share of the truly occluded points that may be coloured (seen through a
// hole of the splat) with the default options.
constexpr double kMaxSeenThroughShare = 0.002;
// Share of the coloured points that may carry the other surface's colour:
// points on a silhouette whose bilinear neighbours straddle it.
constexpr double kMaxWrongColourShare = 0.002;
// Share of the truly visible in-view points that may be flagged occluded:
// the conservative band of r px beside each silhouette of a nearer surface
// (here about 1 % of the wall).
constexpr double kMaxFalseOcclusionShare = 0.02;
// Monte Carlo sigma vs propagated sigma, relative (20000 samples: the
// sampling error of a standard deviation is 0.5 %).
constexpr double kSigmaRelativeTolerance = 0.03;
// Points within this of the kept-region bounds are not compared with the
// double-precision truth (the colouriser projects in float).
constexpr double kBoundAmbiguityPx = 1e-3;

CameraIntrinsics TestCamera() {
  CameraIntrinsics c;
  c.width = 640;
  c.height = 360;
  // The rig's lens (configs/rig_paper.yaml) at half the resolution.
  c.params = {380.0, 378.0, 322.5, 178.3, -0.25, 0.05, 0.0008, -0.0011, 0.0};
  return c;
}

// p_in_left = left_from_cloud * p_in_cloud: left z = cloud x, left x =
// -cloud y, left y = -cloud z, turned by a small mounting rotation, the
// camera centre at centre_in_cloud.
Rigid3d TestLeftFromCloud(const Eigen::Vector3d& centre_in_cloud) {
  Eigen::Matrix3d nominal;
  nominal << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(0.01, Eigen::Vector3d(0.3, -0.5, 0.8).normalized())
          .toRotationMatrix() *
      nominal;
  return Rigid3d(Eigen::Quaterniond(r), -r * centre_in_cloud);
}

enum Surface { kNone = -1, kWall = 0, kBox = 1 };

Scene TestScene(double box_yaw_rad) {
  Scene s;
  s.materials.push_back(Material{});
  Rectangle wall;  // x = 3, facing -x
  wall.centre_in_world = Eigen::Vector3d(3.0, 0.0, 0.0);
  wall.u_axis = Eigen::Vector3d::UnitZ();
  wall.v_axis = Eigen::Vector3d::UnitY();
  wall.half_u_m = 4.0;
  wall.half_v_m = 6.0;
  s.rectangles.push_back(wall);
  Box box;
  box.world_from_box = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0, 0, box_yaw_rad), Eigen::Vector3d(1.5, 0.1, 0.05));
  box.half_extents_m = Eigen::Vector3d(0.25, 0.3, 0.25);
  s.boxes.push_back(box);
  return s;
}

Surface SurfaceOf(const Hit& hit) {
  return hit.kind == PrimitiveKind::kBox ? kBox : kWall;
}

// The known colour function (RGB, 0-255 as doubles) of a surface point.
Eigen::Vector3d TrueColour(Surface s, const Eigen::Vector3d& p) {
  const double k = 2.0 * M_PI;
  if (s == kBox) {
    return Eigen::Vector3d(128 + 90 * std::sin(k * (p.x() + p.y()) / 0.5),
                           128 + 90 * std::cos(k * p.z() / 0.35),
                           40 + 20 * std::sin(k * (p.y() - p.z()) / 0.4));
  }
  return Eigen::Vector3d(128 + 90 * std::sin(k * p.y() / 0.6),
                         128 + 90 * std::sin(k * p.z() / 0.45),
                         200 + 40 * std::sin(k * (p.y() + p.z()) / 0.8));
}

struct Truth {
  Surface surface = kNone;
  bool behind = false;
  bool in_view = false;    // double-precision lens, kept region [0, w - 1]
  bool ambiguous = false;  // within kBoundAmbiguityPx of a bound
  bool occluded = false;   // the camera's ray meets a surface first
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
};

struct Fixture {
  CameraIntrinsics camera = TestCamera();
  Rigid3d left_from_cloud;
  Scene scene;
  cv::Mat image;                        // BGR
  std::vector<int8_t> pixel_surface;    // per pixel, Surface
  std::vector<Eigen::Vector3d> points;  // cloud frame
  std::vector<Truth> truth;
  int64_t truth_occluded = 0;
  int64_t truth_visible = 0;  // in view, unambiguous, not occluded

  Fixture(const Eigen::Vector3d& camera_centre_in_cloud, double box_yaw_rad)
      : left_from_cloud(TestLeftFromCloud(camera_centre_in_cloud)),
        scene(TestScene(box_yaw_rad)) {
    const Rigid3d cloud_from_left = Inverse(left_from_cloud);
    const Eigen::Vector3d centre = cloud_from_left.translation;
    const Eigen::Matrix3d r_cl = cloud_from_left.rotation.toRotationMatrix();
    image.create(camera.height, camera.width, CV_8UC3);
    pixel_surface.assign(camera.width * camera.height, kNone);
    const double fold = FoldRadius(camera);
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        cv::Vec3b& px = image.at<cv::Vec3b>(v, u);
        px = cv::Vec3b(0, 0, 0);
        const auto ray = camera.Unproject(Eigen::Vector2d(u, v), fold);
        if (!ray) continue;
        const Eigen::Vector3d d =
            r_cl * Eigen::Vector3d(ray->x(), ray->y(), 1.0).normalized();
        const auto hit = Intersect(scene, centre, d);
        if (!hit) continue;
        const Surface s = SurfaceOf(*hit);
        pixel_surface[v * camera.width + u] = s;
        const Eigen::Vector3d rgb = TrueColour(s, hit->point_in_world);
        for (int c = 0; c < 3; ++c)
          px[2 - c] = static_cast<uint8_t>(std::lround(rgb[c]));
      }
    }
    // Lidar rays from the cloud origin, 12 mrad in azimuth, 6 in elevation,
    // wider than the camera's field so some points fall out of view.
    for (double el = -0.65; el <= 0.65; el += 0.006) {
      for (double az = -1.0; az <= 1.0; az += 0.012) {
        const Eigen::Vector3d d(std::cos(el) * std::cos(az),
                                std::cos(el) * std::sin(az), std::sin(el));
        const auto hit = Intersect(scene, Eigen::Vector3d::Zero(), d);
        if (!hit) continue;
        points.push_back(hit->point_in_world);
        truth.push_back(TruthOf(SurfaceOf(*hit), hit->point_in_world));
      }
    }
    for (const Truth& t : truth) {
      if (!t.in_view || t.ambiguous) continue;
      (t.occluded ? truth_occluded : truth_visible)++;
    }
  }

  Truth TruthOf(Surface s, const Eigen::Vector3d& p_in_cloud) const {
    Truth t;
    t.surface = s;
    const Eigen::Vector3d p = left_from_cloud * p_in_cloud;
    if (p.z() <= 0.05) {
      t.behind = true;
      return t;
    }
    double uv[2] = {0.0, 0.0};
    BrownConradyModel::Project(camera.params.data(), p.data(), uv);
    t.uv = Eigen::Vector2d(uv[0], uv[1]);
    const double w1 = camera.width - 1, h1 = camera.height - 1;
    t.in_view = uv[0] >= 0 && uv[0] <= w1 && uv[1] >= 0 && uv[1] <= h1;
    const double margin = std::min({std::abs(uv[0]), std::abs(uv[0] - w1),
                                    std::abs(uv[1]), std::abs(uv[1] - h1)});
    t.ambiguous = margin < kBoundAmbiguityPx;
    const Eigen::Vector3d centre = Inverse(left_from_cloud).translation;
    const double range = (p_in_cloud - centre).norm();
    t.occluded = Intersect(scene, centre, (p_in_cloud - centre) / range, 1e-9,
                           range - 1e-4)
                     .has_value();
    return t;
  }

  // A pixel showing the box within `radius` px (Chebyshev) of uv.
  bool BoxPixelWithin(const Eigen::Vector2d& uv, int radius) const {
    const int u0 = static_cast<int>(std::lround(uv.x()));
    const int v0 = static_cast<int>(std::lround(uv.y()));
    for (int v = std::max(0, v0 - radius);
         v <= std::min(camera.height - 1, v0 + radius); ++v)
      for (int u = std::max(0, u0 - radius);
           u <= std::min(camera.width - 1, u0 + radius); ++u)
        if (pixel_surface[v * camera.width + u] == kBox) return true;
    return false;
  }

  // All four pixels around uv show the point's own surface.
  bool SameSurfaceAround(const Eigen::Vector2d& uv, Surface s) const {
    const int x0 = std::min(static_cast<int>(uv.x()), camera.width - 2);
    const int y0 = std::min(static_cast<int>(uv.y()), camera.height - 2);
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx)
        if (pixel_surface[(y0 + dy) * camera.width + x0 + dx] != s)
          return false;
    return true;
  }
};

// The rig's geometry (configs/rig_paper.yaml): the camera 6 cm to the
// side of (+y) and 10 cm above the lidar. The box is turned by -0.3 rad:
// its -y face, which both see, is more open to the lidar than to the
// camera.
const Fixture& TheFixture() {
  static const Fixture* f =
      new Fixture(Eigen::Vector3d(0.03, 0.06, 0.10), -0.3);
  return *f;
}

// A wide baseline (25 cm to the side, 20 cm up) and the box turned by
// +0.3 rad: the camera sees a large part of the +y face, which the lidar
// grazes at 88 deg and samples only every ~0.5 m.
const Fixture& WideBaselineFixture() {
  static const Fixture* f = new Fixture(Eigen::Vector3d(0.03, 0.25, 0.20), 0.3);
  return *f;
}

int MaxChannelError(const ColouredCloud& out, size_t i,
                    const Eigen::Vector3d& want) {
  int worst = 0;
  for (int c = 0; c < 3; ++c)
    worst = std::max(
        worst, static_cast<int>(std::abs(out.rgb[3 * i + c] - want[c]) + 0.5));
  return worst;
}

bool WronglyColoured(const ColouredCloud& out, size_t i,
                     const Eigen::Vector3d& want) {
  return std::abs(out.rgb[3 * i + 2] - want[2]) > kWrongColourLevels;
}

// Occlusion bookkeeping of one run against the truth.
struct OcclusionScore {
  int64_t seen_through = 0;        // truth occluded, flagged coloured
  int64_t false_occluded = 0;      // truth visible, flagged occluded
  int64_t flagged_occluded = 0;    // among unambiguous in-view points
  int64_t wrong_colour = 0;        // coloured with the other surface's colour
  int64_t flag_disagreements = 0;  // in view vs out of view / behind
  // False occlusions of wall points, and of those the ones with a box
  // pixel within r + 1 px (the rest are box points on the face the camera
  // sees at a grazing angle: their depth changes by more than the
  // tolerance across the window).
  int64_t false_occluded_wall = 0;
  int64_t false_occluded_in_band = 0;
};

OcclusionScore Score(const Fixture& f, const ColouredCloud& out,
                     int radius_px = 3) {
  OcclusionScore s;
  for (size_t i = 0; i < f.points.size(); ++i) {
    const Truth& t = f.truth[i];
    const ColourFlag flag = static_cast<ColourFlag>(out.flag[i]);
    if (t.ambiguous) continue;
    const bool in_view =
        flag == ColourFlag::kColoured || flag == ColourFlag::kOccluded;
    if (in_view != t.in_view) ++s.flag_disagreements;
    if (!t.in_view) continue;
    if (flag == ColourFlag::kOccluded) ++s.flagged_occluded;
    if (t.occluded && flag == ColourFlag::kColoured) ++s.seen_through;
    if (!t.occluded && flag == ColourFlag::kOccluded) {
      ++s.false_occluded;
      if (t.surface == kWall) {
        ++s.false_occluded_wall;
        if (f.BoxPixelWithin(t.uv, radius_px + 1)) ++s.false_occluded_in_band;
      }
    }
    if (flag == ColourFlag::kColoured &&
        WronglyColoured(out, i, TrueColour(t.surface, f.points[i])))
      ++s.wrong_colour;
  }
  return s;
}

TEST(Colorizer, FixtureHasOcclusionAndOutOfViewPoints) {
  const Fixture& f = TheFixture();
  int64_t out_of_view = 0;
  for (const Truth& t : f.truth) out_of_view += !t.in_view;
  std::printf("points %zu: visible %lld, occluded %lld, out of view %lld\n",
              f.points.size(), static_cast<long long>(f.truth_visible),
              static_cast<long long>(f.truth_occluded),
              static_cast<long long>(out_of_view));
  // A fixture without each case would make the tests below vacuous.
  EXPECT_GT(f.truth_occluded, 300);
  EXPECT_GT(f.truth_visible, 10000);
  EXPECT_GT(out_of_view, 1000);
}

TEST(Colorizer, FullModeRecoversColoursAndFlagsOcclusion) {
  const Fixture& f = TheFixture();
  ColorizeSummary summary;
  const ColouredCloud out = ColorizeCloud(
      f.points, f.image, f.camera, f.left_from_cloud, {}, nullptr, &summary);
  ASSERT_EQ(out.size(), f.points.size());
  EXPECT_TRUE(out.sigma_px.empty());
  const OcclusionScore s = Score(f, out);
  std::printf(
      "full: coloured %lld occluded %lld out_of_view %lld; truth occluded "
      "%lld; seen through %lld, false occluded %lld (wall %lld), wrong "
      "colour %lld\n",
      static_cast<long long>(summary.Count(ColourFlag::kColoured)),
      static_cast<long long>(summary.Count(ColourFlag::kOccluded)),
      static_cast<long long>(summary.Count(ColourFlag::kOutOfView)),
      static_cast<long long>(f.truth_occluded),
      static_cast<long long>(s.seen_through),
      static_cast<long long>(s.false_occluded),
      static_cast<long long>(s.false_occluded_wall),
      static_cast<long long>(s.wrong_colour));
  EXPECT_EQ(s.flag_disagreements, 0);
  EXPECT_LE(s.seen_through, kMaxSeenThroughShare * f.truth_occluded);
  EXPECT_LE(s.false_occluded, kMaxFalseOcclusionShare * f.truth_visible);
  // Occluded against the ray-cast truth: every truly occluded point but
  // the seen-through ones is flagged, and the surplus is the band.
  EXPECT_EQ(s.flagged_occluded,
            f.truth_occluded - s.seen_through + s.false_occluded);
  EXPECT_EQ(s.false_occluded_wall, s.false_occluded_in_band);
  EXPECT_LE(s.wrong_colour,
            kMaxWrongColourShare * summary.Count(ColourFlag::kColoured));

  // Colours where the four pixels show the point's own surface.
  int worst = 0;
  int64_t checked = 0;
  for (size_t i = 0; i < f.points.size(); ++i) {
    const Truth& t = f.truth[i];
    if (out.flag[i] != static_cast<uint8_t>(ColourFlag::kColoured)) continue;
    if (!f.SameSurfaceAround(t.uv, t.surface)) continue;
    worst = std::max(
        worst, MaxChannelError(out, i, TrueColour(t.surface, f.points[i])));
    ++checked;
  }
  std::printf("colour: worst channel error %d levels over %lld points\n", worst,
              static_cast<long long>(checked));
  EXPECT_GT(checked, f.truth_visible * 9 / 10);
  EXPECT_LE(worst, kColourTolerance);

  // The summary counts every point once.
  int64_t total = 0;
  for (int k = 0; k < kNumColourFlags; ++k) total += summary.counts[k];
  EXPECT_EQ(total, static_cast<int64_t>(f.points.size()));
  EXPECT_EQ(summary.kept, static_cast<int64_t>(f.points.size()));
  EXPECT_EQ(summary.dropped, 0);
}

// The splat matters: a one-pixel z-buffer lets hidden points be coloured
// through the gaps between the occluder's points (so the test above can
// fail), and a coarser grid works as well as the fine one.
TEST(Colorizer, SplatSizeDecidesWhetherHiddenPointsAreSeenThrough) {
  const Fixture& f = TheFixture();
  ColorizeOptions no_splat;
  no_splat.occlusion_radius_cells = 0;
  const OcclusionScore bare = Score(
      f,
      ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud, no_splat));
  std::printf("radius 0: seen through %lld of %lld\n",
              static_cast<long long>(bare.seen_through),
              static_cast<long long>(f.truth_occluded));
  EXPECT_GT(bare.seen_through, 0.3 * f.truth_occluded);

  ColorizeOptions coarse;
  coarse.depth_cell_px = 2;
  coarse.occlusion_radius_cells = 2;
  // Window: 5 cells of 2 px, up to 5 px beside the point's pixel.
  const OcclusionScore c = Score(
      f, ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud, coarse),
      5);
  std::printf("2-px cells, radius 2: seen through %lld, false occluded %lld\n",
              static_cast<long long>(c.seen_through),
              static_cast<long long>(c.false_occluded));
  EXPECT_LE(c.seen_through, kMaxSeenThroughShare * f.truth_occluded);
  EXPECT_LE(c.false_occluded, 2 * kMaxFalseOcclusionShare * f.truth_visible);
  EXPECT_EQ(c.false_occluded_wall, c.false_occluded_in_band);
}

// A too-large tolerance lets the box hide nothing: the wall is 1.5 m
// behind.
TEST(Colorizer, ToleranceLargerThanTheGapDisablesOcclusion) {
  const Fixture& f = TheFixture();
  ColorizeOptions loose;
  loose.occlusion_abs_tolerance_m = 3.0;
  const OcclusionScore s = Score(
      f, ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud, loose));
  EXPECT_EQ(s.flagged_occluded, 0);
  EXPECT_GT(s.seen_through, 0.9 * f.truth_occluded);
}

// The documented limit of "the points are the occluders": a surface the
// camera sees but the lidar samples too sparsely cannot hide what lies
// behind it. With a 25 cm baseline the camera sees the box's side face
// that the lidar grazes at 88 deg (points ~0.5 m apart on it): wall points
// behind that face are coloured with the face's colour. Every such point
// lies behind that face; none is seen through the well-sampled front face.
TEST(Colorizer, SparselySampledFacesAreTheOnlyHolesOfTheOcclusionTest) {
  const Fixture& f = WideBaselineFixture();
  const ColouredCloud out =
      ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud);
  const Eigen::Vector3d centre = Inverse(f.left_from_cloud).translation;
  const Eigen::Matrix3d box_from_world =
      f.scene.boxes[0].world_from_box.rotation.conjugate().toRotationMatrix();
  int64_t seen_through = 0, behind_side_face = 0;
  for (size_t i = 0; i < f.points.size(); ++i) {
    const Truth& t = f.truth[i];
    if (!t.in_view || t.ambiguous || !t.occluded) continue;
    if (out.flag[i] != static_cast<uint8_t>(ColourFlag::kColoured)) continue;
    ++seen_through;
    const auto hit =
        Intersect(f.scene, centre, (f.points[i] - centre).normalized());
    ASSERT_TRUE(hit.has_value());
    // The +y face of the box (normal +y in the box frame).
    if (hit->kind == PrimitiveKind::kBox &&
        (box_from_world * hit->normal_in_world).y() > 0.99)
      ++behind_side_face;
  }
  std::printf(
      "wide baseline: %lld of %lld occluded points seen through, %lld of "
      "them behind the grazed side face\n",
      static_cast<long long>(seen_through),
      static_cast<long long>(f.truth_occluded),
      static_cast<long long>(behind_side_face));
  EXPECT_EQ(behind_side_face, seen_through);
  // The rest of the occluded points are caught.
  EXPECT_LE(seen_through, 0.1 * f.truth_occluded);
}

TEST(Colorizer, PaperModeDiffersFromFullModeTowardsTheCorners) {
  const Fixture& f = TheFixture();
  ColorizeSummary full_summary, paper_summary;
  const ColouredCloud full =
      ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud, {}, nullptr,
                    &full_summary);
  const ColouredCloud paper =
      ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud,
                    ColorizeOptions::Paper(), nullptr, &paper_summary);
  // Barrel distortion pulls the image in: the pinhole sends the outer
  // points out of the image.
  EXPECT_GT(paper_summary.Count(ColourFlag::kOutOfView),
            full_summary.Count(ColourFlag::kOutOfView) + 1000);
  EXPECT_EQ(paper_summary.Count(ColourFlag::kOccluded), 0);
  // Mean colour error by distance of the true pixel from the principal
  // point, over truly visible points both modes coloured.
  const double diag = std::hypot(f.camera.width / 2.0, f.camera.height / 2.0);
  double err[2][2] = {{0, 0}, {0, 0}};  // [centre/outer][full/paper]
  int count[2] = {0, 0};
  constexpr double kCentreRadius = 0.15, kOuterRadius = 0.7;  // of diag
  for (size_t i = 0; i < f.points.size(); ++i) {
    const Truth& t = f.truth[i];
    if (!t.in_view || t.occluded) continue;
    if (full.flag[i] != 0 || paper.flag[i] != 0) continue;
    const double r =
        (t.uv - Eigen::Vector2d(f.camera.cx(), f.camera.cy())).norm() / diag;
    const int region = r < kCentreRadius ? 0 : (r > kOuterRadius ? 1 : -1);
    if (region < 0) continue;
    const Eigen::Vector3d want = TrueColour(t.surface, f.points[i]);
    err[region][0] += MaxChannelError(full, i, want);
    err[region][1] += MaxChannelError(paper, i, want);
    ++count[region];
  }
  ASSERT_GT(count[0], 100);
  ASSERT_GT(count[1], 100);
  for (int r = 0; r < 2; ++r)
    for (int m = 0; m < 2; ++m) err[r][m] /= count[r];
  std::printf(
      "mean worst-channel error, centre: full %.2f paper %.2f; outer: full "
      "%.2f paper %.2f levels (%d, %d points)\n",
      err[0][0], err[0][1], err[1][0], err[1][1], count[0], count[1]);
  // Centre: distortion is small there, nearest-pixel costs a few levels.
  constexpr double kCentrePaperMaxMean = 6.0;
  // Outer: tens of px of distortion move paper mode across the texture.
  constexpr double kOuterPaperMinMean = 25.0;
  EXPECT_LE(err[0][0], kColourTolerance);
  EXPECT_LE(err[1][0], kColourTolerance);
  EXPECT_LE(err[0][1], kCentrePaperMaxMean);
  EXPECT_GE(err[1][1], kOuterPaperMinMean);
  // Without the occlusion test paper mode colours the hidden wall points
  // with the box's colour.
  const OcclusionScore s = Score(f, paper);
  EXPECT_GT(s.wrong_colour, 0.5 * f.truth_occluded);
}

// The pixel-centre convention at the bounds: u in [0, w - 1] with bilinear
// sampling, [-0.5, w - 0.5) with the nearest pixel. Points are placed on
// the rays of chosen pixels (Unproject), 2 m away.
TEST(Colorizer, KeptRegionFollowsThePixelCentreConvention) {
  const CameraIntrinsics camera = TestCamera();
  const Rigid3d left_from_cloud;  // identity: cloud = left
  const double w = camera.width, h = camera.height;
  cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(10, 20, 30));
  struct Case {
    double u, v;
    ColourFlag full, nearest;
  };
  constexpr double e = 1e-2;  // px, well above float rounding
  const Case cases[] = {
      {0.0 + e, 100, ColourFlag::kColoured, ColourFlag::kColoured},
      {0.0 - e, 100, ColourFlag::kOutOfView, ColourFlag::kColoured},
      {-0.5 + e, 100, ColourFlag::kOutOfView, ColourFlag::kColoured},
      {-0.5 - e, 100, ColourFlag::kOutOfView, ColourFlag::kOutOfView},
      {w - 1 - e, 100, ColourFlag::kColoured, ColourFlag::kColoured},
      {w - 1 + e, 100, ColourFlag::kOutOfView, ColourFlag::kColoured},
      {w - 0.5 - e, 100, ColourFlag::kOutOfView, ColourFlag::kColoured},
      {w - 0.5 + e, 100, ColourFlag::kOutOfView, ColourFlag::kOutOfView},
      {200, 0.0 + e, ColourFlag::kColoured, ColourFlag::kColoured},
      {200, 0.0 - e, ColourFlag::kOutOfView, ColourFlag::kColoured},
      {200, h - 1 - e, ColourFlag::kColoured, ColourFlag::kColoured},
      {200, h - 1 + e, ColourFlag::kOutOfView, ColourFlag::kColoured},
      {200, h - 0.5 + e, ColourFlag::kOutOfView, ColourFlag::kOutOfView},
  };
  for (bool bilinear : {true, false}) {
    std::vector<Eigen::Vector3d> points;
    for (const Case& c : cases) {
      const auto ray = camera.Unproject(Eigen::Vector2d(c.u, c.v));
      ASSERT_TRUE(ray.has_value());
      points.push_back(2.0 * Eigen::Vector3d(ray->x(), ray->y(), 1.0));
    }
    ColorizeOptions o;
    o.bilinear = bilinear;
    o.occlusion_test = false;
    const ColouredCloud out =
        ColorizeCloud(points, image, camera, left_from_cloud, o);
    for (size_t i = 0; i < points.size(); ++i) {
      const ColourFlag want = bilinear ? cases[i].full : cases[i].nearest;
      EXPECT_EQ(static_cast<int>(out.flag[i]), static_cast<int>(want))
          << "u " << cases[i].u << " v " << cases[i].v << " bilinear "
          << bilinear;
      if (want == ColourFlag::kColoured) {
        // BGR (10, 20, 30) in, RGB out.
        EXPECT_EQ(out.rgb[3 * i], 30);
        EXPECT_EQ(out.rgb[3 * i + 1], 20);
        EXPECT_EQ(out.rgb[3 * i + 2], 10);
      }
    }
  }
}

// Bilinear weights and the nearest pixel on a hand-made 4 x 3 image
// (f = 128 px so that pixel coordinates of the test points are exact in
// float where it matters: the bottom-right centre).
TEST(Colorizer, SamplingIsBilinearOrNearestAsAsked) {
  CameraIntrinsics camera;
  camera.width = 4;
  camera.height = 3;
  camera.params = {128, 128, 1.5, 1.0, 0, 0, 0, 0, 0};
  cv::Mat image(3, 4, CV_8UC3);
  for (int v = 0; v < 3; ++v)
    for (int u = 0; u < 4; ++u)
      image.at<cv::Vec3b>(v, u) = cv::Vec3b(10 * u + 100 * v, 7, 200 - 50 * v);
  // Pixel (u, v) at depth 1: (X, Y) = ((u - 1.5) / 128, (v - 1) / 128).
  auto at = [](double u, double v) {
    return Eigen::Vector3d((u - 1.5) / 128, (v - 1.0) / 128, 1.0);
  };
  const std::vector<Eigen::Vector3d> points = {at(0.2, 0.6), at(3.0, 2.0),
                                               at(1.6, 1.4)};
  ColorizeOptions o;
  o.occlusion_test = false;
  const ColouredCloud bi = ColorizeCloud(points, image, camera, Rigid3d(), o);
  ASSERT_EQ(bi.flag, BulkVector<uint8_t>(3, 0));
  // Blue = 10 u + 100 v and red = 200 - 50 v are bilinear themselves.
  EXPECT_EQ(bi.rgb[0], 170);  // 200 - 30
  EXPECT_EQ(bi.rgb[1], 7);
  EXPECT_EQ(bi.rgb[2], 62);  // 2 + 60
  // The bottom-right centre exactly (u = w - 1, v = h - 1): weight 1 there.
  EXPECT_EQ(bi.rgb[3], 100);
  EXPECT_EQ(bi.rgb[5], 230);
  EXPECT_EQ(bi.rgb[6], 130);  // 200 - 70
  EXPECT_EQ(bi.rgb[8], 156);  // 16 + 140
  o.bilinear = false;
  const ColouredCloud nn = ColorizeCloud(points, image, camera, Rigid3d(), o);
  EXPECT_EQ(nn.rgb[0], 150);  // pixel (0, 1)
  EXPECT_EQ(nn.rgb[2], 100);
  EXPECT_EQ(nn.rgb[3], 100);  // pixel (3, 2)
  EXPECT_EQ(nn.rgb[5], 230);
  EXPECT_EQ(nn.rgb[6], 150);  // pixel (2, 1)
  EXPECT_EQ(nn.rgb[8], 120);
}

// The AVX2 build of the passes (gathers, 8 floats an instruction) and the
// x86-64 baseline build give the same bits: flags, colours and sigmas, in
// full and nearest-pixel modes, over blocks and their tails (10,007
// points: 39 blocks of 256 and a tail of 23 on one thread).
TEST(Colorizer, Avx2AndBaselineBuildsGiveTheSameBits) {
  const CameraIntrinsics camera = TestCamera();
  cv::Mat image(camera.height, camera.width, CV_8UC3);
  cv::RNG(7).fill(image, cv::RNG::UNIFORM, 0, 256);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> lateral(-1.5, 1.5), depth(0.5, 4.0);
  std::vector<Eigen::Vector3d> points(10007);
  for (Eigen::Vector3d& p : points) {
    const double z = depth(rng);
    p = Eigen::Vector3d(lateral(rng) * z / 2, lateral(rng) * z / 3, z);
  }
  Eigen::Matrix<double, 6, 6> pose = Eigen::Matrix<double, 6, 6>::Zero();
  pose.diagonal() << 1e-6, 1e-6, 1e-6, 1e-5, 1e-5, 1e-5;
  const ProjectionCovariance cov = ProjectionCovariance::FromPoseAndIntrinsics(
      pose, Eigen::Vector4d(1, 1, 0.5, 0.5).asDiagonal());
  for (bool bilinear : {true, false}) {
    ColorizeOptions o;
    o.bilinear = bilinear;
    o.num_threads = 1;
    ColorizeOptions baseline = o;
    baseline.use_avx2 = false;
    const ColouredCloud a =
        ColorizeCloud(points, image, camera, Rigid3d(), o, &cov);
    const ColouredCloud b =
        ColorizeCloud(points, image, camera, Rigid3d(), baseline, &cov);
    int64_t coloured = 0, occluded = 0;
    for (uint8_t f : a.flag) {
      coloured += f == static_cast<uint8_t>(ColourFlag::kColoured);
      occluded += f == static_cast<uint8_t>(ColourFlag::kOccluded);
    }
    // Both kinds are present, so both paths are exercised.
    EXPECT_GT(coloured, 1000) << "bilinear " << bilinear;
    EXPECT_GT(occluded, 100) << "bilinear " << bilinear;
    EXPECT_EQ(a.flag, b.flag) << "bilinear " << bilinear;
    EXPECT_EQ(a.rgb, b.rgb) << "bilinear " << bilinear;
    ASSERT_EQ(a.sigma_px.size(), b.sigma_px.size());
    EXPECT_EQ(0, std::memcmp(a.sigma_px.data(), b.sigma_px.data(),
                             a.sigma_px.size() * sizeof(float)))
        << "bilinear " << bilinear;
  }
}

TEST(Colorizer, BehindInvalidAndOutOfViewFlags) {
  const CameraIntrinsics camera = TestCamera();
  cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(1, 2, 3));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Eigen::Vector3d> points = {
      {0.0, 0.0, 2.0},       // centre of view
      {0.0, 0.0, -2.0},      // behind
      {0.01, 0.0, 0.05},     // exactly z_min: behind (Z <= z_min)
      {-0.01, 0.0, 0.0501},  // just in front (another pixel: no occluder)
      {5.0, 0.0, 1.0},       // far to the side (r = 5)
      {nan, 0.0, 1.0},       // invalid
      {0.0, 0.0, std::numeric_limits<double>::infinity()},
  };
  ColorizeSummary summary;
  ColorizeOptions o;
  o.z_min_m = 0.05;
  const ColouredCloud out =
      ColorizeCloud(points, image, camera, Rigid3d(), o, nullptr, &summary);
  const ColourFlag want[] = {ColourFlag::kColoured,  ColourFlag::kBehind,
                             ColourFlag::kBehind,    ColourFlag::kColoured,
                             ColourFlag::kOutOfView, ColourFlag::kInvalid,
                             ColourFlag::kInvalid};
  for (size_t i = 0; i < points.size(); ++i)
    EXPECT_EQ(static_cast<int>(out.flag[i]), static_cast<int>(want[i])) << i;
  EXPECT_EQ(summary.Count(ColourFlag::kBehind), 2);
  EXPECT_EQ(summary.Count(ColourFlag::kInvalid), 2);
  EXPECT_STREQ(ColourFlagName(ColourFlag::kOccluded), "occluded");
}

// The paper's own radial terms fold back inside the image: a ray far
// outside the field of view lands, through the polynomial, inside it. The
// colouriser's radius guard rejects it.
TEST(Colorizer, FoldingLensCannotBringOutsidePointsIntoTheImage) {
  CameraIntrinsics camera;
  camera.width = 1280;
  camera.height = 720;
  camera.params = {755.7, 749.4, 671.3, 279.4, -0.4739, 0.0894, 0, 0, 0};
  const Eigen::Vector3d far_off_axis(1.5, 0.0, 1.0);  // 56 deg, r = 1.5
  double uv[2] = {0.0, 0.0};
  BrownConradyModel::Project(camera.params.data(), far_off_axis.data(), uv);
  ASSERT_GT(uv[0], 0.0);
  ASSERT_LT(uv[0], camera.width - 1.0);  // the polynomial says: in view
  cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
  ColorizeOptions o;
  o.occlusion_test = false;
  const ColouredCloud out =
      ColorizeCloud({far_off_axis, Eigen::Vector3d(0.3, 0.1, 1.0)}, image,
                    camera, Rigid3d(), o);
  EXPECT_EQ(out.flag[0], static_cast<uint8_t>(ColourFlag::kOutOfView));
  EXPECT_EQ(out.flag[1], static_cast<uint8_t>(ColourFlag::kColoured));
  Colorizer c(camera, Rigid3d(), o);
  EXPECT_LT(c.max_normalised_radius2(), 1.5 * 1.5);
  EXPECT_GT(c.max_normalised_radius2(), 0.3 * 0.3 + 0.1 * 0.1);
}

TEST(Colorizer, DroppingUncolouredPointsKeepsTheColouredOnesInOrder) {
  const Fixture& f = TheFixture();
  ColorizeSummary keep_summary, drop_summary;
  const ColouredCloud all =
      ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud, {}, nullptr,
                    &keep_summary);
  ColorizeOptions drop;
  drop.keep_uncoloured = false;
  const ColouredCloud kept =
      ColorizeCloud(f.points, f.image, f.camera, f.left_from_cloud, drop,
                    nullptr, &drop_summary);
  const int64_t coloured = keep_summary.Count(ColourFlag::kColoured);
  EXPECT_EQ(drop_summary.kept, coloured);
  EXPECT_EQ(drop_summary.dropped,
            static_cast<int64_t>(f.points.size()) - coloured);
  ASSERT_EQ(kept.size(), static_cast<size_t>(coloured));
  ASSERT_EQ(kept.xyz.size(), 3 * kept.size());
  size_t k = 0;
  for (size_t i = 0; i < all.size(); ++i) {
    if (all.flag[i] != 0) continue;
    ASSERT_EQ(kept.flag[k], 0);
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(kept.xyz[3 * k + c], all.xyz[3 * i + c]);
      ASSERT_EQ(kept.rgb[3 * k + c], all.rgb[3 * i + c]);
    }
    ++k;
  }
  EXPECT_EQ(k, kept.size());
}

// Same bytes with one thread or two, from doubles or from floats, and
// again from a reused Colorizer (its scratch from the previous run).
TEST(Colorizer, ThreadsInputTypesAndReuseGiveTheSameOutput) {
  const Fixture& f = TheFixture();
  std::vector<Eigen::Vector3d> big;
  for (int copy = 0; copy < 4; ++copy)
    big.insert(big.end(), f.points.begin(), f.points.end());
  std::vector<float> xyz;
  for (const Eigen::Vector3d& p : big)
    for (int c = 0; c < 3; ++c) xyz.push_back(static_cast<float>(p[c]));
  ColorizeOptions one, two;
  one.num_threads = 1;
  two.num_threads = 2;
  ColouredCloud a, b, c;
  Colorizer(f.camera, f.left_from_cloud, one).Run(big, f.image, &a);
  Colorizer twice(f.camera, f.left_from_cloud, two);
  twice.Run(xyz.data(), xyz.size() / 3, f.image, &b);
  twice.Run(xyz.data(), xyz.size() / 3, f.image, &c);
  EXPECT_EQ(a.xyz, b.xyz);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_EQ(a.flag, b.flag);
  EXPECT_EQ(b.rgb, c.rgb);
  EXPECT_EQ(b.flag, c.flag);
}

// Projection 1-sigma: hand-checkable cases, then Monte Carlo.
TEST(Colorizer, SigmaFromACovarianceOfCxOrFxIsExact) {
  const CameraIntrinsics camera = TestCamera();
  cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
  const std::vector<Eigen::Vector3d> points = {{0.4, -0.2, 2.0},
                                               {-0.6, 0.3, 1.5}};
  ColorizeOptions o;
  o.occlusion_test = false;
  // Only cx uncertain, sigma 2 px: du/dcx = 1, so sigma = 2 everywhere.
  Eigen::Matrix4d k = Eigen::Matrix4d::Zero();
  k(2, 2) = 4.0;
  ProjectionCovariance cov = ProjectionCovariance::FromPoseAndIntrinsics(
      Eigen::Matrix<double, 6, 6>::Zero(), k);
  ColouredCloud out = ColorizeCloud(points, image, camera, Rigid3d(), o, &cov);
  ASSERT_EQ(out.sigma_px.size(), 2u);
  EXPECT_NEAR(out.sigma_px[0], 2.0, 1e-5);
  EXPECT_NEAR(out.sigma_px[1], 2.0, 1e-5);
  // Only fx, sigma 3 px: du/dfx = xd (distorted normalised x).
  k.setZero();
  k(0, 0) = 9.0;
  cov = ProjectionCovariance::FromPoseAndIntrinsics(
      Eigen::Matrix<double, 6, 6>::Zero(), k);
  out = ColorizeCloud(points, image, camera, Rigid3d(), o, &cov);
  for (size_t i = 0; i < points.size(); ++i) {
    double uv[2] = {0.0, 0.0};
    CameraIntrinsics no_fx = camera;
    no_fx.params[0] = 1.0;
    no_fx.params[2] = 0.0;
    BrownConradyModel::Project(no_fx.params.data(), points[i].data(), uv);
    EXPECT_NEAR(out.sigma_px[i], 3.0 * std::abs(uv[0]), 1e-5) << i;
  }
}

TEST(Colorizer, SigmaMatchesMonteCarloOfPoseAndIntrinsics) {
  const Fixture& f = TheFixture();
  // A correlated covariance: rotation ~1 mrad, translation ~5 mm, focal
  // ~2 px, principal point ~1.5 px, from a fixed random factor.
  std::mt19937_64 rng(20240613);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Matrix<double, 10, 10> a;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) a(i, j) = normal(rng);
  Eigen::Matrix<double, 10, 1> scale;
  scale << 1e-3, 1e-3, 1e-3, 5e-3, 5e-3, 5e-3, 2.0, 2.0, 1.5, 1.5;
  const Eigen::Matrix<double, 10, 10> joint =
      scale.asDiagonal() * (a * a.transpose() / 10.0) * scale.asDiagonal();
  ProjectionCovariance cov;
  cov.joint = joint;
  std::string why;
  ASSERT_TRUE(cov.Check(&why)) << why;

  // Twenty points spread over the fixture, corners included.
  std::vector<Eigen::Vector3d> points;
  for (size_t i = 0; i < f.points.size() && points.size() < 20; i += 997)
    if (f.truth[i].in_view) points.push_back(f.points[i]);
  ASSERT_EQ(points.size(), 20u);
  ColorizeOptions o;
  o.occlusion_test = false;
  const ColouredCloud out =
      ColorizeCloud(points, f.image, f.camera, f.left_from_cloud, o, &cov);

  const Eigen::LLT<Eigen::Matrix<double, 10, 10>> llt(joint);
  const Eigen::Matrix<double, 10, 10> l = llt.matrixL();
  constexpr int kSamples = 20000;
  std::vector<Eigen::Vector2d> sum(points.size(), Eigen::Vector2d::Zero());
  std::vector<Eigen::Matrix2d> sum2(points.size(), Eigen::Matrix2d::Zero());
  for (int s = 0; s < kSamples; ++s) {
    Eigen::Matrix<double, 10, 1> z;
    for (int i = 0; i < 10; ++i) z[i] = normal(rng);
    const Eigen::Matrix<double, 10, 1> d = l * z;
    // R_true = Exp(r) R, t_true = t + dt (the documented tangent).
    Rigid3d perturbed = f.left_from_cloud;
    perturbed.rotation =
        Rigid3d::FromAngleAxis(d.head<3>(), Eigen::Vector3d::Zero()).rotation *
        perturbed.rotation;
    perturbed.translation += d.segment<3>(3);
    std::array<double, 9> params = f.camera.params;
    for (int k = 0; k < 4; ++k) params[k] += d[6 + k];
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d p = perturbed * points[i];
      Eigen::Vector2d uv;
      ASSERT_TRUE(
          BrownConradyModel::Project(params.data(), p.data(), uv.data()));
      sum[i] += uv;
      sum2[i] += uv * uv.transpose();
    }
  }
  double worst = 0.0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d mean = sum[i] / kSamples;
    const Eigen::Matrix2d c =
        (sum2[i] - kSamples * mean * mean.transpose()) / (kSamples - 1);
    const double sigma_mc =
        std::sqrt(SymmetricEigen<Eigen::Matrix2d>(c).eigenvalues().maxCoeff());
    const double rel = out.sigma_px[i] / sigma_mc - 1.0;
    worst = std::max(worst, std::abs(rel));
    EXPECT_NEAR(out.sigma_px[i], sigma_mc, kSigmaRelativeTolerance * sigma_mc)
        << "point " << i;
  }
  std::printf("sigma vs Monte Carlo: worst relative difference %.4f\n", worst);
}

TEST(Colorizer, SigmaIsNanForPointsNotInView) {
  const CameraIntrinsics camera = TestCamera();
  cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
  ProjectionCovariance cov = ProjectionCovariance::FromPose(
      Eigen::Matrix<double, 6, 6>::Identity() * 1e-6);
  const ColouredCloud out = ColorizeCloud({{0, 0, 2}, {0, 0, -2}, {9, 0, 1}},
                                          image, camera, Rigid3d(), {}, &cov);
  EXPECT_TRUE(std::isfinite(out.sigma_px[0]));
  EXPECT_GT(out.sigma_px[0], 0.0);
  EXPECT_TRUE(std::isnan(out.sigma_px[1]));
  EXPECT_TRUE(std::isnan(out.sigma_px[2]));
}

TEST(Colorizer, InputChecksNameTheProblem) {
  const CameraIntrinsics camera = TestCamera();
  std::string why;
  cv::Mat good(camera.height, camera.width, CV_8UC3);
  EXPECT_TRUE(CheckColorizeInputs(good, camera, &why)) << why;
  cv::Mat other_size(720, 1280, CV_8UC3);
  EXPECT_FALSE(CheckColorizeInputs(other_size, camera, &why));
  EXPECT_NE(why.find("1280 x 720"), std::string::npos) << why;
  cv::Mat grey(camera.height, camera.width, CV_8UC1);
  EXPECT_FALSE(CheckColorizeInputs(grey, camera, &why));
  EXPECT_NE(why.find("3 channels"), std::string::npos) << why;
  EXPECT_FALSE(CheckColorizeInputs(cv::Mat(), camera, &why));

  ColorizeOptions o;
  EXPECT_TRUE(o.Check(&why));
  o.z_min_m = 0.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("z_min_m"), std::string::npos);
  o = ColorizeOptions();
  o.depth_cell_px = 0;
  EXPECT_FALSE(o.Check(&why));
  o = ColorizeOptions();
  o.occlusion_radius_cells = -1;
  EXPECT_FALSE(o.Check(&why));
  o = ColorizeOptions();
  o.occlusion_rel_tolerance = std::nan("");
  EXPECT_FALSE(o.Check(&why));
  o = ColorizeOptions();
  o.occlusion_abs_tolerance_m = -0.01;
  EXPECT_FALSE(o.Check(&why));

  ProjectionCovariance cov;
  cov.joint(0, 0) = -1e-6;
  EXPECT_FALSE(cov.Check(&why));
  cov.joint.setZero();
  cov.joint(0, 1) = 1e-6;
  EXPECT_FALSE(cov.Check(&why));
  EXPECT_NE(why.find("symmetric"), std::string::npos);
}

}  // namespace
}  // namespace mmcal
