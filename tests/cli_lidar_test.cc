// End-to-end tests of `mmcal calibrate-axis` and `mmcal cloud`
// (docs/axis-calibration.md, docs/cli.md):
// the program is run as a user runs it, on sweep files written to a fresh
// temporary directory, and judged by its exit code, its messages and the
// files it leaves. Bad sweeps (truncated, NaN or non-monotonic servo angles
// or timestamps, empty scans, a range count that disagrees with the header)
// must exit 1 naming the file and the field, and write nothing; a simulated
// lab sweep must calibrate (axis.yaml within 3 reported sigma of the truth)
// and its cloud must read back with every point.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/cloud/point_cloud_io.h"
#include "calib/lidar/sweep.h"
#include "datasets/lidar_simulator.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "solvers/axis_report.h"
#include "tests/cli_support.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using testing_cli::Contains;
using testing_cli::kExitBadFlags;
using testing_cli::kExitBadInput;
using testing_cli::RunMmcal;
using testing_cli::RunResult;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMaxSigmas = 3.0;  // axis.yaml against the truth
// The good sweep: the lab at 16-count stops (2.8 deg, 65 stops over 180
// deg), 2 scans a stop: about 80 k points, seconds to calibrate.
constexpr int kGoodStepCounts = 16;
constexpr int kGoodScansPerStop = 2;

// 4 scans of 5 beams at 4 servo stops, every range valid (1.0 .. 1.4 m).
Sweep SmallSweep() {
  return testing_cli::StopAndGoSweep(4, 5, 10, -0.5, 0.25, [](double a) {
    return static_cast<float>(1.0 + 0.4 * (a + 0.5));
  });
}

constexpr size_t kRecordBytes = kSweepScanHeaderBytes + 5 * sizeof(float);
size_t ScanAt(int k) { return kSweepHeaderBytes + k * kRecordBytes; }
void PutF64(std::string* b, size_t at, double v) {
  std::memcpy(&(*b)[at], &v, 8);  // the test host is little-endian
}
void PutU32(std::string* b, size_t at, uint32_t v) {
  std::memcpy(&(*b)[at], &v, 4);
}

class LidarCli : public testing_cli::ScratchDirTest {
 protected:
  std::string WriteBytes(const std::string& name, const std::string& bytes) {
    const std::string path = (root_ / name).string();
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  }
  // Both commands refuse the sweep with exit 1, a message naming the file
  // and every one of `parts`, and write nothing.
  void ExpectRefused(const std::string& name, const std::string& bytes,
                     const std::vector<std::string>& parts) {
    const std::string sweep = WriteBytes(name, bytes);
    const std::string axis = (root_ / "axis.yaml").string();
    const std::string cloud = (root_ / "cloud.ply").string();
    for (const RunResult& r :
         {RunMmcal("calibrate-axis", {"--dataset", sweep, "--out", axis}),
          RunMmcal("cloud", {"--dataset", sweep, "--out", cloud})}) {
      EXPECT_EQ(r.exit_code, kExitBadInput) << name << "\n" << r.output;
      EXPECT_TRUE(Contains(r.output, sweep)) << r.output;
      for (const std::string& p : parts) {
        EXPECT_TRUE(Contains(r.output, p)) << name << ": no '" << p << "' in\n"
                                           << r.output;
      }
    }
    EXPECT_FALSE(fs::exists(axis));
    EXPECT_FALSE(fs::exists(cloud));
  }
  const std::string good_ = SerializeSweep(SmallSweep());
};

TEST_F(LidarCli, TruncatedSweep) {
  ExpectRefused("truncated.sweep", good_.substr(0, ScanAt(2) + 30),
                {"'scans[2]'", "truncated"});
}

TEST_F(LidarCli, NanServoAngle) {
  std::string b = good_;
  PutF64(&b, ScanAt(2) + 8, kNaN);
  ExpectRefused("nan_angle.sweep", b,
                {"'scans[2].servo_angle_start_rad'", "finite"});
}

TEST_F(LidarCli, NonMonotonicTimestamps) {
  std::string b = good_;
  PutF64(&b, ScanAt(3), 0.05);
  ExpectRefused("time.sweep", b,
                {"'scans[3].timestamp_s'", "strictly increasing"});
}

TEST_F(LidarCli, NonMonotonicServoAngles) {
  Sweep s = SmallSweep();
  s.scans[3].servo_angle_start_rad = s.scans[3].servo_angle_end_rad = 0.01;
  ExpectRefused("servo.sweep", SerializeSweep(s),
                {"scans[3].servo_angle_start_rad", "monotonic"});
}

TEST_F(LidarCli, EmptyScan) {
  std::string b = good_;
  PutU32(&b, ScanAt(1) + 48, 0);
  ExpectRefused("empty_scan.sweep", b, {"'scans[1].num_ranges'", "empty"});
}

