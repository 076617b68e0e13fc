#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-19, AddressSanitizer and
# UndefinedBehaviorSanitizer; fuzz/README.md) and runs them.
#   scripts/fuzz.sh [TARGET|all] [SECONDS]     default: all, 60 s each
# Targets: modbus_tcp modbus_rtu can_rx register_map vision_yaml scenario
#          model_file samples_csv png_locate
# Each runs for SECONDS from its committed corpus (fuzz/corpus/TARGET) into a
# working corpus under build/fuzz/corpus/TARGET (kept between runs; the
# committed one is never written). A finding (crash, leak, timeout, a
# violated property) is written to build/fuzz/findings/ and makes the script
# exit 1; copy it into fuzz/corpus/TARGET/ as a regression input and fix the
# code. Per target it prints executions, executions per second, the coverage
# at the end (libFuzzer's cov: edges and ft: features) and the total over
# every run so far (build/fuzz/totals.txt). The runs are niced (19), one
# process each, so a shared machine's builds keep their share.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
all=(modbus_tcp modbus_rtu can_rx register_map vision_yaml scenario model_file samples_csv png_locate)
target=${1:-all}
seconds=${2:-60}
if [[ "$target" == all ]]; then
  targets=("${all[@]}")
elif [[ " ${all[*]} " == *" $target "* ]]; then
  targets=("$target")
else
  echo "usage: scripts/fuzz.sh [TARGET|all] [SECONDS]; targets: ${all[*]}" >&2
  exit 2
fi
for tool in clang-19 clang++-19; do
  command -v "$tool" >/dev/null || { echo "fuzz.sh: $tool missing (scripts/install-deps.sh installs clang-19 and libclang-rt-19-dev)" >&2; exit 2; }
done
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
# Two runs at once (one per core, on different targets) share the build:
# the second waits for the first's configure and build to finish.
mkdir -p build/fuzz
exec 9>build/fuzz/.build.lock
flock 9
cmake -S . -B build/fuzz -G Ninja -DCMAKE_C_COMPILER=clang-19 -DCMAKE_CXX_COMPILER=clang++-19 \
  -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -g" "-DCMAKE_C_FLAGS_RELEASE=-O1 -g" \
  -DTDH_FUZZ=ON -DTDH_BUILD_TESTS=OFF -DTDH_BUILD_BENCH=OFF >/dev/null
cmake --build build/fuzz -j "$(nproc)" --target "${targets[@]/#/fuzz_}"
flock -u 9
mkdir -p build/fuzz/findings /dev/shm/tdh-fuzz
touch build/fuzz/totals.txt
status=0
for t in "${targets[@]}"; do
  work=build/fuzz/corpus/$t
  mkdir -p "$work"
  # Room for the seeds. The register map's 23 kB product map would make
  # every input that size (7 executions a second); its compact seed has every
  # feature in 11 kB, and the product map is replayed whole by ctest.
  case $t in
    register_map | png_locate | scenario | vision_yaml) max_len=16384 ;;
    *) max_len=4096 ;;
  esac
  log=build/fuzz/$t.log
  set +e
  # Scratch files of the loaders that read a path go to /dev/shm. The
  # timeout is generous: the runs are niced to 19, and on a busy machine an
  # input waited more than 10 s for a core (a register map that takes 0.15 s
  # alone); a real hang still shows.
  TMPDIR=/dev/shm/tdh-fuzz nice -n 19 "build/fuzz/fuzz/fuzz_$t" -max_total_time="$seconds" -max_len="$max_len" \
    -rss_limit_mb=2048 -timeout=60 -print_final_stats=1 -artifact_prefix="build/fuzz/findings/$t-" \
    "$work" "fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(awk '/stat::number_of_executed_units/ {print $2}' "$log")
  rate=$(awk '/stat::average_exec_per_sec/ {print $2}' "$log")
  execs=${execs:-0}
  cov=$(sed -nE 's/^#[0-9]+[[:space:]]+DONE[[:space:]]+cov: ([0-9]+) ft: ([0-9]+) corp: ([0-9]+).*/cov \1, ft \2, corpus \3/p' "$log")
  prev=$(awk -v t="$t" '$1 == t {s += $2} END {print s + 0}' build/fuzz/totals.txt)
  echo "$t $execs" >>build/fuzz/totals.txt
  total=$((prev + execs))
  if ((rc == 0)); then
    verdict="no finding"
  else
    verdict="FINDING (exit $rc): $(grep -m1 -E 'ERROR|SUMMARY|violated|deadly' "$log" || true); see $log and build/fuzz/findings/"
    status=1
  fi
  printf '%-13s %10s execs in %s s, %7s/s, %s, %8.2f M in all runs; %s\n' "$t" "$execs" "$seconds" "${rate:-0}" \
    "${cov:-no coverage line}" "$(awk -v n="$total" 'BEGIN {print n / 1e6}')" "$verdict"
done
exit $status
