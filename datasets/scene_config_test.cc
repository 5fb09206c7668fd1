// Tests of the scene file: the shipped scenes load and are geometrically
// sound (the lab's 8 balls 1-2.5 m from the rig, each touching its surface
// within 1 mm, visible to both sensors, with occlusion between them), a
// save/load round trip is exact, every bad field is an InputError naming
// the file and the key path, and impossible geometry (a ball in a wall, a
// camera in a box, overlapping boxes, ...) is reported, not rendered.
#include "datasets/scene_config.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "datasets/board_poses.h"
#include "datasets/synthetic_boards.h"

namespace mmcal {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::SizeIs;

const std::string kConfigs = std::string(MMCAL_SOURCE_DIR) + "/configs";
const std::string kLabPath = kConfigs + "/scenes/lab_static.yaml";
const std::string kSmallPath = kConfigs + "/scenes/test_small.yaml";
const std::string kRigPath = kConfigs + "/rig_paper.yaml";

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in),
                     std::istreambuf_iterator<char>());
}

std::string Replace(const std::string& text, const std::string& from,
                    const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "not in the file: " << from;
  if (at == std::string::npos) return text;
  return text.substr(0, at) + to + text.substr(at + from.size());
}

std::vector<Eigen::Vector3d> Positions(const std::vector<SensorCentre>& s) {
  std::vector<Eigen::Vector3d> out;
  for (const SensorCentre& c : s) out.push_back(c.p_in_world);
  return out;
}

std::string Joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

// True when the first thing a ray from `from` meets on its way to sphere
// `index` is that sphere.
bool SeesSphere(const Scene& scene, const Eigen::Vector3d& from, int index) {
  const Eigen::Vector3d to = scene.spheres[index].centre_in_world;
  const std::optional<Hit> hit =
      Intersect(scene, from, (to - from).normalized());
  return hit && hit->kind == PrimitiveKind::kSphere && hit->index == index;
}

// True when nothing lies between `from` and the surface point `p`.
bool SeesPoint(const Scene& scene, const Eigen::Vector3d& from,
               const Eigen::Vector3d& p) {
  const double distance = (p - from).norm();
  const std::optional<Hit> hit = Intersect(scene, from, (p - from) / distance);
  return hit && hit->t > distance - 1e-6;
}