TEST_F(LidarCli, RangeCountDisagreesWithHeader) {
  std::string b = good_;
  PutU32(&b, ScanAt(1) + 48, 6);
  ExpectRefused("count.sweep", b,
                {"'scans[1].num_ranges'", "(the header's num_beams)", "got 6"});
}

TEST_F(LidarCli, MissingDatasetAndBadFlags) {
  const std::string missing = (root_ / "nowhere").string();
  RunResult r =
      RunMmcal("calibrate-axis", {"--dataset", missing, "--out", "axis.yaml"});
  EXPECT_EQ(r.exit_code, kExitBadInput) << r.output;
  EXPECT_TRUE(Contains(r.output, missing)) << r.output;
  r = RunMmcal("calibrate-axis", {"--dataset", missing});
  EXPECT_EQ(r.exit_code, kExitBadFlags) << r.output;
  EXPECT_TRUE(Contains(r.output, "--out")) << r.output;
  const std::string sweep = WriteBytes("good.sweep", good_);
  r = RunMmcal("cloud",
               {"--dataset", sweep, "--out", (root_ / "cloud.las").string()});
  EXPECT_EQ(r.exit_code, kExitBadInput) << r.output;
  EXPECT_TRUE(Contains(r.output, "cloud.las")) << r.output;
  EXPECT_FALSE(fs::exists(root_ / "cloud.las"));
}

TEST_F(LidarCli, ErrorCodesOnlyGiveNoCloud) {
  Sweep s = SmallSweep();
  for (SweepScan& scan : s.scans) {
    for (float& range : scan.ranges_m) range = 0.0f;  // no echo
  }
  const std::string sweep = WriteBytes("codes.sweep", SerializeSweep(s));
  const std::string cloud = (root_ / "cloud.ply").string();
  const RunResult r = RunMmcal("cloud", {"--dataset", sweep, "--out", cloud});
  EXPECT_EQ(r.exit_code, kExitBadInput) << r.output;
  EXPECT_TRUE(Contains(r.output, "20 no echo")) << r.output;
  EXPECT_FALSE(fs::exists(cloud));
}

// The lab sweep calibrates and both clouds read back with every point.
TEST_F(LidarCli, LabSweepCalibratesAndBuildsClouds) {
  const std::string root = MMCAL_SOURCE_DIR;
  const RigConfig rig = LoadRig(root + "/configs/rig_paper.yaml");
  const SceneConfig scene =
      LoadSceneConfig(root + "/configs/scenes/lab_static.yaml", rig);
  LidarSimOptions sim;
  sim.lidar = rig.lidar;
  sim.servo = rig.servo;
  sim.step_counts = kGoodStepCounts;
  sim.scans_per_stop = kGoodScansPerStop;
  sim.seed = 5;
  sim.num_threads = 2;
  const Sweep sweep = SimulateSweep(scene.scene, scene.world_from_cloud,
                                    rig.servo_from_lidar, sim);
  const std::string sweep_path = (root_ / "lab.sweep").string();
  WriteSweep(sweep_path, sweep);

  // Both commands create the folder of the file they write.
  const std::string axis = (root_ / "calibrated" / "axis.yaml").string();
  RunResult r =
      RunMmcal("calibrate-axis", {"--dataset", sweep_path, "--out", axis});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const AxisCalibrationFile file = ReadAxisCalibrationYaml(axis);
  const std::array<double, 4> truth =
      AxisParamsFromServoFromLidar(rig.servo_from_lidar);
  for (int k = 0; k < 4; ++k) {
    EXPECT_GT(file.sigmas[k], 0.0) << kAxisParamNames[k];
    EXPECT_LE(std::abs(file.params[k] - truth[k]), kMaxSigmas * file.sigmas[k])
        << kAxisParamNames[k] << "\n"
        << r.output;
  }

  for (const bool with_axis : {false, true}) {
    const std::string cloud =
        (root_ / "clouds" / (with_axis ? "axis_cloud.ply" : "paper_cloud.pcd"))
            .string();
    std::vector<std::string> args = {"--dataset", sweep_path, "--out", cloud};
    if (with_axis) {
      args.push_back("--axis");
      args.push_back(axis);
    }
    r = RunMmcal("cloud", args);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const PointCloud read = ReadPointCloud(cloud);
    // The printed count ("wrote F (N points, ...)") is what was read.
    EXPECT_TRUE(
        Contains(r.output, "(" + std::to_string(read.xyz.size()) + " points"))
        << r.output;
    EXPECT_GT(read.xyz.size(), 10000u);
    EXPECT_NE(read.FindScalar("range"), nullptr);
    EXPECT_NE(read.FindScalar("range_sigma"), nullptr);
  }
}

}  // namespace
}  // namespace mmcal
