// A calibrated stereo pair: both cameras and right_from_left.
#pragma once

#include "calib/camera/camera_model.h"
#include "calib/core/rigid.h"

namespace mmcal {

struct StereoRig {
  CameraIntrinsics left;
  CameraIntrinsics right;
  Rigid3d right_from_left;  // p_in_right = right_from_left * p_in_left
};

}  // namespace mmcal
