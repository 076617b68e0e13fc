"""An independent stereo renderer of the TDH workspace (numpy only).

What it draws follows thesis 1.2.4 and DESIGN.md section 5: a near-vertical
pipe hanging through the gripper plane, darker than the deck beside it, shaded
as a lit cylinder (diffuse + a specular stripe, rust or mud patches, a tool
joint), over a deck with its own texture (planks, grating, painted plate,
stains), racked stands of other diameters as clutter, and the light of a rig
(sun, gradient, a mast's shadow band, a night floodlight, exposure), then lens
blur, vignetting and sensor noise. Ray casting: the deck at one ray per pixel,
the cylinders at 4 rays per pixel across inside their image bounding boxes, so
edges carry sub-pixel information as a real sensor's do.
"""

import math
import struct
import zlib

import numpy as np

import rig as rigmod

SSX, SSY = 4, 1   # supersampling of the cylinders (their edges are near-vertical)


# ---------------------------------------------------------------- noise textures
class ValueNoise:
    """Smooth lattice noise in [0, 1] (bilinear, smoothstep), a few octaves."""

    def __init__(self, seed, size=257):
        self.tab = np.random.default_rng(seed).random((size, size)).astype(np.float32)
        self.flat = self.tab.ravel()
        self.size = size - 1

    def __call__(self, x, y, scale, octaves=3):
        x = np.asarray(x, dtype=np.float32)
        y = np.asarray(y, dtype=np.float32)
        total = np.zeros(x.shape, dtype=np.float32)
        amp, norm, s = 1.0, 0.0, scale
        n = self.size + 1
        for o in range(octaves):
            u = x * np.float32(1.0 / s) + np.float32(17.3 * o + 1000.0)
            v = y * np.float32(1.0 / s) + np.float32(5.1 * o + 1000.0)
            i = u.astype(np.int32)
            j = v.astype(np.int32)
            fu = u - i
            fv = v - j
            fu = fu * fu * (3 - 2 * fu)
            fv = fv * fv * (3 - 2 * fv)
            i %= self.size
            j %= self.size
            k = i * n + j
            t = self.flat
            a = t[k] + (t[k + n] - t[k]) * fu
            b = t[k + 1] + (t[k + n + 1] - t[k + 1]) * fu
            total += np.float32(amp) * (a + (b - a) * fv)
            norm += amp
            amp *= 0.5
            s *= 0.5
        return total / np.float32(norm)


# ---------------------------------------------------------------- scene description
class Cyl:
    """A finite cylinder: axis P + s a, s in [s0, s1], radius r; kind 'pipe' or 'stand'."""

    def __init__(self, P, a, r, s0, s1, albedo, kind, seed, spec=0.0, rust=0.0, mud=0.0):
        self.P = np.asarray(P, float)
        a = np.asarray(a, float)
        self.a = a / np.linalg.norm(a)
        self.r, self.s0, self.s1 = float(r), float(s0), float(s1)
        self.albedo, self.kind, self.spec = float(albedo), kind, float(spec)
        self.rust, self.mud = float(rust), float(mud)
        self.noise = ValueNoise(seed)


class Light:
    """Sun (direction) or floodlight (position), ambient, gradient, shadow band."""

    def __init__(self, sun_dir=(0.3, -0.5, 0.8), direct=0.75, ambient=0.35,
                 flood=None, gradient=None, band=None, cast_pipe_shadow=True):
        d = np.asarray(sun_dir, float)
        self.sun = d / np.linalg.norm(d)
        self.direct, self.ambient = direct, ambient
        self.flood = flood            # (position (3,), power, cone axis (3,), cone cos)
        self.gradient = gradient      # (direction in xy, per metre)
        self.band = band              # (normal in xy, offset m, width m, remaining fraction)
        self.cast_pipe_shadow = cast_pipe_shadow

    def incident(self, X):
        """Direction to the light (N,3) and its irradiance (N,) at points X (N,3), before shadows."""
        if self.flood is not None:
            pos, power, axis, cone_cos = self.flood
            v = pos - X
            dist = np.linalg.norm(v, axis=1)
            L = v / dist[:, None]
            ax = np.asarray(axis, float) / np.linalg.norm(axis)
            c = -(L @ ax)
            spot = np.clip((c - cone_cos) / (1 - cone_cos) * 3.0, 0, 1)
            E = power * spot / (dist * dist)
        else:
            L = np.broadcast_to(self.sun, X.shape)
            E = np.full(X.shape[0], self.direct)
        if self.gradient is not None:
            g, k = self.gradient
            E = E * np.clip(1.0 + k * (X[:, 0] * g[0] + X[:, 1] * g[1]), 0.05, None)
        return L, E

    def band_factor(self, X):
        if self.band is None:
            return np.ones(X.shape[0])
        n, off, w, keep = self.band
        # the mast's shadow is cast along the sun: project the point to z0 = 0 along it
        Xs = X[:, :2] - self.sun[None, :2] / self.sun[2] * X[:, 2:3]
        d = Xs @ np.asarray(n, float) - off
        inside = np.clip(np.minimum(d, w - d) / 0.03 + 0.5, 0, 1)   # 3 cm penumbra
        return 1.0 - (1.0 - keep) * inside


