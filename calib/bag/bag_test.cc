// Tests of the containers: write -> read round trips of every container x
// compression x message type (rig_recording_test_util.h), with several
// chunks; topic filters; a rosbag2 directory and its bare .db3; and hostile
// files: truncated at many offsets, a corrupt lz4 / zstd / bz2 payload, an
// unknown compression, a record or message whose declared length runs past
// its end, random byte flips (InputError or a clean read, never a crash:
// these run under ASan and UBSan), files that are no bag.
#include "calib/bag/bag.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/bag/compression.h"
#include "calib/bag/messages.h"
#include "calib/bag/rig_recording_test_util.h"
#include "calib/core/input_error.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using ::testing::AnyOf;
using ::testing::HasSubstr;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

class BagTest : public rig_test::ScratchDirTest {
 protected:
  BagTest() : ScratchDirTest("mmcal_bag_test_") {}
};

BagWriteOptions Options(BagFormat format, const std::string& compression,
                        Serialization mcap = Serialization::kCdr) {
  BagWriteOptions o;
  o.format = format;
  o.compression = compression;
  o.mcap_serialization = mcap;
  o.chunk_bytes = 1500;  // several chunks for the rig's 9 topics
  return o;
}

struct Case {
  const char* name;
  BagFormat format;
  const char* compression;
  Serialization mcap;
};

const Case kCases[] = {
    {"ros1_none", BagFormat::kRos1, "none", Serialization::kRos1},
    {"ros1_bz2", BagFormat::kRos1, "bz2", Serialization::kRos1},
    {"ros1_lz4", BagFormat::kRos1, "lz4", Serialization::kRos1},
    {"mcap_ros1_none", BagFormat::kMcap, "", Serialization::kRos1},
    {"mcap_ros1_zstd", BagFormat::kMcap, "zstd", Serialization::kRos1},
    {"mcap_ros1_lz4", BagFormat::kMcap, "lz4", Serialization::kRos1},
    {"mcap_cdr_none", BagFormat::kMcap, "", Serialization::kCdr},
    {"mcap_cdr_zstd", BagFormat::kMcap, "zstd", Serialization::kCdr},
    {"mcap_cdr_lz4", BagFormat::kMcap, "lz4", Serialization::kCdr},
    {"rosbag2_sqlite3", BagFormat::kRosbag2Sqlite, "", Serialization::kCdr},
};

class BagRoundTrip : public BagTest,
                     public ::testing::WithParamInterface<Case> {};

TEST_P(BagRoundTrip, EveryMessageTypeReadsBackAsWritten) {
  const Case& c = GetParam();
  const BagWriteOptions options = Options(c.format, c.compression, c.mcap);
  const std::string path = Path(c.name);
  rig_test::WriteRig(path, options, 12);
  EXPECT_EQ(DetectBagFormat(path), c.format);
  std::unique_ptr<BagReader> bag = OpenBag(path);
  EXPECT_EQ(bag->format(), c.format);
  EXPECT_EQ(bag->path(), path);
  rig_test::ExpectRig(bag.get(), options.MessageSerialization(), 12);

  // A filter passes only its topics.
  std::map<std::string, int> counts;
  bag->ForEachMessage(
      {"/scan", "/tilt_angle", "/none"},
      [&](const std::string& topic, int64_t, ByteSpan) { ++counts[topic]; });
  EXPECT_EQ(counts,
            (std::map<std::string, int>{{"/scan", 12}, {"/tilt_angle", 12}}));
  if (c.format == BagFormat::kRosbag2Sqlite) {
    // The bare database reads the same; metadata.yaml is Humble's.
    std::unique_ptr<BagReader> db = OpenBag(path + "/" + c.name + "_0.db3");
    rig_test::ExpectRig(db.get(), Serialization::kCdr, 12);
    const std::string yaml = ReadAll(path + "/metadata.yaml");
    EXPECT_THAT(yaml, HasSubstr("rosbag2_bagfile_information:"));
    EXPECT_THAT(yaml, HasSubstr("version: 5"));
    EXPECT_THAT(yaml, HasSubstr("storage_identifier: sqlite3"));
    EXPECT_THAT(yaml, HasSubstr("- rosbag2_sqlite3_0.db3"));
  }
}

