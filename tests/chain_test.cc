// The calibration chain as a library (pipeline/chain.h) and `mmcal
// calibrate` on simulated labs:
//  - `mmcal calibrate` on the default `mmcal simulate` output (the lab, the
//    paper's rig, 1 scan a servo stop) succeeds and writes every stage's
//    files; a paper-mode comparison that fails there is reported, not fatal;
//    its HTML report opens in headless Chromium with every plot and the 3D
//    view drawn (scripts/report_browser_check.py);
//    a perturbation sweep of the extrinsic's yaw on that run
//    (pipeline/perturbation_sweep.h) finds the cloud RMSE's minimum where
//    the truth is, and the pixel shift the analytic Jacobian predicts;
//  - the whole chain in-process (stereo, axis, extrinsic, colour, evaluate,
//    paper mode) on a small lab dataset (12 board pairs, 4 scans a stop)
//    with the clean camera (configs/rig_paper_clean.yaml) lands on the
//    truth within the tolerances below: the method's accuracy where the
//    camera adds no error (on the realistic default the 12 pairs leave the
//    stereo pair too uncertain for them; its figures over 30 seeds are
//    docs/testing.md's seed studies);
//  - one run reads the sweep once, builds the lidar cloud once (the
//    calibrated cloud is the eq. 2 cloud re-projected), reads the reference
//    once, parses dataset.yaml once and never reads a stereo file back
//    (calib/core/io_counters.h);
//  - the in-memory chain writes nothing, and a stereo stage given to it
//    stands in for the board pairs.
// Fixed seeds; the datasets are simulated once for the suite.
#include "pipeline/chain.h"

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/input_error.h"
#include "calib/core/io_counters.h"
#include "calib/core/rigid.h"
#include "datasets/simulate.h"
#include "pipeline/perturbation_sweep.h"
#include "tests/cli_support.h"

#include <sys/wait.h>

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using testing_cli::Contains;
using testing_cli::RunMmcal;

const std::string kConfigs = std::string(MMCAL_SOURCE_DIR) + "/configs";

// Tolerances against the truth (the targets of docs/method.md, "Targets").
constexpr double kStereoSigmas = 4.0;          // |error| / reported 1-sigma
constexpr double kAxisRotationDeg = 0.05;      // servo_from_lidar rotation
constexpr double kAxisOffsetM = 0.003;         // its x and z offsets
constexpr double kExtrinsicRotationDeg = 0.1;  // left_from_cloud
constexpr double kExtrinsicTranslationM = 0.003;
constexpr double kMaxWrongColourShare = 0.01;  // full mode
constexpr double kMaxRmseM = 0.015;            // point-to-plane vs reference
// Paper mode colours an uncorrected eq. 2 cloud through Horn's estimate
// (the demo's table: about 1 deg and 15 mm off): it must run and be worse
// than the full chain, within these bounds.
constexpr double kPaperRotationDeg = 3.0;
constexpr double kPaperTranslationM = 0.05;
// The perturbation sweep of the yaw: the sweep's pixel shift per degree
// against the analytic Jacobian's (the 10 %), and the cloud RMSE's
// minimum (through the camera, no ICP) within half the reported 1-sigma of
// the truth: the other parameters' errors move it, by less than the
// calibration's own uncertainty.
constexpr double kSensitivityTolerance = 0.10;
constexpr double kRmseMinimumFromTruthSigmas = 0.5;

// The report of a full run: the stereo section's 10 plots (correlation,
// 2 projection-uncertainty maps, 2 residual histograms, RMS per view, and
// each camera's residual vectors and coverage), the axis's 2 (planarity,
// spectrum) and one histogram per plane, the extrinsic's 2 and the colour
// section's error histogram.
constexpr int kFullRunPlotsBesidesPlanes = 15;
// Issue 16's bound on the default demo's report.
constexpr std::uintmax_t kMaxReportBytes = 25'000'000;
// scripts/report_browser_check.py's exit code without Chromium.
constexpr int kBrowserCheckSkipped = 77;

