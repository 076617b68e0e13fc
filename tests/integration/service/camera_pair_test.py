"""A camera replaced on site, end to end: tdh-vision run reads the soft
PLC's two GigE Vision cameras through Aravis (by address only), with a model
file that records the calibrated pair TDHSIM-L / TDHSIM-R.

1. tdh-simplc serves the pair with the right camera replaced (serial
   TDHSIM-R2): over Modbus, fault_code 12 CAMERA_PAIR_CHANGED and
   results_valid 0 on every read once both cameras deliver; the journal
   names both pairs and the replaced camera.
2. tdh-simplc --confirm-cameras: the soft PLC sends CONFIRM_CAMERAS when it
   sees code 12; the command completes, the model file now records
   TDHSIM-R2 (the file before in model.yaml.bak), and results come back
   (results_valid 1, fault_code 0).
3. The service restarted with the old pair: the model is now of the new
   one, so fault 12 again from the start.
4. The same model file with the shared-memory source (no serial numbers):
   unaffected, results valid.

The test runs inside a user and network namespace it makes (unshare -rn),
with only its loopback up and 127.0.0.2 added; when the namespace cannot
be made it fails and says so.
    camera_pair_test.py [PORT]"""
import os
import subprocess
import sys
import tempfile
import time

MARK = "TDH_GIGE_TEST_NETNS"


def enter_namespace():
    script = "ip link set lo up && ip addr add 127.0.0.2/8 dev lo && exec \"$0\" \"$@\""
    env = dict(os.environ, **{MARK: "1"})
    try:
        r = subprocess.run(["unshare", "-rn", "sh", "-c", script, sys.executable] + sys.argv, env=env)
    except OSError as e:
        print(f"FAIL: cannot make the test's network namespace: unshare: {e}")
        sys.exit(1)
    if r.returncode not in (0, 1):
        print(f"FAIL: the test's network namespace (unshare -rn, ip addr add 127.0.0.2/8 dev lo) "
              f"could not be made or the test died (exit {r.returncode})")
    sys.exit(r.returncode)


