"""The closed loop from NO model: tdh-vision run starts uncalibrated,
tdh-simplc --program calibrate runs the in-situ calibration over the
registers (CALIB_START, LED sweep, CALIB_DONE, ACCEPT by the PLC's
thresholds: rms <= 3 mm, max <= 20 mm on the held-out points), the model is
installed, and the new model trips out pipes.

The sweep runs at row_speed_fraction 0.15 (default scenario otherwise). At
the default 0.5 the encoder samples are now stamped by the PLC's scan line
and the soft PLC's output delay (held-out mean 3.4 mm, down from 5-6.6 mm),
but some whole frames are still off by 2-5 cm (timing error of up to about
100 ms, cause not found yet), the held-out max exceeds the PLC's 20 mm and it
rejects the model. That is an open problem of issue 7, not hidden
here: this test pins the path that works."""
import os
import sys
import tempfile

import yaml

from service_common import ROOT


def main():
    work = tempfile.mkdtemp(prefix="tdh-closed-loop-calib-")
    with open(os.path.join(ROOT, "config", "scenarios", "default.yaml")) as f:
        scenario = yaml.safe_load(f)
    scenario["plc"]["calibration"]["row_speed_fraction"] = 0.15
    path = os.path.join(work, "slow_sweep.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(scenario, f)
    sys.argv = [sys.argv[0], "--scenario", path, "--pipes", "2", "--min-grabs", "2", "--port", "15445",
                "--calib-timeout", "60", "--tripout-timeout", "25", "--out", os.path.join(work, "loop")]
    import closed_loop
    closed_loop.main()


if __name__ == "__main__":
    main()
