#include "pipeline/image_file.h"

#include <opencv2/imgcodecs.hpp>

#include "calib/core/input_error.h"
#include "calib/core/input_file.h"

namespace mmcal {

cv::Mat ReadColourImage(const std::string& path) {
  RequireInputFile(path, "image");
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw InputError(path, "image", "a PNG, JPEG, BMP or TIFF image",
                     "an unreadable file (" + e.err + ")");
  }
  if (image.empty()) {
    throw InputError(path, "image", "a PNG, JPEG, BMP or TIFF image",
                     "a file OpenCV cannot decode, or no such file");
  }
  return image;
}

void RequireImageSize(const cv::Mat& image, const std::string& path,
                      const CameraIntrinsics& camera,
                      const std::string& size_source,
                      const std::string& mismatch_note) {
  if (image.cols == camera.width && image.rows == camera.height) return;
  throw InputError(path, "size",
                   std::to_string(camera.width) + "x" +
                       std::to_string(camera.height) + ", " + size_source,
                   std::to_string(image.cols) + "x" +
                       std::to_string(image.rows) + " (" + mismatch_note + ")");
}

void RequireSceneImageSizes(const cv::Mat& left, const std::string& left_path,
                            const cv::Mat& right, const std::string& right_path,
                            const StereoRig& rig, const std::string& rig_file) {
  const std::string other_size =
      "calibrations from another image size do not apply";
  RequireImageSize(left, left_path, rig.left,
                   "the left camera's size in " + rig_file, other_size);
  RequireImageSize(right, right_path, rig.right,
                   "the right camera's size in " + rig_file, other_size);
}

}  // namespace mmcal
