# The simulator's stereo camera feed: renders the world at each frame tick and
# publishes the pair into the shared-memory ring the vision service reads, or
# serves the renders as two GigE Vision cameras on Aravis' fake camera.
if(TARGET tdh_sim_render AND TARGET tdh_drivers_camera)
  tdh_library(tdh_sim_feed DIR ${CMAKE_CURRENT_SOURCE_DIR}
    SOURCES src/camera_feed.cpp src/gige_camera.cpp
    DEPS tdh_sim_render tdh_sim_world tdh_drivers_camera Threads::Threads)
  target_link_libraries(tdh_sim_feed PRIVATE PkgConfig::ARAVIS)
endif()
