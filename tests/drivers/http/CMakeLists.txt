if(TARGET tdh_drivers_http)
  tdh_gtest_dir(drivers_http DEPS tdh_drivers_http tdh_config)
endif()
