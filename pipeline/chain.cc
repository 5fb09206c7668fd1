// The chain (pipeline/chain.h): each stage in memory on the inputs read
// once, then the files the stage commands would write.
#include "pipeline/chain.h"

#include <filesystem>
#include <functional>
#include <future>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"
#include "calib/io/ros_export.h"
#include "datasets/colour_truth.h"
#include "pipeline/evaluate_stage.h"
#include "pipeline/image_file.h"
#include "pipeline/run_summary.h"
#include "report/run_report.h"
#include "solvers/axis_report.h"
#include "solvers/extrinsic_report.h"
#include "solvers/stereo_report.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// Starts stage `name`: closes the previous stage's wall time in
// r->stage_times_s and prints the progress line.
void Progress(const ChainOptions& o, const std::string& name, ChainResult* r) {
  if (!r->stage_times_s.empty()) {
    r->stage_times_s.back().second = SecondsSince(r->stage_start);
  }
  r->stage_times_s.push_back({name, 0.0});
  r->stage_start = Now();
  if (o.progress) std::cerr << "== " << name << "\n";
}

std::string Fixed1(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.1f", v);
  return b;
}

void Fail(const std::string& stage, const std::string& message,
          ChainResult* r) {
  r->status = 3;
  r->failed_stage = stage;
  r->message = message;
}

// The share of coloured points that took another surface's colour
// (datasets/colour_truth.h), each judged against where its return truly hit
// (TrueReturnPoints): synthetic datasets with their scene only. `cloud` is
// `lidar` coloured (the same points in the same order).
double WrongColourShare(const DatasetInputs& inputs, const StereoRig& rig,
                        const Rigid3d& left_from_cloud, const LidarCloud& lidar,
                        const PointCloud& cloud, bool paper_mode, int threads) {
  if (!inputs.truth || !inputs.scene) return std::nan("");
  const ScalarField* flag = cloud.FindScalar("flag");
  CHECK(flag != nullptr);
  CHECK_EQ(lidar.points.size(), cloud.size());
  const Scene& scene = inputs.scene->scene;
  std::vector<Eigen::Vector3d> points(cloud.size());
  std::vector<bool> coloured(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    points[i] = cloud.xyz[i].cast<double>();
    coloured[i] = flag->Value(i) == 0;
  }
  const std::vector<std::optional<Eigen::Vector3d>> truly_hit =
      TrueReturnPoints(scene, *inputs.truth, lidar.points, &coloured, threads);
  ColourTruthOptions o;
  o.paper_mode = paper_mode;
  o.num_threads = threads;
  return JudgeColours(scene, *inputs.truth, rig.left, left_from_cloud, points,
                      coloured, o, &truly_hit)
      .WrongShare();
}

