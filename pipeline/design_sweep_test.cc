// Design sweep specs (pipeline/design_sweep.h): a good spec read with its
// paths beside it, and every kind of bad spec refused with the file, the
// key and what was expected.
#include "pipeline/design_sweep.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "tests/spec_file_test.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

class DesignSweepSpecTest : public SpecFileTest {
 protected:
  void Load(const std::string& path) override { LoadDesignSweepSpec(path); }
};

constexpr const char* kHead =
    "kind: design\nscene: ../scenes/lab_static.yaml\nrig: ../rig_paper.yaml\n";

TEST_F(DesignSweepSpecTest, GoodSpecIsRead) {
  const std::string path =
      Write(std::string(kHead) +
            "property: num_balls\nvalues: [3, 5, 8]\nseeds: 4\n"
            "first_seed: 7\nscans_per_stop: 2\nviews: 12\n");
  const DesignSweepSpec s = LoadDesignSweepSpec(path);
  EXPECT_EQ(s.property, "num_balls");
  ASSERT_EQ(s.values.size(), 3u);
  EXPECT_EQ(s.values[1], 5.0);
  EXPECT_EQ(s.seeds, 4);
  EXPECT_EQ(s.first_seed, 7u);
  EXPECT_EQ(s.base.scans_per_stop, 2);
  EXPECT_EQ(s.base.max_board_views, 12);
  EXPECT_FALSE(s.base.compare_offset_model);  // the default
  // Relative paths are beside the spec file.
  EXPECT_EQ(fs::path(s.base.scene_path), dir_ / "../scenes/lab_static.yaml");
}

TEST_F(DesignSweepSpecTest, OffsetModelComparisonOverTheMountScale) {
  const DesignSweepSpec s = LoadDesignSweepSpec(
      Write(std::string(kHead) +
            "property: axis_mount_scale\nvalues: [0, 0.5, 1.5]\n"
            "compare_offset_model: true\n"));
  EXPECT_EQ(s.property, "axis_mount_scale");
  EXPECT_TRUE(s.base.compare_offset_model);
  ASSERT_EQ(s.values.size(), 3u);
  EXPECT_EQ(s.values[2], 1.5);
}

TEST_F(DesignSweepSpecTest, BadSpecsNameTheFileTheKeyAndWhatWasExpected) {
  struct Case {
    std::string body, key, expected;
  };
  const std::vector<Case> cases = {
      {"property: num_bals\nvalues: [3]\n", "property", "one of num_balls"},
      {"property: num_balls\nvalues: []\n", "values", "1 to 1000 integers"},
      {"property: num_balls\nvalues: [0, 3]\n", "values[0]",
       "integers in [3, 1000]"},
      {"property: num_balls\nvalues: [3, 4.5]\n", "values[1]", "integers"},
      {"property: tape_sigma_m\nvalues: [-0.001]\n", "values[0]",
       "numbers in [0, 0.05]"},
      {"property: num_balls\nvalues: [3]\nseeds: 0\n", "seeds",
       "an integer in [1, 10000]"},
      {"property: num_balls\nvalues: [3]\nseed: 4\n", "seed", "one of"},
      {"property: num_balls\n", "values", "1 to 1000"},
      {"property: axis_mount_scale\nvalues: [-0.5]\n", "values[0]",
       "numbers in [0, 5]"},
      {"property: num_balls\nvalues: [3]\ncompare_offset_model: maybe\n",
       "compare_offset_model", "true or false"},
  };
  for (const Case& c : cases) {
    ExpectRefusal(std::string(kHead) + c.body, c.key, c.expected);
  }
  const std::string kind =
      Refusal("kind: perturbation\nproperty: num_balls\nvalues: [3]\n");
  EXPECT_NE(kind.find("'kind'"), std::string::npos) << kind;
  EXPECT_NE(kind.find("design"), std::string::npos) << kind;
}

}  // namespace
}  // namespace mmcal
