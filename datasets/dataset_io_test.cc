// Tests of the dataset layout (dataset.yaml and the presence check) and of
// the ball-distance file: round trips, and one bad input per rejected
// condition, each an InputError naming the file and the field.
#include "datasets/dataset_io.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

class DatasetIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("mmcal_dataset_io_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& relative, const std::string& text) {
    const fs::path p = dir_ / relative;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
    return p.string();
  }

  // A layout with every part present (empty files: only presence is
  // checked) and `pairs` board pairs.
  void MakeLayout(int pairs, bool reference, bool truth) {
    DatasetInfo info;
    info.synthetic = true;
    info.seed = 7;
    info.scene_file = "configs/scenes/test_small.yaml";
    info.scene_hash = "fnv1a64:0123456789abcdef";
    info.board_pairs = pairs;
    info.reference_cloud = reference;
    info.truth = truth;
    Write(kDatasetFile, SerializeDatasetInfo(info));
    Write(kDatasetTargetFile, "");
    for (int i = 0; i < pairs; ++i) {
      Write(std::string(kDatasetBoardsLeftDir) + "/" + BoardImageName(i), "");
      Write(std::string(kDatasetBoardsRightDir) + "/" + BoardImageName(i), "");
    }
    Write(kDatasetSceneLeftImage, "");
    Write(kDatasetSceneRightImage, "");
    Write(kDatasetSweepFile, "");
    Write(kDatasetBallDistancesFile, "");
    if (reference) Write(kDatasetReferenceCloudFile, "");
    if (truth) Write(kDatasetTruthFile, "");
  }

  // The message of the InputError `f` throws ("" if none).
  template <typename F>
  static std::string ErrorOf(F f) {
    try {
      f();
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(DatasetIoTest, BoardImageNames) {
  EXPECT_EQ(BoardImageName(0), "board_000.png");
  EXPECT_EQ(BoardImageName(42), "board_042.png");
  EXPECT_EQ(BoardImageName(1234), "board_1234.png");
}

TEST_F(DatasetIoTest, DatasetInfoRoundTrip) {
  DatasetInfo info;
  info.synthetic = true;
  info.seed = 18446744073709551615ULL;
  info.scene_file = "configs/scenes/lab_static.yaml";
  info.scene_hash = "fnv1a64:00000000deadbeef";
  info.rig_file = "configs/rig_paper.yaml";
  info.rig_hash = "fnv1a64:0123456789abcdef";
  info.board_pairs = 30;
  info.reference_cloud = true;
  info.truth = true;
  const std::string text = SerializeDatasetInfo(info);
  EXPECT_THAT(text, HasSubstr("format: mmcal-dataset"));
  EXPECT_THAT(text, HasSubstr("format_version: 1"));
  const DatasetInfo back = ReadDatasetInfo(Write("d.yaml", text));
  EXPECT_EQ(back.synthetic, info.synthetic);
  EXPECT_EQ(back.seed, info.seed);
  EXPECT_EQ(back.scene_file, info.scene_file);
  EXPECT_EQ(back.scene_hash, info.scene_hash);
  EXPECT_EQ(back.rig_file, info.rig_file);
  EXPECT_EQ(back.rig_hash, info.rig_hash);
  EXPECT_EQ(back.board_pairs, 30);
  EXPECT_TRUE(back.reference_cloud);
  EXPECT_TRUE(back.truth);
  EXPECT_EQ(SerializeDatasetInfo(back), text);

  // A real capture: no seed, no sources.
  DatasetInfo real;
  real.board_pairs = 12;
  const DatasetInfo real_back =
      ReadDatasetInfo(Write("r.yaml", SerializeDatasetInfo(real)));
  EXPECT_FALSE(real_back.synthetic);
  EXPECT_TRUE(real_back.scene_file.empty());
  EXPECT_EQ(real_back.board_pairs, 12);
}

TEST_F(DatasetIoTest, DatasetInfoErrors) {
  const std::string good =
      "format: mmcal-dataset\nformat_version: 1\nsynthetic: false\n"
      "contents: {board_pairs: 3, reference_cloud: false, truth: false}\n";
  EXPECT_NO_THROW(ReadDatasetInfo(Write("ok.yaml", good)));
  EXPECT_THAT(ErrorOf([&] {
                ReadDatasetInfo(Write("v.yaml",
                                      "format: mmcal-dataset\nformat_version: "
                                      "3\nsynthetic: false\ncontents: "
                                      "{board_pairs: 3, reference_cloud: "
                                      "false, truth: false}\n"));
              }),
              AllOf(HasSubstr("v.yaml"), HasSubstr("'format_version'")));
  EXPECT_THAT(ErrorOf([&] {
                ReadDatasetInfo(Write("n.yaml",
                                      "format: mmcal-dataset\nformat_version: "
                                      "1\nsynthetic: false\ncontents: "
                                      "{board_pairs: -1, reference_cloud: "
                                      "false, truth: false}\n"));
              }),
              AllOf(HasSubstr("n.yaml"), HasSubstr("'contents.board_pairs'")));
  EXPECT_THAT(
      ErrorOf([&] { ReadDatasetInfo(Write("u.yaml", good + "extra: 1\n")); }),
      AllOf(HasSubstr("u.yaml"), HasSubstr("'extra'")));
  EXPECT_THAT(
      ErrorOf([&] { ReadDatasetInfo(Write("f.yaml", "format: something\n")); }),
      AllOf(HasSubstr("f.yaml"), HasSubstr("'format'")));
}

TEST_F(DatasetIoTest, ProvenanceRoundTripsInFormatVersion2) {
  DatasetInfo info;
  info.board_pairs = 4;
  DatasetProvenance p;
  p.tool = "mmcal import 0.1.0";
  p.bags = {{"a.bag", "ros1", 2046316892ULL}, {"b_dir", "rosbag2-sqlite3", 7}};
  p.bags_start_ns = 1700000000015000000LL;
  p.sweep_time_origin_ns = 1700000006000000000LL;
  p.time_source = "header";
  p.topics = {{"scan", "/scan"}, {"servo", "/tilt_controller/state"}};
  p.servo = {{"sign", "1"}, {"units", "rad"}, {"joint", ""}};
  p.windows_s = {{"boards", {0.0, 95.5}}, {"sweep", {110.25, 400.0}}};
  p.scene_time_s = 102.5;
  p.counts = {{"scans_kept", 1025}, {"ranges_nan", 0}};
  info.provenance = p;
  const std::string text = SerializeDatasetInfo(info);
  EXPECT_THAT(text, HasSubstr("format_version: 2"));
  const DatasetInfo back = ReadDatasetInfo(Write("p.yaml", text));
  ASSERT_TRUE(back.provenance.has_value());
  const DatasetProvenance& q = *back.provenance;
  EXPECT_EQ(q.tool, p.tool);
  ASSERT_EQ(q.bags.size(), 2u);
  EXPECT_EQ(q.bags[0].path, "a.bag");
  EXPECT_EQ(q.bags[0].bytes, 2046316892ULL);
  EXPECT_EQ(q.bags[1].format, "rosbag2-sqlite3");
  EXPECT_EQ(q.bags_start_ns, p.bags_start_ns);
  EXPECT_EQ(q.sweep_time_origin_ns, p.sweep_time_origin_ns);
  EXPECT_EQ(q.topics, p.topics);
  EXPECT_EQ(q.servo, p.servo);
  EXPECT_EQ(q.windows_s, p.windows_s);
  EXPECT_EQ(q.scene_time_s, 102.5);
  EXPECT_EQ(q.counts, p.counts);
  EXPECT_EQ(SerializeDatasetInfo(back), text);

  // Without provenance: version 1, as before.
  info.provenance.reset();
  EXPECT_THAT(SerializeDatasetInfo(info), HasSubstr("format_version: 1"));
  // A provenance block needs version 2; its keys are checked.
  std::string v1 = text;
  v1.replace(v1.find("format_version: 2"), 17, "format_version: 1");
  EXPECT_THAT(ErrorOf([&] { ReadDatasetInfo(Write("v1.yaml", v1)); }),
              AllOf(HasSubstr("v1.yaml"), HasSubstr("'provenance'")));
  std::string bad = text;
  bad.replace(bad.find("time_source: header"), 19, "time_source: clock");
  EXPECT_THAT(
      ErrorOf([&] { ReadDatasetInfo(Write("t.yaml", bad)); }),
      AllOf(HasSubstr("t.yaml"), HasSubstr("'provenance.time_source'")));
  bad = text;
  bad.replace(bad.find("scans_kept: 1025"), 16, "scans_kept: -3");
  EXPECT_THAT(
      ErrorOf([&] { ReadDatasetInfo(Write("c.yaml", bad)); }),
      AllOf(HasSubstr("c.yaml"), HasSubstr("'provenance.counts.scans_kept'")));
}

TEST_F(DatasetIoTest, LayoutWithEveryPart) {
  MakeLayout(3, true, true);
  const Dataset d = ReadDatasetLayout(dir_.string());
  EXPECT_EQ(d.info.board_pairs, 3);
  ASSERT_EQ(d.board_left_images.size(), 3u);
  ASSERT_EQ(d.board_right_images.size(), 3u);
  EXPECT_EQ(d.board_left_images[2],
            (dir_ / "boards/left/board_002.png").string());
  EXPECT_EQ(d.board_right_images[0],
            (dir_ / "boards/right/board_000.png").string());
  EXPECT_EQ(d.sweep_file, (dir_ / "lidar/sweep.sweep").string());
  EXPECT_EQ(d.scene_left_image, (dir_ / "scene/left.png").string());
  EXPECT_EQ(d.ball_distances_file, (dir_ / "ball_distances.yaml").string());
  EXPECT_EQ(d.reference_cloud_file,
            (dir_ / "reference/reference.ply").string());
  EXPECT_EQ(d.truth_file, (dir_ / "truth.yaml").string());
  EXPECT_EQ(d.target_file, (dir_ / "target.yaml").string());
}

TEST_F(DatasetIoTest, OptionalPartsMayBeAbsent) {
  MakeLayout(0, false, false);
  fs::remove(dir_ / kDatasetTargetFile);
  const Dataset d = ReadDatasetLayout(dir_.string());
  EXPECT_TRUE(d.board_left_images.empty());
  EXPECT_TRUE(d.target_file.empty());
  EXPECT_TRUE(d.reference_cloud_file.empty());
  EXPECT_TRUE(d.truth_file.empty());
}

TEST_F(DatasetIoTest, MissingSweepNamesTheFileAndWhatItShouldBe) {
  MakeLayout(2, true, true);
  fs::remove(dir_ / kDatasetSweepFile);
  const std::string message =
      ErrorOf([&] { ReadDatasetLayout(dir_.string()); });
  EXPECT_THAT(message,
              AllOf(HasSubstr((dir_ / "lidar/sweep.sweep").string()),
                    HasSubstr("'lidar_sweep'"), HasSubstr("the lidar sweep"),
                    HasSubstr("no such file")));
}

TEST_F(DatasetIoTest, EveryMissingPartIsNamed) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {kDatasetFile, "'dataset.yaml'"},
      {kDatasetTargetFile, "'contents.board_pairs'"},
      {"boards/right/board_001.png", "right image of board pair 1"},
      {"boards/left/board_000.png", "left image of board pair 0"},
      {kDatasetSceneLeftImage, "'scene_pair'"},
      {kDatasetSceneRightImage, "right camera's image"},
      {kDatasetBallDistancesFile, "'ball_distances'"},
      {kDatasetReferenceCloudFile, "'contents.reference_cloud'"},
      {kDatasetTruthFile, "'contents.truth'"},
  };
  for (const auto& [file, field] : cases) {
    fs::remove_all(dir_);
    MakeLayout(2, true, true);
    fs::remove(dir_ / file);
    const std::string message =
        ErrorOf([&] { ReadDatasetLayout(dir_.string()); });
    EXPECT_THAT(message, AllOf(HasSubstr((dir_ / file).string()),
                               HasSubstr(field), HasSubstr("no such file")))
        << file;
  }
  // A directory where a file should be.
  fs::remove_all(dir_);
  MakeLayout(1, false, false);
  fs::remove(dir_ / kDatasetSweepFile);
  fs::create_directories(dir_ / kDatasetSweepFile);
  EXPECT_THAT(ErrorOf([&] { ReadDatasetLayout(dir_.string()); }),
              HasSubstr("not a regular file"));
  EXPECT_THAT(ErrorOf([&] { ReadDatasetLayout((dir_ / "nope").string()); }),
              HasSubstr("no such directory"));
}

