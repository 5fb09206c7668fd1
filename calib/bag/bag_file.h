// The files under the bag readers and writers (internal to calib/bag/):
// positioned reads that report a short file as a truncation at an offset,
// and an output written beside its target and renamed into place when
// complete (the bag form of calib/core/atomic_file.h, for files too large
// to hold in memory).
#pragma once

#include <cstdint>
#include <string>

namespace mmcal {

class InputFile {
 public:
  // Throws InputError "<path>: cannot open bag: <problem>".
  explicit InputFile(const std::string& path);
  ~InputFile();
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  const std::string& path() const { return path_; }
  uint64_t size() const { return size_; }

  // Reads `n` bytes at `offset` into *out. When the file ends first, throws
  // InputError(path, what, "<n> bytes at offset <o>", "the file ends at
  // <size> (truncated?)").
  void ReadAt(uint64_t offset, uint64_t n, std::string* out,
              const std::string& what) const;

 private:
  std::string path_;
  int fd_ = -1;
  uint64_t size_ = 0;
};

class OutputFile {
 public:
  // Writes to "<path>.tmp.<pid>" (InputError if it cannot be created).
  explicit OutputFile(const std::string& path);
  // Removes the temporary unless Commit ran.
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  // Appends (buffered).
  void Write(const std::string& bytes);
  // Overwrites bytes already written (a header completed at the end).
  void WriteAt(uint64_t offset, const std::string& bytes);
  // Bytes written so far.
  uint64_t offset() const { return offset_; }
  // Flushes, fsyncs and renames the temporary over the path.
  void Commit();

 private:
  void Flush();
  [[noreturn]] void Fail(const std::string& what) const;

  std::string path_;
  std::string temp_;
  int fd_ = -1;
  std::string buffer_;
  uint64_t offset_ = 0;
  bool committed_ = false;
};

}  // namespace mmcal
