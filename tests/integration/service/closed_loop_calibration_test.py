"""The closed loop from NO model: tdh-vision run starts uncalibrated,
tdh-simplc --program calibrate runs the in-situ calibration over the
registers (CALIB_START, LED sweep, CALIB_DONE, ACCEPT by the PLC's
thresholds: rms <= 3 mm, max <= 20 mm on the held-out points), the model is
installed, and the new model trips out pipes. The default scenario, its sweep
at row_speed_fraction 0.5: the frames take their joints from the encoder
samples around them, timed by the PLC's clock (held-out mean about 0.45 mm).
The installed model is then checked on the default world's validation areas
against true positions: its mean error within 15 % of the true rig's on the
same pixels (measured 100.9-103.0 % with the box's choice, refined_arm, and k2
held at 0 as shipped; 100.8-105.9 % with k2 estimated; with about a quarter of
the fit samples of the offline refined model of tdh-calib, which reaches 101 %).
The box must propose the refined model on this world (closed_loop.py checks
the model file's choice and camera_model)."""
import os
import sys
import tempfile

from service_common import ROOT


def main():
    work = tempfile.mkdtemp(prefix="tdh-closed-loop-calib-")
    sys.argv = [sys.argv[0], "--scenario", os.path.join(ROOT, "config", "scenarios", "default.yaml"), "--pipes", "2",
                "--min-grabs", "2", "--port", "15445", "--calib-timeout", "60", "--tripout-timeout", "25",
                "--max-oracle-ratio", "1.15", "--out", os.path.join(work, "loop")]
    import closed_loop
    closed_loop.main()


if __name__ == "__main__":
    main()
