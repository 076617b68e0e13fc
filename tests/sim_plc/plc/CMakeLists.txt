tdh_gtest_dir(sim_plc_plc DEPS tdh_sim_plc)
