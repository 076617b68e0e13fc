# tdh-vision locate / leds as a user runs them: the real binary on PNG pairs
# the camera simulator renders (tdh_test_render_pairs), and on bad files.
if(TARGET tdh-vision AND TARGET tdh_sim_render)
  add_executable(tdh_test_render_pairs render_pairs.cpp)
  target_link_libraries(tdh_test_render_pairs PRIVATE tdh_sim_render tdh_sim_world tdh_calib_io tdh_config
    nlohmann_json::nlohmann_json ${OpenCV_LIBS} tdh_warnings)
  add_test(NAME camera_cli.locate_leds
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/vision_cli_test.py
            $<TARGET_FILE:tdh-vision> $<TARGET_FILE:tdh_test_render_pairs>)
  set_tests_properties(camera_cli.locate_leds PROPERTIES LABELS integration TIMEOUT 120)
endif()

# tdh-vision detect-report on three field scenarios, a few pairs each.
if(TARGET tdh-vision)
  add_test(NAME camera_cli.detect_report
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/detect_report_test.py $<TARGET_FILE:tdh-vision> ${TDH_SOURCE_DIR})
  set_tests_properties(camera_cli.detect_report PROPERTIES LABELS integration TIMEOUT 900)
endif()