INSTANTIATE_TEST_SUITE_P(AllContainers, BagRoundTrip,
                         ::testing::ValuesIn(kCases),
                         [](const auto& info) { return info.param.name; });

TEST_F(BagTest, WritesLeaveNothingWithoutClose) {
  const std::string path = Path("a.bag");
  {
    std::unique_ptr<BagWriter> w =
        CreateBag(path, Options(BagFormat::kRos1, "lz4"));
    w->AddTopic(KnownTopicSpec("/tilt_angle", "std_msgs/Float64",
                               Serialization::kRos1));
  }
  EXPECT_TRUE(fs::is_empty(dir_));
  std::string why;
  EXPECT_FALSE(Options(BagFormat::kRos1, "zstd").Check(&why));
  EXPECT_THAT(why, HasSubstr("none, bz2 or lz4"));
  EXPECT_FALSE(Options(BagFormat::kMcap, "bz2").Check(&why));
  EXPECT_THROW(CreateBag(path, Options(BagFormat::kMcap, "bz2")), InputError);
  // rosbag2 writes a new directory.
  fs::create_directories(Path("exists"));
  EXPECT_THROW(
      CreateBag(Path("exists"), Options(BagFormat::kRosbag2Sqlite, "")),
      InputError);
  // A ROS 1 time cannot be negative.
  std::unique_ptr<BagWriter> w =
      CreateBag(path, Options(BagFormat::kRos1, "none"));
  w->AddTopic(KnownTopicSpec("/t", "std_msgs/Float64", Serialization::kRos1));
  EXPECT_THROW(w->Write("/t", -1, ByteSpan()), InputError);
}

TEST_F(BagTest, AnEmptyBagHasNoTopics) {
  for (const Case& c : kCases) {
    const std::string path = Path(std::string("empty_") + c.name);
    CreateBag(path, Options(c.format, c.compression, c.mcap))->Close();
    EXPECT_TRUE(OpenBag(path)->Topics().empty()) << c.name;
  }
}

// The messages read before an InputError, and its message.
struct Outcome {
  int messages = 0;
  std::string error;
};

Outcome ReadAllMessages(const std::string& path) {
  Outcome o;
  try {
    std::unique_ptr<BagReader> bag = OpenBag(path);
    bag->ForEachMessage(
        {}, [&](const std::string&, int64_t, ByteSpan) { ++o.messages; });
    bag->Topics();
  } catch (const InputError& e) {
    o.error = e.what();
  }
  return o;
}

TEST_F(BagTest, TruncatedRos1AndMcapFilesNameTheOffset) {
  for (const Case& c : kCases) {
    if (c.format == BagFormat::kRosbag2Sqlite) continue;
    const std::string path = Path(c.name);
    rig_test::WriteRig(path, Options(c.format, c.compression, c.mcap), 6);
    const std::string bytes = ReadAll(path);
    const size_t n = bytes.size();
    const std::string cut = Path("cut");
    // Cuts in the magic, the header, mid-file and just before the end. (A
    // ROS 1 bag cut exactly at its index section still reads in full, see
    // below, so the cuts avoid record boundaries.)
    for (size_t keep : {size_t{0}, size_t{5}, size_t{11}, size_t{40},
                        size_t{4200}, n / 3 + 1, n / 2 + 3, n - 9, n - 1}) {
      WriteAll(cut, bytes.substr(0, keep));
      const Outcome o = ReadAllMessages(cut);
      EXPECT_FALSE(o.error.empty()) << c.name << " cut at " << keep;
      EXPECT_THAT(o.error, HasSubstr(cut)) << c.name << " cut at " << keep;
      if (keep > 40) {
        EXPECT_THAT(o.error, AnyOf(HasSubstr("truncated"), HasSubstr("ends")))
            << c.name << " cut at " << keep << ": " << o.error;
        EXPECT_THAT(o.error, HasSubstr("offset")) << o.error;
      }
      if (keep > n / 2) {
        EXPECT_GT(o.messages, 0) << "messages before the cut: " << c.name;
      }
    }
  }
}

