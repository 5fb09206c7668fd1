// `mmcal import`: a capture recorded as ROS bags (calib/bag/) to a dataset
// in mmcal's layout (datasets/dataset_io.h) that `mmcal calibrate` runs on
// (docs/bags.md, "Importing a capture").
//
//   bags --topics, types (pipeline/bag_info.h)--> a topic for each role
//        --one streaming pass over the messages-->
//          scans     -> ranges mapped to error codes (bag_sweep.h)
//          servo     -> angles (sign, zero, units), times on the lidar clock
//          left/right (board window) -> StereoPairer -> StillPairPicker
//                       -> boards/{left,right}/board_NNN.png, one a still pose
//          colour (scene window) -> ScenePairPicker -> scene/{left,right}.png
//        --AssembleSweep--> lidar/sweep.sweep (servo interpolated, stops)
//        + target.yaml, ball_distances.yaml, reference/ (given files)
//        + dataset.yaml with the provenance block (format version 2)
//
// Streaming: images are decoded, compared and written one at a time; the
// import holds a few frames (the pairer's queues, the previous and the best
// pair), the scans of the sweep window and the servo samples, never the
// bag. All or nothing: everything goes into `<out>.tmp.<pid>`, renamed into
// place at the end (MoveDatasetIntoPlace); on any error nothing is left.
//
// Times: a message's time is its header stamp (time_source "header") or the
// bag's receive time ("receive"; std_msgs/Float64 has no header and always
// takes its receive time). The servo's times are moved onto the lidar's
// clock by subtracting servo.stamp_offset_s. Windows are seconds after the
// bags' start (the earliest receive time of any message), as `mmcal
// bag-info` prints them.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "datasets/dataset_io.h"
#include "pipeline/bag_frames.h"
#include "pipeline/bag_info.h"
#include "pipeline/bag_sweep.h"

namespace mmcal {

// [start_s, end_s], seconds after the bags' start; the default holds all.
struct TimeWindow {
  double start_s = -std::numeric_limits<double>::infinity();
  double end_s = std::numeric_limits<double>::infinity();
  bool Contains(double t_s) const { return t_s >= start_s && t_s <= end_s; }
  bool given() const { return std::isfinite(start_s) || std::isfinite(end_s); }
};

// How the servo's messages become angles beta (rad) of the sweep.
struct ServoConversion {
  // sensor_msgs/JointState: the joint's name in `name` ("" when the message
  // holds one joint); dynamixel_msgs/JointState: checked against its name
  // when given.
  std::string joint;
  double sign = 1.0;           // +1 or -1: beta = sign * (value - zero)
  double zero = 0.0;           // the value at beta = 0, in `units`
  std::string units = "rad";   // "rad", "deg" or "counts"
  int counts_per_turn = 4096;  // encoder counts a turn (units "counts" and
                               // the sweep's counts)
  // How far the servo's stamps are ahead of the lidar's for one instant:
  // the import takes a servo sample stamped t at t - stamp_offset_s.
  double stamp_offset_s = 0.0;
  // auto, stop_and_go or continuous (SweepMode, pipeline/bag_sweep.h).
  std::string sweep_mode = "auto";
  double max_gap_s = 0.1;              // SweepAssemblyOptions::max_gap_s
  double stop_tolerance_counts = 0.5;  // a stop: samples within this spread
  double min_coverage = 0.95;          // SweepAssemblyOptions::min_coverage

  // beta in rad of a reading in `units`.
  double BetaRad(double value) const;
  bool Check(std::string* why) const;
};

// What is free in an import (the YAML file's keys, docs/bags.md).
struct BagImportConfig {
  // role -> topic; a role not given takes DefaultRoleTopics' choice.
  std::map<TopicRole, std::string> topics;
  ServoConversion servo;
  std::string time_source = "header";  // "header" or "receive"
  TimeWindow boards, scene, sweep;     // where each phase of the capture is
  // The scene pair nearest this time (seconds after the bags' start);
  // otherwise the stillest pair of the scene window.
  std::optional<double> scene_time_s;
  // Left and right frames further apart than this are not a pair.
  double pair_tolerance_s = 0.005;
  StillOptions still;
  int max_board_pairs = 1000;  // more still poses than this: InputError
  bool Check(std::string* why) const;
};

// Reads the import YAML `path` into *config: each key given replaces the
// field; unknown keys, wrong types and values out of range are InputErrors
// naming the file and the key.
void LoadBagImportConfig(const std::string& path, BagImportConfig* config);

struct BagImportOptions {
  std::vector<std::string> bags;  // ROS 1 bags, MCAPs, rosbag2 directories
  std::string out_dir;            // the dataset directory to write
  // The board target (docs/targets.md): required when board pairs are
  // imported; copied to target.yaml.
  std::string target_file;
  // The tape-measured ball distances (ball_distances.yaml's format):
  // required, copied.
  std::string ball_distances_file;
  // Optional: a reference cloud (reference/reference.ply's format), copied.
  std::string reference_cloud_file;
  BagImportConfig config;
  // Progress lines ("[2/4] messages: ..."); null: quiet.
  std::function<void(const std::string&)> progress;
  bool Check(std::string* why) const;
};

struct BagImportSummary {
  // false: nothing was imported (no still board pose in the board window,
  // no scene pair); `message` says why and nothing is written.
  bool usable = true;
  std::string message;
  int board_pairs = 0;
  int sweep_scans = 0;
  double scene_time_s = 0.0;     // after the bags' start
  DatasetProvenance provenance;  // as written in dataset.yaml
  uint64_t bag_bytes = 0;        // of every bag read
  double seconds = 0.0;          // wall time of the whole import
  double MegabytesPerSecond() const {
    return seconds > 0 ? bag_bytes / 1e6 / seconds : 0.0;
  }
};

// Imports (above). Throws InputError for a bag that cannot be read (the
// file, the record and its offset), a role without its topic, a topic of the
// wrong type, images of another size than the first, scans of another beam
// geometry than the first, servo samples covering too little of the sweep,
// an unreadable target, tape or reference file, and an output that may not
// be replaced; nothing is written then. CHECK-fails on options that fail
// Check.
BagImportSummary ImportBags(const BagImportOptions& options);

}  // namespace mmcal
