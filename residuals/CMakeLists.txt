# Header-only Ceres cost functors, one family per header.
add_library(mmcal_residuals INTERFACE)
target_link_libraries(mmcal_residuals INTERFACE mmcal_calib Ceres::ceres)

mmcal_add_test(residuals_board_reprojection_test
  SOURCES board_reprojection_test.cc LIBS mmcal_residuals)
