# Host unit tests of the CAN transport (*_test.cpp; no AF_CAN needed) and the
# SocketCAN tests that need a kernel CAN stack (*_vmtest.cpp), which run inside
# the QEMU VM of tests/vm as one executable.
tdh_gtest_dir(drivers_can DEPS tdh_drivers_can)

# tests/plc_interface/can is added from here while tests/plc_interface does not add it.
if(NOT TARGET tdh_plc_can_tests AND EXISTS ${TDH_SOURCE_DIR}/tests/plc_interface/can/CMakeLists.txt)
  add_subdirectory(${TDH_SOURCE_DIR}/tests/plc_interface/can ${CMAKE_BINARY_DIR}/tests/plc_interface/can)
endif()

file(GLOB vm_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_vmtest.cpp)
if(vm_srcs)
  add_executable(tdh_can_vm_tests ${vm_srcs})
  target_link_libraries(tdh_can_vm_tests PRIVATE tdh_drivers_can GTest::gtest GTest::gtest_main tdh_warnings)
  target_compile_definitions(tdh_can_vm_tests PRIVATE TDH_SOURCE_DIR="/tdh/src")
  set_property(GLOBAL APPEND PROPERTY TDH_VM_TESTS "can_socketcan $<TARGET_FILE:tdh_can_vm_tests>")
endif()

if(TARGET tdh-regs)
  # tdh-regs can send/watch against can-utils on vcan0, in the VM.
  set_property(GLOBAL APPEND PROPERTY TDH_VM_TESTS "tdh_regs_can ${CMAKE_CURRENT_SOURCE_DIR}/tdh_regs_can_vm.sh")
  set_property(GLOBAL APPEND PROPERTY TDH_VM_BINS "$<TARGET_FILE:tdh-regs>")
  # On the host: the bytes `tdh-regs can send` encodes (no socket needed).
  add_test(NAME tdh_regs_can_send_encodes_by_the_map
    COMMAND tdh-regs can --map ${TDH_SOURCE_DIR}/config/register_map.yaml send plc_encoder
      encoder_theta1=1.0 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=9 --iface vcan0 --dry-run)
  set_tests_properties(tdh_regs_can_send_encodes_by_the_map PROPERTIES LABELS unit
    PASS_REGULAR_EXPRESSION "vcan0 110#8813A00F3CF60900")
  # ... and prints the values back at the signals' resolution (0.2 mrad, 0.5 mm: four decimals).
  add_test(NAME tdh_regs_can_send_prints_at_resolution
    COMMAND tdh-regs can --map ${TDH_SOURCE_DIR}/config/register_map.yaml send plc_encoder
      encoder_theta1=0.1234 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=9 --iface vcan0 --dry-run)
  set_tests_properties(tdh_regs_can_send_prints_at_resolution PROPERTIES LABELS unit
    PASS_REGULAR_EXPRESSION "encoder_theta1 = 0.1234 rad\n  encoder_d2 = 2.0000 m\n  encoder_theta3 = -0.5000 rad\n  encoder_counter = 9 \n")
  add_test(NAME tdh_regs_can_send_refuses_out_of_range
    COMMAND tdh-regs can --map ${TDH_SOURCE_DIR}/config/register_map.yaml send plc_encoder encoder_theta1=7 --dry-run)
  set_tests_properties(tdh_regs_can_send_refuses_out_of_range PROPERTIES LABELS unit WILL_FAIL TRUE)
endif()
