file(GLOB world_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
tdh_library(tdh_sim_world DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES ${world_sources}
  DEPS tdh_vision tdh_config tdh_drivers_clock)
