// The stereo-calibration job shared by `mmcal calibrate-stereo` and
// `mmcal demo`: list and read the images, detect the target with a progress
// line per pair, calibrate, print the report, and write every output file
// atomically (nothing is written when the input is bad or the solve is not
// usable).
#pragma once

#include <string>

#include "solvers/stereo_calibration.h"
#include "solvers/stereo_report.h"

namespace mmcal {

struct StereoJobOptions {
  std::string left;    // directory or glob of left images
  std::string right;   // directory or glob of right images
  std::string target;  // target YAML
  std::string out;     // output directory
  StereoCalibrationConfig config;
  StereoCalibrationOptions solver;
  bool progress = true;  // one line per image pair on stderr
};

// Writes stereo.yaml, opencv_stereo.yaml, camchain.yaml, left.yaml and
// right.yaml into `out` (created if missing) as one step
// (WriteFilesAtomically: every temporary is on disk before the first rename).
// Throws InputError.
void WriteStereoOutputs(const StereoCalibrationResult& result,
                        const StereoInputs& inputs, const std::string& out);

// Returns the process exit code: 0 ok, 1 bad input (message printed), 3 the
// solve failed or is degenerate (reported, nothing written). Every image, of
// either camera, must have the size of the first left image (the exports
// rectify both cameras at one size); an image that does not, or that OpenCV
// cannot read, is bad input naming the file.
int RunStereoJob(const StereoJobOptions& options,
                 StereoCalibrationResult* result);

}  // namespace mmcal
