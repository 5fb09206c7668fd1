// The hostile-input corpus: the mmcal program (the binary built by tools/,
// path in MMCAL_BINARY) run over a table of malformed inputs, each in a
// fresh scratch directory holding a small "lab" of good files (a stereo.yaml,
// an extrinsic.yaml, an axis.yaml, a tiny sweep, a dataset directory, a
// cloud and an image) of which the case corrupts one, or replaces it by a
// directory, a symlink loop or an over-long name. Each case names the
// command line, the exit code docs/cli.md promises ("Exit codes": 1 bad
// input, 2 bad flags), the parts the message must hold (the file or the
// flag, the field) and, for every case, that no file was added anywhere in
// the scratch directory (no output, no `*.tmp.*` temporary). Every case
// fails before any real work, so the whole table runs in seconds.
#include <climits>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_io.h"
#include "calib/camera/target.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/core/rigid.h"
#include "calib/lidar/sweep.h"
#include "calib/spheres/sphere_image.h"
#include "datasets/board_renderer.h"
#include "datasets/dataset_io.h"
#include "datasets/lidar_simulator.h"
#include "datasets/rig_config.h"
#include "datasets/scene.h"
#include "datasets/scene_config.h"
#include "datasets/truth.h"
#include "solvers/axis_report.h"
#include "solvers/extrinsic_report.h"
#include "solvers/stereo_report.h"
#include "tests/cli_support.h"

#include <sys/stat.h>

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using testing_cli::Contains;
using testing_cli::kExitBadFlags;
using testing_cli::kExitBadInput;
using testing_cli::RunMmcal;
using testing_cli::RunResult;

constexpr int kWidth = 64;
constexpr int kHeight = 48;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

// Replaces the first `from` in the file by `to`; the text must be there.
void Replace(const fs::path& path, const std::string& from,
             const std::string& to) {
  std::string text = ReadText(path);
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << "no '" << from << "' in " << path;
  text.replace(at, from.size(), to);
  WriteText(path, text);
}

// Loads the YAML file, lets `edit` change it, writes it back; then every
// "@NAN@" / "@INF@" / "@RAW:x@" marker the edit set as a string becomes
// the bare scalar (.nan, .inf, x) in the text.
void EditYaml(const fs::path& path,
              const std::function<void(YAML::Node&)>& edit) {
  YAML::Node root = YAML::LoadFile(path.string());
  edit(root);
  std::string text = YAML::Dump(root) + "\n";
  for (const auto& [from, to] :
       {std::pair<std::string, std::string>{"@NAN@", ".nan"},
        {"@INF@", ".inf"}}) {
    for (size_t at; (at = text.find(from)) != std::string::npos;) {
      text.replace(at, from.size(), to);
    }
  }
  WriteText(path, text);
}

// Writes the line holding `key` a second time right after itself: a key
// given twice in its map (block style, so the copy keeps the indentation).
void DuplicateLine(const fs::path& path, const std::string& key) {
  std::string text = ReadText(path);
  const size_t at = text.find(key);
  ASSERT_NE(at, std::string::npos) << "no '" << key << "' in " << path;
  const size_t begin =
      text.rfind('\n', at) == std::string::npos ? 0 : text.rfind('\n', at) + 1;
  const size_t end = text.find('\n', at);
  ASSERT_NE(end, std::string::npos);
  const std::string line = text.substr(begin, end - begin + 1);
  text.insert(end + 1, line);
  WriteText(path, text);
}

void SymlinkLoop(const fs::path& path) {
  fs::create_directories(path.parent_path());
  fs::create_symlink(path.filename(), path);  // points at itself
}

// A name longer than NAME_MAX (255 bytes).
std::string LongName(const std::string& extension) {
  return std::string(NAME_MAX + 10, 'n') + extension;
}

// ---- the lab of good files --------------------------------------------

StereoRig SmallRig() {
  StereoRig rig;
  for (CameraIntrinsics* c : {&rig.left, &rig.right}) {
    c->width = kWidth;
    c->height = kHeight;
    c->params = {60.0, 60.0, 31.5, 23.5, 0, 0, 0, 0, 0};
  }
  rig.right_from_left = Rigid3d::FromAngleAxis(Eigen::Vector3d(0.01, 0.02, 0),
                                               Eigen::Vector3d(-0.12, 0, 0));
  return rig;
}

void WriteImage(const fs::path& path) {
  fs::create_directories(path.parent_path());
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(40, 160, 220));
  ASSERT_TRUE(cv::imwrite(path.string(), image));
}

// Paths of the lab, relative to the scratch directory.
constexpr char kStereo[] = "stereo.yaml";
constexpr char kExtrinsic[] = "extrinsic.yaml";
constexpr char kAxis[] = "axis.yaml";
constexpr char kSweep[] = "sweep.sweep";
constexpr char kCloud[] = "cloud.ply";
constexpr char kImage[] = "left.png";
constexpr char kTarget[] = "target.yaml";
constexpr char kInitial[] = "initial.yaml";
constexpr char kLab[] = "lab";  // a dataset directory
constexpr char kOut[] = "out";  // the output folder, empty

void WriteLab(const fs::path& d) {
  StereoCalibrationResult stereo;
  stereo.rig = SmallRig();
  WriteText(d / kStereo, StereoCalibrationYaml(stereo, {}));
  WriteText(d / "opencv_stereo.yaml", OpenCvStereoYaml(stereo.rig));

  ExtrinsicCalibrationResult extrinsic;
  extrinsic.left_from_cloud = Rigid3d::FromAngleAxis(
      Eigen::Vector3d(0.02, -0.03, 0.01), Eigen::Vector3d(0.05, -0.1, 0.02));
  extrinsic.summary.usable = true;
  extrinsic.summary.message = "ok";
  WriteText(d / kExtrinsic, ExtrinsicCalibrationYaml(extrinsic, {}, {}));

  AxisCalibrationResult axis;
  axis.summary.usable = true;
  axis.summary.message = "ok";
  WriteText(d / kAxis, AxisCalibrationYaml(axis, {}));

  const Sweep sweep = testing_cli::StopAndGoSweep(4, 40, 16, -1.0, 0.05,
                                                  [](double) { return 2.0f; });
  WriteSweep((d / kSweep).string(), sweep);

  PointCloud cloud;
  for (int i = 0; i < 50; ++i) {
    cloud.xyz.emplace_back(0.01f * i, 0.02f * (i % 7), 2.0f);
  }
  WritePointCloud((d / kCloud).string(), cloud);
  WriteImage(d / kImage);
  WriteText(d / kTarget,
            "type: chessboard\nrows: 6\ncols: 9\nsquare_size_m: 0.04\n");
  WriteText(d / kInitial,
            "ref_from_cloud:\n  rotation_vector_rad: [0, 0, 0]\n"
            "  translation_m: [0, 0, 0]\n");

  // The dataset: no board pairs, the scene pair, the sweep, 3 balls.
  const fs::path lab = d / kLab;
  DatasetInfo info;
  WriteText(lab / kDatasetFile, SerializeDatasetInfo(info));
  WriteImage(lab / kDatasetSceneLeftImage);
  WriteImage(lab / kDatasetSceneRightImage);
  fs::create_directories((lab / kDatasetSweepFile).parent_path());
  WriteSweep((lab / kDatasetSweepFile).string(), sweep);
  BallTape tape;
  tape.num_balls = 3;
  tape.distances = {{0, 1, 0.3, 0.001}, {0, 2, 0.4, 0.001}, {1, 2, 0.5, 0.001}};
  WriteBallDistances((lab / kDatasetBallDistancesFile).string(), tape);
  fs::create_directories(d / kOut);
}

// ---- the table -------------------------------------------------------

struct Case {
  std::string name;     // the test's name
  std::string command;  // mmcal <command>
  // Arguments; "{D}" stands for the scratch directory.
  std::vector<std::string> args;
  int exit_code = kExitBadInput;
  // Parts the output must contain ("{D}" as above).
  std::vector<std::string> message;
  // Corrupts the lab (given the scratch directory) before the run.
  std::function<void(const fs::path&)> corrupt = [](const fs::path&) {};
  // Parts the output must not contain (raw bytes echoed from a file).
  std::vector<std::string> absent = {};
};

std::ostream& operator<<(std::ostream& os, const Case& c) {
  return os << c.name;
}

// Command lines over the lab.
std::vector<std::string> Colorize(std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {
      "--cloud",  "{D}/cloud.ply",        "--image",     "{D}/left.png",
      "--stereo", "{D}/stereo.yaml",      "--extrinsic", "{D}/extrinsic.yaml",
      "--out",    "{D}/out/coloured.ply", "--threads",   "1"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
std::vector<std::string> CloudArgs(std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {"--dataset", "{D}/sweep.sweep",
                                "--axis",    "{D}/axis.yaml",
                                "--out",     "{D}/out/cloud.ply"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
std::vector<std::string> AxisArgs(std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {"--dataset",         "{D}/sweep.sweep", "--out",
                                "{D}/out/axis.yaml", "--threads",       "1"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
std::vector<std::string> ExtrinsicArgs(std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {"--dataset", "{D}/lab",
                                "--stereo",  "{D}/stereo.yaml",
                                "--out",     "{D}/out/extrinsic.yaml",
                                "--threads", "1"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
std::vector<std::string> EvaluateArgs(std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {
      "--cloud", "{D}/cloud.ply",       "--reference", "{D}/cloud.ply",
      "--out",   "{D}/out/report.yaml", "--threads",   "1"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
std::vector<std::string> StereoArgs(std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {
      "--left",   "{D}/lab/scene",   "--right", "{D}/lab/scene",
      "--target", "{D}/target.yaml", "--out",   "{D}/out/stereo"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
std::vector<std::string> SimulateArgs(std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {"--out", "{D}/out/dataset", "--progress=false"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

// A design-sweep spec on the repository's default lab scene and the rig
// configs/<rig_file>, then `rest` (the property and its values).
std::string LabSweepSpec(const std::string& rig_file, const std::string& rest) {
  const fs::path configs = fs::path(MMCAL_SOURCE_DIR) / "configs";
  return "kind: design\nscene: " +
         (configs / "scenes/lab_static.yaml").string() +
         "\nrig: " + (configs / rig_file).string() + "\n" + rest;
}

// A flag case: `command args` plus `flag value` must exit 2 naming the flag
// and the allowed range.
Case FlagCase(const std::string& name, const std::string& command,
              std::vector<std::string> args, const std::string& flag,
              const std::string& value, const std::string& range) {
  args.push_back("--" + flag + "=" + value);
  return {name, command, args, kExitBadFlags, {"--" + flag, range}};
}

std::vector<Case> PathCases() {
  return {
      {"CloudSweepIsASymlinkLoop",
       "cloud",
       CloudArgs({"--dataset", "{D}/loop.sweep"}),
       kExitBadInput,
       {"{D}/loop.sweep", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / "loop.sweep"); }},
      {"AxisSweepIsASymlinkLoop",
       "calibrate-axis",
       AxisArgs({"--dataset", "{D}/loop.sweep"}),
       kExitBadInput,
       {"{D}/loop.sweep", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / "loop.sweep"); }},
      {"ColorizeStereoIsASymlinkLoop",
       "colorize",
       Colorize({"--stereo", "{D}/loop.yaml"}),
       kExitBadInput,
       {"{D}/loop.yaml", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / "loop.yaml"); }},
      {"ExtrinsicStereoIsASymlinkLoop",
       "calibrate-extrinsic",
       ExtrinsicArgs({"--stereo", "{D}/loop.yaml"}),
       kExitBadInput,
       {"{D}/loop.yaml", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / "loop.yaml"); }},
      {"EvaluateInitialIsASymlinkLoop",
       "evaluate",
       EvaluateArgs({"--initial", "{D}/loop.yaml"}),
       kExitBadInput,
       {"{D}/loop.yaml", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / "loop.yaml"); }},
      {"ColorizeCloudIsASymlinkLoop",
       "colorize",
       Colorize({"--cloud", "{D}/loop.ply"}),
       kExitBadInput,
       {"{D}/loop.ply", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / "loop.ply"); }},
      {"CloudOutputIsASymlinkLoop",
       "cloud",
       CloudArgs({"--out", "{D}/out/loop.ply"}),
       kExitBadInput,
       {"{D}/out/loop.ply", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / kOut / "loop.ply"); }},
      {"CloudSweepNameTooLong",
       "cloud",
       CloudArgs({"--dataset", "{D}/" + LongName(".sweep")}),
       kExitBadInput,
       {"File name too long"}},
      {"CloudOutputNameTooLong",
       "cloud",
       CloudArgs({"--out", "{D}/out/" + LongName(".ply")}),
       kExitBadInput,
       {"NAME_MAX", "cannot write file"}},
      {"AxisOutputFolderNameTooLong",
       "calibrate-axis",
       AxisArgs({"--out", "{D}/out/" + LongName("") + "/axis.yaml"}),
       kExitBadInput,
       {"NAME_MAX", "axis.yaml"}},
      {"StereoOutputNameTooLong",
       "calibrate-stereo",
       StereoArgs({"--out", "{D}/out/" + LongName("")}),
       kExitBadInput,
       {"NAME_MAX"}},
      {"ColorizeStereoIsADirectory",
       "colorize",
       Colorize({"--stereo", "{D}/dir.yaml"}),
       kExitBadInput,
       {"{D}/dir.yaml", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "dir.yaml"); }},
      {"ColorizeCloudIsADirectory",
       "colorize",
       Colorize({"--cloud", "{D}/dir.ply"}),
       kExitBadInput,
       {"{D}/dir.ply", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "dir.ply"); }},
      {"EvaluateReferenceIsADirectory",
       "evaluate",
       EvaluateArgs({"--reference", "{D}/dir.ply"}),
       kExitBadInput,
       {"{D}/dir.ply", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "dir.ply"); }},
      {"ColorizeImageIsADirectory",
       "colorize",
       Colorize({"--image", "{D}/dir.png"}),
       kExitBadInput,
       {"{D}/dir.png", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "dir.png"); }},
      {"CloudAxisIsADirectory",
       "cloud",
       CloudArgs({"--axis", "{D}/dir.yaml"}),
       kExitBadInput,
       {"{D}/dir.yaml", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "dir.yaml"); }},
      {"ExtrinsicStereoIsADirectory",
       "calibrate-extrinsic",
       ExtrinsicArgs({"--stereo", "{D}/dir.yaml"}),
       kExitBadInput,
       {"{D}/dir.yaml", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "dir.yaml"); }},
      {"AxisOutputIsADirectory",
       "calibrate-axis",
       AxisArgs({"--out", "{D}/out/taken"}),
       kExitBadInput,
       {"{D}/out/taken", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / kOut / "taken"); }},
      {"AxisCloudOutputOfAnotherExtension",
       "calibrate-axis",
       AxisArgs({"--cloud_out", "{D}/out/cloud.xyz"}),
       kExitBadInput,
       {"{D}/out/cloud.xyz", "extension"}},
      {"AxisCloudOutputUnderAFile",
       "calibrate-axis",
       AxisArgs({"--cloud_out", "{D}/left.png/cloud.ply"}),
       kExitBadInput,
       {"{D}/left.png/cloud.ply", "not a directory"}},
      {"CloudOutputUnderAFile",
       "cloud",
       CloudArgs({"--out", "{D}/left.png/sub/cloud.ply"}),
       kExitBadInput,
       {"{D}/left.png", "not a directory"}},
      {"StereoOutputIsAFile",
       "calibrate-stereo",
       StereoArgs({"--out", "{D}/left.png"}),
       kExitBadInput,
       {"{D}/left.png", "not a directory"}},
      {"CalibrateOutputIsAFile",
       "calibrate",
       {"--dataset", "{D}/lab", "--out", "{D}/left.png"},
       kExitBadInput,
       {"{D}/left.png", "not a directory"}},
      {"SimulateOutputIsAFile",
       "simulate",
       SimulateArgs({"--out", "{D}/left.png"}),
       kExitBadInput,
       {"{D}/left.png", "not a directory"}},
      {"ExtrinsicOverlayDirIsAFile",
       "calibrate-extrinsic",
       ExtrinsicArgs({"--overlay_dir", "{D}/left.png"}),
       kExitBadInput,
       {"{D}/left.png", "not a directory"}},
      {"EvaluateOutputIsADirectory",
       "evaluate",
       EvaluateArgs({"--out", "{D}/out"}),
       kExitBadInput,
       {"{D}/out", "is a directory"}},
      {"EvaluateOutputIsAFifo",
       "evaluate",
       EvaluateArgs({"--out", "{D}/out/fifo.yaml"}),
       kExitBadInput,
       {"{D}/out/fifo.yaml", "not a regular file"},
       [](const fs::path& d) {
         ASSERT_EQ(::mkfifo((d / kOut / "fifo.yaml").c_str(), 0600), 0);
       }},
      {"ColorizeStereoIsAFifo",
       "colorize",
       Colorize({"--stereo", "{D}/fifo.yaml"}),
       kExitBadInput,
       {"{D}/fifo.yaml", "not a regular file"},
       [](const fs::path& d) {
         ASSERT_EQ(::mkfifo((d / "fifo.yaml").c_str(), 0600), 0);
       }},
      {"ColorizeOutputOfAnotherExtension",
       "colorize",
       Colorize({"--out", "{D}/out/coloured.xyz"}),
       kExitBadInput,
       {"{D}/out/coloured.xyz", "extension"}},
  };
}

