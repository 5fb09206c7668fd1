// Design sweep specs (pipeline/design_sweep.h): a good spec read with its
// paths beside it, every kind of bad spec refused with the file, the key
// and what was expected, the designs of the ball and image-noise
// properties against what they promise (DesignFilesOf), and every example
// spec of configs/sweeps/ read.
#include "pipeline/design_sweep.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "pipeline/perturbation_sweep.h"
#include "tests/spec_file_test.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

class DesignSweepSpecTest : public SpecFileTest {
 protected:
  void Load(const std::string& path) override { LoadDesignSweepSpec(path); }
};

constexpr const char* kHead =
    "kind: design\nscene: ../scenes/lab_static.yaml\nrig: ../rig_paper.yaml\n";

TEST_F(DesignSweepSpecTest, GoodSpecIsRead) {
  const std::string path =
      Write(std::string(kHead) +
            "property: num_balls\nvalues: [3, 5, 8]\nseeds: 4\n"
            "first_seed: 7\nscans_per_stop: 2\nviews: 12\n");
  const DesignSweepSpec s = LoadDesignSweepSpec(path);
  EXPECT_EQ(s.property, "num_balls");
  ASSERT_EQ(s.values.size(), 3u);
  EXPECT_EQ(s.values[1], 5.0);
  EXPECT_EQ(s.seeds, 4);
  EXPECT_EQ(s.first_seed, 7u);
  EXPECT_EQ(s.base.scans_per_stop, 2);
  EXPECT_EQ(s.base.max_board_views, 12);
  EXPECT_FALSE(s.base.compare_offset_model);  // the default
  // Relative paths are beside the spec file.
  EXPECT_EQ(fs::path(s.base.scene_path), dir_ / "../scenes/lab_static.yaml");
}

TEST_F(DesignSweepSpecTest, OffsetModelComparisonOverTheMountScale) {
  const DesignSweepSpec s = LoadDesignSweepSpec(
      Write(std::string(kHead) +
            "property: axis_mount_scale\nvalues: [0, 0.5, 1.5]\n"
            "compare_offset_model: true\n"));
  EXPECT_EQ(s.property, "axis_mount_scale");
  EXPECT_TRUE(s.base.compare_offset_model);
  ASSERT_EQ(s.values.size(), 3u);
  EXPECT_EQ(s.values[2], 1.5);
}

TEST_F(DesignSweepSpecTest, BadSpecsNameTheFileTheKeyAndWhatWasExpected) {
  struct Case {
    std::string body, key, expected;
  };
  const std::vector<Case> cases = {
      {"property: num_bals\nvalues: [3]\n", "property", "one of num_balls"},
      {"property: num_balls\nvalues: []\n", "values", "1 to 1000 integers"},
      {"property: num_balls\nvalues: [0, 3]\n", "values[0]",
       "integers in [3, 1000]"},
      {"property: num_balls\nvalues: [3, 4.5]\n", "values[1]", "integers"},
      {"property: tape_sigma_m\nvalues: [-0.001]\n", "values[0]",
       "numbers in [0, 0.05]"},
      {"property: num_balls\nvalues: [3]\nseeds: 0\n", "seeds",
       "an integer in [1, 10000]"},
      {"property: num_balls\nvalues: [3]\nseed: 4\n", "seed", "one of"},
      {"property: num_balls\n", "values", "1 to 1000"},
      {"property: axis_mount_scale\nvalues: [-0.5]\n", "values[0]",
       "numbers in [0, 5]"},
      {"property: ball_radius_m\nvalues: [0.02, -0.01]\n", "values[1]",
       "numbers in [0.005, 0.2]"},
      {"property: ball_spread_scale\nvalues: [0]\n", "values[0]",
       "numbers in [0.1, 3]"},
      {"property: num_balls\nvalues: [3]\ncompare_offset_model: maybe\n",
       "compare_offset_model", "true or false"},
  };
  for (const Case& c : cases) {
    ExpectRefusal(std::string(kHead) + c.body, c.key, c.expected);
  }
  const std::string kind =
      Refusal("kind: perturbation\nproperty: num_balls\nvalues: [3]\n");
  EXPECT_NE(kind.find("'kind'"), std::string::npos) << kind;
  EXPECT_NE(kind.find("design"), std::string::npos) << kind;
}

