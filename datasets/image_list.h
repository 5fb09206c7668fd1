// Lists the images of a capture: a directory (every .png .jpg .jpeg .bmp
// .tif .tiff in it, sorted by name) or a glob pattern ("left/*.png").
#pragma once

#include <string>
#include <vector>

namespace mmcal {

// Throws InputError naming `flag_name` and the path for a missing directory,
// a glob that matches nothing, or a directory holding no images.
std::vector<std::string> ListImages(const std::string& dir_or_glob,
                                    const std::string& flag_name);

}  // namespace mmcal
