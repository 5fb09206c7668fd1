# libFuzzer targets, one per parser (docs/testing.md, "Fuzzing"): built with
# -DMMCAL_FUZZ=ON by clang, run by scripts/fuzz.sh over the seed corpora in
# fuzz/corpus/<target>/.
function(mmcal_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(fuzz_${name} ${name}_fuzzer.cc)
  target_link_libraries(fuzz_${name} PRIVATE ${ARG_LIBS})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endfunction()

# The clouds' and the sweep's parsers first: their libraries build soonest.
mmcal_add_fuzzer(ply LIBS mmcal_datasets)
mmcal_add_fuzzer(pcd LIBS mmcal_cloud)
mmcal_add_fuzzer(xyz LIBS mmcal_cloud)
mmcal_add_fuzzer(sweep LIBS mmcal_lidar)
mmcal_add_fuzzer(target_yaml LIBS mmcal_camera)
mmcal_add_fuzzer(dataset_yaml LIBS mmcal_datasets)
mmcal_add_fuzzer(ball_distances_yaml LIBS mmcal_datasets)
mmcal_add_fuzzer(rig_yaml LIBS mmcal_datasets)
mmcal_add_fuzzer(scene_yaml LIBS mmcal_datasets)
mmcal_add_fuzzer(truth_yaml LIBS mmcal_datasets)
mmcal_add_fuzzer(stereo_yaml LIBS mmcal_solvers)
mmcal_add_fuzzer(extrinsic_yaml LIBS mmcal_solvers)
mmcal_add_fuzzer(axis_yaml LIBS mmcal_solvers)
