"""The job's pipe size over the contract, end to end (issue 14): tdh-vision
run with the true model (detect.pipe.diameter_m 73.0 mm) and tdh-simplc
--program tripout in the field scenario whose stands are 88.9 mm tubing, as
real processes on 127.0.0.1.
  1. Before the PLC writes a size: no result on any frame (a pipe of another
     size is no pipe), pipe_diameter_active echoes 73.0 mm, and the image
     quality registers say why: pipe_diameter_measured near 88.9 mm, the
     band-to-deck contrast, both cameras' exposure state.
  2. A second Modbus client (pymodbus, a real peer) writes 0.2 m and 0.04 m
     to pipe_diameter: exception 03 each time, nothing changes.
  3. The soft PLC writes 0.0889 m (--pipe-diameter-at): the box builds its
     detector for it, pipe_diameter_active echoes 88.9 mm within 2 s, results
     come and the robot racks pipes.
    pipe_size_test.py PORT"""
import csv
import os
import subprocess
import sys
import tempfile
import threading
import time

from pymodbus.client import ModbusTcpClient

from service_common import ROOT, check, fail, read, start_service, stop, wait_port, write_config
from closed_loop import simplc, tail

TDH_CALIB = os.environ.get("TDH_CALIB", "")
NAMES = ("status", "pipe_diameter_active", "pipe_diameter_measured", "band_contrast", "exposure_left",
         "exposure_right", "result_counter")


def poll(port, samples, done):
    t0 = time.monotonic()
    while not done.is_set():
        try:
            r = read(port, *NAMES)
        except SystemExit:
            break  # the service went away: the main thread reports it
        samples.append((time.monotonic() - t0, r))
        time.sleep(0.2)


def value(r, name):
    e = r[name]
    return e["value"] if e["valid"] else None


