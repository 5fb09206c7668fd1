// The `.sweep` file: little-endian encoding and decoding, and the checks the
// reader and the writer share (docs/dataset-format.md, "Lidar sweep").
#include "calib/lidar/sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/input_file.h"
#include "calib/core/io_counters.h"
#include "calib/core/text.h"

namespace mmcal {
namespace {

// Explicit little-endian byte order, whatever the host's.
void PutU32(uint32_t v, char* out) {
  for (int k = 0; k < 4; ++k) out[k] = static_cast<char>((v >> (8 * k)) & 0xff);
}
void PutU64(uint64_t v, char* out) {
  for (int k = 0; k < 8; ++k) out[k] = static_cast<char>((v >> (8 * k)) & 0xff);
}
void PutF64(double v, char* out) {
  uint64_t bits;
  std::memcpy(&bits, &v, 8);
  PutU64(bits, out);
}
void PutF32(float v, char* out) {
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  PutU32(bits, out);
}
uint32_t GetU32(const char* in) {
  uint32_t v = 0;
  for (int k = 0; k < 4; ++k)
    v |= static_cast<uint32_t>(static_cast<unsigned char>(in[k])) << (8 * k);
  return v;
}
uint64_t GetU64(const char* in) {
  uint64_t v = 0;
  for (int k = 0; k < 8; ++k)
    v |= static_cast<uint64_t>(static_cast<unsigned char>(in[k])) << (8 * k);
  return v;
}
double GetF64(const char* in) {
  const uint64_t bits = GetU64(in);
  double v;
  std::memcpy(&v, &bits, 8);
  return v;
}
float GetF32(const char* in) {
  const uint32_t bits = GetU32(in);
  float v;
  std::memcpy(&v, &bits, 4);
  return v;
}

// A failed check: what InputError names.
struct Problem {
  std::string field, expected, got;
};

// The checks of everything but the byte layout. `num_beams` is the count
// every scan must have. Returns false and fills `problem` at the first
// failure.
bool Validate(const Sweep& sweep, size_t num_beams, Problem* problem) {
  auto fail = [&](std::string field, std::string expected, std::string got) {
    *problem = {std::move(field), std::move(expected), std::move(got)};
    return false;
  };
  if (sweep.servo_counts_per_turn < 1)
    return fail("servo_counts_per_turn", "an integer >= 1",
                std::to_string(sweep.servo_counts_per_turn));
  if (!(std::isfinite(sweep.scan_time_s) && sweep.scan_time_s > 0))
    return fail("scan_time_s", "a finite time > 0 s",
                RoundTripText(sweep.scan_time_s));
  if (!(std::isfinite(sweep.range_min_m) && sweep.range_min_m >= 0))
    return fail("range_min_m", "a finite range >= 0 m",
                RoundTripText(sweep.range_min_m));
  if (!(std::isfinite(sweep.range_max_m) &&
        sweep.range_max_m > sweep.range_min_m))
    return fail("range_max_m", "a finite range > range_min_m",
                RoundTripText(sweep.range_max_m));
  if (sweep.scans.empty()) return fail("num_scans", "at least one scan", "0");
  if (num_beams == 0)
    return fail("num_beams", "at least one range per scan (empty scans)", "0");
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    const SweepScan& s = sweep.scans[k];
    if (s.ranges_m.empty())
      return fail(SweepScanField(k, "ranges_m"),
                  "at least one range (empty scan)", "0");
    if (s.ranges_m.size() != num_beams)
      return fail(SweepScanField(k, "num_ranges"),
                  std::to_string(num_beams) + " ranges (num_beams)",
                  std::to_string(s.ranges_m.size()));
    if (!std::isfinite(s.timestamp_s))
      return fail(SweepScanField(k, "timestamp_s"), "a finite time",
                  RoundTripText(s.timestamp_s));
    if (k > 0 && !(s.timestamp_s > sweep.scans[k - 1].timestamp_s))
      return fail(SweepScanField(k, "timestamp_s"),
                  "a time after the previous scan's " +
                      RoundTripText(sweep.scans[k - 1].timestamp_s) +
                      " s (strictly increasing)",
                  RoundTripText(s.timestamp_s));
    if (!std::isfinite(s.servo_angle_start_rad))
      return fail(SweepScanField(k, "servo_angle_start_rad"), "a finite angle",
                  RoundTripText(s.servo_angle_start_rad));
    if (!std::isfinite(s.servo_angle_end_rad))
      return fail(SweepScanField(k, "servo_angle_end_rad"), "a finite angle",
                  RoundTripText(s.servo_angle_end_rad));
    if (!std::isfinite(s.angle_min_rad))
      return fail(SweepScanField(k, "angle_min_rad"), "a finite angle",
                  RoundTripText(s.angle_min_rad));
    if (!(std::isfinite(s.angle_increment_rad) && s.angle_increment_rad > 0))
      return fail(SweepScanField(k, "angle_increment_rad"),
                  "a finite angle > 0", RoundTripText(s.angle_increment_rad));
    for (size_t i = 0; i < s.ranges_m.size(); ++i) {
      const float r = s.ranges_m[i];
      if (!(std::isfinite(r) && r >= 0))
        return fail(
            SweepScanField(k, "ranges_m") + "[" + std::to_string(i) + "]",
            "a finite range >= 0 m (error codes are 0-0.019 m)",
            RoundTripText(r));
    }
  }
  return true;
}

void ValidateOrThrow(const Sweep& sweep, const std::string& name) {
  Problem p;
  const size_t num_beams =
      sweep.scans.empty() ? 0 : sweep.scans.front().ranges_m.size();
  if (!Validate(sweep, num_beams, &p))
    throw InputError(name, p.field, p.expected, p.got);
}

}  // namespace

