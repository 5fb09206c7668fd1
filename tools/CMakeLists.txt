# The mmcal command-line program: one thin file per subcommand.
add_executable(mmcal
  main.cc
  flags.cc
  calibrate_stereo.cc
  calibrate_axis.cc
  cloud.cc
  calibrate_extrinsic.cc
  colorize.cc
  evaluate.cc
  report.cc
  calibrate.cc
  demo.cc
  montecarlo.cc
  sweep.cc
  simulate.cc
  calibrate_single.cc
  bag_info.cc
  import.cc
  export_bag.cc
)
target_link_libraries(mmcal PRIVATE mmcal_pipeline)
# Default config paths (configs/...) resolve against the working directory,
# then against the source tree (tools/demo.cc).
target_compile_definitions(mmcal PRIVATE MMCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