class Deck:
    """kind: planks_x, planks_y, grating or plate; stains: list of (x, y, rx, ry, angle, darkness)."""

    def __init__(self, kind, z0, albedo, seed, stains=()):
        self.kind, self.z0, self.albedo = kind, z0, albedo
        self.noise = ValueNoise(seed + 1000)
        self.rng_seed = seed
        self.stains = list(stains)

    def reflectance(self, x, y):
        a = self.albedo
        n = self.noise
        if self.kind in ("planks_x", "planks_y"):
            along, across = (x, y) if self.kind == "planks_x" else (y, x)
            width = 0.16
            k = np.floor(across / width)
            frac = across / width - k
            plank = 0.85 + 0.3 * ValueNoise(self.rng_seed + 7).tab[(k.astype(np.int64) % 256), 3]
            grain = 0.9 + 0.2 * n(along * 0.15, across * 4.0, 0.05, 2)
            seam = np.where((frac < 0.035) | (frac > 0.985), 0.45, 1.0)
            r = a * plank * grain * seam
        elif self.kind == "grating":
            px, py = 0.034, 0.10
            fx = np.mod(x, px) / px
            fy = np.mod(y, py) / py
            bar = (fx < 0.16) | (fy < 0.06)
            r = np.where(bar, a * 1.15, a * 0.62) * (0.92 + 0.16 * n(x, y, 0.3, 2))
        else:  # painted steel plate, worn
            r = a * (0.85 + 0.3 * n(x, y, 0.25, 3))
        for (sx, sy, rx, ry, ang, dark) in self.stains:
            c, s = math.cos(ang), math.sin(ang)
            u = ((x - sx) * c + (y - sy) * s) / rx
            v = (-(x - sx) * s + (y - sy) * c) / ry
            q = u * u + v * v + 0.35 * (n(x * 3, y * 3, 0.2, 2) - 0.5)
            r = r * (1.0 - dark * np.clip((1.0 - q) * 4.0, 0, 1))
        return r


class Scene:
    """wet: (gloss, sky radiance, fade m) of a wet deck; haze: (beta per m, airlight, seed) of mist or steam."""

    def __init__(self, deck, light, cyls, gain=200.0, offset=4.0, noise_sigma=1.5,
                 shot=0.02, blur_sigma=0.7, motion_px=0.0, vignette=0.2, seed=0, wet=None, haze=None):
        self.deck, self.light, self.cyls = deck, light, cyls
        self.wet, self.haze = wet, haze
        self.haze_noise = ValueNoise(haze[2]) if haze is not None else None
        self.gain, self.offset = gain, offset
        self.noise_sigma, self.shot = noise_sigma, shot
        self.blur_sigma, self.motion_px, self.vignette = blur_sigma, motion_px, vignette
        self.seed = seed


