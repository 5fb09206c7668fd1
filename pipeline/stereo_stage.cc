// The stereo-calibration stage (pipeline/stereo_stage.h):
// every input is checked and every image read and searched before the solve,
// and the outputs are rendered in full before the first file is written.
#include "pipeline/stereo_stage.h"

#include <filesystem>
#include <iostream>
#include <mutex>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>

#include "calib/camera/camera_io.h"
#include "calib/camera/target.h"
#include "calib/camera/target_detector.h"
#include "calib/core/atomic_file.h"
#include "calib/core/file_list.h"
#include "calib/core/input_error.h"
#include "calib/core/parallel.h"
#include "solvers/stereo_report.h"

namespace mmcal {

void WriteStereoOutputs(const StereoCalibrationResult& result,
                        const StereoInputs& inputs, const std::string& out) {
  namespace fs = std::filesystem;
  auto [ros_left, ros_right] = RosCameraInfoPairYaml(result.rig);
  EnsureDirectory(out);
  auto in_out = [&](const char* name) {
    return (fs::path(out) / name).string();
  };
  WriteFilesAtomically(
      {{in_out("stereo.yaml"), StereoCalibrationYaml(result, inputs)},
       {in_out("opencv_stereo.yaml"), OpenCvStereoYaml(result.rig)},
       {in_out("camchain.yaml"), KalibrCamchainYaml(result.rig)},
       {in_out("left.yaml"), std::move(ros_left)},
       {in_out("right.yaml"), std::move(ros_right)},
       {in_out("corner_residuals.csv"),
        StereoCornerResidualsCsv(result, inputs)}});
}

BoardImages ListBoardImages(const std::string& target_file,
                            const std::string& left, const std::string& right) {
  BoardImages images;
  images.target_file = target_file;
  images.target = LoadTargetSpec(target_file);
  images.left_source = left;
  images.right_source = right;
  images.left = ListImages(left, "left");
  images.right = ListImages(right, "right");
  if (images.left.size() != images.right.size()) {
    throw InputError(
        "--left " + left + " has " + std::to_string(images.left.size()) +
        " images but --right " + right + " has " +
        std::to_string(images.right.size()) +
        " (expected one right image per left image, paired by sorted name)");
  }
  return images;
}

namespace {

// One board image, grey, of the size of the first left image (which sets
// `size` when it is still empty).
cv::Mat ReadBoardImage(const std::string& path, bool right_camera,
                       const std::string& first_left, cv::Size* size) {
  const std::string expected_format = "expected a PNG, JPEG, BMP or TIFF file";
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    // OpenCV throws, rather than returning no image, for a header that
    // claims more pixels than it decodes (CV_IO_MAX_IMAGE_PIXELS).
    throw InputError(path + ": cannot read the image: " + e.err + " (" +
                     expected_format + " of at most 2^30 pixels)");
  }
  if (image.empty()) {
    throw InputError(path + ": cannot read the image (" + expected_format +
                     ")");
  }
  if (size->area() == 0) *size = image.size();
  if (image.size() != *size) {
    throw InputError(
        path + ": image is " + std::to_string(image.cols) + "x" +
        std::to_string(image.rows) + ", expected " +
        std::to_string(size->width) + "x" + std::to_string(size->height) +
        " like the first left image " + first_left +
        (right_camera ? " (both cameras must have one image size: the exports "
                        "rectify them together)"
                      : ""));
  }
  return image;
}

// The corners the detector's checks dropped in one image, by reason:
// "1 of the wrong shape, 3 too uncertain" (DetectionReport).
std::string DropReasons(const DetectionReport& report) {
  const std::pair<int, const char*> reasons[] = {
      {report.rejected_window, "with too few pixels in the window"},
      {report.rejected_not_converged, "whose fit did not converge"},
      {report.rejected_shape, "of the wrong shape"},
      {report.rejected_residual, "with too large a fit residual"},
      {report.rejected_uncertain, "too uncertain"}};
  std::string out;
  for (const auto& [count, why] : reasons) {
    if (count == 0) continue;
    if (!out.empty()) out += ", ";
    out += std::to_string(count) + " " + why;
  }
  return out;
}

// What one image gave the calibration, as a clause naming the file first,
// or empty when the target was found and every corner kept. *used: whether
// CalibrateStereo uses the image (at least min_corners corners).
std::string ImageClause(const TargetSpec& target, const std::string& path,
                        const char* camera, int corners,
                        const DetectionReport& report, int min_corners,
                        bool* used) {
  *used = corners >= min_corners;
  const int dropped = report.RejectedCorners();
  const std::string image = std::string(camera) + " camera's image";
  const std::string of_total = std::to_string(dropped) + " of " +
                               std::to_string(corners + dropped) + " corners";
  if (corners == 0) {
    std::string why;
    if (!report.found) {
      why = "the detector found no " +
            std::string(TargetTypeName(target.type)) + " " +
            std::to_string(target.rows) + "x" + std::to_string(target.cols) +
            ": cut by the image border, too foreshortened, blurred or absent";
    } else if (dropped > 0) {
      why =
          "found, but the detector's checks dropped every corner: " + of_total +
          ", " + DropReasons(report);
    } else {
      why = "found, but no corner was kept";
    }
    return path + ": the target was not found in the " + image + " (" + why +
           ")";
  }
  if (dropped == 0 && *used) return "";
  std::string out = path + ": ";
  out += dropped > 0 ? "the detector's checks dropped " + of_total +
                           " in the " + image + " (" + DropReasons(report) +
                           "), " + std::to_string(corners) + " left"
                     : std::to_string(corners) + " corners of the target " +
                           "found in the " + image;
  if (*used) return out + "; the image is used";
  return out + ", fewer than the " + std::to_string(min_corners) +
         " a view needs (min_corners_per_view): the image is not used";
}

// Pair i's detection as one line, or empty when both images kept every
// corner: a clause per image that lacks the target, lost corners to the
// detector's checks or has too few to be used, then whether the pair is
// used. *not_used: whether an image of the pair is not used.
std::string DetectionLine(const BoardImages& images, const StereoView& view,
                          const DetectionReport& left,
                          const DetectionReport& right, size_t i,
                          int min_corners, bool* not_used) {
  bool used[2] = {true, true};
  std::string out;
  for (int side = 0; side < 2; ++side) {
    const std::string clause =
        ImageClause(images.target, side ? images.right[i] : images.left[i],
                    side ? "right" : "left",
                    static_cast<int>((side ? view.right : view.left).size()),
                    side ? right : left, min_corners, &used[side]);
    if (clause.empty()) continue;
    if (!out.empty()) out += "; ";
    out += clause;
  }
  *not_used = !used[0] || !used[1];
  if (out.empty() || !*not_used) return out;
  return out + (!used[0] && !used[1]
                    ? "; the pair is not used"
                    : std::string("; the pair is used by the ") +
                          (used[0] ? "left" : "right") + " camera only");
}

}  // namespace

