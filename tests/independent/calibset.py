"""Calibration sample sets of the independent rigs: an LED tool swept by the TDH (thesis 3.6.2).

The robot believes its LEDs are where the nominal forward kinematics of its
encoders puts them (x0, y0, z0 of the samples); the cameras see where they
really are, which differs by an arm error of a chosen shape (thesis 6.1.5:
the arm is not where its encoders say). Shapes here are not the product's
assumption (a drop linear in the retraction, zero at full extension):
 - none
 - reach: the height error grows with the reach (droop when extended)
 - retracted2: quadratic in the radial joint, largest when retracted
 - twist: the bar twists with theta3 (sideways tilt) and the arm end drops off-centre
 - backlash: both moving joints lag their encoders by a fixed play, by direction of motion
 - combined: reach + twist + backlash, with 0.3 % wrong LED detections
"""

import math

import numpy as np

import rig as rigmod

LED_HEIGHTS_M = (0.06, 0.15, 0.24, 0.33, 0.42)   # five LEDs on the tool's vertical bar
FRAME_RATE_HZ = 25.0
SWEEP_S = 64.0
D2_RANGE = (0.40, 1.05)                           # 65 cm of radial travel
THETA3_MID_DEG, THETA3_HALF_DEG = -91.0, 22.0     # 44 deg of the gripper arm
PIXEL_SIGMA = 0.2
SHAPES = ("none", "reach", "retracted2", "twist", "backlash", "combined")


def sweep():
    """Joint trajectory of the tool: a Lissajous figure over (d2, theta3) at theta1 = 0."""
    t = np.arange(0.0, SWEEP_S, 1.0 / FRAME_RATE_HZ)
    mid, half = 0.5 * (D2_RANGE[0] + D2_RANGE[1]), 0.5 * (D2_RANGE[1] - D2_RANGE[0])
    d2 = mid + half * np.sin(2 * math.pi * t / 23.0)
    th3 = math.radians(THETA3_MID_DEG) + math.radians(THETA3_HALF_DEG) * np.sin(2 * math.pi * t / 17.0 + 0.7)
    d2dot = np.gradient(d2, t)
    th3dot = np.gradient(th3, t)
    return t, d2, th3, d2dot, th3dot


def true_led_positions(shape, a3, d2, th3, d2dot, th3dot):
    """True LED positions (frames, leds, 3) in {0} for the encoder joints and the arm error shape."""
    d2_true, th3_true = d2.copy(), th3.copy()
    if shape in ("backlash", "combined"):
        d2_true = d2 - 0.0015 * np.sign(d2dot)
        th3_true = th3 - math.radians(0.25) * np.sign(th3dot)
    grip = rigmod.tdh_fk(0.0, d2_true, th3_true, a3)            # (F, 3)
    h = np.asarray(LED_HEIGHTS_M)
    F = d2.size
    pos = np.repeat(grip[:, None, :], h.size, axis=1)
    pos[:, :, 2] += h[None, :]
    dz = np.zeros(F)
    if shape in ("reach", "combined"):
        dz += -0.012 * (d2_true - D2_RANGE[0]) / (D2_RANGE[1] - D2_RANGE[0])
    if shape == "retracted2":
        dz += -0.015 * ((D2_RANGE[1] - d2_true) / (D2_RANGE[1] - D2_RANGE[0])) ** 2
    if shape in ("twist", "combined"):
        rel = (th3_true - math.radians(THETA3_MID_DEG)) / math.radians(THETA3_HALF_DEG)
        tau = 0.03 * rel                                         # sideways tilt of the bar, rad
        # the arm points from the joint to the gripper: (cos(-th3), sin(-th3)) at theta1 = 0
        arm = np.stack([np.cos(th3_true), -np.sin(th3_true)], 1)
        side = np.stack([-arm[:, 1], arm[:, 0]], 1)
        pos[:, :, 0] += h[None, :] * np.sin(tau)[:, None] * side[:, None, 0]
        pos[:, :, 1] += h[None, :] * np.sin(tau)[:, None] * side[:, None, 1]
        pos[:, :, 2] -= h[None, :] * (1 - np.cos(tau))[:, None]
        dz += -0.006 * rel ** 2
    pos[:, :, 2] += dz[:, None]
    return pos


def _quantise(d2, th3):
    q_d2 = 0.00005                       # 0.05 mm linear encoder
    q_th = 2 * math.pi / 65536           # 16-bit absolute encoder
    return np.round(d2 / q_d2) * q_d2, np.round(th3 / q_th) * q_th


def project_both(R, p0, theta1):
    p1 = rigmod.to_torso(p0.reshape(-1, 3), theta1)
    return R.left.project_torso(p1), R.right.project_torso(p1)


