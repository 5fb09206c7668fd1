// The rotating 2D lidar's sensor model: the scanner (Hokuyo URG-04LX-UG01),
// its range noise, the servo's encoder (DYNAMIXEL MX-28T) and the geometry
// that turns (range, beam angle, servo angle) into a point of the cloud.
//
// Frames (docs/dataset-format.md, "Frames of the rotating lidar"):
// - `lidar`: the scanner's optical centre; beam i leaves at angle
//   alpha_i = angle_min + i * angle_increment in the scan plane z = 0, along
//   (cos alpha, sin alpha, 0).
// - `servo`: rotation axis = y. At servo angle beta the scanner sits at
//   cloud_from_lidar(beta) = Rservo(beta) * servo_from_lidar with
//   Rservo(beta) = AngleAxis(-beta, y), the sign for which servo_from_lidar =
//   identity gives the paper's eq. 2 exactly:
//   X = r cos(alpha) cos(beta), Y = r sin(alpha), Z = r cos(alpha) sin(beta).
// - `cloud`: the servo frame (fixed); the 3D cloud is expressed in it.
// The sensor reports no-return as Hokuyo error codes, ranges of 0-19 mm
// (SCIP 2.0, table 3); the codes the simulator emits are defined here.
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>

#include "calib/core/rigid.h"

namespace mmcal {

// Hokuyo error codes (SCIP 2.0 table 3 for the URG-04LX), stored in a sweep
// as the range in metres the sensor sends (code / 1000). Every value below
// 0.020 m is an error code, never a distance.
inline constexpr int kErrorNoEchoMm = 0;          // "object possibly at 22 m":
                                                  // nothing within range_max
inline constexpr int kErrorLowIntensityMm = 1;    // "reflected light has low
                                                  // intensity": dark surface
inline constexpr int kErrorTooNearMm = 19;        // "non-measurable step":
                                                  // below range_min
inline constexpr double kMaxErrorCodeM = 0.0195;  // codes are <= 19 mm

// The range (metres) that encodes a Hokuyo error code given in millimetres:
// the float nearest to code_mm / 1000 (0.019f for 19 mm).
inline float ErrorCodeRange(int code_mm) {
  return static_cast<float>(code_mm) / 1000.0f;
}

// The scanner. Hokuyo URG-04LX-UG01 defaults: 240 deg field, 683 beams,
// 1024 steps per mirror turn (0.3515625 deg), 100 ms a turn, 20-5600 mm.
struct LidarSpec {
  double angle_min_rad = -2.0943951;  // beam 0, -120 deg
  double angle_increment_rad =
      0.00613592315;          // 360/1024 deg = 0.3515625 deg between beams
  int num_beams = 683;        // beams per scan
  double range_min_m = 0.02;  // shorter returns are error codes; > 19 mm
  double range_max_m = 5.6;   // longer returns are "no echo"
  double scan_time_s = 0.1;   // one mirror turn (2 pi), i.e. scan period
  // Angle of beam i in the scan plane, radians.
  double BeamAngle(int i) const {
    return angle_min_rad + i * angle_increment_rad;
  }
  // Time between two beams: the mirror turns 2 pi in scan_time_s, so
  // scan_time_s * angle_increment / (2 pi) (97.7 us for the URG-04LX; its 683
  // beams take 66.7 ms of the 100 ms turn).
  double BeamTime() const;
  bool Check(std::string* why) const;
};

// Range noise. The URG-04LX's accuracy is +-30 mm below 1 m and +-3 % of the
// range beyond; mmcal reads those as 3-sigma bounds of a Gaussian (see
// docs/dataset-format.md, "Lidar simulator"). Both branches give 10 mm at
// 1 m, so the model is continuous.
struct RangeNoiseModel {
  double near_sigma_m = 0.010;       // 30 mm / 3, for r < near_limit_m
  double far_relative_sigma = 0.01;  // 3 % / 3 of r, for r >= near_limit_m
  double near_limit_m = 1.0;         // where the relative branch starts
  // Standard deviation of a range measurement at range_m, metres.
  double Sigma(double range_m) const {
    return range_m < near_limit_m ? near_sigma_m : far_relative_sigma * range_m;
  }
  bool Check(std::string* why) const;
};

// The servo's encoder: DYNAMIXEL MX-28T, 12 bits a turn (0.088 deg a count).
// Counts are signed and relative to the servo zero (beta = 0).
struct ServoSpec {
  int counts_per_turn = 4096;  // encoder resolution
  double CountsToRad(int counts) const;
  // Nearest count (rounds half away from zero).
  int RadToCounts(double angle_rad) const;
  bool Check(std::string* why) const;
};

// Rservo(beta) = AngleAxis(-beta, UnitY): the servo's rotation at angle beta.
Eigen::Quaterniond ServoRotation(double beta_rad);

// cloud_from_lidar(beta) = Rservo(beta) * servo_from_lidar.
Rigid3d CloudFromLidar(double beta_rad, const Rigid3d& servo_from_lidar);

// Unit direction of a beam at angle alpha in the lidar frame.
inline Eigen::Vector3d BeamDirectionInLidar(double alpha_rad) {
  return Eigen::Vector3d(std::cos(alpha_rad), std::sin(alpha_rad), 0.0);
}

// The point of a return in the cloud frame:
//   p_in_cloud = Rservo(beta) * (servo_from_lidar * (r cos a, r sin a, 0)).
// With servo_from_lidar = identity this is the paper's eq. 2.
Eigen::Vector3d PointInCloud(double range_m, double alpha_rad, double beta_rad,
                             const Rigid3d& servo_from_lidar);

}  // namespace mmcal
