// Calibration exports for other tools, and a reader to check them.
//
// Three formats, all written through WriteFileAtomically:
//  * OpenCV stereo YAML (cv::FileStorage): K1 D1 K2 D2 R T plus the
//    stereoRectify outputs R1 R2 P1 P2 Q, named as cv::stereoCalibrate and
//    cv::stereoRectify name them. R, T take points from camera 1 (left) to
//    camera 2 (right), i.e. they are right_from_left; T is in metres.
//  * ROS camera_info YAML (camera_calibration_parsers layout), one file per
//    camera, with the rectification of cv::stereoRectify; the right camera's
//    projection carries Tx = -fx' * baseline in P[0][3].
//  * Kalibr camchain YAML (pinhole-radtan), cam1's T_cn_cnm1 = right_from_left.
// All three share our pixel convention (pixel centres at integer
// coordinates), so intrinsics are written unchanged. docs/formats.md
// describes the files and who reads them.
#pragma once

#include <string>
#include <utility>

#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/camera/stereo_rig.h"

namespace mmcal {

// --- OpenCV matrices --------------------------------------------------------

// m as a CV_64F matrix of the same shape.
cv::Mat ToCvMat(const Eigen::MatrixXd& m);

// The camera matrix K (3x3) and the distortion row [k1 k2 p1 p2 k3] (1x5)
// that OpenCV's functions take, CV_64F.
cv::Mat CvCameraMatrix(const CameraIntrinsics& camera);
cv::Mat CvDistortionRow(const CameraIntrinsics& camera);

// cv::stereoRectify of a rig with CALIB_ZERO_DISPARITY and alpha = 0 (only
// valid pixels in the rectified images), at the rig's image size. All CV_64F.
struct StereoRectification {
  cv::Mat rect_left_from_left;    // R1, 3x3
  cv::Mat rect_right_from_right;  // R2, 3x3
  cv::Mat projection_left;        // P1, 3x4, rectified left frame -> pixels
  cv::Mat projection_right;       // P2, 3x4, P2(0,3) = -fx' * baseline_m
  cv::Mat disparity_to_depth;     // Q, 4x4
};

// Throws InputError if the two cameras' image sizes differ or are not
// positive (stereoRectify needs one common size).
StereoRectification ComputeStereoRectification(const StereoRig& rig);

// --- OpenCV stereo YAML ----------------------------------------------------

// Keys: image_width, image_height, K1, D1 (1x5 [k1 k2 p1 p2 k3]), K2, D2,
// R (3x3), T (3x1, metres), R1, R2, P1, P2, Q.
std::string OpenCvStereoYaml(const StereoRig& rig);
void WriteOpenCvStereoYaml(const StereoRig& rig, const std::string& path);

// Reads image_width, image_height, K1, D1, K2, D2, R, T from any file
// cv::FileStorage reads (YAML, XML or JSON); R1..Q are ignored. Accepts D as
// 1x5, 5x1, 1x4 or 4x1 (k3 = 0) and T as 3x1 or 1x3. Throws InputError naming
// the file and the key when the file cannot be read or a key is missing,
// ill-formed, of the wrong size, non-finite, a K that is not
// [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0, or an R that is not a rotation.
// Both cameras get image_width x image_height.
// The T of R, T also has a baseline |T| in [kMinBaselineM, kMaxBaselineM]
// (RequireBaselineInRange).
StereoRig ReadOpenCvStereoYaml(const std::string& path);

// The physical range of a stereo pair's baseline |right_from_left.t| that
// the readers of a calibrated pair accept (docs/formats.md, "The baseline's
// range"). Below 1 mm two cameras are one: their disparity is under 1 px
// at 1 m for any focal length below 1000 px, so nothing is triangulated
// (a calibration of a pair of copied images gives |t| of micrometres or
// less). Above 10 m it is no rigid stereo head (and a baseline written in
// millimetres, 120 for 0.12 m, lands there).
constexpr double kMinBaselineM = 1e-3;
constexpr double kMaxBaselineM = 10.0;

// Throws InputError(file, field, ...) when |translation_m| is outside
// [kMinBaselineM, kMaxBaselineM].
void RequireBaselineInRange(const Eigen::Vector3d& translation_m,
                            const std::string& file, const std::string& field);

// --- ROS camera_info YAML --------------------------------------------------

// camera_calibration_parsers layout: image_width, image_height, camera_name,
// camera_matrix, distortion_model: plumb_bob, distortion_coefficients (1x5),
// rectification_matrix (3x3), projection_matrix (3x4). The matrices must be
// 3x3 and 3x4 single-channel float or double (CHECKed).
std::string RosCameraInfoYaml(const CameraIntrinsics& cam,
                              const std::string& camera_name,
                              const cv::Mat& rectification_3x3,
                              const cv::Mat& projection_3x4);

// Both camera_info files' contents: left gets R1/P1, right R2/P2.
std::pair<std::string, std::string> RosCameraInfoPairYaml(
    const StereoRig& rig, const std::string& left_camera_name = "left",
    const std::string& right_camera_name = "right");

// Writes left and right camera_info files from ComputeStereoRectification:
// left gets R1/P1, right gets R2/P2.
void WriteRosCameraInfoPair(const StereoRig& rig, const std::string& left_path,
                            const std::string& right_path,
                            const std::string& left_camera_name = "left",
                            const std::string& right_camera_name = "right");

// --- Kalibr camchain YAML --------------------------------------------------

// cam0 = left, cam1 = right: camera_model pinhole, intrinsics [fu fv pu pv],
// distortion_model radtan, distortion_coeffs [k1 k2 r1 r2], resolution [w h],
// rostopic, cam_overlaps; cam1.T_cn_cnm1 = right_from_left (4x4, metres).
// Kalibr's radtan has no k3: a non-zero k3 is dropped with a warning in the
// log and a comment in the file.
std::string KalibrCamchainYaml(
    const StereoRig& rig, const std::string& left_topic = "/cam0/image_raw",
    const std::string& right_topic = "/cam1/image_raw");
void WriteKalibrCamchainYaml(
    const StereoRig& rig, const std::string& path,
    const std::string& left_topic = "/cam0/image_raw",
    const std::string& right_topic = "/cam1/image_raw");

}  // namespace mmcal
