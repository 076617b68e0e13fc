"""The box's web page, JSON API and /metrics against a running loop
(tdh-vision run with the true model + tdh-simplc tripout on 127.0.0.1),
checked by a plain HTTP client: values equal to what the PLC reads with
tdh-regs, Prometheus text a scraper accepts, the images behind the access
token, refusals with their status and counters, and the loop unharmed."""
import email.parser
import email.policy
import json
import os
import re
import socket
import time

import yaml

from service_common import check, fail
from web_common import Loop, get, get_json, wait_until

PORT, WEB = 15476, 15477
TOKEN = "rig-floor-7"
SAMPLE = re.compile(r'^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})? (-?[0-9.eE+-]+|NaN|\+Inf|-Inf)$')


def metrics():
    status, headers, body = get(WEB, "/metrics")
    if status != 200 or not headers["content-type"].startswith("text/plain; version=0.0.4"):
        fail(f"/metrics: {status} {headers.get('content-type')}")
    types, samples = {}, {}
    for line in body.decode().splitlines():
        if line.startswith("# TYPE "):
            _, _, name, kind = line.split(" ", 3)
            types[name] = kind
        elif line.startswith("#") or not line:
            continue
        else:
            m = SAMPLE.match(line)
            if not m:
                fail(f"/metrics: not a sample line: {line!r}")
            samples[m.group(1) + (m.group(2) or "")] = float(m.group(3))
    for key in samples:
        base = re.sub(r"(_bucket|_sum|_count)$", "", key.split("{")[0])
        if key.split("{")[0] not in types and base not in types:
            fail(f"/metrics: {key} has no # TYPE")
    return types, samples


def same_second(loop, names):
    """The web page's register codes and tdh-regs' raw codes, read within one
    second of each other, until they agree (a status bit may change between
    the two reads on a loaded machine). Returns the last pair."""
    for _ in range(10):
        t0 = time.time()
        web = {e["name"]: e for e in get_json(WEB, "/api/registers")["input"]}
        plc = loop.regs(*names)
        if time.time() - t0 <= 1.0 and all(web[n]["code"] == plc[n]["raw"] for n in names):
            return web, plc, True
    return web, plc, False


