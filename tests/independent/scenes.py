"""The detection test set: stereo pairs of the independent rigs, each with its truth.

Every pair is drawn from a fixed seed, so the set is the same on every run.
The truth of a pair: whether a pipe hangs in the workspace, its grab point
(the axis' crossing of the gripper plane z0 = h0 in {0}), the torso angle
theta1, whether it is fully in both images, the right camera's knock (if any),
and the contrast of pipe and deck beside it as rendered (DN, left image).
"""

import math

import numpy as np

import render
import rig as rigmod

D73 = 0.073          # 2 7/8 in tubing, the pipe of the default trip-out
STAND_DIAMETERS = (0.0603, 0.0889, 0.1143, 0.127)

# finger-board positions of racked stands in {0}: beside and behind the workspace
FINGERS = [(-0.95, 1.55), (-0.82, 1.85), (-1.0, 2.15), (-0.78, 2.45), (-0.9, 2.7),
           (0.85, 1.6), (0.97, 1.9), (0.8, 2.2), (1.0, 2.5), (0.84, 2.75),
           (-0.35, 2.85), (0.1, 2.95), (0.45, 2.9)]


class Pair:
    def __init__(self, key, condition, rig, scene, theta1, h0, truth, right_cam=None):
        self.key, self.condition, self.rig, self.scene = key, condition, rig, scene
        self.theta1, self.h0, self.truth = theta1, h0, truth
        self.right_cam = right_cam or rig.right


def _stands(rng, rig, albedo_max, n, back=False):
    spots = list(range(10)) + ([10, 11, 12] if back else [])
    pick = rng.choice(spots, size=min(n, len(spots)), replace=False)
    out = []
    for k in pick:
        x, y = FINGERS[k]
        x += rng.uniform(-0.05, 0.05)
        y += rng.uniform(-0.05, 0.05)
        d = STAND_DIAMETERS[rng.integers(len(STAND_DIAMETERS))]
        tilt = rng.uniform(0, math.radians(1.5))
        az = rng.uniform(0, 2 * math.pi)
        a = [math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)]
        out.append(render.Cyl([x, y, rig.deck_z0], a, d / 2, 0.0, 6.0,
                              albedo_max * rng.uniform(0.55, 1.0), "stand", int(rng.integers(1 << 30)),
                              spec=rng.uniform(0, 0.3)))
    return out


def _light(kind, rng):
    sun = [rng.uniform(-0.6, 0.6), rng.uniform(-0.7, 0.2), 1.0]
    if kind == "day":
        return render.Light(sun_dir=sun, direct=0.7, ambient=0.35)
    if kind == "overcast":
        return render.Light(sun_dir=sun, direct=0.15, ambient=0.8, cast_pipe_shadow=False)
    if kind == "gradient":
        g = rng.normal(size=2)
        return render.Light(sun_dir=sun, direct=0.6, ambient=0.4,
                            gradient=(g / np.linalg.norm(g), rng.uniform(0.5, 0.8)))
    if kind == "shadow":
        ang = rng.uniform(0, math.pi)
        n = (math.cos(ang), math.sin(ang))
        # a mast member's shadow band over the workspace, through the grab area
        off = n[0] * rng.uniform(-0.2, 0.2) + n[1] * rng.uniform(1.6, 2.1) - 0.15
        return render.Light(sun_dir=sun, direct=0.75, ambient=0.3, band=(n, off, rng.uniform(0.15, 0.5), 0.3))
    if kind == "night":
        pos = np.array([rng.uniform(-1.8, -0.8), rng.uniform(0.5, 1.5), rng.uniform(2.6, 3.4)])
        aim = np.array([0.0, 2.0, -0.3]) - pos
        return render.Light(ambient=0.06, flood=(pos, 9.0, aim, math.cos(math.radians(50))))
    raise ValueError(kind)


def _deck(kind, rng, rig, albedo):
    stains = []
    for _ in range(int(rng.integers(0, 4)) if kind != "stained" else 6):
        stains.append((rng.uniform(-0.8, 0.8), rng.uniform(1.3, 2.8), rng.uniform(0.08, 0.35),
                       rng.uniform(0.05, 0.2), rng.uniform(0, math.pi), rng.uniform(0.25, 0.5)))
    base = {"stained": "plate"}.get(kind, kind)
    return render.Deck(base, rig.deck_z0, albedo, int(rng.integers(1 << 30)), stains)


