// libFuzzer target: the dataset index dataset.yaml: ReadDatasetInfo, then
// ReadDatasetLayout over a folder holding only that file (every declared part
// is then missing, which it must report) (docs/testing.md, "Fuzzing").
#include "datasets/dataset_io.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      mmcal::fuzz::WriteInputFile(data, size, "dataset.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] { mmcal::ReadDatasetInfo(path); });
  mmcal::fuzz::ExpectInputErrorOnly(
      [&] { mmcal::ReadDatasetLayout(mmcal::fuzz::InputDir().string()); });
  return 0;
}
