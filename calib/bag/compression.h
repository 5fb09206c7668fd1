// The chunk compressions of the bag containers, over Debian's libraries:
// bz2 (libbz2, ROS 1), the LZ4 frame format (liblz4; ROS 1's roslz4 writes
// standard LZ4 frames, and MCAP's "lz4" is the frame format too) and zstd
// (libzstd, MCAP and rosbag2). Decompression is streamed into a buffer that
// grows with what the stream really produces, so a chunk that declares a huge
// uncompressed size allocates no more than it yields; the output must come to
// exactly the declared size. CRC-32 (the MCAP checksums) is here too.
#pragma once

#include <cstdint>
#include <string>

#include "calib/bag/byte_io.h"

namespace mmcal {

enum class Codec { kNone, kBz2, kLz4Frame, kZstd };

// The largest chunk, compressed or not, that a reader accepts (1 GiB).
constexpr uint64_t kMaxChunkBytes = uint64_t{1} << 30;

// "none", "bz2", "lz4", "zstd".
const char* CodecName(Codec codec);

// Decompresses `in`, which must expand to exactly `expected_size` bytes
// (at most kMaxChunkBytes). A corrupt stream, one that ends early, one that
// yields more or fewer bytes, or bytes left after its end throw InputError
// (where, "<codec> data", expected, got) with the library's reason.
std::string Decompress(Codec codec, ByteSpan in, uint64_t expected_size,
                       const std::string& where);

// Compresses `in`: bz2 with 900 kB blocks; an LZ4 frame of independent 1 MB
// blocks with a content checksum and no content size (what roslz4 requires
// to read it); zstd level 3 with a content checksum. kNone copies.
std::string Compress(Codec codec, ByteSpan in);

// CRC-32 (ISO-HDLC, zlib's): `Crc32Update(0, a + b) ==
// Crc32Update(Crc32Update(0, a), b)`.
uint32_t Crc32Update(uint32_t crc, ByteSpan bytes);

}  // namespace mmcal