def _pipe(rng, rig, grab, diameter, albedo, finish, tilt_max_deg=2.0, pin_end=False):
    tilt = rng.uniform(0, math.radians(tilt_max_deg))
    az = rng.uniform(0, 2 * math.pi)
    a = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)])
    s0 = (rig.deck_z0 - grab[2]) / a[2] - 0.05
    if pin_end:
        s0 = -rng.uniform(0.1, 0.2)      # the pipe ends in the air, below the plane
    seed = int(rng.integers(1 << 30))
    spec = {"plain": 0.25, "shiny": 0.9, "rust": 0.15, "mud": 0.1, "joint": 0.35, "galvanised": 0.6}[finish]
    cyls = [render.Cyl(grab, a, diameter / 2, s0, 6.0, albedo, "pipe", seed, spec=spec,
                       rust=0.45 if finish == "rust" else 0.0, mud=0.35 if finish == "mud" else 0.0)]
    if finish == "joint":
        s = rng.uniform(0.15, 0.5)
        cyls.append(render.Cyl(grab, a, diameter / 2 * 1.22, s, s + 0.17, albedo * 1.1, "pipe", seed + 1,
                               spec=0.5))
    return cyls, a


def _workspace_point(rng, theta1, h0, margin=0.0):
    q = np.array([rng.uniform(-0.38 + margin, 0.38 - margin), rng.uniform(1.45, 2.3), h0])
    c, s = math.cos(theta1), math.sin(theta1)
    return np.array([c * q[0] - s * q[1], s * q[0] + c * q[1], h0])


def visibility(rig, right_cam, theta1, grab, axis, radius):
    """'visible' (the axis from h0 to h0 + 0.5 m inside both images with a radius' margin), 'cut', 'out'."""
    s = np.linspace(-0.05, 0.5, 12)
    pts = grab + s[:, None] * axis
    p1 = rigmod.to_torso(pts, theta1)
    state = "visible"
    for cam in (rig.left, right_cam):
        uv = cam.project_torso(p1)
        depth = cam.cam_from_torso(p1)[:, 2]
        r_px = cam.fx * radius / depth
        inside = cam.visible(uv) & np.all(np.isfinite(uv), axis=1)
        full = inside & (uv[:, 0] > r_px + 1) & (uv[:, 0] < cam.width - r_px - 2)
        if not inside[:3].any():
            return "out"
        if not full.all():
            state = "cut"
    return state


def contrast(img, rig, theta1, grab, axis, radius):
    """Deck beside the pipe minus the pipe (DN) near the grab point's rows of the left image."""
    cam = rig.left
    vals = []
    for s in np.linspace(0.0, 0.4, 9):
        p = rigmod.to_torso((grab + s * axis)[None, :], theta1)
        u, v = cam.project_torso(p)[0]
        if not (np.isfinite(u) and 0 <= v < cam.height):
            continue
        w = cam.fx * 2 * radius / cam.cam_from_torso(p)[0, 2]
        row = img[int(round(v))].astype(float)
        ins = [int(round(u + k)) for k in np.linspace(-w / 3, w / 3, 7)]
        out = [int(round(u + sgn * (w / 2 + 3 + k))) for sgn in (-1, 1) for k in np.linspace(0, w / 2, 5)]
        if min(ins + out) < 0 or max(ins + out) >= cam.width:
            continue
        vals.append(row[out].mean() - row[ins].mean())
    return float(np.median(vals)) if vals else float("nan")


def _scene_kw(rng, light_kind, exposure):
    kw = dict(noise_sigma=rng.uniform(1.0, 2.5), shot=0.02, blur_sigma=rng.uniform(0.5, 1.1),
              vignette=rng.uniform(0.1, 0.3), gain=rng.uniform(190, 230), offset=4.0)
    if light_kind == "night":
        kw.update(gain=rng.uniform(260, 330), noise_sigma=rng.uniform(3.0, 4.5), shot=0.06)
    if exposure == "over":
        kw.update(gain=kw["gain"] * 1.9)
    elif exposure == "under":
        kw.update(gain=kw["gain"] * 0.32, noise_sigma=kw["noise_sigma"] * 0.8)
    return kw


