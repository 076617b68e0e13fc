"""N operator pages without a browser: each fetches exactly what the page's
script (app/service/web/static/app.js) fetches, at the page's cadence, so
that the box's cost of open pages can be measured without the browsers'
own CPU on the box's cores (on a rig the pages run on other computers).

What one page does, as app.js does it:
  - the live view: GET /api/live?image=pair&after=ID of the frame drawn (the
    box answers when it hands over a newer one, within a second, with the
    overlays and that frame pair's JPEG in one multipart answer); when the
    answer names a frame the page has not drawn, two animation frames (the
    paint, emulated as the second 60 Hz tick), then at once the next
    /api/live; when it names the frame already drawn, at once again; a newer
    frame without its image (JSON only): /api/image?side=pair&frame=ID; no
    frame yet or an error: again in 100 ms;
  - pollers, each waiting its period after its answer: /api/status 500 ms,
    /api/registers 500 ms, /api/calibration 1000 ms (?map=ID once it has the
    error map), /api/log 2000 ms, /api/imagelog 3000 ms, /api/trends 5000 ms.
Each page keeps at most 6 keep-alive connections to the box, as Chromium
does per host (a request waits for a free one), and sends Chromium's
request headers. Responses are read whole; the JSON of /api/live (the
multipart answer's "overlay" part) and /api/calibration is parsed (the
client needs the frame id, its age and the error map's id), the rest is not.

Run: page_client.py --port P --pages 4. It runs until SIGTERM or SIGINT,
then prints one JSON line to stdout: requests per path, errors, seconds run,
and its own CPU seconds."""
import argparse
import http.client
import json
import os
import resource
import signal
import sys
import threading
import time

HEADERS = {
    "Connection": "keep-alive",
    "sec-ch-ua": '"Chromium";v="120", "Not?A_Brand";v="8"',
    "sec-ch-ua-mobile": "?0",
    "User-Agent": "Mozilla/5.0 (X11; Linux x86_64) AppleWebKit/537.36 (KHTML, like Gecko) HeadlessChrome/120.0.0.0 "
                  "Safari/537.36",
    "sec-ch-ua-platform": '"Linux"',
    "Accept": "*/*",
    "Sec-Fetch-Site": "same-origin",
    "Sec-Fetch-Mode": "cors",
    "Sec-Fetch-Dest": "empty",
    "Accept-Encoding": "gzip, deflate, br",
    "Accept-Language": "en-US,en;q=0.9",
}
POLLS = [("/api/status", 0.5), ("/api/registers", 0.5), ("/api/calibration", 1.0), ("/api/log", 2.0),
         ("/api/imagelog", 3.0), ("/api/trends", 5.0)]
MAX_CONNECTIONS = 6  # Chromium's per host


def form_parts(body, ctype):
    """{name: bytes} of a multipart/form-data answer."""
    boundary = ctype.split("boundary=", 1)[1].strip().encode()
    parts = {}
    for chunk in body.split(b"--" + boundary)[1:]:
        if chunk.startswith(b"--"):
            break
        head, _, data = chunk.partition(b"\r\n\r\n")
        name = head.split(b'name="', 1)[1].split(b'"', 1)[0].decode()
        parts[name] = data[:-2] if data.endswith(b"\r\n") else data
    return parts


class Pool:
    """One page's keep-alive connections: at most 6, a request waits for a free one."""

    def __init__(self, port, stop):
        self.port, self.stop = port, stop
        self.idle, self.count = [], 0
        self.cv = threading.Condition()
        self.headers = dict(HEADERS, Host=f"127.0.0.1:{port}", Referer=f"http://127.0.0.1:{port}/")

    def _take(self):
        with self.cv:
            while not self.idle and self.count >= MAX_CONNECTIONS:
                self.cv.wait(0.2)
            if self.idle:
                return self.idle.pop()
            self.count += 1
        return http.client.HTTPConnection("127.0.0.1", self.port, timeout=10)

    def _give(self, c, ok):
        with self.cv:
            if ok:
                self.idle.append(c)
            else:
                c.close()
                self.count -= 1
            self.cv.notify()

    def get(self, path):
        """(status, body, content type); one retry on a fresh connection when the box had
        closed an idle one (keep_alive_s), as a browser does."""
        for attempt in (0, 1):
            c = self._take()
            try:
                c.request("GET", path, headers=self.headers)
                r = c.getresponse()
                body = r.read()
                self._give(c, not r.will_close)
                return r.status, body, r.getheader("Content-Type", "")
            except (http.client.HTTPException, OSError):
                self._give(c, False)
                if attempt or self.stop.is_set():
                    raise
        raise OSError("unreachable")


