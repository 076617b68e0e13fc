# The service's per-frame costs after detection (Google Benchmark; scripts/bench.sh runs it).
if(NOT TARGET tdh_service OR NOT TARGET tdh_plc_interface)
  return()
endif()
add_executable(tdh_service_bench service_bench.cpp)
target_link_libraries(tdh_service_bench PRIVATE tdh_service tdh_plc_interface benchmark::benchmark tdh_warnings)
target_compile_definitions(tdh_service_bench PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")

# The soak of the real processes (soak.sh, README.md): CPU and RSS of
# `tdh-vision run` at 30 Hz over 10 minutes. Not run by scripts/bench.sh (it
# takes 11 minutes); `ninja tdh_service_soak` builds what it needs and runs it.
if(TARGET tdh-vision AND TARGET tdh-simplc AND TARGET tdh-calib)
  add_custom_target(tdh_service_soak
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/soak.sh --build ${CMAKE_BINARY_DIR}
    DEPENDS tdh-vision tdh-simplc tdh-calib
    USES_TERMINAL
    COMMENT "soak of tdh-vision run against tdh-simplc (10 minutes)")
endif()
