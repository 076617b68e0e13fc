# The closed loop of tests/integration/service/closed_loop.py (service +
# soft PLC with its camera feed, true model, trip-out) with the PLC on Modbus
# RTU over a socat pseudo-terminal pair (host; the service's Modbus TCP status
# port from the soft PLC range 15100-15199), and on CAN (vcan0) inside the
# test VM of tests/vm.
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
  COST ${TDH_REALTIME_TEST_COST} ENVIRONMENT "${env}")

# Inside the VM (TCG, no KVM: every process runs ~10x slower) the loop is
# reduced: 3 pipes (2 must be racked) at 2 frames/s instead of 30, the sway
# halved (1 cm). The timings that assume 30 Hz follow the frame rate: the
# service's camera timeout, result age, encoder age and filter gap; the PLC's
# counter-stall limit (2 s) and settle time before closing (0.5 s). Measured on
# this loaded 2-core host: 3 of 3 runs passed (3/3 racked, grab miss vs truth
# mean 3.9-4.0 mm, max 7-8 mm, 62-70 s of trip-out; vm_socketcan 114-142 s in
# all). An earlier build with a renderer twice as slow passed 2 of 3: the third
# stalled with the torso stopped and results invalid, host scheduling under
# emulation rather than the product (on the host the loop runs at 30 Hz). So
# the loop gets more attempts inside the same VM, and says so in the log
# ("ATTEMPT 1 of 3 FAILED"); a loop that does not work fails all three. A
# full test run once failed two attempts alike (the second pipe's approach
# never settled, 143-154 PLC scan overruns) while a solver study and the
# independent set ran beside the VM; alone, or beside two busy loops, the
# same build passed, and on the host at the VM's 2 frames/s its set-point
# error while following was that of the build before (mean 14.2 against
# 13.8 mm, 3 of 3 racked).
# -DTDH_VM_CLOSED_LOOP=OFF leaves it out (and the VM at 1 vCPU, 512 MB).
option(TDH_VM_CLOSED_LOOP "Run the CAN closed loop inside the SocketCAN test VM" ON)
if(TDH_VM_CLOSED_LOOP)
  set(vm_env "TDH_VISION=$<TARGET_FILE:tdh-vision>" "TDH_REGS=$<TARGET_FILE:tdh-regs>"
             "TDH_SIMPLC=$<TARGET_FILE:tdh-simplc>" "TDH_CALIB=$<TARGET_FILE:tdh-calib>")
  list(JOIN vm_env " " vm_env)
  set(vm_loop_args --fieldbus can --can-iface vcan0 --port 15350 --pipes 3 --min-grabs 2 --tripout-timeout 80
      --attempts 3 --out /tmp/fieldbus_loop_can -- --fps 2 --start-timeout 60
      --scenario-set plc.link.stale_scans=200 --scenario-set plc.link.heartbeat_timeout_s=1.0
      --scenario-set plc.tripout.settle_scans=50 --scenario-set pipes.sway_amplitude_m=0.01
      --service-set health.camera_timeout_s=3.0 --service-set health.encoder_max_age_s=1.0
      --service-set plc_contract.handshake.results_max_age_s=2.0 --service-set filter.max_gap_s=3.0
      --service-set filter.encoder_history.max_extrapolation_s=0.2)
  list(JOIN vm_loop_args " " vm_loop_args)
  set_property(GLOBAL APPEND PROPERTY TDH_VM_TESTS
    "fieldbus_loop_can ${TDH_SOURCE_DIR}/tests/vm/host_run.sh /usr/bin/env ${vm_env} /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/fieldbus_loop_test.py ${vm_loop_args}")
  set_property(GLOBAL PROPERTY TDH_VM_SMP 2)
  set_property(GLOBAL PROPERTY TDH_VM_MEM_MB 768)
endif()
