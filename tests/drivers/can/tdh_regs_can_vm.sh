#!/bin/sh
# Runs inside the test VM: `tdh-regs can send` puts the bytes of the map on
# the wire (checked with candump) once the box's heartbeat frame shows the
# local map's map_version, and refuses to send otherwise unless --force;
# `tdh-regs can watch` decodes frames injected with cansend (JSON and table).
set -eu
map="$TDH_SOURCE_DIR/config/register_map.yaml"
regs() { tdh-regs can --map "$map" "$@"; }
fail() { echo "tdh_regs_can_vm: $*" >&2; exit 1; }
version=$(sed -n 's/^  version: *\([0-9][0-9]*\).*/\1/p' "$map" | head -n 1)
[ -n "$version" ] || fail "no register_map version in $map"

# The box's heartbeat frame (0x701) every 0.1 s until killed, as the box
# sends it: vision_heartbeat 1, echo 0, age 0, map_version $1 (bytes 6-7, Intel).
heartbeat_frame() { printf '701#010000000000%02X%02X' $(($1 % 256)) $(($1 / 256)); }
box_heartbeat() {
  f=$(heartbeat_frame "$1")
  while :; do cansend vcan0 "$f"; sleep 0.1; done
}
stop_heartbeat() { kill "$hb"; wait "$hb" 2>/dev/null || true; }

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

# 1. send, with a box of the same map version on the bus: theta1 1.0 rad -> 5000,
# d2 2.0 m -> 4000, theta3 -0.5 rad -> -2500, counter 9.
box_heartbeat "$version" &
hb=$!
candump -L -n 1 -T 30000 vcan0,110:7FF >/tmp/send.dump &
feed_while $! regs send plc_encoder encoder_theta1=1.0 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=9 --iface vcan0
cat /tmp/send.dump
grep -q ' vcan0 110#8813A00F3CF60900$' /tmp/send.dump || fail "candump did not see 110#8813A00F3CF60900"
regs send plc_encoder encoder_theta1=1.0 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=9 --iface vcan0 \
  >/dev/null 2>/tmp/send.err || fail "send to a box of the same map version failed: $(cat /tmp/send.err)"
if grep -q 'map_version\|warning' /tmp/send.err; then fail "same map version, but: $(cat /tmp/send.err)"; fi

# Refused: out of range, unknown frame (exit 2, nothing sent).
set +e
regs send plc_encoder encoder_theta1=7 --iface vcan0 2>/tmp/range.err; rc=$?
set -e
[ $rc = 2 ] && grep -q 'encoder_theta1=7 cannot be encoded' /tmp/range.err || fail "theta1=7 rad: exit $rc, $(cat /tmp/range.err)"
set +e
regs send no_such_frame --iface vcan0 2>/dev/null; rc=$?
set -e
[ $rc = 2 ] || fail "unknown frame gave exit $rc, expected 2"
stop_heartbeat

# 1b. A box serving another map version: the send is refused (exit 2) with
# the warning in words, and --force sends. Each round tries the refused send
# (counter 1) before the forced one (counter 2), so the first frame candump
# sees is the refused one if it ever reached the wire.
other=$((version + 1))
box_heartbeat "$other" &
hb=$!
refused_then_forced() {
  set +e
  regs send plc_encoder encoder_theta1=1.0 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=1 --iface vcan0 \
    2>/tmp/refused.err
  echo $? >/tmp/refused.rc
  regs send plc_encoder encoder_theta1=1.0 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=2 --iface vcan0 --force \
    2>/tmp/forced.err
  echo $? >/tmp/forced.rc
  set -e
}
# Each round starts two programs and listens for the heartbeat twice, which
# under emulation on a loaded host may take seconds: rounds until candump has
# its frame (at most 20), and candump waits up to 30 s for it.
candump -L -n 1 -T 30000 vcan0,110:7FF >/tmp/mismatch.dump &
dump=$!
i=0
while kill -0 "$dump" 2>/dev/null && [ $i -lt 20 ]; do
  refused_then_forced
  sleep 0.2
  i=$((i + 1))
