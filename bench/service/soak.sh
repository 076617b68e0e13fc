#!/usr/bin/env bash
# Soak of `tdh-vision run` against tdh-simplc (trip-out, endless pipes):
# prints the service's CPU (% of one core) and resident memory every minute
# and the RSS growth over the run. Not a test: it runs for DURATION seconds
# (default 600).
#   bench/service/soak.sh BUILD_DIR [DURATION_S] [PORT]
set -euo pipefail
build=${1:?build dir}; duration=${2:-600}; port=${3:-15490}
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
work=$(mktemp -d /tmp/tdh-soak-XXXXXX)
/usr/bin/python3 - "$root" "$work" "$port" <<'PY'
import sys
sys.path.insert(0, sys.argv[1] + "/tests/integration/service")
import os
os.environ.setdefault("TDH_SOURCE_DIR", sys.argv[1]); os.environ.setdefault("TDH_VISION", ""); os.environ.setdefault("TDH_REGS", "")
from service_common import write_config
print(write_config(sys.argv[2], int(sys.argv[3])))
PY
"$build/app/tdh-vision/tdh-vision" run --config "$work/vision.yaml" >"$work/vision.log" 2>&1 &
vpid=$!
trap 'kill $vpid $spid 2>/dev/null || true' EXIT
sleep 1
"$build/sim_plc/plc/tdh-simplc" --scenario "$root/config/scenarios/default.yaml" --vision "tcp://127.0.0.1:$port" \
  --register-map "$root/config/register_map.yaml" --program calibrate >"$work/calibrate.log" 2>&1
"$build/sim_plc/plc/tdh-simplc" --scenario "$root/config/scenarios/default.yaml" --vision "tcp://127.0.0.1:$port" \
  --register-map "$root/config/register_map.yaml" --program tripout --duration "$duration" >"$work/tripout.log" 2>&1 &
spid=$!
hz=$(getconf CLK_TCK)
rss() { awk '/VmRSS/ {print $2}' "/proc/$vpid/status"; }
cpu() { awk '{print $14 + $15}' "/proc/$vpid/stat"; }
sleep 30  # warm-up: allocations of the first frames are not growth
rss0=$(rss); c0=$(cpu); t0=$(date +%s)
echo "t_s rss_kb cpu_pct_one_core"
while kill -0 $spid 2>/dev/null; do
  sleep 60
  t=$(( $(date +%s) - t0 )); c=$(cpu)
  echo "$t $(rss) $(awk -v c="$c" -v c0="$c0" -v t="$t" -v hz="$hz" 'BEGIN {printf "%.1f", (c - c0) / hz / t * 100}')"
done
echo "RSS growth over the run: $(( $(rss) - rss0 )) kB (target < 1024 kB)"
grep 'stats:' "$work/vision.log" | tail -1
