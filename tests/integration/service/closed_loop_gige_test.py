"""The closed loop through a real camera protocol: tdh-simplc serves its
renders as two GigE Vision cameras (Aravis' fake camera) on 127.0.0.1 and
127.0.0.2, tdh-vision run reads them through Aravis (camera.source: gige,
opened by address, serials checked, software trigger at 30 Hz), finds the
pipe and publishes over Modbus TCP, and tdh-simplc's PLC program racks 10
pipes with the true model of the default world; at least 9 must be grabbed.
The service starts the cameras at a quarter of the exposure the scene needs
(2500 us) with its auto-exposure on: the journal must show it brighten them
to the target and hold there.

The test runs itself inside a user and network namespace it makes (unshare
-rn), with only its loopback up and 127.0.0.2 added, so no GVCP / GVSP
packet leaves it and no other run can meet its cameras. When the namespace
cannot be made the test fails and says so: it never falls back to the
host's network.
    closed_loop_gige_test.py [PORT]"""
import os
import subprocess
import sys
import tempfile

MARK = "TDH_GIGE_TEST_NETNS"


def enter_namespace():
    script = "ip link set lo up && ip addr add 127.0.0.2/8 dev lo && exec \"$0\" \"$@\""
    env = dict(os.environ, **{MARK: "1"})
    try:
        r = subprocess.run(["unshare", "-rn", "sh", "-c", script, sys.executable] + sys.argv, env=env)
    except OSError as e:
        print(f"FAIL: cannot make the test's network namespace: unshare: {e}")
        sys.exit(1)
    if r.returncode != 0 and r.returncode != 1:
        print(f"FAIL: the test's network namespace (unshare -rn, ip addr add 127.0.0.2/8 dev lo) "
              f"could not be made or the test died (exit {r.returncode})")
    sys.exit(r.returncode)


def main():
    if os.environ.get(MARK) != "1":
        enter_namespace()
    from service_common import ROOT, check
    tdh_calib = os.environ.get("TDH_CALIB", "")
    port = sys.argv[1] if len(sys.argv) > 1 else "15446"
    work = tempfile.mkdtemp(prefix="tdh-closed-loop-gige-")
    scenario = os.path.join(ROOT, "config", "scenarios", "default.yaml")
    r = subprocess.run([tdh_calib, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode})")
    sys.argv = [sys.argv[0], "--model", os.path.join(work, "synth", "truth.yaml"), "--scenario", scenario,
                "--camera", "gige", "--pipes", "10", "--min-grabs", "9", "--port", port,
                "--tripout-timeout", "90", "--out", os.path.join(work, "loop"),
                "--service-set", "camera.gige.exposure_us=2500",
                "--service-set", "camera.gige.auto_exposure={enabled: true}"]
    import closed_loop
    closed_loop.main()
    import re
    with open(os.path.join(work, "loop", "vision.log")) as f:
        changes = [l for l in f if "auto-exposure:" in l]
    steps = [tuple(float(x) for x in re.search(r"exposure (\d+) -> (\d+) us", l).groups()) for l in changes]
    for l in changes[:6]:
        print("service", l.strip().split("auto-exposure: ", 1)[1])
    check(steps and steps[0][0] == 2500 and steps[0][1] > 2500, "the auto-exposure brightens the dark start")
    # Converged and held: the default world's deck is at 110 DN near 7800 us;
    # at most a few changes in all (the first 3 to 4 steps, then on target).
    check(5000 <= steps[-1][1] <= 12000 and len(steps) <= 8,
          f"the auto-exposure settles ({len(steps)} changes, last {steps[-1][1]:.0f} us)")


if __name__ == "__main__":
    main()
