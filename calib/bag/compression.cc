#include "calib/bag/compression.h"

#include <bzlib.h>
#include <zstd.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <memory>

#include <glog/logging.h>

#include "calib/core/input_error.h"

#include <lz4frame.h>

namespace mmcal {
namespace {

// The output of a decompression: grows (doubling) with what the stream
// produces, up to the declared size plus one byte, so that a stream that
// yields more than it declared is caught without writing past the buffer.
class GrowingOutput {
 public:
  GrowingOutput(uint64_t expected, size_t input_bytes)
      : expected_(expected), limit_(expected + 1) {
    const uint64_t first = std::max<uint64_t>(64 * 1024, 4 * input_bytes);
    out_.resize(static_cast<size_t>(std::min(limit_, first)));
  }
  // Room for more output; false when the buffer is at its limit and full.
  bool MakeRoom() {
    if (produced_ < out_.size()) return true;
    if (out_.size() >= limit_) return false;
    out_.resize(
        static_cast<size_t>(std::min<uint64_t>(limit_, 2 * out_.size())));
    return true;
  }
  char* next() { return &out_[produced_]; }
  size_t available() const { return out_.size() - produced_; }
  void Advance(size_t n) { produced_ += n; }
  uint64_t produced() const { return produced_; }
  bool Overflowed() const { return produced_ > expected_; }
  std::string Take() {
    out_.resize(static_cast<size_t>(produced_));
    return std::move(out_);
  }