# (condition, count, rig, settings); every pair draws its details from its own seed
PLAN = [
    ("low contrast (overcast)", 5, "A", dict(ratio=(0.92, 0.965), light="overcast", deck="plate")),
    ("medium contrast (overcast)", 4, "A", dict(ratio=(0.84, 0.9), light="overcast", deck="plate")),
    ("high contrast (sun)", 3, "A", dict(ratio=(0.3, 0.5), light="day", deck="planks_x")),
    ("deck planks along y0", 4, "A", dict(ratio=(0.45, 0.6), light="day", deck="planks_y")),
    ("deck grating", 4, "A", dict(ratio=(0.4, 0.55), light="day", deck="grating")),
    ("deck stains", 3, "A", dict(ratio=(0.45, 0.6), light="overcast", deck="stained")),
    ("light gradient", 3, "A", dict(ratio=(0.45, 0.6), light="gradient", deck="plate")),
    ("mast shadow band", 3, "A", dict(ratio=(0.45, 0.6), light="shadow", deck="planks_x")),
    ("night floodlight", 4, "A", dict(ratio=(0.35, 0.5), light="night", deck="plate")),
    ("over-exposed", 2, "A", dict(ratio=(0.35, 0.5), light="day", deck="plate", exposure="over")),
    ("under-exposed", 2, "A", dict(ratio=(0.35, 0.5), light="day", deck="plate", exposure="under")),
    ("finish shiny / rust / mud / joint", 4, "A", dict(ratio=(0.45, 0.6), light="day", deck="plate",
                                                        finish=("shiny", "rust", "mud", "joint"))),
    ("torso turned, tilted, h0 != 0", 4, "A", dict(ratio=(0.45, 0.6), light="day", deck="planks_x",
                                                   theta1=(-0.45, 0.2), h0=(-0.05, 0.15), tilt=3.0)),
    ("pin end in the air, motion blur", 2, "A", dict(ratio=(0.45, 0.6), light="day", deck="plate",
                                                     pin_end=True, motion=3.0)),
    ("pipe 60.3 mm", 2, "A", dict(ratio=(0.45, 0.6), light="day", deck="plate", diameter=0.0603)),
    ("pipe 88.9 mm", 2, "A", dict(ratio=(0.45, 0.6), light="day", deck="plate", diameter=0.0889)),
    ("pipe 114.3 mm", 2, "A", dict(ratio=(0.45, 0.6), light="day", deck="plate", diameter=0.1143)),
    ("partly out of view", 4, "A", dict(ratio=(0.45, 0.6), light="day", deck="plate", edge=True)),
    ("clutter only (no pipe)", 8, "A", dict(light=("day", "night", "shadow", "gradient"),
                                            deck=("plate", "planks_y", "grating", "stained"), nopipe=True)),
    ("knocked right camera 0.5-2 deg", 6, "A", dict(ratio=(0.45, 0.6), light="day", deck="plate",
                                                    knock=True)),
    ("B: daylight", 3, "B", dict(ratio=(0.5, 0.72), light="day", deck="planks_x")),
    ("B: night / grating", 2, "B", dict(ratio=(0.4, 0.55), light=("night", "day"), deck=("plate", "grating"))),
    ("B: clutter only (no pipe)", 2, "B", dict(light=("day", "night"), deck=("planks_y", "stained"),
                                               nopipe=True)),
    ("B: knocked right camera", 2, "B", dict(ratio=(0.45, 0.6), light="day", deck="plate", knock=True)),
    # field conditions added later: appended so that every older pair keeps its index and seed
    ("wet deck mirroring pipe and stands", 4, "A", dict(ratio=(0.45, 0.6), light=("overcast", "day"),
                                                        deck=("plate", "planks_x"), wet=True)),
    ("mist / steam", 4, "A", dict(ratio=(0.45, 0.6), light=("day", "overcast"), deck=("plate", "planks_x"),
                                  haze=True)),
    ("hose crossing in front at a slant", 4, "A", dict(ratio=(0.45, 0.6), light="day",
                                                       deck=("plate", "planks_x"), hose=True)),
    ("second pipe 0.3-0.5 m away (refusal right)", 4, "A", dict(ratio=(0.45, 0.6), light=("day", "overcast"),
                                                                  deck="plate", second=True)),
    ("bright galvanised pipe (refusal right)", 4, "A", dict(ratio=(1.35, 1.6), light="overcast",
                                                           deck=("plate", "planks_x"), finish=("galvanised",),
                                                           bright=True)),
]

# the short set the ctest runs (one or two of every kind)
QUICK = {"low contrast (overcast)": 2, "medium contrast (overcast)": 1, "high contrast (sun)": 1, "deck planks along y0": 1,
         "deck grating": 1, "night floodlight": 1, "mast shadow band": 1, "torso turned, tilted, h0 != 0": 1,
         "partly out of view": 1, "clutter only (no pipe)": 3, "knocked right camera 0.5-2 deg": 2,
         "B: daylight": 1, "B: knocked right camera": 1}


