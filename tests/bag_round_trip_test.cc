// The round trip simulate -> bag -> import -> calibrate (docs/bags.md,
// "Importing a capture"; pipeline/bag_export.h, pipeline/bag_import.h) on a
// reduced lab: configs/scenes/lab_static.yaml seen by the clean rig
// (configs/rig_paper_clean.yaml), 8 board pairs, a sweep of +-45 deg in
// 2-count steps, 1 scan a stop, no reference cloud.
//  - Stop-and-go: `mmcal export-bag` (ROS 1, lz4) and `mmcal import` as a
//    user runs them, and the same in-process for MCAP (zstd, CDR) and
//    rosbag2 sqlite3: the three imports hold the same sweep, byte for byte,
//    and the direct dataset's images pixel for pixel; the calibration of the
//    ROS 1 import (`mmcal calibrate`'s job, which also shows that a capture
//    without truth.yaml and reference calibrates) is the direct dataset's
//    within kStopAndGoSigmas of each parameter's reported sigma (the
//    stereo pair, the axis offset, the extrinsic).
//  - Continuous: the same lab swept continuously, written with the servo's
//    stamps 10 ms ahead of the lidar's and imported with that offset: within
//    kContinuousSigmas of the direct dataset (the stereo stage given).
//  - Bad bags through `mmcal import`: truncated, no scan topic, a servo
//    topic over half the sweep, images of two sizes, a corrupt lz4 chunk:
//    exit 1, the message names the file, the topic or record and what was
//    expected, and nothing is written; a board phase without still poses
//    exits 3, nothing written.
//  - DISABLED_ (run by hand, docs/bags.md): the default lab in every format
//    and continuously with and without the offset; a 2 GB bag's import under
//    /usr/bin/time -v.
// Fixed seeds; the datasets are simulated once for the suite.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "calib/bag/bag.h"
#include "calib/bag/messages.h"
#include "calib/lidar/sweep.h"
#include "datasets/lidar_simulator.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/simulate.h"
#include "pipeline/bag_export.h"
#include "pipeline/bag_import.h"
#include "pipeline/chain.h"
#include "pipeline/truth_errors.h"
#include "tests/cli_support.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing_cli::Contains;
using testing_cli::RunMmcal;

const std::string kConfigs = std::string(MMCAL_SOURCE_DIR) + "/configs";

// The import's calibration against the direct dataset's, per parameter, in
// the direct calibration's reported sigma (acceptance of issue 17).
constexpr double kStopAndGoSigmas = 0.1;
constexpr double kContinuousSigmas = 1.0;
// The servo's clock offset of the continuous round trip, seconds.
constexpr double kServoClockOffsetS = 0.010;
// float32 of the LaserScan message: the beam angles' rounding, rad.
constexpr double kFloatAngleRad = 2.5e-7;
// The continuous import's servo angles at the first and last beams against
// the direct sweep's (the encoder's readings there), MX-28T counts: both
// are rounded to counts, so they differ by up to a count.
constexpr double kContinuousMaxCounts = 1.0;
// Imported without the offset, the angles lag by the servo's rate times the
// offset: 2 counts a 0.1 s scan, 0.2 counts in 10 ms; with it, the mean
// difference is within this of 0 (and without it of the lag).
constexpr double kLagCounts = 0.2;
constexpr double kOffsetMeanCounts = 0.05;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// One parameter's difference, import minus direct, in the direct's sigma.
struct Difference {
  std::string name;
  double sigmas = 0.0;
};

// Every coordinate of every block the direct run calibrated (stereo,
// axis, extrinsic: pipeline/truth_errors.h), both against the same truth,
// so the difference of their errors is the difference of the estimates.
std::vector<Difference> Differences(const ChainResult& direct,
                                    const ChainResult& imported,
                                    const DatasetTruth& truth) {
  const std::vector<BlockTruthError> a = BlockErrorsAgainstTruth(direct, truth);
  const std::vector<BlockTruthError> b =
      BlockErrorsAgainstTruth(imported, truth);
  std::vector<Difference> out;
  for (const BlockTruthError& da : a) {
    for (const BlockTruthError& db : b) {
      if (db.block != da.block) continue;
      for (int i = 0; i < da.Dof(); ++i) {
        for (int j = 0; j < db.Dof(); ++j) {
          if (db.names[j] != da.names[i]) continue;
          const double sigma = std::sqrt(da.covariance(i, i));
          out.push_back({da.block + "." + da.names[i],
                         (db.error(j) - da.error(i)) / sigma});
        }
      }
    }
  }
  return out;
}

