tdh_gtest_dir(sim_plc DEPS tdh_sim_world)
tdh_add_existing_subdirs(plc render feed)
