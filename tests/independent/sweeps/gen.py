#!/usr/bin/python3
"""Independent calibration test set for tdh-calib (helper_calib).

Own rig, own sweep, own arm-error shapes.  Writes, per (pattern, shape, seed):
  <out>/<pattern>/<shape>/s<seed>/calib.csv   in-situ sweep at theta1 = 0 (x0,y0,z0 = nominal FK)
  <out>/val_s<seed>.csv                       validation: TRUE positions, several torso angles
  <out>/val_s<seed>_oracle.json               oracle (true rig triangulating the same noisy pixels)

Conventions (DESIGN.md 4): {1} = torso frame, 0T1(t1) = [[c,0,-s],[s,0,c],[0,-1,0]];
 at theta1 = 0: x1 = x0, y1 = -z0, z1 = y0.  Standard DH of thesis Table 2-1 gives the
 gripper at {0}: x0 = a3 cos(t3), y0 = d2 - a3 sin(t3), z0 = 0 (theta1 = 0), rotated by theta1.
Pixels: origin at the centre of the top-left pixel, x right, y down.
"""
import numpy as np, json, os, sys, argparse, zlib
from paths import WORK, CALIB  # noqa: F401

# ---------------------------------------------------------------- robot / tool
A3 = 0.75                                   # gripper arm length, m (nominal)
D2_MIN, D2_MAX = 0.78, 1.40                 # sweep range of d2 (1.40 = full extension)
T3_MIN, T3_MAX = np.radians(-115.0), np.radians(-65.0)   # 50 deg sector of theta3
LED_H = np.array([0.07, 0.15, 0.23, 0.31, 0.39])         # 5 LEDs on the bar, m above gripper plane
FPS = 25.0

def T01(t1):
    c, s = np.cos(t1), np.sin(t1)
    return np.array([[c, 0, -s], [s, 0, c], [0, -1, 0]])

def fk(t1, d2, t3, h, a3=A3):
    """LED position in {0}: standard DH (Table 2-1) + LED height h above the gripper plane."""
    x = a3 * np.cos(t3)
    y = d2 - a3 * np.sin(t3)
    p = np.stack([x, y, h * np.ones_like(x)], -1)          # at theta1 = 0
    c, s = np.cos(t1), np.sin(t1)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return p @ R.T

# ---------------------------------------------------------------- stereo rig (own)
W, H = 800, 600
def rot_x(a):
    c, s = np.cos(a), np.sin(a); return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
def rot_y(a):
    c, s = np.cos(a), np.sin(a); return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
def rot_z(a):
    c, s = np.cos(a), np.sin(a); return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

BASELINE = 0.46
CAM_HEIGHT = 1.85          # above the gripper plane
CAM_FWD = 0.05             # forward of the torso axis (z1)
PITCH = np.radians(43.5)   # optical axes tilted down
TOE = np.radians(4.0)      # toe-in of each camera
def make_cam(side):
    sx = -1 if side == 'L' else +1
    C = np.array([sx * BASELINE / 2, -CAM_HEIGHT, CAM_FWD])   # in {1}
    # camera axes in {1}: start aligned with {1} (x right, y down, z forward),
    # pitch down about x, toe in about the camera y, small misalignment (roll / extra pitch)
    if side == 'L':
        R = rot_x(-PITCH) @ rot_y(+TOE) @ rot_z(np.radians(0.15))
        K = dict(fx=1105.0, fy=1103.0, cx=403.5, cy=296.0, k1=-0.026)
    else:
        R = rot_x(-PITCH - np.radians(0.12)) @ rot_y(-TOE) @ rot_z(np.radians(-0.25))
        K = dict(fx=1098.0, fy=1097.0, cx=396.0, cy=305.5, k1=-0.021)
    # rot_x(-PITCH) maps camera z (0,0,1) to (0, sin, cos)? check sign: rot_x(-a)@(0,0,1) = (0, sin a, cos a)
    return dict(C=C, R=R, **K)
CAMS = [make_cam('L'), make_cam('R')]

def project(cam, X1):
    """X1 (N,3) in {1} -> distorted pixels (N,2)."""
    Xc = (X1 - cam['C']) @ cam['R']          # R columns = camera axes in {1}
    xn = Xc[:, 0] / Xc[:, 2]; yn = Xc[:, 1] / Xc[:, 2]
    d = 1 + cam['k1'] * (xn * xn + yn * yn)
    return np.stack([cam['fx'] * xn * d + cam['cx'], cam['fy'] * yn * d + cam['cy']], -1), Xc[:, 2]

