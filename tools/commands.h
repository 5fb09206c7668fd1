// The mmcal subcommands; each returns the process exit code.
#pragma once

#include <cstdio>

namespace mmcal {

int RunCalibrateStereo(int argc, char** argv);
int RunDemo(int argc, char** argv);
int RunSimulate(int argc, char** argv);

}  // namespace mmcal
