// Tests for the rules every YAML reader applies (calib/io/yaml_util.h,
// docs/formats.md "Rules every YAML reader applies"): duplicate keys and
// alias bombs refused at load, an absent map field named, the calibration
// files' rotations checked form by form, and yaml-cpp's own exceptions
// worded with the file and the line.
#include "calib/io/yaml_util.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"
#include "calib/core/rigid.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class YamlUtilTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ =
        fs::temp_directory_path() / ("mmcal_yaml_" + std::string(info->name()) +
                                     "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  // The InputError message of f(), or "no error".
  static std::string Message(const std::function<void()>& f) {
    try {
      f();
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  }
  fs::path dir_;
};

TEST_F(YamlUtilTest, DuplicateKeysAreRefusedWithBothLines) {
  const std::string top = Write("top.yaml", "a: 1\nb: 2\na: 3\n");
  EXPECT_THAT(Message([&] { LoadYamlFile(top, "test file"); }),
              HasSubstr("field 'a': expected each key once in a map, got a "
                        "second 'a' at line 3 (the first at line 1)"));
  const std::string nested =
      Write("nested.yaml", "list:\n  - {x: 1, y: 2}\n  - {x: 1, x: 2}\n");
  EXPECT_THAT(Message([&] { LoadYamlFile(nested, "test file"); }),
              HasSubstr("field 'list[1].x'"));
  const std::string fine = Write("fine.yaml", "a: {x: 1}\nb: {x: 1}\n");
  EXPECT_NO_THROW(LoadYamlFile(fine, "test file"));
}

TEST_F(YamlUtilTest, AliasBombIsRefused) {
  std::string text = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i <= 9; ++i) {
    const std::string p = "*a" + std::to_string(i - 1);
    text += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [" + p;
    for (int k = 1; k < 10; ++k) text += ", " + p;
    text += "]\n";
  }
  const std::string path = Write("bomb.yaml", text);
  EXPECT_THAT(Message([&] { LoadYamlFile(path, "test file"); }),
              HasSubstr("input too large"));
}

TEST_F(YamlUtilTest, FileThatIsNotARegularFileIsNamed) {
  fs::create_directories(dir_ / "dir.yaml");
  EXPECT_THAT(
      Message([&] { LoadYamlFile((dir_ / "dir.yaml").string(), "test file"); }),
      HasSubstr("dir.yaml: cannot open test file: is a directory"));
  fs::create_symlink("loop.yaml", dir_ / "loop.yaml");
  EXPECT_THAT(Message([&] {
                LoadYamlFile((dir_ / "loop.yaml").string(), "test file");
              }),
              HasSubstr("Too many levels of symbolic links"));
}

TEST_F(YamlUtilTest, AbsentMapFieldIsNamedNotAnInvalidNode) {
  const YAML::Node root = YAML::Load("a: 1\n");
  const YamlMapReader doc("f.yaml", root, "");
  EXPECT_THAT(
      Message([&] { YamlMapReader("f.yaml", doc.Node("pose"), "pose"); }),
      HasSubstr("f.yaml: field 'pose': expected a map, got nothing"));
  EXPECT_THAT(Message([&] { doc.Map("a", "a pose map"); }),
              HasSubstr("field 'a': expected a pose map, got '1'"));
}

// A reader of the pose map in `text` (its nodes kept alive by *keep).
YamlMapReader PoseMap(const std::string& text, YAML::Node* keep) {
  *keep = YAML::Load(text);
  return YamlMapReader("cal.yaml", *keep, "pose");
}

TEST_F(YamlUtilTest, CalibrationRotationFormsMustAgree) {
  const Rigid3d pose = Rigid3d::FromAngleAxis(Eigen::Vector3d(0.1, -0.2, 0.3),
                                              Eigen::Vector3d::Zero());
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  EmitPose(out, pose, PoseKeys{true, true});
  YAML::Node keep;
  const YamlMapReader good = PoseMap(out.c_str(), &keep);
  EXPECT_LT(ReadCalibrationRotation(good).angularDistance(pose.rotation),
            1e-12);

  const std::string r = "rotation_vector_rad: [0.1, -0.2, 0.3]\n";
  EXPECT_THAT(Message([&] {
                ReadCalibrationRotation(
                    PoseMap(r + "quaternion_xyzw: [0, 0, 0, 1]\n", &keep));
              }),
              HasSubstr("field 'pose.quaternion_xyzw': expected the same "
                        "rotation as rotation_vector_rad"));
  EXPECT_THAT(Message([&] {
                ReadCalibrationRotation(
                    PoseMap("quaternion_xyzw: [0, 0, 0, 1.00001]\n", &keep));
              }),
              HasSubstr("norm"));
  EXPECT_THAT(
      Message([&] {
        ReadCalibrationRotation(PoseMap(
            "rotation_matrix: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n", &keep));
      }),
      HasSubstr("det = -1"));
  EXPECT_THAT(
      Message([&] {
        ReadCalibrationRotation(PoseMap(
            "rotation_matrix: [[1.00001, 0, 0], [0, 1, 0], [0, 0, 1]]\n",
            &keep));
      }),
      HasSubstr("max |R R^T - I|"));
  EXPECT_THAT(
      Message([&] {
        ReadCalibrationRotation(PoseMap("translation_m: [0, 0, 0]\n", &keep));
      }),
      HasSubstr("none of them"));
  EXPECT_THAT(Message([&] {
                ReadCalibrationRotation(
                    PoseMap("rotation_vector_rad: [1e300, 0, 0]\n", &keep));
              }),
              HasSubstr("|r| <= 1000"));
  EXPECT_THAT(Message([&] {
                ReadCalibrationRotation(
                    PoseMap("rotation_vector_rad: [.nan, 0, 0]\n", &keep));
              }),
              HasSubstr("pose.rotation_vector_rad[0]"));
}

TEST_F(YamlUtilTest, YamlExceptionIsWordedWithTheFileAndLine) {
  const std::string path = Write("scalar.yaml", "a: 1\nb: 2\n");
  const YAML::Node root = LoadYamlFile(path, "test file");
  try {
    const YAML::Node n = root["a"]["x"];  // operator[] on a scalar
    (void)n;
    FAIL() << "yaml-cpp did not throw";
  } catch (const YAML::Exception& e) {
    const std::string text = DescribeYamlException(e);
    EXPECT_THAT(text, HasSubstr(path + ":1:"));
    EXPECT_THAT(text, HasSubstr("a single value where a map"));
  }
}

}  // namespace
}  // namespace mmcal
