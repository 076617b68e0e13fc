#!/usr/bin/env bash
# Builds the project and runs every test: unit tests, integration tests with
# real processes on loopback and the SocketCAN tests in a VM.
#   scripts/test.sh          everything, release build (what CI runs); the
#                            unit tests and the service's end-to-end tests
#                            again in an AddressSanitizer +
#                            UndefinedBehaviorSanitizer build; the unit tests
#                            of the register image and the Modbus servers in a
#                            ThreadSanitizer build (about 2 min)
#   scripts/test.sh --tsan   then the tests of the threaded parts again in a
#                            ThreadSanitizer build: the Modbus servers, the
#                            register image and its mirror, the CAN link and
#                            bridge (in the VM), the model-install worker, the
#                            service loop (its integration tests run the
#                            instrumented tdh-vision) and three minutes of the
#                            fault storm; any report fails it. Another cold
#                            build (about 20 minutes on 2 cores), so not in
#                            CI's 30-minute budget.
# Run it as the plain one is run: the VM's test fetches its inputs with
# apt, which a user namespace (unshare -r) refuses; the storm makes its own
# network namespace.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
tsan=0
for arg in "$@"; do
  case "$arg" in
    --tsan) tsan=1 ;;
    *) echo "usage: scripts/test.sh [--tsan]" >&2; exit 2 ;;
  esac
done
# Compiler cache hits across clones of the repository (paths made relative).
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
scripts/install-deps.sh
jobs=$(nproc)
# Release without debug info: the 2-core CI machine spends most of its time compiling.
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O2 -DNDEBUG" \
  -DTDH_BUILD_BENCH=OFF >/dev/null
cmake --build build/release -j "$jobs"
ctest --test-dir build/release --output-on-failure -j "$jobs" --timeout 600
tsan_configure() {
  cmake -S . -B build/tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g" \
    -DTDH_TSAN=ON -DTDH_BUILD_BENCH=OFF -DTDH_VM_CLOSED_LOOP=OFF >/dev/null
}
if ((!tsan)); then
  # ThreadSanitizer on what every thread of the box shares, in every run (CI
  # too): the register image, its mirror and the Modbus servers with their
  # access control. Measured on the 2-core machine: 2.6 CPU-minutes to
  # compile cold, 19 s to run, so about 2 minutes of CI's 30. --tsan runs
  # the rest of the threaded tests.
  tsan_configure
  cmake --build build/tsan -j "$jobs" --target tdh_plc_interface_tests tdh_drivers_modbus_tests
  for t in build/tsan/tests/plc_interface/tdh_plc_interface_tests build/tsan/tests/drivers/modbus/tdh_drivers_modbus_tests; do
    TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 history_size=4 suppressions=$PWD/scripts/tsan.supp" "$t" --gtest_brief=1
  done
fi
# AddressSanitizer + UndefinedBehaviorSanitizer, in every run (CI too): the
# unit tests and every end-to-end test of the service (label "service":
# the closed loops, the fault stops, the knock, the web page and API, the
# camera pair over GigE Vision) on instrumented programs, tdh-simplc and
# its renderer included. -O1: the closed loops are real-time at 30 Hz.
# Every instrumented process writes its reports to build/asan/reports/, so
# a report in a child process whose exit status a test does not look at
# (a service stopped with SIGTERM, its leak check at exit) still fails the
# run. scripts/lsan.supp: third-party leaks only, each with its reason.
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1" \
  -DTDH_SANITIZE=ON -DTDH_BUILD_BENCH=OFF >/dev/null
cmake --build build/asan -j "$jobs"
asan_reports=$PWD/build/asan/reports
rm -rf "$asan_reports"
mkdir -p "$asan_reports"
asan_status=0
# The arm-error sweeps of the model choice run each solver on every arm
# shape and seed: the release run above checks their figures. Five of their
# thirteen instances stay: both tests on a twist and on a backlash, and the
# survey without an arm error. The other eight (three more shapes, two
# more seeds) run the same code on other data, for about 180 CPU-seconds
# under the sanitizers. The fast-sway loop is closed_loop_truth_test's
# programs and code on a pipe swaying faster, for a real-time target that
# the release run checks (70 s of the serial real-time chain here).
asan_skip='^ArmErrors/EveryShape(Surveyed)?\.[A-Za-z]+/(twist_theta3_seed[0-9]+|quadratic_d2|reach|sag_retraction)'
asan_skip+='|^closed_loop_fast_sway_test$'
ASAN_OPTIONS="detect_leaks=1 log_path=$asan_reports/asan" \
  LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp print_suppressions=0" \
  UBSAN_OPTIONS="print_stacktrace=1 halt_on_error=1 log_path=$asan_reports/ubsan" \
  ctest --test-dir build/asan -L 'unit|service' -E "$asan_skip" --output-on-failure -j "$jobs" --timeout 600 || asan_status=1
