// The axis-offset calibration's own file (axis.yaml) and its printed report.
//
// axis.yaml is self-describing and versioned (format "mmcal-axis", version
// 1; docs/axis-calibration.md documents every key): the model, the
// estimated servo_from_lidar in the rig file's pose form (rotation_vector_rad,
// translation_m, as configs/rig_paper.yaml), the 4 estimated parameters with
// 1-sigma and units, the 2 fixed gauge parameters, the uncertainty block of
// solvers/covariance_yaml.h (covariance, correlation), the information
// spectrum and the parameters the scene could not determine, the planes with
// their planarity before and after, the returns the cloud dropped, the solve
// summary and the inputs' names. Units: radians and metres in the file;
// degrees and millimetres only in the printed report.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"
#include "residuals/point_to_plane.h"
#include "solvers/axis_calibration.h"

namespace mmcal {

constexpr const char* kAxisFormatName = "mmcal-axis";
constexpr int kAxisFormatVersion = 1;

// Names of the inputs, recorded in the file.
struct AxisInputs {
  std::string sweep;     // the .sweep file (or dataset directory)
  std::string prior;     // where the prior came from ("paper eq. 2", a file)
  bool averaged = true;  // static-mode averaging of repeated scans
};

// The file's text (YAML). Any result can be written; tools write only a
// usable one (docs/conventions.md, "Errors").
std::string AxisCalibrationYaml(const AxisCalibrationResult& result,
                                const AxisInputs& inputs);

// Writes AxisCalibrationYaml atomically (InputError when it cannot).
void WriteAxisCalibrationYaml(const std::string& path,
                              const AxisCalibrationResult& result,
                              const AxisInputs& inputs);

// What a later stage needs from axis.yaml.
struct AxisCalibrationFile {
  Rigid3d servo_from_lidar;
  std::array<double, kNumAxisParams> params{};  // tilt_x tilt_z offset_x
                                                // offset_z (rad, m)
  std::array<double, kNumAxisParams> sigmas{};  // 1-sigma, same units
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();  // of params
  AxisGauge gauge;                                       // fixed values
  bool usable = false;
  std::string message;
  std::vector<std::string> unobservable;
};

// Reads axis.yaml. Throws InputError naming the file and the key for a
// missing file, another format or version, a missing or ill-formed field,
// estimated parameters that disagree with servo_from_lidar, and (when
// require_usable) a calibration the solver flagged unusable.
AxisCalibrationFile ReadAxisCalibrationYaml(const std::string& path,
                                            bool require_usable = true);

// The printed summary: each parameter as value +- 1-sigma in deg and mm,
// the fixed gauge, correlations, the information spectrum and the
// parameters the scene cannot determine, planarity per plane before and
// after against the modelled noise, dropped returns and timings.
std::string FormatAxisReport(const AxisCalibrationResult& result);

}  // namespace mmcal
