# The mmcal command-line program: one thin file per subcommand.
add_executable(mmcal
  main.cc
  flags.cc
  stereo_job.cc
  calibrate_stereo.cc
  lidar_job.cc
  image_file.cc
  calibrate_axis.cc
  cloud.cc
  extrinsic_job.cc
  calibrate_extrinsic.cc
  colorize.cc
  evaluate.cc
  calibrate_job.cc
  calibrate.cc
  demo.cc
  simulate.cc
  calibrate_single.cc
)
target_link_libraries(mmcal PRIVATE mmcal_solvers mmcal_datasets)
# Default config paths (configs/...) resolve against the working directory,
# then against the source tree (tools/demo.cc).
target_compile_definitions(mmcal PRIVATE MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
