// MCAP (docs/bags.md, "MCAP"): the magic 89 'MCAP' '0' '\r' '\n', then
// records <uint8 opcode><uint64 length><content>: Header first; the data
// section's Schema, Channel, Message and Chunk records (a chunk holds
// Schema, Channel and Message records, uncompressed, zstd or lz4 (the LZ4
// frame format), with its MessageIndex records after it); Data End; the
// optional summary section; the Footer; the magic again. The reader streams
// the data section from the start (the summary is not needed); the writer
// writes chunks with their message indexes and a summary (schemas,
// channels, statistics, chunk indexes, summary offsets) with CRCs.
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

constexpr char kMcapMagic[] = "\x89MCAP0\r\n";
constexpr size_t kMcapMagicBytes = 8;
// A record outside a chunk other than a Message or a Chunk.
constexpr uint64_t kMaxRecordBytes = 64u << 20;

enum McapOp : uint8_t {
  kMcapOpHeader = 0x01,
  kMcapOpFooter = 0x02,
  kMcapOpSchema = 0x03,
  kMcapOpChannel = 0x04,
  kMcapOpMessage = 0x05,
  kMcapOpChunk = 0x06,
  kMcapOpMessageIndex = 0x07,
  kMcapOpChunkIndex = 0x08,
  kMcapOpStatistics = 0x0B,
  kMcapOpSummaryOffset = 0x0E,
  kMcapOpDataEnd = 0x0F,
};

std::string McapOpName(uint8_t op) {
  static const char* names[] = {
      "",           "Header",           "Footer",
      "Schema",     "Channel",          "Message",
      "Chunk",      "Message Index",    "Chunk Index",
      "Attachment", "Attachment Index", "Statistics",
      "Metadata",   "Metadata Index",   "Summary Offset",
      "Data End"};
  if (op >= 1 && op <= 0x0F) return names[op];
  return "opcode " + std::to_string(op);
}

struct Schema {
  std::string name;
  std::string encoding;
  std::string data;
};

struct Channel {
  std::string topic;
  std::string encoding;
  uint16_t schema_id = 0;
};

class McapReader : public BagReader {
 public:
  explicit McapReader(const std::string& path) : file_(path) {
    std::string magic;
    if (file_.size() < kMcapMagicBytes) {
      throw InputError(path, "magic", "an MCAP file (89 'MCAP0' 0d 0a)",
                       "a file of " + std::to_string(file_.size()) + " bytes");
    }
    file_.ReadAt(0, kMcapMagicBytes, &magic, "magic");
    if (magic != std::string(kMcapMagic, kMcapMagicBytes)) {
      throw InputError(path, "magic", "89 'MCAP0' 0d 0a (an MCAP file)",
                       "other bytes");
    }
  }

  BagFormat format() const override { return BagFormat::kMcap; }
  const std::string& path() const override { return file_.path(); }

  std::vector<TopicInfo> Topics() override {
    TopicTally tally;
    Scan(
        {},
        [&](const Channel& c, int64_t t, ByteSpan) { tally.Count(c.topic, t); },
        &tally);
    return tally.Sorted();
  }

  void ForEachMessage(const std::vector<std::string>& topics,
                      const MessageCallback& callback) override {
    Scan(
        topics,
        [&](const Channel& c, int64_t t, ByteSpan data) {
          callback(c.topic, t, data);
        },
        nullptr);
  }

 private:
  using OnMessage = std::function<void(const Channel&, int64_t, ByteSpan)>;

  void Scan(const std::vector<std::string>& topics, const OnMessage& on_message,
            TopicTally* tally);
  // Reads one record at `offset`; returns the offset after it.
  uint64_t Record(uint64_t offset, bool* data_section, bool* footer,
                  const std::vector<std::string>& topics,
                  const OnMessage& on_message, TopicTally* tally);
  void ReadChunk(ByteSpan content, const std::string& where, uint64_t offset,
                 const std::vector<std::string>& topics,
                 const OnMessage& on_message, TopicTally* tally);
  // A Schema, Channel or Message record (in a chunk or not).
  void Content(uint8_t op, ByteSpan content, const std::string& where,
               uint64_t offset, const std::vector<std::string>& topics,
               const OnMessage& on_message, TopicTally* tally);

