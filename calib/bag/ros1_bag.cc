// ROS 1 bag format 2.0 (docs/bags.md, "ROS 1"). A bag is "#ROSBAG V2.0\n",
// then records: <uint32 header length><header><uint32 data length><data>,
// the header a list of <uint32 length>name=value fields, "op" giving the
// record's kind. The bag header record (op 3, padded to 4096 bytes) comes
// first; chunks (op 5) hold connection (op 7) and message data (op 2)
// records, uncompressed, bz2 or lz4 (roslz4 writes standard LZ4 frames:
// independent blocks, a content checksum, no content size); each chunk is
// followed by one index data record (op 4) per connection in it; the index
// section at index_pos holds the connection records again and one chunk info
// record (op 6) per chunk. The reader works from a linear scan of the
// records, not from the index, so that a bag cut short (a recorder killed)
// is read up to the cut and the cut is reported at its offset; top-level
// connection and message records (an unindexed bag's open uncompressed chunk)
// are read too.
#include <algorithm>
#include <cstring>
#include <map>
#include <utility>

#include <glog/logging.h>

#include "calib/bag/bag_file.h"
#include "calib/bag/bag_formats.h"
#include "calib/core/input_error.h"

namespace mmcal {
namespace {

constexpr char kRos1Magic[] = "#ROSBAG V2.0\n";
constexpr size_t kRos1MagicBytes = 13;
constexpr uint32_t kBagHeaderBytes = 4096;
// A record header (a connection's holds its full message definition).
constexpr uint64_t kMaxHeaderBytes = 16u << 20;
constexpr int64_t kRos1NsPerS = 1000000000;

enum Ros1Op : uint8_t {
  kRos1OpMessageData = 0x02,
  kRos1OpBagHeader = 0x03,
  kRos1OpIndexData = 0x04,
  kRos1OpChunk = 0x05,
  kRos1OpChunkInfo = 0x06,
  kRos1OpConnection = 0x07,
};

std::string Ros1OpName(uint8_t op) {
  switch (op) {
    case kRos1OpMessageData:
      return "message data";
    case kRos1OpBagHeader:
      return "bag header";
    case kRos1OpIndexData:
      return "index data";
    case kRos1OpChunk:
      return "chunk";
    case kRos1OpChunkInfo:
      return "chunk info";
    case kRos1OpConnection:
      return "connection";
  }
  return "op " + std::to_string(op);
}

using Fields = std::map<std::string, std::string>;

// A header: <uint32 length>name=value, repeated to the end of `bytes`.
Fields ParseFields(ByteSpan bytes, const std::string& where,
                   uint64_t base_offset) {
  ByteReader r(bytes, where, base_offset);
  Fields fields;
  while (!r.AtEnd()) {
    const uint32_t n = r.U32("header field length");
    const ByteSpan field = r.Bytes(n, "header field");
    const void* eq = std::memchr(field.data, '=', field.size);
    if (eq == nullptr) {
      r.Fail("header field", "name=value",
             std::to_string(n) + " bytes without '='");
    }
    const size_t name_bytes = static_cast<const uint8_t*>(eq) - field.data;
    fields[std::string(reinterpret_cast<const char*>(field.data), name_bytes)] =
        std::string(reinterpret_cast<const char*>(field.data) + name_bytes + 1,
                    field.size - name_bytes - 1);
  }
  return fields;
}

const std::string& RequireField(const Fields& fields, const char* name,
                                const std::string& where) {
  const auto it = fields.find(name);
  if (it == fields.end()) {
    throw InputError(where, name, "a header field '" + std::string(name) + "'",
                     "none");
  }
  return it->second;
}

// A binary field of `bytes` bytes.
const std::string& SizedField(const Fields& fields, const char* name,
                              size_t bytes, const std::string& where) {
  const std::string& v = RequireField(fields, name, where);
  if (v.size() != bytes) {
    throw InputError(where, name, std::to_string(bytes) + " bytes",
                     std::to_string(v.size()));
  }
  return v;
}

uint32_t U32Field(const Fields& fields, const char* name,
                  const std::string& where) {
  return LoadU32(reinterpret_cast<const uint8_t*>(
      SizedField(fields, name, 4, where).data()));
}

uint64_t U64Field(const Fields& fields, const char* name,
                  const std::string& where) {
  return LoadU64(reinterpret_cast<const uint8_t*>(
      SizedField(fields, name, 8, where).data()));
}

// ROS 1 time: uint32 seconds, then uint32 nanoseconds.
int64_t TimeField(const Fields& fields, const char* name,
                  const std::string& where) {
  const uint8_t* p = reinterpret_cast<const uint8_t*>(
      SizedField(fields, name, 8, where).data());
  return static_cast<int64_t>(LoadU32(p)) * kRos1NsPerS + LoadU32(p + 4);
}

uint8_t OpOf(const Fields& fields, const std::string& where) {
  return static_cast<uint8_t>(SizedField(fields, "op", 1, where)[0]);
}

struct Connection {
  std::string topic;
  std::string type;
  std::string md5sum;
  std::string definition;
};

class Ros1Reader : public BagReader {
 public:
  explicit Ros1Reader(const std::string& path) : file_(path) {
    std::string magic;
    if (file_.size() < kRos1MagicBytes) {
      throw InputError(path, "magic", "a ROS 1 bag (\"#ROSBAG V2.0\")",
                       "a file of " + std::to_string(file_.size()) + " bytes");
    }
    file_.ReadAt(0, kRos1MagicBytes, &magic, "magic");
    if (magic != kRos1Magic) {
      throw InputError(path, "magic", "\"#ROSBAG V2.0\" (a ROS 1 bag)",
                       "\"" + magic.substr(0, 12) + "\"");
    }
  }