struct AngleDifference {
  double mean_counts = 0.0, max_counts = 0.0;
};

// The servo angles at the first and last beam of each scan, import minus
// direct, in encoder counts (the same scans in both).
AngleDifference ServoAngleDifference(const Sweep& direct, const Sweep& import) {
  AngleDifference d;
  const double count = 2 * M_PI / direct.servo_counts_per_turn;
  EXPECT_EQ(direct.scans.size(), import.scans.size());
  const size_t n = std::min(direct.scans.size(), import.scans.size());
  for (size_t k = 0; k < n; ++k) {
    for (const double e : {import.scans[k].servo_angle_start_rad -
                               direct.scans[k].servo_angle_start_rad,
                           import.scans[k].servo_angle_end_rad -
                               direct.scans[k].servo_angle_end_rad}) {
      d.mean_counts += e / count / (2.0 * n);
      d.max_counts = std::max(d.max_counts, std::abs(e / count));
    }
  }
  return d;
}

// Prints the table and returns the largest |difference|.
double PrintDifferences(const std::string& title,
                        const std::vector<Difference>& d) {
  double worst = 0.0;
  std::printf("%s: import minus direct, in sigmas\n", title.c_str());
  for (const Difference& x : d) {
    std::printf("  %-40s %+.4f\n", x.name.c_str(), x.sigmas);
    worst = std::max(worst, std::abs(x.sigmas));
  }
  std::printf("  largest |difference| %.4f sigma over %zu parameters\n", worst,
              d.size());
  return worst;
}

ChainOptions QuietChain(std::shared_ptr<const StereoStage> stereo = nullptr) {
  ChainOptions o;
  o.threads = 2;
  o.progress = false;
  o.paper_mode_too = false;
  o.given_stereo = std::move(stereo);
  return o;
}

// The images of two datasets are equal pixel for pixel.
void ExpectSameImages(const Dataset& a, const Dataset& b) {
  ASSERT_EQ(a.board_left_images.size(), b.board_left_images.size());
  std::vector<std::pair<std::string, std::string>> files = {
      {a.scene_left_image, b.scene_left_image},
      {a.scene_right_image, b.scene_right_image}};
  for (size_t i = 0; i < a.board_left_images.size(); ++i) {
    files.push_back({a.board_left_images[i], b.board_left_images[i]});
    files.push_back({a.board_right_images[i], b.board_right_images[i]});
  }
  for (const auto& [x, y] : files) {
    const cv::Mat ix = cv::imread(x, cv::IMREAD_UNCHANGED);
    const cv::Mat iy = cv::imread(y, cv::IMREAD_UNCHANGED);
    ASSERT_EQ(ix.type(), iy.type()) << y;
    ASSERT_EQ(ix.size(), iy.size()) << y;
    EXPECT_EQ(cv::norm(ix, iy, cv::NORM_INF), 0.0) << x << " vs " << y;
  }
}

