# The mmcal command-line program: one thin file per subcommand.
add_executable(mmcal
  main.cc
  flags.cc
  stereo_job.cc
  calibrate_stereo.cc
  demo.cc
)
target_link_libraries(mmcal PRIVATE mmcal_solvers mmcal_datasets)
