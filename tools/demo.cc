// mmcal demo: the embedded default job. Today (until the synthetic lab's
// renderer exists) it simulates board observations of the paper's stereo rig
// (datasets/synthetic_boards.h), calibrates them with the same solver
// calibrate-stereo uses, writes the outputs, and prints estimate against
// truth with the reported 1-sigma.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "calib/input_error.h"
#include "datasets/synthetic_boards.h"
#include "solvers/stereo_report.h"
#include "tools/commands.h"
#include "tools/flags.h"
#include "tools/stereo_job.h"

namespace mmcal {

int RunDemo(int argc, char** argv) {
  SyntheticBoardOptions sim;
  std::string out = "mmcal_demo";
  int board_rows = 11, board_cols = 15;
  double square_m = 0.045;
  double outlier_fraction = 0.02;
  FlagSet flags("demo", "[--out DIR] [--seed N]",
                "Simulates the paper's stereo rig (seed-method.md: focal "
                "lengths, principal\n"
                "points, stereo extrinsic; a strong monotonic lens) observing "
                "a chessboard in\n"
                "seeded random poses, with Gaussian corner noise and gross "
                "outliers, calibrates\n"
                "it, writes the calibration files to --out and prints the "
                "estimate against the\n"
                "truth.");
  flags.Add("out", &out, "output directory");
  flags.Add("seed", &sim.seed, "random seed (same seed, same result)");
  flags.Add("views", &sim.num_views, "board poses");
  flags.Add("noise_px", &sim.corner_noise_px,
            "corner noise sigma per coordinate, pixels");
  flags.Add("outlier_fraction", &outlier_fraction,
            "share of corners moved by 10-50 px");
  flags.Add("board_rows", &board_rows, "chessboard inner-corner rows");
  flags.Add("board_cols", &board_cols, "chessboard inner-corner columns");
  flags.Add("square_m", &square_m, "chessboard square size, metres");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  sim.outlier_fraction = outlier_fraction;
  std::string why;
  if (!sim.Check(&why) || board_rows < 2 || board_cols < 2 || !(square_m > 0)) {
    std::fprintf(stderr, "mmcal demo: %s\n",
                 why.empty() ? "board_rows, board_cols >= 2 and square_m > 0"
                             : why.c_str());
    return 2;
  }
  const StereoRig truth = PaperStereoRig();
  const auto board = ChessboardCorners(board_rows, board_cols, square_m);
  std::cerr << "simulating " << sim.num_views << " board views (seed "
            << sim.seed << ", " << sim.corner_noise_px << " px noise, "
            << 100 * outlier_fraction << " % outliers)\n";
  const SyntheticBoardData data = MakeSyntheticBoardViews(truth, board, sim);
  std::cerr << "calibrating...\n";
  const StereoCalibrationResult result =
      CalibrateStereo(board, data.views, truth.left.width, truth.left.height,
                      truth.right.width, truth.right.height, {}, {});
  std::cout << FormatStereoReport(result) << "\n";

  const CovarianceReport& cov = result.summary.covariance;
  const Eigen::VectorXd sig =
      cov.ok ? cov.Sigmas() : Eigen::VectorXd::Zero(cov.names.size());
  std::printf("%-22s %14s %14s %12s %10s %8s\n", "parameter", "truth",
              "estimate", "1-sigma", "error", "err/sig");
  auto row = [&](const std::string& name, double t, double e, double scale,
                 const char* unit) {
    const int i = cov.IndexOf(name);
    const double s = i >= 0 ? sig(i) * scale : std::nan("");
    std::printf("%-22s %14.6f %14.6f %12.6f %10.6f %8.2f  %s\n", name.c_str(),
                t, e, s, e - t, (e - t) / s, unit);
  };
  const char* names[8] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"};
  for (auto [prefix, est, tru] :
       {std::tuple{"left_", &result.rig.left, &truth.left},
        std::tuple{"right_", &result.rig.right, &truth.right}}) {
    for (int k = 0; k < 8; ++k) {
      row(std::string(prefix) + names[k], tru->params[k], est->params[k], 1.0,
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
  if (!result.summary.usable) {
    std::fprintf(stderr, "mmcal demo: calibration not usable: %s\n",
                 result.summary.message.c_str());
    return 3;
  }
  try {
    StereoInputs inputs{
        "(simulated)", "(simulated)", "(simulated chessboard)", {}};
    for (const StereoView& v : data.views) inputs.view_names.push_back(v.name);
    WriteStereoOutputs(result, inputs, out);
    std::printf(
        "wrote %s/{stereo.yaml, opencv_stereo.yaml, camchain.yaml, left.yaml, "
        "right.yaml}\n",
        out.c_str());
  } catch (const InputError& err) {
    std::fprintf(stderr, "mmcal demo: %s\n", err.what());
    return 1;
  }
  return 0;
}

}  // namespace mmcal