  InputFile file_;
  std::map<uint16_t, Schema> schemas_;
  std::map<uint16_t, Channel> channels_;
};

void McapReader::Scan(const std::vector<std::string>& topics,
                      const OnMessage& on_message, TopicTally* tally) {
  schemas_.clear();
  channels_.clear();
  uint64_t offset = kMcapMagicBytes;
  bool data_section = true;
  bool footer = false;
  bool first = true;
  while (!footer) {
    if (offset == file_.size()) {
      throw InputError(path(), "Footer record",
                       "a Footer record and the closing magic",
                       "the file ends at " + std::to_string(offset) +
                           " after the last complete record (truncated?)");
    }
    if (first) {
      std::string op;
      file_.ReadAt(offset, 1, &op, "Header record at offset 8");
      if (static_cast<uint8_t>(op[0]) != kMcapOpHeader) {
        throw InputError(path(), "record at offset 8", "the Header record",
                         McapOpName(static_cast<uint8_t>(op[0])));
      }
      first = false;
    }
    offset = Record(offset, &data_section, &footer, topics, on_message, tally);
  }
  std::string magic;
  const uint64_t left = file_.size() - offset;
  if (left != kMcapMagicBytes) {
    throw InputError(
        path(), "closing magic at offset " + std::to_string(offset),
        "the 8 magic bytes ending the file",
        std::to_string(left) +
            (left < kMcapMagicBytes ? " bytes (truncated?)" : " bytes"));
  }
  file_.ReadAt(offset, kMcapMagicBytes, &magic, "closing magic");
  if (magic != std::string(kMcapMagic, kMcapMagicBytes)) {
    throw InputError(path(),
                     "closing magic at offset " + std::to_string(offset),
                     "89 'MCAP0' 0d 0a", "other bytes");
  }
}

uint64_t McapReader::Record(uint64_t offset, bool* data_section, bool* footer,
                            const std::vector<std::string>& topics,
                            const OnMessage& on_message, TopicTally* tally) {
  std::string bytes;
  file_.ReadAt(
      offset, 9, &bytes,
      "opcode and length of the record at offset " + std::to_string(offset));
  const uint8_t op = static_cast<uint8_t>(bytes[0]);
  const uint64_t length =
      LoadU64(reinterpret_cast<const uint8_t*>(bytes.data()) + 1);
  const std::string where = path() + ": " + McapOpName(op) +
                            " record at offset " + std::to_string(offset);
  if (op == 0) {
    throw InputError(where, "opcode", "an MCAP record (opcode 0 is invalid)",
                     "0");
  }
  const uint64_t content_offset = offset + 9;
  if (length > file_.size() - content_offset) {
    throw InputError(where, "length", std::to_string(length) + " bytes",
                     "the file ends " +
                         std::to_string(file_.size() - content_offset) +
                         " bytes after its start (truncated?)");
  }
  const bool wanted =
      *data_section && (op == kMcapOpSchema || op == kMcapOpChannel ||
                        op == kMcapOpMessage || op == kMcapOpChunk);
  if (op == kMcapOpDataEnd) *data_section = false;
  if (op == kMcapOpFooter) *footer = true;
  if (!wanted) return content_offset + length;
  const uint64_t limit = (op == kMcapOpMessage || op == kMcapOpChunk)
                             ? kMaxChunkBytes + 4096
                             : kMaxRecordBytes;
  if (length > limit) {
    throw InputError(where, "length",
                     "at most " + std::to_string(limit) + " bytes",
                     std::to_string(length));
  }
  file_.ReadAt(content_offset, length, &bytes,
               "content of the " + McapOpName(op) + " record at offset " +
                   std::to_string(offset));
  if (op == kMcapOpChunk) {
    ReadChunk(ByteSpan(bytes), where, content_offset, topics, on_message,
              tally);
  } else {
    Content(op, ByteSpan(bytes), where, content_offset, topics, on_message,
            tally);
  }
  return content_offset + length;
}

