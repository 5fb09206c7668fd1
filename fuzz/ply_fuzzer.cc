// libFuzzer target: PLY clouds, every reader of one: DecodePly (both
// non-finite point options), the header parser and the reference cloud's
// fixed layout (datasets/reference_cloud.h).
#include "datasets/reference_cloud.h"
#include "fuzz/cloud_decode.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes = mmcal::fuzz::Bytes(data, size);
  mmcal::fuzz::DecodeBothWays(bytes, "fuzz.ply", mmcal::DecodePly);
  mmcal::fuzz::ExpectInputErrorOnly(
      [&] { mmcal::ParsePlyHeader(bytes, "fuzz.ply"); });
  mmcal::fuzz::ExpectInputErrorOnly(
      [&] { mmcal::ParsePly(bytes, "reference.ply"); });
  return 0;
}
