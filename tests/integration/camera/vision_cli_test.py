#!/usr/bin/python3
"""Runs the real `tdh-vision locate` and `tdh-vision leds` on PNG pairs that
the camera simulator rendered (tdh_test_render_pairs) and checks what a user
relies on: the --json fields of issue 5, the grab point against the world's
truth, exit status 0 with a result (found or not) and 2 on bad input, and a
clear message (not a crash) on broken files.

usage: vision_cli_test.py TDH_VISION RENDER_PAIRS
"""
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

VISION, RENDER = sys.argv[1], sys.argv[2]
failures = []


def check(cond, what):
    print(("ok:   " if cond else "FAIL: ") + what)
    if not cond:
        failures.append(what)


def run(*args):
    p = subprocess.run([VISION, *args], capture_output=True, text=True, timeout=60)
    # A crash (signal) shows as a negative return code.
    return p.returncode, p.stdout, p.stderr


def locate(d, scene, *extra, left=None, right=None, model=None):
    return run("locate", "--model", model or os.path.join(d, "model.yaml"),
               "--left", left or os.path.join(d, scene + "_left.png"),
               "--right", right or os.path.join(d, scene + "_right.png"), "--json", *extra)


def leds(d, scene, left=None, right=None):
    return run("leds", "--left", left or os.path.join(d, scene + "_left.png"),
               "--right", right or os.path.join(d, scene + "_right.png"), "--json")


def dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def parse(out, what):
    try:
        return json.loads(out)
    except ValueError:
        check(False, "%s prints one JSON object (got %r)" % (what, out[:200]))
        return {}


def check_found(d, truth, scene, *extra):
    t = truth[scene]
    rc, out, err = locate(d, scene, "--theta1", repr(t["theta1_rad"]), *extra)
    check(rc == 0, "locate %s exits 0 (got %d, %s)" % (scene, rc, err.strip()))
    j = parse(out, "locate " + scene)
    check(j.get("pipe_found") is True, "locate %s: pipe_found true (reason %r)" % (scene, j.get("reason")))
    if not j.get("pipe_found"):
        return j
    e = dist(j["grab_point_m"], t["grab_point_m"])
    check(e < 0.01, "locate %s: grab_point_m within 1 cm of the truth (%.1f mm)" % (scene, e * 1e3))
    check(abs(j["grab_point_m"][2]) < 1e-9, "locate %s: grab point on the plane z0 = 0" % scene)
    check(len(j["axis_point_m"]) == 3, "locate %s: axis_point_m has 3 numbers" % scene)
    a = j["axis_direction"]
    check(abs(dist(a, [0, 0, 0]) - 1.0) < 1e-6, "locate %s: axis_direction is a unit vector" % scene)
    cosang = sum(x * y for x, y in zip(a, t["axis_direction"]))
    check(cosang > math.cos(0.01), "locate %s: axis within 10 mrad of the truth (%.2f mrad)"
          % (scene, math.acos(min(1.0, cosang)) * 1e3))
    # The axis point lies on the axis through the grab point.
    g, p = j["grab_point_m"], j["axis_point_m"]
    off = [pi - gi for pi, gi in zip(p, g)]
    along = sum(o * ai for o, ai in zip(off, a))
    perp = dist(off, [along * ai for ai in a])
    check(perp < 1e-6, "locate %s: axis_point_m lies on the axis (%.2g m off)" % (scene, perp))
    jt = j["joints"]
    check(set(jt) >= {"theta1_rad", "d2_m", "theta3_rad", "reachable"}, "locate %s: joints has the four keys" % scene)
    check(jt["reachable"] is True, "locate %s: the grab point is reachable" % scene)
    # Forward kinematics of the set-points gives the grab point back (a3 = 1 m, default geometry).
    t1, d2, t3 = jt["theta1_rad"], jt["d2_m"], jt["theta3_rad"]
    x = math.cos(t1) * math.cos(t3) - math.sin(t1) * (d2 - math.sin(t3))
    y = math.sin(t1) * math.cos(t3) + math.cos(t1) * (d2 - math.sin(t3))
    check(dist([x, y], g[:2]) < 1e-6, "locate %s: FK(joints) is the grab point" % scene)
    check(0.7 <= j["confidence"] <= 1.0, "locate %s: confidence %.2f in [0.7, 1]" % (scene, j["confidence"]))
    check("reason" not in j, "locate %s: no reason when found" % scene)
    return j


def check_no_pipe(d, scene, needle, *extra, **kw):
    rc, out, err = locate(d, scene, *extra, **kw)
    check(rc == 0, "locate %s exits 0 with a result (got %d, %s)" % (scene, rc, err.strip()))
    j = parse(out, "locate " + scene)
    check(j.get("pipe_found") is False, "locate %s: pipe_found false" % scene)
    check(bool(j.get("reason")) and needle in j["reason"], "locate %s: reason names %r (%r)" % (scene, needle, j.get("reason")))
    check(j.get("grab_point_m") is None and j.get("joints", {}).get("reachable") is False,
          "locate %s: no grab point and not reachable" % scene)


