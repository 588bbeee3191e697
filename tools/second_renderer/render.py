"""A second stereo renderer, written apart from seadock's, for checking the
estimator on images it was not tuned on.

It shares nothing with `crates/sim` but the conventions of docs/INTERFACE.md
(the paper's rig, the built-in marker, Σ_M in Σ_H, the left optical frame)
and differs from it on purpose: each pixel's ray is cast against three
spheres and a textured panel with numpy; the balls are Lambertian with a
hard terminator (ambient 0.2 of the direct light, a Phong highlight) under
one light from above, tilted up to 40° in any azimuth; the water is
`J e^(-c z) + B∞ (1 - e^(-c z))` per channel, its forward scatter one
Gaussian blur of the whole image mixed with the sharp one; the sensor a
fixed exposure, gamma 1/2.2, Gaussian noise of 2 levels and JPEG at quality
75, 90 or 95 (`exposure=` scales the exposure, `noise=` sets the noise in
levels, `quality=` every image's JPEG quality; the scenes stay the seed's).

    python3 render.py WATER N SEED OUT_DIR [toe=DEG] [baseline=MM] [marker=wide|absent] [clutter=1]
                      [exposure=SCALE] [noise=DN] [quality=Q]
    python3 evaluate.py OUT_DIR [seadock estimate flags...]

writes `OUT_DIR/K_left.jpg`, `K_right.jpg` and `truth.json` (each pose's
Σ_M origin in Σ_H and its ball centres in the left optical frame, mm), with
another rig (the right camera turned in by `toe`, `baseline` from the left)
its OpenCV calibration `rig.yml`, with the `wide` marker (50 mm balls
further apart) its `marker.toml`; `absent` renders the same scenes without
the marker (its truth has no balls: any detection is a false one);
`clutter=1` adds a float in a ball's colour beside the marker and often a
pole in front of a ball; `evaluate.py` scores `seadock estimate` against
them. WATER is clear, coastal, harbour or turbid. Needs numpy, scipy and
pillow.
"""
import json
import math
import os
import sys

import numpy as np
from PIL import Image
from scipy.ndimage import gaussian_filter

# The paper's rig (docs/INTERFACE.md): 640×480, f = 600 px, 178 mm baseline.
W, H, F, CX, CY, B = 640, 480, 600.0, 319.5, 239.5, 178.0
# Markers: per ball its name, centre in Σ_M (mm), albedo (linear RGB) and
# radius (mm). "builtin" is seadock's default marker; "wide" another one
# (50 mm balls further apart), given to seadock by the marker.toml written
# beside the pairs.
MARKERS = {
    "builtin": [("red", (0, 0, -55), (0.75, 0.08, 0.06), 20.0),
                ("green", (0, -60, 30), (0.08, 0.6, 0.15), 20.0),
                ("blue", (-25, 60, 40), (0.07, 0.15, 0.75), 20.0)],
    "wide": [("red", (0, 0, -70), (0.75, 0.08, 0.06), 25.0),
             ("green", (0, -80, 25), (0.08, 0.6, 0.15), 25.0),
             ("blue", (-30, 75, 45), (0.07, 0.15, 0.75), 25.0)],
}
HUES = {"red": 0.0, "green": 120.0, "blue": 240.0}

# Per water: beam attenuation c per metre (r, g, b), the veiling light B∞
# (linear), the forward-scatter blur in px per metre of range, and the
# rate (per metre) at which the sharp share e^(-keep z) falls.
WATERS = {
    "clear": dict(c=(0.45, 0.12, 0.08), binf=(0.05, 0.25, 0.42), sig=0.5, keep=0.05),
    "coastal": dict(c=(1.3, 0.9, 1.1), binf=(0.10, 0.30, 0.25), sig=2.0, keep=0.5),
    "harbour": dict(c=(2.2, 1.8, 2.6), binf=(0.22, 0.30, 0.12), sig=4.0, keep=1.2),
    "turbid": dict(c=(4.5, 4.2, 4.6), binf=(0.30, 0.34, 0.30), sig=8.0, keep=3.0),
}
EXPOSURE = 1.6
NOISE_DN = 2.0


