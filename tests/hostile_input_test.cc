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
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "calib/cloud/point_cloud_io.h"
#include "calib/core/rigid.h"
#include "calib/lidar/sweep.h"
#include "datasets/dataset_io.h"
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

std::vector<Case> AllCases() {
  std::vector<Case> all;
  for (auto part : {PathCases(), StereoYamlCases(), ExtrinsicYamlCases(),
                    AxisYamlCases(), DatasetCases(), FlagCases()}) {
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
  EXPECT_NO_THROW(ReadExtrinsicYaml((root_ / kExtrinsic).string()));
  EXPECT_NO_THROW(ReadAxisCalibrationYaml((root_ / kAxis).string()));
  EXPECT_NO_THROW(ReadDatasetLayout((root_ / kLab).string()));
  EXPECT_NO_THROW(
      ReadBallDistances((root_ / kLab / kDatasetBallDistancesFile).string()));
}

TEST_F(HostileInputLab, CorpusIsLargeAndNamesAreUnique) {
  const std::vector<Case> all = AllCases();
  EXPECT_GE(all.size(), 60u);
  std::set<std::string> names;
  for (const Case& c : all) EXPECT_TRUE(names.insert(c.name).second) << c.name;
}

}  // namespace
}  // namespace mmcal
