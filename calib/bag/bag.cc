#include "calib/bag/bag.h"

#include <zstd.h>

#include <algorithm>
#include <filesystem>
#include <limits>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/bag/bag_file.h"
#include "calib/bag/bag_formats.h"
#include "calib/core/input_error.h"
#include "calib/core/input_file.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// A rosbag2 directory as metadata.yaml (or, without one, its files) gives it.
struct Rosbag2Layout {
  BagFormat storage = BagFormat::kRosbag2Sqlite;
  std::vector<std::string> files;
  bool zstd_messages = false;  // compression_mode MESSAGE
};

std::string YamlString(const YAML::Node& node, const char* key,
                       const std::string& file) {
  const YAML::Node v = node[key];
  if (!v || !v.IsScalar()) {
    throw InputError(file, std::string("rosbag2_bagfile_information.") + key,
                     "a string", v ? "another kind of node" : "none");
  }
  return v.Scalar();
}

// The files of a rosbag2 directory, from metadata.yaml's storage_identifier,
// relative_file_paths and compression.
Rosbag2Layout ReadMetadata(const std::string& dir, const std::string& file) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(file);
  } catch (const YAML::Exception& e) {
    throw InputError(file, "metadata", "rosbag2's metadata.yaml", e.what());
  }
  const YAML::Node info = root["rosbag2_bagfile_information"];
  if (!info || !info.IsMap()) {
    throw InputError(file, "rosbag2_bagfile_information", "a map", "none");
  }
  Rosbag2Layout layout;
  const std::string storage = YamlString(info, "storage_identifier", file);
  if (storage == "mcap") {
    layout.storage = BagFormat::kMcap;
  } else if (storage != "sqlite3") {
    throw InputError(file, "rosbag2_bagfile_information.storage_identifier",
                     "sqlite3 or mcap", storage);
  }
  const std::string format = info["compression_format"]
                                 ? YamlString(info, "compression_format", file)
                                 : "";
  const std::string mode = info["compression_mode"]
                               ? YamlString(info, "compression_mode", file)
                               : "";
  if (!format.empty() && (format != "zstd" || mode != "MESSAGE")) {
    throw InputError(file, "rosbag2_bagfile_information.compression_mode",
                     "no compression or zstd per MESSAGE (decompress a "
                     "FILE-compressed bag with 'ros2 bag decompress' first)",
                     format + " " + mode);
  }
  layout.zstd_messages = !format.empty();
  const YAML::Node paths = info["relative_file_paths"];
  if (!paths || !paths.IsSequence() || paths.size() == 0) {
    throw InputError(file, "rosbag2_bagfile_information.relative_file_paths",
                     "a list of files", "none");
  }
  for (const YAML::Node& p : paths) {
    if (!p.IsScalar()) {
      throw InputError(file, "relative_file_paths", "file names",
                       "another kind of node");
    }
    // Early rosbag2 wrote the paths with the directory in front.
    std::string path = dir + "/" + p.Scalar();
    if (!InputFileProblem(path).empty()) {
      path = dir + "/" + fs::path(p.Scalar()).filename().string();
    }
    const std::string problem = InputFileProblem(path);
    if (!problem.empty()) {
      throw InputError(file, "relative_file_paths",
                       "files of the bag in " + dir,
                       p.Scalar() + ": " + problem);
    }
    layout.files.push_back(path);
  }
  return layout;
}

// Without metadata.yaml: the directory's .db3 files, or else its .mcap ones.
Rosbag2Layout ListDirectory(const std::string& dir) {
  Rosbag2Layout layout;
  std::vector<std::string> db3, mcap;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    const std::string ext = e.path().extension().string();
    if (ext == ".db3") db3.push_back(e.path().string());
    if (ext == ".mcap") mcap.push_back(e.path().string());
  }
  if (ec) throw InputError(dir + ": cannot open bag: " + ec.message());
  if (db3.empty() && mcap.empty()) {
    throw InputError(dir, "metadata.yaml",
                     "a rosbag2 directory (metadata.yaml, .db3 or .mcap files)",
                     "none of them");
  }
  layout.storage = db3.empty() ? BagFormat::kMcap : BagFormat::kRosbag2Sqlite;
  layout.files = db3.empty() ? mcap : db3;
  std::sort(layout.files.begin(), layout.files.end());
  return layout;
}