// Every design spec of configs/sweeps/ (the examples docs/sensitivity.md
// names) is read: its property known, its values within the property's
// limits.
TEST(DesignSweepExamples, EveryExampleSpecIsRead) {
  int design_specs = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(MMCAL_SOURCE_DIR) /
                                                  "configs" / "sweeps")) {
    const std::string path = entry.path().string();
    if (entry.path().extension() != ".yaml") continue;
    if (SweepSpecKind(path) != "design") continue;
    ++design_specs;
    EXPECT_NO_THROW(LoadDesignSweepSpec(path)) << path;
  }
  // num_balls, axis_offset, offset_model, rig_distance, ball_radius,
  // ball_spread, image_noise.
  EXPECT_GE(design_specs, 7);
}

// The distance from a ball's centre to the nearest room rectangle's plane
// over which it lies, metres (+inf when it lies over none).
double DistanceToItsWall(const Scene& scene, const Sphere& ball) {
  double best = INFINITY;
  for (const Rectangle& wall : scene.rectangles) {
    const Eigen::Vector3d q = ball.centre_in_world - wall.centre_in_world;
    if (std::abs(q.dot(wall.u_axis)) > wall.half_u_m ||
        std::abs(q.dot(wall.v_axis)) > wall.half_v_m) {
      continue;
    }
    best = std::min(best, std::abs(q.dot(wall.Normal().normalized())));
  }
  return best;
}

constexpr double kGeometryToleranceM = 1e-9;

std::string Configs() { return std::string(MMCAL_SOURCE_DIR) + "/configs"; }

// configs/scenes/test_small.yaml (a ball on the floor, one on each of two
// walls) with two more balls on its east wall (x = 2 m; y and z in
// [0, 2] m), written once for the suite; the base of each spec.
class DesignFilesTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() /
                        ("mmcal_design_files_" + std::to_string(::getpid())));
    fs::create_directories(*dir_);
    const RigConfig rig = LoadRig(Configs() + "/rig_paper.yaml");
    base_ = new SceneConfig(
        LoadSceneConfig(Configs() + "/scenes/test_small.yaml", rig));
    Sphere ball = base_->scene.spheres[0];  // on the east wall
    for (const Eigen::Vector2d& yz :
         {Eigen::Vector2d(1.20, 1.50), Eigen::Vector2d(1.40, 0.80)}) {
      ball.centre_in_world.tail<2>() = yz;
      base_->scene.spheres.push_back(ball);
    }
    SaveScene(*base_, (*dir_ / "scene.yaml").string());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete base_;
  }
  static DesignSweepSpec SpecOf(const std::string& property, double value) {
    DesignSweepSpec spec;
    spec.path = "spec.yaml";
    spec.base.scene_path = (*dir_ / "scene.yaml").string();
    spec.base.rig_path = Configs() + "/rig_paper.yaml";
    spec.property = property;
    spec.values = {value};
    return spec;
  }
  // The balls of the east wall: the first and the two added.
  static constexpr int kEastBalls[3] = {0, 3, 4};
  static fs::path* dir_;
  static SceneConfig* base_;
};

fs::path* DesignFilesTest::dir_ = nullptr;
SceneConfig* DesignFilesTest::base_ = nullptr;

