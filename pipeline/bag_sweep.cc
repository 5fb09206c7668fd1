// Scans and servo samples to a sweep (bag_sweep.h).
#include "pipeline/bag_sweep.h"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <sstream>

#include <glog/logging.h>

#include "calib/core/input_error.h"
#include "calib/lidar/lidar_model.h"

namespace mmcal {
namespace {

// Ranges at or below this are error codes as the sensor sends them.
constexpr float kLargestCodeM = 0.0195f;

std::string Seconds(int64_t time_ns, int64_t zero_ns) {
  char text[48];
  std::snprintf(text, sizeof(text), "%.3f s", (time_ns - zero_ns) * 1e-9);
  return text;
}

// One kept scan with where its samples are.
struct KeptScan {
  size_t scan = 0;   // index into the sorted scans
  size_t first = 0;  // the sample at or before beam 0
  size_t last = 0;   // the sample at or after the last beam
  double beta_first_rad = 0.0, beta_last_rad = 0.0;
  double mean_rad = 0.0;  // of samples first..last
  bool at_stop = false;
};

// beta at `t_ns`, linear between the samples around it; `i` is the index of
// the last sample at or before t_ns.
double Interpolate(const std::vector<ServoSample>& s, size_t i, int64_t t_ns) {
  if (s[i].time_ns == t_ns || i + 1 >= s.size()) return s[i].beta_rad;
  const double w = static_cast<double>(t_ns - s[i].time_ns) /
                   static_cast<double>(s[i + 1].time_ns - s[i].time_ns);
  return s[i].beta_rad + w * (s[i + 1].beta_rad - s[i].beta_rad);
}

// The mean of samples first..last, exact when they are all equal.
double MeanAngle(const std::vector<ServoSample>& s, size_t first, size_t last) {
  const double ref = s[first].beta_rad;
  double sum = 0.0;
  for (size_t i = first; i <= last; ++i) sum += s[i].beta_rad - ref;
  return ref + sum / static_cast<double>(last - first + 1);
}

// Sorts by time and drops entries at the time of the previous; returns how
// many were dropped.
template <typename T, typename TimeOf>
int64_t SortAndDropDuplicates(std::vector<T>* v, TimeOf time_of) {
  std::stable_sort(v->begin(), v->end(), [&](const T& a, const T& b) {
    return time_of(a) < time_of(b);
  });
  const auto end = std::unique(
      v->begin(), v->end(),
      [&](const T& a, const T& b) { return time_of(a) == time_of(b); });
  const int64_t dropped = v->end() - end;
  v->erase(end, v->end());
  return dropped;
}

// Locates each scan's samples; the scans the samples do not cover are
// counted and left out.
std::vector<KeptScan> LocateScans(const std::vector<ScanRecord>& scans,
                                  const std::vector<ServoSample>& samples,
                                  int64_t span_ns,
                                  const SweepAssemblyOptions& options,
                                  SweepAssemblyCounts* counts) {
  const int64_t max_gap_ns = static_cast<int64_t>(options.max_gap_s * 1e9);
  std::vector<KeptScan> kept;
  for (size_t k = 0; k < scans.size(); ++k) {
    const int64_t t0 = scans[k].first_beam_ns, t1 = t0 + span_ns;
    if (samples.empty() || t0 < samples.front().time_ns) {
      ++counts->dropped_before_servo;
      continue;
    }
    if (t1 > samples.back().time_ns) {
      ++counts->dropped_after_servo;
      continue;
    }
    const auto time_less = [](const ServoSample& s, int64_t t) {
      return s.time_ns < t;
    };
    const auto less_time = [](int64_t t, const ServoSample& s) {
      return t < s.time_ns;
    };
    KeptScan ks;
    ks.scan = k;
    ks.first = std::upper_bound(samples.begin(), samples.end(), t0, less_time) -
               samples.begin() - 1;
    ks.last = std::lower_bound(samples.begin(), samples.end(), t1, time_less) -
              samples.begin();
    bool gap = false;
    double lo = samples[ks.first].beta_rad, hi = lo;
    for (size_t i = ks.first + 1; i <= ks.last; ++i) {
      gap = gap || samples[i].time_ns - samples[i - 1].time_ns > max_gap_ns;
      lo = std::min(lo, samples[i].beta_rad);
      hi = std::max(hi, samples[i].beta_rad);
    }
    if (gap) {
      ++counts->dropped_in_servo_gap;
      continue;
    }
    const size_t before_last =
        std::upper_bound(samples.begin(), samples.end(), t1, less_time) -
        samples.begin() - 1;
    ks.beta_first_rad = Interpolate(samples, ks.first, t0);
    ks.beta_last_rad = Interpolate(samples, before_last, t1);
    ks.mean_rad = MeanAngle(samples, ks.first, ks.last);
    ks.at_stop = options.mode != SweepMode::kContinuous &&
                 hi - lo <= options.stop_tolerance_rad;
    if (options.mode == SweepMode::kStopAndGo && !ks.at_stop) {
      ++counts->dropped_moving;
      continue;
    }
    kept.push_back(ks);
  }
  return kept;
}

// Fewer scans covered than options.min_coverage asks: the servo topic, the
// scans' and the samples' spans.
void RequireCoverage(const std::vector<ScanRecord>& scans,
                     const std::vector<ServoSample>& samples, size_t kept,
                     int64_t span_ns, const SweepAssemblyOptions& options,
                     const SweepSources& sources,
                     const SweepAssemblyCounts& counts) {
  const size_t total = scans.size();
  if (total > 0 && static_cast<double>(kept) >=
                       options.min_coverage * static_cast<double>(total)) {
    return;
  }
  std::ostringstream expected, got;
  expected << "servo samples around at least " << 100 * options.min_coverage
           << " % of the sweep's " << total << " scans";
  if (total > 0) {
    expected << " (from "
             << Seconds(scans.front().first_beam_ns, sources.time_zero_ns)
             << " to "
             << Seconds(scans.back().first_beam_ns + span_ns,
                        sources.time_zero_ns)
             << " after the bags' start)";
  }
  expected << ": a scan's servo angle is interpolated between the samples "
              "around it, never extrapolated";
  if (samples.empty()) {
    got << "no samples";
  } else {
    got << "samples from "
        << Seconds(samples.front().time_ns, sources.time_zero_ns) << " to "
        << Seconds(samples.back().time_ns, sources.time_zero_ns);
  }
  got << ", around " << kept << " scans (" << counts.dropped_before_servo
      << " begin before the first sample, " << counts.dropped_after_servo
      << " end after the last, " << counts.dropped_in_servo_gap
      << " span a gap of more than " << options.max_gap_s << " s";
  if (options.mode == SweepMode::kStopAndGo) {
    got << ", " << counts.dropped_moving << " not at a stop (stop_and_go)";
  }
  got << ")";
  throw InputError(sources.servo_where, "servo samples", expected.str(),
                   got.str());
}

// The first reversal of the servo angle over the sweep, as an InputError.
void RequireMonotonic(const Sweep& sweep, const std::vector<ScanRecord>& scans,
                      const std::vector<KeptScan>& kept,
                      const SweepSources& sources) {
  int direction = 0;
  double previous = 0.0;
  bool first = true;
  for (size_t k = 0; k < sweep.scans.size(); ++k) {
    for (const double angle : {sweep.scans[k].servo_angle_start_rad,
                               sweep.scans[k].servo_angle_end_rad}) {
      if (!first && angle != previous) {
        const int sign = angle > previous ? 1 : -1;
        if (direction == 0) direction = sign;
        if (sign != direction) {
          const ScanRecord& scan = scans[kept[k].scan];
          std::ostringstream expected, got;
          expected << "a servo angle monotonic over the sweep window (one pass "
                      "of the servo is one sweep; choose it with "
                      "windows.sweep), which began "
                   << (direction > 0 ? "increasing" : "decreasing");
          got << "a reversal at the scan of message " << scan.message_index
              << " at " << Seconds(scan.first_beam_ns, sources.time_zero_ns)
              << " after the bags' start: " << previous << " rad, then "
              << angle << " rad";
          throw InputError(sources.servo_where, "servo angle", expected.str(),
                           got.str());
        }
      }
      previous = angle;
      first = false;
    }
  }
}

// Gives the scans of each stop one angle, the mean of its samples.
void GroupStops(const std::vector<ServoSample>& samples,
                const SweepAssemblyOptions& options,
                std::vector<KeptScan>* kept, SweepAssemblyCounts* counts) {
  for (size_t i = 0; i < kept->size();) {
    KeptScan& head = (*kept)[i];
    if (!head.at_stop) {
      ++counts->moving_scans;
      ++i;
      continue;
    }
    size_t j = i;
    while (j + 1 < kept->size() && (*kept)[j + 1].at_stop &&
           std::abs((*kept)[j + 1].mean_rad - head.mean_rad) <=
               options.stop_tolerance_rad) {
      ++j;
    }
    const double angle = MeanAngle(samples, head.first, (*kept)[j].last);
    for (size_t k = i; k <= j; ++k) {
      (*kept)[k].beta_first_rad = (*kept)[k].beta_last_rad = angle;
    }
    ++counts->stops;
    counts->stop_scans += static_cast<int64_t>(j - i + 1);
    i = j + 1;
  }
}

}  // namespace

const char* SweepModeName(SweepMode mode) {
  switch (mode) {
    case SweepMode::kAuto:
      return "auto";
    case SweepMode::kStopAndGo:
      return "stop_and_go";
    case SweepMode::kContinuous:
      return "continuous";
  }
  return "";
}

bool SweepModeFromName(const std::string& name, SweepMode* mode) {
  for (const SweepMode m :
       {SweepMode::kAuto, SweepMode::kStopAndGo, SweepMode::kContinuous}) {
    if (name == SweepModeName(m)) {
      *mode = m;
      return true;
    }
  }
  return false;
}

bool SweepAssemblyOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (counts_per_turn < 1) {
    s << "counts_per_turn must be >= 1";
  } else if (!(max_gap_s > 0 && std::isfinite(max_gap_s))) {
    s << "max_gap_s must be > 0";
  } else if (!(stop_tolerance_rad >= 0 && std::isfinite(stop_tolerance_rad))) {
    s << "stop_tolerance_rad must be >= 0";
  } else if (!(min_coverage > 0 && min_coverage <= 1)) {
    s << "min_coverage must be in (0, 1]";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

float MapRange(float r, float range_min_m, float range_max_m,
               RangeMappingCounts* counts) {
  if (std::isnan(r)) {
    ++counts->nan;
    return ErrorCodeRange(kErrorNoEchoMm);
  }
  if (std::isinf(r)) {
    if (r > 0) {
      ++counts->plus_inf;
      return ErrorCodeRange(kErrorNoEchoMm);
    }
    ++counts->minus_inf;
    return ErrorCodeRange(kErrorTooNearMm);
  }
  if (r < 0) {
    ++counts->negative;
    return ErrorCodeRange(kErrorNoEchoMm);
  }
  if (r <= kLargestCodeM) {
    ++counts->codes;
    return ErrorCodeRange(static_cast<int>(std::lround(r * 1000.0f)));
  }
  if (r < range_min_m) {
    ++counts->short_range;
    return ErrorCodeRange(kErrorTooNearMm);
  }
  if (r > range_max_m) {
    ++counts->above_max;
    return ErrorCodeRange(kErrorNoEchoMm);
  }
  ++counts->valid;
  return r;
}

Sweep AssembleSweep(std::vector<ScanRecord> scans,
                    std::vector<ServoSample> samples,
                    const ScanGeometry& geometry,
                    const SweepAssemblyOptions& options,
                    const SweepSources& sources, int64_t* time_origin_ns,
                    SweepAssemblyCounts* counts) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK_GT(geometry.num_beams, 0);
  *counts = SweepAssemblyCounts();
  counts->scans_in = static_cast<int64_t>(scans.size());
  if (scans.empty()) {
    throw InputError(sources.scan_where, "scans",
                     "LaserScan messages in the sweep window (windows.sweep)",
                     "none");
  }
  counts->dropped_duplicate_time = SortAndDropDuplicates(
      &scans, [](const ScanRecord& s) { return s.first_beam_ns; });
  counts->servo_samples = static_cast<int64_t>(samples.size());
  counts->servo_duplicate_times = SortAndDropDuplicates(
      &samples, [](const ServoSample& s) { return s.time_ns; });
  const int64_t span_ns = std::llround(geometry.ScanSpanS() * 1e9);

  std::vector<KeptScan> kept =
      LocateScans(scans, samples, span_ns, options, counts);
  RequireCoverage(scans, samples, kept.size(), span_ns, options, sources,
                  *counts);
  GroupStops(samples, options, &kept, counts);
  counts->scans_kept = static_cast<int64_t>(kept.size());

  Sweep sweep;
  sweep.servo_counts_per_turn = options.counts_per_turn;
  sweep.scan_time_s =
      geometry.time_increment_s > 0
          ? geometry.time_increment_s * 2 * M_PI / geometry.angle_increment_rad
          : geometry.scan_time_s;
  sweep.range_min_m =
      std::max(static_cast<double>(kMinSweepRangeM), geometry.range_min_m);
  sweep.range_max_m = geometry.range_max_m;
  const ServoSpec servo{options.counts_per_turn};
  *time_origin_ns = scans[kept.front().scan].first_beam_ns;
  for (const KeptScan& ks : kept) {
    ScanRecord& record = scans[ks.scan];
    SweepScan s;
    s.timestamp_s = (record.first_beam_ns - *time_origin_ns) * 1e-9;
    s.servo_angle_start_rad = ks.beta_first_rad;
    s.servo_angle_end_rad = ks.beta_last_rad;
    s.servo_counts_start = servo.RadToCounts(ks.beta_first_rad);
    s.servo_counts_end = servo.RadToCounts(ks.beta_last_rad);
    s.angle_min_rad = geometry.angle_min_rad;
    s.angle_increment_rad = geometry.angle_increment_rad;
    s.ranges_m = std::move(record.ranges_m);
    sweep.scans.push_back(std::move(s));
  }
  RequireMonotonic(sweep, scans, kept, sources);
  return sweep;
}

}  // namespace mmcal
