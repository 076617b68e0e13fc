#!/usr/bin/env bash
# Soak of the headless service (issue 7 figures: CPU under 10 % of one core at
# 30 Hz, RSS growth under 1 MB over a 10-minute run). A benchmark, not a test:
# it prints figures and asserts nothing.
#
# Starts, as real processes on 127.0.0.1 (port PORT of the service range):
#   tdh-vision run   with the default world's true model (`tdh-calib synth`),
#                    camera = the simulator's shared-memory ring;
#   tdh-simplc       default scenario, --program tripout, --camera-shm at
#                    --fps (30), rendering the stereo pairs; one run without
#                    end (--round-pipes 0, the default), or restarted every N
#                    racked pipes (--round-pipes N; the service sees each
#                    restart as a camera and PLC reconnect). Restarts were
#                    needed while the simulator drew every pipe it had racked.
# After --warmup seconds (first-frame allocations are not growth) it samples
# /proc/PID/stat (utime + stime) and /proc/PID/status (VmRSS) of both every
# --interval seconds for --duration seconds and prints
#   CPU % of one core of the service and, separately, of the simulator
#   (which renders the images, so it costs far more than the service);
#   the service's RSS after warm-up, at the end, the growth and the peak;
#   the service's mean update rate over the measured time (its `stats:`
#   lines) and the CPU time per frame, so the figure at 30 Hz can be read
#   even when the simulator delivered fewer frames; the last `stats:` line
#   (latencies), pipes racked, and the load average.
#
#   bench/service/soak.sh [--build DIR] [--duration S] [--warmup S] [--interval S]
#                         [--fps HZ] [--round-pipes N] [--port P] [--keep]
# Defaults: --build build/release (what scripts/bench.sh builds), --duration 600,
# --warmup 30, --interval 5, --fps 30, --port 15470. On a shared machine run it
# under `nice -n 10`; the figures are per process, so other load changes them
# little, but the load average is printed beside them. Logs stay in the work
# directory it names with --keep.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build="$root/build/release"; duration=600; warmup=30; interval=5; fps=30; port=15470; keep=0; round_pipes=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$(cd "$2" && pwd); shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --warmup) warmup=$2; shift 2 ;;
    --interval) interval=$2; shift 2 ;;
    --fps) fps=$2; shift 2 ;;
    --port) port=$2; shift 2 ;;
    --round-pipes) round_pipes=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,35p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown option $1 (--help)" >&2; exit 2 ;;
  esac
done
vision="$build/app/tdh-vision/tdh-vision"; simplc="$build/sim_plc/plc/tdh-simplc"; calib="$build/app/tdh-calib/tdh-calib"
for exe in "$vision" "$simplc" "$calib"; do
  [[ -x "$exe" ]] || { echo "soak.sh: $exe not built (ninja -C $build tdh-vision tdh-simplc tdh-calib)" >&2; exit 2; }
