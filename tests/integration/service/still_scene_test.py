"""The still scene the web page's cost is measured in (bench/service/web_load.py
--program still): tdh-simplc --program idle --hang-pipe against tdh-vision run
with the true model. The robot holds its start pose, and the box finds the
hanging pipe in every frame: the results stay valid, the joints do not move,
and the grab point is the hanging pipe's, in the workspace. Without a pipe
found the benchmark would measure smaller overlays than a working box draws."""
import time

from service_common import check, fail
from web_common import Loop, get_json, wait_until

PORT, WEB = 15482, 15483


def bit(status, name):
    for b in status["status_bits"]:
        if b["name"] == name:
            return b["on"]
    fail(f"/api/status: no status bit {name}: {status['status_bits']}")


def main():
    loop = Loop(PORT, WEB, program="idle", plc_args=["--hang-pipe"])
    try:
        if not wait_until(lambda: bit(get_json(WEB, "/api/status"), "results_valid"), 30):
            fail("the hanging pipe is never found: " + str(get_json(WEB, "/api/status"))[:800])
        first = get_json(WEB, "/api/status")
        grabs, valid, frames0 = [], 0, first["frames"]
        for _ in range(10):
            time.sleep(0.3)
            st = get_json(WEB, "/api/status")
            valid += bit(st, "results_valid")
            grabs.append(st["grab_m"])
            moved = max(abs(a - b) for a, b in zip(st["joints"], first["joints"]))
            check(moved < 2e-3, f"the robot holds still: joints {st['joints']} against {first['joints']}")
        check(valid == 10, f"results valid in {valid} of 10 samples over 3 s")
        check(get_json(WEB, "/api/status")["frames"] > frames0 + 50, "frames go on at the camera rate")
        for x, y, _ in grabs:
            check(-0.55 <= x <= 0.55 and 1.4 <= y <= 2.1, f"grab point ({x:.3f}, {y:.3f}) m in the workspace")
        spread = max(max(g[i] for g in grabs) - min(g[i] for g in grabs) for i in range(2))
        check(spread < 0.1, f"the grab point stays with the hanging pipe (spread {spread * 1000:.0f} mm)")
        print("PASS")
    finally:
        loop.close()


if __name__ == "__main__":
    main()
