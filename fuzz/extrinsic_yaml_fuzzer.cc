// libFuzzer target: extrinsic.yaml (ReadExtrinsicYaml) (docs/testing.md,
// "Fuzzing").
#include "fuzz/fuzz_input.h"
#include "solvers/extrinsic_report.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      mmcal::fuzz::WriteInputFile(data, size, "extrinsic.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] { mmcal::ReadExtrinsicYaml(path); });
  return 0;
}
