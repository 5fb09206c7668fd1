#include "calib/bag/byte_io.h"

#include <cstring>
#include <utility>

#include <glog/logging.h>

#include "calib/core/input_error.h"

namespace mmcal {

ByteSpan ByteSpan::Sub(size_t offset, size_t n) const {
  CHECK_LE(offset, size);
  CHECK_LE(n, size - offset);
  return ByteSpan(data + offset, n);
}

uint32_t LoadU32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) |
         (static_cast<uint32_t>(p[3]) << 24);
}

uint64_t LoadU64(const uint8_t* p) {
  return static_cast<uint64_t>(LoadU32(p)) |
         (static_cast<uint64_t>(LoadU32(p + 4)) << 32);
}

ByteReader::ByteReader(ByteSpan bytes, std::string where, uint64_t base_offset)
    : bytes_(bytes), where_(std::move(where)), base_offset_(base_offset) {}

void ByteReader::Fail(const std::string& field, const std::string& expected,
                      const std::string& got) const {
  throw InputError(where_, field + " at offset " + std::to_string(Offset()),
                   expected, got);
}

const uint8_t* ByteReader::Take(size_t n, const char* field) {
  if (n > remaining()) {
    Fail(field, std::to_string(n) + " bytes",
         "only " + std::to_string(remaining()) + " left");
  }
  const uint8_t* p = bytes_.data + pos_;
  pos_ += n;
  return p;
}

uint8_t ByteReader::U8(const char* field) { return *Take(1, field); }

uint16_t ByteReader::U16(const char* field) {
  const uint8_t* p = Take(2, field);
  return static_cast<uint16_t>(p[0] | (p[1] << 8));
}

uint32_t ByteReader::U32(const char* field) { return LoadU32(Take(4, field)); }

uint64_t ByteReader::U64(const char* field) { return LoadU64(Take(8, field)); }

int32_t ByteReader::I32(const char* field) {
  return static_cast<int32_t>(U32(field));
}

float ByteReader::F32(const char* field) {
  const uint32_t bits = U32(field);
  float v;
  std::memcpy(&v, &bits, sizeof(v));
  return v;
}

double ByteReader::F64(const char* field) {
  const uint64_t bits = U64(field);
  double v;
  std::memcpy(&v, &bits, sizeof(v));
  return v;
}

ByteSpan ByteReader::Bytes(uint64_t n, const char* field) {
  if (n > remaining()) {
    Fail(field, std::to_string(n) + " bytes",
         "only " + std::to_string(remaining()) + " left");
  }
  const uint8_t* p = Take(static_cast<size_t>(n), field);
  return ByteSpan(p, static_cast<size_t>(n));
}

std::string ByteReader::String32(const char* field) {
  const uint32_t n = U32(field);
  return Bytes(n, field).ToString();
}

void ByteReader::Align(size_t alignment, size_t origin, const char* field) {
  CHECK_GE(pos_, origin);
  const size_t misalignment = (pos_ - origin) % alignment;
  if (misalignment != 0) Take(alignment - misalignment, field);
}

void ByteReader::RequireElements(uint64_t count, uint64_t element_bytes,
                                 const char* field) const {
  // count <= remaining / element_bytes, without overflowing the product.
  if (element_bytes != 0 && count > remaining() / element_bytes) {
    Fail(field,
         std::to_string(count) + " elements of " +
             std::to_string(element_bytes) + " bytes",
         "only " + std::to_string(remaining()) + " bytes left");
  }
}

void ByteWriter::U16(uint16_t v) {
  U8(static_cast<uint8_t>(v));
  U8(static_cast<uint8_t>(v >> 8));
}

void ByteWriter::U32(uint32_t v) {
  for (int i = 0; i < 4; ++i) U8(static_cast<uint8_t>(v >> (8 * i)));
}

void ByteWriter::U64(uint64_t v) {
  for (int i = 0; i < 8; ++i) U8(static_cast<uint8_t>(v >> (8 * i)));
}

void ByteWriter::F32(float v) {
  uint32_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  U32(bits);
}

void ByteWriter::F64(double v) {
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  U64(bits);
}

void ByteWriter::Bytes(ByteSpan bytes) {
  if (bytes.size > 0) {
    out_->append(reinterpret_cast<const char*>(bytes.data), bytes.size);
  }
}

void ByteWriter::String32(const std::string& s) {
  CHECK_LE(s.size(), 0xffffffffu);
  U32(static_cast<uint32_t>(s.size()));
  out_->append(s);
}

void ByteWriter::Align(size_t alignment, size_t origin) {
  CHECK_GE(out_->size(), origin);
  while ((out_->size() - origin) % alignment != 0) U8(0);
}

void ByteWriter::PatchU32(size_t pos, uint32_t v) {
  CHECK_LE(pos + 4, out_->size());
  for (int i = 0; i < 4; ++i) {
    (*out_)[pos + i] = static_cast<char>(static_cast<uint8_t>(v >> (8 * i)));
  }
}

}  // namespace mmcal