  BagFormat format() const override { return BagFormat::kRos1; }
  const std::string& path() const override { return file_.path(); }

  std::vector<TopicInfo> Topics() override {
    TopicTally tally;
    Scan(
        {},
        [&](const Connection& c, int64_t t, ByteSpan) {
          tally.Count(c.topic, t);
        },
        &tally);
    return tally.Sorted();
  }

  void ForEachMessage(const std::vector<std::string>& topics,
                      const MessageCallback& callback) override {
    Scan(
        topics,
        [&](const Connection& c, int64_t t, ByteSpan data) {
          callback(c.topic, t, data);
        },
        nullptr);
  }

 private:
  using OnMessage = std::function<void(const Connection&, int64_t, ByteSpan)>;

  // A record's header read from the file; its data not yet.
  struct FileRecord {
    uint64_t offset = 0;
    Fields fields;
    uint8_t op = 0;
    uint64_t data_offset = 0;
    uint32_t data_bytes = 0;
    std::string where;
  };

  FileRecord ReadRecordHeader(uint64_t offset) const;
  void Scan(const std::vector<std::string>& topics, const OnMessage& on_message,
            TopicTally* tally);
  void ReadChunk(const FileRecord& rec, const std::vector<std::string>& topics,
                 const OnMessage& on_message, TopicTally* tally);
  void AddConnection(const Fields& header, ByteSpan data,
                     const std::string& where, uint64_t data_offset,
                     TopicTally* tally);
  void Message(const Fields& header, ByteSpan data, const std::string& where,
               const std::vector<std::string>& topics,
               const OnMessage& on_message);

