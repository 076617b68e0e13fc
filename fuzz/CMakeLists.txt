# Fuzz targets over the box's input paths (fuzz/README.md). Each
# fuzz_<name>.cpp defines LLVMFuzzerTestOneInput and has a small committed
# corpus in corpus/<name>/ (findings that became regression inputs included).
#   -DTDH_FUZZ=ON (clang-19, scripts/fuzz.sh): fuzz_<name>, libFuzzer with
#                 AddressSanitizer and UndefinedBehaviorSanitizer;
#   otherwise:    fuzz_replay_<name>, the same source with replay_main.cpp,
#                 and a ctest test of that name that replays the corpus.
if(NOT TDH_FUZZ)
  # Compiled once for all the replays.
  add_library(tdh_fuzz_replay_main OBJECT replay_main.cpp)
  target_link_libraries(tdh_fuzz_replay_main PRIVATE tdh_warnings)
endif()

function(tdh_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "DEPS;INCLUDES" ${ARGN})
  if(TDH_FUZZ)
    set(exe fuzz_${name})
    add_executable(${exe} fuzz_${name}.cpp)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  else()
    set(exe fuzz_replay_${name})
    add_executable(${exe} fuzz_${name}.cpp $<TARGET_OBJECTS:tdh_fuzz_replay_main>)
    if(TDH_BUILD_TESTS)
      add_test(NAME fuzz_replay_${name} COMMAND ${exe} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
      set_tests_properties(fuzz_replay_${name} PROPERTIES LABELS unit TIMEOUT 120)
    endif()
  endif()
  # fuzz_common.hpp has the product register map for every target.
  target_link_libraries(${exe} PRIVATE ${ARG_DEPS} tdh_plc_interface tdh_warnings)
  target_compile_definitions(${exe} PRIVATE TDH_SOURCE_DIR="${TDH_SOURCE_DIR}")
  target_include_directories(${exe} PRIVATE ${ARG_INCLUDES})
endfunction()

tdh_fuzz_target(modbus_tcp DEPS tdh_drivers_modbus)
tdh_fuzz_target(modbus_rtu DEPS tdh_drivers_modbus)
tdh_fuzz_target(can_rx DEPS tdh_plc_can)
tdh_fuzz_target(register_map DEPS tdh_plc_can tdh_plc_interface)
tdh_fuzz_target(vision_yaml DEPS tdh_service tdh_drivers_modbus tdh_drivers_camera tdh_drivers_can tdh_plc_interface)
tdh_fuzz_target(scenario DEPS tdh_sim_world)
tdh_fuzz_target(model_file DEPS tdh_calib_io)
tdh_fuzz_target(samples_csv DEPS tdh_calib_io)
# The image reader of tdh-vision locate (app/tdh-vision/image_input.hpp).
tdh_fuzz_target(png_locate DEPS tdh_calib_io tdh_vision INCLUDES ${TDH_SOURCE_DIR}/app/tdh-vision)
