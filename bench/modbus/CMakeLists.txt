add_executable(tdh_bench_modbus modbus_bench.cpp)
target_link_libraries(tdh_bench_modbus PRIVATE tdh_drivers_modbus tdh_plc_interface benchmark::benchmark tdh_warnings)
target_compile_definitions(tdh_bench_modbus PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
