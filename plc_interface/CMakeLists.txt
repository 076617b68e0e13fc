# The PLC contract, transport-agnostic: register map load + validation,
# codecs, the register image with whole-snapshot swaps, the handshake and the
# generated documentation. No sockets or serial ports here (drivers/ has them).
file(GLOB plc_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
tdh_library(tdh_plc_interface DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES ${plc_sources}
  DEPS tdh_config tdh_drivers_clock)
