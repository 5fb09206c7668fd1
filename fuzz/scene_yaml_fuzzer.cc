// libFuzzer target: the scene file (LoadSceneConfig, with the geometry checks)
// (docs/testing.md, "Fuzzing").
#include "datasets/scene_config.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      mmcal::fuzz::WriteInputFile(data, size, "scene.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] { mmcal::LoadSceneConfig(path); });
  return 0;
}
