"""Shared helpers of the Modbus integration tests: start real processes,
talk to them over 127.0.0.1 only, stop them."""
import json
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from itest_common import check, fail, forward as fk, port_open, stop  # noqa: E402,F401

ROOT = os.environ["TDH_SOURCE_DIR"]
TDH_VISION = os.environ["TDH_VISION"]
TDH_REGS = os.environ["TDH_REGS"]
MAP = os.path.join(ROOT, "config", "register_map.yaml")
CONFIG = os.path.join(ROOT, "config", "vision.yaml")


def start_link_test(extra, config=CONFIG):
    """Starts `tdh-vision link-test --freeze --print-snapshot` and returns
    (process, snapshot JSON) once it serves."""
    cmd = [TDH_VISION, "link-test", "--config", config, "--freeze", "--print-snapshot", "--duration", "50"] + extra
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 20
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("{"):
            return proc, json.loads(line)
    proc.kill()
    fail("link-test did not print its snapshot: " + " ".join(cmd))


def wait_port(port, timeout=10.0):
    if not port_open(port, timeout):
        fail("nothing listens on 127.0.0.1:%d" % port)


def map_entries():
    out = subprocess.run([TDH_REGS, "list", "--json", "--map", MAP], capture_output=True, text=True, check=True)
    return {e["name"]: e for e in json.loads(out.stdout)}


def decode(entry, words):
    """Independent decoder: high word first, two's complement, code * scale."""
    a = entry["address"]
    t = entry["type"]
    if entry["registers"] == 2:
        code = (words[a] << 16) | words[a + 1]
    else:
        code = words[a]
    if t == "i16" and code >= 0x8000:
        code -= 0x10000
    if t == "i32" and code >= 0x80000000:
        code -= 0x100000000
    if t == "f32":
        import struct
        return struct.unpack(">f", struct.pack(">I", code))[0] * entry["scale"]
    return code * entry["scale"]


def decimals(scale):
    """Decimals of a scale, as tdh-regs prints it: the smallest d with scale * 10^d whole."""
    for d in range(13):
        m = scale * 10 ** d
        if round(m) >= 1 and abs(m - round(m)) <= 1e-6:
            return d
    return min(12, max(0, math.ceil(-math.log10(scale)) + 1))


def f32_shortest(v):
    """The shortest text that reads back to the same 32-bit float."""
    import struct
    f = struct.unpack(">f", struct.pack(">f", v))[0]
    for p in range(1, 10):
        t = "%.*g" % (p, f)
        if struct.unpack(">f", struct.pack(">f", float(t)))[0] == f:
            return t
    return repr(f)


def at_resolution(entry, value):
    """The number tdh-regs --json gives for a published value: rounded to the
    entry's resolution (f32: the float's shortest decimal)."""
    if value is None:
        return None
    if entry["type"] == "f32":
        return float(f32_shortest(value))
    return round(value, decimals(entry["scale"]))


def text_at_resolution(entry, value):
    """The text tdh-regs prints for a published number."""
    if entry["type"] == "f32":
        return f32_shortest(value)
    d = decimals(entry["scale"])
    t = "%.*f" % (d, round(value, d))
    return t[1:] if t.startswith("-") and float(t) == 0 else t


def mbpoll_words(args, count):
    """Reads `count` input registers from 0 with mbpoll (hex) and returns them."""
    cmd = ["mbpoll", "-1", "-0", "-t", "3:hex", "-r", "0", "-c", str(count)] + args
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=20)
    words = {}
    for line in out.stdout.splitlines():
        line = line.strip()
        if line.startswith("[") and "]:" in line:
            idx, val = line[1:].split("]:", 1)
            words[int(idx)] = int(val.strip(), 16)
    if len(words) != count:
        fail("mbpoll returned %d of %d registers: %s %s" % (len(words), count, out.stdout, out.stderr))
    return [words[i] for i in range(count)]


def status_bits():
    """Bit name -> bit number of the status entry, from the map's source."""
    import yaml
    with open(MAP) as f:
        m = yaml.safe_load(f)["register_map"]
    status = next(e for e in m["input"] if e["name"] == "status")
    return {b["name"]: b["bit"] for b in status["bits"]}