def rotation(roll, pitch, yaw):
    """R = Rz(yaw) Ry(pitch) Rx(roll), degrees."""
    r, p, y = map(math.radians, (roll, pitch, yaw))
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


class Rig:
    """The left camera in the default mount of Σ_H (at y_H = −baseline/2,
    looking along x_H); the right camera `baseline` to its right, turned
    in by `toe_deg` about its y axis: `X_right = R X_left + T`, OpenCV's
    convention."""

    def __init__(self, baseline=B, toe_deg=0.0):
        self.baseline = baseline
        a = math.radians(toe_deg)
        # Turned toward the left camera's axis (what is ahead moves right in
        # its image): X_right's x gains z sin a.
        self.R = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
        self.T = -self.R @ np.array([baseline, 0.0, 0.0])

    def point(self, p, side):
        """A point of Σ_H in a camera's optical frame."""
        left = np.array([p[1] + self.baseline / 2, p[2], p[0]])
        return left if side == "left" else self.R @ left + self.T

    def direction(self, v, side):
        """A direction of Σ_H in a camera's optical frame."""
        left = np.array([v[1], v[2], v[0]])
        return left if side == "left" else self.R @ left

    def opencv_yaml(self):
        """The rig as OpenCV FileStorage YAML (docs/INTERFACE.md)."""
        m = f"[ {F}, 0., {CX}, 0., {F}, {CY}, 0., 0., 1. ]"
        mat = lambda name, rows, cols, data: (
            f"{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: {data}\n")
        fmt = lambda a: "[ " + ", ".join(repr(float(x)) for x in np.ravel(a)) + " ]"
        return ("%YAML:1.0\n---\n" + f"image_width: {W}\nimage_height: {H}\n"
                + mat("M1", 3, 3, m) + mat("D1", 1, 5, "[ 0., 0., 0., 0., 0. ]")
                + mat("M2", 3, 3, m) + mat("D2", 1, 5, "[ 0., 0., 0., 0., 0. ]")
                + mat("R", 3, 3, fmt(self.R)) + mat("T", 3, 1, fmt(self.T)))


