"""What the operator page costs the loop, in one run: the real processes
(tdh-vision run with the true model, tdh-simplc tripout at 30 Hz) with N
pages that alternate between showing the box's web page ("busy") and
nothing ("quiet"), so that the load of the shared machine, which drifts over
minutes, falls on both phases alike. The pages are either
  --pages client (the default): page_client.py, N pages' requests exactly as
    the page's script makes them, at its cadence, without a browser: the
    box's own cost, as on a rig, where the pages run on other computers (the
    client's own CPU, a few % of a core, is printed; it runs at --nice);
  --pages chromium: N headless chromium pages (about:blank when quiet, the
    same processes), whose renderers share the box's two cores here; they
    measure capture to pixels, and the requests they make per path and
    second (the page's resource timing), the client's cross-check.

Each phase is timed by the service's own 10 s stats lines: the window in
which the pages change is dropped (the service copies frames for
watch_timeout_s after the last image request), the next --windows are
measured. Per phase:
  - the service's CPU, % of one core, from /proc/PID/stat (utime + stime)
    between the first and the last stats line of the phase, and its loop
    thread's and web threads' (those niced by web.thread_nice) shares;
  - the loop's frame-ready to snapshot p99 and capture to snapshot p99, the
    service's exact percentiles of each 10 s window (its stats line);
  - in busy phases, capture to pixels in every page: the frame's age when the
    box answered /api/live plus the page's time from that answer until the
    images are decoded and drawn and the next animation frame has painted
    them (window.tdh.latencies, read over the DevTools protocol);
  - the web connections open (tdh_web_connections, sampled every second from
    /metrics in both phases alike) and the connections refused as busy.

It prints a table per phase, then the ratios busy / quiet: of the medians
of the window p99s, and the median of the ratios of neighbouring phases.
Prints figures; asserts nothing. Run it inside a private network namespace:
  unshare -rn sh -c 'ip link set lo up && TDH_SOURCE_DIR=$PWD TDH_VISION=$PWD/build/release/app/tdh-vision/tdh-vision \\
    TDH_REGS=$PWD/build/release/app/tdh-regs/tdh-regs TDH_SIMPLC=$PWD/build/release/sim_plc/plc/tdh-simplc \\
    TDH_CALIB=$PWD/build/release/app/tdh-calib/tdh-calib /usr/bin/python3 bench/service/web_load.py --browsers 4 \\
    [--pages chromium]'"""
import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "tests", "integration", "service"))
from web_common import Loop, get  # noqa: E402
from headless_browser import Browser  # noqa: E402

STATS = re.compile(r"stats: ([0-9.]+) Hz, frame-ready to snapshot p50 (\d+) us p99 (\d+) us, capture to snapshot "
                   r"p50 ([0-9.]+) ms p99 ([0-9.]+) ms")
GAUGE = re.compile(r'^(tdh_web_connections|tdh_web_refused_total\{reason="busy"\}) ([0-9.e+]+)$', re.M)


