# The service as real processes (tdh-vision run, tdh-regs, tdh-simplc) on
# 127.0.0.1, ports 15400-15499.
if(NOT TARGET tdh-vision OR NOT TARGET tdh-regs)
  return()
endif()
set(py /usr/bin/python3)  # Debian's, with python3-pymodbus and python3-yaml
set(env "TDH_SOURCE_DIR=${TDH_SOURCE_DIR}" "TDH_VISION=$<TARGET_FILE:tdh-vision>" "TDH_REGS=$<TARGET_FILE:tdh-regs>"
        "PYTHONDONTWRITEBYTECODE=1")
set(tests service_headless_test)
# The closed loop needs the soft PLC with its camera feed, and tdh-calib for the true model.
if(TARGET tdh-simplc AND TARGET tdh_sim_feed AND TARGET tdh-calib)
  list(APPEND env "TDH_SIMPLC=$<TARGET_FILE:tdh-simplc>" "TDH_CALIB=$<TARGET_FILE:tdh-calib>")
  list(APPEND tests closed_loop_truth_test closed_loop_calibration_test kill_during_install_test)
endif()
foreach(name IN LISTS tests)
  add_test(NAME ${name} COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.py WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES LABELS integration TIMEOUT 150 ENVIRONMENT "${env}")
