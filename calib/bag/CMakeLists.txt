# bag: the ROS bag containers (ROS 1 bag format 2.0, MCAP, rosbag2's sqlite3
# storage), each with a reader and a writer behind one interface (bag.h),
# and the ROS 1 and CDR (de)serializers of the rig's messages (messages.h);
# docs/bags.md. Debian's libsqlite3, libzstd, liblz4 and libbz2, and
# yaml-cpp for rosbag2's metadata.yaml; no ROS, MCAP or rosbag2 library.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MMCAL_LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(MMCAL_ZSTD REQUIRED IMPORTED_TARGET libzstd)
find_package(BZip2 REQUIRED)
find_package(SQLite3 REQUIRED)

add_library(mmcal_bag
  bag.cc
  bag_file.cc
  byte_io.cc
  compression.cc
  mcap_bag.cc
  message_types.cc
  messages.cc
  ros1_bag.cc
  sqlite_bag.cc
)
target_link_libraries(mmcal_bag
  PUBLIC mmcal_core
  PRIVATE PkgConfig::MMCAL_LZ4 PkgConfig::MMCAL_ZSTD BZip2::BZip2
          SQLite::SQLite3 yaml-cpp)

mmcal_add_test(calib_bag_messages_test SOURCES messages_test.cc LIBS mmcal_bag)
mmcal_add_test(calib_bag_test SOURCES bag_test.cc LIBS mmcal_bag)
# python3-rosbag (Debian) as the independent writer and reader of ROS 1 bags,
# through scripts/rosbag_fixture.py; skipped where it is not installed.
mmcal_add_test(calib_bag_rosbag_python_test SOURCES rosbag_python_test.cc
  LIBS mmcal_bag)