class BagRoundTrip : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ =
        new fs::path(fs::temp_directory_path() /
                     ("mmcal_bag_round_trip_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    fs::create_directories(*root_);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
    delete direct_;
    delete inputs_;
  }
  static std::string Path(const std::string& name) {
    return (*root_ / name).string();
  }
  // The reduced lab, simulated and calibrated once for the suite.
  static void Direct() {
    if (direct_ != nullptr) return;
    SimulateOptions o;
    o.scene_path = kConfigs + "/scenes/lab_static.yaml";
    o.rig_path = kConfigs + "/rig_paper_clean.yaml";
    o.out_dir = Path("direct");
    o.seed = 17;
    o.max_board_views = 8;
    o.lidar.sweep_start_rad = -M_PI / 4;
    o.lidar.sweep_end_rad = M_PI / 4;
    o.reference_cloud = false;
    SimulateDataset(o, nullptr);
    inputs_ = new DatasetInputs(LoadDatasetInputs(Path("direct")));
    direct_ = new ChainResult(RunChain(*inputs_, QuietChain()));
    ASSERT_EQ(direct_->status, 0) << direct_->message;
  }
  // `mmcal export-bag` of the direct dataset (ROS 1, lz4), once.
  static std::string Ros1Bag() {
    Direct();
    const std::string bag = Path("round_trip.bag");
    if (fs::exists(bag)) return bag;
    const testing_cli::RunResult run =
        RunMmcal("export-bag", {"--dataset", Path("direct"), "--out", bag,
                                "--format", "ros1", "--compression", "lz4"});
    EXPECT_EQ(run.exit_code, 0) << run.output;
    return bag;
  }
  static BagImportOptions ImportOptions(const std::string& bag,
                                        const std::string& out) {
    BagImportOptions o;
    o.bags = {bag};
    o.out_dir = Path(out);
    o.target_file = Path("direct/target.yaml");
    o.ball_distances_file = Path("direct/ball_distances.yaml");
    return o;
  }
  static std::vector<std::string> ImportFlags(const std::string& bag,
                                              const std::string& out) {
    return {"--bag",
            bag,
            "--out",
            Path(out),
            "--target",
            Path("direct/target.yaml"),
            "--ball_distances",
            Path("direct/ball_distances.yaml")};
  }

  static fs::path* root_;
  static DatasetInputs* inputs_;
  static ChainResult* direct_;
};

fs::path* BagRoundTrip::root_ = nullptr;
DatasetInputs* BagRoundTrip::inputs_ = nullptr;
ChainResult* BagRoundTrip::direct_ = nullptr;