  InputFile file_;
  std::map<uint32_t, Connection> connections_;
};

Ros1Reader::FileRecord Ros1Reader::ReadRecordHeader(uint64_t offset) const {
  FileRecord rec;
  rec.offset = offset;
  const std::string at =
      path() + ": record at offset " + std::to_string(offset);
  std::string bytes;
  file_.ReadAt(offset, 4, &bytes, "record at offset " + std::to_string(offset));
  const uint32_t header_bytes =
      LoadU32(reinterpret_cast<const uint8_t*>(bytes.data()));
  if (header_bytes > kMaxHeaderBytes) {
    throw InputError(at, "header length",
                     "at most " + std::to_string(kMaxHeaderBytes) + " bytes",
                     std::to_string(header_bytes));
  }
  file_.ReadAt(offset + 4, header_bytes, &bytes,
               "header of the record at offset " + std::to_string(offset));
  rec.fields = ParseFields(ByteSpan(bytes), at, offset + 4);
  rec.op = OpOf(rec.fields, at);
  rec.where = path() + ": " + Ros1OpName(rec.op) + " record at offset " +
              std::to_string(offset);
  file_.ReadAt(offset + 4 + header_bytes, 4, &bytes,
               "data length of the " + Ros1OpName(rec.op) +
                   " record at offset " + std::to_string(offset));
  rec.data_bytes = LoadU32(reinterpret_cast<const uint8_t*>(bytes.data()));
  rec.data_offset = offset + 8 + header_bytes;
  if (rec.data_bytes > file_.size() - rec.data_offset) {
    throw InputError(rec.where, "data length",
                     std::to_string(rec.data_bytes) + " bytes of data",
                     "the file ends " +
                         std::to_string(file_.size() - rec.data_offset) +
                         " bytes after the header (truncated?)");
  }
  return rec;
}

void Ros1Reader::Scan(const std::vector<std::string>& topics,
                      const OnMessage& on_message, TopicTally* tally) {
  connections_.clear();
  uint64_t offset = kRos1MagicBytes;
  bool saw_bag_header = false;
  std::string data;
  while (offset < file_.size()) {
    const FileRecord rec = ReadRecordHeader(offset);
    if (!saw_bag_header && rec.op != kRos1OpBagHeader) {
      throw InputError(rec.where, "op", "the bag header record (op 3) first",
                       Ros1OpName(rec.op));
    }
    switch (rec.op) {
      case kRos1OpBagHeader:
        U64Field(rec.fields, "index_pos", rec.where);
        if (rec.fields.count("encryptor") &&
            !rec.fields.at("encryptor").empty()) {
          throw InputError(rec.where, "encryptor", "an unencrypted bag",
                           rec.fields.at("encryptor"));
        }
        saw_bag_header = true;
        break;
      case kRos1OpChunk:
        ReadChunk(rec, topics, on_message, tally);
        break;
      case kRos1OpConnection:
      case kRos1OpMessageData:
        // Outside a chunk: the index section's connections, or an unindexed
        // bag's open uncompressed chunk.
        file_.ReadAt(rec.data_offset, rec.data_bytes, &data,
                     "data of the " + rec.where.substr(path().size() + 2));
        if (rec.op == kRos1OpConnection) {
          AddConnection(rec.fields, ByteSpan(data), rec.where, rec.data_offset,
                        tally);
        } else {
          Message(rec.fields, ByteSpan(data), rec.where, topics, on_message);
        }
        break;
      case kRos1OpIndexData:
      case kRos1OpChunkInfo:
        break;  // the index: not needed by a linear scan
      default:
        throw InputError(rec.where, "op",
                         "a record of ROS 1 bag format 2.0 (op 2 to 7)",
                         std::to_string(rec.op));
    }
    offset = rec.data_offset + rec.data_bytes;
  }
  if (!saw_bag_header) {
    throw InputError(path(), "bag header record", "a record after the magic",
                     "the file ends at 13");
  }
}

void Ros1Reader::ReadChunk(const FileRecord& rec,
                           const std::vector<std::string>& topics,
                           const OnMessage& on_message, TopicTally* tally) {
  const std::string& compression =
      RequireField(rec.fields, "compression", rec.where);
  Codec codec;
  if (!Ros1CodecNamed(compression, &codec)) {
    throw InputError(rec.where, "compression", "none, bz2 or lz4",
                     "'" + compression + "'");
  }
  const uint32_t size = U32Field(rec.fields, "size", rec.where);
  if (rec.data_bytes > kMaxChunkBytes || size > kMaxChunkBytes) {
    throw InputError(
        rec.where, "size",
        "a chunk of at most " + std::to_string(kMaxChunkBytes) + " bytes",
        std::to_string(std::max<uint64_t>(rec.data_bytes, size)));
  }
  std::string stored;
  file_.ReadAt(rec.data_offset, rec.data_bytes, &stored,
               "data of the " + rec.where.substr(path().size() + 2));
  const std::string records =
      Decompress(codec, ByteSpan(stored), size, rec.where);
  stored.clear();
  stored.shrink_to_fit();
  const std::string where = rec.where + ", uncompressed data";
  ByteReader r(ByteSpan(records), where);
  while (!r.AtEnd()) {
    const uint64_t at = r.position();
    const uint32_t header_bytes = r.U32("record header length");
    const ByteSpan header = r.Bytes(header_bytes, "record header");
    const std::string at_where =
        where + ", record at byte " + std::to_string(at);
    const Fields fields = ParseFields(header, at_where, at + 4);
    const uint8_t op = OpOf(fields, at_where);
    const std::string inner =
        where + ", " + Ros1OpName(op) + " record at byte " + std::to_string(at);
    const uint32_t data_bytes = r.U32("record data length");
    const ByteSpan data = r.Bytes(data_bytes, "record data");
    if (op == kRos1OpConnection) {
      AddConnection(fields, data, inner, 0, tally);
    } else if (op == kRos1OpMessageData) {
      Message(fields, data, inner, topics, on_message);
    } else {
      throw InputError(inner, "op",
                       "a connection (7) or message data (2) record in a chunk",
                       std::to_string(op));
    }
  }
}

void Ros1Reader::AddConnection(const Fields& header, ByteSpan data,
                               const std::string& where, uint64_t data_offset,
                               TopicTally* tally) {
  const uint32_t id = U32Field(header, "conn", where);
  Connection c;
  c.topic = RequireField(header, "topic", where);
  const Fields connection_header = ParseFields(data, where, data_offset);
  c.type = RequireField(connection_header, "type", where);
  c.md5sum = RequireField(connection_header, "md5sum", where);
  const auto def = connection_header.find("message_definition");
  if (def != connection_header.end()) c.definition = def->second;
  if (tally != nullptr) {
    TopicInfo info;
    info.name = c.topic;
    info.type = c.type;
    info.encoding = "ros1";
    info.md5sum = c.md5sum;
    info.definition = c.definition;
    tally->Declare(info);
  }
  connections_.emplace(id, std::move(c));
}

void Ros1Reader::Message(const Fields& header, ByteSpan data,
                         const std::string& where,
                         const std::vector<std::string>& topics,
                         const OnMessage& on_message) {
  const uint32_t id = U32Field(header, "conn", where);
  const int64_t t = TimeField(header, "time", where);
  const auto it = connections_.find(id);
  if (it == connections_.end()) {
    throw InputError(where, "conn",
                     "a connection declared by an earlier connection record",
                     "connection " + std::to_string(id));
  }
  if (TopicWanted(topics, it->second.topic)) on_message(it->second, t, data);
}

// Writing.

std::string U32Bytes(uint32_t v) {
  std::string s;
  ByteWriter(&s).U32(v);
  return s;
}

std::string U64Bytes(uint64_t v) {
  std::string s;
  ByteWriter(&s).U64(v);
  return s;
}

std::string TimeBytes(int64_t ns) {
  std::string s;
  ByteWriter w(&s);
  w.U32(static_cast<uint32_t>(ns / kRos1NsPerS));
  w.U32(static_cast<uint32_t>(ns % kRos1NsPerS));
  return s;
}

std::string HeaderBytes(const Fields& fields) {
  std::string s;
  ByteWriter w(&s);
  for (const auto& [name, value] : fields) {
    w.U32(static_cast<uint32_t>(name.size() + 1 + value.size()));
    w.Bytes(name + "=" + value);
  }
  return s;
}

std::string Record(const Fields& header, const std::string& data) {
  std::string s;
  ByteWriter w(&s);
  const std::string h = HeaderBytes(header);
  w.U32(static_cast<uint32_t>(h.size()));
  w.Bytes(h);
  CHECK_LE(data.size(), 0xffffffffu);
  w.U32(static_cast<uint32_t>(data.size()));
  w.Bytes(data);
  return s;
}

std::string OpBytes(uint8_t op) {
  return std::string(1, static_cast<char>(op));
}

// The bag header record, padded with spaces to rosbag's 4096 bytes.
std::string BagHeaderRecord(uint64_t index_pos, uint32_t connections,
                            uint32_t chunks) {
  const Fields fields = {{"op", OpBytes(kRos1OpBagHeader)},
                         {"index_pos", U64Bytes(index_pos)},
                         {"conn_count", U32Bytes(connections)},
                         {"chunk_count", U32Bytes(chunks)}};
  const size_t header = HeaderBytes(fields).size();
  return Record(fields, std::string(kBagHeaderBytes - header, ' '));
}

class Ros1Writer : public BagWriter {
 public:
  Ros1Writer(const std::string& path, const BagWriteOptions& options)
      : out_(path), path_(path), chunk_bytes_(options.chunk_bytes) {
    CHECK(Ros1CodecNamed(options.compression, &codec_));
    out_.Write(std::string(kRos1Magic, kRos1MagicBytes));
    out_.Write(BagHeaderRecord(0, 0, 0));
  }