def main():
    loop = Loop(PORT, WEB, token=TOKEN)
    try:
        # The page and its files come from the box itself: nothing from the internet.
        for path, kind in (("/", "text/html"), ("/app.js", "text/javascript"), ("/style.css", "text/css")):
            status, headers, body = get(WEB, path)
            check(status == 200 and headers["content-type"].startswith(kind), f"GET {path}: 200 {kind}")
            check(b"https://" not in body and b"http://" not in body, f"{path} loads nothing from elsewhere")
        check(b'id="cam-left"' in get(WEB, "/")[2], "the page has the live camera view")

        # Figures are open; images need the token.
        st = get_json(WEB, "/api/status")
        check(st["status_bits"][0]["name"] == "online" and st["status_bits"][0]["on"], "/api/status: online, in words")
        check(st["fault"]["name"] in ("NONE", "PLC_LINK_LOST", "ENCODER_STALE", "CAMERAS_LOST"),
              f"/api/status: fault in words ({st['fault']['name']}: {st['fault']['description']})")
        web, plc, ok = same_second(loop, ["status", "fault_code", "map_version", "calib_phase"])
        check(ok, "/api/registers: status, fault_code, map_version, calib_phase equal to tdh-regs' in the same second "
                  + str({n: (web[n]["code"], plc[n]["raw"]) for n in plc}))
        regs = get_json(WEB, "/api/registers")
        check(len(regs["input"]) >= 30 and len(regs["holding"]) >= 8,
              f"/api/registers: every entry of both blocks ({len(regs['input'])} input, {len(regs['holding'])} holding)")
        # Compared within the agreeing pair: a fresh read may already show
        # the next fault (the PLC link comes up during the first seconds).
        check(web["fault_code"]["text"] == plc["fault_code"]["enum"],
              "/api/registers: enumerations by name, as tdh-regs names them")

        status, headers, _ = get(WEB, "/api/image?side=left")
        check(status == 401 and headers.get("www-authenticate") == "Bearer", "image without the token: 401")
        status, _, _ = get(WEB, "/api/image?side=left&token=wrong")
        check(status == 401, "image with a wrong token: 401")

        # Live: the first image requests start the frame hand-over (10 Hz at most).
        def live_pipe():
            get(WEB, f"/api/image?side=left&token={TOKEN}")
            lv = get_json(WEB, f"/api/live?token={TOKEN}")
            return lv if lv.get("frame") is not None and lv.get("pipe_found") else None
        lv = wait_until(live_pipe, 40, 0.1)
        check(lv is not None, "/api/live: a frame with the pipe found")
        check(len(lv["sides"]["left"]["axis"]) >= 2 and len(lv["sides"]["right"]["axis"]) >= 2 and
              len(lv["sides"]["left"]["edges"]) == 2 and "grab" in lv["sides"]["right"],
              "/api/live: fitted axis, band edges and grab point in both images")
        # The band edges are the detector's own: on the rows it measured, each
        # within a few pixels of the silhouette the fitted axis predicts.
        for side in ("left", "right"):
            o = lv["sides"][side]
            sil = [sorted(line, key=lambda p: p[1]) for line in o["silhouette"]]
            offs = []
            for edge in o["edges"]:
                for x, y in edge:
                    best = 1e9
                    for line in sil:
                        for (xa, ya), (xb, yb) in zip(line, line[1:]):
                            if ya <= y <= yb and yb > ya:
                                best = min(best, abs(x - (xa + (xb - xa) * (y - ya) / (yb - ya))))
                    offs.append(best)
            offs.sort()
            check(len(offs) >= 40 and offs[len(offs) // 2] < 1.5 and offs[int(len(offs) * 0.9)] < 3.0,
                  f"/api/live: the {side} image's band edges as the detector measured them ({len(offs)} points, "
                  f"{offs[len(offs) // 2]:.2f} px median from the axis' silhouette)")

        # The epipolar residual of the point pair the box finds in both images
        # (the gripper marker), with its epipolar line in the right image.
        def with_marker():
            get(WEB, f"/api/image?side=left&token={TOKEN}")
            v = get_json(WEB, f"/api/live?token={TOKEN}")
            return v if v.get("epipolar") else None
        lm = wait_until(with_marker, 30, 0.1)
        check(lm is not None, "/api/live: the gripper marker's epipolar pair within 30 s")
        e = lm["epipolar"][0]
        check(e["what"] == "gripper marker" and len(e["line_right"]) >= 10 and e["residual_px"] < 1.5 and
              abs(lm["epipolar_px"] - e["residual_px"]) < 0.01,
              f"the marker's epipolar line in the right image and its residual {e['residual_px']:.2f} px (true model)")
        # The line's distance from the right point is the residual (ideal and
        # observed pixels differ by the distortion only, < 2 px here).
        (xr, yr), line = e["right"], e["line_right"]
        d = min(abs(yr - (ya + (yb - ya) * (xr - xa) / (xb - xa))) for (xa, ya), (xb, yb) in zip(line, line[1:])
                if xa <= xr <= xb)
        check(d < e["residual_px"] + 0.5, f"the right marker lies {d:.2f} px from the line drawn")

        # The stands racked beside the workspace where the detector sees them:
        # the default world's 73 mm stand at (-0.62, 2.10).
        def stand():
            return [p for p in get_json(WEB, "/api/status")["stands"]
                    if abs(p["x_m"] + 0.62) < 0.03 and abs(p["y_m"] - 2.10) < 0.03] or None
        st = wait_until(stand, 20, 0.5)
        check(st is not None, f"/api/status: the racked stand at (-0.62, 2.10) seen ({st})")

        gx, gy = lv["sides"]["left"]["grab"]
        check(0 <= gx < lv["width"] and 0 <= gy < lv["height"],
              f"grab point inside the left image ({gx:.0f}, {gy:.0f} of {lv['width']}x{lv['height']})")
        status, headers, jpeg = get(WEB, f"/api/image?side=right&frame={lv['frame']}",
                                    headers={"Authorization": f"Bearer {TOKEN}"})
        check(status == 200 and headers["content-type"] == "image/jpeg" and jpeg[:2] == b"\xff\xd8",
              f"image with the token (Bearer): 200 image/jpeg, {len(jpeg)} bytes")
        sof = jpeg.find(b"\xff\xc0")
        h, w = int.from_bytes(jpeg[sof + 5:sof + 7], "big"), int.from_bytes(jpeg[sof + 7:sof + 9], "big")
        check((w, h) == (lv["width"], lv["height"]), f"the JPEG is the camera's size ({w}x{h})")
        ids = set()
        t0 = time.time()
        while time.time() - t0 < 2.0:
            ids.add(get_json(WEB, f"/api/live?token={TOKEN}")["frame"])
            time.sleep(0.02)
        check(len(ids) <= 21, f"at most 10 frames a second reach the page ({len(ids)} in 2 s, polled at ~50 Hz)")
        # The page's way: ?after= the frame it has drawn is answered with the
        # next frame handed over, as soon as it is (one request a frame).
        have = get_json(WEB, f"/api/live?token={TOKEN}")["frame"]
        waits, nxt = [], None
        for _ in range(5):
            t0 = time.time()
            nxt = get_json(WEB, f"/api/live?after={have}&token={TOKEN}")
            waits.append(time.time() - t0)
            check(nxt["frame"] is not None and nxt["frame"] > have,
                  f"/api/live?after={have}: a newer frame ({nxt['frame']})")
            have = nxt["frame"]
        waits.sort()
        check(waits[2] > 0.03 and waits[-1] < 0.5 and nxt["age_s"] < 0.1,
              f"... answered when the box hands it over: waits {', '.join(f'{w * 1e3:.0f}' for w in waits)} ms "
              f"(frames at most 10 a second), the frame {nxt['age_s'] * 1e3:.0f} ms old")
        status, _, _ = get(WEB, f"/api/live?after=x&token={TOKEN}")
        check(status == 400, f"/api/live?after=x: {status}")
        # Both images in one JPEG, left above right: the page's one request a frame.
        status, headers, pair = get(WEB, f"/api/image?side=pair&frame={have}&token={TOKEN}")
        sof = pair.find(b"\xff\xc0")
        h, w = int.from_bytes(pair[sof + 5:sof + 7], "big"), int.from_bytes(pair[sof + 7:sof + 9], "big")
        check(status == 200 and headers["content-type"] == "image/jpeg" and (w, h) == (lv["width"], 2 * lv["height"]),
              f"/api/image?side=pair: {status}, both images in one JPEG ({w}x{h})")
        status, _, _ = get(WEB, f"/api/image?side=top&token={TOKEN}")
        check(status == 400, f"/api/image?side=top: {status}")
        # The page's one request a frame: ?image=pair answers the next frame's
        # overlays and its pair JPEG together, multipart/form-data, read here
        # by Python's own MIME parser.
        status, headers, body = get(WEB, f"/api/live?image=pair&after={have}&token={TOKEN}")
        ctype = headers.get("content-type", "")
        check(status == 200 and ctype.startswith("multipart/form-data; boundary="),
              f"/api/live?image=pair: {status} {ctype}")
        msg = email.parser.BytesParser(policy=email.policy.default).parsebytes(
            b"Content-Type: " + ctype.encode() + b"\r\n\r\n" + body)
        parts = {p.get_param("name", header="content-disposition"): p for p in msg.iter_parts()}
        check(sorted(parts) == ["image", "overlay"], f"/api/live?image=pair: parts {sorted(parts)}")
        ov = json.loads(parts["overlay"].get_content())
        jpeg = parts["image"].get_payload(decode=True)
        sof = jpeg.find(b"\xff\xc0")
        h, w = int.from_bytes(jpeg[sof + 5:sof + 7], "big"), int.from_bytes(jpeg[sof + 7:sof + 9], "big")
        check(ov["frame"] > have and "sides" in ov and parts["image"].get_content_type() == "image/jpeg"
              and jpeg[:2] == b"\xff\xd8" and (w, h) == (lv["width"], 2 * lv["height"]),
              f"... the overlays of frame {ov['frame']} (newer than {have}) and its pair JPEG ({w}x{h}, {len(jpeg)} bytes)")
        status, headers, pair = get(WEB, f"/api/image?side=pair&frame={ov['frame']}&token={TOKEN}")
        check(status == 200 and pair == jpeg, "... the same JPEG as /api/image?side=pair of that frame")
        status, _, _ = get(WEB, "/api/live?image=pair&token=wrong")
        check(status == 401, f"/api/live?image=pair without the token: {status}")
        status, _, _ = get(WEB, f"/api/live?image=left&token={TOKEN}")
        check(status == 400, f"/api/live?image=left: {status}")

        # Calibration and log.
        cal = get_json(WEB, "/api/calibration")
        check(cal["phase"] == "IDLE" and cal["method"] == "refined", f"/api/calibration: phase {cal['phase']}, "
                                                                    f"active model {cal['method']}")
        check(cal["error_map"] is None, "/api/calibration: no error map before a calibration in this run")
        log = get_json(WEB, "/api/log")["lines"]
        check(any("tdh-vision run: ready" in l for l in log), f"/api/log: the event log ({len(log)} lines)")

        # /metrics: a scrape, then one a second later.
        types, m1 = metrics()
        check(types.get("tdh_frames_total") == "counter" and types.get("tdh_frame_ready_to_snapshot_seconds") ==
              "histogram", "/metrics: counters and histograms typed")
        time.sleep(1.0)
        _, m2 = metrics()
        check(m2["tdh_frames_total"] - m1["tdh_frames_total"] >= 5,
              f"tdh_frames_total counts frames ({m2['tdh_frames_total'] - m1['tdh_frames_total']:.0f} in 1 s)")
        check(m2["tdh_results_total"] > 0, f"tdh_results_total {m2['tdh_results_total']:.0f}")
        buckets = sorted(((float(k.split('le="')[1].rstrip('"}')) if "+Inf" not in k else float("inf")), v)
                         for k, v in m2.items() if k.startswith("tdh_capture_to_snapshot_seconds_bucket"))
        check(all(b[1] <= c[1] for b, c in zip(buckets, buckets[1:])) and
              buckets[-1][1] == m2["tdh_capture_to_snapshot_seconds_count"],
              "latency histogram: cumulative buckets, +Inf equals _count")
        check(0.0 < m2["tdh_detection_rate"] <= 1.0, f"tdh_detection_rate {m2['tdh_detection_rate']:.2f}")

        # Bad input: refused with the right status, counted, the loop unharmed.
        status, _, _ = get(WEB, "/etc/passwd")
        check(status == 404, "unknown path: 404")
        status, headers, _ = get(WEB, "/api/status", method="POST", body=b"{}")
        check(status == 405 and headers.get("allow") == "GET, HEAD", "POST: 405, the page is read-only")
        status, _, _ = get(WEB, "/api/status", headers={"X-Junk": "a" * 20000})
        check(status == 431, "oversized headers: 431")
        with open(loop.config) as f:
            limit = yaml.safe_load(f)["web"]["max_clients"]
        flood = []
        for _ in range(limit + 8):
            s = socket.create_connection(("127.0.0.1", WEB))
            flood.append(s)
        # Under ThreadSanitizer (scripts/test.sh --tsan sets TDH_UNDER_TSAN) the
        # server runs 5-15 times slower: "at once" is given that much longer.
        slow = 10.0 if os.environ.get("TDH_UNDER_TSAN") else 1.0
        time.sleep(0.3 * slow)
        refused = 0
        for s in flood:
            s.settimeout(0.2 * slow)
            try:
                if s.recv(64).startswith(b"HTTP/1.1 503"):
                    refused += 1
            except socket.timeout:
                pass
        check(refused >= 4, f"{limit + 8} silent connections at once: {refused} refused 503 at once "
                            f"({limit} served at most)")
        for s in flood:
            s.close()
        time.sleep(0.3)
        _, m3 = metrics()
        for reason, least in (("not_found", 1), ("method_not_allowed", 1), ("header_too_large", 1), ("busy", 4),
                              ("unauthorized", 2)):
            v = m3[f'tdh_web_refused_total{{reason="{reason}"}}']
            check(v >= least, f"refusals counted: {reason} {v:.0f}")
        time.sleep(1.0)
        _, m4 = metrics()
        check(m4["tdh_frames_total"] - m3["tdh_frames_total"] >= 5, "the loop keeps processing frames meanwhile")
        check(loop.regs("status")["status"]["bits"]["online"], "the PLC still reads the box online")
    finally:
        loop.close()


if __name__ == "__main__":
    main()
