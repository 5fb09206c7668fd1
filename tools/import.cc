// mmcal import: ROS bags of a capture to a dataset that `mmcal calibrate`
// runs on (pipeline/bag_import.h; docs/bags.md, "Importing a capture").
// The settings come from --config (YAML) and then from the flags given.
#include <malloc.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "pipeline/bag_import.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {
namespace {

// The flags that override the config file when given ("" when not).
struct ImportOverrides {
  std::string config;
  std::string topics[6];  // scan, servo, left, right, left_colour,
                          // right_colour
  std::string servo_joint, servo_sign, servo_zero, servo_units;
  std::string servo_stamp_offset_s, sweep_mode, time_source;
  std::string boards_window, scene_window, sweep_window, scene_time_s;
};

constexpr TopicRole kTopicFlagRoles[6] = {
    TopicRole::kScan,  TopicRole::kServo,      TopicRole::kLeft,
    TopicRole::kRight, TopicRole::kLeftColour, TopicRole::kRightColour};

bool ParseNumber(const std::string& flag, const std::string& text,
                 double* value) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno || !std::isfinite(v)) {
    std::fprintf(stderr,
                 "mmcal import: flag --%s: expected a finite number, got "
                 "'%s'\n",
                 flag.c_str(), text.c_str());
    return false;
  }
  *value = v;
  return true;
}

bool ParseWindow(const std::string& flag, const std::string& text,
                 TimeWindow* window) {
  const size_t comma = text.find(',');
  double a = 0, b = 0;
  if (comma == std::string::npos ||
      !ParseNumber(flag, text.substr(0, comma), &a) ||
      !ParseNumber(flag, text.substr(comma + 1), &b) || a > b) {
    std::fprintf(stderr,
                 "mmcal import: flag --%s: expected START,END in seconds "
                 "after the bags' start (START <= END), got '%s'\n",
                 flag.c_str(), text.c_str());
    return false;
  }
  window->start_s = a;
  window->end_s = b;
  return true;
}

// Applies the flags given over the config; false (message printed) for a
// bad value.
bool ApplyOverrides(const ImportOverrides& f, BagImportConfig* c) {
  for (int i = 0; i < 6; ++i) {
    if (!f.topics[i].empty()) c->topics[kTopicFlagRoles[i]] = f.topics[i];
  }
  if (!f.servo_joint.empty()) c->servo.joint = f.servo_joint;
  if (!f.servo_units.empty()) c->servo.units = f.servo_units;
  if (!f.time_source.empty()) c->time_source = f.time_source;
  if (!f.sweep_mode.empty()) c->servo.sweep_mode = f.sweep_mode;
  const std::pair<const char*, const std::string*> numbers[] = {
      {"servo_sign", &f.servo_sign},
      {"servo_zero", &f.servo_zero},
      {"servo_stamp_offset_s", &f.servo_stamp_offset_s},
      {"scene_time_s", &f.scene_time_s}};
  double* targets[] = {&c->servo.sign, &c->servo.zero, &c->servo.stamp_offset_s,
                       nullptr};
  for (int i = 0; i < 4; ++i) {
    if (numbers[i].second->empty()) continue;
    double v = 0;
    if (!ParseNumber(numbers[i].first, *numbers[i].second, &v)) return false;
    if (targets[i] != nullptr) {
      *targets[i] = v;
    } else {
      c->scene_time_s = v;
    }
  }
  const std::pair<const char*, std::pair<const std::string*, TimeWindow*>>
      windows[] = {{"boards_window", {&f.boards_window, &c->boards}},
                   {"scene_window", {&f.scene_window, &c->scene}},
                   {"sweep_window", {&f.sweep_window, &c->sweep}}};
  for (const auto& [flag, w] : windows) {
    if (!w.first->empty() && !ParseWindow(flag, *w.first, w.second)) {
      return false;
    }
  }
  return true;
}

void PrintSummary(const BagImportSummary& s) {
  const std::map<std::string, int64_t>& n = s.provenance.counts;
  const auto get = [&](const char* key) {
    const auto it = n.find(key);
    return static_cast<long long>(it == n.end() ? 0 : it->second);
  };
  std::printf(
      "scans: %lld messages, %lld in the sweep window, %lld kept (%lld "
      "stops of %lld scans, %lld moving); dropped: %lld before the first "
      "servo sample, %lld after the last, %lld in a servo gap, %lld at a "
      "repeated time, %lld while moving (stop_and_go)\n",
      get("scan_messages"), get("scans_in_sweep_window"), get("scans_kept"),
      get("stops"), get("stop_scans"), get("moving_scans"),
      get("scans_dropped_before_servo"), get("scans_dropped_after_servo"),
      get("scans_dropped_in_servo_gap"), get("scans_dropped_duplicate_time"),
      get("scans_dropped_moving"));
  std::printf(
      "ranges: %lld distances; to error codes: %lld NaN, %lld +inf, %lld "
      "-inf, %lld negative, %lld codes as sent, %lld short, %lld beyond "
      "range_max\n",
      get("ranges_valid"), get("ranges_nan"), get("ranges_plus_inf"),
      get("ranges_minus_inf"), get("ranges_negative"), get("ranges_codes"),
      get("ranges_short"), get("ranges_above_max"));
  std::printf("servo: %lld messages, %lld samples used\n",
              get("servo_messages"), get("servo_samples"));
  std::printf(
      "boards: %lld frames, %lld stereo pairs (%lld frames unpaired), %d "
      "still poses (%lld still runs too short)\n",
      get("board_frames"), get("board_stereo_pairs"),
      get("board_unpaired_frames"), s.board_pairs,
      get("board_short_still_runs"));
  std::printf("scene: the pair at %.3f s (%lld stereo pairs seen)\n",
              s.scene_time_s, get("scene_stereo_pairs"));
  std::printf("imported %.1f MB of bags in %.1f s: %.1f MB/s\n",
              s.bag_bytes / 1e6, s.seconds, s.MegabytesPerSecond());
}

}  // namespace

