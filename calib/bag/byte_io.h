// Little-endian reading and writing of the bag containers' records and of
// the messages inside them (docs/bags.md). Every read is checked against the
// bytes that are there before it is made: a field that runs past the end
// throws InputError naming where the bytes came from (the file and the
// record, or the topic), the field, the offset, and how many bytes were
// expected and how many were left. No read allocates from a length that has
// not been checked against the bytes left.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace mmcal {

// A view of bytes owned elsewhere (a chunk's buffer, a row of a database).
struct ByteSpan {
  const uint8_t* data = nullptr;
  size_t size = 0;

  ByteSpan() = default;
  ByteSpan(const uint8_t* bytes, size_t n) : data(bytes), size(n) {}
  explicit ByteSpan(const std::string& bytes)
      : data(reinterpret_cast<const uint8_t*>(bytes.data())),
        size(bytes.size()) {}

  // The `n` bytes from `offset`; CHECKs that they are inside this span.
  ByteSpan Sub(size_t offset, size_t n) const;
  std::string ToString() const {
    return std::string(reinterpret_cast<const char*>(data), size);
  }
};

// Reads fields in order from a span. `where` names the span in messages
// ("scan.bag: chunk record at offset 4109"); the offsets in messages are
// `base_offset` plus the position in the span, so that they can be offsets
// in the file.
class ByteReader {
 public:
  ByteReader(ByteSpan bytes, std::string where, uint64_t base_offset = 0);

  size_t position() const { return pos_; }
  size_t remaining() const { return bytes_.size - pos_; }
  bool AtEnd() const { return pos_ == bytes_.size; }
  const std::string& where() const { return where_; }
  uint64_t Offset() const { return base_offset_ + pos_; }

  uint8_t U8(const char* field);
  uint16_t U16(const char* field);
  uint32_t U32(const char* field);
  uint64_t U64(const char* field);
  int32_t I32(const char* field);
  float F32(const char* field);
  double F64(const char* field);
  // The next `n` bytes, after checking that there are `n` left.
  ByteSpan Bytes(uint64_t n, const char* field);
  // A uint32 length, then that many bytes.
  std::string String32(const char* field);
  // Skips to the next multiple of `alignment` counted from `origin`
  // (CDR aligns from the start of the payload, after its 4-byte header).
  void Align(size_t alignment, size_t origin, const char* field);
  // Checks that `count` elements of `element_bytes` each fit in what is left.
  void RequireElements(uint64_t count, uint64_t element_bytes,
                       const char* field) const;

  // Throws InputError(where, field + " at offset N", expected, got).
  [[noreturn]] void Fail(const std::string& field, const std::string& expected,
                         const std::string& got) const;

 private:
  const uint8_t* Take(size_t n, const char* field);

  ByteSpan bytes_;
  std::string where_;
  uint64_t base_offset_;
  size_t pos_ = 0;
};

// Appends little-endian fields to a string.
class ByteWriter {
 public:
  explicit ByteWriter(std::string* out) : out_(out) {}

  size_t size() const { return out_->size(); }
  void U8(uint8_t v) { out_->push_back(static_cast<char>(v)); }
  void U16(uint16_t v);
  void U32(uint32_t v);
  void U64(uint64_t v);
  void I32(int32_t v) { U32(static_cast<uint32_t>(v)); }
  void F32(float v);
  void F64(double v);
  void Bytes(ByteSpan bytes);
  void Bytes(const std::string& bytes) { out_->append(bytes); }
  // A uint32 length, then the bytes.
  void String32(const std::string& s);
  // Zero bytes up to the next multiple of `alignment` counted from `origin`.
  void Align(size_t alignment, size_t origin);
  // Overwrites 4 bytes at `pos` (a length written before its content).
  void PatchU32(size_t pos, uint32_t v);

 private:
  std::string* out_;
};

// Little-endian loads from raw bytes that the caller has checked are there.
uint32_t LoadU32(const uint8_t* p);
uint64_t LoadU64(const uint8_t* p);

}  // namespace mmcal