# ---------------------------------------------------------------- ray casting
def _cyl_hit(C, D, cyl, zmin, t_min=0.0):
    """Nearest hit parameter t > t_min along rays C + t D (D (N,3); C one origin (3,) or one per ray (N,3))
    above the deck z0 = zmin; inf where missed."""
    C = np.broadcast_to(C, D.shape)
    a = cyl.a
    w = C - cyl.P
    wa = w @ a
    Da = D @ a
    wp = w - wa[:, None] * a
    Dp = D - Da[:, None] * a
    A = np.einsum("ij,ij->i", Dp, Dp)
    B = 2.0 * np.einsum("ij,ij->i", Dp, wp)
    Cc = np.einsum("ij,ij->i", wp, wp) - cyl.r * cyl.r
    disc = B * B - 4 * A * Cc
    t = np.full(D.shape[0], np.inf)
    ok = (disc >= 0) & (A > 1e-12)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    t0 = (-B - sq) / (2 * np.where(ok, A, 1.0))
    s = wa + t0 * Da
    ok &= (t0 > t_min) & (s >= cyl.s0) & (s <= cyl.s1) & (C[:, 2] + t0 * D[:, 2] >= zmin)
    t[ok] = t0[ok]
    return t


def _shade_cyl(cyl, X, D, light, cyls):
    s = (X - cyl.P) @ cyl.a
    foot = cyl.P + s[:, None] * cyl.a
    nrm = (X - foot) / cyl.r
    L, E = light.incident(X)
    E = E * light.band_factor(X)
    ndl = np.clip(np.einsum("ij,ij->i", nrm, L), 0, None)
    # albedo patches: rust (brighter, rough) and mud (much brighter), on the surface coordinates
    ang = np.arctan2(nrm @ np.cross(cyl.a, [1.0, 0, 0]) if abs(cyl.a[0]) < 0.9 else nrm[:, 1], nrm[:, 0])
    u = ang * cyl.r
    alb = np.full(X.shape[0], cyl.albedo) * (0.93 + 0.14 * cyl.noise(u * 6, s * 6, 0.2, 2))
    if cyl.rust > 0:
        m = np.clip((cyl.noise(u + 3.0, s, 0.07, 3) - (1 - cyl.rust)) * 8, 0, 1)
        alb = alb * (1 + 0.45 * m)
    if cyl.mud > 0:
        m = np.clip((cyl.noise(u + 9.0, s * 0.7, 0.12, 3) - (1 - cyl.mud)) * 6, 0, 1)
        alb = alb * (1 - m) + 0.42 * m
    rad = alb * (light.ambient + E * ndl)
    if cyl.spec > 0:
        V = -D
        H = L + V
        H = H / np.linalg.norm(H, axis=1, keepdims=True)
        ndh = np.clip(np.einsum("ij,ij->i", nrm, H), 0, None)
        rad = rad + cyl.spec * E * ndh ** 40
    return rad


def _pipe_shadow(X, light, cyls):
    """Deck points in the shadow of a cylinder (sun only): 1 lit, 0 shadowed."""
    f = np.ones(X.shape[0])
    if light.flood is not None or not light.cast_pipe_shadow:
        return f
    Ls = light.sun
    for c in cyls:
        n = np.cross(Ls, c.a)
        nn = np.linalg.norm(n)
        if nn < 1e-6:
            continue
        n /= nn
        dist = np.abs((X - c.P) @ n)
        # the axis parameter of the closest approach, to respect the cylinder's ends
        w = X - c.P
        b = Ls @ c.a
        sa = (w @ c.a - b * (w @ Ls)) / (1 - b * b)
        inside = (dist < c.r) & (sa >= c.s0) & (sa <= c.s1)
        f[inside] = 0.0
    return f


def _deck_radiance(scene, C0, D0):
    dz = D0[:, 2]
    t = np.where(dz < -1e-6, (scene.deck.z0 - C0[2]) / np.where(dz < -1e-6, dz, -1.0), np.inf)
    X = C0 + np.where(np.isfinite(t), t, 0.0)[:, None] * D0
    refl = scene.deck.reflectance(X[:, 0], X[:, 1])
    L, E = scene.light.incident(X)
    E = E * scene.light.band_factor(X) * _pipe_shadow(X, scene.light, scene.cyls)
    rad = refl * (scene.light.ambient + E * np.clip(L[:, 2], 0, None))
    if scene.wet is not None:
        rad = _wet_deck(scene, X, D0, rad, np.isfinite(t))
    rad[~np.isfinite(t)] = 0.5 * scene.light.ambient
    if scene.haze is not None:
        rad = _hazed(scene, rad, t, X)
    return rad