endforeach()
# The closed loops run three real-time processes (renderer at 30 Hz, service,
# soft PLC): on a 2-core machine they must not share the CPU with each other
# or with the emulated VM.
# The fast-sway scenario (6 cm at 0.6 Hz) with the true model, 10 pipes.
if(closed_loop_truth_test IN_LIST tests)
  add_test(NAME closed_loop_fast_sway_test
           COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/closed_loop_truth_test.py fast_sway 15441
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(closed_loop_fast_sway_test PROPERTIES LABELS integration TIMEOUT 150 ENVIRONMENT "${env}")
  list(APPEND tests closed_loop_fast_sway_test)
endif()
# The same loop through GigE Vision: the soft PLC's cameras on 127.0.0.1 and
# 127.0.0.2 (Aravis' fake camera), the service on Aravis, 10 pipes, inside a
# network namespace the test makes itself.
if(closed_loop_truth_test IN_LIST tests)
  add_test(NAME closed_loop_gige_test
           COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/closed_loop_gige_test.py 15446
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(closed_loop_gige_test PROPERTIES LABELS "integration;gige" TIMEOUT 150 ENVIRONMENT "${env}")
  list(APPEND tests closed_loop_gige_test)
endif()
# A camera replaced on site: fault 12 until CONFIRM_CAMERAS, over GigE Vision
# in the test's own network namespace; shared memory unaffected (about 25 s).
if(closed_loop_truth_test IN_LIST tests)
  add_test(NAME camera_pair_test
           COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/camera_pair_test.py 15447
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(camera_pair_test PROPERTIES LABELS "integration;gige" TIMEOUT 120 ENVIRONMENT "${env}")
  list(APPEND tests camera_pair_test)
endif()
# A dead camera feed, one dead camera (left, right) and a hung PLC heartbeat stop the robot (about 6 s each).
if(closed_loop_truth_test IN_LIST tests)
  set(port_camera 15450)
  set(port_heartbeat 15451)
  set(port_camera_left 15452)
  set(port_camera_right 15453)
  foreach(fault IN ITEMS camera heartbeat camera_left camera_right)
    set(port ${port_${fault}})
    add_test(NAME fault_stop_${fault}_test
             COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/fault_stop_test.py ${fault} ${port}
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
    set_tests_properties(fault_stop_${fault}_test PROPERTIES LABELS integration TIMEOUT 90 ENVIRONMENT "${env}")
    list(APPEND tests fault_stop_${fault}_test)
  endforeach()
endif()
# The surveyed reference step over the registers after an in-situ
# calibration (about 90 s), and its refusals: a malformed survey file at
# start, a mistyped surveyed coordinate (fault 13).
if(closed_loop_truth_test IN_LIST tests)
  add_test(NAME reference_test COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/reference_test.py 15492
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  add_test(NAME reference_typo_test COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/reference_test.py --typo 15493
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(reference_test reference_typo_test PROPERTIES LABELS integration TIMEOUT 240
                       RESOURCE_LOCK realtime_cpu COST ${TDH_REALTIME_TEST_COST} ENVIRONMENT "${env}")
  list(APPEND tests reference_test reference_typo_test)
endif()
# A camera knocked mid-trip-out is flagged within 2 s and the robot stops (about 12 s).
if(closed_loop_truth_test IN_LIST tests)
  add_test(NAME knock_test COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/knock_test.py 15455
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(knock_test PROPERTIES LABELS integration TIMEOUT 90 ENVIRONMENT "${env}")
  list(APPEND tests knock_test)
endif()
# The job's pipe size over the contract: no result while the job is 73 mm and
# the stands 88.9 mm, exception 03 for a size outside the range (pymodbus),
# the soft PLC's write rebuilds the detector and the robot racks (about 20 s).
if(closed_loop_truth_test IN_LIST tests)
  add_test(NAME pipe_size_test COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/pipe_size_test.py 15458
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(pipe_size_test PROPERTIES LABELS integration TIMEOUT 120 ENVIRONMENT "${env}")
  list(APPEND tests pipe_size_test)
endif()
# tdh-regs check against the loop: all pass while it runs, the right line
# fails when the camera feed stops or the PLC heartbeat freezes (about 12 s each).
if(closed_loop_truth_test IN_LIST tests)
  foreach(fault IN ITEMS camera heartbeat)
    if(fault STREQUAL "camera")
      set(port 15470)
    else()
      set(port 15471)
    endif()
    add_test(NAME regs_check_${fault}_test
             COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/regs_check_test.py ${fault} ${port}
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
    set_tests_properties(regs_check_${fault}_test PROPERTIES LABELS integration TIMEOUT 90 ENVIRONMENT "${env}")
    list(APPEND tests regs_check_${fault}_test)
  endforeach()
endif()
# The web page, its API and a real browser against a running loop (ports 15476-15487),
# the still scene the page's cost is measured in (bench/service/web_load.py --program still),
# and that scene's frames refused for a weak axis as the page and /metrics count them.
if(closed_loop_truth_test IN_LIST tests AND TARGET tdh_web)
  list(APPEND tests web_api_test web_image_log_test still_scene_test weak_frames_test)
  find_program(CHROMIUM chromium)
  if(CHROMIUM)
    list(APPEND tests web_page_test)
  endif()
  foreach(name IN ITEMS web_api_test web_image_log_test web_page_test still_scene_test weak_frames_test)
    if(name IN_LIST tests)
      add_test(NAME ${name} COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.py WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
      set_tests_properties(${name} PROPERTIES LABELS integration TIMEOUT 150 ENVIRONMENT "${env}")
    endif()
  endforeach()
endif()
foreach(name IN ITEMS web_api_test web_image_log_test web_page_test still_scene_test weak_frames_test closed_loop_truth_test closed_loop_fast_sway_test
                      closed_loop_calibration_test fault_stop_camera_test fault_stop_heartbeat_test kill_during_install_test
                      regs_check_camera_test regs_check_heartbeat_test closed_loop_gige_test camera_pair_test
                      pipe_size_test)
  if(name IN_LIST tests)
    set_tests_properties(${name} PROPERTIES RESOURCE_LOCK realtime_cpu COST ${TDH_REALTIME_TEST_COST})
  endif()
endforeach()
# Every test of the service end to end also carries the label "service":
# scripts/test.sh runs them (with the unit tests) again on the
# AddressSanitizer + UndefinedBehaviorSanitizer build.
set_property(TEST ${tests} APPEND PROPERTY LABELS service)