// Every ball gets the radius and still touches its wall (or the floor).
TEST_F(DesignFilesTest, BallRadiusKeepsEveryBallOnItsWall) {
  const DesignFiles big = DesignFilesOf(SpecOf("ball_radius_m", 0.035), 0);
  const std::vector<Sphere>& before = base_->scene.spheres;
  ASSERT_EQ(big.scene.scene.spheres.size(), before.size());
  for (size_t i = 0; i < before.size(); ++i) {
    const Sphere& after = big.scene.scene.spheres[i];
    EXPECT_NEAR(DistanceToItsWall(base_->scene, before[i]), before[i].radius_m,
                kGeometryToleranceM)
        << i;
    EXPECT_EQ(after.radius_m, 0.035);
    EXPECT_NEAR(DistanceToItsWall(big.scene.scene, after), 0.035,
                kGeometryToleranceM)
        << i;
    // Moved along the normal only: 15 mm.
    EXPECT_NEAR((after.centre_in_world - before[i].centre_in_world).norm(),
                0.015, kGeometryToleranceM)
        << i;
  }
}

// The balls of a wall 1.5 times as far apart, as far from the wall as
// before; the ball alone on its wall does not move.
TEST_F(DesignFilesTest, BallSpreadScalesTheDistancesOnEachWall) {
  const DesignFiles spread = DesignFilesOf(SpecOf("ball_spread_scale", 1.5), 0);
  const std::vector<Sphere>& a = base_->scene.spheres;
  const std::vector<Sphere>& b = spread.scene.scene.spheres;
  ASSERT_EQ(a.size(), b.size());
  for (int i : kEastBalls) {
    EXPECT_NEAR(b[i].centre_in_world.x(), a[i].centre_in_world.x(),
                kGeometryToleranceM);
    for (int j : kEastBalls) {
      EXPECT_NEAR((b[i].centre_in_world - b[j].centre_in_world).norm(),
                  1.5 * (a[i].centre_in_world - a[j].centre_in_world).norm(),
                  kGeometryToleranceM)
          << i << ", " << j;
    }
  }
  EXPECT_EQ(b[1].centre_in_world, a[1].centre_in_world);  // north wall
}

// The photon noise's variance at every grey level times s^2, the
// saturation level kept.
TEST_F(DesignFilesTest, ImageNoiseScaleScalesTheNoiseAtEveryLevel) {
  const CameraRealism a = LoadRig(Configs() + "/rig_paper.yaml").camera_realism;
  const CameraRealism b =
      DesignFilesOf(SpecOf("image_noise_scale", 3), 0).rig.camera_realism;
  ASSERT_EQ(b.sensor_noise, SensorNoiseModel::kPhoton);
  const auto variance = [](const CameraRealism& r, double level) {
    return r.gain_dn_per_e * level +
           std::pow(r.gain_dn_per_e * r.read_noise_e, 2);
  };
  for (double level : {0.0, 10.0, 100.0, 250.0}) {
    EXPECT_NEAR(variance(b, level), 9 * variance(a, level),
                1e-12 * (1 + variance(b, level)))
        << level;
  }
  EXPECT_NEAR(b.full_well_e * b.gain_dn_per_e, a.full_well_e * a.gain_dn_per_e,
              1e-9);
}

// Values the scene or the rig cannot take, named with what was expected.
TEST_F(DesignFilesTest, ValuesTheCaptureCannotTakeAreRefused) {
  const auto refusal = [](const DesignSweepSpec& spec) {
    try {
      DesignFilesOf(spec, 0);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  // 3 x: the ball at y = 1.6 m would sit at y = 2.0 m, the wall's edge.
  const std::string off_wall = refusal(SpecOf("ball_spread_scale", 3));
  EXPECT_NE(off_wall.find("'values[0]'"), std::string::npos) << off_wall;
  EXPECT_NE(off_wall.find("would leave its wall"), std::string::npos)
      << off_wall;
  DesignSweepSpec gaussian = SpecOf("image_noise_scale", 2);
  gaussian.base.rig_path = Configs() + "/rig_paper_clean.yaml";
  const std::string no_photons = refusal(gaussian);
  EXPECT_NE(no_photons.find("photon sensor noise"), std::string::npos)
      << no_photons;
}

}  // namespace
}  // namespace mmcal
