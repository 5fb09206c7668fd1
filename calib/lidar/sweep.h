// A lidar sweep: the scans of the rotating 2D lidar with their servo angles,
// in memory and on disk (the `.sweep` file, docs/dataset-format.md, "Lidar
// sweep").
//
// Each scan keeps its timestamp, the servo's encoder counts and angles at
// its first and last beam (equal in stop-and-go, different in a continuous
// sweep), its beam angles and its ranges in metres exactly as the sensor sent
// them: Hokuyo error codes (0-19 mm for no return) stay in the ranges as
// 0.000-0.019 m, and a consumer tells them from distances with
// Sweep::IsValidRange. Several scans may share one servo angle (repeated
// scans at a stop).
//
// The file is a little-endian binary: a 48-byte header (magic "MMCALSWP",
// format version, scan and beam counts, sensor constants), then one
// fixed-size record per scan (a 52-byte header and num_beams float32
// ranges), so numpy reads it with one structured dtype. Writing is atomic;
// reading validates everything and throws InputError naming the file, the
// scan index and the field.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mmcal {

struct SweepScan {
  double timestamp_s = 0.0;  // time of beam 0, seconds; strictly increasing
  int32_t servo_counts_start = 0;      // encoder reading at beam 0
  int32_t servo_counts_end = 0;        // encoder reading at the last beam
  double servo_angle_start_rad = 0.0;  // servo angle beta at beam 0
  double servo_angle_end_rad = 0.0;    // beta at the last beam
  double angle_min_rad = 0.0;          // angle of beam 0 in the scan plane
  double angle_increment_rad = 0.0;    // between beams, > 0
  std::vector<float> ranges_m;         // per beam; values < range_min are codes

  double BeamAngle(int i) const {
    return angle_min_rad + i * angle_increment_rad;
  }
  // beta at beam i, linear between the first and the last beam (the servo
  // turns at a constant rate during a scan; equal ends in stop-and-go).
  double ServoAngleAtBeam(int i) const;
};

struct Sweep {
  int servo_counts_per_turn = 4096;  // encoder counts a turn (MX-28T: 4096)
  double scan_time_s = 0.1;          // the scanner's period (one mirror turn)
  double range_min_m = 0.02;  // shortest distance; shorter values are codes
  double range_max_m = 5.6;   // longest distance the sensor reports
  std::vector<SweepScan> scans;

  // A distance (in [range_min_m, range_max_m]), not an error code. The
  // ranges are stored as float: the limits are compared in float too, so a
  // range of exactly range_min_m (0.02 m is 0.0199999996f) is a distance.
  bool IsValidRange(float range_m) const {
    return range_m >= static_cast<float>(range_min_m) &&
           range_m <= static_cast<float>(range_max_m);
  }
  // Ranges per scan (that of the first scan; all scans must agree).
  int NumBeams() const;
};

inline constexpr char kSweepMagic[9] = "MMCALSWP";  // 8 bytes on disk
inline constexpr uint32_t kSweepFormatVersion = 1;
inline constexpr int kSweepHeaderBytes = 48;
inline constexpr int kSweepScanHeaderBytes = 52;

// The file's bytes. Throws InputError ("(sweep in memory): field ...") when
// the sweep would not read back: no scans, scans of different or zero
// length, non-finite or non-increasing timestamps, non-finite angles, a
// non-positive angle increment, or negative or non-finite ranges.
std::string SerializeSweep(const Sweep& sweep);

// Parses the bytes of a sweep file; `file` names it in errors. Throws
// InputError naming the file, the scan index and the field for a truncated
// file or trailing bytes, a bad magic or version, a scan whose num_ranges
// differs from the header's num_beams, empty scans, and every condition
// SerializeSweep rejects.
Sweep ParseSweep(const std::string& bytes, const std::string& file);

// Reads and parses `path` (InputError when it cannot be read).
Sweep ReadSweep(const std::string& path);

// Validates (as SerializeSweep, naming `path`) and writes atomically.
void WriteSweep(const std::string& path, const Sweep& sweep);

// "scans[k].field": how errors name a field of scan k.
std::string SweepScanField(size_t k, const char* field);

}  // namespace mmcal
