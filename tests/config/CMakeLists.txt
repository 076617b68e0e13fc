tdh_gtest_dir(config DEPS tdh_config tdh_calib_io)
