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
from web_common import Loop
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
        check(frames is not None, "the page shows live frames with the pipe found and the register table")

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
        geo = browser.eval("""(() => { const c = document.getElementById('cam-left').getBoundingClientRect();
                                       const o = window.tdh.lastOverlay;
                                       return {x: c.left, y: c.top, w: c.width, h: c.height, iw: o.width, ih: o.height,
                                               grab: o.sides.left.grab, dpr: window.devicePixelRatio}; })()""")
        shot = os.path.join(out_dir or loop.work, "web_page.png")
        browser.screenshot(shot)
        print("screenshot:", shot)
        w, h, bpp, rows = read_png(shot)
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
    finally:
        if browser:
            browser.close()
        loop.close()


if __name__ == "__main__":
    sys.exit(main())
