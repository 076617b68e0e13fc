"""`tdh-regs check`, the commissioning checklist, against the real loop:
tdh-vision run with the true model and tdh-simplc --program tripout with its
camera feed, as real processes on 127.0.0.1.
  camera     the loop running: every item passes, exit 0; then the soft PLC
             stops the camera feed (--stop-camera-at): the cameras line
             fails, the PLC heartbeat and encoder lines still pass, exit 1;
             The true model comes from a file, without accuracy test
             figures: the calibrated line warns, in those words;
  heartbeat  the soft PLC's heartbeat frozen (--freeze-heartbeat-at): the
             plc heartbeat line fails naming the stuck value, the vision
             heartbeat, cameras and encoder lines still pass, exit 1. The
             box runs a refined model that tdh-calib solved from the
             simulator's sweep with a held-out accuracy test: the calibrated
             line is ok with that test's figures, exactly as the model file
             gives them at the registers' 0.01 mm.
    regs_check_test.py camera|heartbeat PORT"""
import math
import os
import subprocess
import sys
import tempfile
import time

import yaml

from service_common import MAP, ROOT, TDH_REGS, check, fail, start_service, status_bits, stop, wait_port, write_config
from closed_loop import TDH_SIMPLC, tail

TDH_CALIB = os.environ.get("TDH_CALIB", "")


def run_check(port, duration=2.0):
    r = subprocess.run([TDH_REGS, "check", "--map", MAP, "--tcp", f"127.0.0.1:{port}", "--duration", str(duration)],
                       capture_output=True, text=True, timeout=30)
    print(r.stdout, end="")
    lines = {}
    for line in r.stdout.splitlines()[1:-1]:
        verdict, rest = line.split(None, 1)
        name = rest[:17].strip()
        lines[name] = (verdict, rest[17:].strip())
    return r.returncode, lines


def solve_model_with_accuracy(synth, model):
    """A refined model from the simulator's calibration sweep with its
    accuracy test on the held-out samples, as `tdh-calib solve` writes it;
    returns the calibrated line check must print for it: the figures of the
    model file through the registers' 0.01 mm steps (rms from mean and std)."""
    r = subprocess.run([TDH_CALIB, "solve", "--samples", os.path.join(synth, "calib.csv"), "--holdout",
                        os.path.join(synth, "holdout.csv"), "--method", "refined", "--out", model],
                       capture_output=True, text=True, timeout=60)
    print(r.stdout, r.stderr, end="")
    check(r.returncode == 0, f"tdh-calib solve wrote a refined model with accuracy figures (exit {r.returncode})")
    with open(model) as f:
        fig = yaml.safe_load(f)["figures"]
    check(fig["holdout_samples"] > 0, f"the model file has accuracy test figures: {fig}")

    def mm(m):
        return "%.2f" % (round(m / 1e-5) / 100.0)
    rms = math.hypot(fig["mae_ed_m"], fig["std_ed_m"])
    return (f"active model; accuracy test on {fig['holdout_samples']} held-out points: mean {mm(fig['mae_ed_m'])} mm, "
            f"max {mm(fig['max_ed_m'])} mm, rms {mm(rms)} mm")


