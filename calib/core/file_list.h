// Listing the input files of a capture: a directory (the files of it that a
// predicate accepts) or a glob pattern ("left/*.png"), in natural name order
// (digit runs compared as numbers: "S2" before "S10", "board_007" before
// "board_010"), so that two lists made the same way pair by index.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace mmcal {

// What ListFiles looks for, for its messages.
struct FileKind {
  std::string plural;    // "images", "clouds"
  std::string dir_hint;  // "a directory of images or a glob"
  std::string suffixes;  // ".png, .jpg, .jpeg, .bmp or .tif files"
  std::function<bool(const std::filesystem::path&)> accept;  // in a directory
};

// Throws InputError naming `--flag_name` and the path for a missing path, a
// path that is not a directory (without wildcards), or no file found. Glob
// matches are taken as they are (regular files only).
std::vector<std::string> ListFiles(const std::string& dir_or_glob,
                                   const std::string& flag_name,
                                   const FileKind& kind);

// The images (.png .jpg .jpeg .bmp .tif .tiff, any case) of a directory or
// glob, as ListFiles.
std::vector<std::string> ListImages(const std::string& dir_or_glob,
                                    const std::string& flag_name);

// Name order with digit runs compared as numbers ("S2" < "S10").
bool NaturalLess(const std::string& a, const std::string& b);
void NaturalSort(std::vector<std::string>* paths);

}  // namespace mmcal