def sample_set(R, shape, seed):
    """Rows of the samples CSV (fit and hold-out) and the true LED positions for them."""
    rng = np.random.default_rng(seed)
    t, d2, th3, d2dot, th3dot = sweep()
    d2e, th3e = _quantise(d2, th3)                              # what the encoders report
    nominal = rigmod.tdh_fk(0.0, d2e, th3e, R.a3)
    h = np.asarray(LED_HEIGHTS_M)
    nom = np.repeat(nominal[:, None, :], h.size, axis=1)
    nom[:, :, 2] += h[None, :]
    true = true_led_positions(shape, R.a3, d2, th3, d2dot, th3dot)
    uvl, uvr = project_both(R, true, 0.0)
    F, L = true.shape[:2]
    uvl = uvl.reshape(F, L, 2) + rng.normal(0, PIXEL_SIGMA, (F, L, 2))
    uvr = uvr.reshape(F, L, 2) + rng.normal(0, PIXEL_SIGMA, (F, L, 2))
    if shape == "combined":
        bad = rng.random((F, L)) < 0.003
        uvl[bad] += rng.uniform(3, 12, (bad.sum(), 2)) * rng.choice([-1, 1], (bad.sum(), 2))
    ok = np.ones(F, bool)
    for uv, cam in ((uvl, R.left), (uvr, R.right)):
        ok &= np.all(cam.visible(uv, margin=2.0) & np.all(np.isfinite(uv), -1), axis=1)
    rows_fit, rows_hold, truth = [], [], []
    for f in np.nonzero(ok)[0]:
        hold = (f // 40) % 3 == 2                                # every third block of 1.6 s is held out
        for k in range(L):
            row = dict(x0=nom[f, k, 0], y0=nom[f, k, 1], z0=nom[f, k, 2], theta1=0.0,
                       xl=uvl[f, k, 0], yl=uvl[f, k, 1], xr=uvr[f, k, 0], yr=uvr[f, k, 1],
                       d2=d2e[f], theta3=th3e[f], frame=int(f), led=k, time=float(t[f]))
            (rows_hold if hold else rows_fit).append(row)
            truth.append(dict(frame=int(f), led=k, x0=true[f, k, 0], y0=true[f, k, 1], z0=true[f, k, 2],
                              holdout=int(hold)))
    return rows_fit, rows_hold, truth


def reference_set(R, shape, seed):
    """A handful of surveyed poses: the tool held still, its LEDs' true positions measured."""
    rng = np.random.default_rng(seed + 77)
    rows = []
    for d2 in (0.45, 0.72, 1.0):
        for th3d in (-110.0, -91.0, -72.0):
            d2a, th3a = _quantise(np.array([d2]), np.array([math.radians(th3d)]))
            zero = np.zeros(1)
            true = true_led_positions(shape, R.a3, d2a, th3a, zero, zero)[0]
            uvl, uvr = project_both(R, true[None], 0.0)
            uvl = uvl + rng.normal(0, PIXEL_SIGMA, uvl.shape)
            uvr = uvr + rng.normal(0, PIXEL_SIGMA, uvr.shape)
            for k in range(true.shape[0]):
                if not (R.left.visible(uvl[k]) and R.right.visible(uvr[k])):
                    continue
                rows.append(dict(x0=true[k, 0], y0=true[k, 1], z0=true[k, 2], theta1=0.0,
                                 xl=uvl[k, 0], yl=uvl[k, 1], xr=uvr[k, 0], yr=uvr[k, 1],
                                 d2=float(d2a[0]), theta3=float(th3a[0])))
    return rows


def validation_set(R, seed):
    """True 3-D points over the workspace at four torso angles, with their noisy true pixels."""
    rng = np.random.default_rng(seed + 99)
    pts, th = [], []
    for theta1 in (-0.35, -0.15, 0.0, 0.1):
        c, s = math.cos(theta1), math.sin(theta1)
        for qx in np.linspace(-0.4, 0.4, 9):
            for qy in np.linspace(1.45, 2.3, 10):
                for z in (0.05, 0.2, 0.35, 0.5):
                    pts.append((c * qx - s * qy, s * qx + c * qy, z))
                    th.append(theta1)
    pts, th = np.array(pts), np.array(th)
    rows, keep = [], []
    for i in range(len(pts)):
        uvl, uvr = project_both(R, pts[i][None], th[i])
        uvl = uvl[0] + rng.normal(0, PIXEL_SIGMA, 2)
        uvr = uvr[0] + rng.normal(0, PIXEL_SIGMA, 2)
        if not (R.left.visible(uvl, 2.0) and R.right.visible(uvr, 2.0)):
            continue
        rows.append(dict(x0=pts[i, 0], y0=pts[i, 1], z0=pts[i, 2], theta1=th[i],
                         xl=uvl[0], yl=uvl[1], xr=uvr[0], yr=uvr[1]))
    return rows


def write_csv(path, rows, columns):
    with open(path, "w") as f:
        f.write(",".join(columns) + "\n")
        for r in rows:
            f.write(",".join(_cell(r[c]) for c in columns) + "\n")


def _cell(v):
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return repr(float(v))
