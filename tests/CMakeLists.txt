# Cross-module end-to-end tests ("system" label: Release CI only, too heavy
# for the sanitizer build).
mmcal_add_test(stereo_calibration_test SOURCES stereo_calibration_test.cc
  LIBS mmcal_solvers mmcal_datasets LABEL system)