def render(rig, balls, side, rot, t, water, light, panel_rgb, rng, clutter=((), ()),
           sensor=(EXPOSURE, NOISE_DN)):
    """One camera's image (uint8 RGB) of the marker at (rot, t) in Σ_H, with
    `clutter`'s distractor spheres (centre in Σ_H, albedo, radius) and
    poles (a point and an axis in Σ_H, radius, albedo) in front of it."""
    light = rig.direction(light, side)
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float64)
    d = np.stack([(uu - CX) / F, (vv - CY) / F, np.ones_like(uu)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    # The panel: the plane x_M = 45 mm behind the balls, 500 × 400 mm.
    n = rig.direction(rot @ np.array([1.0, 0, 0]), side)
    behind = 45.0 + max((c[0] for _, c, _, _ in balls), default=0.0)
    centre = rig.point(rot @ np.array([behind, 0, 0]) + t, side)
    denom = d @ n
    tp = np.where(np.abs(denom) > 1e-9, (centre @ n) / denom, np.inf)
    local = d * tp[..., None] - centre
    ly = local @ rig.direction(rot @ np.array([0, 1.0, 0]), side)
    lz = local @ rig.direction(rot @ np.array([0, 0, 1.0]), side)
    on_panel = (tp > 0) & (np.abs(ly) < 250) & (np.abs(lz) < 200)
    texture = 1.0 + 0.15 * np.sin(ly / 17.0) * np.cos(lz / 23.0)
    panel_light = max(0.0, -(n @ light)) * 0.8 + 0.3
    rad = np.where(on_panel[..., None], np.array(panel_rgb) * (texture * panel_light)[..., None], 0.0)
    dist = np.where(on_panel, tp, np.inf)
    distractors, poles = clutter
    spheres = [(rig.point(rot @ np.array(c, float) + t, side), albedo, R) for _, c, albedo, R in balls]
    spheres += [(rig.point(np.array(c), side), albedo, R) for c, albedo, R in distractors]
    for c, albedo, R in spheres:
        along = d @ c
        miss2 = c @ c - along ** 2
        hit = (miss2 < R * R) & (along > 0)
        tb = along - np.sqrt(np.maximum(R * R - miss2, 0))
        nearer = hit & (tb < dist)
        normal = (d * tb[..., None] - c) / R
        lambert = np.maximum(0.0, -(normal @ light))
        half = -light - d
        half /= np.linalg.norm(half, axis=-1, keepdims=True)
        highlight = np.maximum(0.0, (normal * half).sum(-1)) ** 30 * 0.25
        shade = np.array(albedo) * (0.9 * lambert + 0.2)[..., None] + highlight[..., None]
        rad = np.where(nearer[..., None], shade, rad)
        dist = np.where(nearer, tb, dist)
    for point, axis, R, albedo in poles:
        p0, a = rig.point(np.array(point), side), rig.direction(np.array(axis), side)
        w = d - (d @ a)[..., None] * a
        q = -p0 + (p0 @ a) * a
        qa, qb, qc = (w * w).sum(-1), 2 * (w @ q), q @ q - R * R
        disc = qb * qb - 4 * qa * qc
        tc = (-qb - np.sqrt(np.maximum(disc, 0))) / (2 * np.maximum(qa, 1e-12))
        nearer = (disc > 0) & (tc > 0) & (tc < dist)
        out = d * tc[..., None] - p0
        normal = out - (out @ a)[..., None] * a
        normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-9)
        shade = albedo * (0.9 * np.maximum(0.0, -(normal @ light)) + 0.2)
        rad = np.where(nearer[..., None], shade[..., None] * np.ones(3), rad)
        dist = np.where(nearer, tc, dist)
    c = np.array(water["c"]) / 1000.0
    z = np.where(np.isfinite(dist), dist, 3000.0)
    through = np.exp(-c[None, None, :] * z[..., None])
    img = rad * through + np.array(water["binf"]) * (1 - through)
    seen = np.isfinite(dist)
    z_mid = float(np.median(z[seen])) if seen.any() else 1000.0
    sigma = water["sig"] * z_mid / 1000.0 * 2.0
    if sigma > 0.3:
        blurred = np.stack([gaussian_filter(img[..., k], sigma) for k in range(3)], -1)
        sharp = math.exp(-water["keep"] * z_mid / 1000.0)
        img = sharp * img + (1 - sharp) * blurred
    exposure, noise = sensor
    dn = np.clip(img * exposure, 0, 1) ** (1 / 2.2) * 255 + rng.normal(0, noise, img.shape)
    return np.clip(np.round(dn), 0, 255).astype(np.uint8)


def clutter(rng, balls, rot, t):
    """A distractor sphere in a ball's colour beside the marker (a float or
    a buoy, 25–40 mm, 110–180 mm from its centre), and with probability
    0.6 a grey pole (6–12 mm) in front of a random ball, across up to most
    of it, tilted up to 20° from the vertical (no pole without the
    marker)."""
    colour = [(0.8, 0.12, 0.05), (0.85, 0.35, 0.05), (0.08, 0.2, 0.7), (0.1, 0.5, 0.12)][rng.integers(4)]
    angle, reach = rng.uniform(0, 2 * math.pi), rng.uniform(110, 180)
    offset = np.array([rng.uniform(-20, 10), reach * math.cos(angle), reach * math.sin(angle)])
    distractors = [(rot @ offset + t, colour, rng.uniform(25, 40))]
    poles = []
    if balls and rng.uniform() < 0.6:
        _, centre, _, R = balls[rng.integers(len(balls))]
        ball = rot @ np.array(centre, float) + t
        near = ball + np.array([-rng.uniform(40, 90), rng.uniform(-1, 1) * R, 0.0])
        tilt, azimuth = math.radians(rng.uniform(0, 20)), rng.uniform(0, 2 * math.pi)
        axis = np.array([math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), math.cos(tilt)])
        poles.append((near, axis, rng.uniform(6, 12), 0.3))
    return distractors, poles


