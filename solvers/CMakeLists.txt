add_library(mmcal_solvers
  covariance.cc
  covariance_yaml.cc
  stereo_calibration.cc
  stereo_report.cc
)
target_link_libraries(mmcal_solvers PUBLIC mmcal_residuals mmcal_calib Ceres::ceres)

mmcal_add_test(solvers_stereo_report_test SOURCES stereo_report_test.cc
  LIBS mmcal_solvers mmcal_datasets)
mmcal_add_test(solvers_covariance_test SOURCES covariance_test.cc LIBS mmcal_solvers)
mmcal_add_test(solvers_covariance_yaml_test SOURCES covariance_yaml_test.cc
  LIBS mmcal_solvers)

# axis: the lidar's axis-offset calibration (design brief, problem 2).
target_sources(mmcal_solvers PRIVATE axis_calibration.cc)
target_sources(mmcal_solvers PRIVATE axis_report.cc)
mmcal_add_test(solvers_axis_report_test SOURCES axis_report_test.cc
  LIBS mmcal_solvers)