TEST_F(BagRoundTrip, StopAndGoInEveryFormatCalibratesAsTheDirectDataset) {
  Direct();
  // ROS 1 through the commands.
  const std::string bag = Ros1Bag();
  const testing_cli::RunResult info = RunMmcal("bag-info", {"--bag", bag});
  ASSERT_EQ(info.exit_code, 0) << info.output;
  EXPECT_THAT(info.output, HasSubstr("dynamixel_msgs/JointState"));
  EXPECT_THAT(info.output, HasSubstr("  servo: /tilt_controller/state"));
  EXPECT_THAT(info.output, HasSubstr("  left: /mynteye/left/image_mono"));
  const testing_cli::RunResult run =
      RunMmcal("import", ImportFlags(bag, "import_ros1"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("8 still poses"));
  EXPECT_THAT(run.output, HasSubstr("MB/s"));

  // MCAP and rosbag2 sqlite3 in-process.
  for (const auto& [format, compression, name] :
       {std::tuple{BagFormat::kMcap, "zstd", "mcap"},
        std::tuple{BagFormat::kRosbag2Sqlite, "", "sqlite"}}) {
    SCOPED_TRACE(name);
    BagExportOptions e;
    e.dataset_dir = Path("direct");
    e.out_path = Path(std::string("round_trip_") + name);
    e.bag.format = format;
    e.bag.compression = compression;
    e.bag.mcap_serialization = Serialization::kCdr;
    const BagExportSummary written = ExportDatasetAsBag(e);
    EXPECT_GT(written.messages.at("/dynamixel_workbench/joint_states"), 0);
    const BagImportSummary s =
        ImportBags(ImportOptions(e.out_path, std::string("import_") + name));
    ASSERT_TRUE(s.usable) << s.message;
    EXPECT_EQ(s.provenance.servo.at("type"), "sensor_msgs/JointState");
    EXPECT_EQ(
        ReadAll(Path(std::string("import_") + name + "/lidar/sweep.sweep")),
        ReadAll(Path("import_ros1/lidar/sweep.sweep")));
  }

  // The import holds the direct dataset's data: its images pixel for pixel,
  // its sweep but for the float32 of the beam angles and the stamps' ns.
  const Dataset imported = ReadDatasetLayout(Path("import_ros1"));
  EXPECT_FALSE(imported.info.truth);
  EXPECT_TRUE(imported.reference_cloud_file.empty());
  ExpectSameImages(inputs_->layout, imported);
  const Sweep sweep = ReadSweep(imported.sweep_file);
  const Sweep& direct_sweep = inputs_->sweep;
  ASSERT_EQ(sweep.scans.size(), direct_sweep.scans.size());
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    const SweepScan& a = direct_sweep.scans[k];
    const SweepScan& b = sweep.scans[k];
    ASSERT_EQ(b.servo_angle_start_rad, a.servo_angle_start_rad) << k;
    ASSERT_EQ(b.servo_angle_end_rad, a.servo_angle_end_rad) << k;
    ASSERT_EQ(b.servo_counts_start, a.servo_counts_start) << k;
    ASSERT_NEAR(b.timestamp_s, a.timestamp_s, 1e-6) << k;
    ASSERT_NEAR(b.angle_min_rad, a.angle_min_rad, kFloatAngleRad) << k;
    ASSERT_NEAR(b.angle_increment_rad, a.angle_increment_rad, 1e-9) << k;
    ASSERT_EQ(b.ranges_m, a.ranges_m) << k;
  }

  // `mmcal calibrate`'s job on the import (no truth, no reference).
  CalibrateJobOptions job;
  job.dataset = Path("import_ros1");
  job.out = Path("calibrated_ros1");
  job.progress = false;
  job.paper_mode_too = false;
  ChainResult r;
  ASSERT_EQ(RunCalibrateJob(job, &r), 0) << r.message;
  EXPECT_TRUE(fs::is_regular_file(Path("calibrated_ros1/extrinsic.yaml")));
  EXPECT_TRUE(fs::is_regular_file(Path("calibrated_ros1/report.html")));
  EXPECT_FALSE(fs::exists(Path("calibrated_ros1/evaluation.yaml")));
  const std::vector<Difference> d = Differences(*direct_, r, *inputs_->truth);
  EXPECT_GE(d.size(), 29u);  // 2 x (4 + 4) + 6 stereo, 4 axis, 6 extrinsic
  EXPECT_LE(PrintDifferences("stop-and-go, ROS 1 lz4", d), kStopAndGoSigmas);
}

