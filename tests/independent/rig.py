"""Independent stereo rigs for the TDH: true cameras, torso transform, TDH forward kinematics.

Written from the thesis and the product's public contract only (frames of
DESIGN.md section 4, the model file's keys), so that the figures measured with
it are not shaped by the product's own world or renderer.

Frames: {0} base (x0 right, y0 forward, z0 up); {1} torso, thesis eq. 4-2:
0T1(theta1) = [[c,0,-s],[s,0,c],[0,-1,0]]; a camera maps a point of {1} to its
frame by X_cam = R X1 + t (x right, y down, z along the optical axis), then the
forward Brown radial model on normalised coordinates, then pixels with the
origin at the centre of the top-left pixel.
"""

import math

import numpy as np


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=float)


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=float)


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float)


def T01(theta1):
    """Rotation of {1} in {0}, thesis eq. 4-2 (the torso has no translation)."""
    c, s = math.cos(theta1), math.sin(theta1)
    return np.array([[c, 0, -s], [s, 0, c], [0, -1, 0]], dtype=float)


def to_torso(p0, theta1):
    """Points (N,3) of {0} in {1}: 1X = inv(0T1) 0X."""
    return np.asarray(p0, dtype=float) @ T01(theta1)


def to_base(p1, theta1):
    return np.asarray(p1, dtype=float) @ T01(theta1).T


def tdh_fk(theta1, d2, theta3, a3):
    """Gripper origin in {0} from thesis Table 2-1 (standard DH, Rz Tz Tx Rx).

    0T1 = Rz(theta1) Rx(-pi/2); 1T2 = Tz(d2) Rx(-pi/2); 2T3 = Rz(theta3) Tx(a3) Rx(-pi/2).
    Multiplied out: x0 = -sin(theta1) d2 + a3 cos(theta1 - theta3),
    y0 = cos(theta1) d2 + a3 sin(theta1 - theta3), z0 = 0 (the gripper plane
    contains the base origin; LEDs sit on a vertical bar above it).
    """
    theta1 = np.asarray(theta1, dtype=float)
    d2 = np.asarray(d2, dtype=float)
    theta3 = np.asarray(theta3, dtype=float)
    x = -np.sin(theta1) * d2 + a3 * np.cos(theta1 - theta3)
    y = np.cos(theta1) * d2 + a3 * np.sin(theta1 - theta3)
    return np.stack([x, y, np.zeros_like(x)], axis=-1)


class Camera:
    """One true camera: pinhole + radial k1, k2, pose in {1}."""

    def __init__(self, fx, fy, cx, cy, k1, k2, R, C1, width, height):
        self.fx, self.fy, self.cx, self.cy = float(fx), float(fy), float(cx), float(cy)
        self.k1, self.k2 = float(k1), float(k2)
        self.R = np.asarray(R, dtype=float)          # camera from {1}
        self.C1 = np.asarray(C1, dtype=float)        # centre in {1}
        self.t = -self.R @ self.C1
        self.width, self.height = int(width), int(height)

    def cam_from_torso(self, p1):
        return np.asarray(p1, dtype=float) @ self.R.T + self.t

    def distort(self, xn, yn):
        r2 = xn * xn + yn * yn
        f = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
        return xn * f, yn * f

    def undistort(self, xd, yd):
        """Inverse of the forward Brown model by fixed-point iteration (converges for |k r^2| << 1)."""
        xn, yn = xd.copy(), yd.copy()
        for _ in range(7):
            r2 = xn * xn + yn * yn
            f = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
            xn, yn = xd / f, yd / f
        return xn, yn

    def project_torso(self, p1):
        """Pixels (N,2) of points of {1}; NaN behind the camera."""
        pc = self.cam_from_torso(p1)
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xn, yn = pc[..., 0] / z, pc[..., 1] / z
        xd, yd = self.distort(xn, yn)
        u = self.fx * xd + self.cx
        v = self.fy * yd + self.cy
        out = np.stack([u, v], axis=-1)
        out[z <= 1e-6] = np.nan
        return out

    def rays_torso(self, u, v):
        """Unit ray directions in {1} through pixels (u, v) (arrays)."""
        xd = (np.asarray(u, dtype=float) - self.cx) / self.fx
        yd = (np.asarray(v, dtype=float) - self.cy) / self.fy
        xn, yn = self.undistort(xd, yd)
        d = np.stack([xn, yn, np.ones_like(xn)], axis=-1)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return d @ self.R                            # R^T d, row-wise

    def visible(self, uv, margin=0.0):
        u, v = uv[..., 0], uv[..., 1]
        return (u >= -0.5 + margin) & (u <= self.width - 0.5 - margin) & \
               (v >= -0.5 + margin) & (v <= self.height - 0.5 - margin)

    def knocked(self, axis, angle_rad):
        """The same camera turned about its own x (pitch), y (yaw) or z (roll) axis."""
        rot = {"pitch": rot_x, "yaw": rot_y, "roll": rot_z}[axis](angle_rad)
        return Camera(self.fx, self.fy, self.cx, self.cy, self.k1, self.k2,
                      rot @ self.R, self.C1, self.width, self.height)