std::vector<Case> StereoYamlCases() {
  const std::string s = "{D}/stereo.yaml";
  return {
      {"StereoCamerasIsAScalar",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "'cameras'", "expected a map"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) { r["cameras"] = 5; });
       }},
      {"StereoLeftCameraIsASequence",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "'cameras.left'", "a sequence"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["cameras"]["left"] = std::vector<int>{1, 2};
         });
       }},
      {"StereoIntrinsicIsNaN",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "cameras.left.intrinsics[0]", ".nan"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["cameras"]["left"]["intrinsics"][0] = "@NAN@";
         });
       }},
      {"StereoIntrinsicIsText",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "cameras.right.intrinsics[2]", "'big'"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["cameras"]["right"]["intrinsics"][2] = "big";
         });
       }},
      {"StereoImageWidthIsAMap",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "cameras.left.image_width", "a map"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           YAML::Node map;
           map["x"] = 1;
           r["cameras"]["left"]["image_width"] = map;
         });
       }},
      {"StereoImageWidthHuge",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "cameras.left.image_width", "65536]", "1000000000"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["cameras"]["left"]["image_width"] = 1000000000;
         });
       }},
      {"StereoDuplicateTopLevelKey",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "'model'", "each key once", "a second 'model'"},
       [](const fs::path& d) { DuplicateLine(d / kStereo, "model:"); }},
      {"StereoDuplicateNestedKey",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "cameras.left.image_width", "a second 'image_width'"},
       [](const fs::path& d) { DuplicateLine(d / kStereo, "image_width:"); }},
      {"StereoQuaternionNotUnit",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "right_from_left.quaternion_xyzw", "norm"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["right_from_left"]["quaternion_xyzw"] =
               std::vector<double>{0, 0, 0, 1.001};
         });
       }},
      {"StereoQuaternionDisagreesWithRotationVector",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "right_from_left.quaternion_xyzw", "the same rotation as"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["right_from_left"]["quaternion_xyzw"] =
               std::vector<double>{0, 0, 0, 1};
         });
       }},
      {"StereoTranslationIsInfinite",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "right_from_left.translation_m[1]"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["right_from_left"]["translation_m"][1] = "@INF@";
         });
       }},
      {"StereoDocumentIsAScalar",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "(file)", "mapping"},
       [](const fs::path& d) { WriteText(d / kStereo, "just text\n"); }},
      {"StereoDocumentIsASequence",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "a sequence"},
       [](const fs::path& d) { WriteText(d / kStereo, "- 1\n- 2\n"); }},
      {"StereoNotYaml",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "not valid YAML"},
       [](const fs::path& d) { WriteText(d / kStereo, "a: [1, 2\nb: }\n"); }},
      {"StereoEmpty",
       "colorize",
       Colorize(),
       kExitBadInput,
       {s, "(file)"},
       [](const fs::path& d) { WriteText(d / kStereo, ""); }},
      {"StereoCamerasIsAScalarForExtrinsic",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {s, "'cameras'", "expected a map"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) { r["cameras"] = "none"; });
       }},
  };
}

std::vector<Case> ExtrinsicYamlCases() {
  const std::string e = "{D}/extrinsic.yaml";
  return {
      {"ExtrinsicPoseIsAScalar",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "left_from_cloud", "expected a pose map"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic,
                  [](YAML::Node& r) { r["left_from_cloud"] = 3; });
       }},
      {"ExtrinsicMatrixNotOrthonormal",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "left_from_cloud.rotation_matrix", "R R^T - I"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           YAML::Node row = r["left_from_cloud"]["rotation_matrix"][0];
           row[0] = row[0].as<double>() * 1.001;
         });
       }},
      {"ExtrinsicMatrixIsAReflection",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "left_from_cloud.rotation_matrix", "det = -1"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           YAML::Node row = r["left_from_cloud"]["rotation_matrix"][2];
           for (int j = 0; j < 3; ++j) row[j] = -row[j].as<double>();
         });
       }},
      {"ExtrinsicQuaternionDisagreesWithRotationVector",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "left_from_cloud.quaternion_xyzw", "the same rotation as"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           r["left_from_cloud"]["quaternion_xyzw"] =
               std::vector<double>{0, 0, 0, 1};
         });
       }},
      {"ExtrinsicMatrixDisagreesWithRotationVector",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "left_from_cloud.rotation_matrix", "the same rotation as"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           YAML::Node m = r["left_from_cloud"]["rotation_matrix"];
           m[0] = std::vector<double>{1, 0, 0};
           m[1] = std::vector<double>{0, 1, 0};
           m[2] = std::vector<double>{0, 0, 1};
         });
       }},
      {"ExtrinsicQuaternionNotUnit",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "left_from_cloud.quaternion_xyzw", "norm"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           YAML::Node q = r["left_from_cloud"]["quaternion_xyzw"];
           for (int j = 0; j < 4; ++j) q[j] = q[j].as<double>() * 0.999;
         });
       }},
      {"ExtrinsicTranslationIsNaN",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "left_from_cloud.translation_m[0]"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           r["left_from_cloud"]["translation_m"][0] = "@NAN@";
         });
       }},
      {"ExtrinsicDuplicateKey",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "'format_version'", "a second 'format_version'"},
       [](const fs::path& d) {
         DuplicateLine(d / kExtrinsic, "format_version:");
       }},
      {"ExtrinsicUncertaintyIsAScalar",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "uncertainty"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) { r["uncertainty"] = 1; });
       }},
      {"ExtrinsicCovarianceNamesIsAScalar",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "uncertainty.names", "a list of strings"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           r["uncertainty"]["ok"] = true;
           r["uncertainty"]["names"] = 5;
         });
       }},
      {"ExtrinsicVarianceFactorIsNaN",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "uncertainty.variance_factor", "a finite number"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           r["uncertainty"]["ok"] = true;
           r["uncertainty"]["variance_factor"] = "@NAN@";
         });
       }},
      {"ExtrinsicVersionIsText",
       "colorize",
       Colorize(),
       kExitBadInput,
       {e, "'format_version'", "an integer"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic,
                  [](YAML::Node& r) { r["format_version"] = "one"; });
       }},
  };
}

std::vector<Case> AxisYamlCases() {
  const std::string a = "{D}/axis.yaml";
  return {
      {"AxisPoseIsAScalar",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {a, "servo_from_lidar"},
       [](const fs::path& d) {
         EditYaml(d / kAxis, [](YAML::Node& r) { r["servo_from_lidar"] = 1; });
       }},
      {"AxisEstimatedIsAScalar",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {a, "'estimated'", "a list"},
       [](const fs::path& d) {
         EditYaml(d / kAxis, [](YAML::Node& r) { r["estimated"] = 4; });
       }},
      {"AxisValueIsNaN",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {a, "estimated[0].value", ".nan"},
       [](const fs::path& d) {
         EditYaml(d / kAxis,
                  [](YAML::Node& r) { r["estimated"][0]["value"] = "@NAN@"; });
       }},
      {"AxisDuplicateKey",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {a, "'usable'", "a second 'usable'"},
       [](const fs::path& d) { DuplicateLine(d / kAxis, "usable:"); }},
      {"AxisUnobservableHoldsAMap",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {a, "observability.unobservable[0]", "a map"},
       [](const fs::path& d) {
         EditYaml(d / kAxis, [](YAML::Node& r) {
           YAML::Node item;
           item["x"] = 1;
           r["observability"]["unobservable"].push_back(item);
         });
       }},
      {"AxisTranslationOfTwoNumbers",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {a, "servo_from_lidar.translation_m", "a sequence of 2"},
       [](const fs::path& d) {
         EditYaml(d / kAxis, [](YAML::Node& r) {
           r["servo_from_lidar"]["translation_m"] = std::vector<double>{0, 0};
         });
       }},
      {"AxisNotUsable",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {a, "'usable'"},
       [](const fs::path& d) {
         EditYaml(d / kAxis, [](YAML::Node& r) { r["usable"] = false; });
       }},
      {"AxisForExtrinsicIsAScalarDocument",
       "calibrate-extrinsic",
       ExtrinsicArgs({"--axis", "{D}/axis.yaml"}),
       kExitBadInput,
       {a, "<document>"},
       [](const fs::path& d) { WriteText(d / kAxis, "42\n"); }},
  };
}

