# Camera drivers: the stereo frame source interface and its sources (GigE
# Vision cameras through Aravis, OpenCV
# VideoCapture, replay of recordings, the simulator's shared-memory ring), the
# recorder, and the YAML configuration of the service's `camera:` section.
file(GLOB camera_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
tdh_library(tdh_drivers_camera DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES ${camera_sources}
  DEPS tdh_config tdh_drivers_clock ${OpenCV_LIBS} PkgConfig::ARAVIS spdlog::spdlog Threads::Threads rt)
target_include_directories(tdh_drivers_camera SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