def _wet_deck(scene, X, D0, rad, on_deck):
    """A wet, glossy deck: the diffuse part darkened (water fills the surface) plus a mirror image.

    Each deck point mirrors what its reflected ray meets: a cylinder (pipe, stands, hose)
    or the bright sky. Standing water is not a flat mirror: the image of a point fades to
    the sky's radiance with its height above the deck (exp(-h / fade)), so a pipe's
    reflection is darkest where the pipe meets the deck and fades away from it. Dry
    patches (a smooth noise over the deck) mirror nothing.
    """
    gloss, sky, fade = scene.wet
    idx = np.nonzero(on_deck)[0]
    Xd, Dr = X[idx], D0[idx].copy()
    Dr[:, 2] = -Dr[:, 2]
    Lr = np.full(idx.size, float(sky))
    tbest = np.full(idx.size, np.inf)
    for c in scene.cyls:
        t = _cyl_hit(Xd, Dr, c, scene.deck.z0, t_min=1e-6)
        hit = t < tbest
        if hit.any():
            Xh = Xd[hit] + t[hit, None] * Dr[hit]
            val = _shade_cyl(c, Xh, Dr[hit], scene.light, scene.cyls)
            k = np.exp(-(Xh[:, 2] - scene.deck.z0) / fade)
            Lr[hit] = sky + (val - sky) * k
            tbest[hit] = t[hit]
    n = scene.deck.noise(X[idx, 0] + 31.0, X[idx, 1] + 17.0, 0.5, 2)
    g = gloss * np.clip((n - 0.25) * 4.0, 0, 1)
    out = rad.copy()
    out[idx] = (1 - g) * 0.7 * rad[idx] + g * Lr
    return out


def _hazed(scene, rad, t, X):
    """Mist or steam between the camera and a surface point at distance t: Koschmieder's law,
    L = L0 T + A (1 - T), T = exp(-beta t), beta varying over the floor (drifting wisps)."""
    beta0, air, _ = scene.haze
    dens = 0.6 + 0.8 * scene.haze_noise(X[:, 0], X[:, 1], 0.6, 2)
    T = np.where(np.isfinite(t), np.exp(-beta0 * dens * np.where(np.isfinite(t), t, 0.0)), 0.0)
    return rad * T + air * (1 - T)