BallTape ThreeBalls() {
  BallTape d;
  d.num_balls = 3;
  d.distances = {{0, 1, 0.31234567890123456, 0.001},
                 {0, 2, 0.5, 0.002},
                 {2, 1, 0.25, 0.001}};
  return d;
}

TEST_F(DatasetIoTest, BallDistancesRoundTrip) {
  const BallTape d = ThreeBalls();
  const std::string path = (dir_ / "b.yaml").string();
  WriteBallDistances(path, d);
  const BallTape back = ReadBallDistances(path);
  EXPECT_EQ(back.num_balls, 3);
  ASSERT_EQ(back.distances.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(back.distances[i].ball_i, d.distances[i].ball_i);
    EXPECT_EQ(back.distances[i].ball_j, d.distances[i].ball_j);
    EXPECT_EQ(back.distances[i].distance_m, d.distances[i].distance_m);
    EXPECT_EQ(back.distances[i].sigma_m, d.distances[i].sigma_m);
  }
  EXPECT_EQ(SerializeBallDistances(back), SerializeBallDistances(d));
}

// A file of eight balls with one measurement line replaced.
std::string EightBalls(const std::string& measurement) {
  return "format: mmcal-ball-distances\nformat_version: 1\nnum_balls: 8\n"
         "distances:\n"
         "  - {ids: [0, 1], distance_m: 0.3, sigma_m: 0.001}\n"
         "  - " +
         measurement + "\n";
}

