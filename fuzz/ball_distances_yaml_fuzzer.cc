// libFuzzer target: ball_distances.yaml (ReadBallDistances) (docs/testing.md,
// "Fuzzing").
#include "datasets/dataset_io.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      mmcal::fuzz::WriteInputFile(data, size, "ball_distances.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] { mmcal::ReadBallDistances(path); });
  return 0;
}
