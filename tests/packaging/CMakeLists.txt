# The Debian package as CPack builds it: its paths agree with the unit file
# and the docs (deb_package_test.sh). Needs every installed program built.
if(NOT TARGET tdh-vision OR NOT TARGET tdh-regs)
  return()
endif()
add_test(NAME deb_package_test
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/deb_package_test.sh ${CMAKE_BINARY_DIR} ${TDH_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/deb)
set_tests_properties(deb_package_test PROPERTIES LABELS integration TIMEOUT 120)