TEST_F(BagRoundTrip, AContinuousSweepWithAServoClockOffsetCalibratesAsDirect) {
  Direct();
  // The lab swept continuously: the direct dataset with its sweep replaced.
  const std::string dir = Path("continuous");
  fs::copy(Path("direct"), dir, fs::copy_options::recursive);
  const RigConfig rig = LoadRig(kConfigs + "/rig_paper_clean.yaml");
  const SceneConfig scene =
      LoadSceneConfig(kConfigs + "/scenes/lab_static.yaml", rig);
  LidarSimOptions lidar;
  lidar.lidar = rig.lidar;
  lidar.servo = rig.servo;
  lidar.sweep_start_rad = -M_PI / 4;
  lidar.sweep_end_rad = M_PI / 4;
  lidar.continuous = true;
  lidar.seed = 23;
  lidar.num_threads = 2;
  WriteSweep(dir + "/lidar/sweep.sweep",
             SimulateSweep(scene.scene, scene.world_from_cloud,
                           rig.servo_from_lidar, lidar));
  const DatasetInputs inputs = LoadDatasetInputs(dir);
  const auto stereo = std::make_shared<const StereoStage>(direct_->stereo);
  const ChainResult direct = RunChain(inputs, QuietChain(stereo));
  ASSERT_EQ(direct.status, 0) << direct.message;

  BagExportOptions e;
  e.dataset_dir = dir;
  e.out_path = Path("continuous.bag");
  e.bag.compression = "lz4";
  e.servo_stamp_offset_s = kServoClockOffsetS;
  ExportDatasetAsBag(e);
  BagImportOptions o = ImportOptions(e.out_path, "import_continuous");
  o.config.servo.stamp_offset_s = kServoClockOffsetS;
  const BagImportSummary s = ImportBags(o);
  ASSERT_TRUE(s.usable) << s.message;
  EXPECT_EQ(s.provenance.counts.at("moving_scans"),
            static_cast<int64_t>(inputs.sweep.scans.size()));
  EXPECT_EQ(s.provenance.counts.at("stops"), 0);
  const DatasetInputs imported = LoadDatasetInputs(Path("import_continuous"));
  ExpectSameImages(inputs.layout, imported.layout);
  const AngleDifference quantised =
      ServoAngleDifference(inputs.sweep, imported.sweep);
  EXPECT_LE(quantised.max_counts, kContinuousMaxCounts);
  // The offset itself, on readings that are not rounded to counts (a
  // reading rounded to whole counts, 0.4 counts a sample apart, hides a
  // 0.2-count lag): imported with it the angles are the direct sweep's on
  // average; without it they lag by the rate times the offset.
  e.out_path = Path("continuous_fine.bag");
  e.servo_quantise = false;
  ExportDatasetAsBag(e);
  o.bags = {e.out_path};
  o.out_dir = Path("import_fine");
  ImportBags(o);
  const AngleDifference with_offset = ServoAngleDifference(
      inputs.sweep, ReadSweep(o.out_dir + "/lidar/sweep.sweep"));
  o.config.servo.stamp_offset_s = 0.0;
  o.out_dir = Path("import_fine_no_offset");
  ImportBags(o);
  const AngleDifference without_offset = ServoAngleDifference(
      inputs.sweep, ReadSweep(o.out_dir + "/lidar/sweep.sweep"));
  std::printf(
      "continuous import's servo angles minus the direct sweep's, counts: "
      "readings in counts, with the offset: mean %+.4f, max %.4f; readings "
      "not rounded, with the offset: mean %+.4f, max %.4f; without it: mean "
      "%+.4f, max %.4f\n",
      quantised.mean_counts, quantised.max_counts, with_offset.mean_counts,
      with_offset.max_counts, without_offset.mean_counts,
      without_offset.max_counts);
  EXPECT_LE(std::abs(with_offset.mean_counts), kOffsetMeanCounts);
  EXPECT_NEAR(without_offset.mean_counts, -kLagCounts, kOffsetMeanCounts);
  const ChainResult r = RunChain(imported, QuietChain(stereo));
  ASSERT_EQ(r.status, 0) << r.message;
  const std::vector<Difference> d = Differences(direct, r, *inputs.truth);
  EXPECT_GE(d.size(), 10u);  // 4 axis, 6 extrinsic (the stereo is given)
  EXPECT_LE(PrintDifferences("continuous, servo stamps 10 ms ahead, imported "
                             "with the offset",
                             d),
            kContinuousSigmas);
}

// A copy of `in` with each message passed through `edit`, which may drop it
// (return false) or change its bytes.
void Rewrite(
    const std::string& in, const std::string& out,
    const std::function<bool(const std::string& topic, int64_t receive_ns,
                             int index, std::string* bytes)>& edit) {
  std::unique_ptr<BagReader> reader = OpenBag(in);
  BagWriteOptions options;
  std::unique_ptr<BagWriter> writer = CreateBag(out, options);
  std::map<std::string, int> index;
  std::set<std::string> added;
  const std::vector<TopicInfo> topics = reader->Topics();
  reader->ForEachMessage({}, [&](const std::string& topic, int64_t t,
                                 ByteSpan data) {
    std::string bytes = data.ToString();
    if (!edit(topic, t, index[topic]++, &bytes)) return;
    if (added.insert(topic).second) {
      for (const TopicInfo& info : topics) {
        if (info.name == topic) {
          writer->AddTopic({topic, info.type, info.md5sum, info.definition});
        }
      }
    }
    writer->Write(topic, t, ByteSpan(bytes));
  });
  writer->Close();
}