std::vector<Case> DatasetCases() {
  const std::string b = "{D}/lab/ball_distances.yaml";
  const std::string y = "{D}/lab/dataset.yaml";
  const auto balls = [](const fs::path& d) {
    return d / kLab / kDatasetBallDistancesFile;
  };
  return {
      {"BallsCountIsHuge",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {b, "'num_balls'", "1000]", "1000000000"},
       [balls](const fs::path& d) {
         Replace(balls(d), "num_balls: 3", "num_balls: 1000000000");
       }},
      {"BallsCountIsNegative",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {b, "'num_balls'", "-1"},
       [balls](const fs::path& d) {
         Replace(balls(d), "num_balls: 3", "num_balls: -1");
       }},
      {"BallsDistancesIsAScalar",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {b, "'distances'"},
       [balls](const fs::path& d) {
         EditYaml(balls(d), [](YAML::Node& r) { r["distances"] = 7; });
       }},
      {"BallsDistanceIsNaN",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {b, "distances[1].distance_m"},
       [balls](const fs::path& d) {
         EditYaml(balls(d), [](YAML::Node& r) {
           r["distances"][1]["distance_m"] = "@NAN@";
         });
       }},
      {"BallsDuplicateKey",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {b, "a second 'sigma_m'"},
       [balls](const fs::path& d) {
         Replace(balls(d), "sigma_m: 0.001", "sigma_m: 0.001, sigma_m: 0.002");
       }},
      {"BallsIdOutOfRange",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {b, "distances[0].ids", "does not exist"},
       [balls](const fs::path& d) {
         EditYaml(balls(d), [](YAML::Node& r) {
           r["distances"][0]["ids"] = std::vector<int>{0, 99};
         });
       }},
      {"DatasetContentsIsAScalar",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {y, "'contents'"},
       [](const fs::path& d) {
         EditYaml(d / kLab / kDatasetFile,
                  [](YAML::Node& r) { r["contents"] = "all"; });
       }},
      {"DatasetDuplicateKey",
       "calibrate",
       {"--dataset", "{D}/lab", "--out", "{D}/out/calib"},
       kExitBadInput,
       {y, "a second 'format'"},
       [](const fs::path& d) {
         DuplicateLine(d / kLab / kDatasetFile, "format:");
       }},
      {"DatasetSweepIsADirectory",
       "cloud",
       {"--dataset", "{D}/lab", "--out", "{D}/out/cloud.ply"},
       kExitBadInput,
       {"{D}/lab/lidar/sweep.sweep", "lidar_sweep"},
       [](const fs::path& d) {
         fs::remove(d / kLab / kDatasetSweepFile);
         fs::create_directories(d / kLab / kDatasetSweepFile);
       }},
      {"SweepTruncated",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {"{D}/sweep.sweep"},
       [](const fs::path& d) {
         const std::string bytes = ReadText(d / kSweep);
         WriteText(d / kSweep, bytes.substr(0, bytes.size() / 2));
       }},
      {"EvaluateInitialMatrixNotARotation",
       "evaluate",
       EvaluateArgs({"--initial", "{D}/initial.yaml"}),
       kExitBadInput,
       {"{D}/initial.yaml", "ref_from_cloud.rotation_matrix", "det"},
       [](const fs::path& d) {
         WriteText(d / kInitial,
                   "ref_from_cloud:\n  rotation_matrix: [[1, 0, 0], [0, 1, "
                   "0], [0, 0, 1.1]]\n  translation_m: [0, 0, 0]\n");
       }},
      {"EvaluateInitialDuplicateKey",
       "evaluate",
       EvaluateArgs({"--initial", "{D}/initial.yaml"}),
       kExitBadInput,
       {"{D}/initial.yaml", "a second 'translation_m'"},
       [](const fs::path& d) {
         DuplicateLine(d / kInitial, "translation_m:");
       }},
      {"EvaluateInitialPoseIsAScalar",
       "evaluate",
       EvaluateArgs({"--initial", "{D}/initial.yaml"}),
       kExitBadInput,
       {"{D}/initial.yaml", "ref_from_cloud"},
       [](const fs::path& d) {
         WriteText(d / kInitial, "ref_from_cloud: 0\n");
       }},
      {"StereoTargetDuplicateKey",
       "calibrate-stereo",
       StereoArgs(),
       kExitBadInput,
       {"{D}/target.yaml", "a second 'rows'"},
       [](const fs::path& d) { DuplicateLine(d / kTarget, "rows:"); }},
      {"SimulateSceneDuplicateKey",
       "simulate",
       SimulateArgs({"--scene", "{D}/scene.yaml"}),
       kExitBadInput,
       {"{D}/scene.yaml", "a second 'walls'"},
       [](const fs::path& d) {
         WriteText(d / "scene.yaml", "walls: []\nwalls: []\n");
       }},
      {"SimulateSceneIsASymlinkLoop",
       "simulate",
       SimulateArgs({"--scene", "{D}/loop.yaml"}),
       kExitBadInput,
       {"{D}/loop.yaml", "Too many levels of symbolic links"},
       [](const fs::path& d) { SymlinkLoop(d / "loop.yaml"); }},
      {"DemoRigIsADirectory",
       "demo",
       {"--out", "{D}/out/demo", "--rig", "{D}/rig.yaml"},
       kExitBadInput,
       {"{D}/rig.yaml", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "rig.yaml"); }},
      {"MonteCarloRigIsADirectory",
       "montecarlo",
       {"--out", "{D}/out/mc", "--rig", "{D}/rig.yaml", "--runs", "1"},
       kExitBadInput,
       {"{D}/rig.yaml", "is a directory"},
       [](const fs::path& d) { fs::create_directories(d / "rig.yaml"); }},
      {"MonteCarloSceneDuplicateKey",
       "montecarlo",
       {"--out", "{D}/out/mc", "--scene", "{D}/scene.yaml", "--runs", "1"},
       kExitBadInput,
       {"{D}/scene.yaml", "a second 'walls'"},
       [](const fs::path& d) {
         WriteText(d / "scene.yaml", "walls: []\nwalls: []\n");
       }},
      {"SweepSpecUnknownProperty",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'property'", "one of num_balls"},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   "kind: design\nscene: s.yaml\nrig: r.yaml\n"
                   "property: ball_count\nvalues: [3]\n");
       }},
      {"PerturbationSpecUnknownParameter",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'parameters[0].name'", "one of stereo."},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   "kind: perturbation\ndataset: lab\ncalibration: c\n"
                   "parameters:\n  - {name: axis.tilt_y, range: [-1, 1]}\n");
       }},
      {"PerturbationSpecEmptyRange",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'parameters[0].range'", "lo < hi"},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   "kind: perturbation\ndataset: lab\ncalibration: c\n"
                   "parameters:\n  - {name: extrinsic.yaw, range: [1, 1]}\n");
       }},
      {"SweepSpecZeroBalls",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'values[1]'", "integers in [3, 1000]"},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   "kind: design\nscene: s.yaml\nrig: r.yaml\n"
                   "property: num_balls\nvalues: [3, 0]\n");
       }},
      {"SweepSpecNegativeMountScale",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'values[0]'", "numbers in [0, 5]"},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   "kind: design\nscene: s.yaml\nrig: r.yaml\n"
                   "property: axis_mount_scale\nvalues: [-1]\n"
                   "compare_offset_model: true\n");
       }},
      {"SweepSpecNegativeBallRadius",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'values[1]'", "numbers in [0.005, 0.2]"},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   "kind: design\nscene: s.yaml\nrig: r.yaml\n"
                   "property: ball_radius_m\nvalues: [0.02, -0.02]\n");
       }},
      {"SweepSpecNoiseScaleWithoutPhotonNoise",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'property'", "a rig with photon sensor noise"},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   LabSweepSpec("rig_paper_clean.yaml",
                                "property: image_noise_scale\nvalues: [2]\n"));
       }},
      {"SweepSpecMoreBallsThanTheScene",
       "sweep",
       {"--spec", "{D}/sweep.yaml", "--out", "{D}/out/sweep"},
       kExitBadInput,
       {"{D}/sweep.yaml", "'values[0]'", "at most 8 balls"},
       [](const fs::path& d) {
         WriteText(d / "sweep.yaml",
                   LabSweepSpec("rig_paper.yaml",
                                "property: num_balls\nvalues: [9]\n"));
       }},
      {"SimulateRigIsAScalarForAMap",
       "simulate",
       SimulateArgs({"--rig", "{D}/rig.yaml"}),
       kExitBadInput,
       {"{D}/rig.yaml"},
       [](const fs::path& d) { WriteText(d / "rig.yaml", "stereo: 5\n"); }},
      {"SimulateAliasBomb",
       "simulate",
       SimulateArgs({"--scene", "{D}/scene.yaml"}),
       kExitBadInput,
       {"{D}/scene.yaml", "nodes"},
       [](const fs::path& d) {
         // 10 levels of 10 aliases each: 10^10 nodes when expanded.
         std::string text = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
         for (int i = 1; i <= 10; ++i) {
           const std::string p = "*a" + std::to_string(i - 1);
           text +=
               "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [" + p;
           for (int k = 1; k < 10; ++k) text += ", " + p;
           text += "]\n";
         }
         WriteText(d / "scene.yaml", text);
       }},
  };
}

std::vector<Case> FlagCases() {
  return {
      FlagCase("AxisNearSigmaNegative", "calibrate-axis", AxisArgs(),
               "near_sigma_m", "-0.01", "(0, 1]"),
      FlagCase("AxisNearSigmaZero", "calibrate-axis", AxisArgs(),
               "near_sigma_m", "0", "(0, 1]"),
      FlagCase("AxisFarSigmaNegative", "calibrate-axis", AxisArgs(),
               "far_relative_sigma", "-1", "(0, 1]"),
      FlagCase("AxisRoundsAbsurd", "calibrate-axis", AxisArgs(), "rounds",
               "2000000000", "[1, 100]"),
      FlagCase("AxisOutlierKZero", "calibrate-axis", AxisArgs(),
               "outlier_k_sigma", "0", "(1, inf)"),
      FlagCase("AxisLossScaleNegative", "calibrate-axis", AxisArgs(),
               "loss_scale", "-2", "(0, inf)"),
      FlagCase("AxisMaxPointsNegative", "calibrate-axis", AxisArgs(),
               "max_points", "-5", "[0, 100000000]"),
      FlagCase("AxisThreadsZero", "calibrate-axis", AxisArgs(), "threads", "0",
               "[1, 1024]"),
      FlagCase("AxisBallRadiusNegative", "calibrate-axis", AxisArgs(),
               "ball_radius_m", "-0.02", "[0, 10]"),
      FlagCase("CalibrateBallRadiusZero", "calibrate",
               {"--dataset", "{D}/lab", "--out", "{D}/out/calib"},
               "ball_radius_m", "0", "(0, 10]"),
      FlagCase("CloudOutlierKNegative", "cloud", CloudArgs(), "outlier_k", "-1",
               "(0, inf)"),
      FlagCase("ExtrinsicBallRadiusZero", "calibrate-extrinsic",
               ExtrinsicArgs(), "ball_radius_m", "0", "(0, 10]"),
      FlagCase("ExtrinsicLossScaleNegative", "calibrate-extrinsic",
               ExtrinsicArgs(), "loss_scale", "-1", "(0, inf)"),
      FlagCase("StereoOutlierKBelowOne", "calibrate-stereo", StereoArgs(),
               "outlier_k_sigma", "0.5", "(1, inf)"),
      FlagCase("StereoLossScaleZero", "calibrate-stereo", StereoArgs(),
               "loss_scale_px", "0", "(0, inf)"),
      FlagCase("SimulateReferenceSpacingTiny", "simulate", SimulateArgs(),
               "reference_spacing_m", "0.00001", "[0.0005, 0.1]"),
      FlagCase("SimulateMillionViews", "simulate", SimulateArgs(), "views",
               "1000000", "[-1, 1000]"),
      FlagCase("SimulateStepCountsZero", "simulate", SimulateArgs(),
               "step_counts", "0", "[1, 4096]"),
      FlagCase("SimulateSweepAngleHuge", "simulate", SimulateArgs(),
               "sweep_start_deg", "1e9", "[-180, 180]"),
      FlagCase("DemoMillionViews", "demo", {"--out", "{D}/out/demo"}, "views",
               "1000000", "[-1, 1000]"),
      FlagCase("MonteCarloRunsZero", "montecarlo", {"--out", "{D}/out/mc"},
               "runs", "0", "[1, 100000]"),
      FlagCase("MonteCarloJobsZero", "montecarlo", {"--out", "{D}/out/mc"},
               "jobs", "0", "[1, 1024]"),
      {"MonteCarloShardOutOfRange",
       "montecarlo",
       {"--out", "{D}/out/mc", "--shard", "3/3"},
       kExitBadFlags,
       {"--shard", "I/N with 0 <= I < N", "'3/3'"}},
      {"MonteCarloOutputIsAFile",
       "montecarlo",
       {"--out", "{D}/left.png", "--runs", "1"},
       kExitBadInput,
       {"{D}/left.png", "not a directory"}},
      FlagCase("ColorizeDepthCellZero", "colorize", Colorize(), "depth_cell_px",
               "0", "[1, 64]"),
      FlagCase("EvaluateMaxDistanceNegative", "evaluate", EvaluateArgs(),
               "max_distance_m", "-1", "(0, inf)"),
      FlagCase("EvaluateThreadsNegative", "evaluate", EvaluateArgs(), "threads",
               "-3", "[0, 1024]"),
      FlagCase("SingleRadiusNegative", "calibrate-extrinsic-single",
               {"--camera", "1,1,1,1,10,10", "--clouds", "{D}/*.xyz",
                "--images", "{D}/*.png", "--out", "{D}/out/single.yaml"},
               "radius_m", "-1", "[0, 10]"),
      {"ExtrinsicUnknownLoss",
       "calibrate-extrinsic",
       ExtrinsicArgs({"--loss", "quadratic"}),
       kExitBadFlags,
       {"mmcal calibrate-extrinsic", "loss", "quadratic"}},
      {"AxisUnknownLoss",
       "calibrate-axis",
       AxisArgs({"--loss", "l1"}),
       kExitBadFlags,
       {"mmcal calibrate-axis", "loss", "'l1'"}},
      {"StereoUnknownLoss",
       "calibrate-stereo",
       StereoArgs({"--loss", "l2"}),
       kExitBadFlags,
       {"mmcal calibrate-stereo", "loss", "'l2'"}},
      {"AxisThreadsNotANumber",
       "calibrate-axis",
       AxisArgs({"--threads", "two"}),
       kExitBadFlags,
       {"--threads", "an integer", "'two'"}},
      {"CloudUnknownFlag",
       "cloud",
       CloudArgs({"--outlier_kk", "3"}),
       kExitBadFlags,
       {"unknown flag --outlier_kk"}},
      {"DemoOutputIsAFile",
       "demo",
       {"--out", "{D}/left.png", "--threads", "1"},
       kExitBadInput,
       {"{D}/left.png", "not a directory"}},
      {"DemoCalibFolderIsAFile",
       "demo",
       {"--out", "{D}/out", "--threads", "1"},
       kExitBadInput,
       {"{D}/out/calib", "not a directory"},
       [](const fs::path& d) { WriteText(d / kOut / "calib", "x"); }},
  };
}