double SweepScan::ServoAngleAtBeam(int i) const {
  const int n = static_cast<int>(ranges_m.size());
  if (n <= 1) return servo_angle_start_rad;
  return servo_angle_start_rad +
         (servo_angle_end_rad - servo_angle_start_rad) * i / (n - 1);
}

int Sweep::NumBeams() const {
  return scans.empty() ? 0 : static_cast<int>(scans.front().ranges_m.size());
}

std::string SerializeSweep(const Sweep& sweep) {
  ValidateOrThrow(sweep, "(sweep in memory)");
  const size_t num_beams = sweep.scans.front().ranges_m.size();
  const size_t record = kSweepScanHeaderBytes + 4 * num_beams;
  std::string out(kSweepHeaderBytes + sweep.scans.size() * record, '\0');
  char* p = out.data();
  std::memcpy(p, kSweepMagic, 8);
  PutU32(kSweepFormatVersion, p + 8);
  PutU32(static_cast<uint32_t>(sweep.scans.size()), p + 12);
  PutU32(static_cast<uint32_t>(num_beams), p + 16);
  PutU32(static_cast<uint32_t>(sweep.servo_counts_per_turn), p + 20);
  PutF64(sweep.scan_time_s, p + 24);
  PutF64(sweep.range_min_m, p + 32);
  PutF64(sweep.range_max_m, p + 40);
  p += kSweepHeaderBytes;
  for (const SweepScan& s : sweep.scans) {
    PutF64(s.timestamp_s, p + 0);
    PutF64(s.servo_angle_start_rad, p + 8);
    PutF64(s.servo_angle_end_rad, p + 16);
    PutU32(static_cast<uint32_t>(s.servo_counts_start), p + 24);
    PutU32(static_cast<uint32_t>(s.servo_counts_end), p + 28);
    PutF64(s.angle_min_rad, p + 32);
    PutF64(s.angle_increment_rad, p + 40);
    PutU32(static_cast<uint32_t>(num_beams), p + 48);
    p += kSweepScanHeaderBytes;
    for (float r : s.ranges_m) {
      PutF32(r, p);
      p += 4;
    }
  }
  return out;
}

