"""The closed visual-servo loop of tests/integration/service/closed_loop.py
(tdh-vision run + tdh-simplc --camera-shm, the TRUE model of the default
world from `tdh-calib synth`, trip-out) with the PLC on another fieldbus
(issue 7: "the same loop over Modbus RTU (socat) and over CAN (in the VM)"):

  --fieldbus rtu   on the host: the service's Modbus RTU server on one end of a
                   socat pseudo-terminal pair, tdh-simplc the RTU master on the other;
  --fieldbus can   inside the test VM (tests/vm, via host_run.sh): the service's
                   CAN bridge and tdh-simplc's CAN master on vcan0.

The service keeps Modbus TCP on 127.0.0.1:--port for closed_loop.py's own
status reads; the PLC's every exchange goes over the chosen fieldbus. Judged
against the simulator's truth: pipes racked after grabs the world judged
successful (true gripper within grab_tolerance_m of the true pipe).

Extra arguments after -- go to closed_loop.py (e.g. --fps, --scenario-set)."""
import argparse
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.join(ROOT, "tests", "integration", "service"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fieldbus", choices=["rtu", "can"], required=True)
    ap.add_argument("--can-iface", default="vcan0")
    ap.add_argument("--port", type=int, required=True, help="the service's Modbus TCP port (status reads)")
    ap.add_argument("--pipes", type=int, default=6)
    ap.add_argument("--min-grabs", type=int, default=5)
    ap.add_argument("--tripout-timeout", type=float, default=80)
    ap.add_argument("--out", default=None)
    ap.add_argument("--attempts", type=int, default=1,
                    help="run the loop up to this many times until it passes (the VM: TCG emulation stalls)")
    a, rest = ap.parse_known_args()
    if rest and rest[0] == "--":
        rest = rest[1:]
    os.environ.setdefault("TDH_SOURCE_DIR", ROOT)
    work = a.out or tempfile.mkdtemp(prefix=f"tdh-fieldbus-loop-{a.fieldbus}-")
    os.makedirs(work, exist_ok=True)

    from service_common import check  # needs TDH_SOURCE_DIR
    scenario = os.path.join(ROOT, "config", "scenarios", "default.yaml")
    t0 = time.time()
    r = subprocess.run([os.environ["TDH_CALIB"], "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=120)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode}, {time.time() - t0:.1f} s)")

    args = ["--model", os.path.join(work, "synth", "truth.yaml"), "--scenario", scenario, "--pipes", str(a.pipes),
            "--min-grabs", str(a.min_grabs), "--port", str(a.port), "--tripout-timeout", str(a.tripout_timeout)]
    socat = None
    if a.fieldbus == "rtu":
        box, plc = os.path.join(work, "box"), os.path.join(work, "plc")
        socat = subprocess.Popen(["socat", "pty,raw,echo=0,link=" + box, "pty,raw,echo=0,link=" + plc],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 10
        while not (os.path.exists(box) and os.path.exists(plc)) and time.time() < deadline:
            time.sleep(0.05)
        check(os.path.exists(box) and os.path.exists(plc), "socat made the pseudo-terminal pair")
        args += ["--service-set", "modbus_rtu.enabled=true", "--service-set", f"modbus_rtu.device={box}",
                 "--service-set", "modbus_rtu.baud=115200", "--service-set", "modbus_rtu.parity=N",
                 "--service-set", "modbus_rtu.unit_id=1",
                 "--plc-vision", f"rtu:{plc}?baud=115200&parity=N&unit=1"]
    else:
        args += ["--service-set", "can.enabled=true", "--service-set", f"can.iface={a.can_iface}",
                 "--plc-vision", f"can:{a.can_iface}"]
    import closed_loop
    loop_dir = None
    try:
        for attempt in range(1, a.attempts + 1):
            loop_dir = os.path.join(work, "loop" if a.attempts == 1 else f"loop_{attempt}")
            sys.argv = [os.path.join(ROOT, "tests", "integration", "service", "closed_loop.py")] + args + \
                ["--out", loop_dir] + rest
            print("closed_loop.py", " ".join(sys.argv[1:]))
            sys.stdout.flush()
            try:
                closed_loop.main()
                break
            except SystemExit as e:
                if not e.code:
                    break
                # Inside the VM the logs vanish with it: show their ends.
                for name in ("tripout.log", "vision.log"):
                    path = os.path.join(loop_dir, name)
                    if os.path.exists(path):
                        lines = open(path).read().splitlines()
                        events = [l for l in lines if not l.startswith("t=") and "overrun" not in l]
                        status = [l for l in lines if l.startswith("t=")]
                        print(f"--- {name}: the last events and status lines")
                        print("\n".join(events[-40:] + status[-3:]))
                if attempt == a.attempts:
                    raise
                print(f"ATTEMPT {attempt} of {a.attempts} FAILED: running the loop again")
    finally:
        if socat is not None:
            socat.kill()
            socat.wait()
    # The PLC's link really was the chosen fieldbus, and it carried the loop.
    log = open(os.path.join(loop_dir, "tripout.log")).read()
    url = args[args.index("--plc-vision") + 1]
    check(f"vision link {url} open" in log, f"tdh-simplc's link was {url}")
    reads = [l for l in log.splitlines() if l.startswith("summary:")]
    check(reads and " link reads ok " in reads[-1], "tdh-simplc summary: " + (reads[-1] if reads else "missing"))
    print(f"fieldbus loop over {a.fieldbus}: {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