void McapReader::ReadChunk(ByteSpan content, const std::string& where,
                           uint64_t offset,
                           const std::vector<std::string>& topics,
                           const OnMessage& on_message, TopicTally* tally) {
  ByteReader r(content, where, offset);
  r.U64("message_start_time");
  r.U64("message_end_time");
  const uint64_t uncompressed_size = r.U64("uncompressed_size");
  const uint32_t crc = r.U32("uncompressed_crc");
  const std::string compression = r.String32("compression");
  Codec codec;
  if (!McapCodecNamed(compression, &codec)) {
    throw InputError(where, "compression", "\"\" (none), \"zstd\" or \"lz4\"",
                     "\"" + compression + "\"");
  }
  const uint64_t records_bytes = r.U64("records length");
  const ByteSpan stored = r.Bytes(records_bytes, "records");
  const std::string records =
      Decompress(codec, stored, uncompressed_size, where);
  if (crc != 0 && Crc32Update(0, ByteSpan(records)) != crc) {
    throw InputError(where, "uncompressed_crc",
                     "the CRC-32 of the uncompressed records",
                     "a mismatch (corrupt chunk)");
  }
  const std::string inner = where + ", uncompressed records";
  ByteReader c(ByteSpan(records), inner);
  while (!c.AtEnd()) {
    const uint64_t at = c.position();
    const uint8_t op = c.U8("opcode");
    const uint64_t length = c.U64("record length");
    const ByteSpan record = c.Bytes(length, "record");
    const std::string record_where =
        inner + ", " + McapOpName(op) + " record at byte " + std::to_string(at);
    if (op == 0) {
      throw InputError(record_where, "opcode",
                       "an MCAP record (opcode 0 is invalid)", "0");
    }
    if (op == kMcapOpSchema || op == kMcapOpChannel || op == kMcapOpMessage) {
      Content(op, record, record_where, 0, topics, on_message, tally);
    }
  }
}

void McapReader::Content(uint8_t op, ByteSpan content, const std::string& where,
                         uint64_t offset,
                         const std::vector<std::string>& topics,
                         const OnMessage& on_message, TopicTally* tally) {
  ByteReader r(content, where, offset);
  if (op == kMcapOpSchema) {
    const uint16_t id = r.U16("id");
    Schema s;
    s.name = r.String32("name");
    s.encoding = r.String32("encoding");
    s.data = r.String32("data");
    if (id != 0) schemas_.emplace(id, std::move(s));  // 0 is to be ignored
  } else if (op == kMcapOpChannel) {
    const uint16_t id = r.U16("id");
    Channel c;
    c.schema_id = r.U16("schema_id");
    c.topic = r.String32("topic");
    c.encoding = r.String32("message_encoding");
    r.Bytes(r.U32("metadata length"), "metadata");
    const auto schema = schemas_.find(c.schema_id);
    if (c.schema_id != 0 && schema == schemas_.end()) {
      throw InputError(where, "schema_id", "a schema recorded before it",
                       std::to_string(c.schema_id));
    }
    if (tally != nullptr) {
      TopicInfo info;
      info.name = c.topic;
      info.encoding = c.encoding;
      if (schema != schemas_.end()) {
        info.type = schema->second.name;
        info.definition = schema->second.data;
      }
      tally->Declare(info);
    }
    channels_.emplace(id, std::move(c));
  } else {
    const uint16_t id = r.U16("channel_id");
    r.U32("sequence");
    const int64_t log_time = TimeNs(r.U64("log_time"), where, "log_time");
    r.U64("publish_time");
    const auto it = channels_.find(id);
    if (it == channels_.end()) {
      throw InputError(where, "channel_id", "a channel recorded before it",
                       std::to_string(id));
    }
    if (TopicWanted(topics, it->second.topic)) {
      on_message(it->second, log_time, r.Bytes(r.remaining(), "data"));
    }
  }
}

