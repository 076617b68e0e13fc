"""kill -9 of the real service while it installs a model (issue 7).

tdh-vision run starts with a model (the true rig, from tdh-calib synth),
tdh-simplc --program calibrate runs a short in-situ calibration over the
registers and sends ACCEPT by its thresholds. The moment the service logs
the ACCEPT command (the install starts right after, on its worker) it is
killed with SIGKILL after a delay drawn from 0-40 ms, which covers the
install's two atomic writes on a disk (backup, then the new model: each a
temporary, fsync, rename, fsync of the directory). Where the writes are much
faster (tmpfs) most kills come after them; the test says how many came
before. ModelStoreKillTest (tests/service) kills the same install code 200
times at random instants inside it. The service is started again on the
same files, and must:
  - start calibrated: the active model, or its backup, loads;
  - hold in model.yaml either the old model byte for byte or a complete new
    one (tdh-calib eval reads it);
  - leave no temporary file of the install once it has started again.
Several rounds, one calibration each; the delays are drawn per round, and
the round where the kill came too late (install done) still checks the
same things."""
import glob
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import yaml

from service_common import ROOT, check, fail, start_service, status_bits, stop, wait_port, write_config

TDH_SIMPLC = os.environ.get("TDH_SIMPLC", "")
TDH_CALIB = os.environ.get("TDH_CALIB", "")
PORT = 15460
ROUNDS = 4


def short_sweep_scenario(work):
    # Three rows at full speed: about 100 frames, enough for the solve.
    with open(os.path.join(ROOT, "config", "scenarios", "default.yaml")) as f:
        sc = yaml.safe_load(f)
    sc["plc"]["calibration"]["rows"] = 3
    sc["plc"]["calibration"]["row_speed_fraction"] = 1.0
    path = os.path.join(work, "short_sweep.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(sc, f)
    return path


def wait_for_line(path, needle, timeout):
    deadline = time.time() + timeout
    pos = 0
    while time.time() < deadline:
        with open(path) as f:
            f.seek(pos)
            chunk = f.read()
        if needle in chunk:
            return True
        pos += max(0, len(chunk) - len(needle))
        time.sleep(0.0005)
    return False


def loads(model):
    r = subprocess.run([TDH_CALIB, "eval", "--model", model, "--samples",
                        os.path.join(os.path.dirname(model), "synth", "val_R1.csv"), "--json"],
                       capture_output=True, text=True)
    return r.returncode == 0


def main():
    if not TDH_SIMPLC or not TDH_CALIB:
        fail("TDH_SIMPLC and TDH_CALIB must be set")
    work = tempfile.mkdtemp(prefix="tdh-kill-install-")
    scenario = short_sweep_scenario(work)
    r = subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True)
    if r.returncode != 0:
        fail("tdh-calib synth: " + r.stderr)
    model = os.path.join(work, "model.yaml")
    shutil.copyfile(os.path.join(work, "synth", "truth.yaml"), model)
    shm = f"/tdh_kill_install_{os.getpid()}"
    cfg = write_config(work, PORT, logging={"level": "info", "repeat_interval_s": 10.0},
                       camera={"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}})
    rng = random.Random(7)
    killed_mid_install = 0
    for k in range(ROUNDS):
        with open(model, "rb") as f:
            old = f.read()
        log = os.path.join(work, f"vision_{k}.log")
        proc = start_service(cfg, log)
        if not wait_port(PORT):
            proc.kill()
            fail("tdh-vision run does not serve on %d" % PORT)
        if not status_bits(PORT)["calibrated"]:
            proc.kill()
            fail(f"round {k}: does not start calibrated")
        print(f"ok: round {k}: starts calibrated")
        plc_log = open(os.path.join(work, f"calibrate_{k}.log"), "w")
        plc = subprocess.Popen([TDH_SIMPLC, "--vision", f"tcp://127.0.0.1:{PORT}", "--camera-shm", shm,
                                "--register-map", os.path.join(ROOT, "config", "register_map.yaml"),
                                "--scenario", scenario, "--program", "calibrate"],
                               stdout=plc_log, stderr=subprocess.STDOUT)
        try:
            if not wait_for_line(log, "command: CALIB_ACCEPT", 60):
                print(open(log).read()[-3000:])
                fail(f"round {k}: no ACCEPT from the soft PLC")
            delay = rng.uniform(0.0, 0.040)
            time.sleep(delay)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            plc.kill()
            plc.wait()
            plc_log.close()
        installed = "accepted; model installed" in open(log).read()
        temporaries = glob.glob(os.path.join(work, ".model.yaml*.tmp*"))
        print(f"round {k}: SIGKILL {delay * 1e3:.1f} ms after ACCEPT; install finished before it: {installed}; "
              f"temporaries left: {len(temporaries)}")
        if not installed:
            killed_mid_install += 1
        # Started again on the same files.
        proc = start_service(cfg, os.path.join(work, f"vision_{k}_restart.log"))
        try:
            if not wait_port(PORT):
                fail(f"round {k}: tdh-vision run does not start again after the kill")
            check(status_bits(PORT)["calibrated"], f"round {k}: calibrated again after the kill")
        finally:
            stop(proc)
        with open(model, "rb") as f:
            now = f.read()
        check(now == old or loads(model), f"round {k}: model.yaml is the old model or a complete new one "
                                          f"({'old' if now == old else 'new'})")
        if now != old:
            check(loads(model + ".bak"), f"round {k}: the backup beside the new model is a complete model")
        left = glob.glob(os.path.join(work, ".model.yaml*.tmp*"))
        check(not left, f"round {k}: no temporary file left after the restart ({left})")
    print(f"{killed_mid_install} of {ROUNDS} kills came before the install had finished")


if __name__ == "__main__":
    main()
