add_executable(tdh_bench_can can_codec_bench.cpp)
target_link_libraries(tdh_bench_can PRIVATE tdh_plc_can benchmark::benchmark tdh_warnings)
target_compile_definitions(tdh_bench_can PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
