# The project's own scripts: the dependency check names what is missing.
add_test(NAME check_deps_names_missing
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_deps_test.sh ${TDH_SOURCE_DIR}/scripts/check-deps.sh)
set_tests_properties(check_deps_names_missing PROPERTIES LABELS unit TIMEOUT 120)
