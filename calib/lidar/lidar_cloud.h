// From a lidar sweep to a 3-D cloud: which returns become points, at which
// servo angle, combined how, and with what range sigma.
//
// Geometry (calib/lidar/lidar_model.h): a return of range r on beam alpha at
// servo angle beta is the point
//   p_in_cloud = Rservo(beta) * (servo_from_lidar * (r cos a, r sin a, 0)),
// Rservo(beta) = AngleAxis(-beta, y). Paper mode is eq. 2 of the paper
// (servo_from_lidar = identity: the scanner on the axis); the axis-offset
// model takes a calibrated servo_from_lidar (solvers/axis_calibration.h).
// Units: metres and radians; the cloud frame is the servo frame.
//
// Returns that are no distance never become points; they are counted by
// reason (DroppedReturns): Hokuyo error codes (0-19 mm: 0 no echo, 1 low
// intensity, 19 non-measurable/too near, other codes), distances below
// range_min or above range_max, and non-finite or negative values.
//
// Servo angle per beam: a stop-and-go scan (encoder counts equal at its first
// and last beam) has one angle. A scan taken while the servo turns (a
// continuous sweep) gets beam i's angle at its instant t_k + i dt (dt =
// scan_time * angle_increment / 2 pi, docs/dataset-format.md), from a
// least-squares line through the recorded (time, angle) pairs of the scans
// around it (servo_fit_half_window scans each side), which averages out the
// encoder's rounding (half a count, 0.044 deg); with servo_fit_half_window
// = 0 it is SweepScan::ServoAngleAtBeam (linear between the scan's two
// readings).
//
// Static-mode averaging: consecutive stop-and-go scans at one stop (the same
// encoder counts at start and end) are combined beam by beam. The valid
// returns of a beam give a median m and MAD; a return farther than
// outlier_k * max(1.4826 MAD, sigma(m)) from m is rejected (counted), the
// rest are averaged. The model sigma floors the robust one so that a lucky
// small MAD of 2-4 returns does not reject good ones. The averaged range's
// sigma is sigma(r) / sqrt(n_used), kept per point with n_used.
//
// Input checks (InputError naming the source, the scan and the field): no
// scans, a scan whose range count differs from the first scan's, NaN or
// infinite servo angles or timestamps, timestamps that do not increase, and
// servo angles that are not monotonic over the sweep (non-decreasing or
// non-increasing, judged from the first change).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/core/rigid.h"
#include "calib/lidar/lidar_model.h"
#include "calib/lidar/sweep.h"

namespace mmcal {

// One point of the cloud with what produced it, so that a solver can move it
// under another servo_from_lidar (ReprojectCloud).
struct CloudPoint {
  Eigen::Vector3d p_in_cloud = Eigen::Vector3d::Zero();
  double range_m = 0.0;        // (averaged) range
  double alpha_rad = 0.0;      // beam angle in the scan plane
  double beta_rad = 0.0;       // servo angle at the beam
  double range_sigma_m = 0.0;  // sigma of range_m: sigma(r) / sqrt(n)
  int32_t scan = 0;            // index of the (first) scan it came from
  int32_t beam = 0;            // beam index in that scan
  int32_t num_averaged = 1;    // returns averaged into range_m
};

// Returns that gave no point, by reason, and those averaging rejected.
struct DroppedReturns {
  int64_t no_echo = 0;             // error code 0 (nothing within range)
  int64_t low_intensity = 0;       // error code 1 (dark surface)
  int64_t too_near = 0;            // error code 19 (below the minimum)
  int64_t other_error_code = 0;    // codes 2-18
  int64_t below_range_min = 0;     // a distance in (19 mm, range_min)
  int64_t above_range_max = 0;     // a distance beyond range_max
  int64_t invalid_value = 0;       // NaN, infinite or negative
  int64_t averaging_rejected = 0;  // valid returns rejected as outliers
  // Returns that were no distance (all but averaging_rejected).
  int64_t NotDistances() const {
    return no_echo + low_intensity + too_near + other_error_code +
           below_range_min + above_range_max + invalid_value;
  }
};

struct CloudOptions {
  bool paper_mode = false;   // eq. 2: servo_from_lidar = identity
  Rigid3d servo_from_lidar;  // the axis-offset model (unless paper_mode)
  RangeNoiseModel noise;     // sigma(r) of one return
  bool average_repeated_scans =
      true;                // combine the scans of one stop beam by beam
  double outlier_k = 4.0;  // averaging: reject |r - median| > k * sigma
  int servo_fit_half_window =
      5;  // continuous: scans each side in the angle-vs-time line fit
          // (0: ServoAngleAtBeam, the scan's own two readings)
  bool Check(std::string* why) const;
};

struct LidarCloud {
  std::vector<CloudPoint> points;
  DroppedReturns dropped;
  int64_t num_returns = 0;  // ranges in the sweep
  int num_scans = 0;
  int num_stops = 0;         // groups of scans at one servo angle (or single
                             // moving scans)
  int num_moving_scans = 0;  // scans taken while the servo turned
  bool paper_mode = false;
  Rigid3d servo_from_lidar;  // the model the points are in

  std::vector<Eigen::Vector3d> Positions() const;
  std::vector<double> RangeSigmas() const;  // each point's range_sigma_m
};

// Builds the cloud. Throws InputError (naming `source`) for the inputs
// above; CHECK-fails on invalid options.
LidarCloud BuildLidarCloud(const Sweep& sweep, const CloudOptions& options,
                           const std::string& source = "(sweep in memory)");

// Throws InputError for the servo-angle and timestamp problems listed above
// (BuildLidarCloud calls it).
void ValidateSweepForCloud(const Sweep& sweep, const std::string& source);

// Moves every point to servo_from_lidar (same ranges and angles) and records
// the model (paper_mode becomes false).
void ReprojectCloud(const Rigid3d& servo_from_lidar, LidarCloud* cloud);

// The servo angle along one scan: beta(i) = beta0 + rate * i at beam i.
struct ScanServoAngle {
  double beta0_rad = 0.0;          // at beam 0
  double rate_rad_per_beam = 0.0;  // 0 in stop-and-go
  double AtBeam(int i) const { return beta0_rad + rate_rad_per_beam * i; }
};

// Every scan's servo angle as BuildLidarCloud uses it (see above; public for
// tests and tools). Expects a sweep ValidateSweepForCloud accepts.
std::vector<ScanServoAngle> ScanServoAngles(const Sweep& sweep,
                                            int servo_fit_half_window);

}  // namespace mmcal
