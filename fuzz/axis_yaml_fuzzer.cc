// libFuzzer target: axis.yaml (ReadAxisCalibrationYaml, with and without the
// usable check) (docs/testing.md, "Fuzzing").
#include "fuzz/fuzz_input.h"
#include "solvers/axis_report.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = mmcal::fuzz::WriteInputFile(data, size, "axis.yaml");
  for (const bool require_usable : {false, true}) {
    mmcal::fuzz::ExpectInputErrorOnly(
        [&] { mmcal::ReadAxisCalibrationYaml(path, require_usable); });
  }
  return 0;
}