double RotationDeg(const Eigen::Matrix<double, 6, 1>& e) {
  return e.head<3>().norm() * 180.0 / M_PI;
}

class ChainTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() /
                         ("mmcal_chain_test_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    fs::create_directories(*root_);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
  }
  // The dataset of `mmcal simulate --seed SEED` with the given views,
  // scans a stop and rig file, simulated once per suite.
  static std::string Simulate(const std::string& name, uint64_t seed, int views,
                              int scans_per_stop,
                              const std::string& rig = "rig_paper.yaml") {
    const fs::path dir = *root_ / name;
    if (fs::exists(dir / "dataset.yaml")) return dir.string();
    SimulateOptions o;
    o.scene_path = kConfigs + "/scenes/lab_static.yaml";
    o.rig_path = kConfigs + "/" + rig;
    o.out_dir = dir.string();
    o.seed = seed;
    o.max_board_views = views;
    o.lidar.scans_per_stop = scans_per_stop;
    SimulateDataset(o, nullptr);
    return dir.string();
  }
  static fs::path* root_;
};

fs::path* ChainTest::root_ = nullptr;

TEST_F(ChainTest, CalibrateSucceedsOnTheDefaultSimulation) {
  // mmcal simulate's defaults: every board pose, 1 scan a stop.
  const std::string dataset = Simulate("default", 3, -1, 1);
  const fs::path out = *root_ / "default_out";
  const testing_cli::RunResult run =
      RunMmcal("calibrate", {"--dataset", dataset, "--out", out.string()});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  for (const char* file :
       {"stereo/stereo.yaml", "axis.yaml", "cloud.ply", "extrinsic.yaml",
        "extrinsic_overlays/left.png", "coloured.ply", "evaluation.yaml",
        "run.yaml", "report.html"}) {
    EXPECT_TRUE(fs::is_regular_file(out / file)) << file;
  }
  // The report opens in headless Chromium without a console error, and
  // every plot and the 3D view drew something (report/run_report.h; the
  // checker looks at a full-page screenshot's pixels).
  EXPECT_LE(fs::file_size(out / "report.html"), kMaxReportBytes);
  const std::string check =
      "python3 " + std::string(MMCAL_SOURCE_DIR) +
      "/scripts/report_browser_check.py " + (out / "report.html").string() +
      " --expect-plots " +
      std::to_string(
          kFullRunPlotsBesidesPlanes +
          YAML::LoadFile((out / "axis.yaml").string())["planarity"]["planes"]
              .size()) +
      " --expect-views 1 > " + (*root_ / "browser_check.txt").string() +
      " 2>&1";
  const int status = std::system(check.c_str());
  std::ifstream check_file(*root_ / "browser_check.txt");
  const std::string checked((std::istreambuf_iterator<char>(check_file)),
                            std::istreambuf_iterator<char>());
  ASSERT_TRUE(WIFEXITED(status)) << checked;
  if (WEXITSTATUS(status) == kBrowserCheckSkipped) {
    std::printf("report not opened in a browser: %s\n", checked.c_str());
  } else {
    EXPECT_EQ(WEXITSTATUS(status), 0) << checked;
  }
  // Paper mode on a single pass may not find the balls; either it wrote
  // OUT/paper or the run said why not.
  EXPECT_TRUE(fs::is_regular_file(out / "paper/coloured.ply") ||
              Contains(run.output, "paper mode (the comparison) stopped"))
      << run.output;
  EXPECT_FALSE(Contains(run.output, "no output written")) << run.output;

  // A perturbation sweep of the yaw on this calibrated run.
  const fs::path spec = *root_ / "yaw.yaml";
  std::ofstream(spec) << "kind: perturbation\ndataset: " << dataset
                      << "\ncalibration: " << out.string()
                      << "\nparameters:\n  - {name: extrinsic.yaw, range: "
                         "[-1, 1], steps: 41}\n";
  PerturbationSweepOptions sweep;
  sweep.spec = LoadPerturbationSweepSpec(spec.string());
  sweep.out_dir = (*root_ / "yaw_sweep").string();
  const PerturbationSweepResult r = RunPerturbationSweep(sweep);
  ASSERT_EQ(r.parameters.size(), 1u);
  const ParameterResponse& yaw = r.parameters[0];
  EXPECT_EQ(yaw.unit, "deg");
  ASSERT_GT(yaw.sigma, 0.0);
  ASSERT_TRUE(std::isfinite(yaw.truth_offset));
  EXPECT_FALSE(yaw.rmse_min_at_edge);
  EXPECT_LE(std::abs(yaw.rmse_min_offset - yaw.truth_offset),
            kRmseMinimumFromTruthSigmas * yaw.sigma)
      << "minimum " << yaw.rmse_min_offset << ", truth " << yaw.truth_offset;
  ASSERT_GT(yaw.pixel_shift_analytic, 0.0);
  EXPECT_NEAR(yaw.pixel_shift_sweep / yaw.pixel_shift_analytic, 1.0,
              kSensitivityTolerance);
  EXPECT_TRUE(fs::is_regular_file(fs::path(sweep.out_dir) / "sweep.csv"));
  EXPECT_TRUE(fs::is_regular_file(fs::path(sweep.out_dir) /
                                  "extrinsic.yaw_cloud_rmse_m.svg"));
}