TEST(SceneConfig, LabStaticLoadsAndIsSound) {
  const RigConfig rig = LoadRig(kRigPath);
  const SceneConfig lab = LoadSceneConfig(kLabPath, rig);
  const Scene& scene = lab.scene;
  const std::vector<SensorCentre> sensors =
      SensorCentresInWorld(rig, lab.world_from_cloud);
  EXPECT_THAT(ValidateSceneGeometry(scene, Positions(sensors)), IsEmpty());

  // A room of 4 x 3 x 2.7 m, a table with objects, 8 balls of 20 mm.
  EXPECT_THAT(scene.rectangles, SizeIs(6));
  EXPECT_GE(scene.boxes.size(), 3u);
  EXPECT_GE(scene.cylinders.size(), 1u);
  ASSERT_THAT(scene.spheres, SizeIs(8));
  const Eigen::Vector3d cloud_origin = lab.world_from_cloud.translation;
  const Eigen::Vector3d left_camera = sensors[0].p_in_world;
  const CameraIntrinsics& left = rig.stereo.left;
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(lab.world_from_cloud);
  for (size_t i = 0; i < scene.spheres.size(); ++i) {
    const Sphere& ball = scene.spheres[i];
    SCOPED_TRACE("spheres[" + std::to_string(i) + "]");
    EXPECT_DOUBLE_EQ(ball.radius_m, 0.02);
    for (const Eigen::Vector3d& sensor : {cloud_origin, left_camera}) {
      const double distance = (ball.centre_in_world - sensor).norm();
      EXPECT_GE(distance, 1.0);
      EXPECT_LE(distance, 2.5);
    }
    // It touches a wall (or the floor): its centre one radius off the
    // surface, within 1 mm.
    double best = 1e9;
    for (const Rectangle& r : scene.rectangles) {
      best =
          std::min(best, std::abs(DistanceToRectangle(r, ball.centre_in_world) -
                                  ball.radius_m));
    }
    EXPECT_LE(best, 1e-3);
    // Both the left camera (inside its image) and the scanner see it.
    const std::optional<Eigen::Vector2d> uv =
        left.Project(left_from_world * ball.centre_in_world);
    ASSERT_TRUE(uv);
    EXPECT_GT(uv->x(), 20);
    EXPECT_LT(uv->x(), left.width - 20);
    EXPECT_GT(uv->y(), 20);
    EXPECT_LT(uv->y(), left.height - 20);
    EXPECT_TRUE(SeesSphere(scene, left_camera, i));
    EXPECT_TRUE(SeesSphere(scene, cloud_origin, i));
  }
  // The balls span both walls of the corner (and the floor).
  int on_east = 0, on_north = 0;
  for (const Sphere& ball : scene.spheres) {
    on_east += std::abs(ball.centre_in_world.x() - 3.98) < 1e-9;
    on_north += std::abs(ball.centre_in_world.y() - 2.98) < 1e-9;
  }
  EXPECT_GE(on_east, 3);
  EXPECT_GE(on_north, 3);

  // Occlusion: some points of the east wall, inside the left image, are
  // seen by one sensor and hidden from the other by the table's objects.
  int differ = 0;
  for (double y = 1.5; y <= 2.5; y += 0.01) {
    for (double z = 0.75; z <= 1.2; z += 0.01) {
      const Eigen::Vector3d p(4.0 - 1e-6, y, z);
      const auto uv = left.Project(left_from_world * p);
      if (!uv || uv->x() < 0 || uv->x() > left.width - 1 || uv->y() < 0 ||
          uv->y() > left.height - 1) {
        continue;
      }
      differ +=
          SeesPoint(scene, cloud_origin, p) != SeesPoint(scene, left_camera, p);
    }
  }
  EXPECT_GT(differ, 50);

  // 25+ board poses from the generator, each in front of the left camera.
  ASSERT_TRUE(lab.boards);
  ASSERT_TRUE(lab.boards->generator);
  EXPECT_GE(lab.boards->generator->count, 25);
  EXPECT_EQ(lab.boards->target.rows, 6);
  const std::vector<Rigid3d> boards = BoardPosesInWorld(lab, rig);
  EXPECT_THAT(boards, SizeIs(lab.boards->generator->count));
  EXPECT_THAT(ValidateBoardPoses(lab.scene, lab.boards->target, boards),
              IsEmpty());
  for (const Rigid3d& world_from_board : boards) {
    const Eigen::Vector3d origin_in_left =
        left_from_world * world_from_board.translation;
    EXPECT_GT(origin_in_left.z(), 0.3);
  }
}

TEST(SceneConfig, TestSmallLoads) {
  const SceneConfig small = LoadSceneConfig(kSmallPath, LoadRig(kRigPath));
  EXPECT_THAT(small.scene.rectangles, SizeIs(3));
  EXPECT_THAT(small.scene.spheres, SizeIs(3));
  ASSERT_TRUE(small.boards);
  EXPECT_FALSE(small.boards->generator);
  EXPECT_THAT(small.boards->world_from_board, SizeIs(2));
  EXPECT_NEAR(
      QuaternionToRotationVector(small.boards->world_from_board[1].rotation)
          .z(),
      30 * M_PI / 180, 1e-12);
  // The board poses of an explicit list are returned as they are.
  EXPECT_THAT(BoardPosesInWorld(small, LoadRig(kRigPath)), SizeIs(2));
  EXPECT_EQ(LoadScene(kSmallPath).spheres.size(), 3u);
}

class SceneFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ =
        std::filesystem::temp_directory_path() /
        ("mmcal_scene_test_" + std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::create_directories(dir_ / "scenes");
    std::filesystem::create_directories(dir_ / "targets");
    std::filesystem::copy_file(kConfigs + "/targets/chessboard_9x6_40mm.yaml",
                               dir_ / "targets" / "chessboard_9x6_40mm.yaml");
    small_ = ReadText(kSmallPath);
    ASSERT_FALSE(small_.empty());
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Written beside a copy of the target, so `../targets/...` resolves.
  std::string Write(const std::string& text) {
    const std::string path = (dir_ / "scenes" / "scene.yaml").string();
    std::ofstream(path) << text;
    return path;
  }

  // The InputError for `text`; checks it names the file and every one of
  // `parts` (key paths in quotes, findings, ...).
  std::string ErrorFor(const std::string& text,
                       const std::vector<std::string>& parts,
                       const RigConfig* rig = nullptr) {
    const std::string path = Write(text);
    try {
      if (rig != nullptr) {
        LoadSceneConfig(path, *rig);
      } else {
        LoadSceneConfig(path);
      }
    } catch (const InputError& e) {
      const std::string message = e.what();
      EXPECT_THAT(message, HasSubstr(path));
      for (const std::string& part : parts) {
        EXPECT_THAT(message, HasSubstr(part));
      }
      return message;
    }
    ADD_FAILURE() << "no InputError for:\n" << text;
    return "";
  }

  std::filesystem::path dir_;
  std::string small_;
};

