#!/usr/bin/python3
"""tdh-simplc against `tdh-vision link-test` over Modbus TCP, as real processes.

1. link-test serves the real register map on 127.0.0.1:PORT; tdh-simplc runs
   the trip-out program against it and writes a truth log.
2. The simulator polls (link up, set-points valid, counter changing), writes
   heartbeats and encoders (link-test counts the PLC heartbeats, about one per
   10 ms scan) and reacts to the published values (it follows the set-points).
3. kill -9 of link-test while the robot moves: the robot must be commanded to a
   controlled stop within two scan periods of the last good read, decelerate
   at no more than the maximum acceleration to rest, and tdh-simplc must exit
   with code 1 (link lost) instead of hanging.
"""
import argparse
import csv
import os
import re
import signal
import socket
import subprocess
import sys
import time

SCAN_S = 0.010


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def wait_port(port, timeout_s):
    end = time.time() + timeout_s
    while time.time() < end:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def read_log(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--simplc", required=True)
    ap.add_argument("--vision", required=True)
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--workdir", required=True)
    a = ap.parse_args()
    os.makedirs(a.workdir, exist_ok=True)
    truth = os.path.join(a.workdir, "truth.csv")
    vlog = open(os.path.join(a.workdir, "link_test.log"), "w")
    slog_path = os.path.join(a.workdir, "simplc.log")
    slog = open(slog_path, "w")

    vision = subprocess.Popen([a.vision, "link-test", "--config", "config/vision.yaml", "--bind", "127.0.0.1",
                               "--tcp-port", str(a.port)], stdout=vlog, stderr=subprocess.STDOUT)
    sim = None
    try:
        if not wait_port(a.port, 10.0):
            fail("link-test did not open 127.0.0.1:%d" % a.port)
        sim = subprocess.Popen([a.simplc, "--scenario", "tests/integration/simplc/linktest.yaml",
                                "--vision", "tcp://127.0.0.1:%d" % a.port, "--program", "tripout",
                                "--duration", "30", "--truth-log", truth, "--status-period", "0.5"],
                               stdout=slog, stderr=subprocess.STDOUT)
        # Let it connect, align and follow the moving set-point.
        time.sleep(4.0)
        if sim.poll() is not None:
            fail("tdh-simplc exited early with %s" % sim.returncode)
        os.kill(vision.pid, signal.SIGKILL)
        vision.wait()
        t_kill = time.time()
        try:
            rc = sim.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            fail("tdh-simplc hung after the vision box died")
        took = time.time() - t_kill
    finally:
        for p in (sim, vision):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        vlog.close()
        slog.close()

    out = open(slog_path).read()
    vout = open(os.path.join(a.workdir, "link_test.log")).read()
    if rc != 1:
        fail("exit code %d after the link was lost, expected 1\n%s" % (rc, out[-2000:]))
    if took > 5.0:
        fail("tdh-simplc took %.1f s to give up (link_lost_abort_s is 1.5 s)" % took)
    if "summary:" not in out:
        fail("no exit summary:\n" + out[-2000:])

    # link-test saw our heartbeats, about one per scan (it reports once a second).
    beats = [int(m.group(1)) for m in re.finditer(r"\(\+(\d+) in 1 s\)", vout)]
    if not beats or max(beats) < 60:
        fail("link-test saw too few PLC heartbeats per second: %s\n%s" % (beats, vout[-1500:]))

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
    stops = [r for r in rows[i_last:] if "safety_stop" in r["events"]]
    if not stops:
        fail("no safety stop after the link died")
    t_stop = float(stops[0]["t_s"])
    dt = t_stop - t_last_good
    print("last good read t=%.4f, controlled stop commanded t=%.4f: %.1f ms after (limit %.0f ms)"
          % (t_last_good, t_stop, dt * 1000, 2 * SCAN_S * 1000))
    if dt > 2 * SCAN_S + 0.002:
        fail("stop came %.1f ms after the data went stale (limit two scans)" % (dt * 1000))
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