int RunImport(int argc, char** argv) {
  BagImportOptions o;
  ImportOverrides f;
  bool progress = true;
  FlagSet flags(
      "import",
      "--bag FILE [--bag FILE ...] --out DIR --ball_distances FILE --target "
      "FILE [--config import.yaml]",
      "Imports a capture recorded as ROS bags (ROS 1, MCAP, rosbag2 "
      "sqlite3) into a\n"
      "dataset directory that `mmcal calibrate --dataset DIR` runs on: the "
      "scans on the\n"
      "scan topic with each scan's servo angle interpolated from the joint "
      "samples at its\n"
      "first and last beam (never extrapolated), stop-and-go sweeps grouped "
      "into stops,\n"
      "NaN/inf/short ranges mapped to error codes; board pairs from the "
      "still moments of\n"
      "the left and right images, paired by stamp; the scene pair at "
      "--scene_time_s or\n"
      "the stillest of the scene window; provenance in dataset.yaml. Topics "
      "not given take\n"
      "the role `mmcal bag-info` prints. Windows are START,END in seconds "
      "after the bags'\n"
      "start. Images stream: memory does not grow with the bags. Nothing is "
      "written on\n"
      "error (exit 1) or when no board pose or scene pair is found (exit 3). "
      "docs/bags.md.");
  flags.Add("bag", &o.bags,
            "a bag to read (repeatable: the parts of one "
            "capture)");
  flags.Add("out", &o.out_dir, "the dataset directory to write");
  flags.Add("config", &f.config,
            "import settings (YAML; docs/bags.md): topics, servo, "
            "time_source, windows, scene_time_s, boards");
  flags.Add("target", &o.target_file,
            "the board target (docs/targets.md), copied to target.yaml");
  flags.Add("ball_distances", &o.ball_distances_file,
            "the tape-measured ball distances (ball_distances.yaml format)");
  flags.Add("reference", &o.reference_cloud_file,
            "optional reference cloud (reference.ply format)");
  const char* topic_flags[6] = {"scan_topic",        "servo_topic",
                                "left_topic",        "right_topic",
                                "left_colour_topic", "right_colour_topic"};
  for (int i = 0; i < 6; ++i) {
    flags.Add(topic_flags[i], &f.topics[i],
              std::string("topic of the role ") +
                  TopicRoleName(kTopicFlagRoles[i]) +
                  " (default: from the config, else bag-info's choice)");
  }
  flags.Add("servo_joint", &f.servo_joint,
            "sensor_msgs/JointState: the servo's joint name");
  flags.Add("servo_sign", &f.servo_sign,
            "1 or -1: beta = sign * (reading - zero) (default 1)");
  flags.Add("servo_zero", &f.servo_zero,
            "the reading at servo angle 0, in the units (default 0)");
  flags.Add("servo_units", &f.servo_units, "rad, deg or counts (default rad)");
  flags.Add("servo_stamp_offset_s", &f.servo_stamp_offset_s,
            "seconds the servo's stamps are ahead of the lidar's (default 0)");
  flags.Add("sweep_mode", &f.sweep_mode,
            "auto (default: a scan is at a stop when the servo's readings "
            "do not change over it), stop_and_go (scans while the servo "
            "moves are dropped) or continuous (no stops)");
  flags.Add("time_source", &f.time_source,
            "header (the message stamps, default) or receive (the bag's "
            "times)");
  flags.Add("boards_window", &f.boards_window,
            "START,END of the board phase (default: the whole bag)");
  flags.Add("scene_window", &f.scene_window,
            "START,END of the scene (default: the whole bag)");
  flags.Add("sweep_window", &f.sweep_window,
            "START,END of the sweep: one pass of the servo (default: the "
            "whole bag)");
  flags.Add("scene_time_s", &f.scene_time_s,
            "the scene pair nearest this time (default: the stillest of the "
            "scene window)");
  flags.Add("progress", &progress, "print a line per step on stderr");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.bags.empty() || o.out_dir.empty() || o.ball_distances_file.empty()) {
    std::fprintf(stderr,
                 "mmcal import: --bag, --out and --ball_distances are "
                 "required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  if (!f.config.empty()) LoadBagImportConfig(f.config, &o.config);
  if (!ApplyOverrides(f, &o.config)) return 2;
  std::string why;
  if (!o.Check(&why)) {
    std::fprintf(stderr, "mmcal import: %s\n", why.c_str());
    return 2;
  }
  if (progress) {
    o.progress = [](const std::string& line) {
      std::fprintf(stderr, "%s\n", line.c_str());
    };
  }
  // glibc hands each freed block of 128 KiB or more back to the kernel
  // (munmap, or a trim of the heap's top), and the import frees a chunk and
  // an image of about 1 MB a message: faulting their pages in again took 17
  // of 33 s on a 2 GB bag (docs/bags.md, "A 2 GB bag"). Keep such blocks in
  // the heap for reuse; the peak memory is the same.
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  mallopt(M_TOP_PAD, 64 << 20);
  const BagImportSummary s = ImportBags(o);
  if (!s.usable) {
    std::fprintf(stderr,
                 "mmcal: import not usable: %s\nmmcal: no output written\n",
                 s.message.c_str());
    return 3;
  }
  PrintSummary(s);
  return 0;
}

}  // namespace mmcal
