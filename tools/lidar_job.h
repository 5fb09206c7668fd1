// The lidar stages shared by `mmcal cloud`, `mmcal calibrate-axis`,
// `mmcal calibrate` and `mmcal demo`: read a dataset's sweep, build its
// cloud (paper mode or under an axis.yaml), turn it into a PointCloud for the
// PLY/PCD writers, and the axis-offset calibration job (every input checked
// before the solve, axis.yaml written atomically and only when usable).
#pragma once

#include <string>

#include "calib/lidar_cloud.h"
#include "calib/point_cloud_io.h"
#include "calib/sweep.h"
#include "solvers/axis_calibration.h"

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

struct AxisJobOptions {
  std::string dataset;    // dataset directory or .sweep file
  std::string out;        // axis.yaml to write
  std::string cloud_out;  // optional: the calibrated cloud (.ply or .pcd)
  bool average_repeated_scans = true;
  AxisCalibrationOptions solver;
  bool progress = true;  // stage lines on stderr
};

// Returns the process exit code: 0 ok, 1 bad input (message printed), 3 the
// calibration is not usable (the report and the reason printed, nothing
// written).
int RunAxisJob(const AxisJobOptions& options, AxisCalibrationResult* result);

}  // namespace mmcal
