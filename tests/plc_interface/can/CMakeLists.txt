tdh_gtest_dir(plc_can DEPS tdh_plc_can)
