# report: the HTML report of a run (`mmcal report`, docs/report.md). Reads
# the files a run wrote (calib/io, calib/camera, calib/cloud), never the
# pipeline: pipeline/ calls it after writing a run.
#
# The page inlines its assets, embedded here at build time: report/assets/
# (mmcal's) and Debian's libjs-three (three.js r111 and OrbitControls;
# docs/dependencies.md).
find_file(MMCAL_THREE_JS three.min.js PATHS /usr/share/javascript/three
          NO_DEFAULT_PATH)
find_file(MMCAL_ORBIT_CONTROLS_JS OrbitControls.js
          PATHS /usr/share/javascript/three/examples/js/controls
          NO_DEFAULT_PATH)
if(NOT MMCAL_THREE_JS OR NOT MMCAL_ORBIT_CONTROLS_JS)
  message(FATAL_ERROR "three.js not found: install Debian's libjs-three "
                      "(scripts/setup.sh does)")
endif()
set(ASSET_NAMES ReportCss ReportJs ViewerJs ThreeJs OrbitControlsJs)
set(ASSET_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/report.css
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/report.js
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/viewer.js
  ${MMCAL_THREE_JS}
  ${MMCAL_ORBIT_CONTROLS_JS})
set(ASSETS_CC ${CMAKE_CURRENT_BINARY_DIR}/report_assets.cc)
# A command's list argument would split at each ';': passed joined by '|'.
string(REPLACE ";" "|" ASSET_NAMES_ARG "${ASSET_NAMES}")
string(REPLACE ";" "|" ASSET_FILES_ARG "${ASSET_FILES}")
add_custom_command(
  OUTPUT ${ASSETS_CC}
  COMMAND ${CMAKE_COMMAND} -DOUT=${ASSETS_CC} -DNAMES=${ASSET_NAMES_ARG}
          -DFILES=${ASSET_FILES_ARG} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${ASSET_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the report's assets" VERBATIM)

add_library(mmcal_report
  html_page.cc
  mmcal_version.cc
  report_plots.cc
  run_report.cc
  ${ASSETS_CC}
)
# The generated file is large text: outside the unity batches.
set_source_files_properties(mmcal_version.cc PROPERTIES
  COMPILE_DEFINITIONS MMCAL_VERSION="${PROJECT_VERSION}")
set_source_files_properties(${ASSETS_CC} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(mmcal_report PUBLIC mmcal_io mmcal_camera mmcal_cloud
                      opencv_imgcodecs opencv_imgproc yaml-cpp)

mmcal_add_test(report_html_page_test SOURCES html_page_test.cc LIBS mmcal_report)
