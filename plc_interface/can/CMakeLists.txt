# The CAN side of the PLC contract: the `can` section loader and validation,
# frame codecs, and the DBC / Markdown generators. Pure (no sockets); the
# SocketCAN transport is drivers/can.
tdh_library(tdh_plc_can DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/can_map.cpp src/can_codec.cpp src/can_docs.cpp
  DEPS tdh_plc_interface tdh_config)
