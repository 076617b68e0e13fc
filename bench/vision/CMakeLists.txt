# Calibration, refinement and triangulation speed (issue #2 targets): prints
# figures, asserts nothing. The synthetic rig is the tests' fixture.
add_executable(bench_calibration bench_calibration.cpp)
target_link_libraries(bench_calibration PRIVATE tdh_vision benchmark::benchmark tdh_warnings)
target_include_directories(bench_calibration PRIVATE ${TDH_SOURCE_DIR}/tests/vision)