TEST_F(BagRoundTrip, BadBagsExitOneNamingWhatWasExpectedAndWriteNothing) {
  const std::string bag = Ros1Bag();
  const std::unique_ptr<BagReader> reader = OpenBag(bag);
  int64_t sweep_mid_ns = 0;
  for (const TopicInfo& t : reader->Topics()) {
    if (t.name == "/scan") {
      sweep_mid_ns =
          t.first_stamp_ns + (t.last_stamp_ns - t.first_stamp_ns) / 2;
    }
  }
  const std::string bytes = ReadAll(bag);
  WriteAll(Path("cut.bag"), bytes.substr(0, bytes.size() / 2));
  std::string corrupt = bytes;
  {
    // The middle of the first chunk's lz4 data (after the 13-byte magic
    // and the 4104-byte bag header record, the chunk's header).
    const size_t chunk = 13 + 4104;
    uint32_t header, length;
    std::memcpy(&header, corrupt.data() + chunk, 4);
    const size_t data = chunk + 4 + header + 4;
    std::memcpy(&length, corrupt.data() + data - 4, 4);
    for (size_t k = 0; k < 8; ++k) corrupt[data + length / 2 + k] ^= 0x5a;
  }
  WriteAll(Path("corrupt.bag"), corrupt);
  Rewrite(bag, Path("noscan.bag"),
          [](const std::string& topic, int64_t, int, std::string*) {
            return topic != "/scan";
          });
  Rewrite(bag, Path("halfservo.bag"),
          [&](const std::string& topic, int64_t t, int, std::string*) {
            return topic != "/tilt_controller/state" || t < sweep_mid_ns;
          });
  Rewrite(bag, Path("sizes.bag"),
          [](const std::string& topic, int64_t, int i, std::string* b) {
            if (topic != "/mynteye/right/image_mono" || i != 6) return true;
            ImageMsg m;
            Decode(ByteSpan(*b), Serialization::kRos1, "", &m);
            m.width_px /= 2;
            m.height_px /= 2;
            m.step_bytes /= 2;
            m.data.resize(static_cast<size_t>(m.step_bytes) * m.height_px);
            *b = Encode(m, Serialization::kRos1);
            return true;
          });
  const struct {
    const char* bag;
    std::vector<std::string> expected;
  } cases[] = {
      {"cut.bag", {"cut.bag: ", "at offset", "truncated"}},
      {"corrupt.bag",
       {"corrupt.bag: chunk record at offset 4117", "'lz4 data'",
        "expected a valid lz4 stream"}},
      {"noscan.bag",
       {"noscan.bag: field 'topics.scan'", "a sensor_msgs/LaserScan topic",
        "none among the bags' topics"}},
      {"halfservo.bag",
       {"halfservo.bag: topic '/tilt_controller/state'", "'servo samples'",
        "never extrapolated"}},
      {"sizes.bag",
       {"sizes.bag: topic '/mynteye/right/image_mono' message 6",
        "'image size'", "1280x720 like", "got 640x360"}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.bag);
    const testing_cli::RunResult run =
        RunMmcal("import", ImportFlags(Path(c.bag), "bad_out"));
    EXPECT_EQ(run.exit_code, testing_cli::kExitBadInput) << run.output;
    EXPECT_THAT(run.output, HasSubstr("mmcal: "));
    std::printf("%s", run.output.substr(run.output.rfind("mmcal: ")).c_str());
    for (const std::string& part : c.expected) {
      EXPECT_THAT(run.output, HasSubstr(part)) << run.output;
    }
  }
  // A board phase without a pose held still: exit 3.
  const testing_cli::RunResult moving = RunMmcal(
      "export-bag", {"--dataset", Path("direct"), "--out", Path("moving.bag"),
                     "--hold_frames", "1", "--progress=false"});
  ASSERT_EQ(moving.exit_code, 0) << moving.output;
  const testing_cli::RunResult run =
      RunMmcal("import", ImportFlags(Path("moving.bag"), "bad_out"));
  EXPECT_EQ(run.exit_code, testing_cli::kExitSolveRefused) << run.output;
  EXPECT_THAT(run.output, HasSubstr("no still board pose"));
  EXPECT_THAT(run.output, HasSubstr("no output written"));
  for (const auto& entry : fs::directory_iterator(*root_)) {
    EXPECT_EQ(entry.path().filename().string().rfind("bad_out", 0),
              std::string::npos)
        << entry.path();
  }
}

