// Sweep -> cloud: input checks, per-beam servo angles, static-mode
// averaging with outlier rejection, and the projection of eq. 2 with the
// scanner's offset (calib/lidar/lidar_cloud.h).
#include "calib/lidar/lidar_cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include <Eigen/Geometry>
#include <glog/logging.h>

#include "calib/core/input_error.h"
#include "calib/core/io_counters.h"
#include "calib/core/stats.h"
#include "calib/core/text.h"
#include "calib/lidar/sweep.h"

namespace mmcal {
namespace {

// 1.4826 * MAD estimates the standard deviation of a Gaussian.
constexpr double kMadToSigma = 1.4826;

bool Moving(const SweepScan& s) {
  return s.servo_counts_start != s.servo_counts_end ||
         s.servo_angle_start_rad != s.servo_angle_end_rad;
}

// Time between two beams (docs/dataset-format.md, "Beam timing").
double BeamTime(const Sweep& sweep, const SweepScan& s) {
  return sweep.scan_time_s * s.angle_increment_rad / (2.0 * M_PI);
}

// Counts a return that is no distance; true for a distance.
bool IsDistance(float r, const Sweep& sweep, DroppedReturns* dropped) {
  if (!std::isfinite(r) || r < 0) {
    ++dropped->invalid_value;
    return false;
  }
  if (r <= kMaxErrorCodeM) {
    const long code = std::lround(r * 1000.0);
    if (code == kErrorNoEchoMm) {
      ++dropped->no_echo;
    } else if (code == kErrorLowIntensityMm) {
      ++dropped->low_intensity;
    } else if (code == kErrorTooNearMm) {
      ++dropped->too_near;
    } else {
      ++dropped->other_error_code;
    }
    return false;
  }
  if (sweep.IsValidRange(r)) return true;  // the limits compared in float
  if (r < static_cast<float>(sweep.range_min_m)) {
    ++dropped->below_range_min;
  } else {
    ++dropped->above_range_max;
  }
  return false;
}

// p_in_cloud = Rservo(beta) * (R p_in_lidar + t), with Rservo(beta) =
// AngleAxis(-beta, y): x' = cos b x - sin b z, z' = sin b x + cos b z (the
// same as PointInCloud, without rebuilding the rotations per point).
class Projector {
 public:
  explicit Projector(const Rigid3d& servo_from_lidar)
      : r_(servo_from_lidar.rotation.toRotationMatrix()),
        t_(servo_from_lidar.translation) {}
  Eigen::Vector3d operator()(double range_m, double cos_a, double sin_a,
                             double beta_rad) const {
    const Eigen::Vector3d q =
        range_m * (cos_a * r_.col(0) + sin_a * r_.col(1)) + t_;
    const double cb = std::cos(beta_rad), sb = std::sin(beta_rad);
    return Eigen::Vector3d(cb * q.x() - sb * q.z(), q.y(),
                           sb * q.x() + cb * q.z());
  }

