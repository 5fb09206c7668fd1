// mmcal demo: the embedded default job. It simulates the synthetic lab
// (configs/scenes/lab_static.yaml seen by the paper's rig,
// configs/rig_paper.yaml, 4 lidar scans a servo stop) into OUT/dataset, runs
// the whole chain on it in-process (pipeline/chain.h: stereo, axis offset,
// extrinsic, colour, evaluation, and the paper's method for comparison) into
// OUT/calib exactly as `mmcal calibrate` does, and prints the stereo
// parameters against the truth with their reported 1-sigma and the results
// table beside the paper's Table 5 (docs/method.md).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <tuple>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "datasets/dataset_io.h"
#include "datasets/rig_config.h"
#include "datasets/simulate.h"
#include "datasets/truth.h"
#include "pipeline/chain.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {
namespace {

void PrintAgainstTruth(const StereoCalibrationResult& result,
                       const StereoRig& truth) {
  const CovarianceReport& cov = result.summary.covariance;
  const Eigen::VectorXd sig =
      cov.ok ? cov.Sigmas() : Eigen::VectorXd::Zero(cov.names.size());
  std::printf("\nStereo calibration against the truth\n");
  std::printf("%-22s %14s %14s %12s %10s %8s\n", "parameter", "truth",
              "estimate", "1-sigma", "error", "err/sig");
  const char* names[8] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"};
  for (auto [prefix, est, tru] :
       {std::tuple{"left_", &result.rig.left, &truth.left},
        std::tuple{"right_", &result.rig.right, &truth.right}}) {
    for (int k = 0; k < 8; ++k) {
      const std::string name = std::string(prefix) + names[k];
      const int i = cov.IndexOf(name);
      const double s = i >= 0 ? sig(i) : std::nan("");
      const double e = est->params[k] - tru->params[k];
      std::printf("%-22s %14.6f %14.6f %12.6f %10.6f %8.2f  %s\n", name.c_str(),
                  tru->params[k], est->params[k], s, e, e / s,
                  k < 4 ? "px" : "");
    }
  }
  const Eigen::Matrix<double, 6, 1> e =
      LeftTangentError(result.rig.right_from_left, truth.right_from_left);
  const char* pose_names[6] = {"rx", "ry", "rz", "tx", "ty", "tz"};
  for (int k = 0; k < 6; ++k) {
    const std::string n = std::string("right_from_left_") + pose_names[k];
    const int i = cov.IndexOf(n);
    const double scale = k < 3 ? 180 / M_PI : 1e3;
    const double s = i >= 0 ? sig(i) * scale : std::nan("");
    std::printf("%-22s %14s %14s %12.6f %10.6f %8.2f  %s\n", n.c_str(), "", "",
                s, e(k) * scale, e(k) * scale / s, k < 3 ? "deg" : "mm");
  }
  std::printf("stereo rotation error %.4f deg, baseline error %.4f mm\n",
              e.head<3>().norm() * 180 / M_PI,
              1e3 * (result.rig.right_from_left.translation.norm() -
                     truth.right_from_left.translation.norm()));
}

// The paper's Table 5 beside paper mode and full mmcal on our data.
void PrintResultsTable(const MethodFigures& full, const MethodFigures& paper,
                       const Rigid3d& true_left_from_cloud) {
  auto mm = [](double m) {
    char b[32];
    std::snprintf(b, sizeof(b), std::isnan(m) ? "-" : "%.1f", 1e3 * m);
    return std::string(b);
  };
  auto count = [](double v) {
    char b[32];
    std::snprintf(b, sizeof(b), std::isnan(v) ? "-" : "%.0f", v);
    return std::string(b);
  };
  auto percent = [](double v) {
    char b[32];
    std::snprintf(b, sizeof(b), std::isnan(v) ? "-" : "%.2f %%", 100 * v);
    return std::string(b);
  };
  auto extrinsic = [&](const MethodFigures& f) {
    if (!f.ok) return std::string("-");
    const Eigen::Matrix<double, 6, 1> e =
        LeftTangentError(f.left_from_cloud, true_left_from_cloud);
    char b[64];
    std::snprintf(b, sizeof(b), "%.3f deg / %.1f mm",
                  e.head<3>().norm() * 180 / M_PI, 1e3 * e.tail<3>().norm());
    return std::string(b);
  };
  std::printf(
      "\nResults (the paper's Table 5; paper mode: eq. 2 cloud, Horn "
      "extrinsic, pinhole nearest-pixel colouring without occlusion "
      "test)\n");
  std::printf("%-34s %18s %20s %20s\n", "", "paper (its rig)",
              "paper mode, our data", "mmcal, our data");
  auto row = [](const char* name, const std::string& a, const std::string& b,
                const std::string& c) {
    std::printf("%-34s %18s %20s %20s\n", name, a.c_str(), b.c_str(),
                c.c_str());
  };
  row("RMSE vs reference (mm)", "29.4", mm(paper.rmse_m), mm(full.rmse_m));
  row("MAE (mm)", "21.7", mm(paper.mae_m), mm(full.mae_m));
  row("STD (mm)", "13.2", mm(paper.std_m), mm(full.std_m));
  row("density, whole cloud (points/m^2)", "42931",
      count(paper.density_all_per_m2), count(full.density_all_per_m2));
  row("density within 1 m (points/m^2)", "-", count(paper.density_near_per_m2),
      count(full.density_near_per_m2));
  row("extrinsic error (rotation / translation)", "-", extrinsic(paper),
      extrinsic(full));
  row("wrong-colour share", "-", percent(paper.wrong_colour_share),
      percent(full.wrong_colour_share));
  if (!paper.ok && !paper.failed_stage.empty()) {
    std::printf("paper mode stopped at its %s stage\n",
                paper.failed_stage.c_str());
  }
}

}  // namespace

