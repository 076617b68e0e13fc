tdh_gtest_dir(config DEPS tdh_config)
