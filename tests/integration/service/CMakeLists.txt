# The service as real processes (tdh-vision run, tdh-regs, tdh-simplc) on
# 127.0.0.1, ports 15400-15499.
if(NOT TARGET tdh-vision OR NOT TARGET tdh-regs)
  return()
endif()
set(py /usr/bin/python3)  # Debian's, with python3-pymodbus and python3-yaml
set(env "TDH_SOURCE_DIR=${TDH_SOURCE_DIR}" "TDH_VISION=$<TARGET_FILE:tdh-vision>" "TDH_REGS=$<TARGET_FILE:tdh-regs>"
        "PYTHONDONTWRITEBYTECODE=1")
if(TARGET tdh-simplc)
  list(APPEND env "TDH_SIMPLC=$<TARGET_FILE:tdh-simplc>")
endif()
file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.py)
foreach(t IN LISTS tests)
  get_filename_component(name ${t} NAME_WE)
  add_test(NAME ${name} COMMAND ${py} ${t} WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES LABELS integration TIMEOUT 90 ENVIRONMENT "${env}")
endforeach()
