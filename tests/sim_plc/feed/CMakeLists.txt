if(TARGET tdh_sim_feed)
  tdh_gtest_dir(sim_feed DEPS tdh_sim_feed tdh_drivers_camera)
endif()