TEST_F(BagTest, TruncatedRosbag2DatabaseIsAnInputError) {
  const std::string dir = Path("r2");
  rig_test::WriteRig(dir, Options(BagFormat::kRosbag2Sqlite, ""), 40);
  const std::string db = dir + "/r2_0.db3";
  const std::string bytes = ReadAll(db);
  for (size_t keep : {size_t{0}, size_t{10}, size_t{100}, bytes.size() / 2,
                      bytes.size() - 100}) {
    WriteAll(db, bytes.substr(0, keep));
    const Outcome o = ReadAllMessages(dir);
    EXPECT_FALSE(o.error.empty()) << keep;
    EXPECT_THAT(o.error, HasSubstr(db)) << keep;
  }
}

// The offset of the data of the first chunk of a ROS 1 bag (after the
// 13-byte magic and the 4104-byte bag header record) and its length.
std::pair<size_t, size_t> Ros1FirstChunkData(const std::string& bytes) {
  const size_t chunk = 13 + 4104;
  const uint32_t header =
      LoadU32(reinterpret_cast<const uint8_t*>(&bytes[chunk]));
  const size_t data = chunk + 4 + header + 4;
  return {data, LoadU32(reinterpret_cast<const uint8_t*>(&bytes[data - 4]))};
}

// The same for an MCAP: the first Chunk record's compressed records.
std::pair<size_t, size_t> McapFirstChunkRecords(const std::string& bytes) {
  size_t at = 8;
  while (static_cast<uint8_t>(bytes[at]) != 0x06) {
    at += 9 + LoadU64(reinterpret_cast<const uint8_t*>(&bytes[at + 1]));
  }
  const size_t content = at + 9;
  const uint32_t name =
      LoadU32(reinterpret_cast<const uint8_t*>(&bytes[content + 28]));
  const size_t length_at = content + 32 + name;
  return {length_at + 8,
          LoadU64(reinterpret_cast<const uint8_t*>(&bytes[length_at]))};
}

TEST_F(BagTest, CorruptCompressedChunksNameTheCodec) {
  const struct {
    BagFormat format;
    const char* compression;
    const char* codec;
  } cases[] = {{BagFormat::kRos1, "lz4", "lz4"},
               {BagFormat::kRos1, "bz2", "bz2"},
               {BagFormat::kMcap, "lz4", "lz4"},
               {BagFormat::kMcap, "zstd", "zstd"}};
  for (const auto& c : cases) {
    const std::string path = Path(std::string("c.") + c.compression);
    rig_test::WriteRig(path, Options(c.format, c.compression), 6);
    const std::string bytes = ReadAll(path);
    const auto [data, length] = c.format == BagFormat::kRos1
                                    ? Ros1FirstChunkData(bytes)
                                    : McapFirstChunkRecords(bytes);
    ASSERT_GT(length, 16u);
    // The stream's magic, then bytes in its middle.
    for (size_t at : {data, data + length / 2}) {
      std::string bad = bytes;
      for (size_t k = 0; k < 4; ++k)
        bad[at + k] = static_cast<char>(~bad[at + k]);
      WriteAll(path, bad);
      const Outcome o = ReadAllMessages(path);
      EXPECT_THAT(o.error, HasSubstr(path)) << c.codec << " at " << at;
      EXPECT_THAT(o.error, AnyOf(HasSubstr(std::string(c.codec) + " data"),
                                 HasSubstr("uncompressed_crc")))
          << o.error;
      EXPECT_THAT(o.error, AnyOf(HasSubstr("Chunk record at offset"),
                                 HasSubstr("chunk record at offset")))
          << o.error;
    }
  }
}

void ReplaceFirst(std::string* bytes, const std::string& from,
                  const std::string& to) {
  const size_t at = bytes->find(from);
  ASSERT_NE(at, std::string::npos) << from;
  bytes->replace(at, from.size(), to);
}