def main():
    if os.environ.get(MARK) != "1":
        enter_namespace()
    import yaml
    from service_common import ROOT, MAP, check, fail, read, start_service, stop, wait_port, write_config
    simplc_bin = os.environ["TDH_SIMPLC"]
    tdh_calib = os.environ["TDH_CALIB"]
    port = int(sys.argv[1]) if len(sys.argv) > 1 else 15447
    work = tempfile.mkdtemp(prefix="tdh-camera-pair-")
    scenario = os.path.join(ROOT, "config", "scenarios", "default.yaml")
    r = subprocess.run([tdh_calib, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode})")
    model = os.path.join(work, "model.yaml")
    with open(os.path.join(work, "synth", "truth.yaml")) as f:
        text = f.read()
    check("cameras:" not in text, "tdh-calib's model records no camera pair")
    # The model as an in-situ calibration with the simulator's cameras writes it.
    with open(model, "w") as f:
        f.write(text + 'cameras: {left_serial: "TDHSIM-L", right_serial: "TDHSIM-R"}\n')

    gige = {"source": "gige", "reopen_interval_s": 0.5,
            "gige": {"left": {"address": "127.0.0.1"}, "right": {"address": "127.0.0.2"},
                     "trigger": "software", "trigger_rate_hz": 30.0, "max_skew_ms": 10.0, "lost_after_s": 1.0}}
    logging = {"level": "info", "repeat_interval_s": 10.0}

    def simplc(name, args, duration, program):
        """The trip-out (--pipes 1): a stand hangs in view from the start; the
        robot follows and racks it only on valid results."""
        log = open(os.path.join(work, name + ".log"), "w")
        return subprocess.Popen([simplc_bin, "--vision", f"tcp://127.0.0.1:{port}", "--register-map", MAP,
                                 "--scenario", scenario, "--program", program, "--duration", str(duration)] + args,
                                stdout=log, stderr=subprocess.STDOUT)

    def watch(plc, seconds, enough):
        """(fault_code, results_valid, both cameras ok) of each read while the
        soft PLC runs, until enough(reads) or `seconds`; then the soft PLC
        is stopped (SIGTERM: it ends its program and exits 0)."""
        seen = []
        end = time.time() + seconds
        while time.time() < end and plc.poll() is None and not enough(seen):
            v = read(port, "status", "fault_code")
            bits = v["status"]["bits"]
            seen.append((v["fault_code"]["raw"], bits["results_valid"],
                         bits["camera_left_ok"] and bits["camera_right_ok"]))
            time.sleep(0.1)
        if plc.poll() is None:
            plc.terminate()
        return seen, plc.wait(timeout=20)

    def after_cameras(seen):
        """The reads from the first with both cameras delivering on."""
        for i, s in enumerate(seen):
            if s[2]:
                return seen[i:]
        return []

    def journal(name):
        with open(os.path.join(work, name)) as f:
            return f.read()

    def run_service(cfg_name, camera):
        cfg = write_config(work, port, logging=logging, camera=camera)
        os.replace(cfg, os.path.join(work, cfg_name))
        proc = start_service(os.path.join(work, cfg_name), os.path.join(work, cfg_name + ".log"))
        if not wait_port(port, 15.0):
            stop(proc)
            fail("tdh-vision run does not serve on %d" % port)
        return proc

    # 1. The right camera replaced, the service already running (it reconnects to the new one).
    proc = run_service("gige.yaml", gige)
    try:
        # The trip-out brings a stand into view: with the calibrated pair it would have results.
        plc = simplc("replaced", ["--camera", "gige", "--gige-serials", "TDHSIM-L,TDHSIM-R2", "--pipes", "1"], 60,
                     "tripout")
        seen, _ = watch(plc, 40, lambda r: len([x for x in r if x[2]]) >= 12)
        seen = after_cameras(seen)
        # While the fake cameras start on a loaded machine one may drop out
        # again for a moment (fault 1-3): every read with both delivering is 12.
        both = [s for s in seen if s[2]]
        check(len(both) >= 10, f"both cameras deliver ({len(both)} reads with both ok)")
        check(all(s[0] == 12 for s in both), "fault_code 12 CAMERA_PAIR_CHANGED on every read with both cameras: "
              + str(sorted(set(s[0] for s in both))))
        check(not any(s[1] for s in seen), "results_valid 0 on every read with the other pair")
        j = journal("gige.yaml.log")
        check("camera pair: TDHSIM-L / TDHSIM-R2, not the calibrated TDHSIM-L / TDHSIM-R (right camera replaced)" in j,
              "the journal names both pairs and the replaced camera")

        # 2. The operator confirms the swap through the PLC.
        plc = simplc("confirm", ["--camera", "gige", "--gige-serials", "TDHSIM-L,TDHSIM-R2", "--confirm-cameras",
                                 "--pipes", "1"], 60, "tripout")
        seen, rc = watch(plc, 40, lambda r: len([x for x in r if x[1]]) >= 5)
        seen = after_cameras(seen)
        check(rc == 0, f"tdh-simplc --confirm-cameras exit {rc}")
        check("CONFIRM_CAMERAS completed" in journal("confirm.log"), "CONFIRM_CAMERAS completed")
        valid = [s for s in seen if s[1]]
        check(len(valid) >= 5, f"results come back after CONFIRM_CAMERAS ({len(valid)} reads with results_valid)")
        check(seen[-1][0] == 0 and seen[-1][1], f"the last read: fault_code {seen[-1][0]}, results_valid {seen[-1][1]}")
        with open(model) as f:
            doc = yaml.safe_load(f)
        check(doc.get("cameras") == {"left_serial": "TDHSIM-L", "right_serial": "TDHSIM-R2"},
              f"the model file records the new pair: {doc.get('cameras')}")
        with open(model + ".bak") as f:
            bak = yaml.safe_load(f)
        check(bak.get("cameras", {}).get("right_serial") == "TDHSIM-R", "model.yaml.bak is the file before")
        doc.pop("cameras")
        bak.pop("cameras")
        check(doc == bak, "the same model and notes are kept, only the pair changed")
        check("confirmed by the operator in place of TDHSIM-L / TDHSIM-R" in journal("gige.yaml.log"),
              "the journal records the confirmation")
        check(not [n for n in os.listdir(work) if n.startswith(".model.yaml.tmp")], "no temporary left behind")
    finally:
        stop(proc)

    # 3. Restarted with the old pair: the model is of the new one now.
    proc = run_service("gige_restart.yaml", gige)
    try:
        plc = simplc("old_pair", ["--camera", "gige", "--pipes", "1"], 60, "tripout")
        seen, _ = watch(plc, 40, lambda r: len([x for x in r if x[2]]) >= 8)
        seen = after_cameras(seen)
        both = [s for s in seen if s[2]]
        check(len(both) >= 5 and all(s[0] == 12 for s in both) and not any(s[1] for s in seen),
              "started with the old pair: fault 12, no results, on every read")
        check("not the calibrated TDHSIM-L / TDHSIM-R2 (right camera replaced)" in journal("gige_restart.yaml.log"),
              "the journal names the pair the model now records")
    finally:
        stop(proc)

    # 4. The shared-memory source has no serials: the record does not stop it.
    shm = f"/tdh_camera_pair_{port}_{os.getpid()}"
    proc = run_service("shm.yaml", {"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}})
    try:
        plc = simplc("shm", ["--camera-shm", shm, "--pipes", "1"], 60, "tripout")
        seen, _ = watch(plc, 40, lambda r: len([x for x in r if x[1]]) >= 5)
        seen = after_cameras(seen)
        check(len([s for s in seen if s[1]]) >= 5 and not any(s[0] == 12 for s in seen),
              "shared memory with a model that records a pair: results valid, never fault 12")
    finally:
        stop(proc)
    print("PASS")


if __name__ == "__main__":
    main()
