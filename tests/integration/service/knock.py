"""A camera knocked while the robot tracks pipes, end to end: tdh-vision run
with the true model of the scenario's rig and tdh-simplc --program tripout
with its camera feed, on 127.0.0.1. At KNOCK_AT_S the soft PLC turns one
camera of the true rig (--knock-camera-at); the model no longer fits it.

run_knock() measures:
  - the set-point error against the true pipe crossing (the truth log) over
    the tracking before the knock and after it;
  - the time from the knock (the soft PLC's journal line) to the service's
    "model degraded" line (its journal), wall clock of one machine.

As a program it prints the table of knocks (0.3, 0.5, 1 and 2 deg about
each axis, on either camera):
    knock.py --table [--port P] [--out FILE.md]
and one run:
    knock.py --knock right:0,1,0 [--scenario S] [--duration S]"""
import argparse
import csv
import datetime
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import threading

from service_common import MAP, ROOT, TDH_REGS, fail, start_service, stop, wait_port, write_config
from closed_loop import TDH_SIMPLC, forward, simplc

TDH_CALIB = os.environ.get("TDH_CALIB", "")
KNOCK_AT_S = 4.0
STAMP = re.compile(r"^\[?(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3})\]?")


def stamp(line):
    m = STAMP.match(line)
    return datetime.datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S.%f").timestamp() if m else None


def first_line(path, needle):
    with open(path) as f:
        for line in f:
            if needle in line:
                return stamp(line), line.strip()
    return None, None


def sp_errors(truth, t_from, t_to):
    """Set-point error (m) of the scans the robot followed, t_from <= t < t_to."""
    errs = []
    with open(truth) as f:
        for row in csv.DictReader(f):
            t = float(row["t_s"])
            if not (t_from <= t < t_to):
                continue
            if (row.get("sp_valid") in ("1", "true") and row.get("followed") in ("1", "true")
                    and row.get("pipe_grab_x_m") not in ("", "nan", None)):
                x, y = forward(float(row["sp_theta1_rad"]), float(row["sp_d2_m"]), float(row["sp_theta3_rad"]))
                errs.append(math.hypot(x - float(row["pipe_grab_x_m"]), y - float(row["pipe_grab_y_m"])))
    return errs


def true_model(work, scenario):
    out = os.path.join(work, "synth")
    r = subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", out], capture_output=True, text=True,
                       timeout=120)
    if r.returncode != 0:
        fail(f"tdh-calib synth: exit {r.returncode}: {r.stderr}")
    model = os.path.join(work, "model.yaml")
    os.replace(os.path.join(out, "truth.yaml"), model)
    # The true rig with the arm's true sag, as an in-situ calibration
    # estimates it (thesis 6.1.5): the gripper marker is predicted where a
    # calibrated box predicts it, so the knock is all the offset there is.
    sag, d2_min, d2_max = scenario_sag(scenario)
    if sag > 0.0:
        with open(model, "a") as f:
            f.write(f"  arm_sag: {{reference_d2_m: {d2_max!r}, drop_per_m: {sag / (d2_max - d2_min)!r}}}\n")
    return model


def scenario_sag(scenario):
    """(sag_max_drop_m, d2 min, d2 max) of a scenario's robot (the default world's when absent)."""
    import yaml
    robot = ((yaml.safe_load(open(scenario)) or {}).get("world") or {}).get("robot") or {}
    d2 = (robot.get("limits") or {}).get("d2_m", [0.3, 1.4])
    return float(robot.get("sag_max_drop_m", 0.01)), float(d2[0]), float(d2[1])


HEALTH = ("marker_offset_left", "marker_offset_right", "pipe_diameter_error", "pipe_taper")


class HealthWatch(threading.Thread):
    """Polls the knock cues' figures (input registers 45-49) twice a second
    over Modbus, as a PLC would, and keeps each one's largest magnitude: how
    close an unknocked run came to a false flag."""

    def __init__(self, port):
        super().__init__(daemon=True)
        self.port, self.stop_event, self.worst, self.polls = port, threading.Event(), {n: 0.0 for n in HEALTH}, 0

    def run(self):
        while not self.stop_event.wait(0.5):
            out = subprocess.run([TDH_REGS, "read", *HEALTH, "--map", MAP, "--tcp", f"127.0.0.1:{self.port}", "--json"],
                                 capture_output=True, text=True, timeout=10)
            if out.returncode != 0:
                continue  # the box not serving yet, or gone: no figure
            values = json.loads(out.stdout)
            self.polls += 1
            for e in values if isinstance(values, list) else values.get("entries", []):
                v = e.get("value")
                if e.get("name") in self.worst and isinstance(v, (int, float)):
                    self.worst[e["name"]] = max(self.worst[e["name"]], abs(v))