TEST_F(ChainTest, WholeChainInProcessAgainstTruthReadingEachInputOnce) {
  const std::string dataset =
      Simulate("small", 5, 12, 4, "rig_paper_clean.yaml");
  IoCounters& counters = GlobalIoCounters();
  const int64_t sweeps = counters.sweep_reads.load();
  const int64_t clouds = counters.lidar_cloud_builds.load();
  const int64_t point_clouds = counters.point_cloud_reads.load();
  const int64_t layouts = counters.dataset_layout_reads.load();
  const int64_t stereo_files = counters.stereo_file_reads.load();

  CalibrateJobOptions job;
  job.dataset = dataset;
  job.out = (*root_ / "small_out").string();
  job.progress = false;
  // The chain's own reads; the report, made afterwards from the written
  // files, reads coloured.ply and the reference again (docs/report.md).
  job.report = false;
  ChainResult r;
  DatasetInputs inputs;
  ASSERT_EQ(RunCalibrateJob(job, &r, &inputs), 0) << r.message;

  EXPECT_EQ(counters.sweep_reads.load() - sweeps, 1);
  EXPECT_EQ(counters.lidar_cloud_builds.load() - clouds, 1);
  EXPECT_EQ(counters.point_cloud_reads.load() - point_clouds, 1);  // reference
  EXPECT_EQ(counters.dataset_layout_reads.load() - layouts, 1);
  EXPECT_EQ(counters.stereo_file_reads.load() - stereo_files, 0);

  ASSERT_TRUE(inputs.truth.has_value());
  const RigConfig& truth = inputs.truth->rig;

  // Stereo: every intrinsic and the relative pose within kStereoSigmas of
  // the truth.
  const StereoCalibrationResult& stereo = r.stereo.calibration;
  ASSERT_TRUE(stereo.summary.usable);
  const CovarianceReport& cov = stereo.summary.covariance;
  ASSERT_TRUE(cov.ok);
  const Eigen::VectorXd sigma = cov.Sigmas();
  const char* names[4] = {"fx", "fy", "cx", "cy"};
  for (int k = 0; k < 4; ++k) {
    for (const auto& [prefix, est, tru] :
         {std::tuple{"left_", &stereo.rig.left, &truth.stereo.left},
          std::tuple{"right_", &stereo.rig.right, &truth.stereo.right}}) {
      const int i = cov.IndexOf(std::string(prefix) + names[k]);
      ASSERT_GE(i, 0);
      EXPECT_LE(std::abs(est->params[k] - tru->params[k]),
                kStereoSigmas * sigma(i))
          << prefix << names[k];
    }
  }
  const Eigen::Matrix<double, 6, 1> stereo_error = LeftTangentError(
      stereo.rig.right_from_left, truth.stereo.right_from_left);
  const int r0 = cov.IndexOf("right_from_left_rx");
  ASSERT_GE(r0, 0);
  for (int k = 0; k < 6; ++k) {
    EXPECT_LE(std::abs(stereo_error(k)), kStereoSigmas * sigma(r0 + k)) << k;
  }

  // Axis offset: the observable mount (the truth has no y offset).
  ASSERT_TRUE(r.axis.calibration.summary.usable);
  const Rigid3d& mount = r.axis.calibration.servo_from_lidar;
  const Eigen::Matrix<double, 6, 1> axis_error =
      LeftTangentError(mount, truth.servo_from_lidar);
  EXPECT_LE(RotationDeg(axis_error), kAxisRotationDeg);
  EXPECT_LE(std::abs(axis_error(3)), kAxisOffsetM);
  EXPECT_LE(std::abs(axis_error(5)), kAxisOffsetM);
  ASSERT_EQ(r.axis.cloud.points.size(), r.axis.prior_cloud.points.size());

  // Extrinsic.
  ASSERT_TRUE(r.extrinsic.ok) << r.extrinsic.message;
  const Eigen::Matrix<double, 6, 1> extrinsic_error = LeftTangentError(
      r.extrinsic.result.left_from_cloud, truth.left_from_cloud);
  EXPECT_LE(RotationDeg(extrinsic_error), kExtrinsicRotationDeg);
  EXPECT_LE(extrinsic_error.tail<3>().norm(), kExtrinsicTranslationM);

  // Colour and evaluation of the calibrated cloud.
  ASSERT_TRUE(r.full.ok) << r.full.message;
  EXPECT_LE(r.full.wrong_colour_share, kMaxWrongColourShare);
  EXPECT_LE(r.full.rmse_m, kMaxRmseM);
  EXPECT_GT(r.full.density_near_per_m2, 0.0);

  // Paper mode: Horn on the eq. 2 cloud, run on the same image balls.
  ASSERT_TRUE(r.paper_ran);
  ASSERT_TRUE(r.paper.ok) << r.paper.failed_stage << ": " << r.paper.message;
  const Eigen::Matrix<double, 6, 1> paper_error =
      LeftTangentError(r.paper.left_from_cloud, truth.left_from_cloud);
  EXPECT_LE(RotationDeg(paper_error), kPaperRotationDeg);
  EXPECT_LE(paper_error.tail<3>().norm(), kPaperTranslationM);
  EXPECT_GT(r.paper.rmse_m, r.full.rmse_m);
  EXPECT_GT(r.paper.wrong_colour_share, r.full.wrong_colour_share);
  EXPECT_EQ(r.paper_horn.left.detections.size(),
            r.extrinsic.left.detections.size());

  // The files of each stage.
  for (const char* file :
       {"stereo/stereo.yaml", "axis.yaml", "cloud.ply", "extrinsic.yaml",
        "coloured.ply", "evaluation.yaml", "paper/extrinsic.yaml",
        "paper/coloured.ply", "paper/evaluation.yaml"}) {
    EXPECT_TRUE(fs::is_regular_file(fs::path(job.out) / file)) << file;
  }
  std::printf(
      "chain on the small lab: %.1f s; extrinsic %.4f deg / %.2f mm, "
      "RMSE %.2f mm, wrong colour %.2f %%; paper %.3f deg / %.1f mm, "
      "RMSE %.2f mm\n",
      r.total_s, RotationDeg(extrinsic_error),
      1e3 * extrinsic_error.tail<3>().norm(), 1e3 * r.full.rmse_m,
      100 * r.full.wrong_colour_share, RotationDeg(paper_error),
      1e3 * paper_error.tail<3>().norm(), 1e3 * r.paper.rmse_m);
}