Rosbag2Layout DirectoryLayout(const std::string& dir) {
  const std::string metadata = dir + "/metadata.yaml";
  if (InputFileProblem(metadata).empty()) return ReadMetadata(dir, metadata);
  return ListDirectory(dir);
}

// The bytes of a rosbag2 message compressed on its own (a zstd frame that
// gives its size).
std::string DecompressMessage(ByteSpan data, const std::string& where) {
  const unsigned long long size =
      ZSTD_getFrameContentSize(data.data, data.size);
  if (size == ZSTD_CONTENTSIZE_ERROR || size == ZSTD_CONTENTSIZE_UNKNOWN) {
    throw InputError(
        where, "zstd data", "a zstd frame that gives its size",
        size == ZSTD_CONTENTSIZE_ERROR ? "no zstd frame" : "no size");
  }
  return Decompress(Codec::kZstd, data, size, where);
}

// A rosbag2 directory: its files read one after the other.
class DirectoryReader : public BagReader {
 public:
  explicit DirectoryReader(const std::string& dir) : dir_(dir) {
    layout_ = DirectoryLayout(dir);
    for (const std::string& f : layout_.files) {
      readers_.push_back(
          layout_.storage == BagFormat::kMcap ? OpenMcap(f) : OpenRosbag2Db(f));
    }
  }

  BagFormat format() const override { return layout_.storage; }
  const std::string& path() const override { return dir_; }

  std::vector<TopicInfo> Topics() override {
    std::map<std::string, TopicInfo> merged;
    for (const auto& reader : readers_) {
      for (const TopicInfo& t : reader->Topics()) {
        auto [it, added] = merged.emplace(t.name, t);
        if (added || t.message_count == 0) continue;
        TopicInfo& m = it->second;
        if (m.message_count == 0) {
          m.first_stamp_ns = t.first_stamp_ns;
          m.last_stamp_ns = t.last_stamp_ns;
        }
        m.first_stamp_ns = std::min(m.first_stamp_ns, t.first_stamp_ns);
        m.last_stamp_ns = std::max(m.last_stamp_ns, t.last_stamp_ns);
        m.message_count += t.message_count;
      }
    }
    std::vector<TopicInfo> out;
    for (auto& [name, t] : merged) out.push_back(t);
    return out;
  }

  void ForEachMessage(const std::vector<std::string>& topics,
                      const MessageCallback& callback) override {
    for (const auto& reader : readers_) {
      if (!layout_.zstd_messages) {
        reader->ForEachMessage(topics, callback);
        continue;
      }
      reader->ForEachMessage(
          topics, [&](const std::string& topic, int64_t t, ByteSpan data) {
            const std::string bytes = DecompressMessage(
                data, reader->path() + ": topic '" + topic + "'");
            callback(topic, t, ByteSpan(bytes));
          });
    }
  }

 private:
  std::string dir_;
  Rosbag2Layout layout_;
  std::vector<std::unique_ptr<BagReader>> readers_;
};

}  // namespace

const char kRos2OfferedQos[] =
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n"
    "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: "
    "4294967295\n"
    "  avoid_ros_namespace_conventions: false";

const char* BagFormatName(BagFormat format) {
  switch (format) {
    case BagFormat::kRos1:
      return "ros1";
    case BagFormat::kMcap:
      return "mcap";
    case BagFormat::kRosbag2Sqlite:
      return "rosbag2-sqlite3";
  }
  return "?";
}

void TopicTally::Declare(const TopicInfo& info) {
  topics_.emplace(info.name, info);
}

bool TopicTally::Has(const std::string& name) const {
  return topics_.count(name) > 0;
}

void TopicTally::Count(const std::string& name, int64_t time_ns) {
  TopicInfo& t = topics_.at(name);
  if (t.message_count == 0) t.first_stamp_ns = t.last_stamp_ns = time_ns;
  t.first_stamp_ns = std::min(t.first_stamp_ns, time_ns);
  t.last_stamp_ns = std::max(t.last_stamp_ns, time_ns);
  ++t.message_count;
}

std::vector<TopicInfo> TopicTally::Sorted() const {
  std::vector<TopicInfo> out;
  for (const auto& [name, info] : topics_) out.push_back(info);
  return out;
}

bool TopicWanted(const std::vector<std::string>& filter,
                 const std::string& topic) {
  return filter.empty() ||
         std::find(filter.begin(), filter.end(), topic) != filter.end();
}

