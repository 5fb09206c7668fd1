// The point cloud targets' shared step (docs/testing.md, "Fuzzing"): one
// decoder of calib/cloud/point_cloud_io.h over the input, once keeping and
// once dropping non-finite points (PointCloudReadOptions).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "calib/cloud/point_cloud_io.h"
#include "fuzz/fuzz_input.h"

namespace mmcal::fuzz {

using CloudDecoder = PointCloud (*)(const std::string& bytes,
                                    const std::string& file,
                                    const PointCloudReadOptions& options,
                                    PointCloudFileInfo* info);

inline void DecodeBothWays(const std::string& bytes, const std::string& file,
                           CloudDecoder decode) {
  for (const bool drop : {false, true}) {
    PointCloudReadOptions options;
    options.drop_non_finite_points = drop;
    PointCloudFileInfo info;
    ExpectInputErrorOnly([&] { decode(bytes, file, options, &info); });
  }
}

}  // namespace mmcal::fuzz