def to1(P0, t1):
    """{0} -> {1}: 1X = inv(0T1) 0X (per-row theta1)."""
    t1 = np.broadcast_to(t1, (len(P0),))
    out = np.empty_like(P0)
    for i, (p, t) in enumerate(zip(P0, t1)):
        out[i] = T01(t).T @ p
    return out

def to0(P1, t1):
    t1 = np.broadcast_to(t1, (len(P1),))
    return np.array([T01(t) @ p for p, t in zip(P1, t1)])

def triangulate(pl, pr):
    """Oracle: true rig, Gauss-Newton on the distorted reprojection error, from a linear start."""
    def undist(cam, p):
        xd = (p[:, 0] - cam['cx']) / cam['fx']; yd = (p[:, 1] - cam['cy']) / cam['fy']
        xn, yn = xd.copy(), yd.copy()
        for _ in range(30):
            d = 1 + cam['k1'] * (xn * xn + yn * yn); xn = xd / d; yn = yd / d
        return xn, yn
    out = []
    nl = undist(CAMS[0], pl); nr = undist(CAMS[1], pr)
    for i in range(len(pl)):
        A = []
        for cam, (xn, yn) in zip(CAMS, [(nl[0][i], nl[1][i]), (nr[0][i], nr[1][i])]):
            P = np.hstack([cam['R'].T, (-cam['R'].T @ cam['C'])[:, None]])
            A.append(P[0] - xn * P[2]); A.append(P[1] - yn * P[2])
        _, _, Vt = np.linalg.svd(np.array(A)); X = Vt[-1][:3] / Vt[-1][3]
        obs = np.concatenate([pl[i], pr[i]])
        for _ in range(10):
            def f(X):
                return np.concatenate([project(CAMS[0], X[None])[0][0], project(CAMS[1], X[None])[0][0]])
            r = f(X) - obs
            J = np.empty((4, 3)); e = 1e-6
            for k in range(3):
                dX = np.zeros(3); dX[k] = e; J[:, k] = (f(X + dX) - f(X)) / e
            step = np.linalg.lstsq(J, -r, rcond=None)[0]; X = X + step
            if np.linalg.norm(step) < 1e-10: break
        out.append(X)
    return np.array(out)

# ---------------------------------------------------------------- sweep patterns (joint space, theta1 = 0)
def sweep_waypoints(rng, n_way=26, v_d2=0.12, v_t3=np.radians(12.0)):
    """Random waypoints in the sector, straight joint-space moves between them at the slower
    joint's speed limit (both joints arrive together), sampled at 25 Hz; a short dwell at each waypoint."""
    pts = [(D2_MAX, T3_MIN)]
    for _ in range(n_way):
        pts.append((rng.uniform(D2_MIN, D2_MAX), rng.uniform(T3_MIN, T3_MAX)))
    d2s, t3s = [], []
    for (a, b), (c, d) in zip(pts[:-1], pts[1:]):
        T = max(abs(c - a) / v_d2, abs(d - b) / v_t3, 0.2)
        n = int(np.ceil(T * FPS))
        s = np.arange(1, n + 1) / n
        d2s += list(a + (c - a) * s); t3s += list(b + (d - b) * s)
        d2s += [c] * 3; t3s += [d] * 3             # dwell 3 frames
    return np.array(d2s), np.array(t3s)

def sweep_raster_d2(rng, n_rows=11, v_d2=0.10):
    """Boustrophedon with rows along d2 (theta3 stepped between rows, direction alternating):
    the transpose of a theta3-row raster."""
    d2s, t3s = [], []
    t3_rows = np.linspace(T3_MIN, T3_MAX, n_rows)
    for k, t3 in enumerate(t3_rows):
        a, b = (D2_MIN, D2_MAX) if k % 2 == 0 else (D2_MAX, D2_MIN)
        n = int(np.ceil(abs(b - a) / v_d2 * FPS))
        s = np.arange(n + 1) / n
        d2s += list(a + (b - a) * s); t3s += [t3] * (n + 1)
        if k + 1 < n_rows:                          # step theta3 at the row end
            m = 8
            d2s += [b] * m; t3s += list(t3 + (t3_rows[k + 1] - t3) * np.arange(1, m + 1) / m)
    return np.array(d2s), np.array(t3s)

def sweep_spiral(rng, turns=5.0, n=900):
    """Inward-outward spiral in normalised joint space (d2, theta3)."""
    s = np.linspace(0, 1, n)
    r = 0.98 * (1 - s)
    ang = 2 * np.pi * turns * s
    u = 0.5 + 0.5 * r * np.cos(ang); w = 0.5 + 0.5 * r * np.sin(ang)
    return D2_MIN + u * (D2_MAX - D2_MIN), T3_MIN + w * (T3_MAX - T3_MIN)

PATTERNS = dict(waypoints=sweep_waypoints, raster_d2=sweep_raster_d2, spiral=sweep_spiral)

