# SocketCAN transport (raw sockets) and the bridge that moves the register
# image over CAN by the contract's CAN map.
# plc_interface/can (the CAN contract library) is added from here when
# plc_interface/CMakeLists.txt does not add it itself.
if(NOT TARGET tdh_plc_can)
  add_subdirectory(${TDH_SOURCE_DIR}/plc_interface/can ${CMAKE_BINARY_DIR}/plc_interface/can)
endif()
tdh_library(tdh_drivers_can DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/socketcan.cpp src/can_link.cpp src/can_bridge.cpp src/can_config.cpp
  DEPS tdh_plc_can)
