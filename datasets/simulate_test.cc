// Tests of SimulateDataset on the small test scene with reduced options
// (its two board poses, a narrow sweep, a coarse reference cloud):
// the same seed gives the same bytes in every file, another seed changes
// every random file; the dataset reads back through ReadDatasetLayout and
// the file readers; truth.yaml round-trips; the reference cloud lies on the
// scene's surfaces once mapped ref -> world with the truth; bad dataset
// files are InputErrors naming the file and the field; and the output is
// all-or-nothing (a failure leaves nothing, a foreign directory is not
// replaced, a dataset is).
#include "datasets/simulate.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "calib/lidar/sweep.h"
#include "datasets/dataset_io.h"
#include "datasets/reference_cloud.h"
#include "datasets/scene_config.h"
#include "datasets/truth.h"

namespace mmcal {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

const std::string kConfigs = std::string(MMCAL_SOURCE_DIR) + "/configs";

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in),
                     std::istreambuf_iterator<char>());
}

void WriteText(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

// Relative path -> bytes of every file under dir.
std::map<std::string, std::string> Files(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) {
      out[fs::relative(e.path(), dir).string()] = ReadBytes(e.path());
    }
  }
  return out;
}

// Entries of `parent` whose name starts with `prefix` (leftovers).
std::vector<std::string> Siblings(const fs::path& parent,
                                  const std::string& prefix) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(parent)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(prefix, 0) == 0) out.push_back(name);
  }
  return out;
}

SimulateOptions SmallOptions(const fs::path& out, uint64_t seed) {
  SimulateOptions o;
  o.scene_path = kConfigs + "/scenes/test_small.yaml";
  o.rig_path = kConfigs + "/rig_paper.yaml";
  o.out_dir = out.string();
  o.seed = seed;
  o.num_threads = 2;
  o.board_render.supersampling = 2;
  o.scene_render.shadows = false;
  o.lidar.sweep_start_rad = -20 * M_PI / 180;
  o.lidar.sweep_end_rad = 20 * M_PI / 180;
  o.lidar.step_counts = 16;
  o.reference.max_spacing_m = 0.01;
  return o;
}

template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// Each TEST runs in a process of its own under ctest, so the datasets are
// made on first use: "a" (seed 7, with its progress lines), "b" (seed 7
// again) and "c" (seed 8).
class SimulateTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() /
                         ("mmcal_simulate_test_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    fs::create_directories(*root_);
    progress_lines_ = new std::vector<std::string>();
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete progress_lines_;
  }
  // The dataset `name` ("a", "b" or "c"), made if it is not there yet.
  static fs::path Made(const std::string& name) {
    const fs::path dir = *root_ / name;
    if (fs::exists(dir)) return dir;
    SimulateOptions o = SmallOptions(dir, name == "c" ? 8 : 7);
    if (name == "a") {
      o.progress = [](const std::string& line) {
        std::printf("%s\n", line.c_str());
        progress_lines_->push_back(line);
      };
    }
    SimulateTimings t;
    SimulateDataset(o, &t);
    std::printf("dataset %s: %.2f s, %lld bytes\n", name.c_str(), t.total_s,
                static_cast<long long>(t.bytes_written));
    return dir;
  }
  static fs::path* root_;
  static std::vector<std::string>* progress_lines_;
};

fs::path* SimulateTest::root_ = nullptr;
std::vector<std::string>* SimulateTest::progress_lines_ = nullptr;

TEST_F(SimulateTest, LayoutAndProgress) {
  const std::map<std::string, std::string> a = Files(Made("a"));
  std::set<std::string> names;
  for (const auto& [name, bytes] : a) {
    names.insert(name);
    EXPECT_FALSE(bytes.empty()) << name;
  }
  const std::set<std::string> expected = {"dataset.yaml",
                                          "target.yaml",
                                          "boards/left/board_000.png",
                                          "boards/left/board_001.png",
                                          "boards/right/board_000.png",
                                          "boards/right/board_001.png",
                                          "scene/left.png",
                                          "scene/right.png",
                                          "lidar/sweep.sweep",
                                          "ball_distances.yaml",
                                          "reference/reference.ply",
                                          "truth.yaml"};
  EXPECT_EQ(names, expected);
  ASSERT_EQ(progress_lines_->size(), 7u);
  for (int i = 0; i < 7; ++i) {
    EXPECT_THAT(
        (*progress_lines_)[i],
        AllOf(HasSubstr("[" + std::to_string(i + 1) + "/7]"), HasSubstr(" s")));
  }
  // test_small's explicit poses: the board images the detector may miss,
  // each named with its camera and why (BoardViewProblem).
  EXPECT_THAT((*progress_lines_)[0],
              AllOf(HasSubstr("\n  board_000.png, left camera: the detector "
                              "may not find the board: 33 of 54 corners "
                              "outside the image"),
                    HasSubstr("\n  board_001.png, left camera: the detector "
                              "may not find the board: seen at 76.9 deg from "
                              "the line of sight")));
  EXPECT_TRUE(Siblings(*root_, "a.tmp.").empty());
}

