#!/usr/bin/python3
"""tdh-simplc against `tdh-vision link-test` as real processes, over one fieldbus:
  --transport tcp   Modbus TCP on 127.0.0.1:PORT (default);
  --transport rtu   Modbus RTU over a socat pseudo-terminal pair (link-test the
                    RTU server on one end, tdh-simplc the master on the other);
  --transport can   SocketCAN on --can-iface (inside the test VM: vcan0), the
                    frames of the register map's can: section.

1. link-test serves the real register map; tdh-simplc runs the trip-out
   program against it and writes a truth log.
2. The simulator exchanges every scan (link up, set-points valid, counter
   changing), sends heartbeats and encoders (link-test counts the PLC
   heartbeats: about one per 10 ms scan on Modbus, one per plc_heartbeat period
   (100 ms) on CAN) and reacts to the published values (follows the set-points).
3. kill -9 of link-test while the robot moves: the robot must be commanded to a
   controlled stop within two scan periods of the data becoming stale (Modbus:
   the last good read; CAN: the last scan with fresh heartbeat and status
   frames, at most 2.5 frame periods after the last frame), decelerate to rest
   without speeding up, and tdh-simplc must exit with code 1 (link lost)
   instead of hanging.
"""
import argparse
import csv
import os
import re
import signal
import subprocess
import sys
import time

SCAN_S = 0.010
CAN_FRAME_PERIOD_S = 0.1   # vision_heartbeat / vision_status period_ms in config/register_map.yaml
CAN_STALE_PERIODS = 2.5    # sim_plc/plc can_contract_io.hpp kStalePeriods
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
sys.path.insert(0, os.path.join(ROOT, "tests", "integration"))
from itest_common import fail, port_open as wait_port  # noqa: E402


def wait_for(pred, timeout_s):
    end = time.time() + timeout_s
    while time.time() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