// ---- the second half: every input kind of issue 19 ----------------------

// A file of the source tree (configs/...), for the cases that corrupt a
// copy of one.
fs::path SourceFile(const std::string& relative) {
  return fs::path(MMCAL_SOURCE_DIR) / relative;
}

// Copies the source tree's `from` to {D}/`to`, then replaces the first
// `find` by `with` in the copy (no edit when `find` is empty).
void CopyAndReplace(const fs::path& d, const std::string& from,
                    const std::string& to, const std::string& find = "",
                    const std::string& with = "") {
  WriteText(d / to, ReadText(SourceFile(from)));
  if (!find.empty()) Replace(d / to, find, with);
}

// The corruption that writes `bytes` to {D}/`file`.
std::function<void(const fs::path&)> Writes(const std::string& file,
                                            const std::string& bytes) {
  return [file, bytes](const fs::path& d) { WriteText(d / file, bytes); };
}

// The bytes of a value as the sweep file stores it (little-endian, as on
// x86-64).
template <typename T>
std::string Bytes(T value) {
  std::string s(sizeof(value), '\0');
  std::memcpy(s.data(), &value, sizeof(value));
  return s;
}

// Overwrites the bytes of the lab's sweep at `offset`.
void PatchSweep(const fs::path& d, size_t offset, const std::string& bytes) {
  std::string s = ReadText(d / kSweep);
  ASSERT_LE(offset + bytes.size(), s.size());
  s.replace(offset, bytes.size(), bytes);
  WriteText(d / kSweep, s);
}

// The lab's sweep (4 scans of 40 beams): the file header, then each scan's
// 52-byte header and 40 float ranges (calib/lidar/sweep.h).
constexpr size_t kLabScanBytes = kSweepScanHeaderBytes + 4 * 40;
constexpr size_t ScanAt(int scan) {
  return kSweepHeaderBytes + scan * kLabScanBytes;
}

std::string Repeat(const std::string& s, int times) {
  std::string out;
  for (int i = 0; i < times; ++i) out += s;
  return out;
}

// A cloud case: {D}/`file` holds `bytes` and is the cloud `args` name; the
// message names the file and holds `parts`.
Case CloudCase(const std::string& name, const std::string& command,
               const std::vector<std::string>& args, const std::string& file,
               const std::string& bytes, std::vector<std::string> parts) {
  parts.insert(parts.begin(), "{D}/" + file);
  return {name, command, args, kExitBadInput, parts, Writes(file, bytes)};
}

// A PLY header of `format` with an `element vertex` of `count` and the
// properties `properties` (one per line), then `body`.
std::string Ply(const std::string& format, const std::string& count,
                const std::string& properties, const std::string& body) {
  return "ply\nformat " + format + "\nelement vertex " + count + "\n" +
         properties + "end_header\n" + body;
}
constexpr char kXyzFloat[] =
    "property float x\nproperty float y\nproperty float z\n";

std::vector<Case> PlyCases() {
  const auto evaluate = [](const std::string& file) {
    return EvaluateArgs({"--cloud", "{D}/" + file});
  };
  const auto colorize = [](const std::string& file) {
    return Colorize({"--cloud", "{D}/" + file});
  };
  const std::string a = "ascii 1.0";
  return {
      CloudCase("PlyBadMagic", "evaluate", evaluate("bad.ply"), "bad.ply",
                "plx\n" + Ply(a, "1", kXyzFloat, "0 0 1\n").substr(4),
                {"'magic'", "'plx'"}),
      CloudCase("PlyEmpty", "colorize", colorize("bad.ply"), "bad.ply", "",
                {"'magic'", "no header line"}),
      CloudCase(
          "PlyNoEndHeader", "evaluate", evaluate("bad.ply"), "bad.ply",
          "ply\nformat ascii 1.0\nelement vertex 1\n" + std::string(kXyzFloat),
          {"'end_header'"}),
      CloudCase("PlyFormatVersionTwo", "colorize", colorize("bad.ply"),
                "bad.ply", Ply("ascii 2.0", "1", kXyzFloat, "0 0 1\n"),
                {"'format'", "'format ascii 2.0'"}),
      CloudCase("PlyUnknownFormat", "evaluate", evaluate("bad.ply"), "bad.ply",
                Ply("binary_middle_endian 1.0", "1", kXyzFloat, ""),
                {"'format'", "binary_middle_endian"}),
      CloudCase("PlyVertexCountHuge", "evaluate", evaluate("bad.ply"),
                "bad.ply", Ply(a, "1000000000000000", kXyzFloat, "0 0 1\n"),
                {"'element vertex'", "[0, 2^31)", "1000000000000000"}),
      CloudCase("PlyVertexCountNegative", "colorize", colorize("bad.ply"),
                "bad.ply", Ply(a, "-5", kXyzFloat, "0 0 1\n"),
                {"'element vertex'", "'-5'"}),
      CloudCase("PlyCoordinateIsText", "evaluate", evaluate("bad.ply"),
                "bad.ply", Ply(a, "1", kXyzFloat, "0 zero 1\n"),
                {"'vertex[0].y'", "'zero'"}),
      CloudCase("PlyRowTooShort", "colorize", colorize("bad.ply"), "bad.ply",
                Ply(a, "2", kXyzFloat, "0 0 1\n0 0\n"),
                {"'vertex data'", "truncated"}),
      CloudCase("PlyCoordinateIsNaN", "evaluate", evaluate("bad.ply"),
                "bad.ply", Ply(a, "2", kXyzFloat, "0 0 1\nnan 0 1\n"),
                {"'vertex[1].x'", "finite"}),
      CloudCase("PlyNoX", "colorize", colorize("bad.ply"), "bad.ply",
                Ply(a, "1", "property float y\nproperty float z\n", "0 1\n"),
                {"'element vertex'", "no 'x'"}),
      CloudCase(
          "PlyUnknownPropertyType", "evaluate", evaluate("bad.ply"), "bad.ply",
          Ply(a, "1", "property float x\nproperty float y\nproperty quad z\n",
              "0 0 1\n"),
          {"'element vertex.property[2]'", "'property quad z'"}),
      CloudCase("PlyListCoordinate", "colorize", colorize("bad.ply"), "bad.ply",
                Ply(a, "1",
                    "property list uchar float x\nproperty float y\n"
                    "property float z\n",
                    "2 1 1 0 0\n"),
                {"'element vertex.property[0]'", "a list"}),
      CloudCase("PlyUnknownHeaderLine", "evaluate", evaluate("bad.ply"),
                "bad.ply",
                "ply\nformat ascii 1.0\ncolour 3\nelement vertex 1\n" +
                    std::string(kXyzFloat) + "end_header\n0 0 1\n",
                {"'header'", "'colour 3'"}),
      CloudCase("PlyBinaryTruncated", "evaluate",
                EvaluateArgs({"--reference", "{D}/bad.ply"}), "bad.ply",
                Ply("binary_little_endian 1.0", "10", kXyzFloat,
                    std::string(20, '\0')),
                {"'vertex data'", "120 bytes", "20 bytes"}),
      CloudCase("PlyNoPoints", "evaluate", evaluate("bad.ply"), "bad.ply",
                Ply(a, "0", kXyzFloat, ""), {"'points'", "an empty cloud"}),
  };
}

std::string Pcd(const std::string& fields, const std::string& size,
                const std::string& type, const std::string& count,
                const std::string& width, const std::string& points,
                const std::string& data, const std::string& body) {
  return "VERSION 0.7\nFIELDS " + fields + "\nSIZE " + size + "\nTYPE " + type +
         "\nCOUNT " + count + "\nWIDTH " + width + "\nHEIGHT 1\nPOINTS " +
         points + "\nDATA " + data + "\n" + body;
}
// x y z float, `n` points (WIDTH and POINTS), DATA `data`, then `body`.
std::string PcdXyz(const std::string& n, const std::string& data,
                   const std::string& body) {
  return Pcd("x y z", "4 4 4", "F F F", "1 1 1", n, n, data, body);
}

std::vector<Case> PcdCases() {
  const auto evaluate = [](const std::string& file) {
    return EvaluateArgs({"--cloud", "{D}/" + file});
  };
  const auto colorize = [](const std::string& file) {
    return Colorize({"--cloud", "{D}/" + file});
  };
  return {
      CloudCase("PcdEmpty", "evaluate", evaluate("bad.pcd"), "bad.pcd", "",
                {"'magic'", "PCD header"}),
      CloudCase("PcdNoFields", "colorize", colorize("bad.pcd"), "bad.pcd",
                "VERSION 0.7\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\n"
                "HEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n",
                {"'FIELDS'", "a FIELDS line"}),
      CloudCase(
          "PcdSizeOfTwoEntries", "evaluate", evaluate("bad.pcd"), "bad.pcd",
          Pcd("x y z", "4 4", "F F F", "1 1 1", "1", "1", "ascii", "0 0 1\n"),
          {"'SIZE'", "3 entries", "got 2"}),
      CloudCase("PcdPointsDisagreeWithWidth", "colorize", colorize("bad.pcd"),
                "bad.pcd",
                Pcd("x y z", "4 4 4", "F F F", "1 1 1", "2", "3", "ascii",
                    "0 0 1\n1 0 1\n"),
                {"'POINTS'", "WIDTH * HEIGHT = 2", "got 3"}),
      CloudCase("PcdUnknownData", "evaluate", evaluate("bad.pcd"), "bad.pcd",
                PcdXyz("1", "zipped", "0 0 1\n"), {"'DATA'", "'DATA zipped'"}),
      CloudCase("PcdCompressedTruncated", "colorize", colorize("bad.pcd"),
                "bad.pcd", PcdXyz("2", "binary_compressed", Bytes(16)),
                {"'data'", "truncated"}),
      CloudCase("PcdValueIsText", "evaluate", evaluate("bad.pcd"), "bad.pcd",
                PcdXyz("2", "ascii", "0 a 1\n1 0 1\n"),
                {"'point[0].y'", "'a'"}),
      CloudCase(
          "PcdUnknownType", "colorize", colorize("bad.pcd"), "bad.pcd",
          Pcd("x y z", "4 4 4", "F F Q", "1 1 1", "1", "1", "ascii", "0 0 1\n"),
          {"'TYPE'", "TYPE Q"}),
      CloudCase(
          "PcdFloatOfThreeBytes", "evaluate", evaluate("bad.pcd"), "bad.pcd",
          Pcd("x y z", "4 4 3", "F F F", "1 1 1", "1", "1", "ascii", "0 0 1\n"),
          {"'TYPE'", "SIZE 3"}),
      CloudCase("PcdWidthNegative", "colorize", colorize("bad.pcd"), "bad.pcd",
                PcdXyz("-1", "ascii", "0 0 1\n"), {"'WIDTH'", "'WIDTH -1'"}),
      CloudCase("PcdWidthHuge", "evaluate", evaluate("bad.pcd"), "bad.pcd",
                PcdXyz("1000000000000", "binary", ""),
                {"'WIDTH'", "[0, 2^31)"}),
      CloudCase(
          "PcdNoX", "colorize", colorize("bad.pcd"), "bad.pcd",
          Pcd("a y z", "4 4 4", "F F F", "1 1 1", "1", "1", "ascii", "0 0 1\n"),
          {"'FIELDS'", "no 'x'"}),
      CloudCase("PcdCoordinateIsNaN", "evaluate", evaluate("bad.pcd"),
                "bad.pcd", PcdXyz("2", "ascii", "nan 0 1\n1 0 1\n"),
                {"'point[0].x'", "finite"}),
      CloudCase("PcdBinaryTruncated", "colorize", colorize("bad.pcd"),
                "bad.pcd", PcdXyz("4", "binary", std::string(10, '\0')),
                {"'data'", "48 bytes", "10 bytes"}),
      CloudCase("PcdNoDataLine", "evaluate", evaluate("bad.pcd"), "bad.pcd",
                "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                "COUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\n",
                {"'DATA'", "no DATA line"}),
      CloudCase("PcdViewpointOfThreeNumbers", "colorize", colorize("bad.pcd"),
                "bad.pcd",
                "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                "COUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nVIEWPOINT 0 0 0\nPOINTS 1\n"
                "DATA ascii\n0 0 1\n",
                {"'VIEWPOINT'", "seven numbers"}),
  };
}