TEST_F(SimulateTest, SameSeedSameBytesInEveryFile) {
  const auto a = Files(Made("a"));
  const auto b = Files(Made("b"));
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(bytes == b.at(name)) << name << " differs";
  }
}

TEST_F(SimulateTest, AnotherSeedChangesEveryRandomFile) {
  const auto a = Files(Made("a"));
  const auto c = Files(Made("c"));
  ASSERT_EQ(a.size(), c.size());
  for (const auto& [name, bytes] : a) {
    if (name == "target.yaml") {
      EXPECT_EQ(bytes, c.at(name));  // not random
    } else {
      EXPECT_NE(bytes, c.at(name)) << name << " does not depend on the seed";
    }
  }
}

// `text` with its one `from` replaced by `to` (a failure if not once).
std::string Replaced(std::string text, const std::string& from,
                     const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  EXPECT_EQ(text.find(from, at + 1), std::string::npos) << from;
  return at == std::string::npos ? text : text.replace(at, from.size(), to);
}

// BoardPairsKey names what the board pairs are made from and nothing else
// (the design sweeps share a stereo calibration on it): a scene with a ball
// fewer and a rig with another lidar mount give the key of "a", its board
// images byte for byte and other tape distances; another seed, another
// view count or a blurred lens give another key. (The files are edited as
// text: a scene or rig written back by SaveScene or SaveRig may round a
// pose in its last bit, which changes the key, rightly.)
TEST_F(SimulateTest, BoardPairsKeyNamesWhatTheBoardsAreMadeFrom) {
  const SimulateOptions a = SmallOptions(*root_ / "a", 7);
  const fs::path files = *root_ / "key_files";
  fs::create_directories(files);
  const std::string scene =
      Replaced(ReadBytes(a.scene_path), "../targets/", kConfigs + "/targets/");
  WriteText(files / "scene.yaml",
            Replaced(scene,
                     "  - centre_m: [1.70, 1.70, 0.02]\n"
                     "    radius_m: 0.02\n    material: ball\n",
                     ""));
  const std::string rig = ReadBytes(a.rig_path);
  WriteText(files / "rig.yaml",
            Replaced(rig, "translation_m: [0.0095, 0.0, -0.0073]",
                     "translation_m: [0.0135, 0.0, -0.0103]"));
  WriteText(files / "blurred_rig.yaml",
            Replaced(rig, "sigma_centre_px: 0.7, sigma_corner_px: 1.2",
                     "sigma_centre_px: 1.2, sigma_corner_px: 1.7"));

  SimulateOptions d = SmallOptions(*root_ / "d", 7);
  d.scene_path = (files / "scene.yaml").string();
  d.rig_path = (files / "rig.yaml").string();
  EXPECT_EQ(BoardPairsKey(a), BoardPairsKey(d));
  SimulateDataset(d);
  const auto in_a = Files(Made("a"));
  const auto in_d = Files(*root_ / "d");
  int board_images = 0;
  for (const auto& [name, bytes] : in_a) {
    if (name.rfind("boards/", 0) != 0) continue;
    ++board_images;
    ASSERT_TRUE(in_d.count(name)) << name;
    EXPECT_TRUE(bytes == in_d.at(name)) << name << " differs";
  }
  EXPECT_EQ(board_images, 4);  // two views
  EXPECT_FALSE(in_a.at(kDatasetBallDistancesFile) ==
               in_d.at(kDatasetBallDistancesFile));

  SimulateOptions other = a;
  other.seed = 8;
  EXPECT_NE(BoardPairsKey(a), BoardPairsKey(other));
  other = a;
  other.max_board_views = 1;
  EXPECT_NE(BoardPairsKey(a), BoardPairsKey(other));
  other = a;
  other.rig_path = (files / "blurred_rig.yaml").string();
  EXPECT_NE(BoardPairsKey(a), BoardPairsKey(other));
}

