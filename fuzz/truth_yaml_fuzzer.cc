// libFuzzer target: a synthetic dataset's truth.yaml (ReadTruth)
// (docs/testing.md, "Fuzzing").
#include "datasets/truth.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      mmcal::fuzz::WriteInputFile(data, size, "truth.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] { mmcal::ReadTruth(path); });
  return 0;
}
