// The rotating-lidar model: the sensor specs' checks, the encoder's
// conversions and the servo geometry (eq. 2 with the scanner's offset).
#include "calib/lidar/lidar_model.h"

#include <cmath>
#include <sstream>

namespace mmcal {
namespace {

bool Finite(double x) { return std::isfinite(x); }

}  // namespace

double LidarSpec::BeamTime() const {
  return scan_time_s * angle_increment_rad / (2.0 * M_PI);
}

bool LidarSpec::Check(std::string* why) const {
  std::ostringstream s;
  if (!Finite(angle_min_rad)) {
    s << "angle_min_rad must be finite";
  } else if (!(angle_increment_rad > 0 && Finite(angle_increment_rad))) {
    s << "angle_increment_rad must be > 0";
  } else if (num_beams < 1) {
    s << "num_beams must be >= 1";
  } else if (!((num_beams - 1) * angle_increment_rad <= 2 * M_PI)) {
    s << "num_beams * angle_increment_rad must not exceed a full turn";
  } else if (!(range_min_m > kMaxErrorCodeM && Finite(range_min_m))) {
    s << "range_min_m must be > 0.0195 (ranges of 0-19 mm are error codes)";
  } else if (!(range_max_m > range_min_m && Finite(range_max_m))) {
    s << "range_max_m must be finite and > range_min_m";
  } else if (!(scan_time_s > 0 && Finite(scan_time_s))) {
    s << "scan_time_s must be > 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

bool RangeNoiseModel::Check(std::string* why) const {
  std::ostringstream s;
  if (!(near_sigma_m >= 0 && Finite(near_sigma_m))) {
    s << "near_sigma_m must be >= 0";
  } else if (!(far_relative_sigma >= 0 && Finite(far_relative_sigma))) {
    s << "far_relative_sigma must be >= 0";
  } else if (!(near_limit_m >= 0 && Finite(near_limit_m))) {
    s << "near_limit_m must be >= 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

double ServoSpec::CountsToRad(int counts) const {
  return counts * (2.0 * M_PI / counts_per_turn);
}

int ServoSpec::RadToCounts(double angle_rad) const {
  return static_cast<int>(
      std::lround(angle_rad * counts_per_turn / (2.0 * M_PI)));
}

bool ServoSpec::Check(std::string* why) const {
  std::ostringstream s;
  if (counts_per_turn < 1) s << "counts_per_turn must be >= 1";
  if (why) *why = s.str();
  return s.str().empty();
}

Eigen::Quaterniond ServoRotation(double beta_rad) {
  return Eigen::Quaterniond(
      Eigen::AngleAxisd(-beta_rad, Eigen::Vector3d::UnitY()));
}

Rigid3d CloudFromLidar(double beta_rad, const Rigid3d& servo_from_lidar) {
  return Rigid3d(ServoRotation(beta_rad), Eigen::Vector3d::Zero()) *
         servo_from_lidar;
}

Eigen::Vector3d PointInCloud(double range_m, double alpha_rad, double beta_rad,
                             const Rigid3d& servo_from_lidar) {
  const Eigen::Vector3d p_in_lidar = range_m * BeamDirectionInLidar(alpha_rad);
  return ServoRotation(beta_rad) * (servo_from_lidar * p_in_lidar);
}

}  // namespace mmcal
