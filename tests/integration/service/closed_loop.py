"""The closed visual-servo loop end to end, as real processes on 127.0.0.1:
tdh-vision run + tdh-simplc (soft PLC, motion controller, encoders, and the
stereo camera feed it renders into a private shared-memory ring).

Two ways in:
  --model FILE   start the service with this model (e.g. the true rig that
                 `tdh-calib synth` writes as truth.yaml) and only trip out;
  (no --model)   start with no model and run the in-situ calibration over the
                 registers first (tdh-simplc --program calibrate: CALIB_START,
                 sweep, CALIB_DONE, accept by its thresholds), then trip out.

Prints the summary the demo shows: calibration accuracy, grabs attempted /
succeeded, grab-point error against the simulator's truth, the service's
latency and update rate. Usage:
  TDH_SOURCE_DIR=. TDH_VISION=... TDH_REGS=... TDH_SIMPLC=... \\
    /usr/bin/python3 tests/integration/service/closed_loop.py [--model F] [--scenario S] [--pipes 10] [--port 15430]
Exit status 0 when (calibration succeeded and) at least --min-grabs pipes were racked.

The PLC's fieldbus (tests/integration/fieldbus_loop): --plc-vision URL is
tdh-simplc's --vision (default Modbus TCP on --port), --service-set
KEY.PATH=VALUE edits the service's vision.yaml (e.g. modbus_rtu.enabled=true,
can.iface=vcan0; VALUE is YAML), --scenario-set KEY.PATH=VALUE a copy of the
scenario, --fps the camera rate. Modbus TCP on --port stays on for the test's
own status reads."""
import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

from service_common import ROOT, check, fail, read, start_service, status_bits, stop, wait_port, write_config
from itest_common import forward  # noqa: E402 (service_common puts tests/integration on the path)

TDH_CALIB = os.environ.get("TDH_CALIB", "")

TDH_SIMPLC = os.environ.get("TDH_SIMPLC", "")


def simplc(args, port, shm, log_path, timeout, vision_url=None, fps=None):
    """shm None: the soft PLC serves its cameras as GigE Vision devices (--camera gige)."""
    cameras = ["--camera-shm", shm] if shm else ["--camera", "gige"]
    cmd = [TDH_SIMPLC, "--vision", vision_url or f"tcp://127.0.0.1:{port}"] + cameras + [
           "--register-map", os.path.join(ROOT, "config", "register_map.yaml")] + args
    if fps:
        cmd += ["--fps", str(fps)]
    with open(log_path, "w") as log:
        try:
            return subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, timeout=timeout).returncode
        except subprocess.TimeoutExpired:
            return "timeout"


def set_keys(path, assignments):
    """Edits a YAML file in place: each "dotted.key.path=VALUE" (VALUE parsed as YAML)."""
    import yaml
    with open(path) as f:
        doc = yaml.safe_load(f)
    for kv in assignments:
        key, value = kv.split("=", 1)
        *parents, last = key.split(".")
        node = doc
        for k in parents:
            node = node.setdefault(k, {})
        node[last] = yaml.safe_load(value)
    with open(path, "w") as f:
        yaml.safe_dump(doc, f)


def tail(path, n=15):
    with open(path) as f:
        return "".join(f.readlines()[-n:])


def summarise_truth(truth):
    """Grab events and the set-point error against the true pipe crossing."""
    sp_errs, misses, events = [], [], []
    with open(truth) as f:
        for row in csv.DictReader(f):
            if row.get("events"):
                events += row["events"].split(";")
            if (row.get("sp_valid") in ("1", "true") and row.get("followed") in ("1", "true")
                    and row.get("pipe_grab_x_m") not in ("", "nan", None)):
                x, y = forward(float(row["sp_theta1_rad"]), float(row["sp_d2_m"]), float(row["sp_theta3_rad"]))
                sp_errs.append(math.hypot(x - float(row["pipe_grab_x_m"]), y - float(row["pipe_grab_y_m"])))
    for e in events:
        # grab_ok:ID:MISS_M / grab_missed:ID:MISS_M, the true gripper-to-pipe miss at the grab
        if e.startswith("grab_ok:") or e.startswith("grab_missed:"):
            misses.append((e.startswith("grab_ok:"), float(e.split(":")[2])))
    return {
        "attempts": sum(1 for e in events if e == "grab_attempt"),
        "caught": sum(1 for ok, _ in misses if ok),
        "racked": sum(1 for e in events if e == "pipe_racked"),
        "safety_stops": sum(1 for e in events if e.startswith("safety_stop")),
        "misses_m": [m for _, m in misses],
        "sp_errs_m": sp_errs,
    }


