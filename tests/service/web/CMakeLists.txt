if(TARGET tdh_web)
  tdh_gtest_dir(service_web DEPS tdh_web)
endif()