  void AddTopic(const TopicSpec& spec) override {
    CHECK(!topics_.count(spec.name)) << "topic added twice: " << spec.name;
    Conn& c = topics_[spec.name];
    c.id = static_cast<uint32_t>(topics_.size() - 1);
    c.spec = spec;
  }

  void Write(const std::string& topic, int64_t receive_time_ns,
             ByteSpan data) override {
    const auto it = topics_.find(topic);
    CHECK(it != topics_.end()) << "topic not added: " << topic;
    if (receive_time_ns < 0 || receive_time_ns / kRos1NsPerS > 0xffffffffLL) {
      throw InputError(path_, "time of a message on " + topic,
                       "a ROS 1 time (1970 to 2106)",
                       std::to_string(receive_time_ns) + " ns");
    }
    if (data.size > kMaxChunkBytes / 2) {
      throw InputError(
          path_, "message on " + topic,
          "at most " + std::to_string(kMaxChunkBytes / 2) + " bytes",
          std::to_string(data.size));
    }
    Conn& c = it->second;
    if (chunk_.empty()) {
      info_ = ChunkInfo();
      info_.start_ns = info_.end_ns = receive_time_ns;
    }
    info_.start_ns = std::min(info_.start_ns, receive_time_ns);
    info_.end_ns = std::max(info_.end_ns, receive_time_ns);
    if (!c.written) {
      chunk_ += ConnectionRecord(c);
      c.written = true;
      written_.push_back(&c);
    }
    index_[c.id].emplace_back(receive_time_ns,
                              static_cast<uint32_t>(chunk_.size()));
    ++info_.counts[c.id];
    chunk_ += Record({{"op", OpBytes(kRos1OpMessageData)},
                      {"conn", U32Bytes(c.id)},
                      {"time", TimeBytes(receive_time_ns)}},
                     data.ToString());
    if (chunk_.size() > chunk_bytes_) FlushChunk();
  }