def ticks(pid, tid=None):
    with open(f"/proc/{pid}/task/{tid}/stat" if tid else f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def web_ticks(pid):
    """CPU ticks of the threads niced below the main thread: the web server's workers."""
    total, main_nice = 0, None
    stats = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # ended meanwhile
        stats.append((int(tid), int(fields[16]), int(fields[11]) + int(fields[12])))
    main_nice = next(n for t, n, _ in stats if t == pid)
    for t, n, tk in stats:
        if n > main_nice:
            total += tk
    return total


PAGE_JS_COUNTS = """(() => { const c = {}; for (const e of performance.getEntriesByType("resource")) {
  const u = new URL(e.name); let k = u.pathname; if (k === "/api/image") k += "?side=" + u.searchParams.get("side");
  c[k] = (c[k] || 0) + 1; } return c; })()"""


class Clients:
    """page_client.py for the busy phases: started at the phase's start, ended at its end."""

    def __init__(self, port, pages, nice, program):
        self.port, self.pages, self.nice, self.proc, self.program = port, pages, nice, None, program

    def start(self):
        self.proc = subprocess.Popen([*(["nice", "-n", str(self.nice)] if self.nice else []), sys.executable,
                                      self.program, "--port", str(self.port), "--pages",
                                      str(self.pages)], stdout=subprocess.PIPE, text=True)

    def stop(self):
        if not self.proc:
            return None
        self.proc.send_signal(signal.SIGTERM)
        out, _ = self.proc.communicate(timeout=30)
        self.proc = None
        return json.loads(out.strip().splitlines()[-1])


class StatsLines:
    """The service's stats lines as they are written, with the service's CPU
    ticks and the wall time read when each was seen (polled every 50 ms)."""

    def __init__(self, path, pid):
        self.path, self.pid = path, pid
        self.pos = os.path.getsize(path)
        self.buf = ""

    def next(self, timeout=30.0):
        deadline = time.time() + timeout
        while time.time() < deadline:
            with open(self.path, errors="replace") as f:
                f.seek(self.pos)
                chunk = f.read()
                self.pos = f.tell()
            self.buf += chunk
            while "\n" in self.buf:
                line, self.buf = self.buf.split("\n", 1)
                m = STATS.search(line)
                if m:
                    return {"t": time.time(), "ticks": ticks(self.pid), "loop_ticks": ticks(self.pid, self.pid),
                            "web_ticks": web_ticks(self.pid),
                            "hz": float(m.group(1)),
                            "ready_p50_us": int(m.group(2)), "ready_p99_us": int(m.group(3)),
                            "capture_p50_ms": float(m.group(4)), "capture_p99_ms": float(m.group(5))}
            time.sleep(0.05)
        raise OSError(f"no stats line in {timeout} s in {self.path}")


class Connections(threading.Thread):
    """tdh_web_connections and the busy refusals, once a second, in both phases alike."""

    def __init__(self, port):
        super().__init__(daemon=True)
        self.port, self.samples, self.busy, self.stop = port, [], 0.0, False

    def run(self):
        while not self.stop:
            try:
                _, _, body = get(self.port, "/metrics")
                g = dict(GAUGE.findall(body.decode()))
                self.samples.append(float(g.get("tdh_web_connections", "nan")))
                self.busy = float(g.get('tdh_web_refused_total{reason="busy"}', "nan"))
            except OSError:
                pass
            time.sleep(1.0)

    def take(self):
        s, self.samples = self.samples, []
        return s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pages", choices=("client", "chromium"), default="client",
                    help="client: page_client.py makes the pages' requests without a browser (the box's own cost); "
                         "chromium: headless chromium pages on the same machine (capture to pixels)")
    ap.add_argument("--browsers", type=int, default=4, help="pages open in the busy phases")
    ap.add_argument("--cycles", type=int, default=6, help="quiet + busy phase pairs")
    ap.add_argument("--windows", type=int, default=2, help="10 s stats windows measured per phase")
    ap.add_argument("--warmup-windows", type=int, default=2)
    ap.add_argument("--nice", type=int, default=19, help="nice of the chromium processes or of the client (they share "
                                                         "the box's cores here; on a rig they run on other computers)")
    ap.add_argument("--pixels-seconds", type=float, default=30,
                    help="chromium: then capture to pixels of one page alone at the default priority, for this long "
                         "(0: not)")
    ap.add_argument("--client", default=os.path.join(HERE, "page_client.py"),
                    help="the page client program (another page's script, e.g. an older one's, to compare)")
    ap.add_argument("--program", choices=("tripout", "still", "idle"), default="tripout",
                    help="the soft PLC's program: tripout (the scene changes as the robot works, and the loop's own "
                         "CPU with it), still (the robot holds still at its start pose with a pipe hanging in view, "
                         "found in every frame: the same work every frame, so that a phase's difference is the "
                         "pages') or idle (still, but no pipe: smaller overlays than with a pipe found)")
    ap.add_argument("--port", type=int, default=15480)
    a = ap.parse_args()
    # Stopped from outside (SIGTERM, or SIGINT in a background job, where it
    # is ignored by default): the pages, the service and the simulator still end.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    signal.signal(signal.SIGINT, signal.default_int_handler)
    chromium = a.pages == "chromium"
    if a.program == "still":
        loop = Loop(a.port, a.port + 1, program="idle", plc_args=["--hang-pipe"])
    else:
        loop = Loop(a.port, a.port + 1, pipes=100000, program=a.program)
    url = f"http://127.0.0.1:{a.port + 1}/"
    browsers = []
    clients = Clients(a.port + 1, a.browsers, a.nice, a.client)
    conn = Connections(a.port + 1)
    requests = {}  # path -> requests per second per page, one list entry per busy phase
    client_cpu = []
    try:
        if chromium:
            for i in range(a.browsers):
                browsers.append(Browser("about:blank", width=1400, height=1400, nice=a.nice,
                                        log_path=os.path.join(loop.work, f"chromium{i}.log")))
        lines = StatsLines(loop.service_log, loop.service.pid)
        for _ in range(a.warmup_windows):
            lines.next()
        conn.start()
        phases = []
        for cycle in range(a.cycles):
            for busy in (False, True):
                if chromium:
                    for b in browsers:
                        b.call("Page.navigate", url=url if busy else "about:blank")
                elif busy:
                    clients.start()
                lines.next()  # the window in which the pages changed
                live = 0
                if busy and chromium:
                    live = sum(1 for b in browsers if b.wait_for("Number(document.body.dataset.frames || 0) >= 1", 5))
                    for b in browsers:
                        b.eval("window.tdh && (window.tdh.latencies.length = 0); performance.setResourceTimingBufferSize"
                               "(100000); performance.clearResourceTimings()")
                    t_clear = time.time()
                busy0 = conn.busy
                conn.take()
                first = lines.next()
                ws = [lines.next() for _ in range(a.windows)]
                last = ws[-1]
                lat = []
                counts = {}
                if busy and chromium:
                    for b in browsers:
                        lat += b.eval("window.tdh ? window.tdh.latencies : []") or []
                        for k, v in (b.eval(PAGE_JS_COUNTS) or {}).items():
                            counts[k] = counts.get(k, 0) + v
                    seconds = time.time() - t_clear  # counted since the clear, before the first window
                elif busy:
                    r = clients.stop()
                    # The client ran from before the changing window to now: its counts per second.
                    seconds = r["seconds"]
                    counts = r["requests"]
                    live = a.browsers if r["frames"] > 0 else 0
                    client_cpu.append(100.0 * r["cpu_s"] / r["seconds"])
                if busy:
                    for k, v in counts.items():
                        requests.setdefault(k, []).append(v / seconds / a.browsers)
                    # Frame pairs drawn (one /api/live?image=pair answer each).
                    images = (len(lat) if chromium else r["frames"]) / seconds / a.browsers
                cs = conn.take()
                dt = last["t"] - first["t"]
                hz = os.sysconf("SC_CLK_TCK")
                phases.append({
                    "busy": busy, "cycle": cycle, "live": live,
                    "cpu_pct": 100.0 * (last["ticks"] - first["ticks"]) / hz / dt,
                    "loop_cpu_pct": 100.0 * (last["loop_ticks"] - first["loop_ticks"]) / hz / dt,
                    "web_cpu_pct": 100.0 * (last["web_ticks"] - first["web_ticks"]) / hz / dt,
                    "hz": statistics.mean(w["hz"] for w in ws),
                    "ready_p99_us": [w["ready_p99_us"] for w in ws],
                    "ready_p50_us": [w["ready_p50_us"] for w in ws],
                    "capture_p99_ms": [w["capture_p99_ms"] for w in ws],
                    "latencies_ms": lat,
                    "connections_max": max(cs) if cs else float("nan"),
                    "refused_busy": conn.busy - busy0,
                })
                p = phases[-1]
                print(f"cycle {cycle} {'busy ' if busy else 'quiet'}: CPU {p['cpu_pct']:.2f} % (loop thread "
                      f"{p['loop_cpu_pct']:.2f} %, web threads {p['web_cpu_pct']:.2f} %) at {p['hz']:.1f} Hz, "
                      f"frame-ready to snapshot p99 {p['ready_p99_us']} us, capture to snapshot p99 "
                      f"{p['capture_p99_ms']} ms, connections max {p['connections_max']:.0f}, refused busy "
                      f"{p['refused_busy']:.0f}" + (f", {p['live']} pages live" if busy else "") +
                      (f", {images:.1f} images a second per page" if busy else "") +
                      (f", {len(lat)} frames drawn" if busy and chromium else "") +
                      (f", client CPU {client_cpu[-1]:.2f} %" if busy and not chromium else ""), flush=True)
        quiet = [p for p in phases if not p["busy"]]
        busy = [p for p in phases if p["busy"]]

        def med(ps, key):
            return statistics.median(v for p in ps for v in (p[key] if isinstance(p[key], list) else [p[key]]))
        print()
        who = (f"chromium at nice {a.nice} on the same machine" if chromium else
               f"page_client.py at nice {a.nice} on the same machine, {statistics.median(client_cpu):.2f} % of a core "
               f"(median of the busy phases)")
        print(f"{a.program}: {a.cycles} cycles of quiet / busy phases, {a.windows} x 10 s windows measured per phase, "
              f"{a.browsers} pages in the busy phases ({who})")
        print("| | service CPU, % of a core (median of phases) | its loop thread | its web threads | frame-ready to "
              "snapshot p99, us (median of windows) | p50, us | capture to snapshot p99, ms | web connections open, max |")
        print("|---|---|---|---|---|---|---|---|")
        for name, ps in (("no page", quiet), (f"{a.browsers} pages", busy)):
            print(f"| {name} | {med(ps, 'cpu_pct'):.2f} | {med(ps, 'loop_cpu_pct'):.2f} | {med(ps, 'web_cpu_pct'):.2f} | "
                  f"{med(ps, 'ready_p99_us'):.0f} | {med(ps, 'ready_p50_us'):.0f} | "
                  f"{med(ps, 'capture_p99_ms'):.1f} | {max(p['connections_max'] for p in ps):.0f} |")
        # Neighbouring phases: each busy phase against the quiet one before it.
        d_cpu = [b["cpu_pct"] - q["cpu_pct"] for q, b in zip(quiet, busy)]
        d_loop = [b["loop_cpu_pct"] - q["loop_cpu_pct"] for q, b in zip(quiet, busy)]
        d_web = [b["web_cpu_pct"] - q["web_cpu_pct"] for q, b in zip(quiet, busy)]
        # The same per frame, scaled to 30 Hz: on a starved machine the
        # simulator draws fewer frames in some phases than in others, and the
        # box's CPU follows its frame rate, not only the pages.
        per30 = lambda p: p["cpu_pct"] / p["hz"] * 30.0 if p["hz"] > 0 else float("nan")  # noqa: E731
        d_cpu30 = [per30(b) - per30(q) for q, b in zip(quiet, busy)]
        r_p99 = [statistics.median(b["ready_p99_us"]) / statistics.median(q["ready_p99_us"]) for q, b in zip(quiet, busy)]
        r_p50 = [statistics.median(b["ready_p50_us"]) / statistics.median(q["ready_p50_us"]) for q, b in zip(quiet, busy)]
        print(f"CPU added by the pages: {med(busy, 'cpu_pct') - med(quiet, 'cpu_pct'):+.2f} % of a core (medians); "
              f"per cycle {', '.join(f'{d:+.2f}' for d in d_cpu)}, median {statistics.median(d_cpu):+.2f}; the loop "
              f"thread's per cycle {', '.join(f'{d:+.2f}' for d in d_loop)}, median {statistics.median(d_loop):+.2f}; "
              f"the web threads' median {statistics.median(d_web):+.2f}")
        print(f"CPU added by the pages at 30 Hz (each phase's CPU per frame x 30): per cycle "
              f"{', '.join(f'{d:+.2f}' for d in d_cpu30)}, median {statistics.median(d_cpu30):+.2f} % of a core")
        print(f"frame-ready to snapshot p99, busy / quiet: {med(busy, 'ready_p99_us') / med(quiet, 'ready_p99_us'):.3f} "
              f"(medians of the windows); per cycle {', '.join(f'{r:.2f}' for r in r_p99)}, median "
              f"{statistics.median(r_p99):.3f}; p50 per cycle median {statistics.median(r_p50):.3f}")
        print(f"connections refused as busy in the busy phases: {sum(p['refused_busy'] for p in busy):.0f}")
        print("requests per second per page (median of the busy phases): " +
              ", ".join(f"{k} {statistics.median(v):.2f}" for k, v in sorted(requests.items())))
        lat = sorted(v for p in busy for v in p["latencies_ms"])
        if lat:
            q = lambda f: lat[min(len(lat) - 1, int(f * len(lat)))]  # noqa: E731
            print(f"capture to pixels in the pages: p50 {q(0.5):.0f} ms, p99 {q(0.99):.0f} ms over {len(lat)} frames drawn")
        if chromium and a.pixels_seconds > 0:
            # Capture to pixels as one operator sees it: one page alone, its
            # chromium at the default priority (the busy phases' pages, niced
            # and four at once on the box's own two cores, draw late).
            for b in browsers:
                b.call("Page.navigate", url="about:blank")
            one = Browser(url, width=1400, height=1400, log_path=os.path.join(loop.work, "chromium-alone.log"))
            browsers.append(one)
            one.wait_for("Number(document.body.dataset.frames || 0) >= 3", 60)
            one.eval("window.tdh.latencies.length = 0")
            time.sleep(a.pixels_seconds)
            lat = sorted(one.eval("window.tdh.latencies") or [])
            if lat:
                q = lambda f: lat[min(len(lat) - 1, int(f * len(lat)))]  # noqa: E731
                print(f"capture to pixels, one page alone at nice 0: p50 {q(0.5):.0f} ms, p99 {q(0.99):.0f} ms over "
                      f"{len(lat)} frames drawn ({len(lat) / a.pixels_seconds:.1f} frames a second)")
        print(f"logs in {loop.work}")
    finally:
        conn.stop = True
        if clients.proc:
            clients.proc.kill()
            clients.proc.wait()
        for b in browsers:
            b.close()
        loop.close()


if __name__ == "__main__":
    main()
