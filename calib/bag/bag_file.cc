#include "calib/bag/bag_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/input_file.h"

#include <sys/stat.h>

namespace mmcal {

InputFile::InputFile(const std::string& path) : path_(path) {
  RequireInputFile(path, "bag");
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  struct stat st;
  if (fd_ < 0 || ::fstat(fd_, &st) != 0) {
    const std::string reason = std::strerror(errno);
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    throw InputError(path + ": cannot open bag: " + reason);
  }
  size_ = static_cast<uint64_t>(st.st_size);
}

InputFile::~InputFile() {
  if (fd_ >= 0) ::close(fd_);
}

void InputFile::ReadAt(uint64_t offset, uint64_t n, std::string* out,
                       const std::string& what) const {
  if (offset > size_ || n > size_ - offset) {
    throw InputError(
        path_, what,
        std::to_string(n) + " bytes at offset " + std::to_string(offset),
        "the file ends at " + std::to_string(size_) + " (truncated?)");
  }
  out->resize(static_cast<size_t>(n));
  size_t done = 0;
  while (done < n) {
    const ssize_t got = ::pread(fd_, &(*out)[done], n - done,
                                static_cast<off_t>(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) {
      throw InputError(
          path_, what,
          std::to_string(n) + " bytes at offset " + std::to_string(offset),
          got < 0 ? std::string(std::strerror(errno))
                  : "the file ends early (changed while read?)");
    }
    done += static_cast<size_t>(got);
  }
}

OutputFile::OutputFile(const std::string& path) : path_(path) {
  RequireOutputFilePath(path);
  EnsureParentDirectory(path);
  temp_ = path + ".tmp." + std::to_string(::getpid());
  fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd_ < 0) Fail("cannot create " + temp_);
}

OutputFile::~OutputFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) ::unlink(temp_.c_str());
}

void OutputFile::Fail(const std::string& what) const {
  throw InputError(path_ + ": cannot write file: " + what + ": " +
                   std::strerror(errno));
}

void OutputFile::Write(const std::string& bytes) {
  buffer_.append(bytes);
  offset_ += bytes.size();
  if (buffer_.size() >= (1u << 20)) Flush();
}

void OutputFile::Flush() {
  size_t done = 0;
  while (done < buffer_.size()) {
    const ssize_t n =
        ::write(fd_, buffer_.data() + done, buffer_.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) Fail("write");
    done += static_cast<size_t>(n);
  }
  buffer_.clear();
}

void OutputFile::WriteAt(uint64_t offset, const std::string& bytes) {
  Flush();
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::pwrite(fd_, bytes.data() + done, bytes.size() - done,
                               static_cast<off_t>(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) Fail("write");
    done += static_cast<size_t>(n);
  }
}

void OutputFile::Commit() {
  Flush();
  if (::fsync(fd_) != 0) Fail("fsync");
  if (::close(fd_) != 0) {
    fd_ = -1;
    Fail("close");
  }
  fd_ = -1;
  if (std::rename(temp_.c_str(), path_.c_str()) != 0) Fail("rename");
  committed_ = true;
}

}  // namespace mmcal
