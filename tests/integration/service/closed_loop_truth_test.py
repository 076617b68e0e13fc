"""The closed loop end to end with the TRUE model of the default world (the
rig `tdh-calib synth` writes as truth.yaml): tdh-vision run + tdh-simplc
--program tripout with its camera feed, as real processes on 127.0.0.1.
At least 9 of 10 pipes must be grabbed and racked (issue 7)."""
import os
import subprocess
import sys
import tempfile

from service_common import ROOT, check

TDH_CALIB = os.environ.get("TDH_CALIB", "")


def main():
    work = tempfile.mkdtemp(prefix="tdh-closed-loop-truth-")
    scenario = os.path.join(ROOT, "config", "scenarios", "default.yaml")
    r = subprocess.run([TDH_CALIB, "synth", "--scenario", scenario, "--out", os.path.join(work, "synth")],
                       capture_output=True, text=True, timeout=60)
    check(r.returncode == 0, f"tdh-calib synth wrote the true model (exit {r.returncode})")
    sys.argv = [sys.argv[0], "--model", os.path.join(work, "synth", "truth.yaml"), "--scenario", scenario,
                "--pipes", "10", "--min-grabs", "9", "--port", "15440", "--tripout-timeout", "80",
                "--out", os.path.join(work, "loop")]
    import closed_loop
    closed_loop.main()


if __name__ == "__main__":
    main()
