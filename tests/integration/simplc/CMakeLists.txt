# tdh-simplc as a real process against `tdh-vision link-test` over Modbus TCP
# on 127.0.0.1 (soft PLC port range 15100-15199), over Modbus RTU on a socat
# pseudo-terminal pair, and over CAN on vcan0 inside the test VM (tests/vm).
if(TARGET tdh-simplc AND TARGET tdh-vision)
  add_test(NAME simplc_linktest_kill
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/simplc_linktest.py
            --simplc $<TARGET_FILE:tdh-simplc> --vision $<TARGET_FILE:tdh-vision> --port 15101
            --workdir ${CMAKE_CURRENT_BINARY_DIR}/linktest
    WORKING_DIRECTORY ${TDH_SOURCE_DIR})
  set_tests_properties(simplc_linktest_kill PROPERTIES LABELS integration TIMEOUT 90)
  add_test(NAME simplc_linktest_rtu_kill
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/simplc_linktest.py --transport rtu
            --simplc $<TARGET_FILE:tdh-simplc> --vision $<TARGET_FILE:tdh-vision>
            --workdir ${CMAKE_CURRENT_BINARY_DIR}/linktest_rtu
    WORKING_DIRECTORY ${TDH_SOURCE_DIR})
  set_tests_properties(simplc_linktest_rtu_kill PROPERTIES LABELS integration TIMEOUT 90)
  # The same over CAN in the VM: the host programs run in the VM's chroot of
  # the host tree (tests/vm/host_run.sh), link-test's CAN bridge on vcan0.
  # Under emulation tdh-vision takes ~12 s to load its libraries; the kill comes
  # after 6 s of tracking.
  set_property(GLOBAL APPEND PROPERTY TDH_VM_TESTS
    "simplc_can_linktest ${TDH_SOURCE_DIR}/tests/vm/host_run.sh /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/simplc_linktest.py --transport can --can-iface vcan0 --kill-after 6 --simplc $<TARGET_FILE:tdh-simplc> --vision $<TARGET_FILE:tdh-vision> --workdir /tmp/simplc_can_linktest")
endif()
if(TARGET tdh-simplc)
  add_test(NAME simplc_bad_input
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/simplc_bad_input.py
            --simplc $<TARGET_FILE:tdh-simplc> --port 15102 --workdir ${CMAKE_CURRENT_BINARY_DIR}/bad_input
    WORKING_DIRECTORY ${TDH_SOURCE_DIR})
  set_tests_properties(simplc_bad_input PROPERTIES LABELS integration TIMEOUT 60)
endif()