TEST_F(SceneFileTest, SaveThenLoadRoundTrips) {
  for (const std::string& source : {kLabPath, kSmallPath}) {
    const SceneConfig a = LoadSceneConfig(source);
    const std::string path = (dir_ / "scenes" / "saved.yaml").string();
    SaveScene(a, path);
    const SceneConfig b = LoadSceneConfig(path);
    const Scene& s = a.scene;
    const Scene& t = b.scene;
    ASSERT_EQ(t.materials.size(), s.materials.size());
    for (size_t i = 0; i < s.materials.size(); ++i) {
      EXPECT_EQ(t.materials[i].name, s.materials[i].name);
      EXPECT_EQ(t.materials[i].texture, s.materials[i].texture);
      EXPECT_EQ(t.materials[i].rgb, s.materials[i].rgb);
      EXPECT_EQ(t.materials[i].rgb2, s.materials[i].rgb2);
      EXPECT_EQ(t.materials[i].texture_scale_m, s.materials[i].texture_scale_m);
      EXPECT_EQ(t.materials[i].range_bias_m, s.materials[i].range_bias_m);
      EXPECT_EQ(t.materials[i].lidar_dark, s.materials[i].lidar_dark);
    }
    ASSERT_EQ(t.rectangles.size(), s.rectangles.size());
    for (size_t i = 0; i < s.rectangles.size(); ++i) {
      EXPECT_EQ(t.rectangles[i].centre_in_world,
                s.rectangles[i].centre_in_world);
      EXPECT_EQ(t.rectangles[i].u_axis, s.rectangles[i].u_axis);
      EXPECT_EQ(t.rectangles[i].v_axis, s.rectangles[i].v_axis);
      EXPECT_EQ(t.rectangles[i].half_u_m, s.rectangles[i].half_u_m);
      EXPECT_EQ(t.rectangles[i].material, s.rectangles[i].material);
    }
    ASSERT_EQ(t.boxes.size(), s.boxes.size());
    for (size_t i = 0; i < s.boxes.size(); ++i) {
      EXPECT_LT(RotationAngleBetween(t.boxes[i].world_from_box.rotation,
                                     s.boxes[i].world_from_box.rotation),
                1e-12);
      EXPECT_EQ(t.boxes[i].world_from_box.translation,
                s.boxes[i].world_from_box.translation);
      EXPECT_EQ(t.boxes[i].half_extents_m, s.boxes[i].half_extents_m);
    }
    ASSERT_EQ(t.spheres.size(), s.spheres.size());
    for (size_t i = 0; i < s.spheres.size(); ++i) {
      EXPECT_EQ(t.spheres[i].centre_in_world, s.spheres[i].centre_in_world);
      EXPECT_EQ(t.spheres[i].radius_m, s.spheres[i].radius_m);
      EXPECT_EQ(t.spheres[i].material, s.spheres[i].material);
    }
    ASSERT_EQ(t.cylinders.size(), s.cylinders.size());
    for (size_t i = 0; i < s.cylinders.size(); ++i) {
      EXPECT_EQ(t.cylinders[i].base_in_world, s.cylinders[i].base_in_world);
      EXPECT_EQ(t.cylinders[i].axis, s.cylinders[i].axis);
      EXPECT_EQ(t.cylinders[i].height_m, s.cylinders[i].height_m);
    }
    EXPECT_LT(RotationAngleBetween(a.world_from_cloud.rotation,
                                   b.world_from_cloud.rotation),
              1e-12);
    EXPECT_EQ(a.world_from_cloud.translation, b.world_from_cloud.translation);
    ASSERT_TRUE(b.boards);
    EXPECT_EQ(std::filesystem::canonical(b.boards->target_path),
              std::filesystem::canonical(a.boards->target_path));
    EXPECT_EQ(b.boards->generator.has_value(), a.boards->generator.has_value());
    EXPECT_EQ(b.boards->world_from_board.size(),
              a.boards->world_from_board.size());
    if (a.boards->generator) {
      EXPECT_EQ(b.boards->generator->count, a.boards->generator->count);
      EXPECT_EQ(b.boards->generator->seed, a.boards->generator->seed);
      EXPECT_EQ(b.boards->generator->margin_px, a.boards->generator->margin_px);
    }
  }
}

