// The whole chain (calibrate_job.h). The colouring and evaluation stages run
// through the very code of `mmcal colorize` and `mmcal evaluate` (their
// command functions, with the arguments a user would type), so the chain
// and the commands cannot drift apart; the figures are read back from the
// files those stages write.
#include "tools/calibrate_job.h"

#include <cmath>
#include <filesystem>
#include <iostream>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "calib/atomic_file.h"
#include "calib/input_error.h"
#include "calib/point_cloud_io.h"
#include "datasets/colour_truth.h"
#include "datasets/dataset_io.h"
#include "datasets/scene_config.h"
#include "datasets/truth.h"
#include "solvers/extrinsic_report.h"
#include "solvers/stereo_report.h"
#include "tools/commands.h"
#include "tools/extrinsic_job.h"
#include "tools/lidar_job.h"
#include "tools/stereo_job.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// Runs a command function with the arguments a user would type.
int RunCommand(int (*command)(int, char**), const std::string& name,
               const std::vector<std::string>& args, bool progress) {
  std::vector<std::string> all = {"mmcal", name};
  all.insert(all.end(), args.begin(), args.end());
  if (progress) {
    std::cerr << "==";
    for (size_t i = 1; i < all.size(); ++i) std::cerr << " " << all[i];
    std::cerr << "\n";
  }
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  return command(static_cast<int>(all.size()), argv.data());
}

// The figures of evaluation.yaml (tools/evaluate.cc).
void ReadEvaluation(const std::string& path, MethodFigures* f) {
  YAML::Node doc;
  try {
    doc = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw InputError(path, "(file)", "the evaluation report", e.what());
  }
  const YAML::Node p = doc["point_to_plane"];
  const YAML::Node d = doc["density"];
  if (!p || !d) {
    throw InputError(path, "point_to_plane, density",
                     "the figures of `mmcal evaluate`", "missing");
  }
  f->rmse_m = p["rmse_m"].as<double>();
  f->mae_m = p["mae_m"].as<double>();
  f->std_m = p["std_m"].as<double>();
  f->density_all_per_m2 = d["whole_cloud"]["median_points_per_m2"].as<double>();
  f->density_near_per_m2 =
      d["near_sensor"]["median_points_per_m2"].as<double>();
}

// The share of coloured points that took another surface's colour
// (datasets/colour_truth.h), for a synthetic dataset.
double WrongColourShare(const Dataset& dataset, const MethodFigures& f,
                        const std::string& stereo_yaml, bool paper_mode,
                        int threads) {
  const DatasetTruth truth = ReadTruth(dataset.truth_file);
  const SceneConfig scene = LoadSceneConfig(dataset.info.scene_file, truth.rig);
  const StereoRig rig = ReadStereoRigFile(stereo_yaml);
  const PointCloud cloud = ReadPointCloud(f.coloured_cloud);
  const ScalarField* flag = cloud.FindScalar("flag");
  if (flag == nullptr) {
    throw InputError(f.coloured_cloud, "flag", "the colouriser's flags",
                     "missing");
  }
  std::vector<Eigen::Vector3d> points(cloud.size());
  std::vector<bool> coloured(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    points[i] = cloud.xyz[i].cast<double>();
    coloured[i] = flag->Value(i) == 0;
  }
  ColourTruthOptions o;
  o.paper_mode = paper_mode;
  o.num_threads = threads;
  return JudgeColours(scene.scene, truth, rig.left, f.left_from_cloud, points,
                      coloured, o)
      .WrongShare();
}

// Colour and evaluate one method's cloud; fills the figures.
int ColourAndEvaluate(const Dataset& dataset, const std::string& dir,
                      const std::string& cloud, const std::string& stereo,
                      bool paper_mode, const CalibrateJobOptions& options,
                      MethodFigures* f) {
  f->coloured_cloud = (fs::path(dir) / "coloured.ply").string();
  std::vector<std::string> colour_args = {
      "--cloud",     cloud,
      "--image",     dataset.scene_left_image,
      "--stereo",    stereo,
      "--extrinsic", f->extrinsic_yaml,
      "--out",       f->coloured_cloud};
  if (paper_mode) colour_args.push_back("--paper");
  int status =
      RunCommand(RunColorize, "colorize", colour_args, options.progress);
  if (status != 0) {
    f->failed_stage = "colorize";
    return status;
  }
  f->left_from_cloud = ReadExtrinsicYaml(f->extrinsic_yaml).left_from_cloud;
  if (!dataset.truth_file.empty()) {
    f->wrong_colour_share =
        WrongColourShare(dataset, *f, stereo, paper_mode, options.threads);
  }
  if (dataset.reference_cloud_file.empty()) {
    f->ok = true;
    return 0;
  }
  f->evaluation_yaml = (fs::path(dir) / "evaluation.yaml").string();
  status =
      RunCommand(RunEvaluate, "evaluate",
                 {"--cloud", f->coloured_cloud, "--reference",
                  dataset.reference_cloud_file, "--out", f->evaluation_yaml,
                  "--threads", std::to_string(options.threads)},
                 options.progress);
  if (status != 0) {
    f->failed_stage = "evaluate";
    return status;
  }
  ReadEvaluation(f->evaluation_yaml, f);
  f->ok = true;
  return 0;
}

}  // namespace

