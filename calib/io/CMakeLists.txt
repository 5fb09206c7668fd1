# io: the YAML helpers every calibration file uses (typed reads that name
# the file and the key, pose emitters), the dependency-free SVG plot
# writer of the Monte Carlo and sensitivity-sweep plots, and the ROS forms
# of a calibrated rig (tf2_ros command lines, a URDF; ros_export.h).
add_library(mmcal_io
  ros_export.cc
  svg_plot.cc
  yaml_util.cc
)
target_link_libraries(mmcal_io PUBLIC mmcal_core yaml-cpp)

mmcal_add_test(calib_yaml_util_test SOURCES yaml_util_test.cc LIBS mmcal_io)
mmcal_add_test(calib_svg_plot_test SOURCES svg_plot_test.cc LIBS mmcal_io)
# mmcal_lidar: the servo's rotation (lidar_model.h) that the URDF's joint
# must reproduce.
mmcal_add_test(calib_ros_export_test SOURCES ros_export_test.cc
  LIBS mmcal_io mmcal_lidar)
