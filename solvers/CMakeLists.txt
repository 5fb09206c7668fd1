add_library(mmcal_solvers
  covariance.cc
  image_pair_check.cc
  covariance_yaml.cc
  solve_summary.cc
  stereo_calibration.cc
  stereo_report.cc
)
target_link_libraries(mmcal_solvers PUBLIC mmcal_residuals mmcal_spheres mmcal_cloud Ceres::ceres)

mmcal_add_test(solvers_stereo_report_test SOURCES stereo_report_test.cc
  LIBS mmcal_solvers mmcal_datasets)
mmcal_add_test(solvers_covariance_test SOURCES covariance_test.cc LIBS mmcal_solvers)
mmcal_add_test(solvers_image_pair_check_test SOURCES image_pair_check_test.cc
  LIBS mmcal_solvers)
mmcal_add_test(solvers_extrinsic_pipeline_test
  SOURCES extrinsic_pipeline_test.cc LIBS mmcal_solvers)

# The lidar-camera extrinsic (docs/extrinsic-calibration.md).
target_sources(mmcal_solvers PRIVATE extrinsic_calibration.cc)
mmcal_add_test(solvers_extrinsic_calibration_test
  SOURCES extrinsic_calibration_test.cc LIBS mmcal_solvers mmcal_datasets)
mmcal_add_test(solvers_covariance_yaml_test SOURCES covariance_yaml_test.cc
  LIBS mmcal_solvers)
target_sources(mmcal_solvers PRIVATE extrinsic_report.cc)

# axis: the lidar's axis-offset calibration (docs/axis-calibration.md).
target_sources(mmcal_solvers PRIVATE axis_calibration.cc)
target_sources(mmcal_solvers PRIVATE axis_report.cc)
mmcal_add_test(solvers_axis_report_test SOURCES axis_report_test.cc
  LIBS mmcal_solvers)

# spherelidar: Ceres refinement of lidar spheres and balls on walls.
target_sources(mmcal_solvers PRIVATE sphere_fit.cc)
mmcal_add_test(solvers_sphere_fit_test SOURCES sphere_fit_test.cc LIBS mmcal_solvers)
# The 200-seed study of the ball-with-wall fit took 64 s under the
# sanitizers; in the Release build it takes seconds (docs/testing.md).
mmcal_add_test(solvers_sphere_fit_statistics_test
  SOURCES sphere_fit_statistics_test.cc LIBS mmcal_solvers LABEL system)

# The extrinsic pipeline: detection in both sensors, matching, Horn, walls,
# the solve (solvers/extrinsic_pipeline.h).
target_sources(mmcal_solvers PRIVATE extrinsic_pipeline.cc)

# singlecam: the single-camera lidar extrinsic from many scenes of one sphere
# (SphereCalib-style captures; docs/single-camera-extrinsic.md).
target_sources(mmcal_solvers PRIVATE single_camera_extrinsic.cc)
mmcal_add_test(solvers_single_camera_extrinsic_test
  SOURCES single_camera_extrinsic_test.cc LIBS mmcal_solvers)