// Colours `cloud` with left_from_cloud (and the covariance, when given),
// and evaluates it against the dataset's reference. False, with the stage
// and the reason in `figures`, when nothing could be coloured or the
// registration failed.
// The reference is prepared on first use into *reference and kept for the
// next cloud.
bool ColourAndEvaluate(const DatasetInputs& inputs, const LidarCloud& cloud,
                       const StereoRig& rig, const Rigid3d& left_from_cloud,
                       const ProjectionCovariance* covariance, bool paper_mode,
                       const ChainOptions& o,
                       std::unique_ptr<EvaluationReference>* reference,
                       ColourAndEvaluation* out, MethodFigures* figures) {
  figures->left_from_cloud = left_from_cloud;
  std::string why;
  if (!CheckColorizeInputs(inputs.scene_left, rig.left, &why)) {
    throw InputError(inputs.layout.scene_left_image, "image",
                     "an image the calibrated left camera can colour from",
                     why);
  }
  ColorizeOptions colour = o.colour;
  if (paper_mode) {
    colour = ColorizeOptions::Paper();
    colour.z_min_m = o.colour.z_min_m;
    colour.num_threads = o.colour.num_threads;
  }
  out->colour = ColourCloud(FloatPositions(cloud), inputs.scene_left, rig.left,
                            left_from_cloud, covariance, colour);
  out->colour.paper_mode = paper_mode;
  const ColorizeSummary& summary = out->colour.summary;
  if (o.progress) {
    std::cerr << "colorize: " << summary.input_points << " points ("
              << ColourCountsText(summary) << ") in " << summary.total_s * 1e3
              << " ms, " << (paper_mode ? "paper mode" : "full mode") << "\n";
  }
  if (summary.Count(ColourFlag::kColoured) == 0) {
    figures->failed_stage = "colour";
    figures->message = "no point of the cloud could be coloured (" +
                       ColourCountsText(summary) + ")";
    return false;
  }
  figures->wrong_colour_share =
      WrongColourShare(inputs, rig, left_from_cloud, cloud, out->colour.cloud,
                       paper_mode, o.threads);
  if (!inputs.reference) {
    figures->ok = true;
    return true;
  }
  const std::vector<uint8_t> include = ColouredMask(
      out->colour.cloud, "the coloured cloud", false, &out->coloured_only);
  if (*reference == nullptr) {
    *reference = std::make_unique<EvaluationReference>(
        *inputs.reference, o.evaluation.reference_voxel_m);
  }
  out->evaluation = RegisterAndEvaluate(
      out->colour.cloud, reference->get(), Rigid3d(), o.icp, o.evaluation,
      TruthColourFn(), out->coloured_only ? &include : nullptr);
  const CloudEvaluation& ev = *out->evaluation;
  if (o.reports && ev.usable) {
    PrintEvaluation(
        ev, o.evaluation,
        {paper_mode ? "the paper-mode cloud" : "the coloured cloud",
         inputs.layout.reference_cloud_file, "", out->coloured_only});
  }
  if (!ev.scale.ok)
    RequireSameScale(ev.scale, inputs.layout.reference_cloud_file);
  if (!ev.usable) {
    figures->failed_stage = "evaluate";
    figures->message = ev.message;
    return false;
  }
  figures->rmse_m = ev.point_to_plane.rmse_m;
  figures->mae_m = ev.point_to_plane.mae_m;
  figures->std_m = ev.point_to_plane.std_m;
  figures->density_all_per_m2 = ev.density_all.median_points_per_m2;
  figures->density_near_per_m2 = ev.density_near_sensor.median_points_per_m2;
  figures->ok = true;
  return true;
}

// Stages 1-2: the stereo pair, then the axis offset and the cloud.
bool RunStereoAndAxis(const DatasetInputs& inputs, const ChainOptions& o,
                      ChainResult* r) {
  const Dataset& d = inputs.layout;
  if (o.given_stereo) {
    Progress(o, "stereo calibration (given)", r);
    r->stereo = *o.given_stereo;
  } else {
    BoardImages images;  // inputs.target checked by RunChain
    images.target_file = d.target_file;
    images.target = *inputs.target;
    images.left_source = (fs::path(d.dir) / kDatasetBoardsLeftDir).string();
    images.right_source = (fs::path(d.dir) / kDatasetBoardsRightDir).string();
    images.left = inputs.board_left_images;
    images.right = inputs.board_right_images;
    Progress(o, "stereo calibration", r);
    r->stereo = CalibrateStereoFromImages(images, o.stereo_config,
                                          o.stereo_solver, o.progress);
  }
  r->stereo_ran = true;
  const StereoCalibrationResult& stereo = r->stereo.calibration;
  if (o.reports && stereo.summary.iterations > 0) {
    std::cout << FormatStereoReport(stereo);
  }
  if (!r->stereo.calibration.summary.usable) {
    Fail("stereo", r->stereo.calibration.summary.message, r);
    return false;
  }
  Progress(o, "axis-offset calibration", r);
  r->axis = RunAxisStage(inputs.sweep, d.sweep_file, o.axis);
  if (o.reports) std::cout << FormatAxisReport(r->axis.calibration);
  if (!r->axis.calibration.summary.usable) {
    Fail("axis", r->axis.calibration.summary.message, r);
    return false;
  }
  return true;
}

