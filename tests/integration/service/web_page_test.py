"""The operator page in a real browser (Debian's chromium, headless) against
a running loop (tdh-vision run with the true model + tdh-simplc tripout on
127.0.0.1): it waits for live data; the DOM shows the status in words and
register values equal to what tdh-regs reads in the same second; the
screenshot shows the camera image with overlay pixels on the pipe. The
screenshot is kept (path printed) for a person to look at."""
import os
import struct
import sys
import time
import zlib

from service_common import check, fail
from web_common import Loop, get_json
from headless_browser import Browser

PORT, WEB = 15478, 15479


def read_png(path):
    """(width, height, rows of RGBA bytes) of an 8-bit RGB/RGBA PNG (chromium's screenshots)."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        fail(f"{path}: not a PNG")
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack("!I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack("!IIBB", chunk[:10])
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + n
    if depth != 8 or colour not in (2, 6):
        fail(f"{path}: PNG depth {depth} colour type {colour} not read here")
    bpp = 4 if colour == 6 else 3
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if f == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 0xFF
        elif f == 2:
            for i in range(stride):
                line[i] = (line[i] + prev[i]) & 0xFF
        elif f == 3:
            for i in range(stride):
                line[i] = (line[i] + ((line[i - bpp] if i >= bpp else 0) + prev[i]) // 2) & 0xFF
        elif f == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b, c = prev[i], (prev[i - bpp] if i >= bpp else 0)
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 0xFF
        rows.append(line)
        prev = line
    return w, h, bpp, rows


def main():
    out_dir = os.environ.get("TDH_WEB_SCREENSHOT_DIR", "")
    loop = Loop(PORT, WEB)
    browser = None
    try:
        browser = Browser(f"http://127.0.0.1:{WEB}/", log_path=os.path.join(loop.work, "chromium.log"))
        frames = browser.wait_for("Number(document.body.dataset.frames || 0) >= 5 && "
                                  "window.tdh.lastOverlay && window.tdh.lastOverlay.pipe_found && "
                                  "document.querySelectorAll('#registers tbody tr').length > 30 && "
                                  "document.body.dataset.frames", 90)
        if frames is None:
            drawn = browser.eval("document.body.dataset.frames")
            state = browser.eval("document.getElementById('det-state').textContent")
            fail(f"the page shows live frames with the pipe found and the register table (frames drawn: {drawn}, "
                 f"detection: {state})")

        # Status in words, and register values equal to tdh-regs' in the same second.
        agreed = None
        for _ in range(10):
            t0 = time.time()
            dom = browser.eval("""(() => { const r = {}; for (const tr of document.querySelectorAll('#registers tbody tr.input'))
                                      r[tr.dataset.name] = Number(tr.dataset.code);
                                    return {regs: r, words: document.getElementById('status-words').textContent,
                                            fault: document.getElementById('fault-text').textContent,
                                            faultCode: Number(document.getElementById('fault-text').dataset.code)}; })()""")
            plc = loop.regs("status", "fault_code", "map_version", "calib_phase")
            if time.time() - t0 <= 1.0 and all(dom["regs"][n] == plc[n]["raw"] for n in plc):
                agreed = (dom, plc)
                break
            time.sleep(0.3)
        check(agreed is not None, "the DOM's status, fault_code, map_version and calib_phase equal tdh-regs' "
                                  "in the same second")
        dom, plc = agreed
        on = [b for b, v in plc["status"]["bits"].items() if v]
        check(all(b.replace("_", " ") in dom["words"] for b in on),
              f"the status word in words: {dom['words']!r} (tdh-regs: {', '.join(on)})")
        check(dom["faultCode"] == plc["fault_code"]["raw"] and
              (dom["fault"] == "no fault" if plc["fault_code"]["raw"] == 0 else
               plc["fault_code"]["enum"].lower().replace("_", " ") in dom["fault"].lower()),
              f"the fault in words: {dom['fault']!r}")

        # The screenshot: the camera image drawn, overlay pixels on the pipe.
        # Taken of a frame the page holds (its "hold this frame" box) that has
        # the gripper marker's epipolar pair (the marker hides behind the pipe
        # or the arm in some poses).
        shot = os.path.join(out_dir or loop.work, "web_page.png")
        drawn = ("window.tdh.lastOverlay && window.tdh.lastOverlay.pipe_found && "
                 "(window.tdh.lastOverlay.epipolar || []).length > 0 && "
                 "Number(document.getElementById('top').dataset.stands || 0) > 0")
        geo = None
        for _ in range(20):
            if not browser.wait_for(drawn, 30):
                break
            browser.eval("document.getElementById('hold').checked = true")
            time.sleep(0.4)  # a frame already on its way is drawn
            if not browser.eval(drawn):
                browser.eval("document.getElementById('hold').checked = false")
                continue
            g = browser.eval("""(() => { const box = id => { const r = document.getElementById(id).getBoundingClientRect();
                                                          return {x: r.left, y: r.top, w: r.width, h: r.height}; };
                                         const o = window.tdh.lastOverlay;
                                         return {left: box('cam-left'), right: box('cam-right'), top: box('top'),
                                                 topw: document.getElementById('top').width, iw: o.width, ih: o.height,
                                                 grab: o.sides.left.grab, edges: o.sides.left.edges, epi: o.epipolar[0],
                                                 frames: window.tdh.frames, dpr: window.devicePixelRatio}; })()""")
            browser.screenshot(shot)
            if browser.eval("window.tdh.frames") == g["frames"]:
                geo = g
                break
            browser.eval("document.getElementById('hold').checked = false")
        check(geo is not None, "a frame with the pipe, the gripper marker's epipolar pair and a racked stand drawn")
        status = get_json(WEB, "/api/status")
        print("screenshot:", shot)
        w, h, bpp, rows = read_png(shot)
        geo.update(geo["left"])
        s = geo["dpr"]
        x0, y0 = int(geo["x"] * s), int(geo["y"] * s)
        cw, ch = int(geo["w"] * s), int(geo["h"] * s)
        grey, levels = 0, set()
        for y in range(y0 + 2, y0 + ch - 2, 7):
            for x in range(x0 + 2, x0 + cw - 2, 7):
                r, g, b = rows[y][x * bpp:x * bpp + 3]
                if max(r, g, b) - min(r, g, b) < 12:
                    grey += 1
                    levels.add(r // 16)
        check(len(levels) >= 5, f"the left camera image is drawn ({grey} grey samples in {len(levels)} of 16 levels)")
        gx = x0 + int(geo["grab"][0] / geo["iw"] * cw)
        gy = y0 + int(geo["grab"][1] / geo["ih"] * ch)

        def coloured(xa, xb, ya, yb):
            n = 0
            for y in range(max(ya, y0), min(yb, y0 + ch)):
                for x in range(max(xa, x0), min(xb, x0 + cw)):
                    r, g, b = rows[y][x * bpp:x * bpp + 3]
                    n += max(r, g, b) - min(r, g, b) > 90
            return n
        near = coloured(gx - 25, gx + 25, gy - 25, gy + 25)
        far = coloured(x0, x0 + 50, y0, y0 + 50) + coloured(x0 + cw - 50, x0 + cw, y0 + ch - 50, y0 + ch)
        check(near >= 60, f"overlay pixels at the pipe's grab point ({near} coloured pixels around ({gx}, {gy}))")
        check(far <= near // 10, f"and not in the image's corners ({far})")

        def colour_near(box, px, py, want, tol=40, reach=2):
            """Whether a pixel of colour `want` lies within `reach` screen pixels of image pixel (px, py) of `box`."""
            sx, sy = int(box["x"] * s + px / geo["iw"] * box["w"] * s), int(box["y"] * s + py / geo["ih"] * box["h"] * s)
            for y in range(sy - reach, sy + reach + 1):
                for x in range(sx - reach, sx + reach + 1):
                    if 0 <= y < h and 0 <= x < w and all(abs(a - b) <= tol for a, b in zip(rows[y][x * bpp:x * bpp + 3], want)):
                        return True
            return False
        # The band edges the detector measured, in the edge colour (#ffd23f) where it measured them.
        pts = [p for e in geo["edges"] for p in e]
        on = sum(colour_near(geo["left"], x, y, (255, 210, 63)) for x, y in pts)
        check(len(pts) >= 40 and on >= 0.9 * len(pts),
              f"the detector's band edges drawn in the edge colour: {on} of {len(pts)} measured points")
        # The epipolar line (#ff8c1a) through the right image, and the marker's diamonds in both.
        line = [p for p in geo["epi"]["line_right"] if 5 < p[0] < geo["iw"] - 5 and 5 < p[1] < geo["ih"] - 5]
        on = sum(colour_near(geo["right"], x, y, (255, 140, 26), reach=3) for x, y in line)
        check(len(line) >= 10 and on >= 0.6 * len(line),
              f"the marker's epipolar line drawn across the right image: {on} of {len(line)} points (dashed)")
        mx, my = geo["epi"]["left"]
        check(any(colour_near(geo["left"], mx + dx, my + dy, (255, 140, 26)) for dx, dy in ((7, 0), (-7, 0), (0, 7), (0, -7))),
              f"the marker's point in the left image at ({mx:.0f}, {my:.0f})")
        text = browser.eval("document.getElementById('det-epipolar').textContent")
        check(text.endswith("px (gripper marker)"), f"the epipolar residual beside the images: {text!r}")
        # The top view: a racked stand drawn (#d9a066) where the detector saw it.
        top, k = geo["top"], geo["top"]["w"] / 3.2
        st = status["stands"][0]
        tx, ty = top["x"] + top["w"] / 2 + st["x_m"] * k, top["y"] + top["h"] - (30 + st["y_m"] * geo["topw"] / 3.2) * top["h"] / geo["topw"]
        found = any(all(abs(a - b) <= 40 for a, b in zip(rows[int(ty * s) + dy][(int(tx * s) + dx) * bpp:(int(tx * s) + dx) * bpp + 3], (217, 160, 102)))
                    for dy in range(-6, 7) for dx in range(-6, 7))
        check(found, f"the top view draws the racked stand at ({st['x_m']:.2f}, {st['y_m']:.2f}) m")
        # The calibration card: its error map, empty with a reason before any calibration of this run.
        note = browser.eval("document.querySelector('#calib-map text') ? document.querySelector('#calib-map text').textContent : ''")
        check(note == "no calibration since the box started" and
              browser.eval("document.querySelectorAll('#calib-map circle').length") == 0,
              f"the error map says why it is empty: {note!r}")
    finally:
        if browser:
            browser.close()
        loop.close()


if __name__ == "__main__":
    sys.exit(main())
