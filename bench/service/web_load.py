"""What the operator page costs the loop: the real processes (tdh-vision run
with the true model, tdh-simplc tripout at 30 Hz) measured twice, with no
browser and with N headless chromium pages open on the box's web page:

  - the service's CPU, % of one core, from /proc/PID/stat over the window;
  - the loop's frame-ready to snapshot p99 and capture to snapshot p99, from
    the service's /metrics histograms (differences over the window);
  - capture to pixels in the browsers, p50 and p99: each page's own figure
    (the frame's age when the box answered plus the time until it is drawn).

Prints figures; asserts nothing. Run it inside a private network namespace:
  unshare -rn sh -c 'ip link set lo up && TDH_SOURCE_DIR=$PWD TDH_VISION=$PWD/build/release/app/tdh-vision/tdh-vision \\
    TDH_REGS=$PWD/build/release/app/tdh-regs/tdh-regs TDH_SIMPLC=$PWD/build/release/sim_plc/plc/tdh-simplc \\
    TDH_CALIB=$PWD/build/release/app/tdh-calib/tdh-calib /usr/bin/python3 bench/service/web_load.py --browsers 4'"""
import argparse
import os
import re
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "tests", "integration", "service"))
from web_common import Loop, get  # noqa: E402
from headless_browser import Browser  # noqa: E402

BUCKET = re.compile(r'^(tdh_\w+_seconds)_bucket\{le="([^"]+)"\} (\d+)$')


def histograms():
    _, _, body = get(Loop.web_port_of_current, "/metrics")
    h = {}
    for line in body.decode().splitlines():
        m = BUCKET.match(line)
        if m:
            h.setdefault(m.group(1), []).append((float("inf") if m.group(2) == "+Inf" else float(m.group(2)),
                                                 int(m.group(3))))
    return h


def quantile(cum_a, cum_b, q):
    """q-quantile of the observations between two scrapes of a cumulative histogram (linear in the bucket)."""
    d = [(le, b - a) for (le, a), (_, b) in zip(cum_a, cum_b)]
    total = d[-1][1]
    if total == 0:
        return float("nan")
    rank, prev_le, prev_c = q * total, 0.0, 0
    for le, c in d:
        if c >= rank:
            if le == float("inf"):
                return prev_le
            return prev_le + (le - prev_le) * (rank - prev_c) / max(1, c - prev_c)
        prev_le, prev_c = le, c
    return prev_le


def ticks(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


STATS = re.compile(r"stats: ([0-9.]+) Hz, frame-ready to snapshot p50 (\d+) us p99 (\d+) us")


def measure(loop, seconds):
    log_start = os.path.getsize(loop.service_log)
    h0, t0, c0 = histograms(), time.time(), ticks(loop.service.pid)
    time.sleep(seconds)
    h1, t1, c1 = histograms(), time.time(), ticks(loop.service.pid)
    with open(loop.service_log, errors="replace") as f:
        f.seek(log_start)
        lines = [STATS.search(line) for line in f]
    stats = [m for m in lines if m]
    # The loop's own exact percentiles, one line per 10 s: the median of the window's p99s.
    p99s = sorted(int(m.group(3)) for m in stats)
    hz = os.sysconf("SC_CLK_TCK")
    r = "tdh_frame_ready_to_snapshot_seconds"
    c = "tdh_capture_to_snapshot_seconds"
    return {
        "cpu_pct": 100.0 * (c1 - c0) / hz / (t1 - t0),
        "frames": h1[r][-1][1] - h0[r][-1][1],
        "ready_p99_ms": p99s[len(p99s) // 2] / 1e3 if p99s else float("nan"),
        "ready_p99_lines": p99s,
        "ready_p99_hist_ms": 1e3 * quantile(h0[r], h1[r], 0.99),
        "capture_p99_ms": 1e3 * quantile(h0[c], h1[c], 0.99),
        "seconds": t1 - t0,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--browsers", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--warmup", type=float, default=15)
    ap.add_argument("--port", type=int, default=15480)
    a = ap.parse_args()
    loop = Loop(a.port, a.port + 1, pipes=1000)
    Loop.web_port_of_current = a.port + 1
    browsers = []
    try:
        time.sleep(a.warmup)
        quiet = measure(loop, a.seconds)
        for i in range(a.browsers):
            browsers.append(Browser(f"http://127.0.0.1:{a.port + 1}/", width=1400, height=1400,
                                    log_path=os.path.join(loop.work, f"chromium{i}.log")))
        live = [b for b in browsers if b.wait_for("Number(document.body.dataset.frames || 0) >= 3", 90)]
        print(f"{len(live)} of {a.browsers} pages showing live frames")
        for b in live:
            b.eval("window.tdh.latencies.length = 0")
        busy = measure(loop, a.seconds)
        lat = []
        for b in live:
            lat += b.eval("window.tdh.latencies") or []
        lat.sort()
        print(f"window {a.seconds:.0f} s each; service at {quiet['frames'] / quiet['seconds']:.1f} Hz quiet, "
              f"{busy['frames'] / busy['seconds']:.1f} Hz with {a.browsers} browsers")
        print("| | service CPU % of a core | frame-ready to snapshot p99 ms (median of the 10 s lines; the lines) "
              "| same, from /metrics buckets | capture to snapshot p99 ms |")
        print("|---|---|---|---|---|")
        for name, m in (("no browser", quiet), (f"{a.browsers} browsers", busy)):
            print(f"| {name} | {m['cpu_pct']:.1f} | {m['ready_p99_ms']:.3f} ({', '.join(str(v) for v in m['ready_p99_lines'])} us) | "
                  f"{m['ready_p99_hist_ms']:.3f} | {m['capture_p99_ms']:.1f} |")
        print(f"CPU added by the pages: {busy['cpu_pct'] - quiet['cpu_pct']:+.1f} % of a core; frame-ready to snapshot "
              f"p99 moved {100 * (busy['ready_p99_ms'] / quiet['ready_p99_ms'] - 1):+.0f} %")
        if lat:
            q = lambda p: lat[min(len(lat) - 1, int(p * len(lat)))]  # noqa: E731
            print(f"capture to pixels in the browsers: p50 {q(0.5):.0f} ms, p99 {q(0.99):.0f} ms over {len(lat)} "
                  f"frames drawn")
        print(f"logs in {loop.work}")
    finally:
        for b in browsers:
            b.close()
        loop.close()


if __name__ == "__main__":
    main()
