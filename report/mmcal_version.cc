#include "report/mmcal_version.h"

namespace mmcal {

const char* MmcalVersion() { return MMCAL_VERSION; }

}  // namespace mmcal