def write_png(path, width, height, data=True):
    """A grey 8-bit PNG of the given size; with data=False only its header
    and an empty image data chunk (what a file declaring a huge size needs)."""
    def chunk(kind, body):
        c = kind + body
        return struct.pack(">I", len(body)) + c + struct.pack(">I", zlib.crc32(c) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    raw = b"".join(b"\x00" + b"\x80" * width for _ in range(height)) if data else b""
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def check_bad_input(what, rc, err, *needles):
    check(rc == 2, "%s exits 2 (got %d)" % (what, rc))
    for n in needles:
        check(n in err, "%s: message names %r (%s)" % (what, n, err.strip()))


def main():
    d = tempfile.mkdtemp(prefix="tdh_vision_cli_")
    try:
        p = subprocess.run([RENDER, d], capture_output=True, text=True, timeout=60)
        check(p.returncode == 0, "renderer writes the PNG pairs (%s)" % p.stderr.strip())
        if p.returncode != 0:
            return
        with open(os.path.join(d, "truth.json")) as f:
            truth = json.load(f)

        # Found: at theta1 = 0 and with the torso turned.
        j0 = check_found(d, truth, "pipe")
        check_found(d, truth, "pipe_turned")
        # The plane height moves the grab point along the axis.
        rc, out, _ = locate(d, "pipe", "--plane-height", "0.25")
        j = parse(out, "locate --plane-height")
        check(rc == 0 and j.get("pipe_found") is True and abs(j["grab_point_m"][2] - 0.25) < 1e-9,
              "locate --plane-height 0.25: grab point at z0 = 0.25")
        # A colour image is converted, not refused.
        if j0.get("pipe_found"):
            rc, out, _ = locate(d, "colour")
            j = parse(out, "locate colour")
            check(rc == 0 and j.get("pipe_found") is True and dist(j["grab_point_m"], j0["grab_point_m"]) < 1e-3,
                  "locate colour (BGR left image): converted, same grab point")

        # The job's size and the box's own configuration: a 73 mm pipe is no
        # pipe of 88.9 mm, whether the size comes from --pipe-diameter (as the
        # PLC writes pipe_diameter) or from the vision.yaml's detect.pipe.
        check_no_pipe(d, "pipe", "no pipe of 88.9 mm: the pipe in the workspace measures 73.", "--pipe-diameter", "0.0889")
        job = os.path.join(d, "job.yaml")
        with open(job, "w") as f:
            f.write("detect:\n  pipe:\n    diameter_m: 0.0889\n")
        check_no_pipe(d, "pipe", "no pipe of 88.9 mm", "--config", job)
        rc, out, _ = locate(d, "pipe", "--config", job, "--pipe-diameter", "0.073")
        j = parse(out, "locate --config --pipe-diameter")
        check(rc == 0 and j.get("pipe_found") is True and abs(j.get("expected_diameter_m", 0) - 0.073) < 1e-12,
              "locate --pipe-diameter 0.073 overrides the configuration's 88.9 mm: found")
        if j0.get("pipe_found"):
            ws = os.path.join(d, "workspace.yaml")
            y = j0["grab_point_m"][1]
            with open(ws, "w") as f:
                f.write("detect:\n  pipe:\n    workspace_y0_m: [%.3f, %.3f]\n" % (y + 0.1, y + 0.5))
            check_no_pipe(d, "pipe", "outside the workspace", "--config", ws)
            shipped = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "config", "vision.yaml")
            rc, out, _ = locate(d, "pipe", "--config", shipped)
            j = parse(out, "locate --config config/vision.yaml")
            check(rc == 0 and j.get("pipe_found") is True and dist(j["grab_point_m"], j0["grab_point_m"]) < 1e-9,
                  "locate --config config/vision.yaml (the box's own): the same grab point as the defaults")
        bad = os.path.join(d, "bad_config.yaml")
        with open(bad, "w") as f:
            f.write("detect:\n  pipe:\n    diameter: 0.0889\n")
        rc, _, err = locate(d, "pipe", "--config", bad)
        check_bad_input("locate --config with an unknown key", rc, err, bad, "detect.pipe.diameter")
        rc, _, err = locate(d, "pipe", "--pipe-diameter", "2")
        check_bad_input("locate --pipe-diameter 2 (m)", rc, err, "--pipe-diameter")

        # No pipe, with a reason.
        check_no_pipe(d, "clutter", "")
        check_no_pipe(d, "overexposed", "overexposed")
        check_no_pipe(d, "black", "right camera")
        check_no_pipe(d, "black", "black")

        # Bad input: exit 2, a message naming the file, no crash.
        rc, _, err = locate(d, "small")
        check_bad_input("locate on 320x240 images", rc, err, "small_left.png", "320x240", "640x480")
        tiny = os.path.join(d, "tiny.png")
        write_png(tiny, 1, 1)
        rc, _, err = locate(d, "pipe", right=tiny)
        check_bad_input("locate on a 1x1 PNG", rc, err, "right image", tiny, "1x1", "640x480")
        # A header that declares 60000x60000 px (3.6e9 pixels, more than
        # OpenCV decodes): refused by its declared size, never OpenCV's text.
        huge = os.path.join(d, "huge.png")
        write_png(huge, 60000, 60000, data=False)
        rc, _, err = locate(d, "pipe", left=huge)
        check_bad_input("locate on a PNG declaring 60000x60000 px", rc, err, huge, "60000x60000", "640x480")
        check("Assertion" not in err and "-215" not in err, "locate on a 60000x60000 PNG: no OpenCV assertion text (%s)"
              % err.strip())
        rc, _, err = leds(d, "leds", left=huge)
        check_bad_input("leds on a PNG declaring 60000x60000 px", rc, err, huge, "60000x60000")
        empty = os.path.join(d, "empty.png")
        open(empty, "wb").close()
        rc, _, err = locate(d, "pipe", left=empty)
        check_bad_input("locate on an empty file", rc, err, empty)
        with open(os.path.join(d, "pipe_right.png"), "rb") as f:
            png = f.read()
        trunc = os.path.join(d, "truncated.png")
        with open(trunc, "wb") as f:
            f.write(png[: len(png) // 3])
        rc, _, err = locate(d, "pipe", right=trunc)
        check_bad_input("locate on a truncated PNG", rc, err, trunc)
        # Not a PNG: refused by its first bytes, before any decoder sees it.
        # A file with "DICM" at byte 128 reached OpenCV's DICOM decoder,
        # whose library asserts and aborts the process on a short header.
        dicom = os.path.join(d, "dicom.png")
        with open(dicom, "wb") as f:
            f.write(b"\xff" * 128 + b"DICM" + b"\xff")
        rc, _, err = locate(d, "pipe", left=dicom)
        check_bad_input("locate on a DICOM header named .png", rc, err, "left image", dicom, "not a PNG file")
        rc, _, err = leds(d, "leds", right=dicom)
        check_bad_input("leds on a DICOM header named .png", rc, err, "right image", dicom, "not a PNG file")
        rc, _, err = locate(d, "pipe", left=os.path.join(d, "absent.png"))
        check_bad_input("locate on a missing image", rc, err, "absent.png")
        missing = os.path.join(d, "no_such_model.yaml")
        rc, _, err = locate(d, "pipe", model=missing)
        check_bad_input("locate with a missing model file", rc, err, missing)
        broken = os.path.join(d, "broken_model.yaml")
        with open(broken, "w") as f:
            f.write("format: 1\nmethod: refined\nimage: {width: 640}\n")
        rc, _, err = locate(d, "pipe", model=broken)
        check_bad_input("locate with a broken model file", rc, err, broken)

        # LEDs: the four matched pairs against the projected truth.
        rc, out, err = leds(d, "leds")
        check(rc == 0, "leds exits 0 (%s)" % err.strip())
        j = parse(out, "leds")
        check(j.get("matched") is True, "leds: matched (reason %r)" % j.get("reason"))
        bar = truth["leds"]["bar"]
        pairs = sorted(j.get("pairs", []), key=lambda q: q["bar_index"])
        check(len(pairs) == len(bar) == 4, "leds: 4 pairs")
        for q in pairs[:4]:
            t = bar[q["bar_index"]]
            el, er = dist(q["left_px"], t["left_px"]), dist(q["right_px"], t["right_px"])
            check(el < 0.5 and er < 0.5, "leds: LED %d within 0.5 px of its projection (%.3f, %.3f px)"
                  % (q["bar_index"], el, er))
        rc, out, _ = leds(d, "clutter")
        j = parse(out, "leds clutter")
        check(rc == 0 and j.get("matched") is False and j.get("reason"), "leds on clutter: not matched, with a reason")
        rc, _, err = leds(d, "leds", right=trunc)
        check_bad_input("leds on a truncated PNG", rc, err, trunc)
        rc, _, err = leds(d, "leds", left=empty)
        check_bad_input("leds on an empty file", rc, err, empty)
        rc, _, err = leds(d, "leds", left=os.path.join(d, "small_left.png"))
        check_bad_input("leds on images of different sizes", rc, err, "small_left.png")
        rc, _, err = run("leds", "--model", os.path.join(d, "model.yaml"), "--left", os.path.join(d, "small_left.png"),
                         "--right", os.path.join(d, "small_right.png"), "--json")
        check_bad_input("leds --model on 320x240 images", rc, err, "small_left.png", "640x480")
        rc, out, _ = run("leds", "--model", os.path.join(d, "model.yaml"), "--left", os.path.join(d, "leds_left.png"),
                         "--right", os.path.join(d, "leds_right.png"), "--json")
        check(rc == 0 and parse(out, "leds --model").get("matched") is True, "leds --model on 640x480: matched")
        rc, _, err = run("leds", "--left", os.path.join(d, "leds_left.png"))
        check(rc == 2, "leds without --right is a usage error, exit 2 (got %d)" % rc)
    finally:
        shutil.rmtree(d, ignore_errors=True)


main()
if failures:
    print("%d check(s) failed" % len(failures))
    sys.exit(1)
print("all checks passed")
