// libFuzzer target: the board target file (LoadTargetSpec) (docs/testing.md,
// "Fuzzing").
#include "calib/camera/target.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      mmcal::fuzz::WriteInputFile(data, size, "target.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] { mmcal::LoadTargetSpec(path); });
  return 0;
}