// ---------------------------------------------------------------- studies

// Measurements, run by hand (docs/bags.md, "Round trips of the default
// lab"): ./tests/bag_round_trip_test --gtest_also_run_disabled_tests
// --gtest_filter='BagRoundTripStudy.*'. Their folder is
// $MMCAL_STUDY_DIR (default: under the temporary directory), kept.
class BagRoundTripStudy : public ::testing::Test {
 protected:
  static std::string Dir(const std::string& name) {
    const char* env = std::getenv("MMCAL_STUDY_DIR");
    const fs::path root = env != nullptr && env[0] != '\0'
                              ? fs::path(env)
                              : fs::temp_directory_path() / "mmcal_bag_study";
    fs::create_directories(root);
    return (root / name).string();
  }
  // `mmcal simulate`'s default lab (continuous or not), once.
  static std::string DefaultLab(bool continuous) {
    const std::string dir = Dir(continuous ? "lab_continuous" : "lab");
    if (fs::exists(dir + "/dataset.yaml")) return dir;
    SimulateOptions o;
    o.scene_path = kConfigs + "/scenes/lab_static.yaml";
    o.rig_path = kConfigs + "/rig_paper.yaml";
    o.out_dir = dir;
    o.lidar.continuous = continuous;
    o.progress = [](const std::string& line) {
      std::printf("%s\n", line.c_str());
    };
    SimulateDataset(o, nullptr);
    return dir;
  }
  static BagImportOptions Import(const std::string& lab, const std::string& bag,
                                 const std::string& out) {
    BagImportOptions o;
    o.bags = {bag};
    o.out_dir = Dir(out);
    o.target_file = lab + "/target.yaml";
    o.ball_distances_file = lab + "/ball_distances.yaml";
    o.reference_cloud_file = lab + "/reference/reference.ply";
    return o;
  }
};

TEST_F(BagRoundTripStudy, DISABLED_TheDefaultLabInEveryFormatAndContinuous) {
  const std::string lab = DefaultLab(false);
  const DatasetInputs inputs = LoadDatasetInputs(lab);
  const ChainResult direct = RunChain(inputs, QuietChain());
  ASSERT_EQ(direct.status, 0) << direct.message;
  const struct {
    BagFormat format;
    const char* compression;
    Serialization mcap;
    const char* name;
  } formats[] = {
      {BagFormat::kRos1, "lz4", Serialization::kRos1, "ros1_lz4.bag"},
      {BagFormat::kMcap, "zstd", Serialization::kCdr, "mcap_zstd.mcap"},
      {BagFormat::kRosbag2Sqlite, "", Serialization::kCdr, "rosbag2_sqlite"}};
  for (const auto& f : formats) {
    BagExportOptions e;
    e.dataset_dir = lab;
    e.out_path = Dir(f.name);
    fs::remove_all(e.out_path);
    e.bag.format = f.format;
    e.bag.compression = f.compression;
    e.bag.mcap_serialization = f.mcap;
    const BagExportSummary written = ExportDatasetAsBag(e);
    fs::remove_all(Dir(std::string("import_") + f.name));
    const BagImportSummary s =
        ImportBags(Import(lab, e.out_path, std::string("import_") + f.name));
    ASSERT_TRUE(s.usable) << s.message;
    std::printf(
        "%s: %.1f MB written in %.1f s, imported in %.1f s (%.1f "
        "MB/s)\n",
        f.name, written.bytes / 1e6, written.seconds, s.seconds,
        s.MegabytesPerSecond());
    const ChainResult r = RunChain(
        LoadDatasetInputs(Dir(std::string("import_") + f.name)), QuietChain());
    ASSERT_EQ(r.status, 0) << r.message;
    EXPECT_LE(
        PrintDifferences(std::string("default lab, stop-and-go, ") + f.name,
                         Differences(direct, r, *inputs.truth)),
        kStopAndGoSigmas);
  }
  // Continuous, the servo's stamps 10 ms ahead; imported with and without
  // the offset.
  const std::string lab_c = DefaultLab(true);
  const DatasetInputs inputs_c = LoadDatasetInputs(lab_c);
  const auto stereo = std::make_shared<const StereoStage>(direct.stereo);
  const ChainResult direct_c = RunChain(inputs_c, QuietChain(stereo));
  ASSERT_EQ(direct_c.status, 0) << direct_c.message;
  BagExportOptions e;
  e.dataset_dir = lab_c;
  e.out_path = Dir("continuous.bag");
  e.bag.compression = "lz4";
  e.servo_stamp_offset_s = kServoClockOffsetS;
  ExportDatasetAsBag(e);
  for (const double offset : {kServoClockOffsetS, 0.0}) {
    const std::string out =
        offset != 0.0 ? "import_continuous" : "import_continuous_no_offset";
    fs::remove_all(Dir(out));
    BagImportOptions o = Import(lab_c, e.out_path, out);
    o.config.servo.stamp_offset_s = offset;
    ASSERT_TRUE(ImportBags(o).usable);
    const DatasetInputs imported = LoadDatasetInputs(Dir(out));
    const AngleDifference a =
        ServoAngleDifference(inputs_c.sweep, imported.sweep);
    std::printf(
        "%s: servo angles minus the direct's mean %+.4f, max %.4f "
        "counts\n",
        out.c_str(), a.mean_counts, a.max_counts);
    const ChainResult r = RunChain(imported, QuietChain(stereo));
    ASSERT_EQ(r.status, 0) << r.message;
    const double worst =
        PrintDifferences("default lab, continuous, servo 10 ms ahead, " + out,
                         Differences(direct_c, r, *inputs_c.truth));
    if (offset != 0.0) {
      EXPECT_LE(worst, kContinuousSigmas);
    }
  }
}

