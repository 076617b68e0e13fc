# tdh-calib: offline stereo calibration (solve, eval), synthetic reference
# data (synth) and the accuracy report with plots (report). Subcommands
# register themselves from cmd_*.cpp (see app/common/subcommand.hpp).
file(GLOB calib_cmd_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(tdh-calib main.cpp calib_common.cpp plot.cpp ${calib_cmd_sources})
target_include_directories(tdh-calib PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/../common)
target_link_libraries(tdh-calib PRIVATE tdh_calib_io tdh_sim_world tdh_vision CLI11::CLI11
  nlohmann_json::nlohmann_json ${OpenCV_LIBS} tdh_warnings)
install(TARGETS tdh-calib RUNTIME DESTINATION bin)