TEST_F(BagTest, UnknownCompressionIsNamed) {
  const std::string ros1 = Path("u.bag");
  rig_test::WriteRig(ros1, Options(BagFormat::kRos1, "none"), 2);
  std::string bytes = ReadAll(ros1);
  ReplaceFirst(&bytes, "compression=none", "compression=zstd");
  WriteAll(ros1, bytes);
  Outcome o = ReadAllMessages(ros1);
  EXPECT_THAT(o.error, HasSubstr("chunk record at offset 4117"));
  EXPECT_THAT(o.error, HasSubstr("expected none, bz2 or lz4, got 'zstd'"));

  const std::string mcap = Path("u.mcap");
  rig_test::WriteRig(mcap, Options(BagFormat::kMcap, "zstd"), 2);
  bytes = ReadAll(mcap);
  ReplaceFirst(&bytes, std::string("\x04\0\0\0zstd", 8),
               std::string("\x04\0\0\0brot", 8));
  WriteAll(mcap, bytes);
  o = ReadAllMessages(mcap);
  EXPECT_THAT(o.error, HasSubstr("Chunk record at offset"));
  EXPECT_THAT(o.error, HasSubstr("got \"brot\""));
}

TEST_F(BagTest, DeclaredLengthsPastTheirRecordAreErrors) {
  // ROS 1, uncompressed: the first message data record's data length.
  const std::string ros1 = Path("l.bag");
  rig_test::WriteRig(ros1, Options(BagFormat::kRos1, "none"), 2);
  const std::string bytes = ReadAll(ros1);
  const size_t data = Ros1FirstChunkData(bytes).first;
  const std::string op = std::string("op=\x02", 4);
  // The record whose header holds op=2.
  size_t record = data;
  for (;;) {
    const uint32_t h =
        LoadU32(reinterpret_cast<const uint8_t*>(&bytes[record]));
    if (bytes.substr(record + 4, h).find(op) != std::string::npos) break;
    record += 8 + h +
              LoadU32(reinterpret_cast<const uint8_t*>(&bytes[record + 4 + h]));
  }
  const uint32_t header =
      LoadU32(reinterpret_cast<const uint8_t*>(&bytes[record]));
  std::string bad = bytes;
  bad[record + 4 + header + 3] = 0x40;  // 1 GiB more
  WriteAll(ros1, bad);
  Outcome o = ReadAllMessages(ros1);
  EXPECT_THAT(o.error, HasSubstr("uncompressed data"));
  EXPECT_THAT(o.error, HasSubstr("field 'record data"));
  EXPECT_THAT(o.error, HasSubstr("left"));
  // The chunk record's own data length past the end of the file.
  bad = bytes;
  bad[data - 1] = 0x7f;
  WriteAll(ros1, bad);
  o = ReadAllMessages(ros1);
  EXPECT_THAT(o.error, HasSubstr("chunk record at offset 4117"));
  EXPECT_THAT(o.error, HasSubstr("truncated"));
}

TEST_F(BagTest, McapMessageLengthPastItsChunkIsNamed) {
  const std::string mcap = Path("m.mcap");
  rig_test::WriteRig(mcap, Options(BagFormat::kMcap, ""), 2);
  std::string bytes = ReadAll(mcap);
  size_t chunk = 8;
  while (static_cast<uint8_t>(bytes[chunk]) != 0x06) {
    chunk += 9 + LoadU64(reinterpret_cast<const uint8_t*>(&bytes[chunk + 1]));
  }
  // Chunk content: start 8, end 8, uncompressed size 8, crc 4: zero the crc
  // so that the records are parsed, then lengthen the first Message record.
  for (size_t k = 0; k < 4; ++k) bytes[chunk + 9 + 24 + k] = 0;
  const auto [records, length] = McapFirstChunkRecords(bytes);
  size_t at = records;
  while (static_cast<uint8_t>(bytes[at]) != 0x05) {
    at += 9 + LoadU64(reinterpret_cast<const uint8_t*>(&bytes[at + 1]));
  }
  bytes[at + 5] = 0x01;  // the length's fifth byte: 2^32 more bytes
  WriteAll(mcap, bytes);
  const Outcome o = ReadAllMessages(mcap);
  EXPECT_THAT(o.error, HasSubstr("Chunk record at offset"));
  EXPECT_THAT(o.error, HasSubstr("uncompressed records"));
  EXPECT_THAT(o.error, HasSubstr("field 'record at offset"));
  EXPECT_THAT(o.error, HasSubstr("left"));
}

