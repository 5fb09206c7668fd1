# io: the YAML helpers every calibration file uses (typed reads that name
# the file and the key, pose emitters).
add_library(mmcal_io yaml_util.cc)
target_link_libraries(mmcal_io PUBLIC mmcal_core yaml-cpp)

mmcal_add_test(calib_yaml_util_test SOURCES yaml_util_test.cc LIBS mmcal_io)
