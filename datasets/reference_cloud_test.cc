// Tests of the reference cloud: on the small test scene every point lies
// on a surface within 5 sigma of its normal noise, the spacing on a wall is
// at most 2 mm, the colours are the surfaces' true colours, the result does
// not depend on the thread count; the PLY file round-trips byte for byte
// and a corrupt one is an InputError naming the file and the field; the
// true-colour query finds the nearest surface of every primitive kind.
#include "datasets/reference_cloud.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <unordered_map>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"

namespace mmcal {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

const std::string kConfigs = std::string(MMCAL_SOURCE_DIR) + "/configs";

// The density test casts ~1 M rays at the 2 mm spacing the dataset uses;
// under AddressSanitizer (a Debug build ~100x slower) it checks a 8 mm
// cloud instead, 16 times fewer rays, with the same assertions scaled.
#if defined(__SANITIZE_ADDRESS__)
constexpr double kDenseSpacingM = 0.008;
#else
constexpr double kDenseSpacingM = 0.002;
#endif

template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

ReferenceCloud SmallCloud() {
  ReferenceCloud c;
  c.points_in_ref = {Eigen::Vector3f(1.5f, -2.25f, 0.125f),
                     Eigen::Vector3f(0, 0, 0),
                     Eigen::Vector3f(-1e-3f, 4.0f, 1e6f)};
  c.rgb = {{255, 0, 7}, {1, 2, 3}, {128, 64, 32}};
  return c;
}

TEST(PlyTest, RoundTripKeepsTheBytes) {
  const ReferenceCloud c = SmallCloud();
  const std::string bytes = SerializePly(c);
  EXPECT_EQ(bytes.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_THAT(bytes, HasSubstr("element vertex 3\n"));
  const size_t header = bytes.find("end_header\n") + 11;
  EXPECT_EQ(bytes.size(), header + 3 * 15);
  // Little-endian float 1.5 = 0x3fc00000.
  EXPECT_EQ(static_cast<unsigned char>(bytes[header + 3]), 0x3f);
  EXPECT_EQ(static_cast<unsigned char>(bytes[header + 2]), 0xc0);
  EXPECT_EQ(static_cast<unsigned char>(bytes[header + 12]), 255);
  const ReferenceCloud back = ParsePly(bytes, "mem.ply");
  ASSERT_EQ(back.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(back.points_in_ref[i], c.points_in_ref[i]);
    EXPECT_EQ(back.rgb[i], c.rgb[i]);
  }
  EXPECT_EQ(SerializePly(back), bytes);
  EXPECT_EQ(ParsePly(SerializePly(ReferenceCloud()), "e.ply").size(), 0u);

  const fs::path path = fs::temp_directory_path() /
                        ("mmcal_ply_" + std::to_string(::getpid()) + ".ply");
  WriteReferenceCloud(path.string(), c);
  EXPECT_EQ(SerializePly(ReadReferenceCloud(path.string())), bytes);
  fs::remove(path);
  EXPECT_THAT(ErrorOf([&] { ReadReferenceCloud(path.string()); }),
              HasSubstr(path.string()));
}

TEST(PlyTest, CorruptFilesAreInputErrors) {
  const std::string good = SerializePly(SmallCloud());
  const size_t header = good.find("end_header\n") + 11;
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    s.replace(at, from.size(), to);
    return s;
  };
  std::string nan_x = good;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&nan_x[header + 15 + 4], &nan, 4);  // vertex[1].y
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "'magic'"},
      {"PLY\n" + good.substr(4), "'magic'"},
      {replace("binary_little_endian", "ascii"), "'format'"},
      {replace("binary_little_endian", "binary_big_endian"), "'format'"},
      {replace("element vertex 3", "element face 3"), "'element'"},
      {replace("element vertex 3", "element vertex three"), "'element vertex'"},
      {replace("element vertex 3", "element vertex -3"), "'element vertex'"},
      {replace("property float y", "property double y"),
       "'element vertex.property[1]'"},
      {replace("property uchar red", "property uchar green"),
       "'element vertex.property[3]'"},
      {replace("end_header", "end_hdr"), "'header'"},
      {good.substr(0, header - 11), "'end_header'"},
      {good.substr(0, good.size() - 1), "'vertex data'"},
      {good + "x", "'vertex data'"},
      {replace("element vertex 3", "element vertex 4"), "'vertex data'"},
      {nan_x, "'vertex[1].y'"},
  };
  for (const auto& [bytes, field] : cases) {
    EXPECT_THAT(ErrorOf([&] { ParsePly(bytes, "bad.ply"); }),
                AllOf(HasSubstr("bad.ply"), HasSubstr(field)))
        << field;
  }
  EXPECT_THAT(ErrorOf([&] { ParsePly(good.substr(0, header) + "x", "t.ply"); }),
              HasSubstr("file truncated"));
  EXPECT_THAT(ErrorOf([&] { ParsePly(good + "x", "t.ply"); }),
              HasSubstr("trailing bytes"));
}