TEST_F(SimulateTest, ReadsBackWithTheTruth) {
  const Dataset d = ReadDatasetLayout(Made("a").string());
  EXPECT_TRUE(d.info.synthetic);
  EXPECT_EQ(d.info.seed, 7u);
  EXPECT_EQ(d.info.board_pairs, 2);
  EXPECT_EQ(d.info.scene_file, kConfigs + "/scenes/test_small.yaml");
  EXPECT_EQ(d.info.scene_hash, FileHashFnv1a64(d.info.scene_file));
  EXPECT_TRUE(d.info.reference_cloud);
  EXPECT_FALSE(d.truth_file.empty());
  EXPECT_EQ(LoadTargetSpec(d.target_file).NumCorners(), 54);

  const DatasetTruth truth = ReadTruth(d.truth_file);
  const RigConfig rig = LoadRig(kConfigs + "/rig_paper.yaml");
  const SceneConfig scene =
      LoadSceneConfig(kConfigs + "/scenes/test_small.yaml", rig);
  EXPECT_EQ(truth.seed, 7u);
  EXPECT_EQ(truth.rig.stereo.left.params, rig.stereo.left.params);
  EXPECT_LT(
      (truth.world_from_cloud.translation - scene.world_from_cloud.translation)
          .norm(),
      1e-15);
  ASSERT_EQ(truth.balls.size(), 3u);
  ASSERT_EQ(truth.left_from_board.size(), 2u);
  const std::vector<Rigid3d> world_from_board = BoardPosesInWorld(scene, rig);
  for (int i = 0; i < 2; ++i) {
    const Rigid3d expected =
        Inverse(truth.WorldFromLeft()) * world_from_board[i];
    EXPECT_LT(
        (truth.left_from_board[i].translation - expected.translation).norm(),
        1e-12);
  }
  EXPECT_EQ(truth.sweep_start_counts, rig.servo.RadToCounts(-20 * M_PI / 180));
  EXPECT_EQ(truth.sweep_step_counts, 16);

  // The truth round trip: what was read, written and read again.
  const fs::path copy = *root_ / "truth_copy.yaml";
  WriteTruth(copy.string(), truth);
  const DatasetTruth again = ReadTruth(copy.string());
  EXPECT_EQ(again.balls.size(), truth.balls.size());
  EXPECT_EQ(again.balls[2].centre_in_cloud, truth.balls[2].centre_in_cloud);
  EXPECT_LT(RotationAngleBetween(again.ref_from_cloud.rotation,
                                 truth.ref_from_cloud.rotation),
            1e-15);

  // Ball distances: all three pairs, within 5 sigma of the truth.
  const BallTape tape = ReadBallDistances(d.ball_distances_file);
  EXPECT_EQ(tape.num_balls, 3);
  ASSERT_EQ(tape.distances.size(), 3u);
  for (const TapeDistance& m : tape.distances) {
    const double true_m = (truth.balls[m.ball_i].centre_in_world -
                           truth.balls[m.ball_j].centre_in_world)
                              .norm();
    EXPECT_NEAR(m.distance_m, true_m, 5 * m.sigma_m);
    EXPECT_NE(m.distance_m, true_m);
  }

  const Sweep sweep = ReadSweep(d.sweep_file);
  EXPECT_EQ(sweep.NumBeams(), 683);
  EXPECT_EQ(static_cast<int>(sweep.scans.size()),
            (truth.sweep_end_counts - truth.sweep_start_counts) / 16 + 1);
}

TEST_F(SimulateTest, ReferenceCloudOnTheSurfacesInTheRefFrame) {
  const Dataset d = ReadDatasetLayout(Made("a").string());
  const DatasetTruth truth = ReadTruth(d.truth_file);
  const Scene scene = LoadScene(kConfigs + "/scenes/test_small.yaml");
  const ReferenceCloud cloud = ReadReferenceCloud(d.reference_cloud_file);
  ASSERT_GT(cloud.size(), 10000u);
  const Rigid3d world_from_ref = Inverse(truth.RefFromWorld());
  double worst = 0;
  int off_without_ref = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p_in_ref = cloud.points_in_ref[i].cast<double>();
    worst = std::max(worst, DistanceToScene(scene, world_from_ref * p_in_ref));
    // Read as if it were in the cloud frame, it is cm off the surfaces.
    off_without_ref +=
        DistanceToScene(scene, truth.world_from_cloud * p_in_ref) > 0.01;
  }
  std::printf(
      "%zu points, farthest %.3f mm from a surface; %.1f %% more than "
      "1 cm off without ref_from_cloud\n",
      cloud.size(), worst * 1e3, 100.0 * off_without_ref / cloud.size());
  EXPECT_LT(worst, 5 * truth.reference_noise_sigma_m);
  EXPECT_GT(off_without_ref, static_cast<int>(cloud.size() / 2));
}

