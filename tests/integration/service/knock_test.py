"""A camera knocked while the robot tracks pipes is caught live, end to end
(knock.py): the right camera of the default world's true rig tilts 0.5 deg
4 s into the trip-out (tdh-simplc --knock-camera-at), a knock neither the
pipe's diameter nor scene texture sees against the default world's sky. The
grab point moves by about 8 mm, so within 2 s the service must say "model
degraded" from the gripper marker, naming the right camera, set fault 11,
and with health.on_degraded: stop clear results_valid: the robot stops
following.
    knock_test.py PORT"""
import sys

from service_common import check
from knock import run_knock


def main():
    port = int(sys.argv[1])
    r = run_knock(port, "right:0.5,0,0", duration_s=9.0, policy="stop")
    print(r)
    check(r["knocked"], "the soft PLC knocked the right camera (truth log event)")
    check(r["err_before_mm"] < 5.0, f"before the knock the set-points were within 5 mm ({r['err_before_mm']:.1f} mm)")
    check(r["flag_s"] is not None and 0.0 <= r["flag_s"] <= 2.0,
          f"'model degraded' within 2 s of the knock ({r['flag_s']} s): {r['flag_line']}")
    check("the gripper marker is" in (r["flag_line"] or "") and "in the right camera" in r["flag_line"],
          f"the gripper marker flagged the right camera: {r['flag_line']}")
    with open(r["work"] + "/vision.log") as f:
        text = f.read()
    check("fault: 11\n" in text, "the journal has fault code 11 (MODEL_DEGRADED)")
    # Following stops with results_valid: at most the scans of the flag's
    # delay plus the handshake's age limit are followed after the knock.
    followed_s = r["followed_after"] * 0.01
    check(followed_s <= r["flag_s"] + 0.3,
          f"the robot followed the knocked set-points for at most the flag's delay plus 0.3 s ({followed_s:.2f} s)")


if __name__ == "__main__":
    main()
