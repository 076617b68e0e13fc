# Modbus TCP and RTU on libmodbus: RAII contexts, the servers that answer the
# PLC from a plc_interface register image, and clients (tdh-regs, soft PLC).
tdh_library(tdh_drivers_modbus DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/access.cpp src/context.cpp src/client.cpp src/request.cpp src/tcp_server.cpp src/rtu_server.cpp
          src/server_config.cpp
  DEPS tdh_plc_interface tdh_config PkgConfig::MODBUS spdlog::spdlog Threads::Threads)
