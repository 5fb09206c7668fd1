#include "calib/core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <utility>
#include <vector>

#include "calib/core/input_error.h"

#include <sys/stat.h>

namespace mmcal {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void Fail(const std::string& path, const std::string& reason) {
  throw InputError(path + ": cannot write file: " + reason);
}

std::string ErrnoText(int err) { return std::strerror(err); }

// The directory a file path lives in; "." for a bare file name.
fs::path ParentDirectory(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  return parent.empty() ? fs::path(".") : parent;
}

// A clearer reason than ENOENT when the directory itself is the problem;
// empty when the directory looks fine.
std::string DirectoryProblem(const fs::path& dir) {
  std::error_code ec;
  const fs::file_status status = fs::status(dir, ec);
  if (status.type() == fs::file_type::not_found) {
    return "directory '" + dir.string() + "' does not exist";
  }
  if (ec)
    return "cannot access directory '" + dir.string() + "': " + ec.message();
  if (!fs::is_directory(status)) {
    return "'" + dir.string() + "' is not a directory";
  }
  return "";
}

// "" unless `path` exists and is neither a regular file nor a directory.
std::string SpecialFileProblem(const std::string& path) {
  std::error_code ec;
  const fs::file_status status = fs::symlink_status(path, ec);
  if (ec || !fs::exists(status) || fs::is_regular_file(status) ||
      fs::is_directory(status) || fs::is_symlink(status)) {
    return "";
  }
  return "it exists and is not a regular file (a device, FIFO or socket is "
         "not replaced)";
}

// Best effort: makes the rename itself durable. Failure here does not undo a
// completed write, so it is not reported.
void SyncDirectory(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

namespace {

// Writes and fsyncs `path + ".tmp.<pid>"`; returns its name. On failure
// nothing is left behind and InputError names `path`.
std::string WriteTemporary(const std::string& path,
                           const std::string& contents) {
  if (path.empty()) Fail(path, "empty path");
  const fs::path dir = ParentDirectory(path);
  if (const std::string problem = DirectoryProblem(dir); !problem.empty()) {
    Fail(path, problem);
  }

  // A device, FIFO or socket in the target's place would be replaced by a
  // regular file (the rename does not write through it): refuse it.
  if (const std::string problem = SpecialFileProblem(path); !problem.empty()) {
    Fail(path, problem);
  }

  const std::string tmp_path = path + ".tmp." + std::to_string(::getpid());
  const int fd =
      ::open(tmp_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) {
    const int err = errno;
    Fail(path,
         "cannot create temporary file '" + tmp_path + "': " + ErrnoText(err));
  }

  // From here on every failure closes and removes the temporary.
  auto fail_and_clean = [&](const std::string& what, int err) {
    if (fd >= 0) ::close(fd);
    ::unlink(tmp_path.c_str());
    Fail(path, what + ": " + ErrnoText(err));
  };

  const char* data = contents.data();
  size_t remaining = contents.size();
  while (remaining > 0) {
    const ssize_t n = ::write(fd, data, remaining);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      fail_and_clean("write to '" + tmp_path + "' failed", err);
    }
    data += n;
    remaining -= static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    fail_and_clean("fsync of '" + tmp_path + "' failed", err);
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp_path.c_str());
    Fail(path, "close of '" + tmp_path + "' failed: " + ErrnoText(err));
  }
  return tmp_path;
}

}  // namespace

void WriteFilesAtomically(
    const std::vector<std::pair<std::string, std::string>>& files) {
  // Every temporary first: a failure removes those already written and leaves
  // every target as it was.
  std::vector<std::string> temporaries;
  temporaries.reserve(files.size());  // no allocation between write and record
  try {
    for (const auto& [path, contents] : files) {
      temporaries.push_back(WriteTemporary(path, contents));
    }
  } catch (...) {
    for (const std::string& tmp : temporaries) ::unlink(tmp.c_str());
    throw;
  }
  // A directory in a target's place fails its rename, after the targets
  // before it were replaced: for a set, refuse it before the first rename.
  for (size_t i = 0; files.size() > 1 && i < files.size(); ++i) {
    std::error_code ec;
    if (fs::is_directory(fs::symlink_status(files[i].first, ec))) {
      for (const std::string& tmp : temporaries) ::unlink(tmp.c_str());
      Fail(files[i].first,
           "it is a directory, so the file cannot replace it (no file of "
           "the set was written)");
    }
  }
  for (size_t i = 0; i < files.size(); ++i) {
    const std::string& path = files[i].first;
    if (std::rename(temporaries[i].c_str(), path.c_str()) != 0) {
      const int err = errno;
      for (size_t k = i; k < temporaries.size(); ++k) {
        ::unlink(temporaries[k].c_str());
      }
      Fail(path,
           "rename from '" + temporaries[i] + "' failed: " + ErrnoText(err));
    }
    SyncDirectory(ParentDirectory(path));
  }
}