// Colours `cloud` with a refined extrinsic and the stereo calibration's
// covariance carried with it (full mode), and evaluates it
// (ColourAndEvaluate).
bool ColourRefinedAndEvaluate(const DatasetInputs& inputs,
                              const LidarCloud& cloud,
                              const ExtrinsicPipelineResult& extrinsic,
                              const ChainResult* r, const ChainOptions& o,
                              std::unique_ptr<EvaluationReference>* reference,
                              ColourAndEvaluation* out,
                              MethodFigures* figures) {
  std::string note;
  const std::optional<ProjectionCovariance> covariance =
      ColourCovariance(extrinsic.result.summary.covariance, "the extrinsic",
                       &r->stereo.calibration.summary.covariance,
                       "the stereo calibration", &note);
  if (o.progress && !note.empty()) std::cerr << "colorize: " << note << "\n";
  return ColourAndEvaluate(inputs, cloud, r->stereo.calibration.rig,
                           extrinsic.result.left_from_cloud,
                           covariance ? &*covariance : nullptr, false, o,
                           reference, out, figures);
}

// Stage 3 and 4-5: the image balls (once), the extrinsic, then the
// calibrated cloud coloured and evaluated.
bool RunExtrinsicAndColour(const DatasetInputs& inputs, const ChainOptions& o,
                           const ExtrinsicPipelineOptions& pipeline,
                           std::unique_ptr<EvaluationReference>* reference,
                           ChainResult* r) {
  const StereoRig& rig = r->stereo.calibration.rig;
  const std::optional<CloudAxis> cloud_axis =
      CloudAxisOf(r->axis.cloud, r->axis.calibration);
  r->extrinsic = RunExtrinsicStage(
      r->axis.cloud, r->image_balls, inputs.scene_left, inputs.scene_right, rig,
      inputs.tape, pipeline, cloud_axis ? &*cloud_axis : nullptr,
      &r->stereo.calibration.summary.covariance);
  if (o.reports) {
    std::cout << FormatPipeline(r->extrinsic);
    if (r->extrinsic.ok) {
      std::cout << FormatExtrinsicReport(r->extrinsic.result,
                                         r->extrinsic.stages);
    }
  }
  if (!r->extrinsic.ok) {
    Fail("extrinsic", r->extrinsic.stage + ": " + r->extrinsic.message, r);
    return false;
  }
  Progress(o, "colour and evaluate", r);
  if (!ColourRefinedAndEvaluate(inputs, r->axis.cloud, r->extrinsic, r, o,
                                reference, &r->full_output, &r->full)) {
    Fail(r->full.failed_stage, r->full.message, r);
    return false;
  }
  return true;
}

// The paper's method's extrinsic: the eq. 2 cloud's balls matched to the
// image balls found for the full chain, Horn. Reads only its arguments, so
// it runs on its own thread while the full extrinsic is solved.
ExtrinsicPipelineResult AlignPaperMode(const LidarCloud& prior_cloud,
                                       const ImageBalls& image_balls,
                                       const BallTape& tape,
                                       const ExtrinsicPipelineOptions& full,
                                       const SphereMatchingOptions& matching) {
  ExtrinsicPipelineOptions pipeline = full;
  pipeline.matching = matching;
  std::vector<Eigen::Vector3d> points;
  std::vector<double> sigmas;
  CloudPointsAndSigmas(prior_cloud, &points, &sigmas);
  return MatchAndAlign(points, sigmas, image_balls, &tape, pipeline);
}

// The rest of paper mode on r->paper_horn: paper-mode colouring and the
// evaluation.
void ColourPaperMode(const DatasetInputs& inputs, const ChainOptions& o,
                     std::unique_ptr<EvaluationReference>* reference,
                     ChainResult* r) {
  Progress(o, "paper mode: colour and evaluate", r);
  r->paper_ran = true;
  if (o.progress) {
    std::cerr << "paper mode: " << r->paper_horn.lidar.spheres.size()
              << " balls (" << r->paper_horn.lidar.num_candidates
              << " candidates) in the eq. 2 cloud in "
              << Fixed1(r->paper_horn.lidar_time_s)
              << " s (beside the full extrinsic)\n";
  }
  if (!r->paper_horn.ok) {
    r->paper.failed_stage = "extrinsic (" + r->paper_horn.stage + ")";
    r->paper.message = r->paper_horn.message;
    return;
  }
  ColourAndEvaluate(inputs, r->axis.prior_cloud, r->stereo.calibration.rig,
                    r->paper_horn.stages.horn, nullptr, true, o, reference,
                    &r->paper_output, &r->paper);
}

