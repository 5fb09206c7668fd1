// mmcal export-bag: a dataset written as a ROS bag with the real rig's
// topics and message types (pipeline/bag_export.h; docs/bags.md,
// "Exporting a dataset as a bag").
#include <cstdio>
#include <string>

#include "pipeline/bag_export.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunExportBag(int argc, char** argv) {
  BagExportOptions o;
  std::string format = "ros1", compression = "none", mcap_messages = "cdr";
  bool progress = true;
  FlagSet flags(
      "export-bag", "--dataset DIR --out FILE --format ros1|mcap|sqlite",
      "Writes a dataset (a synthetic one from `mmcal simulate`) as a ROS bag "
      "with the\n"
      "rig's topics: /scan (sensor_msgs/LaserScan, the sweep's own beam "
      "geometry),\n"
      "/tilt_controller/state (dynamixel_msgs/JointState) in ROS 1 messages "
      "or\n"
      "/dynamixel_workbench/joint_states (sensor_msgs/JointState) in CDR, at "
      "--servo_rate_hz,\n"
      "/mynteye/{left,right}/image_mono (mono8: each board pose moving in, "
      "then held\n"
      "still), /mynteye/{left,right}/image_color (bgr8: the scene) and "
      "camera_info\n"
      "(from truth.yaml), a board phase, then the scene, then the sweep "
      "(stop-and-go\n"
      "or continuous, as the dataset's). --format sqlite writes a rosbag2 "
      "directory\n"
      "(Humble's layout; --out must not exist). `mmcal import` reads it back "
      "(docs/bags.md).");
  flags.Add("dataset", &o.dataset_dir, "dataset directory");
  flags.Add("out", &o.out_path,
            "the bag: a .bag or .mcap file, or for sqlite a new directory");
  flags.Add("format", &format, "ros1, mcap or sqlite (rosbag2)");
  flags.Add("compression", &compression,
            "ros1: none, bz2 or lz4; mcap: none, zstd or lz4; sqlite: none");
  flags.Add("mcap_messages", &mcap_messages,
            "mcap only: cdr (profile ros2) or ros1 (profile ros1)");
  flags.Add("start_time_s", &o.start_time_s,
            "the board phase's start, seconds since the epoch",
            FlagRange::Between(0, 4e9));
  flags.Add("camera_rate_hz", &o.camera_rate_hz, "camera frames a second",
            FlagRange::Positive(1000));
  flags.Add("move_frames", &o.move_frames,
            "frames of each board pose moving into place",
            FlagRange::Between(0, 100));
  flags.Add("hold_frames", &o.hold_frames,
            "frames each board pose is then held still",
            FlagRange::Between(1, 1000));
  flags.Add("scene_frames", &o.scene_frames, "still frames of the scene",
            FlagRange::Between(1, 1000));
  flags.Add("servo_rate_hz", &o.servo_rate_hz, "servo samples a second",
            FlagRange::Between(50, 10000));
  flags.Add("servo_phase_s", &o.servo_phase_s,
            "the first servo sample's delay, seconds: the samples do not "
            "fall on the scans' times (in [0, 1 / servo_rate_hz))",
            FlagRange::Between(0, 0.02));
  flags.Add("servo_jitter_s", &o.servo_jitter_s,
            "each servo sample's time moves by up to this, seconds (a "
            "driver's timer; below half the sample period)",
            FlagRange::Between(0, 0.01));
  flags.Add("seed", &o.seed, "seed of the servo's timing jitter");
  flags.Add("servo_quantise", &o.servo_quantise,
            "round the servo's readings to encoder counts, as the MX-28T "
            "reports them");
  flags.Add("servo_stamp_offset_s", &o.servo_stamp_offset_s,
            "seconds the servo's stamps are ahead of the lidar's (a clock "
            "offset to simulate; `mmcal import --servo_stamp_offset_s` undoes "
            "it)",
            FlagRange::Between(-10, 10));
  flags.Add("servo_message", &o.servo_message,
            "auto (dynamixel for ROS 1 messages, joint_state for CDR), "
            "dynamixel or joint_state");
  flags.Add("progress", &progress, "print one line per phase on stderr");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (o.dataset_dir.empty() || o.out_path.empty()) {
    std::fprintf(stderr,
                 "mmcal export-bag: --dataset and --out are required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  if (format == "ros1") {
    o.bag.format = BagFormat::kRos1;
  } else if (format == "mcap") {
    o.bag.format = BagFormat::kMcap;
    if (compression == "none") compression = "";
  } else if (format == "sqlite") {
    o.bag.format = BagFormat::kRosbag2Sqlite;
    if (compression == "none") compression = "";
  } else {
    std::fprintf(stderr,
                 "mmcal export-bag: flag --format: expected ros1, mcap or "
                 "sqlite, got '%s'\n",
                 format.c_str());
    return 2;
  }
  o.bag.compression = compression;
  if (mcap_messages != "cdr" && mcap_messages != "ros1") {
    std::fprintf(stderr,
                 "mmcal export-bag: flag --mcap_messages: expected cdr or "
                 "ros1, got '%s'\n",
                 mcap_messages.c_str());
    return 2;
  }
  o.bag.mcap_serialization =
      mcap_messages == "cdr" ? Serialization::kCdr : Serialization::kRos1;
  if (progress) {
    o.progress = [](const std::string& line) {
      std::fprintf(stderr, "%s\n", line.c_str());
    };
  }
  std::string why;
  if (!o.Check(&why)) {
    std::fprintf(stderr, "mmcal export-bag: %s\n", why.c_str());
    return 2;
  }
  const BagExportSummary s = ExportDatasetAsBag(o);
  std::printf(
      "wrote %s: %.1f MB, %lld messages in %.1f s\n", o.out_path.c_str(),
      s.bytes / 1e6,
      [&] {
        long long n = 0;
        for (const auto& [topic, count] : s.messages) n += count;
        return n;
      }(),
      s.seconds);
  return 0;
}

}  // namespace mmcal
