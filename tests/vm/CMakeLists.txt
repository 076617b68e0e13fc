# SocketCAN tests on a real kernel CAN stack inside a QEMU VM (the host
# kernel has no CAN support). One ctest test, label "vm", boots the VM once and
# runs every entry of the manifest in it; see run_vm_tests.sh and init.sh.
#
# Adding a test to the VM (from any CMakeLists.txt, before or after this one):
#   set_property(GLOBAL APPEND PROPERTY TDH_VM_TESTS "<name> <command> [args...]")
#   set_property(GLOBAL APPEND PROPERTY TDH_VM_BINS "<extra program the test calls>")
#   set_property(GLOBAL APPEND PROPERTY TDH_VM_FILES "<host path>:<path in the VM>")
#   set_property(GLOBAL PROPERTY TDH_VM_SMP 2)       # vCPUs (default 1; TCG runs them on host threads)
#   set_property(GLOBAL PROPERTY TDH_VM_MEM_MB 768)  # memory (default 512)
# <command> may be a generator expression such as $<TARGET_FILE:my_test>; it is
# copied into the VM with its shared libraries. Inside the VM, vcan0 and vcan1
# are up, TDH_SOURCE_DIR=/tdh/src holds config/, and TDH_IN_VM=1 is set.
#
# Programs with many shared libraries (tdh-vision, Python) need not be copied:
# the host's /usr and the source and build trees are shared read-only, and
#   "<name> ${TDH_SOURCE_DIR}/tests/vm/host_run.sh <host program> [args...]"
# runs a host program as it is, in a chroot with the VM's kernel (and vcan0).

set_property(GLOBAL APPEND PROPERTY TDH_VM_FILES
  "${TDH_SOURCE_DIR}/config:/tdh/src/config")

function(tdh_vm_finalize)
  get_property(entries GLOBAL PROPERTY TDH_VM_TESTS)
  # The kernel stack and can-utils are checked first, so a broken VM fails
  # with a clear message before any project test.
  list(PREPEND entries "can_utils_smoke ${TDH_SOURCE_DIR}/tests/vm/can_utils_smoke.sh")
  get_property(bins GLOBAL PROPERTY TDH_VM_BINS)
  get_property(files GLOBAL PROPERTY TDH_VM_FILES)
  list(JOIN entries "\n" content)
  set(manifest ${CMAKE_BINARY_DIR}/tests/vm/manifest.txt)
  file(GENERATE OUTPUT ${manifest} CONTENT "${content}\n")
  set(args --cache ${CMAKE_BINARY_DIR}/vm-cache --work ${CMAKE_BINARY_DIR}/tests/vm/work
    --manifest ${manifest})
  foreach(b IN LISTS bins)
    list(APPEND args --bin ${b})
  endforeach()
  foreach(f IN LISTS files)
    list(APPEND args --file ${f})
  endforeach()
  get_property(smp GLOBAL PROPERTY TDH_VM_SMP)
  get_property(mem GLOBAL PROPERTY TDH_VM_MEM_MB)
  if(smp)
    list(APPEND args --smp ${smp})
  endif()
  if(mem)
    list(APPEND args --mem ${mem})
  endif()
  list(APPEND args --host-dir ${TDH_SOURCE_DIR})
  string(FIND "${CMAKE_BINARY_DIR}/" "${TDH_SOURCE_DIR}/" build_in_source)
  if(NOT build_in_source EQUAL 0)
    list(APPEND args --host-dir ${CMAKE_BINARY_DIR})
  endif()
  add_test(NAME vm_socketcan COMMAND ${TDH_SOURCE_DIR}/tests/vm/run_vm_tests.sh ${args})
  set_tests_properties(vm_socketcan PROPERTIES LABELS vm TIMEOUT 480 RESOURCE_LOCK realtime_cpu
                        COST ${TDH_REALTIME_TEST_COST})
endfunction()
# Deferred to the end of the top-level configure so that entries added by
# directories processed after this one are in the manifest too.
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL tdh_vm_finalize)