TEST_F(SimulateTest, BadDatasetFilesNameTheFileAndTheField) {
  const fs::path d = *root_ / "d";
  fs::remove_all(d);
  fs::copy(Made("a"), d, fs::copy_options::recursive);
  const std::string tape = (d / kDatasetBallDistancesFile).string();
  const std::string good = ReadBytes(tape);
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
  };
  // A ball that does not exist (3 balls: ids 0-2), a negative and a NaN
  // distance.
  WriteText(tape, with("ids: [0, 1]", "ids: [0, 9]"));
  EXPECT_THAT(ErrorOf([&] { ReadBallDistances(tape); }),
              AllOf(HasSubstr(tape), HasSubstr("'distances[0].ids'"),
                    HasSubstr("ball 9, which does not exist")));
  WriteText(tape, with("distance_m: ", "distance_m: -"));
  EXPECT_THAT(ErrorOf([&] { ReadBallDistances(tape); }),
              AllOf(HasSubstr(tape), HasSubstr("'distances[0].distance_m'")));
  std::string nan = good;
  const size_t at = nan.find("distance_m: ") + 12;
  nan.replace(at, nan.find(',', at) - at, ".nan");
  WriteText(tape, nan);
  EXPECT_THAT(ErrorOf([&] { ReadBallDistances(tape); }),
              AllOf(HasSubstr(tape), HasSubstr("'distances[0].distance_m'"),
                    HasSubstr(".nan")));

  // The sweep file missing.
  fs::remove(d / kDatasetSweepFile);
  EXPECT_THAT(ErrorOf([&] { ReadDatasetLayout(d.string()); }),
              AllOf(HasSubstr((d / "lidar/sweep.sweep").string()),
                    HasSubstr("'lidar_sweep'"), HasSubstr("the lidar sweep"),
                    HasSubstr("no such file")));
  fs::remove_all(d);
}

TEST_F(SimulateTest, OutputIsAllOrNothing) {
  // A failure after the first step (here: the progress callback throws)
  // leaves neither the output nor the staging directory.
  const fs::path e = *root_ / "e";
  SimulateOptions o = SmallOptions(e, 7);
  o.reference_cloud = false;
  o.progress = [](const std::string& line) {
    if (line.rfind("[2/7]", 0) == 0) throw InputError("interrupted");
  };
  EXPECT_THAT(ErrorOf([&] { SimulateDataset(o); }), HasSubstr("interrupted"));
  EXPECT_FALSE(fs::exists(e));
  EXPECT_TRUE(Siblings(*root_, "e.tmp.").empty());

  // A bad rig file: nothing written either.
  o = SmallOptions(e, 7);
  o.rig_path = kConfigs + "/no_such_rig.yaml";
  EXPECT_THAT(ErrorOf([&] { SimulateDataset(o); }),
              HasSubstr("no_such_rig.yaml"));
  EXPECT_FALSE(fs::exists(e));

  // A directory holding other files is refused and kept.
  fs::create_directories(e);
  WriteText(e / "notes.txt", "mine");
  o = SmallOptions(e, 7);
  EXPECT_THAT(ErrorOf([&] { SimulateDataset(o); }), HasSubstr("not a dataset"));
  EXPECT_EQ(ReadBytes(e / "notes.txt"), "mine");
  EXPECT_EQ(Files(e).size(), 1u);

  // An empty directory is filled; without board pairs there is no target
  // and the layout still reads.
  fs::remove_all(e);
  fs::create_directories(e);
  o = SmallOptions(e, 7);
  o.max_board_views = 0;
  o.reference_cloud = false;
  SimulateDataset(o);
  const Dataset bare = ReadDatasetLayout(e.string());
  EXPECT_EQ(bare.info.board_pairs, 0);
  EXPECT_FALSE(bare.info.reference_cloud);
  EXPECT_TRUE(bare.target_file.empty());
  EXPECT_FALSE(fs::exists(e / kDatasetTargetFile));
  EXPECT_FALSE(fs::exists(e / "reference"));
  EXPECT_FALSE(fs::exists(e / "boards"));
  EXPECT_TRUE(ReadTruth(bare.truth_file).left_from_board.empty());

  // A dataset is replaced: a stray file in it disappears, and the new one
  // has the same bytes as the first run with the seed.
  fs::remove_all(e);
  fs::copy(Made("a"), e, fs::copy_options::recursive);
  const auto before = Files(e);
  WriteText(e / "stray.txt", "x");
  o = SmallOptions(e, 7);
  SimulateDataset(o);
  EXPECT_TRUE(Files(e) == before);
  EXPECT_TRUE(Siblings(*root_, "e.old.").empty());
  EXPECT_TRUE(Siblings(*root_, "e.tmp.").empty());
  fs::remove_all(e);
}

}  // namespace
}  // namespace mmcal