TEST_F(BagTest, Ros1BagWithoutItsIndexSectionReadsInFull) {
  const std::string path = Path("noindex.bag");
  rig_test::WriteRig(path, Options(BagFormat::kRos1, "lz4"), 5);
  std::string bytes = ReadAll(path);
  // index_pos is the first field's value in the bag header record.
  const size_t field = bytes.find("index_pos=");
  ASSERT_NE(field, std::string::npos);
  const uint64_t index_pos =
      LoadU64(reinterpret_cast<const uint8_t*>(&bytes[field + 10]));
  bytes.resize(index_pos);
  for (size_t k = 0; k < 8; ++k) bytes[field + 10 + k] = 0;  // unindexed
  WriteAll(path, bytes);
  std::unique_ptr<BagReader> bag = OpenBag(path);
  rig_test::ExpectRig(bag.get(), Serialization::kRos1, 5);
}

TEST_F(BagTest, RandomByteFlipsGiveAnInputErrorOrAReadNeverACrash) {
  std::mt19937 rng(11);
  for (const Case& c : kCases) {
    const std::string path = Path(c.name);
    rig_test::WriteRig(path, Options(c.format, c.compression, c.mcap), 3);
    const std::string file = c.format == BagFormat::kRosbag2Sqlite
                                 ? path + "/" + c.name + "_0.db3"
                                 : path;
    const std::string bytes = ReadAll(file);
    const int trials = c.format == BagFormat::kRosbag2Sqlite ? 40 : 150;
    for (int trial = 0; trial < trials; ++trial) {
      std::string bad = bytes;
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int k = 0; k < flips; ++k) {
        bad[rng() % bad.size()] ^= static_cast<char>(1 + rng() % 255);
      }
      WriteAll(file, bad);
      ReadAllMessages(path);  // returns or throws InputError, nothing else
    }
  }
}

TEST_F(BagTest, FilesThatAreNoBagAreNamed) {
  const std::string path = Path("notes.txt");
  WriteAll(path, "hello, this is no bag");
  try {
    OpenBag(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path));
    EXPECT_THAT(e.what(), HasSubstr("a ROS 1 bag, an MCAP file"));
  }
  WriteAll(path, "#ROSBAG V1.2\n");
  EXPECT_THROW(OpenBag(path), InputError);
  WriteAll(path, "");
  EXPECT_THROW(OpenBag(path), InputError);
  EXPECT_THROW(OpenBag(Path("missing.bag")), InputError);
  fs::create_directories(Path("emptydir"));
  EXPECT_THROW(OpenBag(Path("emptydir")), InputError);
}

TEST_F(BagTest, CompressionRejectsSizeMismatches) {
  const std::string text(5000, 'a');
  for (Codec codec : {Codec::kBz2, Codec::kLz4Frame, Codec::kZstd}) {
    const std::string packed = Compress(codec, ByteSpan(text));
    EXPECT_EQ(Decompress(codec, ByteSpan(packed), text.size(), "t"), text);
    EXPECT_THROW(Decompress(codec, ByteSpan(packed), text.size() - 1, "t"),
                 InputError);
    EXPECT_THROW(Decompress(codec, ByteSpan(packed), text.size() + 1, "t"),
                 InputError);
    EXPECT_THROW(Decompress(codec, ByteSpan(packed), kMaxChunkBytes + 1, "t"),
                 InputError);
    // A stream cut short.
    EXPECT_THROW(
        Decompress(codec, ByteSpan(packed.substr(0, packed.size() / 2)),
                   text.size(), "t"),
        InputError);
  }
  // CRC-32 of "123456789" (the check value).
  EXPECT_EQ(Crc32Update(0, ByteSpan(std::string("123456789"))), 0xCBF43926u);
}

}  // namespace
}  // namespace mmcal