int64_t TimeNs(uint64_t t, const std::string& where, const char* field) {
  if (t > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
    throw InputError(where, field, "a time below 2^63 ns", std::to_string(t));
  }
  return static_cast<int64_t>(t);
}

BagFormat DetectBagFormat(const std::string& path) {
  if (IsDirectoryNoThrow(path)) return DirectoryLayout(path).storage;
  InputFile file(path);
  std::string head;
  file.ReadAt(0, std::min<uint64_t>(file.size(), 16), &head, "magic");
  if (head.rfind("#ROSBAG V2.0\n", 0) == 0) return BagFormat::kRos1;
  if (head.rfind("#ROSBAG V", 0) == 0) {
    throw InputError(path, "magic", "ROS bag format 2.0 (\"#ROSBAG V2.0\")",
                     "\"" + head.substr(0, 12) +
                         "\" (migrate it with "
                         "'rosbag reindex' / 'rosbag fix' first)");
  }
  if (head.rfind("\x89MCAP0\r\n", 0) == 0) return BagFormat::kMcap;
  if (head.size() == 16 && head == std::string("SQLite format 3\0", 16)) {
    return BagFormat::kRosbag2Sqlite;
  }
  throw InputError(path, "magic",
                   "a ROS 1 bag, an MCAP file, a rosbag2 .db3 or a rosbag2 "
                   "directory",
                   file.size() == 0 ? "an empty file" : "other bytes");
}

std::unique_ptr<BagReader> OpenBag(const std::string& path) {
  if (IsDirectoryNoThrow(path)) {
    return std::make_unique<DirectoryReader>(path);
  }
  switch (DetectBagFormat(path)) {
    case BagFormat::kRos1:
      return OpenRos1Bag(path);
    case BagFormat::kMcap:
      return OpenMcap(path);
    case BagFormat::kRosbag2Sqlite:
      return OpenRosbag2Db(path);
  }
  LOG(FATAL) << "unreachable";
}

TopicSpec KnownTopicSpec(const std::string& topic, const std::string& type,
                         Serialization serialization) {
  const MessageTypeInfo* info = FindMessageType(type);
  CHECK(info != nullptr) << "unknown message type " << type;
  TopicSpec spec;
  spec.name = topic;
  spec.type = TypeNameFor(*info, serialization);
  CHECK(!spec.type.empty())
      << type << " has no " << SerializationName(serialization) << " form";
  if (serialization == Serialization::kRos1) {
    spec.md5sum = info->ros1_md5sum;
    spec.definition = info->ros1_definition;
  } else {
    spec.definition = info->ros2_definition;
  }
  return spec;
}

Serialization BagWriteOptions::MessageSerialization() const {
  switch (format) {
    case BagFormat::kRos1:
      return Serialization::kRos1;
    case BagFormat::kMcap:
      return mcap_serialization;
    case BagFormat::kRosbag2Sqlite:
      return Serialization::kCdr;
  }
  return Serialization::kRos1;
}

bool BagWriteOptions::Check(std::string* why) const {
  Codec codec;
  const bool known =
      format == BagFormat::kRos1   ? Ros1CodecNamed(compression, &codec)
      : format == BagFormat::kMcap ? McapCodecNamed(compression, &codec)
                                   : compression.empty();
  if (!known) {
    *why = std::string("compression '") + compression + "' for a " +
           BagFormatName(format) + " bag: expected " +
           (format == BagFormat::kRos1   ? "none, bz2 or lz4"
            : format == BagFormat::kMcap ? "\"\", zstd or lz4"
                                         : "\"\"");
    return false;
  }
  if (chunk_bytes == 0 || chunk_bytes > kMaxChunkBytes / 2) {
    *why = "chunk_bytes " + std::to_string(chunk_bytes) + ": expected 1 to " +
           std::to_string(kMaxChunkBytes / 2);
    return false;
  }
  return true;
}

std::unique_ptr<BagWriter> CreateBag(const std::string& path,
                                     const BagWriteOptions& options) {
  std::string why;
  if (!options.Check(&why)) {
    throw InputError(path + ": cannot write bag: " + why);
  }
  switch (options.format) {
    case BagFormat::kRos1:
      return CreateRos1Bag(path, options);
    case BagFormat::kMcap:
      return CreateMcap(path, options);
    case BagFormat::kRosbag2Sqlite:
      return CreateRosbag2Sqlite(path, options);
  }
  LOG(FATAL) << "unreachable";
}

}  // namespace mmcal