  void Close() override {
    if (!chunk_.empty()) FlushChunk();
    const uint64_t index_pos = out_.offset();
    std::sort(written_.begin(), written_.end(),
              [](const Conn* a, const Conn* b) { return a->id < b->id; });
    for (const Conn* c : written_) out_.Write(ConnectionRecord(*c));
    for (const ChunkInfo& info : chunks_) {
      std::string counts;
      ByteWriter w(&counts);
      for (const auto& [id, n] : info.counts) w.U32(id), w.U32(n);
      out_.Write(Record(
          {{"op", OpBytes(kRos1OpChunkInfo)},
           {"ver", U32Bytes(1)},
           {"chunk_pos", U64Bytes(info.position)},
           {"start_time", TimeBytes(info.start_ns)},
           {"end_time", TimeBytes(info.end_ns)},
           {"count", U32Bytes(static_cast<uint32_t>(info.counts.size()))}},
          counts));
    }
    out_.WriteAt(
        kRos1MagicBytes,
        BagHeaderRecord(index_pos, static_cast<uint32_t>(written_.size()),
                        static_cast<uint32_t>(chunks_.size())));
    out_.Commit();
  }

 private:
  struct Conn {
    uint32_t id = 0;
    TopicSpec spec;
    bool written = false;
  };
  struct ChunkInfo {
    uint64_t position = 0;
    int64_t start_ns = 0;
    int64_t end_ns = 0;
    std::map<uint32_t, uint32_t> counts;
  };

