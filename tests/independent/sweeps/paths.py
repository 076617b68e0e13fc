"""Where the sweeps set is written and which tdh-calib it measures (environment)."""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
WORK = os.environ.get("SWEEPS_WORK", os.path.join(os.getcwd(), "sweeps-work"))
CALIB = os.environ.get("TDH_CALIB", os.path.join(SRC, "build", "release", "app", "tdh-calib", "tdh-calib"))
