// mmcal: calibration of a rotating-2D-lidar + stereo-camera rig.
// Thin dispatcher: `mmcal <command> [flags]`; each command is one file.
#include <cstdio>
#include <cstring>
#include <string>

#include <glog/logging.h>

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
    {"simulate", mmcal::RunSimulate,
     "simulate a synthetic dataset (images, lidar sweep, reference cloud, "
     "truth)"},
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
    if (argv[1] == std::string(c.name)) return c.run(argc, argv);
  }
  std::fprintf(stderr, "mmcal: unknown command '%s'\n\n", argv[1]);
  PrintUsage(stderr);
  return 2;
}
