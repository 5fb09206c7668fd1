// `mmcal export-bag`: a dataset (datasets/dataset_io.h; a synthetic one
// from `mmcal simulate`) written as a ROS bag with the real rig's topics and
// message types (docs/bags.md, "Exporting a dataset as a bag"), the input
// of the round trip simulate -> bag -> import -> calibrate:
//
//   /scan                        sensor_msgs/LaserScan: the sweep's scans,
//                                its own beam geometry; error code 0 as NaN
//                                (urg_node), the other codes as their 1-19 mm
//   /tilt_controller/state       dynamixel_msgs/JointState (ROS 1 messages)
//   /dynamixel_workbench/joint_states   sensor_msgs/JointState (CDR), joint
//                                "tilt_joint"; at servo_rate_hz (>= 50 Hz)
//   /mynteye/{left,right}/image_mono    sensor_msgs/Image mono8: the board
//                                phase, each pose moving in (move_frames,
//                                the image slid sideways) then held still
//                                (hold_frames)
//   /mynteye/{left,right}/image_color   sensor_msgs/Image bgr8: the scene
//                                pair, scene_frames still frames
//   /mynteye/{left,right}/camera_info   sensor_msgs/CameraInfo with each
//                                image, from truth.yaml's cameras (when the
//                                dataset has a truth)
//
// Timeline (seconds after start_time_s): the board phase from 0 at
// camera_rate_hz, 1 s later the scene, 1 s later the sweep with the scans at
// their own timestamps. The servo's motion is rebuilt from the sweep: at a
// stop it holds the stop's angle, between stops it moves in the first half
// of the gap and settles; over a run of moving scans (a continuous sweep)
// it turns at the rate of the least-squares line through the scans' angles
// at their first and last beams (beam i at timestamp + i * scan_time *
// angle_increment / 2 pi), beyond the sweep's ends too. The samples come
// at servo_rate_hz with their own phase (servo_phase_s) and a timer's
// jitter (servo_jitter_s, seeded); each is rounded to the encoder's counts
// (servo_quantise), as the MX-28T reports it, and stamped at its time
// plus servo_stamp_offset_s (a clock offset to simulate).
// Receive times are the stamps plus a small latency a topic.
//
// Streaming: each image is read, encoded and written on its own; the
// writer holds one chunk (calib/bag/bag.h).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>

#include "calib/bag/bag.h"

namespace mmcal {

struct BagExportOptions {
  std::string dataset_dir;  // the dataset to export (required)
  std::string out_path;     // the bag: a file, or a directory for rosbag2
  BagWriteOptions bag;      // format, compression, MCAP serialization
  double start_time_s = 1700000000.0;  // the board phase's start, epoch s
  double camera_rate_hz = 10.0;        // frames a second of each camera
  int move_frames = 1;          // frames of a board pose moving into place
  int hold_frames = 3;          // frames it is then held still
  int scene_frames = 3;         // still frames of the scene
  double servo_rate_hz = 50.0;  // joint samples a second, >= 50
  // The servo samples' phase: the first is this long after the servo's
  // record starts (0.5 s before the first scan), so that the samples do not
  // fall on the scans' beam times as they would on a shared 10 ms grid (the
  // servo and the lidar run on their own clocks); in [0, 1 / servo_rate_hz).
  double servo_phase_s = 0.0073;
  // Each sample's time moves by a uniform draw in +-servo_jitter_s (a
  // driver's timer; the stamp is the moved time), from a generator seeded
  // by `seed`; below half the sample period.
  double servo_jitter_s = 0.002;
  uint64_t seed = 1;
  // Round each reading to the encoder's counts (the MX-28T reports whole
  // counts); false: the trajectory's angle as it is.
  bool servo_quantise = true;
  // Seconds the servo's stamps are ahead of the lidar's (its clock's
  // offset); `mmcal import` undoes it with servo.stamp_offset_s.
  double servo_stamp_offset_s = 0.0;
  // "auto" (dynamixel_msgs/JointState for ROS 1 messages, sensor_msgs/
  // JointState for CDR), "dynamixel" or "joint_state".
  std::string servo_message = "auto";
  // One line per phase; null: quiet.
  std::function<void(const std::string&)> progress;
  bool Check(std::string* why) const;
};

struct BagExportSummary {
  std::map<std::string, int64_t> messages;  // per topic
  uint64_t bytes = 0;                       // of the bag written
  double seconds = 0.0;
  double sweep_start_s = 0.0;  // the sweep phase, after start_time_s
};

// Writes the bag (see above). Throws InputError for a dataset that cannot
// be read (ReadDatasetLayout, ReadSweep, an image) and for a bag that
// cannot be written (BagWriteOptions::Check, the path); nothing is left at
// out_path then. CHECK-fails on options that fail Check.
BagExportSummary ExportDatasetAsBag(const BagExportOptions& options);

}  // namespace mmcal