def main():
    port = int(sys.argv[1]) if len(sys.argv) > 1 else 15458
    work = tempfile.mkdtemp(prefix="tdh-pipe-size-")
    scenario = os.path.join(ROOT, "config", "scenarios", "field", "wrong_size.yaml")
    r = subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode}) {r.stderr[-300:]}")
    os.replace(os.path.join(work, "synth", "truth.yaml"), os.path.join(work, "model.yaml"))
    shm = f"/tdh_pipe_size_{port}_{os.getpid()}"
    cfg = write_config(work, port, camera={"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}})
    vision_log = os.path.join(work, "vision.log")
    plc_log = os.path.join(work, "tripout.log")
    truth = os.path.join(work, "truth.csv")
    switch_at_s = 6.0
    proc = start_service(cfg, vision_log)
    samples, done = [], threading.Event()
    refusals = []
    try:
        if not wait_port(port, 15.0):
            fail(f"tdh-vision run does not serve on {port}")
        poller = threading.Thread(target=poll, args=(port, samples, done), daemon=True)
        poller.start()
        rc_box = {}
        plc = threading.Thread(target=lambda: rc_box.setdefault("rc", simplc(
            ["--scenario", scenario, "--program", "tripout", "--pipes", "2", "--duration", "30", "--truth-log", truth,
             "--pipe-diameter-at", f"{switch_at_s}:0.0889"], port, shm, plc_log, timeout=60)))
        plc.start()
        # 2. Out-of-range writes from a real Modbus peer while the job is 73 mm.
        time.sleep(3.0)
        c = ModbusTcpClient("127.0.0.1", port=port)
        check(c.connect(), f"pymodbus connects to 127.0.0.1:{port}")
        for code in (2000, 400):  # 0.2 m and 0.04 m at 0.1 mm per count
            rr = c.write_register(17, code, slave=1)
            refusals.append((code, rr.isError(), getattr(rr, "exception_code", None)))
        rr = c.write_registers(17, [2000], slave=1)  # FC16 alike
        refusals.append((2000, rr.isError(), getattr(rr, "exception_code", None)))
        c.close()
        plc.join(70)
        done.set()
        poller.join(5)
    finally:
        done.set()
        stop(proc)
    rc = rc_box.get("rc")
    for code, err, exc in refusals:
        check(err and exc == 3, f"pipe_diameter code {code} ({code / 1e4:.4f} m) -> exception 03 (got error {err}, "
              f"exception {exc})")
    if not samples:
        fail("no register reads while the loop ran")
    # The poller's clock started just before the soft PLC, which writes the
    # new size switch_at_s after its own start.
    before = [(t, s) for t, s in samples if 2.0 <= t <= switch_at_s - 0.3]
    after = [(t, s) for t, s in samples if t >= switch_at_s + 3.0]
    check(len(before) >= 5, f"{len(before)} reads of the 73 mm phase")
    valid_before = [t for t, s in before if s["status"]["bits"]["results_valid"]]
    # A racked stand's band paired with the 88.9 mm pipe's once made a
    # phantom 73 mm pipe (3 of 100 pairs in detect-report's wrong_size); a
    # band that also makes a pipe of another size in the workspace is now
    # explained twice and refused (0 of 100), so no read may be valid.
    check(not valid_before, f"no result while the job is 73.0 mm and the pipe 88.9 mm ({len(valid_before)} of "
          f"{len(before)} reads valid)")
    active_before = {round(value(s, "pipe_diameter_active") or 0, 4) for _, s in before}
    check(active_before == {0.073}, f"pipe_diameter_active echoes 0.0730 m before the PLC writes a size "
          f"({sorted(active_before)})")
    measured = [value(s, "pipe_diameter_measured") for _, s in before if value(s, "pipe_diameter_measured")]
    check(len(measured) >= len(before) // 2, f"pipe_diameter_measured valid in {len(measured)} of {len(before)} reads")
    med = sorted(measured)[len(measured) // 2] if measured else 0
    check(abs(med - 0.0889) < 0.005, f"the stand of another size measures {med * 1e3:.1f} mm (88.9 mm, within 5 mm)")
    contrast = [value(s, "band_contrast") for _, s in before if value(s, "band_contrast") is not None]
    check(contrast and min(contrast) >= 15, f"band_contrast published: {min(contrast or [0]):.0f}-"
          f"{max(contrast or [0]):.0f} DN")
    exposures = {(s["exposure_left"]["enum"], s["exposure_right"]["enum"]) for _, s in before}
    print(f"exposure states (left, right) before the switch: {sorted(exposures)}")
    check(all(value(s, "exposure_left") is not None and value(s, "exposure_right") is not None for _, s in before),
          "both cameras' exposure state published")
    # 3. After the PLC's write.
    check(len(after) >= 5, f"{len(after)} reads after the switch")
    active_after = {round(value(s, "pipe_diameter_active") or 0, 4) for _, s in after}
    check(active_after == {0.0889}, f"pipe_diameter_active echoes 0.0889 m after the PLC's write ({sorted(active_after)})")
    first = next((t for t, s in samples if t > switch_at_s - 1.0 and round(value(s, "pipe_diameter_active") or 0, 4) ==
                  0.0889), None)
    check(first is not None, "the new size was echoed")
    print(f"pipe_diameter_active 0.0889 m first read {first:.2f} s after the poller started "
          f"(the PLC writes it {switch_at_s:.1f} s after its own start)")
    valid_after = [t for t, s in after if s["status"]["bits"]["results_valid"]]
    check(valid_after, f"results valid after the switch ({len(valid_after)} of {len(after)} reads)")
    with open(plc_log) as f:
        text = f.read()
    check("pipe_diameter 0.0889 m written" in text, "the soft PLC wrote pipe_diameter 0.0889 m")
    rows = list(csv.DictReader(open(truth)))
    racked = sum(1 for r in rows if "pipe_racked" in r["events"])
    if racked < 1:
        print(tail(plc_log, 25))
        print(tail(vision_log, 25))
    check(racked >= 1, f"the robot racked pipes of the new size ({racked}; soft PLC exit {rc})")
    with open(vision_log) as f:
        vtext = f.read()
    check("pipe size: the detector looks for 88.9 mm pipe now" in vtext,
          "the service's journal says the detector looks for 88.9 mm now")


if __name__ == "__main__":
    main()
