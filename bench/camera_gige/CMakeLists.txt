# GigE Vision receive path: capture-to-frame-ready latency, pair skew and the
# CPU of the receiving process, against two fake cameras in a child process,
# all in a network namespace of the benchmark's own. Prints figures.
if(TARGET tdh_sim_feed)
  add_executable(bench_camera_gige bench_camera_gige.cpp ${TDH_SOURCE_DIR}/tests/support/private_network.cpp)
  target_include_directories(bench_camera_gige PRIVATE ${TDH_SOURCE_DIR}/tests/support)
  target_link_libraries(bench_camera_gige PRIVATE tdh_drivers_camera tdh_sim_feed benchmark::benchmark tdh_warnings)
endif()
