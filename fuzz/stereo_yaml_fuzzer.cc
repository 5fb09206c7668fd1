// libFuzzer target: a stereo calibration file as colorize and the later stages
// read it: ReadStereoRigFile (an mmcal stereo.yaml or an OpenCV stereo YAML
// through cv::FileStorage, told apart by content), then stereo.yaml's
// uncertainty block (docs/testing.md, "Fuzzing").
#include "calib/io/yaml_util.h"
#include "fuzz/fuzz_input.h"
#include "solvers/covariance_yaml.h"
#include "solvers/stereo_report.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      mmcal::fuzz::WriteInputFile(data, size, "stereo.yaml");
  mmcal::fuzz::ExpectInputErrorOnly([&] {
    mmcal::ReadStereoRigFile(path);
    if (mmcal::IsOpenCvStereoYaml(path)) return;
    const mmcal::YamlMapReader doc(
        path, mmcal::LoadYamlFile(path, "an mmcal stereo.yaml"), "");
    if (doc.Has("uncertainty")) {
      mmcal::ReadCovarianceReport(doc.Node("uncertainty"), path, "uncertainty",
                                  "variance_factor_px2");
    }
  });
  return 0;
}
