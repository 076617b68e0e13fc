"""The closed loop end to end with the TRUE model of the default world (the
rig `tdh-calib synth` writes as truth.yaml): tdh-vision run + tdh-simplc
--program tripout with its camera feed, as real processes on 127.0.0.1.
At least 9 of 10 pipes must be grabbed and racked (issue 7), in the default
scenario and in the fast-sway one (6 cm at 0.6 Hz):
    closed_loop_truth_test.py [SCENARIO_NAME PORT]"""
import os
import subprocess
import sys
import tempfile

from service_common import ROOT, check

TDH_CALIB = os.environ.get("TDH_CALIB", "")


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else "default"
    port = sys.argv[2] if len(sys.argv) > 2 else "15440"
    work = tempfile.mkdtemp(prefix=f"tdh-closed-loop-truth-{name}-")
    scenario = os.path.join(ROOT, "config", "scenarios", f"{name}.yaml")
    r = subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode})")
    sys.argv = [sys.argv[0], "--model", os.path.join(work, "synth", "truth.yaml"), "--scenario", scenario,
                "--pipes", "10", "--min-grabs", "9", "--port", port, "--tripout-timeout", "80",
                "--out", os.path.join(work, "loop")]
    import closed_loop
    closed_loop.main()


if __name__ == "__main__":
    main()