def _pick(v, i):
    return v[i % len(v)] if isinstance(v, tuple) and not isinstance(v[0], float) else v


def make_pairs(quick=False):
    rigs = {"A": rigmod.rig_vga(), "B": rigmod.rig_sxga()}
    pairs = []
    for ci, (cond, count, rk, st) in enumerate(PLAN):
        n = min(count, QUICK.get(cond, 0)) if quick else count
        for i in range(n):
            seed = 1000 * (ci + 1) + i
            rng = np.random.default_rng(seed)
            R = rigs[rk]
            light_kind = _pick(st.get("light", "day"), i)
            deck_kind = _pick(st.get("deck", "plate"), i)
            deck_alb = rng.uniform(0.5, 0.7)
            theta1 = rng.uniform(*st["theta1"]) if "theta1" in st else rng.uniform(-0.12, 0.08)
            h0 = rng.uniform(*st["h0"]) if "h0" in st else R.h0
            light = _light(light_kind, rng)
            deck = _deck(deck_kind, rng, R, deck_alb)
            truth = {"pipe": False, "theta1": theta1, "h0": h0, "rig": R.name}
            cyls = []
            if not st.get("nopipe"):
                diameter = st.get("diameter", D73)
                ratio = rng.uniform(*st["ratio"])
                finish = _pick(st.get("finish", "plain"), i) if "finish" in st else "plain"
                if st.get("edge"):
                    grab = _edge_point(rng, R, theta1, h0, diameter, i)
                else:
                    grab = _workspace_point(rng, theta1, h0)
                pipe_alb = min(deck_alb * ratio, 0.95) if st.get("bright") else deck_alb * ratio
                pc, axis = _pipe(rng, R, grab, diameter, pipe_alb, finish,
                                 tilt_max_deg=st.get("tilt", 2.0), pin_end=st.get("pin_end", False))
                cyls += pc
                truth.update(pipe=True, grab=[float(v) for v in grab], axis=[float(v) for v in axis],
                             diameter_m=diameter, finish=finish)
                stand_alb = deck_alb * ratio
                if st.get("bright"):
                    # a new, galvanised pipe lighter than the deck; the racked stands stay dark
                    stand_alb = deck_alb * rng.uniform(0.45, 0.6)
                    truth.update(expect="refusal", why="pipe lighter than the deck",
                                 pipe_to_deck_albedo=pipe_alb / deck_alb)
                if st.get("second"):
                    grab2, pc2, axis2 = _second_pipe(rng, R, grab, theta1, h0, diameter, deck_alb * ratio)
                    cyls += pc2
                    truth.update(expect="refusal", why="two pipes of the same size in the workspace",
                                 other_grabs=[[float(v) for v in grab2]], other_axes=[[float(v) for v in axis2]],
                                 separation_m=float(np.linalg.norm((grab2 - grab)[:2])))
                if st.get("hose"):
                    hose, info = _hose(rng, R, grab, axis, theta1, deck_alb)
                    cyls.append(hose)
                    truth["occluder"] = info
            else:
                stand_alb = deck_alb * rng.uniform(0.35, 0.6)
            cyls += _stands(rng, R, stand_alb, int(rng.integers(3, 7)), back=bool(st.get("nopipe")) or i % 2 == 1)
            kw = _scene_kw(rng, light_kind, st.get("exposure"))
            if st.get("motion"):
                kw["motion_px"] = st["motion"]
            if st.get("wet"):
                # gloss, the sky's radiance as the water mirrors it, the reflection's fade height (m)
                kw["wet"] = (rng.uniform(0.35, 0.55), rng.uniform(0.9, 1.2), rng.uniform(0.25, 0.6))
                truth["wet"] = dict(gloss=kw["wet"][0], sky=kw["wet"][1], fade_m=kw["wet"][2])
            if st.get("haze"):
                # transmittance over 3 m of 0.3-0.55 on average, airlight about as bright as the lit deck
                T3 = rng.uniform(0.3, 0.55)
                kw["haze"] = (-math.log(T3) / 3.0, rng.uniform(0.5, 0.8), int(rng.integers(1 << 30)))
                truth["haze"] = dict(transmittance_3m=T3, airlight=kw["haze"][1])
            scene = render.Scene(deck, light, cyls, seed=seed, **kw)
            right = R.right
            if st.get("knock"):
                axis_k = ("pitch", "yaw", "roll")[i % 3]
                ang = (0.5, 1.0, 2.0, 1.5, 0.75, 1.25)[i % 6] * (1 if i % 2 == 0 else -1)
                right = R.right.knocked(axis_k, math.radians(ang))
                truth["knock"] = f"{axis_k} {ang:+.2f} deg"
            if truth["pipe"]:
                truth["view"] = visibility(R, right, theta1, np.array(truth["grab"]), np.array(truth["axis"]),
                                           truth["diameter_m"] / 2)
                if "other_grabs" in truth:
                    truth["other_views"] = [visibility(R, right, theta1, np.array(g), np.array(a),
                                                       truth["diameter_m"] / 2)
                                            for g, a in zip(truth["other_grabs"], truth["other_axes"])]
            pairs.append(Pair(f"{rk}{ci:02d}_{i}", cond, R, scene, theta1, h0, truth, right))
    return pairs