Sweep ParseSweep(const std::string& bytes, const std::string& file) {
  const size_t size = bytes.size();
  const char* data = bytes.data();
  if (size < static_cast<size_t>(kSweepHeaderBytes))
    throw InputError(file, "header",
                     std::to_string(kSweepHeaderBytes) +
                         " bytes of file header (file truncated)",
                     std::to_string(size) + " bytes");
  if (std::memcmp(data, kSweepMagic, 8) != 0)
    throw InputError(file, "magic",
                     std::string("\"") + kSweepMagic + "\" (not a sweep file)",
                     "\"" + std::string(data, 8) + "\"");
  const uint32_t version = GetU32(data + 8);
  if (version != kSweepFormatVersion)
    throw InputError(file, "version",
                     "format version " + std::to_string(kSweepFormatVersion),
                     std::to_string(version));
  const uint32_t num_scans = GetU32(data + 12);
  const uint32_t num_beams = GetU32(data + 16);
  const uint32_t counts_per_turn = GetU32(data + 20);
  Sweep sweep;
  sweep.servo_counts_per_turn =
      counts_per_turn > 0x7fffffffu ? -1 : static_cast<int>(counts_per_turn);
  sweep.scan_time_s = GetF64(data + 24);
  sweep.range_min_m = GetF64(data + 32);
  sweep.range_max_m = GetF64(data + 40);
  if (num_scans == 0)
    throw InputError(file, "num_scans", "at least one scan", "0");
  if (num_beams == 0)
    throw InputError(file, "num_beams",
                     "at least one range per scan (empty scans)", "0");
  const uint64_t record = kSweepScanHeaderBytes + 4ull * num_beams;
  // Never reserve more than the file can hold.
  sweep.scans.reserve(std::min<uint64_t>(num_scans, size / record + 1));
  size_t offset = kSweepHeaderBytes;
  for (uint32_t k = 0; k < num_scans; ++k) {
    if (size - offset < static_cast<size_t>(kSweepScanHeaderBytes))
      throw InputError(file, "scans[" + std::to_string(k) + "]",
                       std::to_string(kSweepScanHeaderBytes) +
                           "-byte scan header of " + std::to_string(num_scans) +
                           " scans (file truncated)",
                       std::to_string(size - offset) + " bytes left");
    const char* p = data + offset;
    SweepScan s;
    s.timestamp_s = GetF64(p + 0);
    s.servo_angle_start_rad = GetF64(p + 8);
    s.servo_angle_end_rad = GetF64(p + 16);
    s.servo_counts_start = static_cast<int32_t>(GetU32(p + 24));
    s.servo_counts_end = static_cast<int32_t>(GetU32(p + 28));
    s.angle_min_rad = GetF64(p + 32);
    s.angle_increment_rad = GetF64(p + 40);
    const uint32_t num_ranges = GetU32(p + 48);
    if (num_ranges == 0)
      throw InputError(file, SweepScanField(k, "num_ranges"),
                       "at least one range (empty scan)", "0");
    if (num_ranges != num_beams)
      throw InputError(
          file, SweepScanField(k, "num_ranges"),
          std::to_string(num_beams) + " ranges (the header's num_beams)",
          std::to_string(num_ranges));
    offset += kSweepScanHeaderBytes;
    if (size - offset < 4ull * num_ranges)
      throw InputError(
          file, SweepScanField(k, "ranges_m"),
          std::to_string(num_ranges) + " float32 ranges (file truncated)",
          std::to_string((size - offset) / 4) + " ranges");
    s.ranges_m.resize(num_ranges);
    const char* q = data + offset;
    for (uint32_t i = 0; i < num_ranges; ++i) s.ranges_m[i] = GetF32(q + 4 * i);
    offset += 4ull * num_ranges;
    sweep.scans.push_back(std::move(s));
  }
  if (offset != size)
    throw InputError(file, "num_scans",
                     std::to_string(num_scans) + " scans filling the file (" +
                         std::to_string(offset) + " bytes)",
                     std::to_string(size - offset) + " trailing bytes");
  Problem problem;
  if (!Validate(sweep, num_beams, &problem))
    throw InputError(file, problem.field, problem.expected, problem.got);
  return sweep;
}

Sweep ReadSweep(const std::string& path) {
  Count(&GlobalIoCounters().sweep_reads);
  RequireInputFile(path, "sweep file");
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path + ": cannot open sweep file");
  const std::streamoff size = in.tellg();
  if (size < 0) throw InputError(path + ": cannot read sweep file");
  std::string bytes(static_cast<size_t>(size), '\0');
  in.seekg(0);
  if (!in.read(bytes.data(), size))
    throw InputError(path + ": cannot read sweep file");
  return ParseSweep(bytes, path);
}

void WriteSweep(const std::string& path, const Sweep& sweep) {
  ValidateOrThrow(sweep, path);
  WriteFileAtomically(path, SerializeSweep(sweep));
}

std::string SweepScanField(size_t k, const char* field) {
  return "scans[" + std::to_string(k) + "]." + field;
}

}  // namespace mmcal