StereoStage CalibrateStereoFromImages(const BoardImages& images,
                                      const StereoCalibrationConfig& config,
                                      const StereoCalibrationOptions& solver,
                                      bool progress) {
  StereoStage stage;
  const size_t n = images.left.size();
  CHECK_EQ(n, images.right.size());
  stage.views.resize(n);
  // One size for every image of both cameras: the exports rectify the two
  // cameras together (calib/camera/camera_io.h), so a right camera of
  // another size is refused here, before the detection and the solve.
  cv::Size image_size;
  std::mutex progress_mutex;
  int done = 0;
  const std::string first_left = n > 0 ? images.left.front() : "";
  // Pair i's two images, read and searched; pair 0 first (its left image
  // sets the size every other image must have), then the rest on the
  // solver's threads (the detector keeps one AprilTag detector a thread).
  std::vector<DetectionReport> reports(2 * n);
  auto detect_pair = [&](int i) {
    StereoView& view = stage.views[i];
    view.name = std::filesystem::path(images.left[i]).filename().string();
    for (int side = 0; side < 2; ++side) {
      const std::string& path = side ? images.right[i] : images.left[i];
      const cv::Mat image = ReadBoardImage(path, side, first_left, &image_size);
      (side ? view.right : view.left) =
          DetectTarget(images.target, image, {}, &reports[2 * i + side]);
    }
    if (progress) {
      const std::lock_guard<std::mutex> lock(progress_mutex);
      std::cerr << "detecting [" << ++done << "/" << n << "] " << view.name
                << ": left " << view.left.size() << " corners, right "
                << view.right.size() << " corners\n";
    }
  };
  if (n > 0) detect_pair(0);
  ParallelFor(static_cast<int>(n) - 1, ResolveThreadCount(solver.num_threads),
              [&](int i) { detect_pair(i + 1); });
  int seen_left = 0, seen_right = 0;
  for (const StereoView& view : stage.views) {
    seen_left += !view.left.empty();
    seen_right += !view.right.empty();
  }
  if (seen_left == 0 && seen_right == 0) {
    const TargetSpec& target = images.target;
    throw InputError(
        "the target of " + images.target_file + " (" +
        TargetTypeName(target.type) + " " + std::to_string(target.rows) + "x" +
        std::to_string(target.cols) + ") was found in none of the " +
        std::to_string(n) + " image pairs (check rows/cols and the images)");
  }
  for (size_t i = 0; i < n; ++i) {
    bool not_used = false;
    const std::string line = DetectionLine(
        images, stage.views[i], reports[2 * i], reports[2 * i + 1], i,
        solver.min_corners_per_view, &not_used);
    if (line.empty()) continue;
    std::cerr << "mmcal: " << line << "\n";
    (not_used ? stage.not_found : stage.corners_dropped).push_back(line);
  }
  stage.width = image_size.width;
  stage.height = image_size.height;
  StereoCalibrationConfig with_print = config;
  with_print.board_scale_sigma = images.target.scale_sigma;
  stage.calibration = CalibrateStereo(
      images.target.CornerPointsInBoard(), stage.views, stage.width,
      stage.height, stage.width, stage.height, with_print, solver);
  stage.inputs = {
      images.left_source, images.right_source, images.target_file, {}};
  for (const StereoView& v : stage.views) {
    stage.inputs.view_names.push_back(v.name);
  }
  return stage;
}

