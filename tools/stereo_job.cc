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

void WriteStereoOutputs(const StereoCalibrationResult& result, const StereoInputs& inputs,
                        const std::string& out) {
  namespace fs = std::filesystem;
  const std::string stereo_yaml = StereoCalibrationYaml(result, inputs);
  const std::string opencv_yaml = OpenCvStereoYaml(result.rig);
  const std::string camchain = KalibrCamchainYaml(result.rig);
  EnsureDirectory(out);
  WriteFileAtomically((fs::path(out) / "stereo.yaml").string(), stereo_yaml);
  WriteFileAtomically((fs::path(out) / "opencv_stereo.yaml").string(), opencv_yaml);
  WriteFileAtomically((fs::path(out) / "camchain.yaml").string(), camchain);
  WriteRosCameraInfoPair(result.rig, (fs::path(out) / "left.yaml").string(),
                         (fs::path(out) / "right.yaml").string());
}

int RunStereoJob(const StereoJobOptions& options, StereoCalibrationResult* result_out) {
  try {
    if (options.out.empty()) throw InputError("--out: expected an output directory");
    const TargetSpec target = LoadTargetSpec(options.target);
    const std::vector<std::string> left = ListImages(options.left, "left");
    const std::vector<std::string> right = ListImages(options.right, "right");
    if (left.size() != right.size()) {
      throw InputError("--left " + options.left + " has " + std::to_string(left.size()) +
                       " images but --right " + options.right + " has " +
                       std::to_string(right.size()) +
                       " (expected one right image per left image, paired by sorted name)");
    }
    std::vector<StereoView> views(left.size());
    cv::Size left_size, right_size;
    int seen_left = 0, seen_right = 0;
    for (size_t i = 0; i < left.size(); ++i) {
      views[i].name = std::filesystem::path(left[i]).filename().string();
      for (int side = 0; side < 2; ++side) {
        const std::string& path = side ? right[i] : left[i];
        const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
        if (image.empty()) {
          throw InputError(path + ": cannot read the image (expected a PNG, JPEG, BMP or TIFF file)");
        }
        cv::Size& size = side ? right_size : left_size;
        if (size.area() == 0) size = image.size();
        if (image.size() != size) {
          throw InputError(path + ": image is " + std::to_string(image.cols) + "x" +
                           std::to_string(image.rows) + ", expected " +
                           std::to_string(size.width) + "x" + std::to_string(size.height) +
                           " like the first " + (side ? "right" : "left") + " image");
        }
        CornerObservations corners = DetectTarget(target, image);
        (side ? seen_right : seen_left) += !corners.empty();
        (side ? views[i].right : views[i].left) = std::move(corners);
      }
      if (options.progress) {
        std::cerr << "detecting [" << i + 1 << "/" << left.size() << "] " << views[i].name
                  << ": left " << views[i].left.size() << " corners, right "
                  << views[i].right.size() << " corners\n";
      }
    }
    if (seen_left == 0 && seen_right == 0) {
      throw InputError("the target of " + options.target + " (" + TargetTypeName(target.type) +
                       " " + std::to_string(target.rows) + "x" + std::to_string(target.cols) +
                       ") was found in none of the " + std::to_string(left.size()) +
                       " image pairs (check rows/cols and the images)");
    }
    StereoCalibrationResult result =
        CalibrateStereo(target.CornerPointsInBoard(), views, left_size.width,
                        left_size.height, right_size.width, right_size.height,
                        options.config, options.solver);
    std::cout << FormatStereoReport(result);
    if (!result.summary.usable) {
      std::cerr << "mmcal: stereo calibration not usable: " << result.summary.message
                << "\nmmcal: no output written\n";
      if (result_out) *result_out = std::move(result);
      return 3;
    }
    StereoInputs inputs{options.left, options.right, options.target, {}};
    for (const StereoView& v : views) inputs.view_names.push_back(v.name);
    WriteStereoOutputs(result, inputs, options.out);
    std::cout << "\nwrote " << options.out
              << "/{stereo.yaml, opencv_stereo.yaml, camchain.yaml, left.yaml, right.yaml}\n";
    if (result_out) *result_out = std::move(result);
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace mmcal