done
wait "$dump" || true
stop_heartbeat
echo "tdh_regs_can_vm: $i rounds of refused and forced sends"
cat /tmp/refused.err /tmp/mismatch.dump
[ "$(cat /tmp/refused.rc)" = 2 ] || fail "map version $other against $version: send gave exit $(cat /tmp/refused.rc), expected 2"
grep -q "the box on vcan0 serves register map version $other, but the local map $map is version $version" \
  /tmp/refused.err || fail "no version warning in words: $(cat /tmp/refused.err)"
grep -q 'plc_encoder not sent: the register maps differ' /tmp/refused.err || fail "no refusal: $(cat /tmp/refused.err)"
[ "$(cat /tmp/forced.rc)" = 0 ] || fail "--force gave exit $(cat /tmp/forced.rc): $(cat /tmp/forced.err)"
grep -q 'serves register map version' /tmp/forced.err || fail "--force sent without the warning"
grep -q ' vcan0 110#8813A00F3CF60200$' /tmp/mismatch.dump ||
  fail "the first frame on the wire is not the forced one (110#8813A00F3CF60200)"

# 1c. No box heartbeat within --timeout: the version cannot be compared, refused.
set +e
regs send plc_encoder encoder_theta1=1.0 --iface vcan0 2>/tmp/nobox.err; rc=$?
set -e
cat /tmp/nobox.err
[ $rc = 2 ] || fail "no box heartbeat: send gave exit $rc, expected 2"
grep -q 'could not read map_version from the box on vcan0 (no vision_heartbeat frame (0x701) heard in 1.0 s' /tmp/nobox.err || fail "no-heartbeat message missing"
grep -q "plc_encoder not sent: the box's map_version could not be compared" /tmp/nobox.err || fail "no refusal"

# 2. watch --json: a PLC heartbeat and a Motorola status frame, from a box
# that serves another map version (warned in words).
inject() {
  cansend vcan0 702#2A00
  # status 0x0003, fault PLC_LINK_LOST, ack seq 5, CALIB_START, COMPLETED|NOT_ALLOWED_NOW, AWAITING_DECISION
  cansend vcan0 190#0003060005012304
  cansend vcan0 "$(heartbeat_frame "$other")"
}
regs watch --iface vcan0 --json --count 6 >/tmp/watch.json 2>/tmp/watch.err &
feed_while $! inject
cat /tmp/watch.json /tmp/watch.err
grep -q "the box on vcan0 serves register map version $other, but the local map $map is version $version" \
  /tmp/watch.err || fail "watch: no map version warning"
grep '"frame":"plc_heartbeat"' /tmp/watch.json | grep -q '"plc_heartbeat":{"raw":42,' || fail "heartbeat 42 not decoded"
status=$(grep '"frame":"vision_status"' /tmp/watch.json | head -n1)
for want in '"text":"0x0003 online results_valid"' '"text":"PLC_LINK_LOST"' '"cmd_ack_seq":{"raw":5,' \
    '"text":"CALIB_START"' '"text":"COMPLETED"' '"text":"NOT_ALLOWED_NOW"'; do
  echo "$status" | grep -q "$want" || fail "vision_status lacks $want"
done
echo "$status" | grep -q '"text":"AWAITING_DECISION"' || fail "vision_status lacks calib_phase"

# 3. watch table: value (at the signal's 0.2 mrad resolution), unit, age and rate
# columns for a 10 Hz encoder frame.
# The box's heartbeat with the local map's version: no warning.
hb() { cansend vcan0 110#8813A00F3CF60900; cansend vcan0 "$(heartbeat_frame "$version")"; }
regs watch --iface vcan0 --duration 2 --interval 1 >/tmp/watch.txt 2>/tmp/watch.err &
feed_while $! hb
cat /tmp/watch.txt /tmp/watch.err
if grep -q warning /tmp/watch.err; then fail "watch warned with the same map version"; fi
grep -q 'vision_heartbeat' /tmp/watch.txt || fail "the box's heartbeat frame is not in the table"
grep -q 'age_ms' /tmp/watch.txt || fail "no table header"
grep -E 'plc_encoder +110 +encoder_theta1 +1.0000 rad' /tmp/watch.txt >/dev/null || fail "no decoded encoder row"
echo "tdh_regs_can_vm: ok"