  static std::string ConnectionRecord(const Conn& c) {
    const std::string connection_header =
        HeaderBytes({{"topic", c.spec.name},
                     {"type", c.spec.type},
                     {"md5sum", c.spec.md5sum},
                     {"message_definition", c.spec.definition}});
    return Record({{"op", OpBytes(kRos1OpConnection)},
                   {"conn", U32Bytes(c.id)},
                   {"topic", c.spec.name}},
                  connection_header);
  }

  // Writes the chunk, then one index data record per connection in it.
  void FlushChunk() {
    info_.position = out_.offset();
    out_.Write(
        Record({{"op", OpBytes(kRos1OpChunk)},
                {"compression", CodecName(codec_)},
                {"size", U32Bytes(static_cast<uint32_t>(chunk_.size()))}},
               Compress(codec_, ByteSpan(chunk_))));
    for (const auto& [id, entries] : index_) {
      std::string data;
      ByteWriter w(&data);
      for (const auto& [t, offset] : entries) {
        w.Bytes(TimeBytes(t));
        w.U32(offset);
      }
      out_.Write(
          Record({{"op", OpBytes(kRos1OpIndexData)},
                  {"ver", U32Bytes(1)},
                  {"conn", U32Bytes(id)},
                  {"count", U32Bytes(static_cast<uint32_t>(entries.size()))}},
                 data));
    }
    chunks_.push_back(info_);
    chunk_.clear();
    index_.clear();
  }

  OutputFile out_;
  std::string path_;
  Codec codec_ = Codec::kNone;
  uint64_t chunk_bytes_;
  std::map<std::string, Conn> topics_;
  std::vector<Conn*> written_;
  std::string chunk_;
  ChunkInfo info_;
  std::map<uint32_t, std::vector<std::pair<int64_t, uint32_t>>> index_;
  std::vector<ChunkInfo> chunks_;
};

}  // namespace

bool Ros1CodecNamed(const std::string& name, Codec* codec) {
  if (name == "none") {
    *codec = Codec::kNone;
  } else if (name == "bz2") {
    *codec = Codec::kBz2;
  } else if (name == "lz4") {
    *codec = Codec::kLz4Frame;
  } else {
    return false;
  }
  return true;
}

std::unique_ptr<BagReader> OpenRos1Bag(const std::string& path) {
  return std::make_unique<Ros1Reader>(path);
}

std::unique_ptr<BagWriter> CreateRos1Bag(const std::string& path,
                                         const BagWriteOptions& options) {
  return std::make_unique<Ros1Writer>(path, options);
}

}  // namespace mmcal