def _cyl_outline(cam, theta1, cyl, zmin):
    """Image points (N,2) of the cylinder's surface, dense along its axis, in front of the camera."""
    s = np.linspace(cyl.s0, cyl.s1, 1500)
    pts = cyl.P + s[:, None] * cyl.a
    pts = pts[pts[:, 2] >= zmin - cyl.r]
    e1 = np.cross(cyl.a, [0.0, 0.0, 1.0] if abs(cyl.a[2]) < 0.9 else [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(cyl.a, e1)
    ring = [pts + cyl.r * 1.1 * (math.cos(k * math.pi / 4) * e1 + math.sin(k * math.pi / 4) * e2)
            for k in range(8)]
    p1 = rigmod.to_torso(np.concatenate(ring), theta1)
    front = cam.cam_from_torso(p1)[:, 2] > 0.05
    uv = cam.project_torso(p1[front])
    return uv[np.all(np.isfinite(uv), axis=1)]


STRIP = 16   # rows per strip: a long slanted cylinder is cast in short, narrow boxes


def _gauss_kernel(sigma):
    if sigma <= 0.05:
        return np.array([1.0])
    h = int(math.ceil(3 * sigma))
    x = np.arange(-h, h + 1)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    return k / k.sum()


def _conv_sep(img, kx, ky):
    out = img
    if kx.size > 1:
        h = kx.size // 2
        p = np.pad(out, ((0, 0), (h, h)), mode="edge")
        out = sum(kx[i] * p[:, i:i + out.shape[1]] for i in range(kx.size))
    if ky.size > 1:
        h = ky.size // 2
        p = np.pad(out, ((h, h), (0, 0)), mode="edge")
        out = sum(ky[i] * p[i:i + out.shape[0], :] for i in range(ky.size))
    return out


_ray_cache = {}


def _pixel_rays(cam):
    key = id(cam)
    if key not in _ray_cache:
        v, u = np.mgrid[0:cam.height, 0:cam.width].astype(float)
        _ray_cache[key] = (cam, cam.rays_torso(u.ravel(), v.ravel()))
    return _ray_cache[key][1]


def render(scene, cam, theta1, noise_seed):
    """One 8-bit image of the scene seen by cam with the torso at theta1."""
    W, H = cam.width, cam.height
    C0 = rigmod.to_base(cam.C1[None, :], theta1)[0]
    D0 = rigmod.to_base(_pixel_rays(cam), theta1)
    rad = _deck_radiance(scene, C0, D0).reshape(H, W)
    for cyl_group, (u0, v0, u1, v1) in _groups(cam, theta1, scene.cyls, scene.deck.z0):
        nu, nv = u1 - u0 + 1, v1 - v0 + 1
        su = u0 - 0.5 + (np.arange(nu * SSX) + 0.5) / SSX
        sv = v0 - 0.5 + (np.arange(nv * SSY) + 0.5) / SSY
        gu, gv = np.meshgrid(su, sv)
        Ds = rigmod.to_base(cam.rays_torso(gu.ravel(), gv.ravel()), theta1)
        tbest = np.full(Ds.shape[0], np.inf)
        val = np.zeros(Ds.shape[0])
        for c in cyl_group:
            t = _cyl_hit(C0, Ds, c, scene.deck.z0)
            hit = t < tbest
            if hit.any():
                X = C0 + t[hit, None] * Ds[hit]
                val[hit] = _shade_cyl(c, X, Ds[hit], scene.light, scene.cyls)
                if scene.haze is not None:
                    val[hit] = _hazed(scene, val[hit], t[hit], X)
                tbest[hit] = t[hit]
        covered = np.isfinite(tbest).reshape(nv * SSY, nu * SSX)
        val = val.reshape(nv * SSY, nu * SSX)
        cov = covered.reshape(nv, SSY, nu, SSX).mean(axis=(1, 3))
        sumv = (val * covered).reshape(nv, SSY, nu, SSX).sum(axis=(1, 3)) / (SSX * SSY)
        patch = rad[v0:v1 + 1, u0:u1 + 1]
        rad[v0:v1 + 1, u0:u1 + 1] = patch * (1 - cov) + sumv
    # optics: blur (focus, plus horizontal motion while the pipe sways), vignetting
    kx = _gauss_kernel(scene.blur_sigma)
    if scene.motion_px > 0.5:
        n = int(round(scene.motion_px))
        kx = np.convolve(kx, np.ones(n) / n)
    rad = _conv_sep(rad, kx, _gauss_kernel(scene.blur_sigma))
    v, u = np.mgrid[0:H, 0:W]
    r2 = ((u - W / 2) ** 2 + (v - H / 2) ** 2) / (W / 2) ** 2
    rad = rad * (1 - scene.vignette * r2 / 1.56)
    dn = scene.gain * rad + scene.offset
    rng = np.random.default_rng(noise_seed)
    sigma = np.sqrt(scene.noise_sigma ** 2 + scene.shot * np.clip(dn, 0, None))
    dn = dn + rng.standard_normal(dn.shape) * sigma
    return np.clip(np.rint(dn), 0, 255).astype(np.uint8)


def _groups(cam, theta1, cyls, zmin):
    """Boxes to cast, per strip of rows: cylinders whose spans overlap in a strip are cast together."""
    outlines = [(c, _cyl_outline(cam, theta1, c, zmin)) for c in cyls]
    for v0 in range(0, cam.height, STRIP):
        v1 = min(v0 + STRIP, cam.height) - 1
        spans = []
        for c, uv in outlines:
            sel = uv[(uv[:, 1] >= v0 - 3) & (uv[:, 1] <= v1 + 3)]
            if sel.size == 0:
                continue
            u0 = max(int(math.floor(sel[:, 0].min())) - 2, 0)
            u1 = min(int(math.ceil(sel[:, 0].max())) + 2, cam.width - 1)
            if u0 <= u1:
                spans.append([u0, u1, [c]])
        spans.sort(key=lambda x: x[0])
        merged = []
        for sp in spans:
            if merged and sp[0] <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], sp[1])
                merged[-1][2] += sp[2]
            else:
                merged.append(sp)
        for u0, u1, group in merged:
            yield group, (u0, v0, u1, v1)


# ---------------------------------------------------------------- PNG writer
def write_png(path, img):
    h, w = img.shape
    raw = b"".join(b"\x00" + img[i].tobytes() for i in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)))
        f.write(chunk(b"IDAT", zlib.compress(raw, 3)))
        f.write(chunk(b"IEND", b""))