if compgen -G "$asan_reports/*" >/dev/null; then
  echo "test.sh: AddressSanitizer / UndefinedBehaviorSanitizer reports:" >&2
  cat "$asan_reports"/* >&2
  asan_status=1
fi
((asan_status == 0)) || exit 1
if ((tsan)); then
  tsan_configure
  cmake --build build/tsan -j "$jobs"
  # The threaded parts: the Modbus and web servers and the image they share
  # (TcpServer, TcpAccess, HttpServer, RegisterImage, BlockMirror), the image
  # log's writer, the CAN link and bridge (vm_socketcan: the
  # instrumented test binary in the VM, where a report fails it with TSan's
  # exit status 66), the model store's install worker, every test of
  # tests/service (the cycle, the calibration solver, the notifier, the
  # state log, the config), and the service loop end to end: its
  # integration tests start the instrumented tdh-vision and tdh-simplc, the
  # web ones read the web feed while the loop runs. Every instrumented
  # process writes its reports to build/tsan/reports/, so a report in a
  # child process whose exit status a test does not look at still fails
  # the run.
  tsan_tests='TcpServerTest|TcpAccessTest|HttpServer|RegisterImage|BlockMirror|CanLink|vm_socketcan|ModelStore|ImageLog'
  tsan_tests+='|StereoCalibrationSolver|Cycle\.|Notifier|ServiceConfig|StateLog'
  tsan_tests+='|service_|web_|kill_during|fault_stop|closed_loop|knock_test|regs_check|modbus_tcp|modbus_rtu|fieldbus_loop|linktest'
  reports=$PWD/build/tsan/reports
  rm -rf "$reports"
  mkdir -p "$reports"
  # scripts/tsan.supp: third-party reports only, each with its reason.
  export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 history_size=4 suppressions=$PWD/scripts/tsan.supp log_path=$reports/tsan"
  tsan_status=0
  # Three loops are left out: their targets are real-time ones (nine of ten
  # pipes racked on a pipe swaying fast, and through Aravis' fake cameras;
  # in the VM, two of three over CAN, already at 2 frames/s in emulation:
  # TDH_VM_CLOSED_LOOP=OFF above), which no build 5-15 times slower can
  # meet. The VM still runs the CAN link and bridge tests instrumented. The same threads run in the
  # loops that stay (closed_loop_truth_test, closed_loop_calibration_test,
  # the storm below). TDH_UNDER_TSAN gives timing checks that only need longer
  # (web_api_test's immediate 503s) their longer time.
  export TDH_UNDER_TSAN=1
  ctest --test-dir build/tsan -R "$tsan_tests" -E 'closed_loop_fast_sway_test|closed_loop_gige_test' \
    --output-on-failure -j "$jobs" --timeout 900 || tsan_status=1
  unset TDH_UNDER_TSAN
  # The fault storm for three minutes on the instrumented programs: garbage
  # and reconnecting clients, unlisted writers, heartbeat pauses, camera
  # drops and kill -9 of the soft PLC, all at once with the loop's threads.
  # Its stop-time targets do not hold at ThreadSanitizer's speed, so only
  # the reports count here.
  bench/service/storm.sh --build build/tsan --duration 180 --warmup 30 --gap 6 12 --fps 15 \
    --work build/tsan/storm >build/tsan/storm.log 2>&1 || true
  unset TSAN_OPTIONS
  if compgen -G "$reports/tsan.*" >/dev/null; then
    echo "test.sh: ThreadSanitizer reports:" >&2
    cat "$reports"/tsan.* >&2
    tsan_status=1
  fi
  ((tsan_status == 0)) || exit 1
fi