TEST_F(SceneFileTest, MissingField) {
  const std::string m = ErrorFor(
      Replace(small_,
              "    radius_m: 0.02\n    material: ball\n  - centre_m: "
              "[1.70",
              "    material: ball\n  - centre_m: [1.70"),
      {"'spheres[1].radius_m'", "missing", "expected a positive length"});
  EXPECT_THAT(m, HasSubstr("line"));
  ErrorFor(Replace(small_, "    half_v_m: 1.0\n    material: floor\n",
                   "    material: floor\n"),
           {"'rectangles[0].half_v_m'"});
  ErrorFor(Replace(small_, "rig:\n  world_from_cloud:\n    yaw_deg: 45\n",
                   "rig:\n  world_from_cloud:\n"),
           {"'rig.world_from_cloud'", "rotation"});
  ErrorFor(Replace(small_, "  - name: ball\n    rgb: [1.0, 0.45, 0.05]\n",
                   "  - name: ball\n"),
           {"'materials[2].rgb'"});
}

TEST_F(SceneFileTest, WrongType) {
  const std::string m =
      ErrorFor(Replace(small_, "radius_m: 0.02", "radius_m: \"big\""),
               {"'spheres[0].radius_m'",
                "expected a positive length in "
                "metres",
                "'big'"});
  const std::string line =
      "line " +
      std::to_string(std::count(small_.begin(),
                                small_.begin() + small_.find("radius_m: 0.02"),
                                '\n') +
                     1);
  EXPECT_THAT(m, HasSubstr(line));
  ErrorFor(
      Replace(small_, "centre_m: [1.98, 1.60, 1.20]", "centre_m: [1.98, 1.60]"),
      {"'spheres[0].centre_m'", "a sequence of 2"});
  ErrorFor(Replace(small_, "centre_m: [1.98, 1.60, 1.20]",
                   "centre_m: [1.98, 1.60, high]"),
           {"'spheres[0].centre_m[2]'", "'high'"});
  ErrorFor(Replace(small_, "rig:\n", "cylinders: 3\nrig:\n"),
           {"'cylinders'", "a list of cylinders", "'3'"});
  ErrorFor(Replace(small_, "    yaw_deg: 45\n", "    yaw_deg: [45]\n"),
           {"'rig.world_from_cloud.yaw_deg'"});
}

TEST_F(SceneFileTest, UnknownMaterial) {
  ErrorFor(Replace(small_, "    radius_m: 0.02\n    material: ball\n",
                   "    radius_m: 0.02\n    material: balll\n"),
           {"'spheres[0].material'", "'balll', an unknown material",
            "wall, floor, ball"});
  ErrorFor(Replace(small_, "  - name: floor\n", "  - name: wall\n"),
           {"'materials[1].name'", "already the name of materials[0]"});
  ErrorFor(Replace(small_, "    texture: checker\n", "    texture: stripes\n"),
           {"'materials[1].texture'", "solid, checker or noise"});
}

TEST_F(SceneFileTest, UnknownKey) {
  ErrorFor(Replace(small_, "    radius_m: 0.02\n    material: ball\n",
                   "    radius: 0.02\n    material: ball\n"),
           {"'spheres[0].radius'", "unknown field", "radius_m"});
  ErrorFor(Replace(small_, "rectangles:\n", "rectangels:\n"),
           {"'rectangels'", "unknown field"});
  ErrorFor(Replace(small_, "    texture_scale_m: 0.25\n",
                   "    texture_scale: 0.25\n"),
           {"'materials[1].texture_scale'"});
}