# ---------------------------------------------------------------- arm errors (true - nominal), own shapes
def motion_sign(q):
    """Direction of the last motion of a joint (+1/-1); held while at rest."""
    dq = np.diff(q, prepend=q[0])
    sgn = np.zeros_like(q); last = 1.0
    for i, v in enumerate(dq):
        if v > 1e-7: last = 1.0
        elif v < -1e-7: last = -1.0
        sgn[i] = last
    return sgn

def true_joint_geometry(shape, d2, t3):
    """Returns (d2_true, t3_true, a3_true) per frame for the kinematic/backlash shapes."""
    a3 = np.full_like(d2, A3); d2t = d2.copy(); t3t = t3.copy()
    if shape in ('backlash', 'combo'):
        bd = 0.004 if shape == 'backlash' else 0.003      # half-play of d2, m (load lags the encoder)
        bt = 0.0065 if shape == 'backlash' else 0.004     # half-play of theta3, rad (x a3 = 4.9 / 3 mm)
        d2t = d2t - bd * motion_sign(d2)
        t3t = t3t - bt * motion_sign(t3)
    if shape == 'kinematic':
        a3 = a3 + 0.010                                  # a3 is 1 cm longer than the nominal
        t3t = t3t + np.radians(0.35)                     # and a theta3 zero offset of 0.35 deg
    if shape == 'combo':
        a3 = a3 + 0.005
    return d2t, t3t, a3

def led_offset(shape, d2, t3, h):
    """Extra displacement of the LED (in {0} at theta1 = 0) for the sag/drop/twist shapes."""
    n = len(d2); off = np.zeros((n, 3))
    retr = (D2_MAX - d2) / (D2_MAX - D2_MIN)                 # 0 at full extension, 1 at full retraction
    if shape in ('sag', 'combo'):
        s0 = 0.015 if shape == 'sag' else 0.010
        off[:, 2] -= s0 * retr ** 2                          # quadratic sag, largest at full retraction
        # the sagging arm also pitches the bar forward (cantilever tip slope ~ 1.5 x deflection / 1.5 m):
        # LEDs higher on the bar move more along the radial direction
        slope = (s0 * retr ** 2) / 1.0                       # rad
        off[:, 1] += h * slope
    if shape == 'sag_linear':
        # positive control: a pure z drop linear in the retraction (15 mm at full retraction, 0 at d2 = 1.40)
        off[:, 2] -= 0.015 * retr
    if shape == 'drop':
        # drop growing with the horizontal reach of the gripper from the torso axis
        x = A3 * np.cos(t3); y = d2 - A3 * np.sin(t3)
        rho = np.hypot(x, y)
        rmin, rmax = D2_MIN + A3 * np.sin(np.radians(65)), np.hypot(A3 * np.cos(np.radians(65)), D2_MAX + A3)
        g = np.clip((rho - rmin) / (rmax - rmin), 0, 1.2)
        off[:, 2] -= 0.012 * g ** 1.5
    if shape in ('twist', 'combo'):
        # bar twisted about the gripper arm axis by an angle linear in theta3 (+-1.6 deg over the sector),
        # plus a constant 0.5 deg lean of the bar along the arm
        phi0 = np.radians(1.6 if shape == 'twist' else 1.0)
        tc, th = 0.5 * (T3_MIN + T3_MAX), 0.5 * (T3_MAX - T3_MIN)
        phi = phi0 * (t3 - tc) / th
        u = np.stack([np.cos(t3), -np.sin(t3), 0 * t3], -1)       # arm direction (horizontal)
        nrm = np.stack([np.sin(t3), np.cos(t3), 0 * t3], -1)      # horizontal normal to the arm
        lean = np.radians(0.5)
        off += (h * np.sin(phi))[:, None] * nrm + (h * np.sin(lean)) * u
        off[:, 2] += h * (np.cos(phi) * np.cos(lean) - 1)
    return off

SHAPES = ['none', 'sag', 'drop', 'twist', 'backlash', 'kinematic', 'combo', 'sag_linear']

# ---------------------------------------------------------------- writers
HDR = 'x0,y0,z0,theta1,xl,yl,xr,yr,d2,theta3,frame,led,time'

def write_csv(path, rows):
    with open(path, 'w') as f:
        f.write(HDR + '\n')
        for r in rows:
            f.write('%.6f,%.6f,%.6f,%.6f,%.4f,%.4f,%.4f,%.4f,%.6f,%.6f,%d,%d,%.3f\n' % tuple(r))