TEST_F(DatasetIoTest, BallDistanceErrorsNameTheFileAndTheField) {
  struct Case {
    std::string measurement, field, detail;
  };
  const std::vector<Case> cases = {
      {"{ids: [3, 9], distance_m: 0.3, sigma_m: 0.001}", "'distances[1].ids'",
       "ball 9, which does not exist"},
      {"{ids: [-1, 2], distance_m: 0.3, sigma_m: 0.001}", "'distances[1].ids'",
       "ball -1"},
      {"{ids: [2, 2], distance_m: 0.3, sigma_m: 0.001}", "'distances[1].ids'",
       "ball 2 twice"},
      {"{ids: [1, 0], distance_m: 0.3, sigma_m: 0.001}", "'distances[1].ids'",
       "again"},
      {"{ids: [1, 2, 3], distance_m: 0.3, sigma_m: 0.001}",
       "'distances[1].ids'", "3 values"},
      {"{ids: [1, x], distance_m: 0.3, sigma_m: 0.001}", "'distances[1].ids'",
       "'x'"},
      {"{ids: [1, 2], distance_m: -0.3, sigma_m: 0.001}",
       "'distances[1].distance_m'", "-0.3"},
      {"{ids: [1, 2], distance_m: .nan, sigma_m: 0.001}",
       "'distances[1].distance_m'", "nan"},
      {"{ids: [1, 2], distance_m: .inf, sigma_m: 0.001}",
       "'distances[1].distance_m'", "inf"},
      {"{ids: [1, 2], distance_m: 0, sigma_m: 0.001}",
       "'distances[1].distance_m'", "positive"},
      {"{ids: [1, 2], distance_m: 0.3, sigma_m: 0}", "'distances[1].sigma_m'",
       "positive"},
      {"{ids: [1, 2], distance_m: 0.3}", "'distances[1].sigma_m'",
       "field missing"},
      {"{ids: [1, 2], distance_m: 0.3, sigma_m: 0.001, note: x}",
       "'distances[1].note'", "unknown field"},
  };
  for (const Case& c : cases) {
    const std::string path = Write("balls.yaml", EightBalls(c.measurement));
    const std::string message = ErrorOf([&] { ReadBallDistances(path); });
    EXPECT_THAT(message,
                AllOf(HasSubstr(path), HasSubstr(c.field), HasSubstr(c.detail)))
        << c.measurement;
  }
  EXPECT_NO_THROW(ReadBallDistances(
      Write("ok.yaml", EightBalls("{ids: [7, 2], distance_m: 0.3, "
                                  "sigma_m: 0.001}"))));
  EXPECT_THAT(ErrorOf([&] {
                ReadBallDistances(
                    Write("n.yaml",
                          "format: mmcal-ball-distances\nformat_version: 1\n"
                          "num_balls: 0\ndistances: []\n"));
              }),
              HasSubstr("'num_balls'"));
  EXPECT_THAT(ErrorOf([&] {
                ReadBallDistances(Write(
                    "f.yaml", "format: mmcal-truth\nformat_version: 1\n"));
              }),
              AllOf(HasSubstr("f.yaml"), HasSubstr("'format'"),
                    HasSubstr("mmcal-ball-distances")));
  EXPECT_THAT(
      ErrorOf([&] { ReadBallDistances((dir_ / "missing.yaml").string()); }),
      HasSubstr("missing.yaml"));
}

TEST_F(DatasetIoTest, FileHash) {
  const std::string a = Write("a", "hello");
  const std::string b = Write("b", "hellp");
  // FNV-1a 64 of "hello".
  EXPECT_EQ(FileHashFnv1a64(a), "fnv1a64:a430d84680aabd0b");
  EXPECT_NE(FileHashFnv1a64(a), FileHashFnv1a64(b));
  EXPECT_THROW(FileHashFnv1a64((dir_ / "none").string()), InputError);
}

}  // namespace
}  // namespace mmcal