TEST_F(SceneFileTest, BadValues) {
  ErrorFor(Replace(small_,
                   "    half_u_m: 1.0\n    half_v_m: 1.0\n    "
                   "material: wall\n",
                   "    half_u_m: -1.0\n    half_v_m: 1.0\n    "
                   "material: wall\n"),
           {"'rectangles[1].half_u_m'", "positive", "-1"});
  ErrorFor(Replace(small_, "radius_m: 0.02", "radius_m: 0"),
           {"'spheres[0].radius_m'"});
  ErrorFor(Replace(small_, "radius_m: 0.02", "radius_m: 200"),
           {"'spheres[0].radius_m'", "at most 100"});
  // Axes: not unit, not orthogonal; near-unit ones are normalised.
  ErrorFor(
      Replace(small_, "    u_axis: [0, 0, 1]\n", "    u_axis: [0, 0, 2]\n"),
      {"'rectangles[1].u_axis'", "unit vector", "norm 2"});
  ErrorFor(Replace(small_, "    u_axis: [0, 0, 1]\n",
                   "    u_axis: [0, 0.1, 0.995]\n"),
           {"'rectangles[1].v_axis'", "orthogonal"});
  const SceneConfig near_unit = LoadSceneConfig(Write(Replace(
      small_, "    u_axis: [0, 0, 1]\n", "    u_axis: [0, 0, 1.0004]\n")));
  EXPECT_NEAR(near_unit.scene.rectangles[1].u_axis.norm(), 1.0, 1e-15);
  ErrorFor(Replace(small_, "rgb: [1.0, 0.45, 0.05]", "rgb: [255, 115, 13]"),
           {"'materials[2].rgb'", "[0, 1]"});
  ErrorFor(Replace(small_, "chessboard_9x6_40mm.yaml", "nope.yaml"),
           {"'boards.target'", "nope.yaml", "no such file"});
  ErrorFor(Replace(small_, "  world_from_board:\n",
                   "  generator: {count: 3, distance_m: [1, 2], seed: 1}\n"
                   "  world_from_board:\n"),
           {"'boards'", "exactly one of world_from_board"});
  ErrorFor(Replace(ReadText(kLabPath), "    max_roll_deg: 20\n",
                   "    max_roll_deg: 20\n    margin_px: -1\n"),
           {"'boards.generator.margin_px'", "[0, 100]", "-1"});
}

// The generator's poses (datasets/board_poses.h) of every shipped scene
// with one: inside the room (ValidateBoardPoses) and whole in both images,
// at most max_tilt_deg from each camera's line of sight.
TEST(SceneConfig, GeneratedBoardPosesAreInTheRoomAndWholeInBothImages) {
  const RigConfig rig = LoadRig(kRigPath);
  int scenes = 0;
  for (const char* name : {"lab_static", "lab_near", "lab_wide"}) {
    const SceneConfig config =
        LoadSceneConfig(kConfigs + "/scenes/" + name + ".yaml", rig);
    ASSERT_TRUE(config.boards && config.boards->generator) << name;
    const BoardPoseGenerator& g = *config.boards->generator;
    const std::vector<Rigid3d> poses = BoardPosesInWorld(config, rig);
    ASSERT_THAT(poses, SizeIs(g.count)) << name;
    EXPECT_THAT(ValidateBoardPoses(config.scene, config.boards->target, poses),
                IsEmpty())
        << name;
    const Rigid3d left_from_world =
        rig.left_from_cloud * Inverse(config.world_from_cloud);
    for (size_t i = 0; i < poses.size(); ++i) {
      const Rigid3d left_from_board = left_from_world * poses[i];
      EXPECT_EQ(BoardViewProblem(config.boards->target, rig.stereo.left,
                                 left_from_board, g.margin_px, g.max_tilt_deg),
                "")
          << name << " pose " << i << " left";
      EXPECT_EQ(BoardViewProblem(config.boards->target, rig.stereo.right,
                                 rig.stereo.right_from_left * left_from_board,
                                 g.margin_px, g.max_tilt_deg),
                "")
          << name << " pose " << i << " right";
    }
    ++scenes;
  }
  EXPECT_EQ(scenes, 3);
}