def make_calib(shape, pattern, seed, noise_px):
    rng = np.random.default_rng(1000 + seed)              # same sweep for every shape of a seed
    d2, t3 = PATTERNS[pattern](rng)
    # A stable seed per set (Python's string hash changes from run to run).
    rng_n = np.random.default_rng(zlib.crc32(f"{shape}/{pattern}/{seed}".encode()))
    d2t, t3t, a3t = true_joint_geometry(shape, d2, t3)
    rows = []; stats = []
    for i in range(len(d2)):
        for j, h in enumerate(LED_H):
            nom = fk(0.0, np.array([d2[i]]), np.array([t3[i]]), h)[0]
            tru = fk(0.0, np.array([d2t[i]]), np.array([t3t[i]]), h, a3=a3t[i])[0]
            tru = tru + led_offset(shape, np.array([d2[i]]), np.array([t3[i]]), h)[0]
            stats.append(np.linalg.norm(tru - nom))
            X1 = to1(tru[None], 0.0)
            pl, zl = project(CAMS[0], X1); pr, zr = project(CAMS[1], X1)
            pl = pl[0] + rng_n.normal(0, noise_px, 2); pr = pr[0] + rng_n.normal(0, noise_px, 2)
            if not (0 <= pl[0] <= W - 1 and 0 <= pl[1] <= H - 1 and 0 <= pr[0] <= W - 1 and 0 <= pr[1] <= H - 1):
                raise SystemExit('LED out of view: %s' % (pl, pr))
            rows.append([nom[0], nom[1], nom[2], 0.0, pl[0], pl[1], pr[0], pr[1], d2[i], t3[i], i, j, i / FPS])
    return rows, np.array(stats)

def make_val(seed, noise_px, n_per_angle=400):
    rng = np.random.default_rng(5000 + seed)
    angles = np.radians([-25.0, -15.0, -7.5, 0.0, 5.0])
    rows, truth, pls, prs = [], [], [], []
    k = 0
    for t1 in angles:
        d2 = rng.uniform(D2_MIN - 0.02, D2_MAX + 0.02, n_per_angle)
        t3 = rng.uniform(T3_MIN - np.radians(2), T3_MAX + np.radians(2), n_per_angle)
        h = rng.uniform(0.0, 0.42, n_per_angle)
        for i in range(n_per_angle):
            P = fk(t1, d2[i:i + 1], t3[i:i + 1], h[i])[0]
            X1 = to1(P[None], t1)
            pl = project(CAMS[0], X1)[0][0] + rng.normal(0, noise_px, 2)
            pr = project(CAMS[1], X1)[0][0] + rng.normal(0, noise_px, 2)
            assert 0 <= pl[0] <= W - 1 and 0 <= pl[1] <= H - 1 and 0 <= pr[0] <= W - 1 and 0 <= pr[1] <= H - 1
            led = int(np.argmin(abs(LED_H - h[i])))
            rows.append([P[0], P[1], P[2], t1, pl[0], pl[1], pr[0], pr[1], d2[i], t3[i], k, led, k / FPS])
            truth.append(P); pls.append(pl); prs.append(pr); t1s = None
            k += 1
    truth = np.array(truth); pls = np.array(pls); prs = np.array(prs)
    th = np.array([r[3] for r in rows])
    X1 = triangulate(pls, prs)
    X0 = to0(X1, th)
    err = np.linalg.norm(X0 - truth, axis=1)
    return rows, dict(oracle_mae_ed_m=float(err.mean()), oracle_max_m=float(err.max()), n=len(rows))

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--out', default=os.path.join(WORK, 'data'))
    ap.add_argument('--seeds', type=int, nargs='+', default=[1, 2, 3])
    ap.add_argument('--patterns', nargs='+', default=['waypoints'])
    ap.add_argument('--shapes', nargs='+', default=SHAPES)
    ap.add_argument('--noise', type=float, default=0.2)
    a = ap.parse_args()
    summary = {}
    for seed in a.seeds:
        rows, orc = make_val(seed, a.noise)
        os.makedirs(a.out, exist_ok=True)
        write_csv(f'{a.out}/val_s{seed}.csv', rows)
        json.dump(orc, open(f'{a.out}/val_s{seed}_oracle.json', 'w'))
        print('val seed', seed, orc, flush=True)
        for pat in a.patterns:
            for shape in a.shapes:
                d = f'{a.out}/{pat}/{shape}/s{seed}'; os.makedirs(d, exist_ok=True)
                rows, st = make_calib(shape, pat, seed, a.noise)
                write_csv(f'{d}/calib.csv', rows)
                info = dict(n=len(rows), err_mean_m=float(st.mean()), err_max_m=float(st.max()))
                json.dump(info, open(f'{d}/arm_error.json', 'w'))
                print(pat, shape, seed, info, flush=True)

if __name__ == '__main__':
    main()
