// mmcal: calibration of a rotating-2D-lidar + stereo-camera rig.
// Thin dispatcher: `mmcal <command> [flags]`; each command is one file.
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <ios>
#include <new>
#include <string>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/input_error.h"
#include "calib/io/yaml_util.h"
#include "tools/commands.h"

namespace {

struct Command {
  const char* name;
  int (*run)(int, char**);
  const char* summary;
};

constexpr Command kCommands[] = {
    {"demo", mmcal::RunDemo,
     "run the whole pipeline on the embedded synthetic lab and print the "
     "results"},
    {"montecarlo", mmcal::RunMonteCarlo,
     "re-simulate the lab with N seeds, calibrate each and check every "
     "covariance (NEES)"},
    {"sweep", mmcal::RunSweep,
     "a design sweep: one property of the lab varied, N seeds a value, "
     "errors, sigmas and NEES"},
    {"simulate", mmcal::RunSimulate,
     "simulate a synthetic dataset (images, lidar sweep, reference cloud, "
     "truth)"},
    {"bag-info", mmcal::RunBagInfo,
     "list a ROS bag's topics, types, counts, rates, span and the role each "
     "could play"},
    {"import", mmcal::RunImport,
     "a capture recorded as ROS bags to a dataset (sweep, board pairs, "
     "scene pair)"},
    {"export-bag", mmcal::RunExportBag,
     "a dataset as a ROS bag (ROS 1, MCAP, rosbag2 sqlite3) with the rig's "
     "topics"},
    {"calibrate", mmcal::RunCalibrate,
     "every stage in order on one dataset: stereo, axis, extrinsic, colour, "
     "evaluate"},
    {"calibrate-stereo", mmcal::RunCalibrateStereo,
     "calibrate a stereo pair from board images (stereo.yaml + "
     "OpenCV/ROS/Kalibr exports)"},
    {"calibrate-axis", mmcal::RunCalibrateAxis,
     "calibrate the lidar's offset from the servo axis from the scene's "
     "planes (axis.yaml)"},
    {"calibrate-extrinsic", mmcal::RunCalibrateExtrinsic,
     "calibrate the lidar-camera extrinsic from balls at a room corner "
     "(extrinsic.yaml)"},
    {"calibrate-extrinsic-single", mmcal::RunCalibrateExtrinsicSingle,
     "one camera's lidar extrinsic from many scenes of one sphere "
     "(SphereCalib-style)"},
    {"cloud", mmcal::RunCloud,
     "build the 3D cloud of a sweep, paper mode or with axis.yaml (PLY/PCD)"},
    {"colorize", mmcal::RunColorize,
     "colour a cloud from the left image with the calibrations (PLY/PCD)"},
    {"report", mmcal::RunReport,
     "one self-contained HTML report of a run folder (calibrate, demo, "
     "sweep, montecarlo)"},
    {"evaluate", mmcal::RunEvaluate,
     "register a cloud to a reference and report RMSE, MAE, STD, density"},
};

void PrintUsage(FILE* f) {
  std::fprintf(f,
               "mmcal: calibration and bundle adjustment for a rotating 2D "
               "lidar and a stereo "
               "camera\n\nusage: mmcal <command> [flags]   (mmcal <command> "
               "--help for its flags)\n\n"
               "commands:\n");
  for (const Command& c : kCommands)
    std::fprintf(f, "  %-28s %s\n", c.name, c.summary);
}

// The one boundary of every command (docs/cli.md, "Exit codes"): an
// exception a command did not turn into its exit code itself is bad input,
// exit 1, with a message naming the command and, where the exception knows
// them, the path or the YAML file and line. An output file is never left
// half-written by then (each is renamed into place only when complete,
// calib/core/atomic_file.h), and the commands check their paths and inputs
// before the first write, so these exceptions come before any output.
int RunCommand(const Command& c, int argc, char** argv) {
  const std::string who = std::string("mmcal ") + c.name + ": ";
  try {
    return c.run(argc, argv);
  } catch (const mmcal::InputError& e) {
    std::fprintf(stderr, "mmcal: %s\n", e.what());
  } catch (const std::filesystem::filesystem_error& e) {
    std::string paths = e.path1().string();
    if (!e.path2().empty()) paths += " -> " + e.path2().string();
    std::fprintf(stderr, "%s%s: %s (a path that cannot be used)\n", who.c_str(),
                 paths.c_str(), e.code().message().c_str());
  } catch (const YAML::Exception& e) {
    std::fprintf(stderr, "%s%s\n", who.c_str(),
                 mmcal::DescribeYamlException(e).c_str());
  } catch (const std::ios_base::failure& e) {
    std::fprintf(stderr, "%scannot read an input file: %s\n", who.c_str(),
                 e.what());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "%sinput too large: out of memory while reading or "
                 "processing it (a count or size in an input file, or a "
                 "flag, asks for more than this machine holds)\n",
                 who.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%sunexpected error: %s\n", who.c_str(), e.what());
  } catch (...) {
    std::fprintf(stderr, "%sunexpected error of an unknown kind\n",
                 who.c_str());
  }
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  google::InitGoogleLogging(argv[0]);
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = 1;  // warnings and up; the tool prints its own progress
  if (argc < 2 || !std::strcmp(argv[1], "--help") ||
      !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help")) {
    PrintUsage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  for (const Command& c : kCommands) {
    if (argv[1] == std::string(c.name)) return RunCommand(c, argc, argv);
  }
  std::fprintf(stderr, "mmcal: unknown command '%s'\n\n", argv[1]);
  PrintUsage(stderr);
  return 2;
}