 private:
  Eigen::Matrix3d r_;
  Eigen::Vector3d t_;
};

}  // namespace

bool CloudOptions::Check(std::string* why) const {
  std::ostringstream s;
  std::string sub;
  if (!noise.Check(&sub)) {
    s << "noise: " << sub;
  } else if (!(outlier_k > 0 && std::isfinite(outlier_k))) {
    s << "outlier_k must be > 0";
  } else if (servo_fit_half_window < 0) {
    s << "servo_fit_half_window must be >= 0";
  } else if (!(servo_from_lidar.translation.allFinite() &&
               servo_from_lidar.rotation.coeffs().allFinite())) {
    s << "servo_from_lidar must be finite";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

std::vector<Eigen::Vector3d> LidarCloud::Positions() const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(points.size());
  for (const CloudPoint& p : points) out.push_back(p.p_in_cloud);
  return out;
}

std::vector<double> LidarCloud::RangeSigmas() const {
  std::vector<double> out;
  out.reserve(points.size());
  for (const CloudPoint& p : points) out.push_back(p.range_sigma_m);
  return out;
}

void ValidateSweepForCloud(const Sweep& sweep, const std::string& source) {
  if (sweep.scans.empty())
    throw InputError(source, "num_scans", "at least one scan", "0");
  const size_t num_beams = sweep.scans.front().ranges_m.size();
  if (num_beams == 0)
    throw InputError(source, SweepScanField(0, "ranges_m"),
                     "at least one range (empty scan)", "0");
  if (!(std::isfinite(sweep.scan_time_s) && sweep.scan_time_s > 0))
    throw InputError(source, "scan_time_s", "a finite time > 0 s",
                     RoundTripText(sweep.scan_time_s));
  // Direction of the sweep: the sign of the first change of angle.
  int direction = 0;
  double previous = 0.0;
  std::string previous_field;
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    const SweepScan& s = sweep.scans[k];
    if (s.ranges_m.size() != num_beams)
      throw InputError(source, SweepScanField(k, "num_ranges"),
                       std::to_string(num_beams) + " ranges (as scan 0)",
                       std::to_string(s.ranges_m.size()));
    if (!std::isfinite(s.timestamp_s))
      throw InputError(source, SweepScanField(k, "timestamp_s"),
                       "a finite time", RoundTripText(s.timestamp_s));
    if (k > 0 && !(s.timestamp_s > sweep.scans[k - 1].timestamp_s))
      throw InputError(source, SweepScanField(k, "timestamp_s"),
                       "a time after the previous scan's " +
                           RoundTripText(sweep.scans[k - 1].timestamp_s) +
                           " s (strictly increasing)",
                       RoundTripText(s.timestamp_s));
    if (!std::isfinite(s.angle_min_rad))
      throw InputError(source, SweepScanField(k, "angle_min_rad"),
                       "a finite angle", RoundTripText(s.angle_min_rad));
    if (!(std::isfinite(s.angle_increment_rad) && s.angle_increment_rad > 0))
      throw InputError(source, SweepScanField(k, "angle_increment_rad"),
                       "a finite angle > 0",
                       RoundTripText(s.angle_increment_rad));
    const std::pair<double, const char*> angles[2] = {
        {s.servo_angle_start_rad, "servo_angle_start_rad"},
        {s.servo_angle_end_rad, "servo_angle_end_rad"}};
    for (const auto& [angle, name] : angles) {
      const std::string field = SweepScanField(k, name);
      if (!std::isfinite(angle))
        throw InputError(source, field, "a finite servo angle",
                         RoundTripText(angle));
      if (!previous_field.empty() && angle != previous) {
        const int sign = angle > previous ? 1 : -1;
        if (direction == 0) direction = sign;
        if (sign != direction)
          throw InputError(
              source, field,
              std::string("a servo angle ") + (direction > 0 ? ">= " : "<= ") +
                  RoundTripText(previous) + " rad (" + previous_field +
                  "): servo angles must be monotonic over the sweep, which "
                  "began " +
                  (direction > 0 ? "increasing" : "decreasing"),
              RoundTripText(angle) + " rad");
      }
      previous = angle;
      previous_field = field;
    }
  }
}

std::vector<ScanServoAngle> ScanServoAngles(const Sweep& sweep,
                                            int servo_fit_half_window) {
  const int num_scans = static_cast<int>(sweep.scans.size());
  const int n = sweep.NumBeams();
  std::vector<ScanServoAngle> out(num_scans);
  for (int k = 0; k < num_scans; ++k) {
    const SweepScan& s = sweep.scans[k];
    if (!Moving(s)) {
      out[k].beta0_rad = s.servo_angle_start_rad;
      continue;
    }
    if (servo_fit_half_window == 0 || n <= 1) {
      out[k].beta0_rad = s.servo_angle_start_rad;
      out[k].rate_rad_per_beam =
          n > 1 ? (s.servo_angle_end_rad - s.servo_angle_start_rad) / (n - 1)
                : 0.0;
      continue;
    }
    // Least-squares line through the (time, angle) readings of the moving
    // scans around k (a run of moving scans; stops end it), in t - t_k.
    int lo = k, hi = k;
    while (lo > 0 && k - lo < servo_fit_half_window &&
           Moving(sweep.scans[lo - 1]))
      --lo;
    while (hi + 1 < num_scans && hi - k < servo_fit_half_window &&
           Moving(sweep.scans[hi + 1]))
      ++hi;
    double st = 0, sa = 0, stt = 0, sta = 0;
    int m = 0;
    for (int j = lo; j <= hi; ++j) {
      const SweepScan& q = sweep.scans[j];
      const double t0 = q.timestamp_s - s.timestamp_s;
      const double t1 = t0 + (n - 1) * BeamTime(sweep, q);
      for (const auto& [t, a] :
           {std::pair<double, double>{t0, q.servo_angle_start_rad},
            std::pair<double, double>{t1, q.servo_angle_end_rad}}) {
        st += t;
        sa += a;
        stt += t * t;
        sta += t * a;
        ++m;
      }
    }
    const double denom = m * stt - st * st;
    if (!(denom > 0.0)) {
      // Readings at one instant (a sweep file whose beam time is zero):
      // no line to fit, so the scan's own start and end angles.
      out[k].beta0_rad = s.servo_angle_start_rad;
      out[k].rate_rad_per_beam =
          (s.servo_angle_end_rad - s.servo_angle_start_rad) / (n - 1);
      continue;
    }
    const double slope = (m * sta - st * sa) / denom;
    const double intercept = (sa - slope * st) / m;
    out[k].beta0_rad = intercept;
    out[k].rate_rad_per_beam = slope * BeamTime(sweep, s);
  }
  return out;
}

LidarCloud BuildLidarCloud(const Sweep& sweep, const CloudOptions& options,
                           const std::string& source) {
  Count(&GlobalIoCounters().lidar_cloud_builds);
  std::string why;
  CHECK(options.Check(&why)) << why;
  ValidateSweepForCloud(sweep, source);
  LidarCloud cloud;
  cloud.paper_mode = options.paper_mode;
  cloud.servo_from_lidar =
      options.paper_mode ? Rigid3d() : options.servo_from_lidar;
  const Projector project(cloud.servo_from_lidar);
  const int num_scans = static_cast<int>(sweep.scans.size());
  const int n = sweep.NumBeams();
  cloud.num_scans = num_scans;
  cloud.num_returns = static_cast<int64_t>(num_scans) * n;
  const std::vector<ScanServoAngle> servo =
      ScanServoAngles(sweep, options.servo_fit_half_window);
  cloud.points.reserve(cloud.num_returns);

  std::vector<double> cos_a(n), sin_a(n);
  double trig_min = std::nan(""), trig_inc = std::nan("");
  auto beam_trig = [&](const SweepScan& s) {
    if (s.angle_min_rad == trig_min && s.angle_increment_rad == trig_inc)
      return;
    for (int i = 0; i < n; ++i) {
      cos_a[i] = std::cos(s.BeamAngle(i));
      sin_a[i] = std::sin(s.BeamAngle(i));
    }
    trig_min = s.angle_min_rad;
    trig_inc = s.angle_increment_rad;
  };

  std::vector<double> valid, deviation, scratch;
  for (int k = 0; k < num_scans;) {
    const SweepScan& first = sweep.scans[k];
    // The scans of this stop: k .. end-1.
    int end = k + 1;
    if (!Moving(first)) {
      while (end < num_scans && !Moving(sweep.scans[end]) &&
             sweep.scans[end].servo_counts_start == first.servo_counts_start &&
             sweep.scans[end].servo_angle_start_rad ==
                 first.servo_angle_start_rad)
        ++end;
    } else {
      ++cloud.num_moving_scans;
    }
    ++cloud.num_stops;
    const bool average = options.average_repeated_scans && end - k > 1;
    if (!average) {
      // Every scan of the group on its own.
      for (int j = k; j < end; ++j) {
        const SweepScan& s = sweep.scans[j];
        beam_trig(s);
        for (int i = 0; i < n; ++i) {
          const float r = s.ranges_m[i];
          if (!IsDistance(r, sweep, &cloud.dropped)) continue;
          CloudPoint p;
          p.range_m = r;
          p.alpha_rad = s.BeamAngle(i);
          p.beta_rad = servo[j].AtBeam(i);
          p.range_sigma_m = options.noise.Sigma(p.range_m);
          p.scan = j;
          p.beam = i;
          p.num_averaged = 1;
          p.p_in_cloud = project(p.range_m, cos_a[i], sin_a[i], p.beta_rad);
          cloud.points.push_back(p);
        }
      }
      k = end;
      continue;
    }
    // Beam by beam over the scans of the stop (same angles: the first's).
    beam_trig(first);
    for (int i = 0; i < n; ++i) {
      valid.clear();
      for (int j = k; j < end; ++j) {
        const float r = sweep.scans[j].ranges_m[i];
        if (IsDistance(r, sweep, &cloud.dropped)) valid.push_back(r);
      }
      if (valid.empty()) continue;
      deviation.resize(valid.size());
      double sum = 0.0;
      int used = 0;
      if (valid.size() == 1) {
        sum = valid[0];
        used = 1;
      } else {
        scratch = valid;
        const double median = MedianInPlace(&scratch);
        for (size_t q = 0; q < valid.size(); ++q)
          deviation[q] = scratch[q] = std::abs(valid[q] - median);
        const double mad = MedianInPlace(&scratch);
        const double threshold =
            options.outlier_k *
            std::max(kMadToSigma * mad, options.noise.Sigma(median));
        for (size_t q = 0; q < valid.size(); ++q) {
          if (deviation[q] <= threshold) {
            sum += valid[q];
            ++used;
          }
        }
        cloud.dropped.averaging_rejected +=
            static_cast<int64_t>(valid.size()) - used;
      }
      CloudPoint p;
      p.range_m = sum / used;
      p.alpha_rad = first.BeamAngle(i);
      p.beta_rad = servo[k].AtBeam(i);
      p.range_sigma_m = options.noise.Sigma(p.range_m) / std::sqrt(used);
      p.scan = k;
      p.beam = i;
      p.num_averaged = used;
      p.p_in_cloud = project(p.range_m, cos_a[i], sin_a[i], p.beta_rad);
      cloud.points.push_back(p);
    }
    k = end;
  }
  return cloud;
}

void ReprojectCloud(const Rigid3d& servo_from_lidar, LidarCloud* cloud) {
  const Projector project(servo_from_lidar);
  for (CloudPoint& p : cloud->points) {
    p.p_in_cloud = project(p.range_m, std::cos(p.alpha_rad),
                           std::sin(p.alpha_rad), p.beta_rad);
  }
  cloud->servo_from_lidar = servo_from_lidar;
  cloud->paper_mode = false;
}

}  // namespace mmcal