def robot_of(config_path):
    """The `robot` section of a vision.yaml in SI, with the service's defaults."""
    import yaml
    with open(config_path) as f:
        r = (yaml.safe_load(f) or {}).get("robot", {}) or {}
    lim = r.get("limits", {}) or {}
    deg = math.pi / 180.0
    t1 = lim.get("theta1_deg", [-90.0, 90.0])
    d2 = lim.get("d2_m", [0.3, 1.4])
    t3 = lim.get("theta3_deg", [-180.0, 0.0])
    return {"a3": r.get("a3_m", 1.0), "theta3": r.get("theta3_grab_deg", -90.0) * deg,
            "theta1_lim": (t1[0] * deg, t1[1] * deg), "d2_lim": tuple(d2), "theta3_lim": (t3[0] * deg, t3[1] * deg)}


def forward(robot, t1, d2, t3):
    """Gripper point (x0, y0) of this robot (thesis eq. 2-1)."""
    return fk(t1, d2, t3, robot["a3"])


def inverse(robot, x, y):
    """Independent closed-form IK with theta3 fixed at the grab angle, gripper
    ahead of the torso; None when out of reach or outside a joint limit.
    Returns (theta1, d2, theta3, u, v) with u, v the arm in the torso frame."""
    t3 = robot["theta3"]
    u = robot["a3"] * math.cos(t3)
    r2 = x * x + y * y
    if r2 < u * u or not robot["theta3_lim"][0] <= t3 <= robot["theta3_lim"][1]:
        return None
    v = math.sqrt(r2 - u * u)
    d2 = v + robot["a3"] * math.sin(t3)
    t1 = math.atan2(y, x) - math.atan2(v, u)
    t1 = math.remainder(t1, 2 * math.pi)
    if not robot["theta1_lim"][0] <= t1 <= robot["theta1_lim"][1] or not robot["d2_lim"][0] <= d2 <= robot["d2_lim"][1]:
        return None
    return (t1, d2, t3, u, v)


def check_setpoints(entries, words, robot, what):
    """The set-points decoded from `words` are the IK of the decoded grab point
    within the register scales: the grab point is rounded to its scale before
    the IK sees it here, so the bound is that rounding carried through the IK
    Jacobian plus half a set-point step; and they drive the arm back onto the
    grab point (forward kinematics). Returns the decoded (theta1, d2, theta3)."""
    x, y = decode(entries["grab_x"], words), decode(entries["grab_y"], words)
    sol = inverse(robot, x, y)
    if sol is None:
        fail("%s: the decoded grab point (%.4f, %.4f) is out of reach for this test" % (what, x, y))
    t1, d2, t3, u, v = sol
    got = [decode(entries[n], words) for n in ("setpoint_theta1", "setpoint_d2", "setpoint_theta3")]
    r = math.hypot(x, y)
    dp = 0.5 * entries["grab_x"]["scale"] * math.sqrt(2.0)  # largest rounding of the grab point
    tol_t1 = dp * (1.0 / r + abs(u) / (r * v)) + 0.5 * entries["setpoint_theta1"]["scale"] + 1e-12
    tol_d2 = dp * r / v + 0.5 * entries["setpoint_d2"]["scale"] + 1e-12
    tol_t3 = 0.5 * entries["setpoint_theta3"]["scale"] + 1e-12
    for name, want, have, tol in (("theta1", t1, got[0], tol_t1), ("d2", d2, got[1], tol_d2),
                                  ("theta3", t3, got[2], tol_t3)):
        if abs(have - want) > tol:
            fail("%s: setpoint_%s %.7f, IK of the grab point gives %.7f (tolerance %.2g)" % (what, name, have, want, tol))
    check(True, "%s: set-points (%.6f rad, %.5f m, %.6f rad) are the IK of the grab point (%.4f, %.4f) m"
          % (what, got[0], got[1], got[2], x, y))
    fx, fy = forward(robot, *got)
    check(math.hypot(fx - x, fy - y) <= dp + 1e-5,
          "%s: forward kinematics of the set-points is the grab point (%.1e m)" % (what, math.hypot(fx - x, fy - y)))
    return got
