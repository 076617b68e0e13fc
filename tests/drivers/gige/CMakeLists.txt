# The GigE Vision driver against Aravis' fake cameras on 127.0.0.1 and
# 127.0.0.2. Every test process enters a network namespace of its own before
# anything else (tests/support/private_network.hpp), so no GVCP or GVSP packet leaves its
# loopback and parallel runs cannot meet; one that cannot make it fails.
if(TARGET tdh_sim_feed)
  add_executable(tdh_drivers_gige_tests gige_source_test.cpp gige_main.cpp
    ${TDH_SOURCE_DIR}/tests/support/private_network.cpp)
  target_include_directories(tdh_drivers_gige_tests PRIVATE ${TDH_SOURCE_DIR}/tests/support)
  target_link_libraries(tdh_drivers_gige_tests PRIVATE tdh_drivers_camera tdh_sim_feed tdh_sim_world tdh_vision tdh_config
    PkgConfig::ARAVIS GTest::gtest tdh_warnings)
  target_compile_definitions(tdh_drivers_gige_tests PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
  gtest_discover_tests(tdh_drivers_gige_tests WORKING_DIRECTORY ${TDH_SOURCE_DIR}
    PROPERTIES LABELS "unit;gige" DISCOVERY_TIMEOUT 60)
endif()