def usage(problem):
    """Bad arguments: what is wrong and the usage on stderr, exit status 2."""
    print(f"render.py: {problem}; usage: render.py WATER N SEED OUT_DIR [toe=DEG] "
          f"[baseline=MM] [marker=wide|absent] [clutter=1] [exposure=SCALE] [noise=DN] [quality=Q], "
          f"WATER one of {', '.join(WATERS)}", file=sys.stderr)
    sys.exit(2)


def main():
    if len(sys.argv) < 5:
        usage("too few arguments")
    water_name, out = sys.argv[1], sys.argv[4]
    try:
        n, seed = int(sys.argv[2]), int(sys.argv[3])
        options = dict(a.split("=", 1) for a in sys.argv[5:])
        rig = Rig(float(options.get("baseline", B)), float(options.get("toe", 0.0)))
    except ValueError as e:
        usage(f"bad number or option: {e}")
    if water_name not in WATERS:
        usage(f"unknown water {water_name!r}")
    marker = options.get("marker", "builtin")
    absent = marker == "absent"
    if marker not in MARKERS and not absent:
        usage(f"unknown marker {marker!r} (builtin, wide or absent)")
    water, balls = WATERS[water_name], ([] if absent else MARKERS[marker])
    try:
        sensor = (EXPOSURE * float(options.get("exposure", 1.0)), float(options.get("noise", NOISE_DN)))
        quality = int(options["quality"]) if "quality" in options else None
    except ValueError as e:
        usage(f"bad number or option: {e}")
    if not (sensor[0] > 0 and sensor[1] >= 0 and quality in (None, *range(1, 101))):
        usage("exposure must be > 0, noise >= 0 and quality 1..100")
    os.makedirs(out, exist_ok=True)
    if "baseline" in options or "toe" in options:
        with open(f"{out}/rig.yml", "w") as f:
            f.write(rig.opencv_yaml())
    if marker not in ("builtin", "absent"):
        with open(f"{out}/marker.toml", "w") as f:
            f.write(f'name = "{marker}"\n')
            for name, c, _, r in balls:
                f.write(f"\n[[ball]]\nname = \"{name}\"\ncenter_mm = {list(map(float, c))}\n"
                        f"diameter_mm = {2 * r}\nhue_deg = {HUES[name]}\n")
    rng = np.random.default_rng(seed)
    truth = []
    for k in range(n):
        far = 600 if water_name in ("harbour", "turbid") else 800
        t = np.array([rng.uniform(350, far), rng.uniform(-40, 40), rng.uniform(-40, 40)])
        rot = rotation(rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-25, 25))
        # The light travels down (+z_H), tilted up to 40° in any azimuth.
        azimuth, tilt = rng.uniform(0, 2 * math.pi), math.radians(rng.uniform(0, 40))
        light = np.array([math.sin(tilt) * math.cos(azimuth),
                          math.sin(tilt) * math.sin(azimuth), math.cos(tilt)])
        tint = rng.choice([[1, 1, 1], [1, 0.95, 0.6], [0.8, 0.9, 1.0]])
        panel = tuple(rng.uniform(0.25, 0.6) * np.array(tint))
        # Drawn even when given, so that the scenes stay those of the seed.
        drawn = int(rng.choice([75, 90, 95]))
        scene = clutter(rng, balls, rot, t) if "clutter" in options else ((), ())
        for side in ("left", "right"):
            img = render(rig, balls, side, rot, t, water, light, panel, rng, scene, sensor)
            Image.fromarray(img).save(f"{out}/{k}_{side}.jpg", quality=quality or drawn)
        centres = [rig.point(rot @ np.array(c, float) + t, "left").tolist() for _, c, _, _ in balls]
        truth.append(dict(k=k, position_mm=t.tolist(), balls_left_optical_mm=centres or None))
    with open(f"{out}/truth.json", "w") as f:
        json.dump(truth, f)


main()
