# tests/<dir>/ mirrors the source tree; each directory has a CMakeLists.txt
# (unit tests call tdh_gtest_dir, integration tests add their own scripts).

# tdh_gtest_dir(<name> DEPS <libs...>), called from tests/<dir>/CMakeLists.txt:
# builds that directory's *_test.cpp into tdh_<name>_tests and registers every
# test case with ctest (label "unit" unless LABELS says otherwise).
function(tdh_gtest_dir name)
  cmake_parse_arguments(ARG "" "" "DEPS;LABELS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  set(tname "tdh_${name}_tests")
  add_executable(${tname} ${srcs})
  target_link_libraries(${tname} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main tdh_warnings)
  target_compile_definitions(${tname} PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
  set(labels unit)
  if(ARG_LABELS)
    set(labels ${ARG_LABELS})
  endif()
  gtest_discover_tests(${tname} WORKING_DIRECTORY ${TDH_SOURCE_DIR}
    PROPERTIES LABELS "${labels}" DISCOVERY_TIMEOUT 60)
endfunction()

file(GLOB test_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir IN LISTS test_dirs)
  if(NOT IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${dir})
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
