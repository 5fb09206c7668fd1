// The lidar-camera extrinsic job shared by `mmcal calibrate-extrinsic`,
// `mmcal calibrate` and `mmcal demo`: read the dataset's scene pair, sweep
// and tape distances, the stereo and axis calibrations; run the extrinsic
// pipeline (solvers/extrinsic_pipeline.h) with a progress line per stage;
// print the report; write extrinsic.yaml and one overlay picture per image
// (the detected ball outlines, their centres, and the lidar's ball points
// projected through the estimate), every file atomically and only when the
// solve is usable.
#pragma once

#include <string>

#include "solvers/extrinsic_pipeline.h"

namespace mmcal {

struct ExtrinsicJobOptions {
  std::string dataset;      // dataset directory
  std::string stereo;       // stereo.yaml (calibrate-stereo)
  std::string axis;         // axis.yaml (calibrate-axis); empty: paper mode
  std::string out;          // extrinsic.yaml to write
  std::string overlay_dir;  // empty: beside out, "extrinsic_overlays"
  // Also write an extrinsic file holding Horn's closed form (no
  // covariance): the paper-mode comparison.
  std::string horn_out;
  double ball_radius_m = 0.02;
  ExtrinsicPipelineOptions pipeline = ExtrinsicPipelineOptions::PingPongBalls();
  bool progress = true;  // stage lines on stderr
};

// Returns the process exit code: 0 ok, 1 bad input (message printed), 3 the
// detection, the matching or the solve failed or is degenerate (reported,
// nothing written).
int RunExtrinsicJob(const ExtrinsicJobOptions& options,
                    ExtrinsicPipelineResult* result);

}  // namespace mmcal