def _camera(center0, tilt_deg, misalign_deg, intr, size):
    """A camera at center0 ({0} at theta1 = 0) looking forward, tilted down by tilt_deg.

    misalign_deg = (pitch, yaw, roll) about the camera's own axes: the small
    mounting error of thesis 4.2.2 that makes y_l and y_r differ.
    """
    tau = math.radians(tilt_deg)
    x0 = np.array([1.0, 0.0, 0.0])
    z0 = np.array([0.0, math.cos(tau), -math.sin(tau)])
    y0 = np.cross(z0, x0)
    R_c0 = np.stack([x0, y0, z0])                    # camera from {0}
    p, y, r = (math.radians(a) for a in misalign_deg)
    R_c0 = rot_z(r) @ rot_y(y) @ rot_x(p) @ R_c0
    M = T01(0.0)                                     # {1} -> {0} at theta1 = 0
    R_c1 = R_c0 @ M
    C1 = to_torso(np.asarray(center0, dtype=float)[None, :], 0.0)[0]
    fx, fy, cx, cy, k1, k2 = intr
    return Camera(fx, fy, cx, cy, k1, k2, R_c1, C1, size[0], size[1])


class Rig:
    def __init__(self, name, left, right, deck_z0, h0, a3=1.0):
        self.name, self.left, self.right = name, left, right
        self.deck_z0 = deck_z0      # the deck surface below the gripper plane
        self.h0 = h0                # default gripper plane height z0 = h0
        self.a3 = a3

    @property
    def size(self):
        return self.left.width, self.left.height

    def with_right(self, right):
        return Rig(self.name, self.left, right, self.deck_z0, self.h0, self.a3)


def rig_vga():
    """Rig A, 640x480: 46 cm baseline, 2.05 m above the gripper plane, 42.5 deg down, barrel lenses."""
    left = _camera([-0.228, -0.12, 2.05], 42.5, (0.05, -0.1, 0.08),
                   (821.5, 820.0, 326.4, 236.8, -0.045, 0.008), (640, 480))
    right = _camera([0.232, -0.115, 2.047], 42.5, (-0.1, 0.4, 0.2),
                    (816.0, 815.2, 314.9, 238.1, -0.040, 0.006), (640, 480))
    return Rig("A 640x480", left, right, deck_z0=-0.32, h0=0.0)


def rig_sxga():
    """Rig B, 1280x960: 60 cm baseline, 1.80 m above the plane, 38 deg down, pincushion lenses."""
    left = _camera([-0.301, 0.05, 1.80], 38.0, (0.0, 0.0, 0.1),
                   (1421.0, 1418.5, 646.2, 476.0, 0.030, -0.005), (1280, 960))
    right = _camera([0.299, 0.054, 1.803], 38.0, (0.08, -0.5, -0.15),
                    (1416.5, 1414.0, 633.8, 479.5, 0.034, -0.006), (1280, 960))
    return Rig("B 1280x960", left, right, deck_z0=-0.45, h0=0.0)


def _fmt(x):
    return repr(float(x))


def model_yaml(rig, note="true rig (independent test set)"):
    """The rig in the product's model-file format (refined physical model, format 1)."""
    lines = [f"# {note}", "format: 1", "method: refined",
             f"image: {{width: {rig.left.width}, height: {rig.left.height}}}",
             # the file format requires its accuracy figures; the true rig has no fit
             "figures:", "  samples: 0", "  rms_reproj_px: 0", "  inliers: 0",
             "  holdout_samples: 0", "  mae_ed_m: 0", "  std_ed_m: 0", "  max_ed_m: 0",
             "refined:"]
    for side, cam in (("left", rig.left), ("right", rig.right)):
        lines.append(f"  {side}:")
        for key in ("fx", "fy", "cx", "cy", "k1", "k2"):
            lines.append(f"    {key}: {_fmt(getattr(cam, key))}")
        lines.append("    R:")
        for row in cam.R:
            lines.append("      - [" + ", ".join(_fmt(v) for v in row) + "]")
        lines.append("    t: [" + ", ".join(_fmt(v) for v in cam.t) + "]")
    return "\n".join(lines) + "\n"


def triangulate(rig, uvl, uvr):
    """Oracle: the true rig triangulating pixels (N,2)x2 -> points of {1} (midpoint of the two rays)."""
    dl = rig.left.rays_torso(uvl[:, 0], uvl[:, 1])
    dr = rig.right.rays_torso(uvr[:, 0], uvr[:, 1])
    cl, cr = rig.left.C1, rig.right.C1
    w = cl - cr
    a = np.sum(dl * dl, 1); b = np.sum(dl * dr, 1); c = np.sum(dr * dr, 1)
    d = dl @ w; e = dr @ w
    den = a * c - b * b
    s = (b * e - c * d) / den
    t = (a * e - b * d) / den
    return 0.5 * ((cl + s[:, None] * dl) + (cr + t[:, None] * dr))
