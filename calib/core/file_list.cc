#include "calib/core/file_list.h"

#include <glob.h>

#include <algorithm>
#include <cctype>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

bool IsImage(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" ||
         ext == ".tif" || ext == ".tiff";
}

}  // namespace

std::vector<std::string> ListFiles(const std::string& dir_or_glob,
                                   const std::string& flag_name,
                                   const FileKind& kind) {
  namespace fs = std::filesystem;
  const std::string flag = "--" + flag_name + " " + dir_or_glob;
  std::vector<std::string> out;
  std::error_code ec;
  if (dir_or_glob.find_first_of("*?[") == std::string::npos) {
    if (!fs::exists(dir_or_glob, ec)) {
      throw InputError(flag + ": no such directory (expected " + kind.dir_hint +
                       ")");
    }
    if (!fs::is_directory(dir_or_glob, ec)) {
      throw InputError(flag + ": not a directory (expected " + kind.dir_hint +
                       ")");
    }
    for (const auto& entry : fs::directory_iterator(dir_or_glob, ec)) {
      if (entry.is_regular_file() && kind.accept(entry.path())) {
        out.push_back(entry.path().string());
      }
    }
    if (ec) throw InputError(flag + ": " + ec.message());
  } else {
    glob_t g{};
    if (::glob(dir_or_glob.c_str(), 0, nullptr, &g) == 0) {
      for (size_t i = 0; i < g.gl_pathc; ++i) {
        if (fs::is_regular_file(g.gl_pathv[i], ec)) {
          out.push_back(g.gl_pathv[i]);
        }
      }
    }
    globfree(&g);
  }
  if (out.empty()) {
    throw InputError(flag + ": no " + kind.plural + " found (expected " +
                     kind.suffixes + ")");
  }
  NaturalSort(&out);
  return out;
}

std::vector<std::string> ListImages(const std::string& dir_or_glob,
                                    const std::string& flag_name) {
  return ListFiles(dir_or_glob, flag_name,
                   {"images", "a directory of images or a glob",
                    ".png, .jpg, .jpeg, .bmp or .tif files", IsImage});
}

bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i]));
    const bool db = std::isdigit(static_cast<unsigned char>(b[j]));
    if (da && db) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie])))
        ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je])))
        ++je;
      std::string na = a.substr(i, ie - i), nb = b.substr(j, je - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if ((a.size() - i) != (b.size() - j)) return a.size() - i < b.size() - j;
  return a < b;  // equal up to leading zeros: any fixed order
}

void NaturalSort(std::vector<std::string>* paths) {
  std::sort(paths->begin(), paths->end(), NaturalLess);
}

}  // namespace mmcal
