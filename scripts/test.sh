#!/usr/bin/env bash
# Builds the project and runs every test: unit tests, integration tests with
# real processes on loopback and the SocketCAN tests in a VM.
#   scripts/test.sh          everything, release build (what CI runs)
#   scripts/test.sh --asan   then the unit tests again in an AddressSanitizer +
#                            UndefinedBehaviorSanitizer build (doubles the build
#                            time on a 2-core machine, so it is not CI's default)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
asan=0
for arg in "$@"; do
  case "$arg" in
    --asan) asan=1 ;;
    *) echo "usage: scripts/test.sh [--asan]" >&2; exit 2 ;;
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
if ((asan)); then
  cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DTDH_SANITIZE=ON -DTDH_BUILD_BENCH=OFF >/dev/null
  cmake --build build/asan -j "$jobs"
  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --test-dir build/asan -L unit --output-on-failure -j "$jobs" --timeout 600
fi