// Writing.

std::string RecordBytes(uint8_t op, const std::string& content) {
  std::string s;
  ByteWriter w(&s);
  w.U8(op);
  w.U64(content.size());
  w.Bytes(content);
  return s;
}

class McapWriter : public BagWriter {
 public:
  McapWriter(const std::string& path, const BagWriteOptions& options)
      : out_(path),
        path_(path),
        ros1_(options.mcap_serialization == Serialization::kRos1),
        chunk_bytes_(options.chunk_bytes) {
    CHECK(McapCodecNamed(options.compression, &codec_));
    compression_ = options.compression;
    Emit(std::string(kMcapMagic, kMcapMagicBytes));
    std::string header;
    ByteWriter w(&header);
    w.String32(ros1_ ? "ros1" : "ros2");
    w.String32("mmcal");
    Emit(RecordBytes(kMcapOpHeader, header));
  }

  void AddTopic(const TopicSpec& spec) override {
    CHECK(!channels_.count(spec.name)) << "topic added twice: " << spec.name;
    auto schema = schema_ids_.find(spec.type);
    if (schema == schema_ids_.end()) {
      schema = schema_ids_.emplace(spec.type, schemas_.size() + 1).first;
      schemas_.push_back(
          {spec.type, ros1_ ? "ros1msg" : "ros2msg", spec.definition});
      schema_written_.push_back(false);
    }
    Out& c = channels_[spec.name];
    c.id = static_cast<uint16_t>(channels_.size() - 1);
    c.schema_id = schema->second;
    c.topic = spec.name;
  }

  void Write(const std::string& topic, int64_t receive_time_ns,
             ByteSpan data) override {
    const auto it = channels_.find(topic);
    CHECK(it != channels_.end()) << "topic not added: " << topic;
    if (receive_time_ns < 0) {
      throw InputError(path_, "time of a message on " + topic,
                       "a time since 1970 (MCAP's log_time is unsigned)",
                       std::to_string(receive_time_ns) + " ns");
    }
    if (data.size > kMaxChunkBytes / 2) {
      throw InputError(
          path_, "message on " + topic,
          "at most " + std::to_string(kMaxChunkBytes / 2) + " bytes",
          std::to_string(data.size));
    }
    Out& c = it->second;
    const uint64_t t = static_cast<uint64_t>(receive_time_ns);
    if (!c.written) {
      if (!schema_written_[c.schema_id - 1]) {
        chunk_ += RecordBytes(kMcapOpSchema, SchemaContent(c.schema_id));
        schema_written_[c.schema_id - 1] = true;
      }
      chunk_ += RecordBytes(kMcapOpChannel, ChannelContent(c));
      c.written = true;
    }
    if (index_.empty()) chunk_start_ = chunk_end_ = t;
    chunk_start_ = std::min(chunk_start_, t);
    chunk_end_ = std::max(chunk_end_, t);
    if (message_count_ == 0) start_ = end_ = t;
    start_ = std::min(start_, t);
    end_ = std::max(end_, t);
    ++message_count_;
    index_[c.id].emplace_back(t, chunk_.size());
    std::string message;
    ByteWriter w(&message);
    w.U16(c.id);
    w.U32(c.count++);
    w.U64(t);
    w.U64(t);
    w.Bytes(data);
    chunk_ += RecordBytes(kMcapOpMessage, message);
    if (chunk_.size() > chunk_bytes_) FlushChunk();
  }

  void Close() override;

