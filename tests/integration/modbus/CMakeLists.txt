# Modbus integration tests: real processes (tdh-vision link-test, tdh-regs)
# and real peers (mbpoll, python3-pymodbus, socat, tmux) on 127.0.0.1, ports
# 15040-15049 (tcp_peers 15040, 15042, 15043; watch_tmux 15041; regs_install
# 15044; tcp_access 15045; unit tests of drivers/modbus use 15021-15039).
if(NOT TARGET tdh-vision OR NOT TARGET tdh-regs)
  return()
endif()
set(py /usr/bin/python3)  # Debian's, with python3-pymodbus 3.0
set(env "TDH_SOURCE_DIR=${TDH_SOURCE_DIR}" "TDH_VISION=$<TARGET_FILE:tdh-vision>" "TDH_REGS=$<TARGET_FILE:tdh-regs>"
        "PYTHONDONTWRITEBYTECODE=1")
foreach(t tcp_peers tcp_access rtu_peers watch_tmux regs_install)
  add_test(NAME modbus_${t} COMMAND ${py} ${CMAKE_CURRENT_SOURCE_DIR}/${t}_test.py
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(modbus_${t} PROPERTIES LABELS integration TIMEOUT 90 ENVIRONMENT "${env}")
endforeach()
# The generated docs must equal what gen-docs writes from the YAML now.
add_test(NAME modbus_gen_docs_in_sync
         COMMAND ${CMAKE_COMMAND} -DREGS=$<TARGET_FILE:tdh-regs> -DROOT=${TDH_SOURCE_DIR}
                 -DOUT=${CMAKE_CURRENT_BINARY_DIR}/gen-docs -P ${CMAKE_CURRENT_SOURCE_DIR}/gen_docs_check.cmake)
set_tests_properties(modbus_gen_docs_in_sync PROPERTIES LABELS integration TIMEOUT 60)
