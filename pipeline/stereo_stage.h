// The stereo-calibration stage (docs/stereo-calibration.md): detect the
// board target on every image pair, calibrate, and the file form behind
// `mmcal calibrate-stereo` (print the report, write every output file
// atomically; nothing is written when the input is bad or the solve is not
// usable).
//
//   in memory:  BoardImages --CalibrateStereoFromImages--> StereoStage
//   file form:  RunStereoJob(StereoJobOptions) = ListBoardImages +
//               CalibrateStereoFromImages + FormatStereoReport +
//               WriteStereoOutputs
#pragma once

#include <string>
#include <vector>

#include "calib/camera/target.h"
#include "solvers/stereo_calibration.h"
#include "solvers/stereo_report.h"

namespace mmcal {

// The board captures of one calibration: the target and the image pairs,
// paired by index, with where they came from (for messages and the report).
struct BoardImages {
  std::string target_file;
  TargetSpec target;
  std::string left_source, right_source;  // directory or glob, as given
  std::vector<std::string> left, right;   // one path per pair
};

// Loads the target and lists both image sets; InputError for a missing
// target or folder, or unequal counts.
BoardImages ListBoardImages(const std::string& target_file,
                            const std::string& left, const std::string& right);

struct StereoStage {
  std::vector<StereoView> views;  // the detected corners, per pair
  int width = 0, height = 0;      // the one image size of both cameras
  StereoCalibrationResult calibration;
  StereoInputs inputs;  // what stereo.yaml records it was computed from
  // One line per image pair with an image the calibration does not use:
  // the target not found, every corner dropped by the detector's checks,
  // or fewer than min_corners_per_view corners left (which image, which
  // camera, why: how many corners of how many were dropped and the reasons
  // of DetectionReport), then whether the pair is used by one camera or
  // not at all; in the order of the pairs; also printed on stderr.
  std::vector<std::string> not_found;
  // Likewise, one line per pair whose images are both used but lost
  // corners to the detector's checks (how many of how many, the reasons).
  std::vector<std::string> corners_dropped;
};

// Reads each image, detects the target (a progress line per pair on
// stderr when `progress`; a line per pair in not_found or corners_dropped
// always) and calibrates. Throws InputError for an
// unreadable image, an image of another size than the first left one, or a
// target found in no image. A refused or failed solve comes back with
// calibration.summary.usable == false.
StereoStage CalibrateStereoFromImages(const BoardImages& images,
                                      const StereoCalibrationConfig& config,
                                      const StereoCalibrationOptions& solver,
                                      bool progress);

// Writes stereo.yaml, opencv_stereo.yaml, camchain.yaml, left.yaml and
// right.yaml into `out` (created if missing) as one step
// (WriteFilesAtomically: every temporary is on disk before the first rename).
// Throws InputError.
void WriteStereoOutputs(const StereoCalibrationResult& result,
                        const StereoInputs& inputs, const std::string& out);

struct StereoJobOptions {
  std::string left;    // directory or glob of left images
  std::string right;   // directory or glob of right images
  std::string target;  // target YAML
  std::string out;     // output directory
  StereoCalibrationConfig config;
  StereoCalibrationOptions solver;
  bool progress = true;  // one line per image pair on stderr
};

// Returns the process exit code: 0 ok, 1 bad input (message printed), 3 the
// solve failed or is degenerate (reported, nothing written). Every image, of
// either camera, must have the size of the first left image (the exports
// rectify both cameras at one size); an image that does not, or that OpenCV
// cannot read, is bad input naming the file.
int RunStereoJob(const StereoJobOptions& options,
                 StereoCalibrationResult* result);

}  // namespace mmcal
