// Reading a colour image, shared by the stages and commands that colour or
// detect in scene images (colorize, calibrate-extrinsic,
// calibrate-extrinsic-single, the chain). Throws InputError naming the file.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/camera/stereo_rig.h"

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

// The scene pair must have the rig's image sizes (`rig_file` names where
// the rig came from): calibrations from another image size do not apply.
void RequireSceneImageSizes(const cv::Mat& left, const std::string& left_path,
                            const cv::Mat& right, const std::string& right_path,
                            const StereoRig& rig, const std::string& rig_file);

}  // namespace mmcal