class Page:
    def __init__(self, port, stop, counts, lock):
        self.pool, self.stop, self.counts, self.lock = Pool(port, stop), stop, counts, lock
        self.errors = 0
        self.frames = 0
        self.map_id = None

    def fetch(self, path):
        """(body, content type); the body is None on an error."""
        key = path.split("?", 1)[0]
        if key == "/api/image":
            key += "?side=" + path.split("side=", 1)[1].split("&", 1)[0]
        try:
            status, body, ctype = self.pool.get(path)
        except (http.client.HTTPException, OSError):
            with self.lock:
                self.errors += 1
            return None, ""
        with self.lock:
            self.counts[key] = self.counts.get(key, 0) + 1
            if status != 200:
                self.errors += 1
        return (body if status == 200 else None), ctype

    def sleep_until(self, t):
        self.stop.wait(max(0.0, t - time.monotonic()))

    def poll(self, path, period):
        while not self.stop.is_set():
            p = path
            if path == "/api/calibration" and self.map_id is not None:
                p += f"?map={self.map_id}"
            body, _ = self.fetch(p)
            if body and path == "/api/calibration":
                try:
                    m = json.loads(body).get("error_map")
                    if m and "points" in m:
                        self.map_id = m["id"]
                except ValueError:
                    pass
            self.stop.wait(period)

    def live(self):
        last = None
        while not self.stop.is_set():
            t0 = time.monotonic()
            wake = t0 + 0.1
            body, ctype = self.fetch("/api/live?image=pair&after=" + ("" if last is None else str(last)))
            ov, jpeg = None, None
            if body:
                try:
                    parts = form_parts(body, ctype) if ctype.startswith("multipart/form-data") else {"overlay": body}
                    ov, jpeg = json.loads(parts["overlay"]), parts.get("image")
                except (ValueError, KeyError, IndexError):
                    ov = None
            if ov and ov.get("frame") is not None and ov["frame"] != last:
                if jpeg is None:  # a newer frame without its image
                    jpeg, _ = self.fetch(f"/api/image?side=pair&frame={ov['frame']}")
                if jpeg:
                    # Drawn, then the second animation frame (60 Hz) after it.
                    now = time.monotonic()
                    self.sleep_until(now + (1 / 60.0 - now % (1 / 60.0)) + 1 / 60.0)
                    wake = time.monotonic()
                    last = ov["frame"]
                    self.frames += 1
            elif ov and ov.get("frame") is not None:
                wake = time.monotonic()
            self.sleep_until(wake)

    def threads(self):
        return [threading.Thread(target=self.live, daemon=True)] + \
               [threading.Thread(target=self.poll, args=pp, daemon=True) for pp in POLLS]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--pages", type=int, default=4)
    a = ap.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    counts, lock = {}, threading.Lock()
    pages = [Page(a.port, stop, counts, lock) for _ in range(a.pages)]
    t0 = time.monotonic()
    threads = [t for p in pages for t in p.threads()]
    for t in threads:
        t.start()
    while not stop.is_set():
        stop.wait(1.0)
    t1 = time.monotonic()
    for t in threads:
        t.join(timeout=12)
    ru = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"seconds": t1 - t0, "requests": counts, "errors": sum(p.errors for p in pages),
                      "frames": sum(p.frames for p in pages), "cpu_s": ru.ru_utime + ru.ru_stime}), flush=True)
    sys.exit(0)


if __name__ == "__main__":
    main()
