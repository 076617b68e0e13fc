#!/usr/bin/env bash
# The main job (issue 7): builds the project, prints the offline accuracy
# report (tdh-calib synth + report: every camera model on the default world,
# Markdown and plots under docs/accuracy), then runs the closed loop on
# loopback: tdh-simplc (soft PLC, world, camera feed) and `tdh-vision run`
# starting with no model; the in-situ calibration over the registers
# (CALIB_START, LED sweep, CALIB_DONE, ACCEPT by the PLC's thresholds); ten
# pipes tripped out. Its summary: the in-situ calibration accuracy, grabs,
# grab-point error against the simulator's truth, frame-to-register latency
# and update rate (logs under build/demo/closed_loop).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/install-deps.sh
build=build/release
# The same configuration as scripts/test.sh, so the two share one build.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O2 -DNDEBUG" >/dev/null
cmake --build "$build" -j "$(nproc)" --target tdh-calib tdh-vision tdh-regs tdh-simplc
out=build/demo
rm -rf "$out" && mkdir -p "$out"
"$build"/app/tdh-calib/tdh-calib synth --scenario config/scenarios/default.yaml --out "$out/data"
"$build"/app/tdh-calib/tdh-calib report --data "$out/data" --out docs/accuracy
cat docs/accuracy/README.md
echo
echo "## Closed loop: tdh-simplc + tdh-vision run on 127.0.0.1, no model, in-situ calibration, 10 pipes"
TDH_SOURCE_DIR="$PWD" TDH_VISION="$build/app/tdh-vision/tdh-vision" TDH_REGS="$build/app/tdh-regs/tdh-regs" \
  TDH_SIMPLC="$build/sim_plc/plc/tdh-simplc" TDH_CALIB="$build/app/tdh-calib/tdh-calib" PYTHONDONTWRITEBYTECODE=1 \
  /usr/bin/python3 tests/integration/service/closed_loop.py --scenario config/scenarios/default.yaml \
  --pipes 10 --min-grabs 9 --max-oracle-ratio 1.15 --port 15490 --out "$out/closed_loop"
