# tdh-simplc as a real process against `tdh-vision link-test` over Modbus TCP
# on 127.0.0.1 (soft PLC port range 15100-15199).
if(TARGET tdh-simplc AND TARGET tdh-vision)
  add_test(NAME simplc_linktest_kill
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/simplc_linktest.py
            --simplc $<TARGET_FILE:tdh-simplc> --vision $<TARGET_FILE:tdh-vision> --port 15101
            --workdir ${CMAKE_CURRENT_BINARY_DIR}/linktest
    WORKING_DIRECTORY ${TDH_SOURCE_DIR})
  set_tests_properties(simplc_linktest_kill PROPERTIES LABELS integration TIMEOUT 90)
endif()
if(TARGET tdh-simplc)
  add_test(NAME simplc_bad_input
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/simplc_bad_input.py
            --simplc $<TARGET_FILE:tdh-simplc> --port 15102 --workdir ${CMAKE_CURRENT_BINARY_DIR}/bad_input
    WORKING_DIRECTORY ${TDH_SOURCE_DIR})
  set_tests_properties(simplc_bad_input PROPERTIES LABELS integration TIMEOUT 60)
endif()