 private:
  uint64_t expected_;
  uint64_t limit_;
  uint64_t produced_ = 0;
  std::string out_;
};

[[noreturn]] void Corrupt(Codec codec, const std::string& where,
                          uint64_t expected, const std::string& got) {
  throw InputError(where, std::string(CodecName(codec)) + " data",
                   "a valid " + std::string(CodecName(codec)) + " stream of " +
                       std::to_string(expected) + " bytes once decompressed",
                   got);
}

// Checks the decompressed size against the declared one.
std::string Finish(Codec codec, GrowingOutput* out, uint64_t expected,
                   const std::string& where) {
  if (out->Overflowed()) {
    Corrupt(codec, where, expected, "more than that");
  }
  if (out->produced() != expected) {
    Corrupt(codec, where, expected, std::to_string(out->produced()) + " bytes");
  }
  return out->Take();
}

std::string DecompressBz2(ByteSpan in, uint64_t expected,
                          const std::string& where) {
  bz_stream s;
  std::memset(&s, 0, sizeof(s));
  CHECK_EQ(BZ2_bzDecompressInit(&s, 0, 0), BZ_OK);
  std::unique_ptr<bz_stream, int (*)(bz_stream*)> guard(&s,
                                                        BZ2_bzDecompressEnd);
  s.next_in = const_cast<char*>(reinterpret_cast<const char*>(in.data));
  s.avail_in = static_cast<unsigned int>(in.size);
  GrowingOutput out(expected, in.size);
  for (;;) {
    if (!out.MakeRoom())
      Corrupt(Codec::kBz2, where, expected, "more than that");
    const size_t room = std::min<size_t>(out.available(), 1u << 30);
    s.next_out = out.next();
    s.avail_out = static_cast<unsigned int>(room);
    const int ret = BZ2_bzDecompress(&s);
    out.Advance(room - s.avail_out);
    if (ret == BZ_STREAM_END) break;
    if (ret != BZ_OK) {
      Corrupt(Codec::kBz2, where, expected,
              "libbz2 error " + std::to_string(ret) + " after " +
                  std::to_string(out.produced()) + " bytes");
    }
    if (s.avail_in == 0 && s.avail_out > 0) {
      Corrupt(Codec::kBz2, where, expected,
              "a stream that ends early, after " +
                  std::to_string(out.produced()) + " bytes");
    }
  }
  if (s.avail_in != 0) {
    Corrupt(Codec::kBz2, where, expected,
            std::to_string(s.avail_in) + " bytes after the end of the stream");
  }
  return Finish(Codec::kBz2, &out, expected, where);
}

std::string DecompressLz4(ByteSpan in, uint64_t expected,
                          const std::string& where) {
  LZ4F_dctx* dctx = nullptr;
  CHECK(!LZ4F_isError(LZ4F_createDecompressionContext(&dctx, LZ4F_VERSION)));
  std::unique_ptr<LZ4F_dctx, LZ4F_errorCode_t (*)(LZ4F_dctx*)> guard(
      dctx, LZ4F_freeDecompressionContext);
  GrowingOutput out(expected, in.size);
  size_t consumed = 0;
  size_t hint = 1;  // 0 once a frame has ended
  while (consumed < in.size || hint != 0) {
    if (!out.MakeRoom())
      Corrupt(Codec::kLz4Frame, where, expected, "more than that");
    size_t dst_size = out.available();
    size_t src_size = in.size - consumed;
    hint = LZ4F_decompress(dctx, out.next(), &dst_size, in.data + consumed,
                           &src_size, nullptr);
    if (LZ4F_isError(hint)) {
      Corrupt(Codec::kLz4Frame, where, expected,
              std::string("liblz4: ") + LZ4F_getErrorName(hint) + " after " +
                  std::to_string(out.produced()) + " bytes");
    }
    consumed += src_size;
    out.Advance(dst_size);
    if (src_size == 0 && dst_size == 0 && consumed < in.size) {
      Corrupt(Codec::kLz4Frame, where, expected,
              "a frame the decoder makes no progress in, after " +
                  std::to_string(out.produced()) + " bytes");
    }
    if (hint != 0 && consumed == in.size && dst_size == 0) {
      Corrupt(Codec::kLz4Frame, where, expected,
              "a frame that ends early, after " +
                  std::to_string(out.produced()) + " bytes");
    }
  }
  return Finish(Codec::kLz4Frame, &out, expected, where);
}

std::string DecompressZstd(ByteSpan in, uint64_t expected,
                           const std::string& where) {
  std::unique_ptr<ZSTD_DCtx, size_t (*)(ZSTD_DCtx*)> dctx(ZSTD_createDCtx(),
                                                          ZSTD_freeDCtx);
  CHECK(dctx != nullptr);
  GrowingOutput out(expected, in.size);
  ZSTD_inBuffer input{in.data, in.size, 0};
  size_t ret = 1;  // 0 once a frame has ended
  while (input.pos < input.size || ret != 0) {
    if (!out.MakeRoom())
      Corrupt(Codec::kZstd, where, expected, "more than that");
    ZSTD_outBuffer output{out.next(), out.available(), 0};
    const size_t in_before = input.pos;
    ret = ZSTD_decompressStream(dctx.get(), &output, &input);
    if (ZSTD_isError(ret)) {
      Corrupt(Codec::kZstd, where, expected,
              std::string("libzstd: ") + ZSTD_getErrorName(ret) + " after " +
                  std::to_string(out.produced()) + " bytes");
    }
    out.Advance(output.pos);
    if (input.pos == in_before && output.pos == 0 && input.pos < input.size) {
      Corrupt(Codec::kZstd, where, expected,
              "a frame the decoder makes no progress in, after " +
                  std::to_string(out.produced()) + " bytes");
    }
    // With all the input read and room left in the output, the decoder has
    // flushed everything it could: a frame still open has been cut short.
    if (ret != 0 && input.pos == input.size && output.pos < output.size) {
      Corrupt(Codec::kZstd, where, expected,
              "a frame that ends early, after " +
                  std::to_string(out.produced()) + " bytes");
    }
  }
  return Finish(Codec::kZstd, &out, expected, where);
}

std::string CompressBz2(ByteSpan in) {
  CHECK_LE(in.size, kMaxChunkBytes);
  unsigned int out_size =
      static_cast<unsigned int>(in.size + in.size / 100 + 600);
  std::string out(out_size, '\0');
  const int ret = BZ2_bzBuffToBuffCompress(
      &out[0], &out_size,
      const_cast<char*>(reinterpret_cast<const char*>(in.data)),
      static_cast<unsigned int>(in.size), 9, 0, 30);
  CHECK_EQ(ret, BZ_OK) << "BZ2_bzBuffToBuffCompress";
  out.resize(out_size);
  return out;
}

std::string CompressLz4(ByteSpan in) {
  LZ4F_preferences_t prefs;
  std::memset(&prefs, 0, sizeof(prefs));
  prefs.frameInfo.blockSizeID = LZ4F_max1MB;
  prefs.frameInfo.blockMode = LZ4F_blockIndependent;
  prefs.frameInfo.contentChecksumFlag = LZ4F_contentChecksumEnabled;
  std::string out(LZ4F_compressFrameBound(in.size, &prefs), '\0');
  const size_t n =
      LZ4F_compressFrame(&out[0], out.size(), in.data, in.size, &prefs);
  CHECK(!LZ4F_isError(n)) << LZ4F_getErrorName(n);
  out.resize(n);
  return out;
}

std::string CompressZstd(ByteSpan in) {
  std::unique_ptr<ZSTD_CCtx, size_t (*)(ZSTD_CCtx*)> cctx(ZSTD_createCCtx(),
                                                          ZSTD_freeCCtx);
  CHECK(cctx != nullptr);
  // A content checksum, so that a corrupt frame fails in the decoder.
  ZSTD_CCtx_setParameter(cctx.get(), ZSTD_c_compressionLevel, 3);
  ZSTD_CCtx_setParameter(cctx.get(), ZSTD_c_checksumFlag, 1);
  std::string out(ZSTD_compressBound(in.size), '\0');
  const size_t n =
      ZSTD_compress2(cctx.get(), &out[0], out.size(), in.data, in.size);
  CHECK(!ZSTD_isError(n)) << ZSTD_getErrorName(n);
  out.resize(n);
  return out;
}

std::array<uint32_t, 256> Crc32Table() {
  std::array<uint32_t, 256> table{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    table[i] = c;
  }
  return table;
}

}  // namespace

const char* CodecName(Codec codec) {
  switch (codec) {
    case Codec::kNone:
      return "none";
    case Codec::kBz2:
      return "bz2";
    case Codec::kLz4Frame:
      return "lz4";
    case Codec::kZstd:
      return "zstd";
  }
  return "?";
}

std::string Decompress(Codec codec, ByteSpan in, uint64_t expected_size,
                       const std::string& where) {
  if (expected_size > kMaxChunkBytes) {
    throw InputError(where, "uncompressed size",
                     "at most " + std::to_string(kMaxChunkBytes) + " bytes",
                     std::to_string(expected_size));
  }
  if (codec == Codec::kNone) {
    if (in.size != expected_size) {
      throw InputError(where, "uncompressed size",
                       std::to_string(in.size) + " (the bytes stored)",
                       std::to_string(expected_size));
    }
    return in.ToString();
  }
  if (in.size == 0 && expected_size == 0) return std::string();
  switch (codec) {
    case Codec::kBz2:
      return DecompressBz2(in, expected_size, where);
    case Codec::kLz4Frame:
      return DecompressLz4(in, expected_size, where);
    case Codec::kZstd:
      return DecompressZstd(in, expected_size, where);
    case Codec::kNone:
      break;
  }
  LOG(FATAL) << "unreachable";
}

std::string Compress(Codec codec, ByteSpan in) {
  switch (codec) {
    case Codec::kNone:
      return in.ToString();
    case Codec::kBz2:
      return CompressBz2(in);
    case Codec::kLz4Frame:
      return CompressLz4(in);
    case Codec::kZstd:
      return CompressZstd(in);
  }
  LOG(FATAL) << "unreachable";
}

uint32_t Crc32Update(uint32_t crc, ByteSpan bytes) {
  static const std::array<uint32_t, 256> table = Crc32Table();
  uint32_t c = ~crc;
  for (size_t i = 0; i < bytes.size; ++i) {
    c = table[(c ^ bytes.data[i]) & 0xff] ^ (c >> 8);
  }
  return ~c;
}

}  // namespace mmcal