std::vector<Case> XyzCases() {
  const auto evaluate = [](const std::string& file) {
    return EvaluateArgs({"--cloud", "{D}/" + file});
  };
  const auto colorize = [](const std::string& file) {
    return Colorize({"--cloud", "{D}/" + file});
  };
  return {
      CloudCase("XyzTwoColumns", "evaluate", evaluate("bad.xyz"), "bad.xyz",
                "0 1\n2 3\n", {"'line 1'", "got 2"}),
      CloudCase("XyzValueIsText", "colorize", colorize("bad.xyz"), "bad.xyz",
                "0 1 a\n", {"'line 1'", "'0 1 a'"}),
      CloudCase("XyzCoordinateIsNaN", "evaluate", evaluate("bad.txt"),
                "bad.txt", "0 1 2\nnan 1 2\n", {"'line 2'", "finite"}),
      CloudCase("XyzEmpty", "colorize", colorize("bad.xyz"), "bad.xyz", "",
                {"'points'", "an empty cloud"}),
      CloudCase("XyzRagged", "evaluate", evaluate("bad.asc"), "bad.asc",
                "0 1 2\n0 1 2 4 5 6\n", {"'line 2'", "3 values"}),
      CloudCase("XyzValueOverflows", "colorize", colorize("bad.xyz"), "bad.xyz",
                "0 1 1e400\n", {"'line 1'", "1e400"}),
      CloudCase("XyzLineOfAMillionValues", "evaluate", evaluate("bad.xyz"),
                "bad.xyz", Repeat("1 ", 1000000) + "\n", {"'line 1'"}),
      CloudCase("CloudExtensionUnknown", "colorize", colorize("cloud.las"),
                "cloud.las", "0 0 1\n", {"'extension'"}),
      // The fuzzing pass's leftover: binary bytes (an escape sequence, NUL,
      // 0xff) were echoed raw; now a short excerpt, escaped.
      [] {
        Case c = CloudCase(
            "XyzBinaryGarbageIsNotEchoed", "evaluate",
            EvaluateArgs({"--cloud", "{D}/bad.xyz"}), "bad.xyz",
            std::string("\x1b[2J\0\xff\xfe", 7) + Repeat("\x01", 200) + "\n",
            {"'line 1'", "'\\x1b[2J\\x00\\xff\\xfe\\x01", "...'"});
        c.absent = {"\x1b", std::string(1, '\0'), "\xff", "\x01\x01"};
        return c;
      }(),
  };
}

// A sweep case: the lab's sweep with `bytes` written at `offset`, given
// to `command` (cloud or calibrate-axis); the message names the sweep and
// the field.
Case SweepCase(const std::string& name, const std::string& command,
               size_t offset, const std::string& bytes,
               const std::string& field, const std::string& got = "") {
  std::vector<std::string> message = {"{D}/sweep.sweep", field};
  if (!got.empty()) message.push_back(got);
  return {name,
          command,
          command == "cloud" ? CloudArgs() : AxisArgs(),
          kExitBadInput,
          message,
          [offset, bytes](const fs::path& d) { PatchSweep(d, offset, bytes); }};
}

std::vector<Case> SweepCases() {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  return {
      SweepCase("SweepBadMagic", "cloud", 0, "MMCALSWQ", "'magic'",
                "\"MMCALSWQ\""),
      SweepCase("SweepVersionTwo", "calibrate-axis", 8, Bytes(uint32_t{2}),
                "'version'", "got 2"),
      SweepCase("SweepScanCountHuge", "cloud", 12, Bytes(uint32_t{100000000}),
                "'scans[4]'", "truncated"),
      SweepCase("SweepBeamCountHuge", "calibrate-axis", 16,
                Bytes(uint32_t{0xffffffff}), "'scans[0].num_ranges'",
                "4294967295"),
      SweepCase("SweepCountsPerTurnZero", "cloud", 20, Bytes(uint32_t{0}),
                "'servo_counts_per_turn'", "got 0"),
      SweepCase("SweepScanTimeNaN", "calibrate-axis", 24,
                Bytes(std::numeric_limits<double>::quiet_NaN()),
                "'scan_time_s'", "nan"),
      SweepCase("SweepRangeMinAboveMax", "cloud", 32, Bytes(10.0),
                "'range_max_m'", "> range_min_m"),
      SweepCase("SweepScanOfOtherBeamCount", "calibrate-axis", ScanAt(1) + 48,
                Bytes(uint32_t{39}), "'scans[1].num_ranges'", "got 39"),
      SweepCase("SweepRangeIsNaN", "cloud", ScanAt(0) + 52, Bytes(nan),
                "'scans[0].ranges_m[0]'", "nan"),
      SweepCase("SweepRangeNegative", "calibrate-axis", ScanAt(2) + 56,
                Bytes(-1.0f), "'scans[2].ranges_m[1]'", "-1"),
      SweepCase("SweepTimestampRepeated", "cloud", ScanAt(1), Bytes(0.0),
                "'scans[1].timestamp_s'", "strictly increasing"),
      SweepCase("SweepAngleIncrementZero", "calibrate-axis", ScanAt(0) + 40,
                Bytes(0.0), "'scans[0].angle_increment_rad'", "got 0"),
      SweepCase("SweepServoAngleInfinite", "cloud", ScanAt(3) + 8, Bytes(inf),
                "'scans[3].servo_angle_start_rad'", "inf"),
      {"SweepTrailingBytes",
       "calibrate-axis",
       AxisArgs(),
       kExitBadInput,
       {"{D}/sweep.sweep", "'num_scans'", "2 trailing bytes"},
       [](const fs::path& d) {
         WriteText(d / kSweep, ReadText(d / kSweep) + "xx");
       }},
      {"SweepHeaderOnly",
       "cloud",
       CloudArgs(),
       kExitBadInput,
       {"{D}/sweep.sweep", "'header'", "got 30 bytes"},
       [](const fs::path& d) {
         WriteText(d / kSweep, ReadText(d / kSweep).substr(0, 30));
       }},
      {"SweepEmpty",
       "calibrate-axis",
       AxisArgs(),
       kExitBadInput,
       {"{D}/sweep.sweep", "'header'"},
       Writes(kSweep, "")},
  };
}

// calibrate-stereo over the lab's target.yaml holding `text`.
Case TargetCase(const std::string& name, const std::string& text,
                std::vector<std::string> parts) {
  parts.insert(parts.begin(), "{D}/target.yaml");
  return {name,  "calibrate-stereo",   StereoArgs(), kExitBadInput,
          parts, Writes(kTarget, text)};
}

std::vector<Case> TargetCases() {
  const std::string board = "type: chessboard\nrows: 6\ncols: 9\n";
  const std::string grid =
      "type: aprilgrid\nrows: 6\ncols: 6\ntag_size_m: 0.088\n";
  return {
      TargetCase("TargetUnknownType",
                 "type: checkers\nrows: 6\ncols: 9\nsquare_size_m: 0.04\n",
                 {"'type'", "'checkers'"}),
      TargetCase("TargetRowsZero",
                 "type: chessboard\nrows: 0\ncols: 9\nsquare_size_m: 0.04\n",
                 {"'rows'", "[2, 1000]", "got 0"}),
      TargetCase("TargetRowsHuge",
                 "type: chessboard\nrows: 100000\ncols: 9\n"
                 "square_size_m: 0.04\n",
                 {"'rows'", "[2, 1000]", "100000"}),
      TargetCase("TargetRowsIsText",
                 "type: chessboard\nrows: six\ncols: 9\nsquare_size_m: 0.04\n",
                 {"'rows'", "'six'"}),
      TargetCase("TargetSquareNegative", board + "square_size_m: -0.04\n",
                 {"'square_size_m'", "-0.04"}),
      TargetCase("TargetSquareIsNaN", board + "square_size_m: .nan\n",
                 {"'square_size_m'", "'.nan'"}),
      TargetCase("TargetUnknownFamily",
                 grid + "tag_spacing: 0.3\ntag_family: tag25h9\n",
                 {"'tag_family'", "'tag25h9'"}),
      TargetCase("TargetTagSpacingNegative",
                 grid + "tag_spacing: -1\ntag_family: tag36h11\n",
                 {"'tag_spacing'", "got -1"}),
      TargetCase("TargetUnknownKey",
                 board + "square_size_m: 0.04\nsquare_mm: 40\n",
                 {"'square_mm'", "an unknown field"}),
      TargetCase("TargetIsAScalar", "chessboard\n",
                 {"'<document>'", "'chessboard'"}),
      TargetCase("TargetEmpty", "", {"'<document>'", "an empty value"}),
      TargetCase("TargetNotYaml", "type: [chessboard\n", {"not valid YAML"}),
      TargetCase("TargetTabIndent", "type:\tchessboard\n\trows: 6\n",
                 {"not valid YAML", "tab"}),
      {"TargetIsADirectory",
       "calibrate-stereo",
       StereoArgs(),
       kExitBadInput,
       {"{D}/target.yaml"},
       [](const fs::path& d) {
         fs::remove(d / kTarget);
         fs::create_directories(d / kTarget);
       }},
  };
}

// The lab's OpenCV stereo YAML (calib/camera/camera_io.h), read by colorize
// as --stereo (told from stereo.yaml by its %YAML: directive).
constexpr char kOpenCv[] = "opencv_stereo.yaml";

// Replaces the data of the OpenCV matrix `key` in the lab's OpenCV YAML.
void ReplaceOpenCvData(const fs::path& d, const std::string& key,
                       const std::string& data) {
  std::string text = ReadText(d / kOpenCv);
  const size_t at = text.find(key + ": !!opencv-matrix");
  ASSERT_NE(at, std::string::npos) << key;
  const size_t begin = text.find("data: [", at);
  const size_t end = text.find(']', begin);
  ASSERT_NE(end, std::string::npos) << key;
  text.replace(begin, end + 1 - begin, "data: [ " + data + " ]");
  WriteText(d / kOpenCv, text);
}

Case OpenCvCase(const std::string& name,
                const std::function<void(const fs::path&)>& corrupt,
                std::vector<std::string> parts) {
  parts.insert(parts.begin(), "{D}/opencv_stereo.yaml");
  return {name,
          "colorize",
          Colorize({"--stereo", "{D}/opencv_stereo.yaml"}),
          kExitBadInput,
          parts,
          corrupt};
}

std::vector<Case> OpenCvCases() {
  const auto replace = [](const std::string& from, const std::string& to) {
    return [from, to](const fs::path& d) { Replace(d / kOpenCv, from, to); };
  };
  const auto data = [](const std::string& key, const std::string& values) {
    return
        [key, values](const fs::path& d) { ReplaceOpenCvData(d, key, values); };
  };
  return {
      OpenCvCase("OpenCvNoK1", replace("K1:", "K9:"), {"'K1'", "no such key"}),
      OpenCvCase("OpenCvK1OfTwoRows", replace("rows: 3", "rows: 2"),
                 {"'K1'", "got 2x3"}),
      OpenCvCase("OpenCvD1OfSevenColumns", replace("cols: 5", "cols: 7"),
                 {"'D1'", "got 1x7"}),
      // libFuzzer's finding (fuzz_stereo_yaml, oom-9ffead4d): a corrupt
      // `cols` had cv::read allocate 16 GiB; the declared size is now
      // checked first.
      OpenCvCase("OpenCvColsCorrupt", replace("cols: 5", "cols:$5"),
                 {"'D1'", "no integer rows and cols"}),
      OpenCvCase("OpenCvColsHuge", replace("cols: 5", "cols: 2000000000"),
                 {"'D1'", "got 1x2000000000"}),
      OpenCvCase("OpenCvRNotARotation",
                 data("R", "1.5, 0., 0., 0., 1., 0., 0., 0., 1."),
                 {"'R'", "rotation matrix", "det = 1.5"}),
      OpenCvCase("OpenCvTIsNaN", data("T", ".Nan, 0., 0."),
                 {"'T'", "NaN or infinity"}),
      // Integer matrix data where real calibration values are expected
      // (the fuzzing pass's leftover: K1 as uint8 was converted silently).
      OpenCvCase("OpenCvK1OfUint8", replace("dt: d", "dt: u"),
                 {"'K1'", "floating-point data", "dt 'u'"}),
      OpenCvCase("OpenCvBaselineZero", data("T", "0., 0., 0."),
                 {"'T'", "baseline", "[1 mm, 10 m]", "|t| = 0 m"}),
      OpenCvCase("OpenCvBaselineInMillimetres", data("T", "-120., 0., 0."),
                 {"'T'", "baseline", "|t| = 120 m"}),
      OpenCvCase("OpenCvK1WithSkew",
                 data("K1", "60., 5., 31.5, 0., 60., 23.5, 0., 0., 1."),
                 {"'K1'", "not of that form"}),
      OpenCvCase("OpenCvFocalNegative",
                 data("K2", "-60., 0., 31.5, 0., 60., 23.5, 0., 0., 1."),
                 {"'K2'", "fx = -60"}),
      OpenCvCase("OpenCvLensFoldsBack", data("D1", "-5., 0., 0., 0., 0."),
                 {"'D1'", "folds back"}),
      OpenCvCase("OpenCvWidthZero",
                 replace("image_width: 64", "image_width: 0"),
                 {"'image_width'", "got 0"}),
      OpenCvCase("OpenCvWidthIsText",
                 replace("image_width: 64", "image_width: wide"),
                 {"'image_width'", "a non-integer value"}),
      OpenCvCase("OpenCvNotWellFormed", replace("rows: 3", "rows: [3"),
                 {"'(file)'", "a parse error"}),
      OpenCvCase("OpenCvTruncated",
                 [](const fs::path& d) {
                   const std::string text = ReadText(d / kOpenCv);
                   WriteText(d / kOpenCv, text.substr(0, text.size() / 2));
                 },
                 {"'(file)'"}),
      {"StereoLensFoldsBack",
       "colorize",
       Colorize(),
       kExitBadInput,
       {"{D}/stereo.yaml", "cameras.right.intrinsics", "folds back"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["cameras"]["right"]["intrinsics"][4] = -5.0;
         });
       }},
      {"StereoLensFoldsBackForExtrinsic",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {"{D}/stereo.yaml", "cameras.left.intrinsics", "folds back"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["cameras"]["left"]["intrinsics"][4] = -5.0;
         });
       }},
  };
}