// The in-memory chain writes nothing (run from an empty folder). A stereo
// stage given to the chain (as a design sweep gives the stage of an
// earlier run with the same board pairs) stands in for the board pairs: on
// the same seed's dataset simulated without them, the chain on one thread
// gives the axis, the extrinsic and the products of the chain that
// calibrated the pair itself, bit for bit; without the stage that dataset
// is refused, naming contents.board_pairs. (One test: the first chain
// serves both.)
TEST_F(ChainTest, InMemoryChainWritesNothingAndTakesAGivenStereoStage) {
  const std::string with_boards =
      Simulate("small", 5, 12, 4, "rig_paper_clean.yaml");
  const std::string without_boards =
      Simulate("small_no_boards", 5, 0, 4, "rig_paper_clean.yaml");
  const fs::path probe = *root_ / "probe";
  fs::create_directories(probe);
  const fs::path cwd = fs::current_path();
  ChainOptions o;
  o.threads = 1;
  o.progress = false;
  o.paper_mode_too = false;
  fs::current_path(probe);
  const ChainResult calibrated = RunChain(LoadDatasetInputs(with_boards), o);
  fs::current_path(cwd);
  ASSERT_EQ(calibrated.status, 0) << calibrated.message;
  EXPECT_FALSE(calibrated.paper_ran);
  EXPECT_TRUE(fs::is_empty(probe));
  EXPECT_FALSE(fs::exists(fs::path(with_boards) / "stereo"));
  ASSERT_TRUE(calibrated.stereo_ran);

  const DatasetInputs inputs = LoadDatasetInputs(without_boards);
  EXPECT_FALSE(inputs.target.has_value());
  try {
    RunChain(inputs, o);
    ADD_FAILURE() << "a dataset without board pairs was calibrated";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("contents.board_pairs"),
              std::string::npos)
        << e.what();
  }
  o.given_stereo = std::make_shared<const StereoStage>(calibrated.stereo);
  const ChainResult given = RunChain(inputs, o);
  ASSERT_EQ(given.status, 0) << given.message;
  EXPECT_TRUE(given.stereo_ran);
  EXPECT_EQ(given.stereo.calibration.rig.left.params,
            calibrated.stereo.calibration.rig.left.params);
  EXPECT_EQ(given.axis.calibration.servo_from_lidar.translation,
            calibrated.axis.calibration.servo_from_lidar.translation);
  EXPECT_EQ(given.extrinsic.result.left_from_cloud.rotation.coeffs(),
            calibrated.extrinsic.result.left_from_cloud.rotation.coeffs());
  EXPECT_EQ(given.extrinsic.result.left_from_cloud.translation,
            calibrated.extrinsic.result.left_from_cloud.translation);
  EXPECT_EQ(given.full.rmse_m, calibrated.full.rmse_m);
  EXPECT_EQ(given.full.wrong_colour_share, calibrated.full.wrong_colour_share);
}

// The balls the extrinsic uses are the balls the axis calibration leaves
// out of its planes: one radius for both stages, whatever the threads.
TEST(ChainOptions, TheAxisStageTakesTheExtrinsicsBallRadius) {
  ChainOptions options;
  options.extrinsic.ball_radius_m = 0.04;
  options.axis.solver.ball_radius_m = 0.02;
  options.threads = 1;
  const ChainOptions resolved = options.Resolved();
  EXPECT_EQ(resolved.axis.solver.ball_radius_m, 0.04);
  EXPECT_EQ(resolved.extrinsic.ball_radius_m, 0.04);
  EXPECT_EQ(resolved.axis.solver.num_threads, 1);
}

}  // namespace
}  // namespace mmcal
