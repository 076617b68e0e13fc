"""A dead camera or a hung PLC task stops the robot (issue 7), end to end:
tdh-vision run with the true model and tdh-simplc --program tripout with its
camera feed, as real processes on 127.0.0.1. While the robot follows the
pipe, the soft PLC injects the fault:
  camera     --stop-camera-at S: the camera feed stops (the service's camera
             timeout drops camera-ok and results-valid);
  camera_left, camera_right
             --stop-camera-at S:left|right: one camera's image is black and
             flagged invalid while the other goes on (the service names that
             camera: camera_*_ok, fault code 1 or 2);
  heartbeat  --freeze-heartbeat-at: the PLC heartbeat stops changing (the
             service drops plc-link-ok and results-valid).
From the soft PLC's truth log: the robot was moving when the fault came, a
controlled stop followed within the service's timeout plus a few scans, the
joints came to rest, and the robot never moved on vision again.
The fault's instant is the scan the soft PLC logged it in (its truth log's
"fault:..." event), not a time computed from the start.
    fault_stop_test.py camera|camera_left|camera_right|heartbeat PORT"""
import csv
import os
import subprocess
import sys
import tempfile

from service_common import ROOT, check, fail, start_service, stop, wait_port, write_config
from closed_loop import simplc, tail

TDH_CALIB = os.environ.get("TDH_CALIB", "")


def main():
    fault, port = sys.argv[1], int(sys.argv[2])
    option = {"camera": "--stop-camera-at", "camera_left": "--stop-camera-at", "camera_right": "--stop-camera-at",
              "heartbeat": "--freeze-heartbeat-at"}.get(fault)
    if not option:
        fail("usage: fault_stop_test.py camera|camera_left|camera_right|heartbeat PORT")
    side = fault.split("_")[1] if fault.startswith("camera_") else None
    work = tempfile.mkdtemp(prefix=f"tdh-fault-{fault}-")
    scenario = os.path.join(ROOT, "config", "scenarios", "default.yaml")
    r = subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode})")
    os.replace(os.path.join(work, "synth", "truth.yaml"), os.path.join(work, "model.yaml"))
    shm = f"/tdh_fault_{port}_{os.getpid()}"
    cfg = write_config(work, port, camera={"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}})
    import yaml
    with open(cfg) as f:
        doc = yaml.safe_load(f)
    # A commissioning value shorter than the default 1 s, so that the stop
    # comes while the robot still approaches its first pipe.
    doc["plc_contract"]["handshake"]["plc_heartbeat_timeout_s"] = 0.3
    with open(cfg, "w") as f:
        yaml.safe_dump(doc, f)
    camera_timeout_s = float(doc["health"]["camera_timeout_s"])
    hb_timeout_s = float(doc["plc_contract"]["handshake"]["plc_heartbeat_timeout_s"])
    vision_log = os.path.join(work, "vision.log")
    proc = start_service(cfg, vision_log)
    truth = os.path.join(work, "truth.csv")
    fault_at_s = 1.2  # after start: the robot turns to the first pipe and approaches it
    try:
        if not wait_port(port, 15.0):
            fail(f"tdh-vision run does not serve on {port}")
        rc = simplc(["--scenario", scenario, "--program", "tripout", "--truth-log", truth, "--duration", "5",
                     option, f"{fault_at_s}:{side}" if side else str(fault_at_s)], port, shm,
                    os.path.join(work, "tripout.log"), timeout=30)
    finally:
        stop(proc)
    log = os.path.join(work, "tripout.log")
    check(rc in (0, 1), f"tdh-simplc ran to its duration or gave up on the link (exit {rc})")

    rows = list(csv.DictReader(open(truth)))
    injected = [r for r in rows if "fault:" in r["events"]]
    check(len(injected) == 1, f"the soft PLC logged the injected fault once ({len(injected)} rows)")
    t_fault = float(injected[0]["t_s"])
    print(f"fault injected {t_fault - float(rows[0]['t_s']):.2f} s after the truth log's first scan: "
          f"{injected[0]['events']}")
    before = [r for r in rows if t_fault - 0.3 <= float(r["t_s"]) < t_fault]
    after = [r for r in rows if float(r["t_s"]) >= t_fault]
    moving = sum(1 for r in before if r["followed"] in ("1", "true") and float(r["joint_speed"]) > 1e-3)
    if moving == 0:
        print(tail(log, 25))
    check(moving > 0, f"the robot was following the pipe when the fault came ({moving} moving scans in 0.3 s)")
    stop_rows = [r for r in after if "safety_stop" in r["events"]]
    check(bool(stop_rows), "a controlled stop followed the fault: " +
          (stop_rows[0]["events"] if stop_rows else "none"))
    delay = float(stop_rows[0]["t_s"]) - t_fault
    # One camera flagged invalid is seen on the next pair (33 ms); the feed
    # stopping on the camera timeout; the heartbeat on its timeout.
    timeout_s = hb_timeout_s if fault == "heartbeat" else camera_timeout_s
    limit = timeout_s + 0.15
    print(f"stop commanded {delay * 1e3:.0f} ms after the fault (service timeout {timeout_s * 1e3:.0f} ms)")
    check(delay <= limit, f"the stop came within the service's timeout plus 150 ms ({delay:.3f} <= {limit:.3f} s)")
    t_stop = float(stop_rows[0]["t_s"])
    rest = [r for r in after if float(r["t_s"]) >= t_stop + 1.0]
    check(bool(rest) and all(float(r["joint_speed"]) < 1e-6 for r in rest),
          "the joints are at rest from 1 s after the stop to the end")
    later_follow = [r for r in after if float(r["t_s"]) > t_stop and r["followed"] in ("1", "true")]
    check(not later_follow, "the robot never moved on vision again after the fault")
    if side:
        with open(vision_log) as f:
            text = f.read()
        other = "right" if side == "left" else "left"
        check(f"camera ok: {other} only" in text, f"the service's journal says only the {other} camera is ok")
        code = 1 if side == "left" else 2
        check(f"fault: {code}\n" in text, f"the service's journal has fault code {code} (CAMERA_{side.upper()}_LOST)")


if __name__ == "__main__":
    main()
