#!/usr/bin/env bash
# Fault-storm soak: the closed loop for 30 minutes while faults come at
# random (garbage and reconnect-storm clients, writes from unlisted
# addresses, PLC heartbeat jitter and pauses, camera drops, kill -9 of the
# soft PLC and its restart). Prints pipes racked, the stops each fault gave
# and how fast, refused writes, RSS growth and CPU of tdh-vision, and one
# ok/FAIL line per target; exit 0 when every target held.
#
#   bench/service/storm.sh [--build DIR] [--duration S] [--warmup S] [--gap MIN MAX]
#                          [--port P] [--fps HZ] [--seed N] [--work DIR]
# Defaults: build/release, 1800 s after a 30 s warm-up, 12-30 s between
# faults, port 15700, 30 fps, seed 18. It uses 127.0.0.1 (the soft PLC, the
# only write client), 127.0.0.3 (the register monitor) and other 127/8
# addresses for the hostile clients, so it runs itself in a private network
# namespace (unshare -rn) where the fixed port cannot clash; set
# TDH_STORM_IN_NETNS=1 to run it in the current one. See bench/service/README.md.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then sed -n '2,17p' "$0"; exit 0; fi
if [[ "${TDH_STORM_IN_NETNS:-0}" != 1 ]]; then
  exec unshare -rn env TDH_STORM_IN_NETNS=1 "$0" "$@"
fi
ip link set lo up
exec /usr/bin/python3 "$here/storm.py" "$@"