int RunStereoJob(const StereoJobOptions& options,
                 StereoCalibrationResult* result_out) {
  try {
    if (options.out.empty())
      throw InputError("--out: expected an output directory");
    RequireOutputDirectoryPath(options.out);  // before any work
    const BoardImages images =
        ListBoardImages(options.target, options.left, options.right);
    StereoStage stage = CalibrateStereoFromImages(
        images, options.config, options.solver, options.progress);
    StereoCalibrationResult& result = stage.calibration;
    // A solve refused before it ran (too few views, a failed initialisation)
    // has no estimate: its report would be a table of zeros and NaNs, so
    // only the reason is printed, below.
    if (result.summary.iterations > 0) std::cout << FormatStereoReport(result);
    if (!result.summary.usable) {
      std::cerr << "mmcal: stereo calibration not usable: "
                << result.summary.message << "\nmmcal: no output written\n";
      if (result_out) *result_out = std::move(result);
      return 3;
    }
    WriteStereoOutputs(result, stage.inputs, options.out);
    std::cout << "\nwrote " << options.out
              << "/{stereo.yaml, opencv_stereo.yaml, camchain.yaml, left.yaml, "
                 "right.yaml, corner_residuals.csv}\n";
    if (result_out) *result_out = std::move(result);
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace mmcal
