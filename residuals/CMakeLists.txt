# Header-only Ceres cost functors, one family per header.
add_library(mmcal_residuals INTERFACE)
target_link_libraries(mmcal_residuals INTERFACE mmcal_camera mmcal_lidar Ceres::ceres)

mmcal_add_test(residuals_board_reprojection_test
  SOURCES board_reprojection_test.cc LIBS mmcal_residuals)

# Lidar-camera extrinsic: sphere-centre image residuals, tape distances and
# balls resting on the lidar's wall planes.
mmcal_add_test(residuals_sphere_centre_projection_test
  SOURCES sphere_centre_projection_test.cc LIBS mmcal_residuals)
mmcal_add_test(residuals_ball_constraints_test
  SOURCES ball_constraints_test.cc LIBS mmcal_residuals)

# axis: point-to-plane residuals of the axis-offset calibration.
mmcal_add_test(residuals_point_to_plane_test SOURCES point_to_plane_test.cc
  LIBS mmcal_residuals)

# spherelidar: lidar points on a ball and on the wall it rests on.
mmcal_add_test(residuals_sphere_point_test SOURCES sphere_point_test.cc
  LIBS mmcal_residuals)

# stereowall: a wall plane seen by the lidar and by the stereo camera.
mmcal_add_test(residuals_plane_correspondence_test
  SOURCES plane_correspondence_test.cc LIBS mmcal_residuals)