// A dataset case: the lab's dataset.yaml edited by `corrupt`, read by
// `command` (calibrate-extrinsic unless given); the message names `file`
// (under {D}/lab) and holds `parts`.
Case DatasetIndexCase(const std::string& name, const std::string& file,
                      std::vector<std::string> parts,
                      const std::function<void(const fs::path&)>& corrupt) {
  parts.insert(parts.begin(), "{D}/lab/" + file);
  return {name,   "calibrate-extrinsic", ExtrinsicArgs(), kExitBadInput, parts,
          corrupt};
}

std::vector<Case> DatasetIndexCases() {
  const auto replace = [](const std::string& from, const std::string& to) {
    return [from, to](const fs::path& d) {
      Replace(d / kLab / kDatasetFile, from, to);
    };
  };
  const auto remove = [](const std::string& file) {
    return [file](const fs::path& d) { fs::remove(d / kLab / file); };
  };
  const std::string y = kDatasetFile;
  return {
      DatasetIndexCase("DatasetFormatWrong", y, {"'format'", "'mmcal-data'"},
                       replace("mmcal-dataset", "mmcal-data")),
      DatasetIndexCase("DatasetVersionNine", y, {"'format_version'", "got 9"},
                       replace("format_version: 1", "format_version: 9")),
      DatasetIndexCase("DatasetBoardPairsNegative", y,
                       {"'contents.board_pairs'", "-2"},
                       replace("board_pairs: 0", "board_pairs: -2")),
      DatasetIndexCase("DatasetBoardPairsWithoutImages", "target.yaml",
                       {"board"}, replace("board_pairs: 0", "board_pairs: 3")),
      DatasetIndexCase("DatasetSyntheticNotABool", y,
                       {"'synthetic'", "'maybe'"},
                       replace("synthetic: false", "synthetic: maybe")),
      DatasetIndexCase("DatasetUnknownKey", y,
                       {"'comment'", "an unknown field"},
                       replace("synthetic:", "comment: x\nsynthetic:")),
      DatasetIndexCase("DatasetSourcesIsAScalar", y, {"'sources'", "'5'"},
                       replace("synthetic:", "sources: 5\nsynthetic:")),
      DatasetIndexCase(
          "DatasetSeedIsText", y, {"'seed'", "'one'"},
          replace("synthetic: false", "synthetic: true\nseed: one")),
      DatasetIndexCase("DatasetContentsUnknownKey", y,
                       {"'contents.lidar'", "an unknown field"},
                       replace("board_pairs:", "lidar: true\n  board_pairs:")),
      DatasetIndexCase(
          "DatasetReferenceDeclaredButMissing", kDatasetReferenceCloudFile,
          {"'contents.reference_cloud'", "no such file"},
          replace("reference_cloud: false", "reference_cloud: true")),
      DatasetIndexCase("DatasetTruthDeclaredButMissing", kDatasetTruthFile,
                       {"'contents.truth'", "no such file"},
                       replace("truth: false", "truth: true")),
      DatasetIndexCase("DatasetBallDistancesMissing", kDatasetBallDistancesFile,
                       {"'ball_distances'", "no such file"},
                       remove(kDatasetBallDistancesFile)),
      DatasetIndexCase("DatasetSceneImageMissing", kDatasetSceneRightImage,
                       {"'scene_pair'", "no such file"},
                       remove(kDatasetSceneRightImage)),
      DatasetIndexCase("DatasetNotYaml", y, {"not valid YAML"},
                       Writes(std::string(kLab) + "/" + y, "format: [\n")),
      DatasetIndexCase("DatasetEmpty", y, {"'<document>'", "an empty value"},
                       Writes(std::string(kLab) + "/" + y, "")),
      DatasetIndexCase("DatasetIndexIsASymlinkLoop", y,
                       {"Too many levels of symbolic links"},
                       [](const fs::path& d) {
                         fs::remove(d / kLab / kDatasetFile);
                         SymlinkLoop(d / kLab / kDatasetFile);
                       }),
      DatasetIndexCase("DatasetIndexMissing", y, {"no such file"},
                       remove(kDatasetFile)),
  };
}

std::vector<Case> BallDistanceCases() {
  const auto ball_case = [](const std::string& name,
                            std::vector<std::string> parts,
                            const std::function<void(YAML::Node&)>& edit) {
    parts.insert(parts.begin(), "{D}/lab/ball_distances.yaml");
    return Case{name,
                "calibrate-extrinsic",
                ExtrinsicArgs(),
                kExitBadInput,
                parts,
                [edit](const fs::path& d) {
                  EditYaml(d / kLab / kDatasetBallDistancesFile, edit);
                }};
  };
  return {
      ball_case("BallsFormatWrong", {"'format'"},
                [](YAML::Node& r) { r["format"] = "mmcal-balls"; }),
      ball_case("BallsVersionTwo", {"'format_version'"},
                [](YAML::Node& r) { r["format_version"] = 2; }),
      ball_case("BallsSigmaNegative", {"distances[0].sigma_m"},
                [](YAML::Node& r) { r["distances"][0]["sigma_m"] = -0.001; }),
      ball_case("BallsSameBallTwice", {"distances[1].ids"},
                [](YAML::Node& r) {
                  r["distances"][1]["ids"] = std::vector<int>{2, 2};
                }),
      ball_case("BallsDistanceNegative", {"distances[2].distance_m"},
                [](YAML::Node& r) { r["distances"][2]["distance_m"] = -0.5; }),
      ball_case("BallsIdsOfThree", {"distances[0].ids"},
                [](YAML::Node& r) {
                  r["distances"][0]["ids"] = std::vector<int>{0, 1, 2};
                }),
      ball_case("BallsUnknownKey", {"'tape'", "an unknown field"},
                [](YAML::Node& r) { r["tape"] = "steel"; }),
      ball_case("BallsDocumentIsASequence", {"<document>"},
                [](YAML::Node& r) { r = YAML::Load("[1, 2]"); }),
  };
}

// simulate over a copy of configs/scenes/test_small.yaml (in {D}/scenes/,
// beside a copy of configs/targets/) with `find` replaced by `with`.
Case SceneCase(const std::string& name, const std::string& find,
               const std::string& with, std::vector<std::string> parts) {
  parts.insert(parts.begin(), "{D}/scenes/scene.yaml");
  return {name,
          "simulate",
          SimulateArgs({"--scene", "{D}/scenes/scene.yaml"}),
          kExitBadInput,
          parts,
          [find, with](const fs::path& d) {
            CopyAndReplace(d, "configs/targets/chessboard_9x6_40mm.yaml",
                           "targets/chessboard_9x6_40mm.yaml");
            CopyAndReplace(d, "configs/scenes/test_small.yaml",
                           "scenes/scene.yaml", find, with);
          }};
}

std::vector<Case> SceneCases() {
  return {
      SceneCase("SceneBallRadiusNegative", "radius_m: 0.02", "radius_m: -0.02",
                {"'spheres[0].radius_m'", "-0.02"}),
      SceneCase("SceneBallRadiusIsNaN", "radius_m: 0.02", "radius_m: .nan",
                {"'spheres[0].radius_m'", "'.nan'"}),
      SceneCase("SceneUnknownKey", "version: 1", "version: 1\ncolour: red",
                {"'colour'", "an unknown field"}),
      SceneCase("SceneVersionSeven", "version: 1", "version: 7",
                {"'version'", "got 7"}),
      SceneCase("SceneUnknownMaterial", "material: floor", "material: marble",
                {"'rectangles[0].material'", "'marble'"}),
      SceneCase("SceneAxisNotUnit", "u_axis: [1, 0, 0]", "u_axis: [2, 0, 0]",
                {"'rectangles[0].u_axis'", "norm 2"}),
      SceneCase("SceneAxesParallel", "v_axis: [0, 1, 0]", "v_axis: [1, 0, 0]",
                {"'rectangles[0].v_axis'", "orthogonal"}),
      SceneCase("SceneTargetMissing", "../targets/chessboard_9x6_40mm.yaml",
                "../targets/none.yaml", {"'boards.target'", "none.yaml"}),
      SceneCase("SceneBoardRotationIsNaN", "[1.2092, -1.2092, 1.2092]",
                "[.nan, 0, 0]",
                {"'boards.world_from_board[0].rotation_vector_rad[0]'"}),
      SceneCase("SceneTwoRotationForms", "yaw_deg: 30",
                "yaw_deg: 30\n      rotation_vector_rad: [0, 0, 1]",
                {"'boards.world_from_board[1].yaw_deg'", "only one of"}),
      SceneCase("SceneColourOutOfRange", "rgb: [1.0, 0.45, 0.05]",
                "rgb: [2.0, 0.45, 0.05]", {"'materials[2].rgb'", "[0, 1]"}),
      SceneCase("SceneUnknownTexture", "texture: noise", "texture: plaid",
                {"'materials[0].texture'", "'plaid'"}),
      SceneCase("SceneHalfSizeNegative", "half_u_m: 1.0", "half_u_m: -1.0",
                {"'rectangles[0].half_u_m'", "got -1"}),
      SceneCase("SceneBallTouchesNothing", "centre_m: [1.98, 1.60, 1.20]",
                "centre_m: [1.5, 1.60, 1.20]",
                {"impossible scene geometry", "spheres[0]", "touches no"}),
      SceneCase("SceneRigYawInfinite", "yaw_deg: 45", "yaw_deg: .inf",
                {"'rig.world_from_cloud.yaw_deg'", "'.inf'"}),
      SceneCase("SceneBallListTwice", "spheres:\n", "spheres: []\nspheres:\n",
                {"'spheres'", "a second 'spheres'"}),
      // The fuzzing pass's leftover: 1e300 m was accepted.
      SceneCase(
          "SceneRigTranslationAbsurd", "translation_m: [0.80, 0.80, 1.00]",
          "translation_m: [1e300, 0.80, 1.00]",
          {"'rig.world_from_cloud.translation_m'", "[-1000, 1000]", "1e+300"}),
      SceneCase("SceneBoardTranslationAbsurd", "translation_m: [1.4, 1.1, 1.2]",
                "translation_m: [1.4, -2e4, 1.2]",
                {"'boards.world_from_board[0].translation_m'", "-20000"}),
      SceneCase("SceneBallCentreAbsurd", "centre_m: [1.98, 1.60, 1.20]",
                "centre_m: [1.98, 1.60, 1e300]",
                {"'spheres[0].centre_m'", "[-1000, 1000]"}),
  };
}

// simulate with a copy of configs/rig_paper.yaml as --rig, `find` replaced
// by `with`.
Case RigCase(const std::string& name, const std::string& find,
             const std::string& with, std::vector<std::string> parts) {
  parts.insert(parts.begin(), "{D}/rig.yaml");
  return {name,
          "simulate",
          SimulateArgs({"--rig", "{D}/rig.yaml"}),
          kExitBadInput,
          parts,
          [find, with](const fs::path& d) {
            CopyAndReplace(d, "configs/rig_paper.yaml", "rig.yaml", find, with);
          }};
}

// The same on configs/rig_paper.yaml (its camera_realism and
// board_print blocks).
Case RealismRigCase(const std::string& name, const std::string& find,
                    const std::string& with, std::vector<std::string> parts) {
  parts.insert(parts.begin(), "{D}/rig.yaml");
  return {name,
          "simulate",
          SimulateArgs({"--rig", "{D}/rig.yaml"}),
          kExitBadInput,
          parts,
          [find, with](const fs::path& d) {
            CopyAndReplace(d, "configs/rig_paper.yaml", "rig.yaml", find, with);
          }};
}

