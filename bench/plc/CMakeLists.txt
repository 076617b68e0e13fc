add_executable(tdh_bench_plc snapshot_cell_bench.cpp)
target_link_libraries(tdh_bench_plc PRIVATE tdh_plc_interface benchmark::benchmark tdh_warnings)
target_compile_definitions(tdh_bench_plc PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
