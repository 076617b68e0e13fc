#!/usr/bin/env bash
# Builds the benchmarks and runs every one of them, printing their figures.
# Speed targets are read off this output (ratios within one run where the
# issue asks for them); no test asserts a time.
#   scripts/bench.sh [FILTER]   FILTER: substring of the benchmark program name
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/install-deps.sh
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O2 -DNDEBUG" -DTDH_BUILD_BENCH=ON >/dev/null
cmake --build build/release -j "$(nproc)"
filter="${1:-}"
status=0
while IFS= read -r exe; do
  name="$(basename "$exe")"
  [[ -n "$filter" && "$name" != *"$filter"* ]] && continue
  echo "=== $name"
  "$exe" || status=1
done < <(find build/release/bench -type f -executable -not -path '*/CMakeFiles/*' | sort)
exit $status
