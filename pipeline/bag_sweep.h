// From a bag's LaserScan messages and servo joint samples to a lidar sweep
// (calib/lidar/sweep.h), for `mmcal import` (pipeline/bag_import.h;
// docs/bags.md, "Importing a capture"):
//
// - ranges: NaN, +-inf, negative and short ranges are mapped to the .sweep
//   format's Hokuyo error codes (docs/dataset-format.md, "Beam model") and
//   counted (MapRange);
// - servo angle: each scan's angle at its first and last beam (beam i at
//   the scan's time + i * time_increment) is interpolated linearly between
//   the joint samples around it, never extrapolated: a scan that begins
//   before the first sample, ends after the last one, or spans a gap in the
//   samples longer than max_gap_s is dropped and counted;
// - stops: a scan over which the servo's samples (the two around it and
//   those within it) spread by at most stop_tolerance_rad is taken at a
//   stop; consecutive such scans at one angle are one stop, and every scan
//   of it gets the mean of the stop's samples as both its start and end
//   angle (equal encoder counts, as docs/dataset-format.md "Lidar sweep"
//   defines a stop). The other scans are moving scans with their two
//   interpolated angles (SweepMode::kAuto), are dropped and counted
//   (kStopAndGo: a lidar that scans on while the servo steps), or every
//   scan is a moving scan (kContinuous).
//
// Times are nanoseconds since the epoch on the lidar's clock: the servo's
// stamps are moved to it by the import (its stamp offset) before they come
// here. Angles in radians, ranges in metres.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "calib/lidar/sweep.h"

namespace mmcal {

// One reading of the servo: its angle beta (rad, the import's sign, zero and
// units applied) at a time on the lidar's clock.
struct ServoSample {
  int64_t time_ns = 0;
  double beta_rad = 0.0;
};

// What MapRange did to the ranges, by kind (each range is counted once).
struct RangeMappingCounts {
  int64_t valid = 0;        // a distance in [range_min, range_max], kept
  int64_t nan = 0;          // NaN -> code 0 (urg_node's "no echo")
  int64_t plus_inf = 0;     // +inf -> code 0 (REP 117: nothing in range)
  int64_t minus_inf = 0;    // -inf -> code 19 (REP 117: too near)
  int64_t negative = 0;     // a finite negative value -> code 0
  int64_t codes = 0;        // a finite value <= 19.5 mm: an error code as sent
                            // (urg_node's 1-19 mm), kept as that code
  int64_t short_range = 0;  // in (19.5 mm, range_min) -> code 19
  int64_t above_max = 0;    // beyond range_max -> code 0
  int64_t NotDistances() const {
    return nan + plus_inf + minus_inf + negative + codes + short_range +
           above_max;
  }
};

// The range the sweep stores for one LaserScan range (see above). A valid
// range is returned as it is; every other value becomes the Hokuyo code
// (ErrorCodeRange, calib/lidar/lidar_model.h) of its kind.
float MapRange(float range_m, float range_min_m, float range_max_m,
               RangeMappingCounts* counts);

// One kept scan before its servo angles are known.
struct ScanRecord {
  int64_t first_beam_ns = 0;    // beam 0, on the lidar's clock
  int message_index = 0;        // within its topic, for messages
  std::vector<float> ranges_m;  // already mapped (MapRange)
};

// The beam geometry and timing every scan must share (from the messages).
struct ScanGeometry {
  double angle_min_rad = 0.0;
  double angle_increment_rad = 0.0;
  double time_increment_s = 0.0;  // between two beams; 0 if not sent
  double scan_time_s = 0.0;       // between two scans (the message's)
  double range_min_m = 0.0;
  double range_max_m = 0.0;
  int num_beams = 0;
  // Time from beam 0 to the last beam, seconds.
  double ScanSpanS() const { return time_increment_s * (num_beams - 1); }
};

// How the servo moved during the sweep (see above).
enum class SweepMode { kAuto, kStopAndGo, kContinuous };
// "auto", "stop_and_go", "continuous"; and back (false for another name).
const char* SweepModeName(SweepMode mode);
bool SweepModeFromName(const std::string& name, SweepMode* mode);

struct SweepAssemblyOptions {
  SweepMode mode = SweepMode::kAuto;
  int counts_per_turn = 4096;  // encoder counts a turn (MX-28T: 4096)
  // Longest interval between two servo samples to interpolate across; a
  // scan spanning a longer one is dropped (dynamixel_workbench publishes
  // nothing while a joint trajectory runs).
  double max_gap_s = 0.1;
  // A scan whose samples (the two around it and those within it) spread by
  // at most this is taken at a stop (default: half an MX-28T count, so
  // that a servo reporting whole counts is at a stop only when its
  // readings do not change, and a continuous sweep of more than one count
  // a scan is never at one).
  double stop_tolerance_rad = 0.5 * 2 * M_PI / 4096;
  // The share of the sweep window's scans the servo samples must cover
  // (the others are dropped); fewer is an InputError.
  double min_coverage = 0.95;
  bool Check(std::string* why) const;
};

struct SweepAssemblyCounts {
  int64_t scans_in = 0;                // scans given
  int64_t dropped_duplicate_time = 0;  // a scan at the time of the previous
  int64_t dropped_before_servo = 0;    // begins before the first sample
  int64_t dropped_after_servo = 0;     // ends after the last sample
  int64_t dropped_in_servo_gap = 0;    // spans a gap > max_gap_s
  int64_t dropped_moving = 0;          // kStopAndGo: not at a stop
  int64_t scans_kept = 0;
  int64_t stops = 0;         // groups of scans at one servo angle
  int64_t stop_scans = 0;    // scans in those groups
  int64_t moving_scans = 0;  // scans taken while the servo turned
  int64_t servo_samples = 0;
  int64_t servo_duplicate_times = 0;  // samples at the time of the previous
};

// How errors name the sources: "a.bag: topic '/scan'", and the time that
// times in messages are counted from (seconds after it).
struct SweepSources {
  std::string scan_where;
  std::string servo_where;
  int64_t time_zero_ns = 0;
};

// The sweep of `scans` (any order; sorted by time here) with angles from
// `samples` (any order). Its timestamps are seconds after *time_origin_ns,
// the first kept scan's beam-0 time; its scan_time_s is the mirror's period
// time_increment * 2 pi / angle_increment when the messages give a
// time_increment (the cloud takes beam i at timestamp + i * scan_time *
// angle_increment / 2 pi), else theirs; its range_min_m is the geometry's,
// at least 20 mm (shorter values are codes). Throws InputError when no scan
// is left, when the samples cover less than options.min_coverage of the
// scans (naming the servo topic and the scans' and the samples' time
// spans), or when the servo angle is not monotonic over the kept scans (one
// pass of the servo is one sweep). CHECK-fails on options that fail Check.
Sweep AssembleSweep(std::vector<ScanRecord> scans,
                    std::vector<ServoSample> samples,
                    const ScanGeometry& geometry,
                    const SweepAssemblyOptions& options,
                    const SweepSources& sources, int64_t* time_origin_ns,
                    SweepAssemblyCounts* counts);

// The shortest distance a sweep keeps: every range at or below 19.5 mm is
// an error code (calib/lidar/lidar_model.h), so range_min is at least this.
inline constexpr float kMinSweepRangeM = 0.02f;

}  // namespace mmcal