// The full chain's extrinsic, colouring and evaluation on the eq. 2 cloud:
// the same image balls and stereo rig, no axis uncertainty carried, paper
// mode's ball matching (the uncorrected cloud bends the ball pattern).
void RunWithoutOffsetModel(const DatasetInputs& inputs, const ChainOptions& o,
                           const ExtrinsicPipelineOptions& full,
                           std::unique_ptr<EvaluationReference>* reference,
                           ChainResult* r) {
  Progress(o, "without the offset model: extrinsic, colour and evaluate", r);
  r->without_offset_model_ran = true;
  ExtrinsicPipelineOptions pipeline = full;
  pipeline.matching = o.paper_matching;
  ExtrinsicPipelineResult& extrinsic = r->without_offset_model_extrinsic;
  extrinsic = RunExtrinsicStage(
      r->axis.prior_cloud, r->image_balls, inputs.scene_left,
      inputs.scene_right, r->stereo.calibration.rig, inputs.tape, pipeline,
      nullptr, &r->stereo.calibration.summary.covariance);
  MethodFigures& figures = r->without_offset_model;
  if (!extrinsic.ok) {
    figures.failed_stage = "extrinsic (" + extrinsic.stage + ")";
    figures.message = extrinsic.message;
    return;
  }
  ColourRefinedAndEvaluate(inputs, r->axis.prior_cloud, extrinsic, r, o,
                           reference, &r->without_offset_model_output,
                           &figures);
}

// Stage 3 on: the image balls (once, for both methods), then the full
// extrinsic, colour and evaluation while paper mode's Horn runs beside it,
// then paper mode's colouring.
void RunExtrinsicOn(const DatasetInputs& inputs, const ChainOptions& o,
                    ChainResult* r) {
  const StereoRig& rig = r->stereo.calibration.rig;
  const Dataset& d = inputs.layout;
  RequireSceneImageSizes(inputs.scene_left, d.scene_left_image,
                         inputs.scene_right, d.scene_right_image, rig,
                         "the stereo calibration");
  const ExtrinsicPipelineOptions pipeline = ResolvePipelineOptions(o.extrinsic);
  Progress(o, "lidar-camera extrinsic", r);
  r->image_balls =
      DetectImageBalls(inputs.scene_left, inputs.scene_right, rig, pipeline);
  std::future<ExtrinsicPipelineResult> paper;
  if (o.paper_mode_too) {
    paper = std::async(std::launch::async, AlignPaperMode,
                       std::cref(r->axis.prior_cloud),
                       std::cref(r->image_balls), std::cref(inputs.tape),
                       std::cref(pipeline), std::cref(o.paper_matching));
  }
  std::unique_ptr<EvaluationReference> reference;  // prepared once
  // Paper mode needs only the stereo pair, the eq. 2 cloud and the image
  // balls: it runs whether or not the full extrinsic succeeded. get()
  // waits for it, and rethrows what it threw.
  try {
    RunExtrinsicAndColour(inputs, o, pipeline, &reference, r);
  } catch (...) {
    if (paper.valid()) paper.wait();
    throw;
  }
  if (o.paper_mode_too) {
    r->paper_horn = paper.get();
    ColourPaperMode(inputs, o, &reference, r);
  }
  if (o.without_offset_model_too) {
    RunWithoutOffsetModel(inputs, o, pipeline, &reference, r);
  }
}

// The ROS forms of the calibrations that succeeded (calib/io/ros_export.h),
// each named by its file in OUT.
RosRigTransforms RosTransformsOf(const ChainResult& r) {
  RosRigTransforms t;
  if (r.stereo.calibration.summary.usable) {
    t.right_from_left = r.stereo.calibration.rig.right_from_left;
    t.right_from_left_source = "stereo/stereo.yaml: right_from_left";
  }
  if (r.axis.calibration.summary.usable) {
    t.servo_from_lidar = r.axis.calibration.servo_from_lidar;
    t.servo_from_lidar_source = "axis.yaml: servo_from_lidar";
  }
  if (r.extrinsic.ok) {
    t.left_from_cloud = r.extrinsic.result.left_from_cloud;
    t.left_from_cloud_source = "extrinsic.yaml: left_from_cloud";
  }
  return t;
}

