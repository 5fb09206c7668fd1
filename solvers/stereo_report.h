// The stereo calibration's own file (stereo.yaml) and its printed report.
//
// stereo.yaml is self-describing and versioned (as mrcal's .cameramodel is):
// format name and version, the model and its parameter order, both cameras,
// right_from_left, the covariance with its tangent convention, the solve
// summary (including per-view RMS and every rejected corner), and the names
// of the inputs. docs/formats.md documents every key. The printed table has
// the shape of the paper's tables 3 and 4: each parameter as value +- 1-sigma.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "calib/camera/stereo_rig.h"
#include "solvers/stereo_calibration.h"

namespace mmcal {

constexpr const char* kStereoFormatName = "mmcal-stereo";
constexpr int kStereoFormatVersion = 1;

// Names of the inputs, recorded in the file.
struct StereoInputs {
  std::string left;  // directory or glob
  std::string right;
  std::string target;  // target YAML
  std::vector<std::string> view_names;
};

std::string StereoCalibrationYaml(const StereoCalibrationResult& result,
                                  const StereoInputs& inputs);

// Reads the rig back from stereo.yaml (the uncertainty is not needed by the
// later stages' initialisers). Throws InputError naming the file and the key
// for a missing file, another format or version, or ill-formed values.
StereoRig ReadStereoCalibrationYaml(const std::string& path);

// Either calibration file a later stage accepts: stereo.yaml of `mmcal
// calibrate-stereo` (format mmcal-stereo), or an OpenCV stereo YAML (K1 D1
// K2 D2 R T, calib/camera/camera_io.h) recognised by its "%YAML:" directive or
// its
// !!opencv-matrix tags. Throws InputError like the two readers.
StereoRig ReadStereoRigFile(const std::string& path);
bool IsOpenCvStereoYaml(const std::string& path);  // the test it uses

// The uncertainty block of an mmcal stereo.yaml (its covariance report:
// left_fx .. right_from_left_tz). nullopt, with the reason in *why, for an
// OpenCV stereo YAML (it has none) or a stereo.yaml without the block.
// Throws InputError like ReadStereoCalibrationYaml for an ill-formed one.
std::optional<CovarianceReport> ReadStereoUncertainty(const std::string& path,
                                                      std::string* why);

// corner_residuals.csv: one line per corner observation of the used views
// at the final estimate (StereoCalibrationSummary::corner_residuals), with
// the header
//   view,camera,corner_id,u_px,v_px,du_px,dv_px,inlier
// view = the image name of inputs.view_names (the left image's), camera =
// left or right, (u, v) the detected corner (pixel centres at integers),
// (du, dv) = predicted - observed, inlier = 1 or 0 (k-sigma rejection). For
// plotting the residuals' pattern over the image or the board.
std::string StereoCornerResidualsCsv(const StereoCalibrationResult& result,
                                     const StereoInputs& inputs);

// The printed summary: parameters with 1-sigma (tables 3 and 4 of the paper),
// the rotation also in degrees and the translation in mm, RMS per point and
// per coordinate, rejected corners, and the worst views.
std::string FormatStereoReport(const StereoCalibrationResult& result);

}  // namespace mmcal