// A scene with one primitive of each kind, every material a checker so
// that a wrong surface point shows in the colour.
Scene FourKinds() {
  Scene s;
  Material m;
  m.texture = Material::Texture::kChecker;
  m.rgb = Eigen::Vector3d(0.9, 0.8, 0.7);
  m.rgb2 = Eigen::Vector3d(0.1, 0.2, 0.3);
  m.texture_scale_m = 0.05;
  s.materials = {m};
  Rectangle r;
  r.centre_in_world = Eigen::Vector3d(0, 0, 0);
  r.half_u_m = r.half_v_m = 0.5;
  s.rectangles = {r};
  Box b;
  b.world_from_box = Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0, 0.3),
                                            Eigen::Vector3d(3, 0, 0.5));
  b.half_extents_m = Eigen::Vector3d(0.2, 0.1, 0.3);
  s.boxes = {b};
  Sphere sp;
  sp.centre_in_world = Eigen::Vector3d(0, 3, 1);
  sp.radius_m = 0.2;
  s.spheres = {sp};
  Cylinder c;
  c.base_in_world = Eigen::Vector3d(-3, 0, 0);
  c.radius_m = 0.1;
  c.height_m = 0.4;
  s.cylinders = {c};
  return s;
}

TEST(TrueColourTest, NearestSurfaceOfEachKind) {
  const Scene s = FourKinds();
  struct Case {
    Eigen::Vector3d query, expected_point;
    PrimitiveKind kind;
  };
  const Rigid3d& box = s.boxes[0].world_from_box;
  const std::vector<Case> cases = {
      // Rectangle: above, and beyond its outline.
      {{0.1, 0.2, 0.004}, {0.1, 0.2, 0}, PrimitiveKind::kRectangle},
      {{0.503, 0.2, -0.002}, {0.5, 0.2, 0}, PrimitiveKind::kRectangle},
      // Box: outside a face, and just inside one.
      {box * Eigen::Vector3d(0.203, 0.05, 0.1),
       box * Eigen::Vector3d(0.2, 0.05, 0.1), PrimitiveKind::kBox},
      {box * Eigen::Vector3d(0.05, -0.098, 0.1),
       box * Eigen::Vector3d(0.05, -0.1, 0.1), PrimitiveKind::kBox},
      // Sphere: outside and inside.
      {{0, 3.205, 1}, {0, 3.2, 1}, PrimitiveKind::kSphere},
      {{0, 3, 0.803}, {0, 3, 0.8}, PrimitiveKind::kSphere},
      // Cylinder: side (outside, inside), top cap, bottom rim.
      {{-2.896, 0, 0.2}, {-2.9, 0, 0.2}, PrimitiveKind::kCylinder},
      {{-3, 0.098, 0.2}, {-3, 0.1, 0.2}, PrimitiveKind::kCylinder},
      {{-3.02, 0.01, 0.403}, {-3.02, 0.01, 0.4}, PrimitiveKind::kCylinder},
      {{-3.103, 0, -0.002}, {-3.1, 0, 0}, PrimitiveKind::kCylinder},
  };
  for (const Case& c : cases) {
    const auto p = NearestSurfacePoint(s, c.query, 0.01);
    ASSERT_TRUE(p.has_value()) << c.query.transpose();
    EXPECT_EQ(p->kind, c.kind) << c.query.transpose();
    EXPECT_LT((p->point_in_world - c.expected_point).norm(), 1e-12)
        << c.query.transpose() << " -> " << p->point_in_world.transpose();
    EXPECT_NEAR(p->distance_m, (c.query - c.expected_point).norm(), 1e-12);
    Hit hit;
    hit.point_in_world = c.expected_point;
    hit.material = 0;
    EXPECT_EQ(*TrueColourAt(s, c.query), AlbedoAt(s, hit));
  }
  EXPECT_FALSE(TrueColourAt(s, Eigen::Vector3d(0, 0, 0.5)).has_value());
  EXPECT_TRUE(TrueColourAt(s, Eigen::Vector3d(0, 0, 0.5), 1.0).has_value());
}