int RunCalibrateJob(const CalibrateJobOptions& options, MethodFigures* full_out,
                    MethodFigures* paper_out,
                    StereoCalibrationResult* stereo_result) {
  MethodFigures full, paper;
  try {
    if (options.out.empty()) {
      throw InputError("--out: expected an output directory");
    }
    const Dataset dataset = ReadDatasetLayout(options.dataset);
    if (dataset.info.board_pairs == 0) {
      throw InputError(dataset.dataset_file, "contents.board_pairs",
                       "board pairs for the stereo calibration", "0");
    }
    EnsureDirectory(options.out);
    const fs::path out(options.out);

    // 1. Stereo.
    StereoJobOptions stereo;
    stereo.left = (fs::path(dataset.dir) / kDatasetBoardsLeftDir).string();
    stereo.right = (fs::path(dataset.dir) / kDatasetBoardsRightDir).string();
    stereo.target = dataset.target_file;
    stereo.out = (out / "stereo").string();
    stereo.solver.num_threads = options.threads;
    stereo.progress = options.progress;
    if (options.progress) std::cerr << "== stereo calibration\n";
    int status = RunStereoJob(stereo, stereo_result);
    if (status != 0) return status;
    const std::string stereo_yaml = (out / "stereo" / "stereo.yaml").string();

    // 2. Axis offset and the cloud.
    AxisJobOptions axis;
    axis.dataset = options.dataset;
    axis.out = (out / "axis.yaml").string();
    axis.cloud_out = (out / "cloud.ply").string();
    axis.solver.num_threads = options.threads;
    axis.progress = options.progress;
    if (options.progress) std::cerr << "== axis-offset calibration\n";
    status = RunAxisJob(axis, nullptr);
    if (status != 0) return status;

    // 3. Extrinsic.
    ExtrinsicJobOptions extrinsic;
    extrinsic.dataset = options.dataset;
    extrinsic.stereo = stereo_yaml;
    extrinsic.axis = axis.out;
    extrinsic.out = (out / "extrinsic.yaml").string();
    extrinsic.pipeline.solver.num_threads = options.threads;
    extrinsic.progress = options.progress;
    if (options.progress) std::cerr << "== lidar-camera extrinsic\n";
    status = RunExtrinsicJob(extrinsic, nullptr);
    if (status != 0) return status;
    full.extrinsic_yaml = extrinsic.out;

    // 4-5. Colour and evaluate.
    status = ColourAndEvaluate(dataset, options.out, axis.cloud_out,
                               stereo_yaml, false, options, &full);
    if (full_out) *full_out = full;
    if (status != 0) return status;

    // The paper's method on the same data.
    if (options.paper_mode_too) {
      const fs::path dir = out / "paper";
      EnsureDirectory(dir.string());
      const std::string cloud = (dir / "cloud.ply").string();
      status = RunCommand(RunCloud, "cloud",
                          {"--dataset", options.dataset, "--out", cloud},
                          options.progress);
      if (status != 0) return status;
      ExtrinsicJobOptions horn = extrinsic;
      horn.axis.clear();  // eq. 2
      horn.out = (dir / "extrinsic_full.yaml").string();
      horn.horn_out = (dir / "extrinsic.yaml").string();
      horn.overlay_dir = (dir / "extrinsic_overlays").string();
      // The uncorrected cloud bends the ball pattern by up to twice the
      // axis offset: the paper matched its balls by hand, the matcher needs
      // a wider distance tolerance here (and Horn's residuals are its
      // figure of merit).
      horn.pipeline.matching.distance_tolerance_m = 0.08;
      horn.pipeline.matching.max_pair_residual_m = 0.08;
      horn.pipeline.matching.tape_tolerance_m = 0.08;
      horn.pipeline.matching.max_unmatched = 3;
      if (options.progress) {
        std::cerr << "== paper mode: balls in the eq. 2 cloud, Horn\n";
      }
      status = RunExtrinsicJob(horn, nullptr);
      if (status != 0) {
        paper.failed_stage = "extrinsic";
      } else {
        paper.extrinsic_yaml = horn.horn_out;
        status = ColourAndEvaluate(dataset, dir.string(), cloud, stereo_yaml,
                                   true, options, &paper);
      }
      if (paper_out) *paper_out = paper;
      if (status != 0) return status;
    }
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    if (full_out) *full_out = full;
    if (paper_out) *paper_out = paper;
    return 1;
  }
}

}  // namespace mmcal
