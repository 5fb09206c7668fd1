// libFuzzer target: XYZ text clouds (DecodeXyz, both non-finite point
// options).
#include "fuzz/cloud_decode.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mmcal::fuzz::DecodeBothWays(mmcal::fuzz::Bytes(data, size), "fuzz.xyz",
                              mmcal::DecodeXyz);
  return 0;
}
