// libFuzzer target: the lidar sweep file (.sweep, ParseSweep) (docs/testing.md,
// "Fuzzing").
#include "calib/lidar/sweep.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes = mmcal::fuzz::Bytes(data, size);
  mmcal::fuzz::ExpectInputErrorOnly(
      [&] { mmcal::ParseSweep(bytes, "fuzz.sweep"); });
  return 0;
}