// Writes OUT/ros/ (static_transforms.sh, and rig.urdf with the extrinsic)
// and returns ", ros/NAME" for each file written.
std::string WriteRosFiles(const ChainResult& r, const fs::path& dir) {
  const auto files = RosExportFiles(RosTransformsOf(r), (dir / "ros").string());
  if (files.empty()) return "";
  EnsureDirectory((dir / "ros").string());
  WriteFilesAtomically(files);
  std::string written;
  for (const auto& file : files) {
    written += ", ros/" + fs::path(file.first).filename().string();
  }
  return written;
}

}  // namespace

SphereMatchingOptions ChainOptions::PaperMatching() {
  SphereMatchingOptions m = ExtrinsicPipelineOptions::PingPongBalls().matching;
  m.distance_tolerance_m = 0.08;
  m.max_pair_residual_m = 0.08;
  m.tape_tolerance_m = 0.08;
  m.max_unmatched = 3;
  return m;
}

ChainOptions ChainOptions::Resolved() const {
  ChainOptions o = *this;
  o.stereo_solver.num_threads = threads;
  o.axis.solver.num_threads = threads;
  // The balls the extrinsic uses rest on the walls the axis calibration
  // fits: it leaves them out at the same radius.
  o.axis.solver.ball_radius_m = extrinsic.ball_radius_m;
  o.axis.progress = progress;
  o.extrinsic.pipeline.solver.num_threads = threads;
  o.extrinsic.progress = progress;
  o.evaluation.num_threads = threads;
  o.icp.num_threads = threads;
  return o;
}

ChainResult RunChain(const DatasetInputs& inputs, const ChainOptions& options) {
  const SteadyTime start = Now();
  const ChainOptions o = options.Resolved();
  ChainResult r;
  r.options = o;
  if (!inputs.target && !o.given_stereo) {
    throw InputError(inputs.layout.dataset_file, "contents.board_pairs",
                     "board pairs for the stereo calibration", "0");
  }
  // Degenerate data is refused before the first stage: nothing written.
  const std::string degenerate =
      ScenePairDegeneracy(inputs.scene_left, inputs.layout.scene_left_image,
                          inputs.scene_right, inputs.layout.scene_right_image);
  if (!degenerate.empty()) {
    Fail("scene pair", degenerate, &r);
  } else if (RunStereoAndAxis(inputs, o, &r)) {
    RunExtrinsicOn(inputs, o, &r);
  }
  if (!r.stage_times_s.empty()) {
    r.stage_times_s.back().second = SecondsSince(r.stage_start);
  }
  r.total_s = SecondsSince(start);
  return r;
}