// A bag of about 2 GB (the default lab's board poses held 36 frames each,
// uncompressed): `mmcal import` under /usr/bin/time -v streams it with a
// peak resident set under kMaxImportRssKb and prints its MB/s.
constexpr long kMaxImportRssKb = 1024 * 1024;
TEST_F(BagRoundTripStudy, DISABLED_ATwoGigabyteBagImportsInUnderOneGigabyte) {
  const std::string lab = DefaultLab(false);
  const std::string bag = Dir("two_gigabytes.bag");
  if (!fs::exists(bag)) {
    const std::string log = Dir("export_time.log");
    const std::string command =
        std::string("/usr/bin/time -v ") + MMCAL_BINARY +
        " export-bag --dataset " + lab + " --out " + bag +
        " --format ros1 --hold_frames 36 > " + log + " 2>&1";
    ASSERT_EQ(std::system(command.c_str()), 0) << ReadAll(log);
    std::printf("%s\n", ReadAll(log).c_str());
  }
  std::printf("bag: %.3f GB\n", fs::file_size(bag) / 1e9);
  fs::remove_all(Dir("two_gigabytes_import"));
  const std::string log = Dir("import_time.log");
  const std::string command = std::string("/usr/bin/time -v ") + MMCAL_BINARY +
                              " import --bag " + bag + " --out " +
                              Dir("two_gigabytes_import") + " --target " + lab +
                              "/target.yaml --ball_distances " + lab +
                              "/ball_distances.yaml > " + log + " 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << ReadAll(log);
  const std::string out = ReadAll(log);
  std::printf("%s\n", out.c_str());
  const size_t at = out.find("Maximum resident set size (kbytes): ");
  ASSERT_NE(at, std::string::npos);
  const long rss_kb = std::atol(out.c_str() + at + 36);
  std::printf("peak RSS of the import: %.1f MB\n", rss_kb / 1024.0);
  EXPECT_LT(rss_kb, kMaxImportRssKb);
  EXPECT_THAT(out, HasSubstr("30 still poses"));
  EXPECT_THAT(out, HasSubstr("MB/s"));
}

}  // namespace
}  // namespace mmcal
