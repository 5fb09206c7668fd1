// The stereo-calibration job behind `mmcal calibrate-stereo` (stereo_job.h):
// every input is checked and every image read and searched before the solve,
// and the outputs are rendered in full before the first file is written.
#include "tools/stereo_job.h"

#include <filesystem>
#include <iostream>

#include <opencv2/imgcodecs.hpp>

#include "calib/atomic_file.h"
#include "calib/camera_io.h"
#include "calib/input_error.h"
#include "calib/target.h"
#include "calib/target_detector.h"
#include "datasets/image_list.h"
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
       {in_out("right.yaml"), std::move(ros_right)}});
}

int RunStereoJob(const StereoJobOptions& options,
                 StereoCalibrationResult* result_out) {
  try {
    if (options.out.empty())
      throw InputError("--out: expected an output directory");
    const TargetSpec target = LoadTargetSpec(options.target);
    const std::vector<std::string> left = ListImages(options.left, "left");
    const std::vector<std::string> right = ListImages(options.right, "right");
    if (left.size() != right.size()) {
      throw InputError(
          "--left " + options.left + " has " + std::to_string(left.size()) +
          " images but --right " + options.right + " has " +
          std::to_string(right.size()) +
          " (expected one right image per left image, paired by sorted name)");
    }
    std::vector<StereoView> views(left.size());
    // One size for every image of both cameras: the exports rectify the two
    // cameras together (calib/camera_io.h), so a right camera of another
    // size is refused here, before the detection and the solve.
    cv::Size image_size;
    int seen_left = 0, seen_right = 0;
    for (size_t i = 0; i < left.size(); ++i) {
      views[i].name = std::filesystem::path(left[i]).filename().string();
      for (int side = 0; side < 2; ++side) {
        const std::string& path = side ? right[i] : left[i];
        const std::string expected_format =
            "expected a PNG, JPEG, BMP or TIFF file";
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
          throw InputError(path + ": cannot read the image (" +
                           expected_format + ")");
        }
        if (image_size.area() == 0) image_size = image.size();
        if (image.size() != image_size) {
          throw InputError(
              path + ": image is " + std::to_string(image.cols) + "x" +
              std::to_string(image.rows) + ", expected " +
              std::to_string(image_size.width) + "x" +
              std::to_string(image_size.height) +
              " like the first left image " + left.front() +
              (side ? " (both cameras must have one image size: the exports "
                      "rectify them together)"
                    : ""));
        }
        CornerObservations corners = DetectTarget(target, image);
        (side ? seen_right : seen_left) += !corners.empty();
        (side ? views[i].right : views[i].left) = std::move(corners);
      }
      if (options.progress) {
        std::cerr << "detecting [" << i + 1 << "/" << left.size() << "] "
                  << views[i].name << ": left " << views[i].left.size()
                  << " corners, right " << views[i].right.size()
                  << " corners\n";
      }
    }
    if (seen_left == 0 && seen_right == 0) {
      throw InputError(
          "the target of " + options.target + " (" +
          TargetTypeName(target.type) + " " + std::to_string(target.rows) +
          "x" + std::to_string(target.cols) + ") was found in none of the " +
          std::to_string(left.size()) +
          " image pairs (check rows/cols and the images)");
    }
    StereoCalibrationResult result =
        CalibrateStereo(target.CornerPointsInBoard(), views, image_size.width,
                        image_size.height, image_size.width, image_size.height,
                        options.config, options.solver);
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
    StereoInputs inputs{options.left, options.right, options.target, {}};
    for (const StereoView& v : views) inputs.view_names.push_back(v.name);
    WriteStereoOutputs(result, inputs, options.out);
    std::cout << "\nwrote " << options.out
              << "/{stereo.yaml, opencv_stereo.yaml, camchain.yaml, left.yaml, "
                 "right.yaml}\n";
    if (result_out) *result_out = std::move(result);
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace mmcal