def main():
    mode, port = sys.argv[1], int(sys.argv[2])
    fault_at_s = {"camera": 10.0, "heartbeat": 4.0}.get(mode)
    if fault_at_s is None:
        fail("usage: regs_check_test.py camera|heartbeat PORT")
    work = tempfile.mkdtemp(prefix=f"tdh-check-{mode}-")
    scenario = os.path.join(ROOT, "config", "scenarios", "default.yaml")
    r = subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode})")
    model = os.path.join(work, "model.yaml")
    calibrated_line = ("warn", "an active model, but no accuracy test figures (a model installed without the "
                               "in-situ test)")
    if mode == "camera":
        os.replace(os.path.join(work, "synth", "truth.yaml"), model)
    else:
        calibrated_line = ("ok", solve_model_with_accuracy(os.path.join(work, "synth"), model))
    shm = f"/tdh_check_{port}_{os.getpid()}"
    cfg = write_config(work, port, camera={"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}})
    with open(cfg) as f:
        doc = yaml.safe_load(f)
    hb_timeout_s = float(doc["plc_contract"]["handshake"]["plc_heartbeat_timeout_s"])
    proc = start_service(cfg, os.path.join(work, "vision.log"))
    plc = None
    plc_log = os.path.join(work, "tripout.log")
    try:
        if not wait_port(port, 15.0):
            fail(f"tdh-vision run does not serve on {port}")
        option = "--stop-camera-at" if mode == "camera" else "--freeze-heartbeat-at"
        cmd = [TDH_SIMPLC, "--vision", f"tcp://127.0.0.1:{port}", "--camera-shm", shm, "--register-map", MAP,
               "--scenario", scenario, "--program", "tripout", "--duration", str(fault_at_s + 6.0),
               option, str(fault_at_s)]
        with open(plc_log, "w") as log:
            plc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        t_plc = time.time()

        if mode == "camera":
            # Healthy: results flowing, then the whole checklist before the fault.
            deadline = t_plc + 6.0
            while time.time() < deadline and not status_bits(port)["results_valid"]:
                time.sleep(0.2)
            if not status_bits(port)["results_valid"]:
                print(tail(plc_log))
                fail("no valid results within 6 s of the soft PLC's start")
            rc, lines = run_check(port)
            check(time.time() - t_plc < fault_at_s, "the healthy check ended before the fault")
            check(rc == 0, f"healthy loop: tdh-regs check exits 0 (got {rc})")
            check(len(lines) == 9, f"one line per item: {sorted(lines)}")
            for name, (verdict, text) in lines.items():
                # The true model comes from a file, not from the in-situ test,
                # so it has no accuracy figures to show: a warning, not a fail.
                # The renderer shares two loaded cores with everything else: a
                # late frame pair drops camera-ok (80 ms timeout) and the
                # results for a read or two, which the check reports as a
                # warning and which passes; never a fail.
                allowed = ("ok", "warn") if name in ("calibrated", "results", "cameras") else ("ok",)
                check(verdict in allowed, f"healthy loop: {name}: {verdict} ({text})")
            check(lines["calibrated"] == calibrated_line, f"the calibrated line: {lines['calibrated']}")
            check("steps/s" in lines["plc heartbeat"][1], "the PLC heartbeat's rate is given")
            check("samples/s" in lines["encoder"][1], "the encoder sample rate is given")
            time.sleep(max(0.0, t_plc + fault_at_s + 1.0 - time.time()))
            rc, lines = run_check(port)
            check(rc == 1, f"camera feed stopped: tdh-regs check exits 1 (got {rc})")
            check(lines["cameras"][0] == "fail" and "both cameras lost" in lines["cameras"][1]
                  and "CAMERAS_LOST" in lines["cameras"][1], "the cameras line fails: " + lines["cameras"][1])
            for name in ("reachable", "map version", "plc heartbeat", "vision heartbeat", "encoder"):
                check(lines[name][0] == "ok", f"camera stopped: {name} still ok ({lines[name][1]})")
        else:
            time.sleep(max(0.0, t_plc + fault_at_s + hb_timeout_s + 0.5 - time.time()))
            rc, lines = run_check(port)
            check(rc == 1, f"heartbeat frozen: tdh-regs check exits 1 (got {rc})")
            verdict, text = lines["plc heartbeat"]
            check(verdict == "fail" and "not changing" in text and "plc_link_ok clear" in text
                  and "PLC_LINK_LOST" in text, "the plc heartbeat line fails: " + text)
            for name in ("reachable", "map version", "vision heartbeat", "cameras", "encoder"):
                check(lines[name][0] == "ok", f"heartbeat frozen: {name} still ok ({lines[name][1]})")
            check(lines["calibrated"] == calibrated_line,
                  f"the calibrated line is {calibrated_line}, got {lines['calibrated']}")
            check(lines["results"][0] == "fail", "no valid results without the PLC link: " + lines["results"][1])
    finally:
        if plc:
            stop(plc)
        stop(proc)


if __name__ == "__main__":
    main()
