# core: rigid transforms, Eigen's heavy decompositions instantiated once,
# the parallel loops and seeds, InputError, atomic file writes, the KD-tree
# (nanoflann, header-only from libnanoflann-dev) and Horn's absolute
# orientation. Eigen and glog only: no OpenCV, no YAML.
add_library(mmcal_core
  atomic_file.cc
  file_list.cc
  input_file.cc
  eigen_solvers.cc
  horn.cc
  kdtree.cc
  rigid.cc
)
target_link_libraries(mmcal_core PUBLIC Eigen3::Eigen glog::glog Threads::Threads)

mmcal_add_test(calib_rigid_test SOURCES rigid_test.cc LIBS mmcal_core)
mmcal_add_test(calib_atomic_file_test SOURCES atomic_file_test.cc LIBS mmcal_core)
mmcal_add_test(calib_kdtree_test SOURCES kdtree_test.cc LIBS mmcal_core)
mmcal_add_test(calib_horn_test SOURCES horn_test.cc LIBS mmcal_core)
