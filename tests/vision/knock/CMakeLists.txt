# The knock cue on rendered pairs: the camera simulator's renderer draws the
# scene through a knocked true rig while the model stays the calibrated one.
tdh_gtest_dir(vision_knock DEPS tdh_vision tdh_sim_render tdh_sim_world)

# The figures table of docs/detection/knock_cue.md (not a test: it renders a
# few thousand pairs and prints what it measured).
add_executable(knock_figures knock_figures.cpp)
target_link_libraries(knock_figures PRIVATE tdh_vision tdh_sim_render tdh_sim_world tdh_warnings)
target_compile_definitions(knock_figures PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
