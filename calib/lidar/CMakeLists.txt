# lidar: the rotating lidar's sensor model (Hokuyo + MX-28T geometry and
# noise), the .sweep file (docs/dataset-format.md, "Lidar sweep"), the
# sweep-to-cloud builder (error codes, static averaging, servo angles) and
# multi-plane RANSAC segmentation, and the plane fit along the beams (range
# noise). No OpenCV, no YAML.
add_library(mmcal_lidar
  beam_plane_fit.cc
  lidar_cloud.cc
  lidar_model.cc
  plane_segmentation.cc
  sweep.cc
)
target_link_libraries(mmcal_lidar PUBLIC mmcal_core)

mmcal_add_test(calib_lidar_model_test SOURCES lidar_model_test.cc LIBS mmcal_lidar)
mmcal_add_test(calib_sweep_test SOURCES sweep_test.cc LIBS mmcal_lidar)
mmcal_add_test(calib_plane_segmentation_test SOURCES plane_segmentation_test.cc
  LIBS mmcal_lidar)
mmcal_add_test(calib_lidar_cloud_test SOURCES lidar_cloud_test.cc LIBS mmcal_lidar)
# The comparison with the total-least-squares fit across the plane needs
# FitPlaneWeighted (calib/camera/stereo_planes.h): a test-only link.
mmcal_add_test(calib_beam_plane_fit_test SOURCES beam_plane_fit_test.cc
  LIBS mmcal_lidar mmcal_camera)
