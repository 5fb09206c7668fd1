// libFuzzer target: the rig file (LoadRig) (docs/testing.md, "Fuzzing").
#include "datasets/rig_config.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = mmcal::fuzz::WriteInputFile(data, size, "rig.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] { mmcal::LoadRig(path); });
  return 0;
}
