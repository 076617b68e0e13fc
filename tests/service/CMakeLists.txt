tdh_gtest_dir(service DEPS tdh_service tdh_sim_world)
tdh_add_existing_subdirs(web)