 private:
  struct Out {
    uint16_t id = 0;
    uint16_t schema_id = 0;
    std::string topic;
    bool written = false;
    uint32_t count = 0;
  };
  struct ChunkIndex {
    uint64_t start = 0, end = 0, offset = 0, length = 0;
    std::map<uint16_t, uint64_t> index_offsets;
    uint64_t index_length = 0;
    uint64_t compressed = 0, uncompressed = 0;
  };

  void Emit(const std::string& bytes) {
    crc_ = Crc32Update(crc_, ByteSpan(bytes));
    out_.Write(bytes);
  }
  std::string SchemaContent(uint16_t id) const {
    const Schema& s = schemas_[id - 1];
    std::string content;
    ByteWriter w(&content);
    w.U16(id);
    w.String32(s.name);
    w.String32(s.encoding);
    w.String32(s.data);
    return content;
  }
  std::string ChannelContent(const Out& c) const {
    std::string content;
    ByteWriter w(&content);
    w.U16(c.id);
    w.U16(c.schema_id);
    w.String32(c.topic);
    w.String32(ros1_ ? "ros1" : "cdr");
    std::string metadata;
    if (!ros1_) {
      ByteWriter m(&metadata);
      m.String32("offered_qos_profiles");
      m.String32(kRos2OfferedQos);
    }
    w.String32(metadata);
    return content;
  }
  void FlushChunk();
  std::string StatisticsContent() const;

  OutputFile out_;
  std::string path_;
  bool ros1_;
  uint64_t chunk_bytes_;
  Codec codec_ = Codec::kNone;
  std::string compression_;
  uint32_t crc_ = 0;
  std::vector<Schema> schemas_;
  std::vector<bool> schema_written_;
  std::map<std::string, uint16_t> schema_ids_;
  std::map<std::string, Out> channels_;
  std::string chunk_;
  uint64_t chunk_start_ = 0, chunk_end_ = 0;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> index_;
  std::vector<ChunkIndex> chunk_indexes_;
  uint64_t message_count_ = 0, start_ = 0, end_ = 0;
};

void McapWriter::FlushChunk() {
  ChunkIndex ci;
  ci.start = chunk_start_;
  ci.end = chunk_end_;
  ci.offset = out_.offset();
  const std::string compressed = Compress(codec_, ByteSpan(chunk_));
  std::string content;
  ByteWriter w(&content);
  w.U64(chunk_start_);
  w.U64(chunk_end_);
  w.U64(chunk_.size());
  w.U32(Crc32Update(0, ByteSpan(chunk_)));
  w.String32(compression_);
  w.U64(compressed.size());
  w.Bytes(compressed);
  Emit(RecordBytes(kMcapOpChunk, content));
  ci.length = out_.offset() - ci.offset;
  ci.compressed = compressed.size();
  ci.uncompressed = chunk_.size();
  const uint64_t index_start = out_.offset();
  for (const auto& [id, entries] : index_) {
    std::string index;
    ByteWriter iw(&index);
    iw.U16(id);
    iw.U32(static_cast<uint32_t>(entries.size() * 16));
    for (const auto& [t, offset] : entries) iw.U64(t), iw.U64(offset);
    ci.index_offsets[id] = out_.offset();
    Emit(RecordBytes(kMcapOpMessageIndex, index));
  }
  ci.index_length = out_.offset() - index_start;
  chunk_indexes_.push_back(ci);
  chunk_.clear();
  index_.clear();
}

std::string McapWriter::StatisticsContent() const {
  std::string content;
  ByteWriter w(&content);
  w.U64(message_count_);
  w.U16(static_cast<uint16_t>(schemas_.size()));
  uint32_t channel_count = 0;
  std::string counts;
  ByteWriter cw(&counts);
  std::map<uint16_t, uint64_t> by_id;
  for (const auto& [name, c] : channels_) {
    if (c.written) by_id[c.id] = c.count;
  }
  for (const auto& [id, n] : by_id) cw.U16(id), cw.U64(n), ++channel_count;
  w.U32(channel_count);
  w.U32(0);  // attachments
  w.U32(0);  // metadata
  w.U32(static_cast<uint32_t>(chunk_indexes_.size()));
  w.U64(start_);
  w.U64(end_);
  w.String32(counts);
  return content;
}

