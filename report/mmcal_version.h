// The program's version (the CMake project's VERSION), for the files that
// record what made them (run.yaml, the report).
#pragma once

namespace mmcal {

const char* MmcalVersion();

}  // namespace mmcal
