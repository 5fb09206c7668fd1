# camera: the Brown camera model and stereo rig, calibration targets and
# their detector (AprilTag, OpenCV), Zhang's initialisation, the camera
# file formats (OpenCV, ROS, Kalibr) and the dense-stereo wall planes.
add_library(mmcal_camera
  camera_io.cc
  camera_model.cc
  stereo_planes.cc
  target.cc
  target_detector.cc
  zhang.cc
)
target_link_libraries(mmcal_camera PUBLIC mmcal_core mmcal_io ${OpenCV_LIBS}
                      apriltag::apriltag)
target_include_directories(mmcal_camera PUBLIC ${OpenCV_INCLUDE_DIRS})

mmcal_add_test(calib_camera_model_test SOURCES camera_model_test.cc LIBS mmcal_camera)
mmcal_add_test(calib_camera_io_test SOURCES camera_io_test.cc LIBS mmcal_camera)
mmcal_add_test(calib_target_test SOURCES target_test.cc LIBS mmcal_camera)
# The detector test renders its boards with datasets/board_renderer.h.
mmcal_add_test(calib_target_detector_test SOURCES target_detector_test.cc
  LIBS mmcal_camera mmcal_datasets)
# The stereo wall planes (docs/stereo-planes.md) on synthetic points and images.
mmcal_add_test(calib_stereo_planes_test SOURCES stereo_planes_test.cc LIBS mmcal_camera)