int RunDemo(int argc, char** argv) {
  SimulateOptions sim;
  std::string out = "out/demo";
  FlagSet flags(
      "demo", "[--out DIR] [--seed N]",
      "The embedded default: simulates the synthetic lab (scene, rig, board\n"
      "captures, scene pair, lidar sweep, reference cloud, truth) into\n"
      "OUT/dataset, runs the whole chain on it into OUT/calib as `mmcal\n"
      "calibrate` does (stereo pair, axis offset, lidar-camera extrinsic,\n"
      "colouring, evaluation against the reference, and the paper's method\n"
      "into OUT/calib/paper for comparison), and prints the stereo estimate\n"
      "against the truth and the results table beside the paper's Table 5.");
  flags.Add("out", &out, "output directory");
  flags.Add("seed", &sim.seed, "random seed (same seed, same dataset)");
  // Static mode: 4 scans a servo stop, averaged beam by beam (the paper
  // took one). It halves the range noise, which the 20 mm balls need.
  sim.lidar.scans_per_stop = 4;
  AddLabFlags(&flags, &sim.scene_path, &sim.rig_path, &sim.max_board_views,
              &sim.lidar.scans_per_stop);
  flags.Add("threads", &sim.num_threads, "threads (0: all cores)",
            FlagRange::Between(0, kMaxFlagThreads));
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  sim.scene_path = FindConfig(sim.scene_path);
  sim.rig_path = FindConfig(sim.rig_path);
  namespace fs = std::filesystem;
  sim.out_dir = (fs::path(out) / "dataset").string();
  sim.progress = [](const std::string& line) { std::cerr << line << "\n"; };
  std::string why;
  if (!sim.Check(&why)) {
    std::fprintf(stderr, "mmcal demo: %s\n", why.c_str());
    return 2;
  }
  StereoRig truth;
  double ball_radius_m = 0.02;
  try {
    // Both output folders checked before the simulation.
    RequireOutputDirectoryPath(out);
    RequireOutputDirectoryPath((fs::path(out) / "calib").string());
    truth = LoadRig(sim.rig_path).stereo;
    std::cerr << "simulating the synthetic lab into " << sim.out_dir << "\n";
    SimulateTimings timings;
    SimulateDataset(sim, &timings);
    std::cerr << "dataset ready in " << timings.total_s << " s\n";
    // The scene's balls, as a user would measure them.
    ball_radius_m =
        ReadTruth((fs::path(sim.out_dir) / kDatasetTruthFile).string())
            .ball_radius_m;
  } catch (const InputError& e) {
    std::fprintf(stderr, "mmcal demo: %s\n", e.what());
    return 1;
  }
  CalibrateJobOptions job;
  job.dataset = sim.out_dir;
  job.out = (fs::path(out) / "calib").string();
  job.ball_radius_m = ball_radius_m;
  job.threads = sim.num_threads > 0 ? sim.num_threads : 2;
  ChainResult chain;
  DatasetInputs inputs;
  const int status = RunCalibrateJob(job, &chain, &inputs);
  if (chain.stereo.calibration.summary.usable) {
    PrintAgainstTruth(chain.stereo.calibration, truth);
  }
  if (status != 0) return status;  // already reported
  if (!inputs.truth) {
    std::fprintf(stderr, "mmcal demo: %s has no truth.yaml\n",
                 sim.out_dir.c_str());
    return 1;
  }
  PrintResultsTable(chain.full, chain.paper, inputs.truth->rig.left_from_cloud);
  std::printf("chain (every stage after the simulation) in %.1f s\n",
              chain.total_s);
  return 0;
}

}  // namespace mmcal
