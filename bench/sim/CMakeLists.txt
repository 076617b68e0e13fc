# The soft PLC's scan cycle cost (must leave the 10 ms period mostly idle).
if(TARGET tdh_sim_plc)
  add_executable(bench_simplc_scan scan_bench.cpp)
  target_link_libraries(bench_simplc_scan PRIVATE tdh_sim_plc benchmark::benchmark tdh_warnings)
  target_compile_definitions(bench_simplc_scan PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
endif()
