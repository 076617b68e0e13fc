"""Frames refused for a weak axis, as the operator's view counts and names
them: the still scene (tdh-simplc --program idle --hang-pipe, the true
model) with detect.pipe.min_confidence 1.0, so that the hanging pipe,
found at a confidence of about 0.99, is refused in every frame as "pipe axis
too weakly supported". /metrics counts each such frame in
tdh_low_confidence_total as well as in tdh_no_pipe_total, no result is
valid, and /api/live names the reason with the confidence."""
import json
import re

from service_common import check, fail
from web_common import Loop, get, wait_until

PORT, WEB = 15486, 15487
SAMPLE = re.compile(r"^([a-z_]+)(\{[^}]*\})? (\S+)$")


def metrics():
    status, _, body = get(WEB, "/metrics")
    if status != 200:
        fail(f"/metrics: {status}")
    out = {}
    for line in body.decode().splitlines():
        m = SAMPLE.match(line)
        if m and not m.group(2):
            out[m.group(1)] = float(m.group(3))
    return out


def main():
    loop = Loop(PORT, WEB, program="idle", plc_args=["--hang-pipe"], detect={"pipe": {"min_confidence": 1.0}})
    try:
        if not wait_until(lambda: metrics().get("tdh_low_confidence_total", 0) >= 5, 30):
            fail(f"no frame counted as refused for low confidence: {metrics()}")
        m1 = metrics()
        if not wait_until(lambda: metrics()["tdh_no_pipe_total"] >= m1["tdh_no_pipe_total"] + 20, 15):
            fail(f"frames stop: {metrics()}")
        m2 = metrics()
        weak, none = m2["tdh_low_confidence_total"] - m1["tdh_low_confidence_total"], m2["tdh_no_pipe_total"] - m1["tdh_no_pipe_total"]
        check(weak >= 0.9 * none, f"{weak:.0f} of {none:.0f} frames without a grab point counted as refused for low confidence")
        check(m2["tdh_results_total"] == 0, f"no result from a refused axis (tdh_results_total {m2['tdh_results_total']:.0f})")
        def live():
            status, _, body = get(WEB, "/api/live")
            if status != 200:
                fail(f"/api/live: {status}")
            return json.loads(body)

        # The page's frames are drawn while someone watches: the first call
        # starts it, a frame of the refused scene follows.
        last = {}
        if not wait_until(lambda: (last.update(live()) or last.get("frame") is not None), 10):
            fail(f"/api/live gives no frame: {last}")
        why = last.get("why", "")
        check(not last.get("pipe_found") and why.startswith("pipe axis too weakly supported") and "(confidence 0.9" in why,
              f"/api/live names the reason with the confidence: {why!r}")
        print("PASS")
    finally:
        loop.close()


if __name__ == "__main__":
    main()
