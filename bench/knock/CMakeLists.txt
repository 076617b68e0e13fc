# The knock cue's cost per stereo pair (stereo_consistency.hpp) at 640x480
# and 1280x960, beside the 30 Hz detection it runs next to. Prints figures,
# asserts nothing.
add_executable(bench_knock bench_knock.cpp)
target_link_libraries(bench_knock PRIVATE tdh_sim_render tdh_vision tdh_sim_world benchmark::benchmark tdh_warnings)
target_compile_definitions(bench_knock PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
