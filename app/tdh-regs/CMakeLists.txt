# tdh-regs: the commissioning engineer's register inspector. Subcommands
# register themselves from cmd_*.cpp (the CAN side adds cmd_can.cpp).
file(GLOB cmd_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(tdh-regs main.cpp regs_common.cpp ${cmd_sources})
target_include_directories(tdh-regs PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/../common)
target_link_libraries(tdh-regs PRIVATE tdh_warnings CLI11::CLI11 nlohmann_json::nlohmann_json
  tdh_plc_interface tdh_drivers_modbus)
if(TARGET tdh_drivers_can)
  target_link_libraries(tdh-regs PRIVATE tdh_drivers_can)
endif()
install(TARGETS tdh-regs RUNTIME DESTINATION bin)