done
scenario="$root/config/scenarios/default.yaml"
work=$(mktemp -d /tmp/tdh-soak-XXXXXX)
shm="/tdh_soak_${port}_$$"
vpid=""; rpid=""
rounds="$work/rounds.txt"  # user and system seconds of each finished simulator run
: >"$rounds"
# The simulator now running: the child of /usr/bin/time in the rounds loop.
simplc_pid() { local t; t=$(pgrep -P "$rpid" | head -1); [[ -n "$t" ]] && pgrep -P "$t" | head -1; }
cleanup() {
  touch "$work/stop"
  if [[ -n "$rpid" ]]; then
    local s; s=$(simplc_pid || true)
    [[ -n "$s" ]] && kill "$s" 2>/dev/null || true
  fi
  [[ -n "$vpid" ]] && kill "$vpid" 2>/dev/null || true
  wait 2>/dev/null || true
  if [[ $keep == 1 ]]; then echo "logs in $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT

"$calib" synth --scenario "$scenario" --out "$work/synth" >"$work/synth.log" 2>&1
cp "$work/synth/truth.yaml" "$work/model.yaml"
# The integration tests' config writer: the repository's vision.yaml with this
# port, 127.0.0.1, the model in $work and the shared-memory camera.
TDH_SOURCE_DIR="$root" TDH_VISION="$vision" TDH_REGS="" /usr/bin/python3 - "$root" "$work" "$port" "$shm" <<'PY' >/dev/null
import sys
sys.path.insert(0, sys.argv[1] + "/tests/integration/service")
from service_common import write_config
write_config(sys.argv[2], int(sys.argv[3]),
             logging={"level": "info", "repeat_interval_s": 10.0},
             camera={"source": "shm", "shm": {"name": sys.argv[4], "lost_after_s": 1.0}})
PY

env -u NOTIFY_SOCKET "$vision" run --config "$work/vision.yaml" >"$work/vision.log" 2>&1 &
vpid=$!
for _ in $(seq 100); do
  (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break
  sleep 0.1
done
run_s=$(awk -v w="$warmup" -v d="$duration" 'BEGIN {print w + d + 30}')
(
  while [[ ! -e "$work/stop" ]]; do
    /usr/bin/time -f "%U %S" -a -o "$rounds" "$simplc" --scenario "$scenario" --vision "tcp://127.0.0.1:$port" \
      --register-map "$root/config/register_map.yaml" --program tripout --pipes "$round_pipes" \
      --camera-shm "$shm" --fps "$fps" --duration "$run_s" --status-period 10 >>"$work/simplc.log" 2>&1 || true
  done
) &
rpid=$!

hz=$(getconf CLK_TCK)
ticks() { awk '{print $14 + $15}' "/proc/$1/stat" 2>/dev/null || echo 0; }  # utime + stime, clock ticks
# The simulator's ticks over all its runs: the finished ones and the current one.
sim_ticks() {
  local s; s=$(simplc_pid || true)
  echo $(( $(awk -v hz="$hz" '{t += ($1 + $2) * hz} END {printf "%.0f", t}' "$rounds") + $( [[ -n "$s" ]] && ticks "$s" || echo 0) ))
}
rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status"; }
alive() { kill -0 "$vpid" 2>/dev/null && kill -0 "$rpid" 2>/dev/null; }
now() { date +%s.%N; }
pct() { awk -v a="$1" -v b="$2" -v t="$3" -v hz="$hz" 'BEGIN {printf "%.1f", (b - a) / hz / t * 100}'; }

echo "soak: tdh-vision run (pid $vpid) + tdh-simplc tripout at $fps fps ($round_pipes pipes a run), warm-up ${warmup} s, ${duration} s measured"
echo "load average at start: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores"
sleep "$warmup"
alive || { echo "soak.sh: a process died during the warm-up"; tail -5 "$work/vision.log" "$work/simplc.log"; exit 1; }
t0=$(now); v0=$(ticks "$vpid"); s0=$(sim_ticks); rss0=$(rss_kb "$vpid"); peak=$rss0
t0_log=$(date -d "@${t0%.*}" '+%F %T')
tp=$t0; vp=$v0; sp=$s0
printf '%8s %10s %14s %14s\n' t_s rss_kb service_cpu_% simplc_cpu_%
end=$(awk -v t="$t0" -v d="$duration" 'BEGIN {printf "%.3f", t + d}')
while awk -v n="$(now)" -v e="$end" 'BEGIN {exit !(n < e)}'; do
  sleep "$interval"
  alive || { echo "soak.sh: a process died"; tail -5 "$work/vision.log" "$work/simplc.log"; exit 1; }
  t=$(now); v=$(ticks "$vpid"); s=$(sim_ticks); rss=$(rss_kb "$vpid")
  (( rss > peak )) && peak=$rss
  dt=$(awk -v a="$tp" -v b="$t" 'BEGIN {print b - a}')
  printf '%8.0f %10d %14s %14s\n' "$(awk -v a="$t0" -v b="$t" 'BEGIN {print b - a}')" "$rss" \
    "$(pct "$vp" "$v" "$dt")" "$(pct "$sp" "$s" "$dt")"
  tp=$t; vp=$v; sp=$s
done
total=$(awk -v a="$t0" -v b="$tp" 'BEGIN {print b - a}')
echo
# Mean of the service's update rate lines ("stats: 29.1 Hz, ...", every 10 s) logged while measuring.
hz_mean=$(awk -v t0="$t0_log" '/stats: / && ($1 " " $2) >= t0 {for (i = 1; i < NF; ++i) if ($i == "stats:") {s += $(i + 1); n++}}
  END {if (n) printf "%.1f", s / n; else print 0}' "$work/vision.log")
echo "service CPU: $(pct "$v0" "$vp" "$total") % of one core over ${total%.*} s at a mean $hz_mean Hz (target < 10 % at 30 Hz)"
awk -v a="$v0" -v b="$vp" -v t="$total" -v f="$hz_mean" -v fps="$fps" -v hz="$hz" 'BEGIN {
  if (f > 0) printf "service CPU per frame: %.2f ms; at %s Hz that is %.1f %% of one core\n",
    (b - a) / hz / (t * f) * 1e3, fps, (b - a) / hz / (t * f) * fps * 100 }'
echo "simulator CPU: $(pct "$s0" "$sp" "$total") % of one core (renders both cameras; not the box's cost)"
echo "service RSS: ${rss0} kB after warm-up, ${rss} kB at the end, growth $(( rss - rss0 )) kB, peak ${peak} kB (target growth < 1024 kB)"
echo "service $(grep 'stats:' "$work/vision.log" | tail -1 | sed 's/.*stats: /stats: /')"
echo "simulator: $(wc -l <"$rounds") runs finished, $(grep -o 'pipes racked [0-9]*' "$work/simplc.log" | awk '{s += $3} END {print s + 0}') pipes racked in them; now $(grep '^t=' "$work/simplc.log" | tail -1)"
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
