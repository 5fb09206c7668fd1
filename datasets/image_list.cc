#include "datasets/image_list.h"

#include <glob.h>

#include <algorithm>
#include <filesystem>

#include "calib/input_error.h"

namespace mmcal {
namespace {

bool IsImage(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" ||
         ext == ".tif" || ext == ".tiff";
}

}  // namespace

std::vector<std::string> ListImages(const std::string& dir_or_glob,
                                    const std::string& flag_name) {
  namespace fs = std::filesystem;
  std::vector<std::string> out;
  std::error_code ec;
  const bool has_wildcard =
      dir_or_glob.find_first_of("*?[") != std::string::npos;
  if (!has_wildcard) {
    if (!fs::exists(dir_or_glob, ec)) {
      throw InputError(
          "--" + flag_name + " " + dir_or_glob +
          ": no such directory (expected a directory of images or a glob)");
    }
    if (!fs::is_directory(dir_or_glob, ec)) {
      throw InputError(
          "--" + flag_name + " " + dir_or_glob +
          ": not a directory (expected a directory of images or a glob)");
    }
    for (const auto& entry : fs::directory_iterator(dir_or_glob, ec)) {
      if (entry.is_regular_file() && IsImage(entry.path()))
        out.push_back(entry.path().string());
    }
    if (ec)
      throw InputError("--" + flag_name + " " + dir_or_glob + ": " +
                       ec.message());
  } else {
    glob_t g{};
    const int rc = ::glob(dir_or_glob.c_str(), 0, nullptr, &g);
    if (rc == 0) {
      for (size_t i = 0; i < g.gl_pathc; ++i) {
        if (fs::is_regular_file(g.gl_pathv[i], ec))
          out.push_back(g.gl_pathv[i]);
      }
    }
    globfree(&g);
  }
  std::sort(out.begin(), out.end());
  if (out.empty()) {
    throw InputError(
        "--" + flag_name + " " + dir_or_glob +
        ": no images found (expected .png, .jpg, .jpeg, .bmp or .tif files)");
  }
  return out;
}

}  // namespace mmcal