def _second_pipe(rng, R, grab, theta1, h0, diameter, albedo):
    """A second pipe of the same size 0.3-0.5 m from the first, on the workspace's side of it."""
    c, s = math.cos(theta1), math.sin(theta1)
    q = np.array([c * grab[0] + s * grab[1], -s * grab[0] + c * grab[1]])     # in the theta1 = 0 frame
    d = rng.uniform(0.3, 0.5)
    dy = rng.uniform(-0.12, 0.12)
    dx = math.sqrt(d * d - dy * dy) * (-1.0 if q[0] > 0 else 1.0)
    q2 = q + [dx, dy]
    grab2 = np.array([c * q2[0] - s * q2[1], s * q2[0] + c * q2[1], h0])
    pc, axis2 = _pipe(rng, R, grab2, diameter, albedo * rng.uniform(0.95, 1.05), "plain")
    return grab2, pc, axis2


def _hose(rng, R, grab, axis, theta1, deck_alb):
    """A dark hose (or sling) crossing in front of the pipe at a slant, 0.3-0.6 m nearer the cameras,
    over the pipe's rows from the gripper plane to 0.35 m above it."""
    s_q = rng.uniform(0.0, 0.35)
    Q = grab + s_q * axis
    cmid = rigmod.to_base(((R.left.C1 + R.right.C1) / 2)[None, :], theta1)[0]
    v = (cmid - Q) / np.linalg.norm(cmid - Q)
    e_r = np.cross(v, [0.0, 0.0, 1.0])
    e_r /= np.linalg.norm(e_r)
    e_u = np.cross(e_r, v)
    phi = rng.uniform(25, 60) * (1 if rng.random() < 0.5 else -1)
    a = math.cos(math.radians(phi)) * e_u + math.sin(math.radians(phi)) * e_r
    d = rng.uniform(0.3, 0.6)
    dia = rng.uniform(0.04, 0.06)
    hose = render.Cyl(Q + d * v, a, dia / 2, -1.0, 1.0, deck_alb * rng.uniform(0.25, 0.5), "hose",
                      int(rng.integers(1 << 30)), spec=0.3)
    return hose, dict(kind="hose", diameter_m=dia, crosses_m_above_plane=float(s_q * axis[2]),
                      slant_deg=float(phi), in_front_m=float(d))


def _edge_point(rng, R, theta1, h0, diameter, i):
    """A grab point whose pipe straddles the left or right border of one image."""
    cam = R.right if i % 2 == 0 else R.left
    y = rng.uniform(1.5, 2.2)
    target_u = -0.2 * cam.fx * diameter / 2.5 if i % 2 == 0 else cam.width - 1 + 0.2 * cam.fx * diameter / 2.5
    # search x0 along the row (in the theta1 = 0 frame) for the wanted image column
    xs = np.linspace(-1.2, 1.2, 2401)
    q = np.stack([xs, np.full_like(xs, y), np.full_like(xs, h0 + 0.2)], 1)
    u = cam.project_torso(rigmod.to_torso(q, 0.0))[:, 0]
    x = xs[np.nanargmin(np.abs(u - target_u))]
    c, s = math.cos(theta1), math.sin(theta1)
    return np.array([c * x - s * y, s * x + c * y, h0])


def render_pair(p):
    left = render.render(p.scene, p.rig.left, p.theta1, p.scene.seed * 2 + 1)
    right = render.render(p.scene, p.right_cam, p.theta1, p.scene.seed * 2 + 2)
    if p.truth["pipe"]:
        p.truth["contrast_dn"] = contrast(left, p.rig, p.theta1, np.array(p.truth["grab"]),
                                          np.array(p.truth["axis"]), p.truth["diameter_m"] / 2)
    return left, right
