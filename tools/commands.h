// The mmcal subcommands; each returns the process exit code.
#pragma once

#include <cstdio>

namespace mmcal {

int RunBagInfo(int argc, char** argv);
int RunCalibrate(int argc, char** argv);
int RunCalibrateAxis(int argc, char** argv);
int RunCalibrateExtrinsic(int argc, char** argv);
int RunCalibrateExtrinsicSingle(int argc, char** argv);
int RunCalibrateStereo(int argc, char** argv);
int RunCloud(int argc, char** argv);
int RunColorize(int argc, char** argv);
int RunEvaluate(int argc, char** argv);
int RunExportBag(int argc, char** argv);
int RunImport(int argc, char** argv);
int RunDemo(int argc, char** argv);
int RunReport(int argc, char** argv);
int RunMonteCarlo(int argc, char** argv);
int RunSimulate(int argc, char** argv);
int RunSweep(int argc, char** argv);

}  // namespace mmcal