void McapWriter::Close() {
  if (!chunk_.empty()) FlushChunk();
  std::string data_end;
  ByteWriter(&data_end).U32(crc_);
  Emit(RecordBytes(kMcapOpDataEnd, data_end));
  // The summary: one group per opcode, each listed in a Summary Offset.
  const uint64_t summary_start = out_.offset();
  crc_ = 0;
  std::vector<std::pair<uint8_t, std::pair<uint64_t, uint64_t>>> groups;
  auto group = [&](uint8_t op, const std::vector<std::string>& contents) {
    if (contents.empty()) return;
    const uint64_t start = out_.offset();
    for (const std::string& c : contents) Emit(RecordBytes(op, c));
    groups.push_back({op, {start, out_.offset() - start}});
  };
  std::vector<std::string> schemas, channels, chunk_indexes;
  for (size_t i = 0; i < schemas_.size(); ++i) {
    if (schema_written_[i]) schemas.push_back(SchemaContent(i + 1));
  }
  std::map<uint16_t, const Out*> by_id;
  for (const auto& [name, c] : channels_) {
    if (c.written) by_id[c.id] = &c;
  }
  for (const auto& [id, c] : by_id) channels.push_back(ChannelContent(*c));
  for (const ChunkIndex& ci : chunk_indexes_) {
    std::string content;
    ByteWriter w(&content);
    w.U64(ci.start);
    w.U64(ci.end);
    w.U64(ci.offset);
    w.U64(ci.length);
    std::string offsets;
    ByteWriter ow(&offsets);
    for (const auto& [id, o] : ci.index_offsets) ow.U16(id), ow.U64(o);
    w.String32(offsets);
    w.U64(ci.index_length);
    w.String32(compression_);
    w.U64(ci.compressed);
    w.U64(ci.uncompressed);
    chunk_indexes.push_back(content);
  }
  group(kMcapOpSchema, schemas);
  group(kMcapOpChannel, channels);
  group(kMcapOpStatistics, {StatisticsContent()});
  group(kMcapOpChunkIndex, chunk_indexes);
  const uint64_t summary_offset_start = out_.offset();
  for (const auto& [op, range] : groups) {
    std::string content;
    ByteWriter w(&content);
    w.U8(op);
    w.U64(range.first);
    w.U64(range.second);
    Emit(RecordBytes(kMcapOpSummaryOffset, content));
  }
  std::string footer;
  ByteWriter fw(&footer);
  fw.U8(kMcapOpFooter);
  fw.U64(20);
  fw.U64(summary_start);
  fw.U64(summary_offset_start);
  const uint32_t summary_crc = Crc32Update(crc_, ByteSpan(footer));
  fw.U32(summary_crc);
  Emit(footer);
  Emit(std::string(kMcapMagic, kMcapMagicBytes));
  out_.Commit();
}

}  // namespace

bool McapCodecNamed(const std::string& name, Codec* codec) {
  if (name.empty()) {
    *codec = Codec::kNone;
  } else if (name == "zstd") {
    *codec = Codec::kZstd;
  } else if (name == "lz4") {
    *codec = Codec::kLz4Frame;
  } else {
    return false;
  }
  return true;
}

std::unique_ptr<BagReader> OpenMcap(const std::string& path) {
  return std::make_unique<McapReader>(path);
}

std::unique_ptr<BagWriter> CreateMcap(const std::string& path,
                                      const BagWriteOptions& options) {
  return std::make_unique<McapWriter>(path, options);
}

}  // namespace mmcal
