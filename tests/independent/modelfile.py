"""Read a stereo model file (its published YAML keys) and triangulate pixels through it.

Only what the file says is used: `method` and its section (`dlt`: H_left,
H_right; `sdlt`: H; `refined`: left/right fx, fy, cx, cy, k1, k2, R, t), and
an optional `distortion_correction` for the linear models. Triangulation is
our own (linear rows (P1 - x P3) X = 0, (P2 - y P3) X = 0 for DLT, thesis
eq. 4-8 for SDLT, ray midpoints for the physical model), so the measurement
does not lean on the product's code. numpy only: a small reader for the
block-mapping / flow-list subset of YAML the model files are written in.
"""

import numpy as np


METHODS = ("dlt", "sdlt", "refined")   # the kinds triangulated here; others are measured by tdh-calib eval


def _scalar(s):
    s = s.strip()
    if s.startswith(("'", '"')):
        return s[1:-1]
    for conv in (int, float):
        try:
            return conv(s)
        except ValueError:
            pass
    return {"true": True, "false": False, "null": None, "~": None}.get(s, s)


def _flow(s):
    s = s.strip()
    if s.startswith("[") and s.endswith("]"):
        inner = s[1:-1].strip()
        return [] if not inner else [_flow(x) for x in _split(inner)]
    if s.startswith("{") and s.endswith("}"):
        out = {}
        for item in _split(s[1:-1]):
            k, _, v = item.partition(":")
            out[k.strip()] = _flow(v)
        return out
    return _scalar(s)


def _split(s):
    parts, depth, cur = [], 0, ""
    for ch in s:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    if cur.strip():
        parts.append(cur)
    return parts


def parse_yaml(text):
    lines = []
    for raw in text.splitlines():
        line = raw.split(" #")[0].rstrip() if not raw.lstrip().startswith("#") else ""
        if line.strip():
            lines.append((len(line) - len(line.lstrip()), line.strip()))

    def block(i, indent):
        if i < len(lines) and lines[i][1].startswith("- "):
            out = []
            while i < len(lines) and lines[i][0] == indent and lines[i][1].startswith("- "):
                out.append(_flow(lines[i][1][2:]))
                i += 1
            return out, i
        out = {}
        while i < len(lines) and lines[i][0] == indent:
            key, _, val = lines[i][1].partition(":")
            i += 1
            if val.strip():
                out[key.strip()] = _flow(val)
            elif i < len(lines) and (lines[i][0] > indent or
                                     (lines[i][0] == indent and lines[i][1].startswith("- "))):
                out[key.strip()], i = block(i, lines[i][0])
            else:
                out[key.strip()] = None
        return out, i

    return block(0, lines[0][0] if lines else 0)[0]


def _undistort_px(u, v, d):
    xd = (u - d["cx"]) / d["fx"]
    yd = (v - d["cy"]) / d["fy"]
    xn, yn = xd.copy(), yd.copy()
    k1, k2 = float(d.get("k1", 0) or 0), float(d.get("k2", 0) or 0)
    for _ in range(20):
        r2 = xn * xn + yn * yn
        f = 1 + k1 * r2 + k2 * r2 * r2
        xn, yn = xd / f, yd / f
    return xn, yn


class Model:
    def __init__(self, path):
        with open(path) as f:
            self.doc = parse_yaml(f.read())
        self.method = self.doc["method"]

    def triangulate_torso(self, uvl, uvr):
        """Points of {1} (N,3) from left and right pixels (N,2)."""
        m = self.method
        if m == "refined":
            sec = self.doc["refined"]
            C, D = [], []
            for side, uv in (("left", uvl), ("right", uvr)):
                cam = sec[side]
                R = np.array(cam["R"], float)
                t = np.array(cam["t"], float)
                xn, yn = _undistort_px(uv[:, 0], uv[:, 1], cam)
                d = np.stack([xn, yn, np.ones_like(xn)], 1) @ R
                C.append(-R.T @ t)
                D.append(d / np.linalg.norm(d, axis=1, keepdims=True))
            return _midpoint(C[0], D[0], C[1], D[1])
        dc = self.doc.get("distortion_correction")
        if dc:
            uvl = _redistort_free(uvl, dc["left"])
            uvr = _redistort_free(uvr, dc["right"])
        if m == "dlt":
            Pl = np.array(self.doc["dlt"]["H_left"], float)
            Pr = np.array(self.doc["dlt"]["H_right"], float)
            out = []
            for (xl, yl), (xr, yr) in zip(uvl, uvr):
                A = np.array([Pl[0] - xl * Pl[2], Pl[1] - yl * Pl[2], Pr[0] - xr * Pr[2], Pr[1] - yr * Pr[2]])
                out.append(_solve_h(A))
            return np.array(out)
        if m == "sdlt":
            H = np.array(self.doc["sdlt"]["H"], float)
            out = []
            for (xl, yl), (xr, yr) in zip(uvl, uvr):
                y = 0.5 * (yl + yr)
                A = np.array([H[0] - xl * H[2], H[1] - y * (H[2] + H[4]), H[3] - xr * H[4]])
                out.append(_solve_h(A))
            return np.array(out)
        raise ValueError(f"unknown model method {m!r}")


def _redistort_free(uv, d):
    xn, yn = _undistort_px(uv[:, 0], uv[:, 1], d)
    return np.stack([xn * d["fx"] + d["cx"], yn * d["fy"] + d["cy"]], 1)


def _solve_h(A):
    # least squares on [X 1]: A[:, :3] X = -A[:, 3]
    X, *_ = np.linalg.lstsq(A[:, :3], -A[:, 3], rcond=None)
    return X


def _midpoint(cl, dl, cr, dr):
    w = cl - cr
    a = np.sum(dl * dl, 1); b = np.sum(dl * dr, 1); c = np.sum(dr * dr, 1)
    d = dl @ w; e = dr @ w
    den = a * c - b * b
    s = (b * e - c * d) / den
    t = (a * e - b * d) / den
    return 0.5 * ((cl + s[:, None] * dl) + (cr + t[:, None] * dr))


def arm_term(doc):
    """The arm-error term a refined model carries, as text for the tables (or '-')."""
    sec = doc.get("refined") or {}
    for key, val in sec.items():
        if key.startswith("arm"):
            return f"{key} {val}"
    return "-"