// BoardViewProblem names what keeps a camera from seeing the board whole.
TEST(BoardViewProblem, NamesTheReason) {
  const CameraIntrinsics camera = PaperStereoRig().left;
  TargetSpec chess;
  chess.rows = 6;
  chess.cols = 9;
  chess.square_size_m = 0.04;
  const Eigen::Vector3d centre_in_board(0.16, 0.1, 0);
  const auto facing = [&](const Eigen::Vector3d& centre_in_cam,
                          double tilt_deg) {
    const Eigen::Quaterniond r(
        Eigen::AngleAxisd(tilt_deg * M_PI / 180, Eigen::Vector3d::UnitY()));
    return Rigid3d(r, centre_in_cam - r * centre_in_board);
  };
  EXPECT_EQ(BoardViewProblem(chess, camera, facing({0, 0, 1}, 0), 4, 60), "");
  EXPECT_NEAR(BoardViewAngleDeg(chess, facing({0, 0, 1}, 30)), 30, 1e-9);
  EXPECT_THAT(BoardViewProblem(chess, camera, facing({0, 0, 1}, 70), 4, 60),
              HasSubstr("seen at 70.0 deg from the line of sight"));
  EXPECT_THAT(BoardViewProblem(chess, camera, facing({0, 0, -1}, 0), 4, 60),
              HasSubstr("behind the camera"));
  EXPECT_THAT(BoardViewProblem(chess, camera, facing({0.9, 0, 1}, 0), 4, 60),
              HasSubstr("corners outside the image"));
  // The corners inside, the printed area's white margin cut by the border.
  EXPECT_THAT(BoardViewProblem(chess, camera, facing({0, 0, 0.4}, 0), 4, 60),
              HasSubstr("printed area is cut by the image border"));
}

// A generator asking for more room than the scene has: an InputError
// naming the pose, not a crash.
TEST_F(SceneFileTest, GeneratorThatCannotPlaceAPoseThrows) {
  const RigConfig rig = LoadRig(kRigPath);
  const std::string lab = ReadText(kLabPath);
  const SceneConfig config = LoadSceneConfig(
      Write(Replace(lab, "distance_m: [0.6, 2.0]", "distance_m: [6, 6]")), rig);
  try {
    BoardPosesInWorld(config, rig);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()),
                HasSubstr("could not place board pose 0 (6.00 m"));
  }
}

TEST_F(SceneFileTest, BallInsideWallIsReported) {
  // Ball 0 sits on the wall x = 2 (facing -x): centre 5 mm behind the wall.
  const std::string m =
      ErrorFor(Replace(small_, "centre_m: [1.98, 1.60, 1.20]",
                       "centre_m: [2.005, 1.60, 1.20]"),
               {"impossible scene geometry", "spheres[0] (line",
                "5.0 mm behind", "rectangles[1] (line"});
  // A ball sunk 1.5 mm is reported, 0.5 mm is within the contact tolerance.
  ErrorFor(Replace(small_, "centre_m: [1.98, 1.60, 1.20]",
                   "centre_m: [1.9815, 1.60, 1.20]"),
           {"spheres[0]", "sunk 1.5 mm into rectangles[1]"});
  EXPECT_NO_THROW(
      LoadSceneConfig(Write(Replace(small_, "centre_m: [1.98, 1.60, 1.20]",
                                    "centre_m: [1.9805, 1.60, "
                                    "1.20]"))));
  // A ball off its wall by 5 mm floats.
  ErrorFor(Replace(small_, "centre_m: [1.98, 1.60, 1.20]",
                   "centre_m: [1.975, 1.60, 1.20]"),
           {"spheres[0]", "touches no surface", "5.0 mm away"});
}

TEST_F(SceneFileTest, CameraInsideBoxIsReported) {
  const RigConfig rig = LoadRig(kRigPath);
  const SceneConfig small = LoadSceneConfig(kSmallPath, rig);
  const Eigen::Vector3d camera =
      SensorCentresInWorld(rig, small.world_from_cloud)[0].p_in_world;
  // A 10 cm box around the camera.
  std::ostringstream box;
  box << "boxes:\n  - centre_m: [" << camera.x() << ", " << camera.y() << ", "
      << camera.z() << "]\n    half_extents_m: [0.05, 0.05, 0.05]\n"
      << "    material: wall\n";
  const std::string text =
      Replace(small_, "spheres:\n", box.str() + "spheres:\n");
  ErrorFor(text, {"left camera", "is inside boxes[0] (line"}, &rig);
  // Without the rig only the cloud origin is checked, and it is outside.
  EXPECT_NO_THROW(LoadSceneConfig(Write(text)));
}

TEST_F(SceneFileTest, OverlappingBoxesAreReported) {
  const std::string boxes =
      "boxes:\n"
      "  - centre_m: [1.0, 1.5, 0.1]\n"
      "    half_extents_m: [0.1, 0.1, 0.1]\n"
      "    material: wall\n"
      "  - centre_m: [1.15, 1.5, 0.1]\n"
      "    yaw_deg: 0\n"
      "    half_extents_m: [0.1, 0.1, 0.1]\n"
      "    material: wall\n";
  ErrorFor(Replace(small_, "spheres:\n", boxes + "spheres:\n"),
           {"boxes[0] (line", "and boxes[1] (line", "overlap by 50.0 mm"});
  // Touching boxes are fine.
  EXPECT_NO_THROW(LoadSceneConfig(Write(Replace(
      small_, "spheres:\n",
      Replace(boxes, "[1.15, 1.5, 0.1]", "[1.2, 1.5, 0.1]") + "spheres:\n"))));
}

