// The containers behind calib/bag/bag.h (internal to calib/bag/): one reader
// and one writer per format, and what they share.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "calib/bag/bag.h"
#include "calib/bag/compression.h"

namespace mmcal {

// ROS 1 bag format 2.0 (ros1_bag.cc).
std::unique_ptr<BagReader> OpenRos1Bag(const std::string& path);
std::unique_ptr<BagWriter> CreateRos1Bag(const std::string& path,
                                         const BagWriteOptions& options);

// MCAP (mcap_bag.cc).
std::unique_ptr<BagReader> OpenMcap(const std::string& path);
std::unique_ptr<BagWriter> CreateMcap(const std::string& path,
                                      const BagWriteOptions& options);

// One rosbag2 sqlite3 database file (sqlite_bag.cc).
std::unique_ptr<BagReader> OpenRosbag2Db(const std::string& path);
// A rosbag2 directory: metadata.yaml and <name>_0.db3.
std::unique_ptr<BagWriter> CreateRosbag2Sqlite(const std::string& dir,
                                               const BagWriteOptions& options);

// The topics of a bag, filled while its messages are counted.
class TopicTally {
 public:
  // Declares a topic (a second declaration of the same name is ignored).
  void Declare(const TopicInfo& info);
  bool Has(const std::string& name) const;
  // Counts one message at `time_ns` on a declared topic.
  void Count(const std::string& name, int64_t time_ns);
  // The declared topics, sorted by name.
  std::vector<TopicInfo> Sorted() const;

 private:
  std::map<std::string, TopicInfo> topics_;
};

// True when `topic` passes the filter (an empty filter passes everything).
bool TopicWanted(const std::vector<std::string>& filter,
                 const std::string& topic);

// The chunk compression named `name` in a ROS 1 bag ("none", "bz2", "lz4")
// or an MCAP ("", "zstd", "lz4"); false when the format has no such one.
bool Ros1CodecNamed(const std::string& name, Codec* codec);
bool McapCodecNamed(const std::string& name, Codec* codec);

// The QoS that rosbag2 (Humble) records for a reliable, volatile publisher
// (a topic's offered_qos_profiles; MCAP's ros2 profile requires it).
extern const char kRos2OfferedQos[];

// Nanoseconds from a uint64 time field; InputError(where, field) when it
// does not fit an int64.
int64_t TimeNs(uint64_t t, const std::string& where, const char* field);

}  // namespace mmcal
