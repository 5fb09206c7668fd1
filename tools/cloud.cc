// mmcal cloud: a dataset's sweep to a point cloud file, in paper mode (the
// scanner on the servo axis, eq. 2) or under a calibrated axis.yaml.
#include <iostream>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "pipeline/lidar_stage.h"
#include "solvers/axis_report.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunCloud(int argc, char** argv) {
  std::string dataset, axis, out;
  CloudOptions cloud_options;
  bool progress = true;
  FlagSet flags(
      "cloud", "--dataset DIR_OR_SWEEP [--axis axis.yaml] --out cloud.ply",
      "Builds the 3D cloud of a servo sweep: error codes and returns outside "
      "the\n"
      "sensor's range are dropped and counted, repeated scans of a stop are "
      "averaged\n"
      "beam by beam with outlier rejection, and continuous sweeps get a "
      "per-beam\n"
      "servo angle from the timestamps. Without --axis the scanner is taken "
      "to sit on\n"
      "the servo axis (the paper's eq. 2). Writes a binary little-endian PLY "
      "(.ply) or\n"
      "PCD (.pcd) with x, y, z (m, cloud frame) and range, range_sigma, "
      "num_averaged,\n"
      "scan, beam per point; CloudCompare and Open3D read both.");
  flags.Add("dataset", &dataset,
            "dataset directory (its lidar/sweep.sweep) or a .sweep file");
  flags.Add("axis", &axis,
            "axis.yaml from `mmcal calibrate-axis` (default: paper eq. 2)");
  flags.Add("out", &out, "cloud file to write (.ply or .pcd)");
  flags.Add("average", &cloud_options.average_repeated_scans,
            "average the repeated scans of a stop beam by beam");
  flags.Add("outlier_k", &cloud_options.outlier_k,
            "averaging: reject returns beyond k sigmas of the beam's median",
            FlagRange::Positive());
  flags.Add("progress", &progress, "print what was built on stderr");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (dataset.empty() || out.empty()) {
    std::fprintf(stderr, "mmcal cloud: --dataset and --out are required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  if (std::string why; !cloud_options.Check(&why)) {
    std::fprintf(stderr, "mmcal cloud: %s\n", why.c_str());
    return 2;
  }
  try {
    // The output path and its extension checked before any work.
    RequireWritablePointCloudPath(out);
    RequireOutputFilePath(out);
    if (axis.empty()) {
      cloud_options.paper_mode = true;
    } else {
      cloud_options.servo_from_lidar =
          ReadAxisCalibrationYaml(axis).servo_from_lidar;
    }
    std::string sweep_path;
    const Sweep sweep = ReadSweepOfDataset(dataset, &sweep_path);
    const LidarCloud cloud = BuildLidarCloud(sweep, cloud_options, sweep_path);
    if (progress) std::cerr << "cloud: " << DescribeCloud(cloud) << "\n";
    if (cloud.points.empty()) {
      throw InputError(sweep_path, "ranges",
                       "at least one valid return to make a point of",
                       "none (see the dropped counts above)");
    }
    EnsureParentDirectory(out);
    WritePointCloud(out, ToPointCloud(cloud));
    std::cout << "wrote " << out << " (" << cloud.points.size() << " points, "
              << (axis.empty() ? "paper mode" : "axis " + axis) << ")\n";
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace mmcal
