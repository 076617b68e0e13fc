#!/bin/sh
# Runs inside the test VM: `tdh-regs can send` puts the bytes of the map on
# the wire (checked with candump), and `tdh-regs can watch` decodes frames
# injected with cansend (JSON and table).
set -eu
map="$TDH_SOURCE_DIR/config/register_map.yaml"
regs() { tdh-regs can --map "$map" "$@"; }
fail() { echo "tdh_regs_can_vm: $*" >&2; exit 1; }

# Repeats "$@" every 0.2 s while process $1 runs (at most 5 s), so the
# listener's start-up time under emulation does not matter.
feed_while() {
  pid=$1; shift
  i=0
  while kill -0 "$pid" 2>/dev/null && [ $i -lt 25 ]; do
    "$@" >/dev/null
    sleep 0.2
    i=$((i + 1))
  done
  wait "$pid"
}

# 1. send: theta1 1.0 rad -> 5000, d2 2.0 m -> 4000, theta3 -0.5 rad -> -2500, counter 9.
candump -L -n 1 -T 6000 vcan0,110:7FF >/tmp/send.dump &
feed_while $! regs send plc_encoder encoder_theta1=1.0 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=9 --iface vcan0
cat /tmp/send.dump
grep -q ' vcan0 110#8813A00F3CF60900$' /tmp/send.dump || fail "candump did not see 110#8813A00F3CF60900"

# Refused: out of range, unknown frame, unknown signal (exit 2, nothing sent).
if regs send plc_encoder encoder_theta1=7 --iface vcan0 2>/dev/null; then fail "theta1=7 rad was accepted"; fi
set +e
regs send no_such_frame --iface vcan0 2>/dev/null; rc=$?
set -e
[ $rc = 2 ] || fail "unknown frame gave exit $rc, expected 2"

# 2. watch --json: a PLC heartbeat and a Motorola status frame.
inject() {
  cansend vcan0 702#2A00
  # status 0x0003, fault PLC_LINK_LOST, ack seq 5, CALIB_START, COMPLETED|NOT_ALLOWED_NOW, AWAITING_DECISION
  cansend vcan0 190#0003060005012304
}
regs watch --iface vcan0 --json --count 4 >/tmp/watch.json &
feed_while $! inject
cat /tmp/watch.json
grep '"frame":"plc_heartbeat"' /tmp/watch.json | grep -q '"plc_heartbeat":{"raw":42,' || fail "heartbeat 42 not decoded"
status=$(grep '"frame":"vision_status"' /tmp/watch.json | head -n1)
for want in '"text":"0x0003 online results_valid"' '"text":"PLC_LINK_LOST"' '"cmd_ack_seq":{"raw":5,' \
    '"text":"CALIB_START"' '"text":"COMPLETED"' '"text":"NOT_ALLOWED_NOW"'; do
  echo "$status" | grep -q "$want" || fail "vision_status lacks $want"
done
echo "$status" | grep -q '"text":"AWAITING_DECISION"' || fail "vision_status lacks calib_phase"

# 3. watch table: value (at the signal's 0.2 mrad resolution), unit, age and rate
# columns for a 10 Hz encoder frame.
hb() { cansend vcan0 110#8813A00F3CF60900; }
regs watch --iface vcan0 --duration 2 --interval 1 >/tmp/watch.txt &
feed_while $! hb
cat /tmp/watch.txt
grep -q 'age_ms' /tmp/watch.txt || fail "no table header"
grep -E 'plc_encoder +110 +encoder_theta1 +1.0000 rad' /tmp/watch.txt >/dev/null || fail "no decoded encoder row"
echo "tdh_regs_can_vm: ok"
