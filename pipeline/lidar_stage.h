// The lidar stages (docs/axis-calibration.md) shared by `mmcal cloud`,
// `mmcal calibrate-axis` and the chain (pipeline/chain.h): read a dataset's
// sweep, build its cloud (paper mode or under an axis.yaml), turn it into a
// PointCloud for the PLY/PCD writers, and the axis-offset calibration in
// memory (RunAxisStage: the sweep's cloud built once, in paper mode, then
// re-projected under the calibrated mount) and as a file job (every input
// checked before the solve, axis.yaml written atomically and only when
// usable).
#pragma once

#include <string>

#include "calib/cloud/point_cloud_io.h"
#include "calib/lidar/lidar_cloud.h"
#include "calib/lidar/sweep.h"
#include "solvers/axis_calibration.h"
#include "solvers/axis_report.h"

namespace mmcal {

// The sweep of a dataset directory (DIR/lidar/sweep.sweep, through
// ReadDatasetLayout) or of a .sweep file given directly. Throws InputError.
Sweep ReadSweepOfDataset(const std::string& dataset_or_sweep,
                         std::string* sweep_path);

// x y z (float, cloud frame, m) plus the scalar properties range (m),
// range_sigma (m), num_averaged, scan, beam; the URG-04LX in its standard
// mode reports no intensity, so there is none.
PointCloud ToPointCloud(const LidarCloud& cloud);

// One line: returns, points, and dropped returns by reason.
std::string DescribeCloud(const LidarCloud& cloud);

struct AxisStageOptions {
  bool average_repeated_scans = true;
  AxisCalibrationOptions solver;
  bool progress = true;  // stage lines on stderr
};

struct AxisStage {
  // The sweep's cloud under the paper's eq. 2 (the scanner on the servo
  // axis): the calibration's prior, and the paper-mode cloud.
  LidarCloud prior_cloud;
  AxisCalibrationResult calibration;
  // prior_cloud re-projected under calibration.servo_from_lidar (same
  // returns, ranges and sigmas); empty when the calibration is not usable.
  LidarCloud cloud;
  AxisInputs inputs;  // what axis.yaml records it was computed from
};

// Builds the cloud once and calibrates the axis offset. Throws InputError
// for a sweep the cloud builder refuses; a calibration that is not usable
// comes back with calibration.summary.usable == false.
AxisStage RunAxisStage(const Sweep& sweep, const std::string& sweep_path,
                       const AxisStageOptions& options);

struct AxisJobOptions {
  std::string dataset;    // dataset directory or .sweep file
  std::string out;        // axis.yaml to write
  std::string cloud_out;  // optional: the calibrated cloud (.ply or .pcd)
  AxisStageOptions stage;
};

// Returns the process exit code: 0 ok, 1 bad input (message printed), 3 the
// calibration is not usable (the report and the reason printed, nothing
// written).
int RunAxisJob(const AxisJobOptions& options, AxisCalibrationResult* result);

}  // namespace mmcal