std::vector<Case> RigCases() {
  return {
      RealismRigCase("RigRealismFNumberZero", "f_number: 2.0", "f_number: 0",
                     {"'camera_realism.defocus.f_number'", "[0.5, 32]"}),
      RealismRigCase("RigRealismSensorModelUnknown", "model: photon",
                     "model: poisson",
                     {"'camera_realism.sensor.model'", "'poisson'"}),
      RealismRigCase("RigRealismVignettingNegative", "coefficients: [-0.3]",
                     "coefficients: [-1.5]",
                     {"'camera_realism.vignetting.coefficients'", "(0, 2]"}),
      RealismRigCase("RigBoardPrintInMillimetres", "warp_x_m: 0.00075",
                     "warp_x_m: 0.75",
                     {"'board_print.warp_x_m'", "[-0.05, 0.05]"}),
      RealismRigCase("RigBoardFlexInMillimetres", "flex_sigma_m: 0.0006",
                     "flex_sigma_m: 0.6",
                     {"'board_print.flex_sigma_m'", "[0, 0.01]"}),
      RealismRigCase("RigPrintJitterNegative", "position_jitter_m: 0.00005",
                     "position_jitter_m: -0.00005",
                     {"'board_print.position_jitter_m'", "[0, 0.002]"}),
      RealismRigCase("RigJitterSeedNegative", "position_jitter_m: 0.00005",
                     "position_jitter_m: 0.00005, jitter_seed: -3",
                     {"'board_print.jitter_seed'", "[0, 4294967295]"}),
      RigCase("RigImageWidthZero", "image_width: 1280", "image_width: 0",
              {"'stereo.left.image_width'", "got 0"}),
      RigCase("RigFocalIsNaN", "fx: 755.7", "fx: .nan",
              {"'stereo.left.fx'", "'.nan'"}),
      RigCase("RigLensFoldsBack", "distortion: [-0.25", "distortion: [-5",
              {"'stereo.left.distortion'", "folds back"}),
      RigCase("RigMatrixNotARotation", "- [-0.005993939031",
              "- [-1.005993939031",
              {"'left_from_cloud.rotation_matrix'", "R R^T - I"}),
      RigCase("RigNoBeams", "num_beams: 683", "num_beams: 0",
              {"'lidar.num_beams'", "[2, 100000]"}),
      RigCase("RigBeamsAbsurd", "num_beams: 683", "num_beams: 2000000000",
              {"'lidar.num_beams'", "2000000000"}),
      RigCase("RigCountsPerTurnNegative", "counts_per_turn: 4096",
              "counts_per_turn: -1", {"'servo.counts_per_turn'", "got -1"}),
      RigCase("RigUnknownKey", "version: 1", "version: 1\nimu: {}",
              {"'imu'", "an unknown field"}),
      RigCase("RigStereoMissing",
              "stereo:", "stereo_pair:", {"'stereo_pair'", "an unknown field"}),
      RigCase("RigRangeMinAboveMax", "range_min_m: 0.02", "range_min_m: 6",
              {"'lidar.range_max_m'", "above range_min_m"}),
      RigCase("RigDuplicateKey", "scan_time_s: 0.1",
              "scan_time_s: 0.1\n  scan_time_s: 0.2",
              {"'lidar.scan_time_s'", "a second 'scan_time_s'"}),
      RigCase("RigAngleMinAbsurd", "angle_min_rad: -2.0923497946760147",
              "angle_min_rad: -20", {"'lidar.angle_min_rad'", "[-pi, pi]"}),
  };
}

// Declares a truth.yaml in the lab's dataset and writes it: the truth of
// the paper's rig (configs/rig_paper.yaml), the rest defaults.
void WriteLabTruth(const fs::path& d) {
  Replace(d / kLab / kDatasetFile, "truth: false", "truth: true");
  DatasetTruth truth;
  truth.rig = LoadRig(SourceFile("configs/rig_paper.yaml").string());
  WriteText(d / kLab / kDatasetTruthFile, SerializeTruth(truth));
}

// The lab's dataset declares a truth.yaml (contents.truth) holding the
// truth of the paper's rig (configs/rig_paper.yaml), edited by `edit`;
// calibrate reads it with the dataset's other inputs before any stage.
Case TruthCase(const std::string& name, std::vector<std::string> parts,
               const std::function<void(YAML::Node&)>& edit) {
  parts.insert(parts.begin(), "{D}/lab/truth.yaml");
  return {name,
          "calibrate",
          {"--dataset", "{D}/lab", "--out", "{D}/out/calib", "--threads", "1"},
          kExitBadInput,
          parts,
          [edit](const fs::path& d) {
            WriteLabTruth(d);
            EditYaml(d / kLab / kDatasetTruthFile, edit);
          }};
}

std::vector<Case> TruthCases() {
  return {
      TruthCase("TruthFormatWrong", {"'format'", "'mmcal-lies'"},
                [](YAML::Node& r) { r["format"] = "mmcal-lies"; }),
      TruthCase("TruthDocumentIsAScalar", {"'<document>'"},
                [](YAML::Node& r) { r = YAML::Node("truth"); }),
      TruthCase(
          "TruthRigFocalIsNaN", {"rig.stereo.left.fx"},
          [](YAML::Node& r) { r["rig"]["stereo"]["left"]["fx"] = "@NAN@"; }),
      TruthCase("TruthUnknownKey", {"'lies'", "an unknown field"},
                [](YAML::Node& r) { r["lies"] = 1; }),
      TruthCase("TruthPoseIsAScalar", {"world_from_cloud"},
                [](YAML::Node& r) { r["world_from_cloud"] = 2; }),
      TruthCase("TruthBallRadiusNegative", {"'ball_radius_m'"},
                [](YAML::Node& r) { r["ball_radius_m"] = -1; }),
      TruthCase("TruthSeedNegative", {"'seed'"},
                [](YAML::Node& r) { r["seed"] = -4; }),
  };
}

// calibrate-extrinsic-single with `camera` as --camera over one cloud and
// one image of the lab.
std::vector<std::string> SingleArgs(const std::string& camera) {
  return {"--camera", camera,
          "--clouds", "{D}/single/*.xyz",
          "--images", "{D}/single/*.png",
          "--out",    "{D}/out/single.yaml"};
}
void WriteSinglePair(const fs::path& d) {
  WriteText(d / "single" / "a.xyz", "0 0 1\n0.1 0 1\n0 0.1 1\n");
  WriteImage(d / "single" / "a.png");
}
Case SingleCameraCase(const std::string& name, const std::string& camera,
                      const std::string& why) {
  return {name,          "calibrate-extrinsic-single",       SingleArgs(camera),
          kExitBadFlags, {"--camera '" + camera + "'", why}, WriteSinglePair};
}

std::vector<Case> MoreFlagAndOutputCases() {
  const std::string cam = "60,60,31.5,23.5,64,48";
  return {
      SingleCameraCase("SingleCameraOfThreeNumbers", "1,1,1", "3 numbers"),
      SingleCameraCase("SingleCameraItemIsText", cam + ",nope",
                       "item 7 'nope'"),
      SingleCameraCase("SingleCameraFocalNegative", "-" + cam,
                       "fx and fy must be > 0"),
      SingleCameraCase("SingleCameraWidthZero", "60,60,31.5,23.5,0,48",
                       "width must be a positive"),
      SingleCameraCase("SingleCameraTrailingComma", cam + ",",
                       "a trailing comma"),
      SingleCameraCase("SingleCameraLensFoldsBack", cam + ",-5,0,0,0",
                       "not invertible over the image"),
      {"SingleCloudOfTwoColumns",
       "calibrate-extrinsic-single",
       SingleArgs(cam),
       kExitBadInput,
       {"{D}/single/a.xyz", "'line 1'"},
       [](const fs::path& d) {
         WriteSinglePair(d);
         WriteText(d / "single" / "a.xyz", "0 1\n");
       }},
      // A cloud far from its origin (the huge initial translation that hung
      // the single-camera solve): refused by the reader.
      {"SingleCloudFarFromItsOrigin",
       "calibrate-extrinsic-single",
       SingleArgs(cam),
       kExitBadInput,
       {"{D}/single/a.xyz", "'line 1'", "65536 m"},
       [](const fs::path& d) {
         WriteSinglePair(d);
         WriteText(d / "single" / "a.xyz",
                   "1e9 0 1e9\n1e9 0.1 1e9\n1e9 0.1 1.1e9\n");
       }},
      {"SingleCloudsAndImagesDisagree",
       "calibrate-extrinsic-single",
       SingleArgs(cam),
       kExitBadInput,
       {"--clouds {D}/single/*.xyz matches 1 files", "matches 2"},
       [](const fs::path& d) {
         WriteSinglePair(d);
         WriteImage(d / "single" / "b.png");
       }},
      FlagCase("ColorizeOcclusionRadiusHuge", "colorize", Colorize(),
               "occlusion_radius_cells", "33", "[0, 32]"),
      FlagCase("ColorizeZMinZero", "colorize", Colorize(), "z_min_m", "0",
               "(0, 1000]"),
      FlagCase("EvaluateErrorMaxZero", "evaluate", EvaluateArgs(),
               "error_max_m", "0", "(0, inf)"),
      FlagCase("AxisNearLimitNegative", "calibrate-axis", AxisArgs(),
               "near_limit_m", "-1", "[0, 1000]"),
      FlagCase("ExtrinsicThreadsHuge", "calibrate-extrinsic", ExtrinsicArgs(),
               "threads", "5000", "[1, 1024]"),
      {"ColorizeOutputIsADirectory",
       "colorize",
       Colorize({"--out", "{D}/out"}),
       kExitBadInput,
       {"{D}/out"}},
      {"ExtrinsicOutputIsADirectory",
       "calibrate-extrinsic",
       ExtrinsicArgs({"--out", "{D}/out"}),
       kExitBadInput,
       {"{D}/out"}},
      {"AxisOutputUnderAFile",
       "calibrate-axis",
       AxisArgs({"--out", "{D}/left.png/axis.yaml"}),
       kExitBadInput,
       {"{D}/left.png"}},
      {"SingleOutputIsADirectory",
       "calibrate-extrinsic-single",
       {"--camera", cam, "--clouds", "{D}/single/*.xyz", "--images",
        "{D}/single/*.png", "--out", "{D}/out"},
       kExitBadInput,
       {"{D}/out"},
       WriteSinglePair},
  };
}

// ---- degenerate data (docs/cli.md, "Degenerate data") ------------------

