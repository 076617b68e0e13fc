# The soft PLC: scan cycle, supervision, motion controller, encoders, programs,
# the register boundary and the fieldbus master (Modbus TCP/RTU, CAN) (tdh_sim_plc), and the
# tdh-simplc executable.
tdh_library(tdh_sim_plc DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES
    src/motion.cpp
    src/encoders.cpp
    src/supervisor.cpp
    src/plant.cpp
    src/programs.cpp
    src/soft_plc.cpp
    src/contract_io.cpp
    src/fieldbus.cpp
    src/can_contract_io.cpp
    src/can_fieldbus.cpp
    src/truth_log.cpp
    src/scan_clock.cpp
  DEPS tdh_sim_world tdh_plc_interface tdh_drivers_modbus tdh_drivers_can spdlog::spdlog)

add_executable(tdh-simplc app/main.cpp)
target_link_libraries(tdh-simplc PRIVATE tdh_sim_plc CLI11::CLI11 tdh_warnings)
# The camera feed (--camera-shm) when the camera drivers and the renderer are built.
if(TARGET tdh_sim_feed)
  target_link_libraries(tdh-simplc PRIVATE tdh_sim_feed)
  target_compile_definitions(tdh-simplc PRIVATE TDH_SIMPLC_CAMERA_FEED=1)
endif()