def validate_against_truth(model, scenario, out):
    """The model on the scenario's validation areas (one LED moved over R1-R3
    while the torso turns; tdh-calib synth, the same true rig as the
    simulator), next to the true rig triangulating the same pixels: the floor
    for that pixel noise. {area: (model figures, true rig figures)}."""
    data = os.path.join(out, "validation")
    subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", data], check=True, stdout=subprocess.DEVNULL)
    result = {}
    for name in sorted(os.listdir(data)):
        if not (name.startswith("val_") and name.endswith(".csv")):
            continue
        figures = []
        for m in (model, os.path.join(data, "truth.yaml")):
            p = subprocess.run([TDH_CALIB, "eval", "--model", m, "--samples", os.path.join(data, name), "--json"],
                               check=True, capture_output=True, text=True)
            figures.append(json.loads(p.stdout))
        result[name[4:-4]] = tuple(figures)
    return result


def check_error_map(web_port, acc, out):
    """The operator page's error map of the calibration just accepted: every
    held-out point of the accuracy test at its place, the kept ones' mean
    equal to the accuracy registers' mean; in a real browser, one circle per
    point (when chromium is installed)."""
    import urllib.request
    with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/api/calibration", timeout=10) as r:
        cal = json.load(r)
    m = cal.get("error_map")
    check(m is not None and m.get("points"), "/api/calibration: the error map of the calibration (got %s)" %
          json.dumps({k: (v if k != "error_map" or not v else {kk: vv for kk, vv in v.items() if kk != "points"})
                      for k, v in cal.items()})[:600])
    kept = [p for p in m["points"] if not p[7]]
    mean_mm = sum(p[3] for p in kept) / 10.0 / max(1, len(kept))
    check(len(kept) == round(acc["accuracy_points"]["value"]) and
          abs(mean_mm - acc["accuracy_mae"]["value"] * 1e3) < 0.02,
          f"error map: {len(kept)} kept held-out points, mean {mean_mm:.3f} mm (registers: "
          f"{acc['accuracy_points']['value']:.0f} points, {acc['accuracy_mae']['value'] * 1e3:.3f} mm)")
    xs, ys = [p[0] / 1e3 for p in m["points"]], [p[1] / 1e3 for p in m["points"]]
    check(-0.8 < min(xs) < max(xs) < 0.8 and 1.0 < min(ys) < max(ys) < 2.6,
          f"error map: the points lie in the calibration sector (x0 {min(xs):.2f}..{max(xs):.2f} m, "
          f"y0 {min(ys):.2f}..{max(ys):.2f} m)")
    if not shutil.which("chromium"):
        return
    from headless_browser import Browser
    b = Browser(f"http://127.0.0.1:{web_port}/", log_path=os.path.join(out, "chromium.log"))
    try:
        n = b.wait_for(f"document.querySelectorAll('#calib-map circle').length === {len(m['points'])} && "
                       "document.querySelectorAll('#calib-map circle').length", 30)
        check(n == len(m["points"]), f"the page draws the error map: {n} circles, one per held-out point")
        shot = os.path.join(out, "web_calibration.png")
        b.screenshot(shot)
        print("screenshot:", shot)
    finally:
        b.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default=os.path.join(ROOT, "config", "scenarios", "default.yaml"))
    ap.add_argument("--model", help="start with this model and skip the calibration")
    ap.add_argument("--pipes", type=int, default=10)
    ap.add_argument("--min-grabs", type=int, default=9)
    ap.add_argument("--port", type=int, default=15430)
    ap.add_argument("--calib-timeout", type=float, default=150)
    ap.add_argument("--tripout-timeout", type=float, default=150)
    ap.add_argument("--calib-row-speed", type=float, default=None,
                    help="run the calibration sweep at this plc.calibration.row_speed_fraction (a scenario copy)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--max-oracle-ratio", type=float, default=None,
                    help="after the in-situ calibration, check the installed model on the default world's validation "
                         "areas (tdh-calib synth, true positions): mean error at most this times the true rig's")
    ap.add_argument("--plc-vision", default=None, help="tdh-simplc's --vision URL (default tcp://127.0.0.1:PORT)")
    ap.add_argument("--service-set", action="append", default=[], metavar="KEY.PATH=VALUE",
                    help="override a key of the service's vision.yaml (VALUE parsed as YAML); repeatable")
    ap.add_argument("--scenario-set", action="append", default=[], metavar="KEY.PATH=VALUE",
                    help="override a key of the scenario (a copy; VALUE parsed as YAML); repeatable")
    ap.add_argument("--fps", type=float, default=None, help="camera frame rate (default: the scenario's)")
    ap.add_argument("--camera", choices=["shm", "gige"], default="shm",
                    help="the cameras: the soft PLC's shared-memory ring, or its two GigE Vision cameras on "
                         "127.0.0.1 and 127.0.0.2 through Aravis (run inside a network namespace holding both)")
    ap.add_argument("--start-timeout", type=float, default=15.0, help="seconds for the service to serve on --port")
    a = ap.parse_args()
    if not TDH_SIMPLC:
        fail("TDH_SIMPLC is not set")
    out = a.out or tempfile.mkdtemp(prefix="tdh-closed-loop-")
    os.makedirs(out, exist_ok=True)
    if a.scenario_set:
        shutil.copyfile(a.scenario, os.path.join(out, "scenario.yaml"))
        a.scenario = os.path.join(out, "scenario.yaml")
        set_keys(a.scenario, a.scenario_set)
    calib_scenario = a.scenario
    if a.calib_row_speed is not None:
        import yaml
        with open(a.scenario) as f:
            sc = yaml.safe_load(f)
        sc["plc"]["calibration"]["row_speed_fraction"] = a.calib_row_speed
        calib_scenario = os.path.join(out, "calibration_scenario.yaml")
        with open(calib_scenario, "w") as f:
            yaml.safe_dump(sc, f)
    shm = f"/tdh_closed_loop_{a.port}_{os.getpid()}" if a.camera == "shm" else None
    if a.model:
        shutil.copyfile(a.model, os.path.join(out, "model.yaml"))
    if shm:
        camera = {"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}}
    else:
        # The soft PLC's cameras come and go with each of its runs: the
        # driver reopens them by itself.
        camera = {"source": "gige", "reopen_interval_s": 0.5,
                  "gige": {"left": {"address": "127.0.0.1", "serial": "TDHSIM-L"},
                           "right": {"address": "127.0.0.2", "serial": "TDHSIM-R"},
                           "trigger": "software", "trigger_rate_hz": a.fps or 30.0,
                           "max_skew_ms": 10.0, "lost_after_s": 1.0}}
    cfg = write_config(out, a.port, logging={"level": "info", "repeat_interval_s": 10.0}, camera=camera)
    if a.service_set:
        set_keys(cfg, a.service_set)
    vision_log = os.path.join(out, "vision.log")
    proc = start_service(cfg, vision_log)
    t_start = time.time()
    acc = None
    validation = None
    try:
        if not wait_port(a.port, a.start_timeout):
            fail("tdh-vision run does not serve on %d" % a.port)
        if a.camera == "gige":
            # The service's first values follow its first try at the cameras
            # (a GVCP probe of each, before the soft PLC serves them).
            deadline = time.time() + 10.0
            while not status_bits(a.port)["online"] and time.time() < deadline:
                time.sleep(0.1)
        if a.model:
            check(status_bits(a.port)["calibrated"], "starts calibrated with the given model")
        else:
            check(not status_bits(a.port)["calibrated"], "starts with no model")
            t_cal = time.time()
            rc = simplc(["--scenario", calib_scenario, "--program", "calibrate", "--truth-log",
                         os.path.join(out, "calibration_truth.csv")], a.port, shm,
                        os.path.join(out, "calibrate.log"), timeout=a.calib_timeout, vision_url=a.plc_vision,
                        fps=a.fps)
            if rc != 0:
                print(tail(os.path.join(out, "calibrate.log")))
                print(tail(vision_log))
            check(rc == 0, f"in-situ calibration over the registers accepted (tdh-simplc exit {rc}, "
                           f"{time.time() - t_cal:.1f} s)")
            check(os.path.exists(os.path.join(out, "model.yaml")), "model installed at model.yaml")
            check(status_bits(a.port)["calibrated"], "calibrated after ACCEPT")
            import yaml
            with open(os.path.join(out, "model.yaml")) as f:
                choice = yaml.safe_load(f).get("choice", {})
            cm = read(a.port, "camera_model", "arm_model")
            # The default world's arm sags linearly in the retraction: the
            # evidence must choose the physical model (with its arm term).
            default_world = os.path.basename(a.scenario) == "default.yaml" and not a.scenario_set
            check(not default_world or
                  (str(choice.get("candidate", "")).startswith("refined") and cm["camera_model"]["value"] == 3),
                  f"the box proposed {choice.get('candidate')} ({choice.get('reason')}); camera_model "
                  f"{cm['camera_model']['value']:.0f}, arm_model {cm['arm_model']['value']:.0f}")
        acc = read(a.port, "accuracy_points", "accuracy_mae", "accuracy_max", "accuracy_rms")
        if not a.model:
            check_error_map(a.port + 1000, acc, out)
        if not a.model and a.max_oracle_ratio:
            validation = validate_against_truth(os.path.join(out, "model.yaml"), a.scenario, out)

        truth = os.path.join(out, "truth.csv")
        t_trip = time.time()
        rc = simplc(["--scenario", a.scenario, "--program", "tripout", "--pipes", str(a.pipes), "--truth-log", truth],
                    a.port, shm, os.path.join(out, "tripout.log"), timeout=a.tripout_timeout,
                    vision_url=a.plc_vision, fps=a.fps)
        trip_s = time.time() - t_trip
    finally:
        stop(proc)

    s = summarise_truth(truth)
    with open(vision_log) as f:
        stats = [l for l in f if "stats:" in l]
    summary = [l for l in open(os.path.join(out, "tripout.log")) if l.startswith(("summary:", "camera:", "gige cameras:"))]

    print()
    v = {k: acc[k].get("value") for k in acc} if acc else {}
    if v and v.get("accuracy_points"):
        print("| calibration (held-out) | points | mean mm | max mm | rms mm |")
        print("|---|---|---|---|---|")
        print(f"| {'refined (in situ)' if not a.model else 'given model'} | {v['accuracy_points']:.0f} | "
              f"{v['accuracy_mae']*1e3:.2f} | {v['accuracy_max']*1e3:.2f} | {v['accuracy_rms']*1e3:.2f} |")
    if validation:
        print()
        print("| validation (true positions) | in-situ model mean mm | true rig mean mm | ratio | in-situ max mm |")
        print("|---|---|---|---|---|")
        for area, (m, o) in validation.items():
            print(f"| {area} | {m['mae_ed_m']*1e3:.2f} | {o['mae_ed_m']*1e3:.2f} | {m['mae_ed_m']/o['mae_ed_m']:.3f} | "
                  f"{m['max_ed_m']*1e3:.2f} |")
        print()
    print(f"grabs: attempted {s['attempts']}, caught {s['caught']}, pipes racked {s['racked']} of {a.pipes}; "
          f"safety stops {s['safety_stops']} (tripout {trip_s:.1f} s, tdh-simplc exit {rc})")
    if s["misses_m"]:
        m = s["misses_m"]
        print(f"grab-point error vs truth at the grab: mean {sum(m)/len(m)*1e3:.1f} mm, max {max(m)*1e3:.1f} mm "
              f"over {len(m)} grabs")
    if s["sp_errs_m"]:
        e = s["sp_errs_m"]
        print(f"set-point error vs the true pipe crossing while following: mean {sum(e)/len(e)*1e3:.1f} mm, "
              f"max {max(e)*1e3:.1f} mm over {len(e)} scans")
    for l in stats[-3:]:
        print("service", l.strip().split("stats: ", 1)[1])
    for l in summary:
        print("tdh-simplc", l.strip())
    print(f"total {time.time() - t_start:.1f} s; logs in {out}")
    if validation:
        for area, (m, o) in validation.items():
            check(m["mae_ed_m"] <= a.max_oracle_ratio * o["mae_ed_m"],
                  f"in-situ model on {area}: mean {m['mae_ed_m']*1e3:.2f} mm within {a.max_oracle_ratio:.2f} x "
                  f"the true rig's {o['mae_ed_m']*1e3:.2f} mm")
    check(s["racked"] >= a.min_grabs, f"at least {a.min_grabs} of {a.pipes} pipes racked (got {s['racked']})")
    # Nothing was knocked: the knock monitors must not cry wolf.
    with open(vision_log) as f:
        degraded = [l.strip() for l in f if "model degraded" in l]
    check(not degraded, "no false 'model degraded' with an unmoved rig" + (f": {degraded[0]}" if degraded else ""))


if __name__ == "__main__":
    main()
