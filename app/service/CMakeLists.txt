# tdh_service: the headless service behind `tdh-vision run` (app/tdh-vision/cmd_run.cpp):
#   src/           its configuration (every section of vision.yaml), the systemd
#                  notify protocol, the model store, the in-situ calibration
#                  solver, logging;
#   src/loop/      the pure cycle (plain data in, plain data out) and the
#                  detector adapters it is fed from;
#   src/runner/    the thin runner doing the I/O around it: camera, fieldbus
#                  transports, model install and calibration solve workers,
#                  the feed of the operator page;
#   web/           the operator page itself (tdh_web).
add_subdirectory(web)
file(GLOB service_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/src/loop/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/runner/*.cpp)
tdh_library(tdh_service DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES ${service_sources}
  DEPS tdh_config tdh_calib_io tdh_vision tdh_plc_interface tdh_drivers_clock tdh_drivers_modbus tdh_drivers_can
       tdh_drivers_camera tdh_web spdlog::spdlog Threads::Threads)
