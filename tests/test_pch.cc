// The translation unit that builds the tests' precompiled header
// (mmcal_test_pch in CMakeLists.txt); it has no code of its own.