def read_log(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--simplc", required=True)
    ap.add_argument("--vision", required=True)
    ap.add_argument("--transport", choices=["tcp", "rtu", "can"], default="tcp")
    ap.add_argument("--port", type=int, help="tcp: link-test's Modbus TCP port on 127.0.0.1")
    ap.add_argument("--can-iface", default="vcan0")
    ap.add_argument("--workdir", required=True)
    ap.add_argument("--kill-after", type=float, default=4.0,
                    help="seconds of tracking before link-test is killed")
    a = ap.parse_args()
    if a.transport == "tcp" and not a.port:
        fail("--port is needed with --transport tcp")
    os.chdir(ROOT)  # config/ and the scenario are relative to the repository
    os.makedirs(a.workdir, exist_ok=True)
    truth = os.path.join(a.workdir, "truth.csv")
    vlog = open(os.path.join(a.workdir, "link_test.log"), "w")
    slog_path = os.path.join(a.workdir, "simplc.log")
    slog = open(slog_path, "w")

    vlog_path = os.path.join(a.workdir, "link_test.log")
    socat = None
    lt = [a.vision, "link-test", "--config", "config/vision.yaml"]
    if a.transport == "tcp":
        lt += ["--bind", "127.0.0.1", "--tcp-port", str(a.port)]
        url = "tcp://127.0.0.1:%d" % a.port
    elif a.transport == "rtu":
        # A pseudo-terminal pair stands in for the serial line (as tests/integration/modbus/rtu_peers_test.py).
        box, plc = os.path.join(a.workdir, "box"), os.path.join(a.workdir, "plc")
        for f in (box, plc):
            if os.path.lexists(f):
                os.unlink(f)
        socat = subprocess.Popen(["socat", "pty,raw,echo=0,link=" + box, "pty,raw,echo=0,link=" + plc],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if not wait_for(lambda: os.path.exists(box) and os.path.exists(plc), 10.0):
            fail("socat did not make the pseudo-terminal pair")
        lt += ["--no-tcp", "--rtu", box, "--baud", "115200", "--parity", "N", "--unit", "1"]
        url = "rtu:%s?baud=115200&parity=N&unit=1" % plc
    else:
        lt += ["--no-tcp", "--can", a.can_iface]
        url = "can:" + a.can_iface
    vision = subprocess.Popen(lt, stdout=vlog, stderr=subprocess.STDOUT)
    sim = None
    try:
        if a.transport == "tcp":
            if not wait_port(a.port, 10.0):
                fail("link-test did not open 127.0.0.1:%d" % a.port)
        elif not wait_for(lambda: "link-test: serving" in open(vlog_path).read() or vision.poll() is not None, 60.0):
            fail("link-test did not start serving:\n" + open(vlog_path).read()[-1500:])
        if vision.poll() is not None:
            fail("link-test exited with %s:\n%s" % (vision.returncode, open(vlog_path).read()[-1500:]))
        t_start = time.time()
        sim = subprocess.Popen([a.simplc, "--scenario", "tests/integration/simplc/linktest.yaml",
                                "--vision", url, "--program", "tripout",
                                "--duration", "60", "--truth-log", truth, "--status-period", "0.5"],
                               stdout=slog, stderr=subprocess.STDOUT)
        # Let it connect, align and follow the moving set-point.
        time.sleep(a.kill_after)
        if sim.poll() is not None:
            fail("tdh-simplc exited early with %s:\n%s" % (sim.returncode, open(slog_path).read()[-1500:]))
        os.kill(vision.pid, signal.SIGKILL)
        vision.wait()
        t_kill = time.time()
        try:
            rc = sim.wait(timeout=15.0)
        except subprocess.TimeoutExpired:
            fail("tdh-simplc hung after the vision box died")
        took = time.time() - t_kill
    finally:
        for p in (sim, vision, socat):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        vlog.close()
        slog.close()

    out = open(slog_path).read()
    vout = open(vlog_path).read()
    print("%s: tdh-simplc ran %.1f s, gave up %.1f s after the kill" % (a.transport, t_kill - t_start, took))
    if rc != 1:
        fail("exit code %d after the link was lost, expected 1\n%s" % (rc, out[-2000:]))
    if took > 5.0:
        fail("tdh-simplc took %.1f s to give up (link_lost_abort_s is 1.5 s)" % took)
    if "summary:" not in out:
        fail("no exit summary:\n" + out[-2000:])

    # link-test saw our heartbeats (it reports once a second): about one per
    # scan on Modbus; on CAN the plc_heartbeat frame goes at its 100 ms period.
    beats = [int(m.group(1)) for m in re.finditer(r"\(\+(\d+) in 1 s\)", vout)]
    print("PLC heartbeats link-test saw per second:", beats)
    lo, hi = (8, 12) if a.transport == "can" else (60, 1000)
    if not beats or not lo <= max(beats) <= hi:
        fail("link-test saw %s PLC heartbeats per second, expected a maximum in [%d, %d]\n%s"
             % (beats, lo, hi, vout[-1500:]))

    rows = read_log(truth)
    up = [r for r in rows if r["link_ok"] == "1"]
    if len(up) < 200:
        fail("only %d scans with the link up" % len(up))
    if not any(r["sp_valid"] == "1" for r in up):
        fail("never received a valid set-point")
    counters = {r["result_counter"] for r in up}
    if len(counters) < 20:
        fail("result counter changed only %d times" % len(counters))
    # The encoders written are the robot's joints, quantised (vs truth within 1 mrad / 1 mm).
    for r in up[-50:]:
        if abs(float(r["enc_theta1_rad"]) - float(r["true_theta1_rad"])) > 2e-3:
            fail("reported theta1 far from the truth: %s" % r)
    # It reacted: followed the set-points and the torso ended near the published theta1.
    followed = [r for r in up if r["followed"] == "1"]
    if len(followed) < 100:
        fail("followed the set-point in only %d scans" % len(followed))
    last_up = up[-1]
    if abs(float(last_up["true_theta1_rad"]) - float(last_up["sp_theta1_rad"])) > 0.05:
        fail("theta1 %.3f did not track the set-point %.3f" % (float(last_up["true_theta1_rad"]),
                                                               float(last_up["sp_theta1_rad"])))
    i_last = rows.index(last_up)
    t_last_good = float(last_up["t_s"])
    # On CAN the result counter may stall (stale_scans) before the frames age
    # out, so the stop is looked for from the last fresh result on: the last
    # change of the counter while the link was up (once the set-point frame
    # ages out the counter reads its invalid code, a change that is no result,
    # and on a loaded machine that can come after the stop).
    i_fresh = max(i for i in range(1, len(rows)) if rows[i]["result_counter"] != rows[i - 1]["result_counter"]
                  and rows[i]["link_ok"] == "1" and rows[i - 1]["link_ok"] == "1")
    stops = [r for r in rows[min(i_fresh, i_last):] if "safety_stop" in r["events"]]
    if not stops:
        fail("no safety stop after the link died")
    t_stop = float(stops[0]["t_s"])
    dt = t_stop - t_last_good
    scans_after = rows.index(stops[0]) - i_last
    print("last good %s t=%.4f, controlled stop commanded t=%.4f (%s): %.1f ms, %d scans after (limit 2 scans)"
          % ("read" if a.transport != "can" else "scan (fresh heartbeat and status frames)", t_last_good, t_stop,
             stops[0]["events"], dt * 1000, scans_after))
    # A serial line says nothing when its peer dies: the scan that finds out
    # waits one response timeout (the scenario's plc.link.response_timeout_s,
    # 50 ms) inside its read, so on RTU the stop may come that much later.
    allowance = 2 * SCAN_S + 0.002 + (0.05 if a.transport == "rtu" else 0.0)
    if scans_after > 2 or (not os.environ.get("TDH_IN_VM") and dt > allowance):
        fail("stop came %.1f ms (%d scans) after the data went stale (limit two scans)" % (dt * 1000, scans_after))
    if a.transport == "can":
        # The CAN data goes stale 2.5 frame periods after the last frame; the
        # vision heartbeat's last change is at most one period before that frame.
        i_hb = max(i for i in range(1, i_last + 1) if rows[i]["vision_heartbeat"] != rows[i - 1]["vision_heartbeat"])
        t_down = float(rows[i_last + 1]["t_s"])
        lag = t_down - float(rows[i_hb]["t_s"])
        limit = (CAN_STALE_PERIODS + 1.0) * CAN_FRAME_PERIOD_S + 2 * SCAN_S + 0.01
        print("link down %.0f ms after the last vision heartbeat change (limit %.0f ms)" % (lag * 1000, limit * 1000))
        if lag > limit:
            fail("the CAN link went down %.0f ms after the last heartbeat change (limit %.0f ms)"
                 % (lag * 1000, limit * 1000))
    for r in rows[max(0, i_last - 3):i_last + 3]:
        print("  t=%s %s gate=%s followed=%s speed=%s ctr=%s hb=%s %s" % (r["t_s"], r["state"], r["gate_reason"],
              r["followed"], r["joint_speed"], r["result_counter"], r["vision_heartbeat"], r["events"]))
    speed_at_stop = float(stops[0]["joint_speed"])
    i_stop = rows.index(stops[0])
    prev = speed_at_stop
    i_rest = None
    for i in range(i_stop + 1, len(rows)):
        s = float(rows[i]["joint_speed"])
        if s > prev + 1e-9:
            fail("speed rose during the controlled stop at t=%s" % rows[i]["t_s"])
        prev = s
        if s == 0.0:
            i_rest = i
            break
    if i_rest is None:
        fail("the robot never came to rest")
    rest_t = float(rows[i_rest]["t_s"])
    print("speed %.4f at the stop, at rest %.0f ms later" % (speed_at_stop, (rest_t - t_stop) * 1000))
    # After rest it does not move again (no fresh data ever comes).
    if any(float(r["joint_speed"]) != 0.0 for r in rows[i_rest:]):
        fail("moved again without fresh data")
    print("PASS")


if __name__ == "__main__":
    main()
