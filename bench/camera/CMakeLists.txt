# Camera pipeline speed (issue 5): LED detection, pipe detection + 3-D line,
# the memory-bandwidth floor beside them, and rendering a pair. Prints figures,
# asserts nothing.
add_executable(bench_camera bench_camera.cpp)
target_link_libraries(bench_camera PRIVATE tdh_sim_render tdh_vision tdh_sim_world benchmark::benchmark tdh_warnings)
target_compile_definitions(bench_camera PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