std::string WriteChainOutputs(const ChainResult& r, const DatasetInputs& inputs,
                              const std::string& out) {
  const fs::path dir(out);
  auto in_out = [&](const fs::path& name) { return (dir / name).string(); };
  std::ostringstream written;
  const StereoStage& stereo = r.stereo;
  if (!stereo.calibration.summary.usable) return "nothing written";
  EnsureDirectory(out);
  WriteStereoOutputs(stereo.calibration, stereo.inputs, in_out("stereo"));
  written << "wrote " << in_out("stereo") << "/";
  // The ROS forms of every stage that succeeded (r is complete here).
  written << WriteRosFiles(r, dir);
  if (!r.axis.calibration.summary.usable) return written.str();
  WriteAxisCalibrationYaml(in_out("axis.yaml"), r.axis.calibration,
                           r.axis.inputs);
  WritePointCloud(in_out("cloud.ply"), ToPointCloud(r.axis.cloud));
  written << ", axis.yaml, cloud.ply";
  const StereoRig& rig = stereo.calibration.rig;
  const ExtrinsicInputs extrinsic_inputs{
      inputs.layout.dir, in_out("stereo/stereo.yaml"), in_out("axis.yaml")};
  if (r.extrinsic.ok) {
    const std::string overlays = in_out("extrinsic_overlays");
    const auto files = ExtrinsicFiles(r.extrinsic, inputs.scene_left,
                                      inputs.scene_right, rig, extrinsic_inputs,
                                      in_out("extrinsic.yaml"), overlays, "");
    EnsureDirectory(overlays);
    WriteFilesAtomically(files);
    written << ", extrinsic.yaml, extrinsic_overlays/";
  }
  auto write_colour = [&](const ColourAndEvaluation& c, const fs::path& sub) {
    const std::string coloured = (dir / sub / "coloured.ply").string();
    WriteColouredCloud(coloured, c.colour);
    written << ", " << (sub / "coloured.ply").string();
    if (c.evaluation && c.evaluation->usable) {
      WriteFileAtomically(
          (dir / sub / "evaluation.yaml").string(),
          EvaluationYaml(*c.evaluation, r.options.evaluation,
                         {coloured, inputs.layout.reference_cloud_file, "",
                          c.coloured_only}));
      written << ", " << (sub / "evaluation.yaml").string();
    }
  };
  if (r.full.ok) write_colour(r.full_output, "");
  if (r.paper_ran && r.paper_horn.ok) {
    const fs::path paper = dir / "paper";
    EnsureDirectory(paper.string());
    WritePointCloud((paper / "cloud.ply").string(),
                    ToPointCloud(r.axis.prior_cloud));
    ExtrinsicInputs horn_inputs = extrinsic_inputs;
    horn_inputs.axis = "(none: the paper's eq. 2 cloud)";
    WriteFileAtomically(
        (paper / "extrinsic.yaml").string(),
        ExtrinsicCalibrationYaml(HornOnlyResult(r.paper_horn.stages.horn),
                                 r.paper_horn.stages, horn_inputs));
    written << ", paper/cloud.ply, paper/extrinsic.yaml";
    if (r.paper_output.colour.summary.Count(ColourFlag::kColoured) > 0) {
      write_colour(r.paper_output, "paper");
    }
  }
  WriteFileAtomically(in_out("run.yaml"), RunSummaryYaml(r, inputs.layout.dir));
  written << ", run.yaml";
  written << " in " << out;
  if (r.status != 0) {
    written << "\nnot written: the stages after " << r.failed_stage
            << " (it failed: " << r.message << ")";
  }
  if (r.paper_ran && !r.paper.ok) {
    written << "\npaper mode (the comparison) stopped at its "
            << r.paper.failed_stage << " stage: " << r.paper.message
            << (r.paper_horn.ok ? "" : "; OUT/paper/ not written");
  }
  return written.str();
}

int RunCalibrateJob(const CalibrateJobOptions& options, ChainResult* result,
                    DatasetInputs* inputs_out) {
  try {
    if (options.out.empty()) {
      throw InputError("--out: expected an output directory");
    }
    RequireOutputDirectoryPath(options.out);  // before any work
    if (options.progress) std::cerr << "== reading " << options.dataset << "\n";
    DatasetInputs inputs = LoadDatasetInputs(options.dataset);
    if (options.progress && !inputs.scene_note.empty()) {
      std::cerr << "mmcal: no wrong-colour share: " << inputs.scene_note
                << "\n";
    }
    ChainOptions chain;
    chain.threads = options.threads;
    chain.progress = options.progress;
    chain.paper_mode_too = options.paper_mode_too;
    chain.extrinsic.ball_radius_m = options.ball_radius_m;
    chain.reports = true;
    ChainResult r = RunChain(inputs, chain);
    const std::string written = WriteChainOutputs(r, inputs, options.out);
    std::cout << "\n" << written << "\n";
    if (options.report && r.stereo.calibration.summary.usable) {
      // The report reads what was just written; a report that cannot be
      // made is said, and the calibration's files and exit code stand.
      try {
        RunReportOptions report;
        report.run_dir = options.out;
        if (options.progress) std::cerr << "== report\n";
        std::cout << "report: " << WriteRunReport(report).message << "\n";
      } catch (const std::exception& e) {
        std::cerr << "mmcal: no report written: " << e.what() << "\n";
      }
    }
    if (options.progress) {
      std::cerr << "stage times:";
      for (const auto& [name, seconds] : r.stage_times_s) {
        std::cerr << " " << name << " " << Fixed1(seconds) << " s;";
      }
      std::cerr << " total " << Fixed1(r.total_s) << " s\n";
    }
    if (r.status != 0) {
      std::cerr << "mmcal: calibration failed at the " << r.failed_stage
                << " stage: " << r.message << "\n";
    }
    const int status = r.status;
    if (result != nullptr) *result = std::move(r);
    if (inputs_out != nullptr) *inputs_out = std::move(inputs);
    return status;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\nmmcal: no output written\n";
    return 1;
  }
}

}  // namespace mmcal
