// Reading and writing ROS bags, whichever container holds them
// (docs/bags.md): ROS 1 bags (format 2.0; chunks uncompressed, bz2 or lz4),
// MCAP (chunks uncompressed, zstd or lz4; ROS 1 or CDR messages) and
// rosbag2's sqlite3 storage (a directory with metadata.yaml and NAME_0.db3,
// or a bare .db3). One neutral interface: the topics with their type,
// encoding, count and first and last receive time, and a streaming pass over
// the messages that holds one chunk at a time, never the whole file.
//
// Bad input (a truncated file, a corrupt or unknown compression, a length
// that runs past its record) throws InputError naming the file, the record
// and its offset (or the topic), and what was expected and what was found.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "calib/bag/byte_io.h"
#include "calib/bag/message_types.h"

namespace mmcal {

enum class BagFormat { kRos1, kMcap, kRosbag2Sqlite };

// "ros1", "mcap", "rosbag2-sqlite3".
const char* BagFormatName(BagFormat format);

struct TopicInfo {
  std::string name;
  // As the bag names it: "sensor_msgs/LaserScan" (ROS 1) or
  // "sensor_msgs/msg/LaserScan" (ROS 2).
  std::string type;
  std::string encoding;  // "ros1" or "cdr"
  uint64_t message_count = 0;
  // Receive (log) times of the earliest and latest message; 0 without any.
  int64_t first_stamp_ns = 0;
  int64_t last_stamp_ns = 0;
  std::string md5sum;      // ROS 1 connection header's; "" elsewhere
  std::string definition;  // the message definition stored; "" if none
};

// One message: its topic, receive (log) time and serialized bytes. The bytes
// are valid only during the call.
using MessageCallback = std::function<void(
    const std::string& topic, int64_t receive_time_ns, ByteSpan data)>;

class BagReader {
 public:
  virtual ~BagReader() = default;
  virtual BagFormat format() const = 0;
  // The file or directory opened.
  virtual const std::string& path() const = 0;
  // Every topic, sorted by name, with the counts and times over the whole
  // bag. Reads the file through (a ROS 1 bag and an MCAP decompress every
  // chunk; a database answers from its tables).
  virtual std::vector<TopicInfo> Topics() = 0;
  // Calls `callback` for each message on one of `topics` (all when empty),
  // in the order the bag stores them (ROS 1, MCAP: the file's order;
  // rosbag2: by timestamp). Messages before a defect in the file are
  // delivered before the InputError that reports it is thrown.
  virtual void ForEachMessage(const std::vector<std::string>& topics,
                              const MessageCallback& callback) = 0;
};

// Which container `path` is: a directory is rosbag2 (metadata.yaml names its
// storage, sqlite3 or mcap); a file is told by its first bytes ("#ROSBAG
// V2.0", MCAP's magic, "SQLite format 3"). Throws InputError naming what was
// found otherwise.
BagFormat DetectBagFormat(const std::string& path);

// Opens `path` (DetectBagFormat). A rosbag2 directory of several files reads
// as one bag.
std::unique_ptr<BagReader> OpenBag(const std::string& path);

// A topic as a writer stores it.
struct TopicSpec {
  std::string name;
  std::string type;        // in the bag's convention (ROS 1 or ROS 2 name)
  std::string md5sum;      // ROS 1 only; "*" when unknown
  std::string definition;  // the .msg text with its dependencies
};

// A known type's spec (message_types.h) for a bag of `serialization`: the
// ROS 1 or ROS 2 name, md5sum and definition. CHECKs that `type` is known
// (either spelling) and has a form in that serialization.
TopicSpec KnownTopicSpec(const std::string& topic, const std::string& type,
                         Serialization serialization);

struct BagWriteOptions {
  BagFormat format = BagFormat::kRos1;
  // ROS 1: "none", "bz2" or "lz4"; MCAP: "" (none), "zstd" or "lz4";
  // rosbag2 sqlite3: "" only.
  std::string compression = "none";
  // MCAP only: ROS 1 messages (profile ros1) or CDR (profile ros2). A ROS 1
  // bag is always ros1 and a rosbag2 database always cdr.
  Serialization mcap_serialization = Serialization::kCdr;
  // A chunk is closed once its uncompressed records pass this size.
  uint64_t chunk_bytes = 768 * 1024;

  // The serialization the bag's messages must have.
  Serialization MessageSerialization() const;
  // False (and why) for a compression the format does not have, or a chunk
  // size of 0 or over kMaxChunkBytes / 2.
  bool Check(std::string* why) const;
};

class BagWriter {
 public:
  // Without Close, removes what it wrote: no bag is left at the path.
  virtual ~BagWriter() = default;
  // Declares a topic before its first message; each name once.
  virtual void AddTopic(const TopicSpec& spec) = 0;
  // Appends one message (already serialized as the bag expects). Throws
  // InputError for a time the container cannot hold (ROS 1: before 1970 or
  // after 2106; MCAP, rosbag2: before 1970).
  virtual void Write(const std::string& topic, int64_t receive_time_ns,
                     ByteSpan data) = 0;
  // Writes the indexes and moves the bag into place (written beside it, then
  // renamed). A ROS 1 bag or an MCAP lists only topics with messages.
  virtual void Close() = 0;
};

// Starts a bag at `path` (a file; for rosbag2 sqlite3 a directory that must
// not exist yet, holding metadata.yaml and <dir name>_0.db3). Throws
// InputError when the options fail Check or the path cannot be written.
std::unique_ptr<BagWriter> CreateBag(const std::string& path,
                                     const BagWriteOptions& options);

}  // namespace mmcal