// The small test scene seen from the paper rig's left camera.
struct SmallLab {
  SceneConfig config;
  RigConfig rig;
  Rigid3d world_from_left;
  Rigid3d ref_from_world;
  SmallLab() {
    rig = LoadRig(kConfigs + "/rig_paper.yaml");
    config = LoadSceneConfig(kConfigs + "/scenes/test_small.yaml", rig);
    world_from_left = config.world_from_cloud * Inverse(rig.left_from_cloud);
    const Rigid3d ref_from_cloud =
        Rigid3d::FromAngleAxis(Eigen::Vector3d(0.035, -0.052, 0.070),
                               Eigen::Vector3d(0.045, -0.030, 0.025));
    ref_from_world = ref_from_cloud * Inverse(config.world_from_cloud);
  }
};

TEST(ReferenceCloudTest, DensePointsOnTheSurfacesWithTheirColours) {
  const SmallLab lab;
  ReferenceCloudOptions options;  // 1 mm noise
  options.max_spacing_m = kDenseSpacingM;
  options.seed = 5;
  options.num_threads = 2;
  ReferenceCloudStats stats;
  const auto t0 = std::chrono::steady_clock::now();
  const ReferenceCloud cloud = SimulateReferenceCloud(
      lab.config.scene, lab.rig.stereo.left, lab.world_from_left,
      lab.ref_from_world, options, &stats);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
          .count();
  std::printf(
      "test_small reference cloud: %zu points (%.1f MB), %lld rays, %d "
      "cells (%d capped, max subdivision %.0f), %.2f s\n",
      cloud.size(), cloud.size() * 15 / 1e6, static_cast<long long>(stats.rays),
      stats.coarse_cells, stats.capped_cells, stats.max_subdivision, seconds);
  const double density = std::pow(0.002 / kDenseSpacingM, 2);
  ASSERT_GT(cloud.size(), 100000 * density);
  EXPECT_LT(cloud.size(), 5000000 * density);

  // Every point within 5 sigma of a surface, and (with the scene's own
  // colours) its colour that of the nearest surface point.
  const Rigid3d world_from_ref = Inverse(lab.ref_from_world);
  double sum_sq = 0;
  int colour_ok = 0;
  const int step = 7;  // a subsample keeps the test fast under ASan
  int checked = 0;
  for (size_t i = 0; i < cloud.size(); i += step, ++checked) {
    const Eigen::Vector3d p =
        world_from_ref * cloud.points_in_ref[i].cast<double>();
    const double d = DistanceToScene(lab.config.scene, p);
    ASSERT_LT(d, 5 * options.noise_sigma_m) << i << ": " << p.transpose();
    sum_sq += d * d;
    const auto rgb = TrueColourAt(lab.config.scene, p, 0.01);
    ASSERT_TRUE(rgb.has_value());
    bool ok = true;
    for (int k = 0; k < 3; ++k) {
      ok = ok && std::abs(std::lround((*rgb)[k] * 255) - cloud.rgb[i][k]) <= 2;
    }
    colour_ok += ok;
  }
  const double rms = std::sqrt(sum_sq / checked);
  std::printf(
      "distance to the surface: RMS %.3f mm (noise 1 mm); colours "
      "matching the nearest surface: %.2f %%\n",
      rms * 1e3, 100.0 * colour_ok / checked);
  EXPECT_NEAR(rms, options.noise_sigma_m, 0.1 * options.noise_sigma_m);
  EXPECT_GT(colour_ok, 0.99 * checked);

  // Spacing on the wall x = 2 (away from the balls and the edges): the
  // in-plane distance of each point to its nearest neighbour.
  struct Key {
    int64_t a, b;
    bool operator==(const Key& o) const { return a == o.a && b == o.b; }
  };
  struct KeyHash {
    size_t operator()(const Key& k) const {
      return std::hash<int64_t>()(k.a * 1000003 + k.b);
    }
  };
  const double cell = 2 * kDenseSpacingM;
  std::unordered_map<Key, std::vector<Eigen::Vector2d>, KeyHash> grid;
  std::vector<Eigen::Vector2d> wall;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p =
        world_from_ref * cloud.points_in_ref[i].cast<double>();
    if (std::abs(p.x() - 2.0) > 0.005) continue;
    if (p.y() < 0.6 || p.y() > 1.4 || p.z() < 0.5 || p.z() > 1.5) continue;
    const Eigen::Vector2d q(p.y(), p.z());
    wall.push_back(q);
    grid[{static_cast<int64_t>(std::floor(q.x() / cell)),
          static_cast<int64_t>(std::floor(q.y() / cell))}]
        .push_back(q);
  }
  ASSERT_GT(wall.size(), 10000 * density);
  std::vector<double> nn;
  for (size_t i = 0; i < wall.size(); i += 13) {
    const Eigen::Vector2d& q = wall[i];
    const int64_t a = static_cast<int64_t>(std::floor(q.x() / cell));
    const int64_t b = static_cast<int64_t>(std::floor(q.y() / cell));
    double best = 1e9;
    for (int64_t da = -1; da <= 1; ++da) {
      for (int64_t db = -1; db <= 1; ++db) {
        const auto it = grid.find({a + da, b + db});
        if (it == grid.end()) continue;
        for (const Eigen::Vector2d& o : it->second) {
          const double d = (o - q).norm();
          if (d > 0 && d < best) best = d;
        }
      }
    }
    nn.push_back(best);
  }
  std::sort(nn.begin(), nn.end());
  const double median = nn[nn.size() / 2];
  const double p95 = nn[nn.size() * 95 / 100];
  std::printf(
      "wall x = 2: %zu points, nearest-neighbour spacing median %.3f "
      "mm, 95th percentile %.3f mm, max %.3f mm (at most %.0f mm)\n",
      wall.size(), median * 1e3, p95 * 1e3, nn.back() * 1e3,
      kDenseSpacingM * 1e3);
  EXPECT_LE(median, kDenseSpacingM);
  EXPECT_LE(p95, kDenseSpacingM);
}

TEST(ReferenceCloudTest, SameBytesForAnyThreadCountAndSeedMatters) {
  const SmallLab lab;
  ReferenceCloudOptions options;
  options.max_spacing_m = 0.02;  // coarse: this test is about determinism
  options.num_threads = 1;
  const std::string one = SerializePly(
      SimulateReferenceCloud(lab.config.scene, lab.rig.stereo.left,
                             lab.world_from_left, lab.ref_from_world, options));
  options.num_threads = 3;
  const std::string three = SerializePly(
      SimulateReferenceCloud(lab.config.scene, lab.rig.stereo.left,
                             lab.world_from_left, lab.ref_from_world, options));
  EXPECT_EQ(one, three);
  options.seed = 2;
  const std::string other = SerializePly(
      SimulateReferenceCloud(lab.config.scene, lab.rig.stereo.left,
                             lab.world_from_left, lab.ref_from_world, options));
  EXPECT_NE(one, other);
}

}  // namespace
}  // namespace mmcal