TEST_F(SceneFileTest, EveryFindingIsListed) {
  std::string text = Replace(small_, "centre_m: [1.98, 1.60, 1.20]",
                             "centre_m: [1.90, 1.60, 1.20]");
  text = Replace(text, "centre_m: [1.55, 1.98, 0.90]",
                 "centre_m: [1.55, 1.90, 0.90]");
  const std::string m =
      ErrorFor(text, {"2 problems", "spheres[0] (line", "spheres[1] (line"});
  (void)m;
}

// ValidateSceneGeometry on scenes built in code.
Scene Corner() {
  Scene s;
  s.materials.push_back({"grey"});
  Rectangle floor;  // z = 0, facing +z
  floor.centre_in_world = Eigen::Vector3d(1, 1, 0);
  floor.half_u_m = floor.half_v_m = 1;
  s.rectangles.push_back(floor);
  Rectangle wall;  // x = 2, facing -x
  wall.centre_in_world = Eigen::Vector3d(2, 1, 1);
  wall.u_axis = Eigen::Vector3d::UnitZ();
  wall.v_axis = Eigen::Vector3d::UnitY();
  wall.half_u_m = wall.half_v_m = 1;
  s.rectangles.push_back(wall);
  return s;
}

TEST(ValidateSceneGeometry, SoundCornerHasNoFindings) {
  Scene s = Corner();
  s.spheres.push_back({Eigen::Vector3d(1.98, 1, 1), 0.02, 0});
  Box box;
  box.world_from_box =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 1, 0.1));
  box.half_extents_m = Eigen::Vector3d(0.1, 0.1, 0.1);
  s.boxes.push_back(box);
  Cylinder tin;  // on the box
  tin.base_in_world = Eigen::Vector3d(1, 1, 0.2);
  s.cylinders.push_back(tin);
  s.spheres.push_back({Eigen::Vector3d(1, 1.05, 0.42), 0.02, 0});  // on the tin
  EXPECT_THAT(ValidateSceneGeometry(s, {Eigen::Vector3d(0.5, 0.5, 1)}),
              IsEmpty());
}

