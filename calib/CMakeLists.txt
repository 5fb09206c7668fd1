add_library(mmcal_calib
  atomic_file.cc
  camera_io.cc
  camera_model.cc
  eigen_solvers.cc
  rigid.cc
  target.cc
  target_detector.cc
  zhang.cc
)
target_link_libraries(mmcal_calib PUBLIC Eigen3::Eigen glog::glog ${OpenCV_LIBS}
                      yaml-cpp apriltag::apriltag)
target_include_directories(mmcal_calib PUBLIC ${OpenCV_INCLUDE_DIRS})

mmcal_add_test(calib_camera_model_test SOURCES camera_model_test.cc LIBS mmcal_calib)
mmcal_add_test(calib_rigid_test SOURCES rigid_test.cc LIBS mmcal_calib)
mmcal_add_test(calib_atomic_file_test SOURCES atomic_file_test.cc LIBS mmcal_calib)
mmcal_add_test(calib_camera_io_test SOURCES camera_io_test.cc LIBS mmcal_calib)
mmcal_add_test(calib_target_test SOURCES target_test.cc LIBS mmcal_calib)
# The detector test renders its boards with datasets/board_renderer.h (a
# test may reach up the layers; the calib library itself does not).
mmcal_add_test(calib_target_detector_test SOURCES target_detector_test.cc
  LIBS mmcal_calib mmcal_datasets)
target_sources(mmcal_calib PRIVATE yaml_util.cc)

# The rotating lidar's sensor model (Hokuyo + MX-28T geometry and noise) and
# the .sweep file (docs/dataset-format.md, "Lidar sweep").
target_sources(mmcal_calib PRIVATE lidar_model.cc sweep.cc)
mmcal_add_test(calib_lidar_model_test SOURCES lidar_model_test.cc LIBS mmcal_calib)
mmcal_add_test(calib_sweep_test SOURCES sweep_test.cc LIBS mmcal_calib)

# KD-tree (nanoflann, header-only from libnanoflann-dev).
target_sources(mmcal_calib PRIVATE kdtree.cc)
mmcal_add_test(calib_kdtree_test SOURCES kdtree_test.cc LIBS mmcal_calib)

# axis: plane segmentation (multi-plane RANSAC with connectivity).
target_sources(mmcal_calib PRIVATE plane_segmentation.cc)
mmcal_add_test(calib_plane_segmentation_test SOURCES plane_segmentation_test.cc
  LIBS mmcal_calib)

# spherelidar: Horn's absolute orientation (unit quaternions).
target_sources(mmcal_calib PRIVATE horn.cc)
mmcal_add_test(calib_horn_test SOURCES horn_test.cc LIBS mmcal_calib)

# colorize: the colouriser (docs/colorize.md). -fno-trapping-math lets GCC
# if-convert the float compares of its projection loop and vectorise it.
target_sources(mmcal_calib PRIVATE colorizer.cc)
set_source_files_properties(colorizer.cc PROPERTIES
  COMPILE_OPTIONS -fno-trapping-math)

# Point-cloud files: PLY (binary/ASCII), PCD (v0.7) and ASCII XYZ
# (calib/point_cloud_io.h, docs/evaluation.md).
target_sources(mmcal_calib PRIVATE point_cloud_io.cc)
mmcal_add_test(calib_point_cloud_io_test SOURCES point_cloud_io_test.cc LIBS mmcal_calib)

# axis: sweep -> cloud (error codes counted, static averaging, servo angles).
target_sources(mmcal_calib PRIVATE lidar_cloud.cc)
mmcal_add_test(calib_lidar_cloud_test SOURCES lidar_cloud_test.cc LIBS mmcal_calib)

# spherelidar: correspondence of unlabelled sphere centres (lidar-camera).
target_sources(mmcal_calib PRIVATE sphere_matching.cc)
mmcal_add_test(calib_sphere_matching_test SOURCES sphere_matching_test.cc LIBS mmcal_calib)

# colorize: its test renders a wall-and-box scene with datasets/scene.h.
mmcal_add_test(calib_colorizer_test SOURCES colorizer_test.cc
  LIBS mmcal_calib mmcal_datasets)

# stereowall: dense stereo of the scene pair and the wall planes in the left
# camera frame (docs/stereo-planes.md).
target_sources(mmcal_calib PRIVATE stereo_planes.cc)

# Registration (point-to-plane ICP) and the cloud evaluation: distances,
# density, colour error, scale check, error image (docs/evaluation.md).
target_sources(mmcal_calib PRIVATE registration.cc cloud_evaluation.cc)
mmcal_add_test(calib_registration_test SOURCES registration_test.cc LIBS mmcal_calib)
mmcal_add_test(calib_cloud_evaluation_test SOURCES cloud_evaluation_test.cc LIBS mmcal_calib)

# spherelidar: spheres in lidar clouds (RANSAC, clustering, wall bumps).
target_sources(mmcal_calib PRIVATE sphere_cloud.cc)
mmcal_add_test(calib_sphere_cloud_test SOURCES sphere_cloud_test.cc LIBS mmcal_calib)

# stereowall: the stereo wall planes' unit test (synthetic points and images).
mmcal_add_test(calib_stereo_planes_test SOURCES stereo_planes_test.cc LIBS mmcal_calib)

# sphereimg: spheres in camera images (cue, edge points, sphere cone, the
# exact image of the centre; stereo matching and triangulation).
target_sources(mmcal_calib PRIVATE sphere_image.cc)
mmcal_add_test(calib_sphere_image_test SOURCES sphere_image_test.cc LIBS mmcal_calib)
