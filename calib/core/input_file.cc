#include "calib/core/input_file.h"

#include <unistd.h>

#include <filesystem>
#include <system_error>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// The status of `path`, or the system's reason it cannot be examined.
fs::file_status StatusOf(const std::string& path, std::string* problem) {
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  problem->clear();
  if (path.empty()) {
    *problem = "empty path";
  } else if (status.type() == fs::file_type::not_found) {
    *problem = "no such file or directory";
  } else if (ec) {
    *problem = ec.message();
  }
  return status;
}

}  // namespace

std::string InputFileProblem(const std::string& path) {
  std::string problem;
  const fs::file_status status = StatusOf(path, &problem);
  if (!problem.empty()) return problem;
  if (fs::is_directory(status)) return "is a directory, expected a file";
  if (!fs::is_regular_file(status)) return "not a regular file";
  if (::access(path.c_str(), R_OK) != 0) return "not readable";
  return "";
}

void RequireInputFile(const std::string& path, const std::string& what) {
  const std::string problem = InputFileProblem(path);
  if (!problem.empty()) {
    throw InputError(path + ": cannot open " + what + ": " + problem);
  }
}

std::string InputDirectoryProblem(const std::string& path) {
  std::string problem;
  const fs::file_status status = StatusOf(path, &problem);
  if (!problem.empty()) return problem;
  if (!fs::is_directory(status)) return "not a directory";
  return "";
}

bool IsDirectoryNoThrow(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(fs::status(path, ec));
}

}  // namespace mmcal
