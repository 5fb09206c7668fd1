# io: the YAML helpers every calibration file uses (typed reads that name
# the file and the key, pose emitters), and the dependency-free SVG plot
# writer of the Monte Carlo and sensitivity-sweep plots.
add_library(mmcal_io
  svg_plot.cc
  yaml_util.cc
)
target_link_libraries(mmcal_io PUBLIC mmcal_core yaml-cpp)

mmcal_add_test(calib_yaml_util_test SOURCES yaml_util_test.cc LIBS mmcal_io)
mmcal_add_test(calib_svg_plot_test SOURCES svg_plot_test.cc LIBS mmcal_io)
