# The stereo camera simulator: renders what the two cameras would see from the
# world state at a capture instant, and feeds the shared-memory camera source.
file(GLOB render_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
tdh_library(tdh_sim_render DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES ${render_sources}
  DEPS tdh_sim_world tdh_vision tdh_drivers_camera Threads::Threads)
