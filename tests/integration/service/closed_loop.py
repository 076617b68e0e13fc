"""The closed visual-servo loop end to end, as real processes on 127.0.0.1:
tdh-vision run (no model) + tdh-simplc (soft PLC, motion controller,
encoders, stereo camera feed). Runs the in-situ calibration over the
registers (tdh-simplc --program calibrate sends CALIB_START, sweeps, sends
CALIB_DONE, judges the accuracy figures and sends CALIB_ACCEPT), checks that
a model was installed, then trips out N pipes and prints the summary the
demo shows: calibration accuracy, grabs attempted / succeeded, grab-point
error against the simulator's truth, the service's latency and update rate.

Not yet registered with ctest (no _test suffix): it needs tdh-simplc to run
the camera feed. Usage:
  TDH_SOURCE_DIR=. TDH_VISION=... TDH_REGS=... TDH_SIMPLC=... \
    /usr/bin/python3 tests/integration/service/closed_loop.py [--scenario S] [--pipes 10] [--port 15430]
Exit status 0 when calibration succeeded and at least 90 % of the pipes were grabbed."""
import argparse
import csv
import math
import os
import re
import subprocess
import sys
import tempfile
import time

from service_common import ROOT, check, fail, read, start_service, status_bits, stop, wait_port, write_config

TDH_SIMPLC = os.environ.get("TDH_SIMPLC", "")


def forward(theta1, d2, theta3, a3=1.0):
    # thesis Table 2-1 (vision/kinematics.hpp)
    u = a3 * math.cos(theta3)
    v = d2 - a3 * math.sin(theta3)
    return (math.cos(theta1) * u - math.sin(theta1) * v, math.sin(theta1) * u + math.cos(theta1) * v)


def simplc(args, port, log_path, timeout):
    cmd = [TDH_SIMPLC, "--vision", f"tcp://127.0.0.1:{port}",
           "--register-map", os.path.join(ROOT, "config", "register_map.yaml")] + args
    with open(log_path, "w") as log:
        return subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, timeout=timeout).returncode


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default=os.path.join(ROOT, "config", "scenarios", "default.yaml"))
    ap.add_argument("--pipes", type=int, default=10)
    ap.add_argument("--port", type=int, default=15430)
    ap.add_argument("--out", default=tempfile.mkdtemp(prefix="tdh-closed-loop-"))
    a = ap.parse_args()
    if not TDH_SIMPLC:
        fail("TDH_SIMPLC is not set")
    os.makedirs(a.out, exist_ok=True)
    cfg = write_config(a.out, a.port, logging={"level": "info", "repeat_interval_s": 10.0})
    vision_log = os.path.join(a.out, "vision.log")
    proc = start_service(cfg, vision_log)
    t_start = time.time()
    try:
        if not wait_port(a.port):
            fail("tdh-vision run does not serve on %d" % a.port)
        check(not status_bits(a.port)["calibrated"], "starts with no model")

        rc = simplc(["--scenario", a.scenario, "--program", "calibrate"], a.port, os.path.join(a.out, "calibrate.log"),
                    timeout=150)
        check(rc == 0, f"in-situ calibration over the registers accepted (tdh-simplc exit {rc})")
        check(os.path.exists(os.path.join(a.out, "model.yaml")), "model installed at model.yaml")
        acc = read(a.port, "accuracy_points", "accuracy_mae", "accuracy_max", "accuracy_rms")
        check(status_bits(a.port)["calibrated"], "calibrated after ACCEPT")

        truth = os.path.join(a.out, "truth.csv")
        t_trip = time.time()
        rc = simplc(["--scenario", a.scenario, "--program", "tripout", "--pipes", str(a.pipes), "--truth-log", truth],
                    a.port, os.path.join(a.out, "tripout.log"), timeout=150)
        trip_s = time.time() - t_trip
    finally:
        stop(proc)

    # Grab-point error: the vision's set-points (FK) against the true pipe
    # crossing, on the scans where the PLC was following valid set-points.
    errs, events = [], []
    with open(truth) as f:
        for row in csv.DictReader(f):
            if row.get("events"):
                events += row["events"].split(";")
            if row.get("sp_valid") in ("1", "true") and row.get("pipe_grab_x_m") not in ("", "nan", None):
                x, y = forward(float(row["sp_theta1_rad"]), float(row["sp_d2_m"]), float(row["sp_theta3_rad"]))
                errs.append(math.hypot(x - float(row["pipe_grab_x_m"]), y - float(row["pipe_grab_y_m"])))
    attempts = sum(1 for e in events if "grab" in e and "attempt" in e) or sum(1 for e in events if e.startswith("grab"))
    racked = sum(1 for e in events if "racked" in e)
    with open(vision_log) as f:
        stats = [l for l in f if "stats:" in l]

    print()
    print("| calibration (held-out) | points | mean mm | max mm | rms mm |")
    print("|---|---|---|---|---|")
    v = {k: acc[k]["value"] for k in acc}
    print(f"| refined | {v['accuracy_points']:.0f} | {v['accuracy_mae']*1e3:.2f} | {v['accuracy_max']*1e3:.2f} | "
          f"{v['accuracy_rms']*1e3:.2f} |")
    print(f"grabs: attempted {attempts}, pipes racked {racked} of {a.pipes} (tripout {trip_s:.1f} s)")
    if errs:
        print(f"grab-point error vs truth: mean {sum(errs)/len(errs)*1e3:.1f} mm, max {max(errs)*1e3:.1f} mm "
              f"over {len(errs)} scans")
    for l in stats[-3:]:
        print("service", l.strip().split("stats: ", 1)[1])
    print(f"total {time.time() - t_start:.1f} s; logs in {a.out}")
    check(rc == 0 and racked >= math.ceil(0.9 * a.pipes), f"at least 90 % of {a.pipes} pipes grabbed (tripout exit {rc})")


if __name__ == "__main__":
    main()
