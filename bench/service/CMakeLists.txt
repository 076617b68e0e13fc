# The service's per-frame costs after detection (Google Benchmark; scripts/bench.sh runs it).
if(NOT TARGET tdh_service OR NOT TARGET tdh_plc_interface)
  return()
endif()
add_executable(tdh_service_bench service_bench.cpp)
target_link_libraries(tdh_service_bench PRIVATE tdh_service tdh_plc_interface benchmark::benchmark tdh_warnings)
target_compile_definitions(tdh_service_bench PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
