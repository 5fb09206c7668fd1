# cloud: point-cloud files (PLY binary/ASCII, PCD v0.7, ASCII XYZ), the
# colouriser, point-to-plane ICP and the cloud evaluation (distances,
# density, colour error, error image; docs/evaluation.md).
add_library(mmcal_cloud
  cloud_evaluation.cc
  colorizer.cc
  point_cloud_io.cc
  registration.cc
)
target_link_libraries(mmcal_cloud PUBLIC mmcal_core mmcal_camera)
# -fno-trapping-math lets GCC if-convert the float compares of the
# colouriser's projection loop and vectorise it.
set_source_files_properties(colorizer.cc PROPERTIES
  COMPILE_OPTIONS -fno-trapping-math)

mmcal_add_test(calib_point_cloud_io_test SOURCES point_cloud_io_test.cc LIBS mmcal_cloud)
mmcal_add_test(calib_registration_test SOURCES registration_test.cc LIBS mmcal_cloud)
mmcal_add_test(calib_cloud_evaluation_test SOURCES cloud_evaluation_test.cc LIBS mmcal_cloud)
# Its test renders a wall-and-box scene with datasets/scene.h.
mmcal_add_test(calib_colorizer_test SOURCES colorizer_test.cc
  LIBS mmcal_cloud mmcal_datasets)
