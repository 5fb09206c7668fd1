// The report's browser assets, embedded in the program at build time
// (report/CMakeLists.txt, embed_assets.cmake): mmcal's own stylesheet and
// scripts from report/assets/, and Debian's libjs-three (three.js r111 and
// its OrbitControls, docs/dependencies.md). Each is the file's text.
#pragma once

#include <string_view>

namespace mmcal {

std::string_view ReportCss();        // report/assets/report.css
std::string_view ReportJs();         // report/assets/report.js
std::string_view ViewerJs();         // report/assets/viewer.js
std::string_view ThreeJs();          // libjs-three's three.min.js
std::string_view OrbitControlsJs();  // libjs-three's OrbitControls.js

}  // namespace mmcal
