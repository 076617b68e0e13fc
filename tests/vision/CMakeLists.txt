tdh_gtest_dir(vision DEPS tdh_vision)
add_subdirectory(knock)
