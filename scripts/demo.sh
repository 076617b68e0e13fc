#!/usr/bin/env bash
# The main job: builds the project, generates the reference calibration and
# validation data from the default world, solves every camera model and
# prints the accuracy report (Markdown and plots under docs/accuracy).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/install-deps.sh
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O2 -DNDEBUG" >/dev/null
cmake --build build/release -j "$(nproc)" --target tdh-calib
out=build/demo
rm -rf "$out" && mkdir -p "$out"
build/release/app/tdh-calib/tdh-calib synth --scenario config/scenarios/default.yaml --out "$out/data"
build/release/app/tdh-calib/tdh-calib report --data "$out/data" --out docs/accuracy
cat docs/accuracy/README.md
