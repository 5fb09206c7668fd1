// Reading a colour image given on the command line, shared by the commands
// that colour or detect in scene images (colorize, calibrate-extrinsic,
// calibrate-extrinsic-single). Throws InputError naming the file.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "calib/camera_model.h"

namespace mmcal {

// BGR, 8 bits a channel.
cv::Mat ReadColourImage(const std::string& path);

// The image must be camera's size; `size_source` says where that size came
// from ("the left camera's size in stereo.yaml", "the size given in
// --camera"), and `mismatch_note` why another size is refused.
void RequireImageSize(const cv::Mat& image, const std::string& path,
                      const CameraIntrinsics& camera,
                      const std::string& size_source,
                      const std::string& mismatch_note);

}  // namespace mmcal