void WriteFileAtomically(const std::string& path, const std::string& contents) {
  WriteFilesAtomically({{path, contents}});
}

void EnsureDirectory(const std::string& dir) {
  if (dir.empty()) {
    throw InputError(
        "output directory: expected a directory path, got an "
        "empty string");
  }
  std::error_code ec;
  const fs::file_status status = fs::status(dir, ec);
  if (fs::is_directory(status)) return;
  if (fs::exists(status)) {
    throw InputError(dir +
                     ": cannot create directory: it exists and is not "
                     "a directory");
  }
  fs::create_directories(dir, ec);
  if (ec) {
    throw InputError(dir + ": cannot create directory: " + ec.message());
  }
  // create_directories reports success without creating anything for some
  // paths (e.g. a trailing "."); confirm the result.
  if (!fs::is_directory(fs::status(dir, ec))) {
    throw InputError(dir + ": cannot create directory");
  }
}

namespace {

// The longest suffix WriteTemporary adds: ".tmp." and a pid (at most 7
// digits on Linux, pid_max <= 2^22).
constexpr size_t kTemporarySuffixBytes = 12;

// Why `dir` can neither be used nor created as a directory; "" when it can.
std::string DirectoryPathProblem(const fs::path& dir) {
  for (fs::path p = dir; !p.empty(); p = p.parent_path()) {
    std::error_code ec;
    const fs::file_status status = fs::status(p, ec);
    if (status.type() != fs::file_type::not_found) {
      if (ec) return "'" + p.string() + "': " + ec.message();
      if (!fs::is_directory(status)) {
        return "'" + p.string() + "' exists and is not a directory";
      }
      return "";
    }
    if (p == p.parent_path()) break;
  }
  return "";
}

// A component longer than NAME_MAX, or "".
std::string LongComponent(const fs::path& path, size_t reserve) {
  const size_t name_max = NAME_MAX;
  for (const fs::path& part : path) {
    if (part.string().size() + reserve > name_max) {
      return "a path component of " + std::to_string(part.string().size()) +
             " bytes, longer than the " + std::to_string(name_max - reserve) +
             " allowed (NAME_MAX " + std::to_string(name_max) +
             (reserve ? ", less the temporary's suffix)" : ")");
    }
  }
  return "";
}

}  // namespace

void RequireOutputFilePath(const std::string& path) {
  if (path.empty()) Fail(path, "empty path");
  const fs::path p(path);
  if (!p.has_filename())
    Fail(path, "expected a file name, got a directory path");
  std::string problem = LongComponent(p.parent_path(), 0);
  if (problem.empty())
    problem = LongComponent(p.filename(), kTemporarySuffixBytes);
  if (!problem.empty()) Fail(path, problem);
  std::error_code ec;
  const fs::file_status status = fs::status(p, ec);
  if (fs::is_directory(status)) {
    Fail(path, "it is a directory, expected a file to write");
  }
  if (ec && status.type() != fs::file_type::not_found) Fail(path, ec.message());
  if (problem = SpecialFileProblem(path); !problem.empty()) Fail(path, problem);
  problem = DirectoryPathProblem(ParentDirectory(path));
  if (!problem.empty()) Fail(path, problem);
}

void RequireOutputDirectoryPath(const std::string& dir) {
  if (dir.empty()) {
    throw InputError(
        "output directory: expected a directory path, got an empty string");
  }
  std::string problem = LongComponent(dir, 0);
  if (problem.empty()) problem = DirectoryPathProblem(dir);
  if (!problem.empty()) {
    throw InputError(dir + ": cannot create directory: " + problem);
  }
}

void EnsureParentDirectory(const std::string& file) {
  const fs::path parent = fs::path(file).parent_path();
  if (!parent.empty()) EnsureDirectory(parent.string());
}

}  // namespace mmcal
