# spheres: the calibration balls in lidar clouds (RANSAC, clustering, wall
# bumps), in camera images (cue, edge points, sphere cone, the exact image of
# the centre, stereo triangulation) and the matching of unlabelled centres.
add_library(mmcal_spheres
  sphere_cloud.cc
  sphere_image.cc
  sphere_matching.cc
)
target_link_libraries(mmcal_spheres PUBLIC mmcal_lidar mmcal_camera)

mmcal_add_test(calib_sphere_cloud_test SOURCES sphere_cloud_test.cc LIBS mmcal_spheres)
mmcal_add_test(calib_sphere_image_test SOURCES sphere_image_test.cc LIBS mmcal_spheres)
mmcal_add_test(calib_sphere_matching_test SOURCES sphere_matching_test.cc LIBS mmcal_spheres)