def run_knock(port, knock=None, scenario=None, duration_s=12.0, policy="warn", work=None, watch=False):
    """knock: "right:0,1,0" (camera:TILT,PAN,ROLL deg) or None. Returns a dict."""
    scenario = scenario or os.path.join(ROOT, "config", "scenarios", "default.yaml")
    work = work or tempfile.mkdtemp(prefix=f"tdh-knock-{port}-")
    true_model(work, scenario)
    shm = f"/tdh_knock_{port}_{os.getpid()}"
    cfg = write_config(work, port, camera={"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}},
                       health={"on_degraded": policy}, logging={"level": os.environ.get("KNOCK_LOG", "info"), "repeat_interval_s": 0.2},
                       # KNOCK_IMAGE_LOG=1 keeps the frames around each fault in WORK/images (to see a false flag).
                       web={"image_log": {"enabled": os.environ.get("KNOCK_IMAGE_LOG") == "1",
                                          "dir": os.path.join(work, "images")}})
    vision_log = os.path.join(work, "vision.log")
    plc_log = os.path.join(work, "tripout.log")
    truth = os.path.join(work, "truth.csv")
    proc = start_service(cfg, vision_log)
    try:
        if not wait_port(port, 15.0):
            fail(f"tdh-vision run does not serve on {port}")
        watcher = HealthWatch(port) if watch else None
        if watcher:
            watcher.start()
        args = ["--scenario", scenario, "--program", "tripout", "--truth-log", truth, "--duration", str(duration_s)]
        if knock:
            side, angles = knock.split(":")
            args += ["--knock-camera-at", f"{KNOCK_AT_S}:{side}:{angles}"]
        rc = simplc(args, port, shm, plc_log, timeout=duration_s + 30)
        if watcher:
            watcher.stop_event.set()
            watcher.join()
    finally:
        stop(proc)
    rows = list(csv.DictReader(open(truth)))
    injected = [r for r in rows if "fault:knock" in r["events"]]
    t_knock = float(injected[0]["t_s"]) if injected else float(rows[0]["t_s"]) + KNOCK_AT_S
    t_end = float(rows[-1]["t_s"]) + 1.0
    t_knock_wall, _ = first_line(plc_log, "fault injection:")
    t_flag_wall, flag_line = first_line(vision_log, "model degraded")
    before = sp_errors(truth, float(rows[0]["t_s"]), t_knock)
    after = sp_errors(truth, t_knock + 0.5, t_end)
    mean = lambda v: sum(v) / len(v) if v else float("nan")  # noqa: E731
    return {
        "rc": rc,
        "work": work,
        "knocked": bool(injected),
        "flag_s": (t_flag_wall - t_knock_wall) if (t_flag_wall and t_knock_wall) else
                  (t_flag_wall and float("-inf")),
        "flag_line": flag_line,
        "err_before_mm": mean(before) * 1e3,
        "err_after_mm": mean(after) * 1e3,
        "followed_after": len(after),
        "racked": sum(r["events"].count("pipe_racked") for r in rows),
        "health_worst": dict(watcher.worst, polls=watcher.polls) if watch else None,
    }


def table(port, out=None, sizes=(0.3, 0.5, 1.0, 2.0), axes=("tilt", "pan", "roll")):
    lines = ["| camera | axis | knock (deg) | set-point error before (mm) | after (mm) | flagged after (s) |",
             "|---|---|---|---|---|---|"]
    for side in ("left", "right"):
        for axis, name in enumerate(("tilt", "pan", "roll")):
            if name not in axes:
                continue
            for size in sizes:
                a = [0.0, 0.0, 0.0]
                a[axis] = size
                r = run_knock(port, f"{side}:{a[0]:g},{a[1]:g},{a[2]:g}")
                flag = "not flagged" if r["flag_s"] is None else f"{r['flag_s']:.2f}"
                row = (f"| {side} | {name} | {size:g} | {r['err_before_mm']:.1f} | {r['err_after_mm']:.1f}"
                       f"{'' if r['followed_after'] else ' (no tracking)'} | {flag} |")
                print(row, flush=True)
                lines.append(row)
    if out:
        with open(out, "w") as f:
            f.write("\n".join(lines) + "\n")
    return lines


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=15480)
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--out")
    ap.add_argument("--axes", default="tilt,pan,roll", help="with --table: which turns, e.g. roll")
    ap.add_argument("--knock")
    ap.add_argument("--scenario")
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--policy", default="warn")
    ap.add_argument("--watch", action="store_true", help="poll the knock cues' registers and report their largest values")
    a = ap.parse_args()
    if not TDH_SIMPLC or not TDH_CALIB:
        fail("TDH_SIMPLC and TDH_CALIB must name the built tdh-simplc and tdh-calib")
    if a.table:
        table(a.port, a.out, axes=tuple(a.axes.split(",")))
    else:
        print(run_knock(a.port, a.knock, a.scenario, a.duration, a.policy, watch=a.watch))


if __name__ == "__main__":
    sys.exit(main())
