# The closed loop of tests/integration/service/closed_loop.py (service +
# soft PLC with its camera feed, true model, trip-out) with the PLC on Modbus
# RTU over a socat pseudo-terminal pair (host; the service's Modbus TCP status
# port from the soft PLC range 15100-15199).
if(NOT TARGET tdh-vision OR NOT TARGET tdh-regs OR NOT TARGET tdh-simplc OR NOT TARGET tdh_sim_feed
   OR NOT TARGET tdh-calib)
  return()
endif()
set(env "TDH_SOURCE_DIR=${TDH_SOURCE_DIR}" "TDH_VISION=$<TARGET_FILE:tdh-vision>" "TDH_REGS=$<TARGET_FILE:tdh-regs>"
        "TDH_SIMPLC=$<TARGET_FILE:tdh-simplc>" "TDH_CALIB=$<TARGET_FILE:tdh-calib>" "PYTHONDONTWRITEBYTECODE=1")
add_test(NAME fieldbus_loop_rtu
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/fieldbus_loop_test.py --fieldbus rtu --port 15150
          --pipes 6 --min-grabs 5 --tripout-timeout 90 --out ${CMAKE_CURRENT_BINARY_DIR}/rtu
  WORKING_DIRECTORY ${TDH_SOURCE_DIR})
# Three real-time processes: not in parallel with the other closed loops or the VM.
set_tests_properties(fieldbus_loop_rtu PROPERTIES LABELS integration TIMEOUT 150 RESOURCE_LOCK realtime_cpu
  ENVIRONMENT "${env}")
