// run.yaml of a chain that failed at its extrinsic stage, and the report
// of a run folder holding it: the failed stage named with its message, the
// stages it did not reach skipped, the rest still drawn.
#include "pipeline/run_summary.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "report/run_report.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

ChainResult FailedAtTheExtrinsic() {
  ChainResult r;
  r.status = 3;
  r.failed_stage = "extrinsic";
  r.message = "matching: 2 balls in the cloud, at least 3 needed";
  r.stereo_ran = true;
  r.stage_times_s = {{"stereo calibration", 10.5},
                     {"axis-offset calibration", 4.25},
                     {"lidar-camera extrinsic", 1.0}};
  r.total_s = 15.75;
  r.options.paper_mode_too = false;
  return r;
}

TEST(RunSummaryYaml, NamesTheFailedStageAndSkipsTheRest) {
  const YAML::Node y = YAML::Load(RunSummaryYaml(FailedAtTheExtrinsic(), "DS"));
  EXPECT_EQ(y["format"].as<std::string>(), kRunFormatName);
  EXPECT_EQ(y["status"].as<int>(), 3);
  EXPECT_EQ(y["dataset"].as<std::string>(), "DS");
  ASSERT_EQ(y["stages"].size(), 5u);
  EXPECT_EQ(y["stages"][0]["status"].as<std::string>(), "ok");
  EXPECT_DOUBLE_EQ(y["stages"][1]["time_s"].as<double>(), 4.25);
  EXPECT_EQ(y["stages"][2]["status"].as<std::string>(), "failed");
  EXPECT_NE(y["stages"][2]["message"].as<std::string>().find("at least 3"),
            std::string::npos);
  EXPECT_EQ(y["stages"][3]["name"].as<std::string>(), "colour and evaluate");
  EXPECT_EQ(y["stages"][3]["status"].as<std::string>(), "skipped");
  EXPECT_EQ(y["stages"][4]["message"].as<std::string>(), "not asked");
  // No method got to its colouring: no results row.
  EXPECT_EQ(y["results"].size(), 0u);
}

TEST(RunSummaryYaml, TheReportOfAFailedRunSaysWhichAndWhy) {
  const fs::path dir = fs::temp_directory_path() /
                       ("mmcal_run_summary_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "run.yaml")
      << RunSummaryYaml(FailedAtTheExtrinsic(), "DS");
  RunReportOptions o;
  o.run_dir = dir.string();
  RunReportSummary s;
  const std::string html = RunReportHtml(o, &s);
  fs::remove_all(dir);
  EXPECT_NE(html.find("failed: extrinsic"), std::string::npos);
  EXPECT_NE(html.find("matching: 2 balls in the cloud"), std::string::npos);
  EXPECT_NE(html.find("not reached: extrinsic failed"), std::string::npos);
  EXPECT_NE(html.find("extrinsic.yaml not found"), std::string::npos);
  EXPECT_EQ(s.sections.size(), 5u);
  EXPECT_EQ(s.num_plots, 0);
}

}  // namespace
}  // namespace mmcal