TEST(ValidateSceneGeometry, FindsEachKindOfProblem) {
  const Eigen::Vector3d sensor(0.5, 0.5, 1);
  {
    Scene s = Corner();  // centre inside a box
    Box box;
    box.world_from_box =
        Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 1, 0.1));
    s.boxes.push_back(box);
    s.spheres.push_back({Eigen::Vector3d(1, 1, 0.15), 0.02, 0});
    EXPECT_THAT(Joined(ValidateSceneGeometry(s, {sensor})),
                HasSubstr("spheres[0]: centre inside boxes[0]"));
  }
  {
    Scene s = Corner();  // a box through the wall
    Box box;
    box.world_from_box =
        Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1.95, 1, 0.1));
    s.boxes.push_back(box);
    EXPECT_THAT(Joined(ValidateSceneGeometry(s, {sensor})),
                HasSubstr("boxes[0] passes 50.0 mm through rectangles[1]"));
  }
  {
    Scene s = Corner();  // turned boxes overlapping at a corner
    Box a, b;
    a.world_from_box =
        Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 1, 0.1));
    b.world_from_box = Rigid3d::FromAngleAxis(Eigen::Vector3d(0, 0, M_PI / 4),
                                              Eigen::Vector3d(1.23, 1, 0.1));
    s.boxes = {a, b};
    // 0.1 + 0.1 * sqrt(2) - 0.23 = 11.4 mm along x.
    EXPECT_THAT(Joined(ValidateSceneGeometry(s, {sensor})),
                HasSubstr("boxes[0] and boxes[1] overlap by 11.4 mm"));
    s.boxes[1].world_from_box.translation.x() = 1.26;
    EXPECT_THAT(ValidateSceneGeometry(s, {sensor}), IsEmpty());
  }
  {
    Scene s = Corner();  // a tin sunk into a box
    Box box;
    box.world_from_box =
        Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 1, 0.1));
    s.boxes.push_back(box);
    Cylinder tin;
    tin.base_in_world = Eigen::Vector3d(1, 1, 0.15);
    s.cylinders.push_back(tin);
    EXPECT_THAT(Joined(ValidateSceneGeometry(s, {sensor})),
                HasSubstr("cylinders[0] and boxes[0] overlap"));
  }
  {
    Scene s = Corner();  // two balls in one place, on the floor
    s.spheres.push_back({Eigen::Vector3d(1, 1, 0.02), 0.02, 0});
    s.spheres.push_back({Eigen::Vector3d(1.03, 1, 0.02), 0.02, 0});
    EXPECT_THAT(Joined(ValidateSceneGeometry(s, {sensor})),
                HasSubstr("spheres[0] and spheres[1] overlap by 10.0 mm"));
  }
  {
    Scene s = Corner();  // sensors: inside a ball, behind the wall
    s.spheres.push_back({Eigen::Vector3d(1, 1, 0.02), 0.02, 0});
    const std::string findings = Joined(ValidateSceneGeometry(
        s, {Eigen::Vector3d(1, 1, 0.03), Eigen::Vector3d(2.5, 1, 1)},
        SceneGeometryOptions{1e-3, {"lidar", "right camera"}, nullptr}));
    EXPECT_THAT(findings,
                AllOf(HasSubstr("lidar at (1.000, 1.000, 0.030) m is inside "
                                "spheres[0]"),
                      HasSubstr("right camera at (2.500, 1.000, 1.000) m is "
                                "outside the room (behind rectangles[1]")));
  }
  {
    Scene s = Corner();  // values a loader would reject
    s.rectangles[1].u_axis = Eigen::Vector3d(0, 0, 2);
    s.spheres.push_back({Eigen::Vector3d(1, 1, 0.02), -0.02, 3});
    const std::string findings = Joined(ValidateSceneGeometry(s, {}));
    EXPECT_THAT(findings, AllOf(HasSubstr("rectangles[1]: u_axis and v_axis"),
                                HasSubstr("spheres[0]: material index 3"),
                                HasSubstr("spheres[0]: radius_m")));
  }
}

TEST(ValidateBoardPoses, BoardThroughWallOrBox) {
  Scene s = Corner();
  Box box;
  box.world_from_box =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 1, 0.1));
  s.boxes.push_back(box);
  TargetSpec chess;
  chess.rows = 6;
  chess.cols = 9;
  chess.square_size_m = 0.04;
  // Facing +x (board z along -x), upright; printed area 0.48 x 0.36 m.
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d::UnitY();
  r.col(1) = -Eigen::Vector3d::UnitZ();
  r.col(2) = -Eigen::Vector3d::UnitX();
  const auto pose_at = [&](const Eigen::Vector3d& centre) {
    const Eigen::Vector3d centre_in_board(0.16, 0.1, 0);
    return Rigid3d(Eigen::Quaterniond(r), centre - r * centre_in_board);
  };
  // In free space; 0.1 m into the wall along y (the wall is x = 2: the
  // board's edge reaches x = 2 only when the board faces along y) ...
  const Rigid3d free = pose_at(Eigen::Vector3d(1.0, 1.0, 1.0));
  const Rigid3d in_box = pose_at(Eigen::Vector3d(1.0, 1.0, 0.3));
  EXPECT_THAT(ValidateBoardPoses(s, chess, {free}), IsEmpty());
  EXPECT_THAT(Joined(ValidateBoardPoses(s, chess, {free, in_box})),
              HasSubstr("board pose 1 (centre (1.000, 1.000, 0.300) m) "
                        "passes 80.0 mm through boxes[0]"));
  // ... and turned to face along y, its edge 10 cm past the wall.
  Eigen::Matrix3d turned;
  turned.col(0) = Eigen::Vector3d::UnitX();
  turned.col(1) = -Eigen::Vector3d::UnitZ();
  turned.col(2) = Eigen::Vector3d::UnitY();
  const Rigid3d through_wall(
      Eigen::Quaterniond(turned),
      Eigen::Vector3d(1.86, 1, 1) - turned * Eigen::Vector3d(0.16, 0.1, 0));
  EXPECT_THAT(Joined(ValidateBoardPoses(s, chess, {through_wall})),
              HasSubstr("passes 100.0 mm through rectangles[1]"));
}

}  // namespace
}  // namespace mmcal