// A textured 8-bit colour image of the lab's size (seeded uniform noise):
// a scene image with something in it, so that a copy is a copy of content.
cv::Mat TexturedImage(uint64_t seed) {
  cv::Mat image(kHeight, kWidth, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  return image;
}

// The lab's scene pair replaced by one textured image written twice.
void CopiedScenePair(const fs::path& d) {
  const cv::Mat image = TexturedImage(19);
  ASSERT_TRUE(cv::imwrite((d / kLab / kDatasetSceneLeftImage).string(), image));
  ASSERT_TRUE(
      cv::imwrite((d / kLab / kDatasetSceneRightImage).string(), image));
}

// Three rendered board views (a 6 x 9 chessboard of 30 mm squares, 0.45 to
// 0.6 m from a 640 x 360 pinhole camera) in {D}/boards/left, and the same
// files again in {D}/boards/right: right images that copy the left.
constexpr int kBoardWidth = 640;
constexpr int kBoardHeight = 360;
void CopiedBoardPairs(const fs::path& d) {
  const TargetSpec target = TargetSpec::Chessboard(6, 9, 0.03);
  WriteText(d / "boards" / kTarget,
            "type: chessboard\nrows: 6\ncols: 9\nsquare_size_m: 0.03\n");
  CameraIntrinsics camera;
  camera.width = kBoardWidth;
  camera.height = kBoardHeight;
  camera.params = {460.0, 458.0, 318.7, 181.2, 0, 0, 0, 0, 0};
  struct View {
    double distance_m, tilt_x_deg, tilt_y_deg;
  };
  constexpr View kViews[] = {{0.45, 0, 0}, {0.5, 30, 0}, {0.6, 0, 35}};
  const Eigen::Vector3d centre_in_board(4 * 0.03, 2.5 * 0.03, 0.0);
  fs::create_directories(d / "boards" / "left");
  fs::create_directories(d / "boards" / "right");
  for (int i = 0; i < 3; ++i) {
    const Eigen::Quaterniond q =
        Eigen::AngleAxisd(kViews[i].tilt_x_deg * M_PI / 180,
                          Eigen::Vector3d::UnitX()) *
        Eigen::AngleAxisd(kViews[i].tilt_y_deg * M_PI / 180,
                          Eigen::Vector3d::UnitY());
    const Rigid3d left_from_board(
        q, Eigen::Vector3d(0, 0, kViews[i].distance_m) - q * centre_in_board);
    BoardRenderOptions options;
    options.supersampling = 2;
    options.seed = 100 + i;
    const cv::Mat image =
        RenderBoardImage(target, camera, left_from_board, options);
    const std::string name = "00" + std::to_string(i) + ".png";
    ASSERT_TRUE(cv::imwrite((d / "boards" / "left" / name).string(), image));
    ASSERT_TRUE(cv::imwrite((d / "boards" / "right" / name).string(), image));
  }
}

// A sweep of one wall (6 x 6 m, 1.5 m beside the servo axis, facing it:
// normal along the axis y), the paper's Hokuyo in steps of 32 counts: the
// offsets slide its points within the wall (tests/axis_calibration_test.cc,
// SingleSideWallIsFlagged).
void SingleWallSweep(const fs::path& d) {
  Scene scene;
  scene.materials.resize(1);
  scene.materials[0].name = "wall";
  Rectangle wall;
  wall.centre_in_world = Eigen::Vector3d(0, 1.5, 0);
  wall.u_axis = Eigen::Vector3d::UnitX();
  wall.v_axis = Eigen::Vector3d::UnitZ();
  wall.half_u_m = 3.0;
  wall.half_v_m = 3.0;
  scene.rectangles.push_back(wall);
  const RigConfig rig = LoadRig(SourceFile("configs/rig_paper.yaml").string());
  LidarSimOptions sim;
  sim.lidar = rig.lidar;
  sim.servo = rig.servo;
  sim.step_counts = 32;
  sim.num_threads = 1;
  WriteSweep((d / "wall.sweep").string(),
             SimulateSweep(scene, Rigid3d(), rig.servo_from_lidar, sim));
}

// Three scenes of one 0.3 m sphere for calibrate-extrinsic-single, the
// lidar and the camera at one place (camera_from_lidar = identity, the
// camera's 640 x 512 pinhole of f = 2000 px), the sphere 5 m ahead at x =
// -0.3, 0, +0.3 m, the middle one 5 mm off their line: nearly collinear
// centres, which Horn's closed form still takes (its exact-collinearity
// test, calib/core/horn.h, is numerical) and the solver's layout test
// refuses (BallLayoutOf, solvers/extrinsic_calibration.h; the rendered gym
// ball of
// solvers/single_camera_extrinsic_test.cc, GymBallCueFindsARenderedBall).
// Each scene: an XYZ cloud of the sphere's half that faces the lidar, and
// the image of the sphere's exact cone, anti-aliased.
constexpr char kSingleCamera[] = "2000,2000,319.5,255.5,640,512";
void CollinearSphereScenes(const fs::path& d) {
  constexpr double kRadiusM = 0.3;
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 512;
  camera.params = {2000.0, 2000.0, 319.5, 255.5, 0, 0, 0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d centre(-0.3 + 0.3 * k, k == 1 ? 0.105 : 0.1, 5.0);
    std::ostringstream cloud;
    cloud.precision(9);
    for (int i = 0; i < 30; ++i) {
      for (int j = 0; j < 30; ++j) {
        const double polar = 0.5 * M_PI * (i + 0.5) / 30;  // from -z
        const double azimuth = 2 * M_PI * (j + 0.5) / 30;
        const Eigen::Vector3d n(std::sin(polar) * std::cos(azimuth),
                                std::sin(polar) * std::sin(azimuth),
                                -std::cos(polar));
        const Eigen::Vector3d p = centre + kRadiusM * n;
        cloud << p.x() << " " << p.y() << " " << p.z() << "\n";
      }
    }
    const std::string name = "scene_" + std::to_string(k);
    WriteText(d / "single" / (name + ".xyz"), cloud.str());
    const std::vector<Eigen::Vector2d> outline =
        SphereOutlinePx(camera, SphereConeW(centre, kRadiusM), 720);
    cv::Mat image(camera.height, camera.width, CV_8UC3,
                  cv::Scalar(40, 60, 150));
    constexpr int kShift = 4;  // sub-pixel vertices
    std::vector<cv::Point> polygon;
    for (const Eigen::Vector2d& p : outline) {
      polygon.emplace_back(
          static_cast<int>(std::lround(p.x() * (1 << kShift))),
          static_cast<int>(std::lround(p.y() * (1 << kShift))));
    }
    cv::fillPoly(image, std::vector<std::vector<cv::Point>>{polygon},
                 cv::Scalar(150, 170, 155), cv::LINE_AA, kShift);
    ASSERT_TRUE(cv::imwrite((d / "single" / (name + ".png")).string(), image));
  }
}

// Data that parses but cannot be calibrated: exit 3 with the reason, and
// nothing written.
std::vector<Case> DegenerateCases() {
  const int kDegenerate = testing_cli::kExitSolveRefused;
  return {
      {"AxisSweepWithoutReturns",

       "calibrate-axis",
       AxisArgs(),
       testing_cli::kExitSolveRefused,
       {"the sweep {D}/sweep.sweep has too few usable returns",
        "0 points in its cloud", "no output written"},
       [](const fs::path& d) {
         WriteSweep((d / kSweep).string(),
                    testing_cli::StopAndGoSweep(4, 40, 16, -1.0, 0.05,
                                                [](double) { return 0.0f; }));
       }},
      {"ColorizeCloudOutOfView",
       "colorize",
       Colorize(),
       testing_cli::kExitSolveRefused,
       {"no point of {D}/cloud.ply could be coloured", "Nothing written"},
       [](const fs::path& d) {
         EditYaml(d / kExtrinsic, [](YAML::Node& r) {
           r["left_from_cloud"]["translation_m"] =
               std::vector<double>{0, 0, -100};
         });
       }},
      // 1. Identical left and right images.
      {"StereoRightImagesCopyTheLeft",
       "calibrate-stereo",
       {"--left", "{D}/boards/left", "--right", "{D}/boards/right", "--target",
        "{D}/boards/target.yaml", "--out", "{D}/out/stereo", "--threads", "1",
        "--progress=false"},
       kDegenerate,
       {"degenerate: the calibrated baseline", "one viewpoint",
        "no output written"},
       CopiedBoardPairs},
      {"ExtrinsicScenePairOneImageTwice",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kDegenerate,
       {"degenerate scene pair: {D}/lab/scene/left.png and "
        "{D}/lab/scene/right.png are one view imaged twice",
        "mean |left - right| = 0", "no output written"},
       CopiedScenePair},
      {"CalibrateScenePairOneImageTwice",
       "calibrate",
       {"--dataset", "{D}/lab", "--out", "{D}/out/calib", "--threads", "1",
        "--progress=false"},
       kDegenerate,
       {"failed at the scene pair stage",
        "degenerate scene pair: {D}/lab/scene/left.png", "nothing written"},
       [](const fs::path& d) {
         CopiedScenePair(d);
         Replace(d / kLab / kDatasetFile, "board_pairs: 0", "board_pairs: 1");
         WriteText(d / kLab / kDatasetTargetFile, ReadText(d / kTarget));
         WriteImage(d / kLab / kDatasetBoardsLeftDir / BoardImageName(0));
         WriteImage(d / kLab / kDatasetBoardsRightDir / BoardImageName(0));
       }},
      // 2. A zero or absurd baseline in a stereo.yaml read by a later
      // command: a file value outside its documented range is bad input
      // (exit 1, docs/cli.md), naming the file and the field.
      {"StereoYamlBaselineZero",
       "colorize",
       Colorize(),
       kExitBadInput,
       {"{D}/stereo.yaml", "'right_from_left.translation_m'", "[1 mm, 10 m]",
        "|t| = 0 m"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["right_from_left"]["translation_m"] = std::vector<double>{0, 0, 0};
         });
       }},
      {"ExtrinsicStereoYamlBaselineAbsurd",
       "calibrate-extrinsic",
       ExtrinsicArgs(),
       kExitBadInput,
       {"{D}/stereo.yaml", "'right_from_left.translation_m'", "|t| = 25 m"},
       [](const fs::path& d) {
         EditYaml(d / kStereo, [](YAML::Node& r) {
           r["right_from_left"]["translation_m"] =
               std::vector<double>{-25, 0, 0};
         });
       }},
      // 4. Collinear balls (here one sphere's centres over three scenes):
      // the rotation about their line is free.
      {"SingleCameraCollinearCentres",
       "calibrate-extrinsic-single",
       SingleArgs(kSingleCamera),
       kDegenerate,
       {"degenerate: the 3 balls seen by both sensors are collinear",
        "the rotation about that line cannot be determined",
        "no output written"},
       CollinearSphereScenes},
      // 5. A single wall: the axis offset needs two or more walls.
      {"AxisSingleWall",
       "calibrate-axis",
       AxisArgs({"--dataset", "{D}/wall.sweep"}),
       kDegenerate,
       {"a single plane was found", "two or more walls", "offset_x",
        "no output written"},
       SingleWallSweep},
  };
}

std::vector<Case> AllCases() {
  std::vector<Case> all;
  for (auto part :
       {PathCases(), StereoYamlCases(), ExtrinsicYamlCases(), AxisYamlCases(),
        DatasetCases(), FlagCases(), PlyCases(), PcdCases(), XyzCases(),
        SweepCases(), TargetCases(), OpenCvCases(), DatasetIndexCases(),
        BallDistanceCases(), SceneCases(), RigCases(), TruthCases(),
        MoreFlagAndOutputCases(), DegenerateCases()}) {
    all.insert(all.end(), part.begin(), part.end());
  }
  return all;
}

std::string Expand(std::string s, const std::string& dir) {
  for (size_t at; (at = s.find("{D}")) != std::string::npos;) {
    s.replace(at, 3, dir);
  }
  return s;
}

// Every path under `dir` (symlinks not followed).
std::set<std::string> Listing(const fs::path& dir) {
  std::set<std::string> paths;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; it != end;
       it.increment(ec)) {
    if (ec) break;
    paths.insert(it->path().string());
  }
  return paths;
}

class HostileInput : public testing_cli::ScratchDirTest,
                     public ::testing::WithParamInterface<Case> {};

TEST_P(HostileInput, RefusedWithTheDocumentedCodeAndNothingWritten) {
  const Case& c = GetParam();
  WriteLab(root_);
  c.corrupt(root_);
  const std::set<std::string> before = Listing(root_);
  std::vector<std::string> args;
  for (const std::string& a : c.args) args.push_back(Expand(a, root_.string()));
  const RunResult r = RunMmcal(c.command, args);
  EXPECT_EQ(r.exit_code, c.exit_code) << r.output;
  for (const std::string& part : c.message) {
    const std::string want = Expand(part, root_.string());
    EXPECT_TRUE(Contains(r.output, want)) << "no '" << want << "' in\n"
                                          << r.output;
  }
  for (const std::string& part : c.absent) {
    EXPECT_FALSE(Contains(r.output, part)) << "'" << part << "' in\n"
                                           << r.output;
  }
  const std::set<std::string> after = Listing(root_);
  for (const std::string& p : after) {
    EXPECT_TRUE(before.count(p)) << "new file after a refused run: " << p;
    EXPECT_EQ(p.find(".tmp."), std::string::npos) << p;
  }
}

INSTANTIATE_TEST_SUITE_P(Corpus, HostileInput, ::testing::ValuesIn(AllCases()),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return info.param.name;
                         });

// The lab itself is good: the runs the corpus corrupts succeed on it (so
// each case's refusal is the corruption's doing).
class HostileInputLab : public testing_cli::ScratchDirTest {};

TEST_F(HostileInputLab, CloudUnderTheAxisFileSucceeds) {
  WriteLab(root_);
  std::vector<std::string> args;
  for (const std::string& a : CloudArgs()) {
    args.push_back(Expand(a, root_.string()));
  }
  const RunResult r = RunMmcal("cloud", args);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(root_ / kOut / "cloud.ply"));
}

// cloud creates the folder of --out with its parents, as the commands that
// write a folder do.
TEST_F(HostileInputLab, CloudCreatesItsOutputFolder) {
  WriteLab(root_);
  const fs::path out = root_ / kOut / "new" / "deeper" / "cloud.ply";
  std::vector<std::string> args;
  for (const std::string& a : CloudArgs({"--out", out.string()})) {
    args.push_back(Expand(a, root_.string()));
  }
  const RunResult r = RunMmcal("cloud", args);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::is_regular_file(out)) << r.output;
}

TEST_F(HostileInputLab, LabFilesAreRead) {
  WriteLab(root_);
  EXPECT_NO_THROW(ReadStereoRigFile((root_ / kStereo).string()));
  EXPECT_NO_THROW(ReadStereoRigFile((root_ / "opencv_stereo.yaml").string()));
  EXPECT_NO_THROW(ReadExtrinsicYaml((root_ / kExtrinsic).string()));
  EXPECT_NO_THROW(ReadAxisCalibrationYaml((root_ / kAxis).string()));
  EXPECT_NO_THROW(ReadDatasetLayout((root_ / kLab).string()));
  EXPECT_NO_THROW(
      ReadBallDistances((root_ / kLab / kDatasetBallDistancesFile).string()));
}

// The files the corpus copies or writes before corrupting them read.
TEST_F(HostileInputLab, BaseFilesOfTheCorruptedCopiesAreRead) {
  WriteLab(root_);
  WriteLabTruth(root_);
  EXPECT_NO_THROW(ReadTruth((root_ / kLab / kDatasetTruthFile).string()));
  EXPECT_NO_THROW(ReadDatasetLayout((root_ / kLab).string()));
  CopyAndReplace(root_, "configs/targets/chessboard_9x6_40mm.yaml",
                 "targets/chessboard_9x6_40mm.yaml");
  CopyAndReplace(root_, "configs/scenes/test_small.yaml", "scenes/scene.yaml");
  EXPECT_NO_THROW(LoadSceneConfig((root_ / "scenes/scene.yaml").string()));
  CopyAndReplace(root_, "configs/rig_paper.yaml", "rig.yaml");
  EXPECT_NO_THROW(LoadRig((root_ / "rig.yaml").string()));
  EXPECT_NO_THROW(LoadTargetSpec((root_ / kTarget).string()));
}

TEST_F(HostileInputLab, CorpusIsLargeAndNamesAreUnique) {
  const std::vector<Case> all = AllCases();
  EXPECT_GE(all.size(), 200u);
  std::set<std::string> names;
  for (const Case& c : all) EXPECT_TRUE(names.insert(c.name).second) << c.name;
}

}  // namespace
}  // namespace mmcal
