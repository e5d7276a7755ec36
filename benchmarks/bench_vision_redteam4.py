"""Fourth independent scene generator for the movie stage (issue 9): code-value scenes.

Written from scratch: nothing is shared with ``cavrheo.synth``, ``bench_vision_families.py``
or the three earlier red-team scripts; only the project's public API is called to run the
movie stage (``segment_sample`` + ``sample_kinetics``) and, with ``--workflow``, the CLI.

How the scenes are drawn (the way a scientist's own simple generator would):

* ``linear`` style (most families): the picture is built directly in 8-bit code values.
  Gel level G (150-190), a dark rim ring (level D) around a brighter interior, the needle
  an opaque bar at level ~30. Every edge (outline, inner rim edge, needle, occluder) is
  drawn by coverage: the bubble's bounding box is sampled on an s x s sub-pixel grid
  (s = 4 at 640x360, 3 at 720p and 1080p) and averaged, the needle on a 6 x 6 grid.
  Then a Gaussian blur in code values, Gaussian noise in code values (sd 3.5-5 levels: x264 at CRF 18 keeps ~1 of 4, at CRF 20 ~0.1),
  rounding, and the codec: libx264 / libx265 CRF 14-18 or MJPEG -q:v 2-4 (yuvj420p, full
  range, .avi, as Fiji / MATLAB export). Untagged: grey levels proportional to light, so
  the right transfer for these files is ``linear``.
* ``phone`` style (a few families): light (gel 0.55 of full scale), blur in light,
  Poisson-like noise in light, the BT.709 OETF, unsharp masking, 8 bit, and the codec with
  the BT.709 tag written into the bitstream's VUI (``-x264-params
  transfer=bt709:colorprim=bt709:colormatrix=bt709``; ``-x265-params`` likewise).

Outline: a polar curve about a centre, ``r(theta) = R e(theta; AR, angle) (1 + rough +
lobes)``; e the ellipse (semi-axes R sqrt(AR), R / sqrt(AR)) or, for the penny, a pointed
lens (a superellipse of exponent 1.5); static roughness modes 3-20 with amplitude ~ 1/k,
scaled to the RMS asked (0-2 % of the radius). Growth laws (not the demo's): hyperbolic
approach ``r0 + (r1 - r0)(1 - (1 + t / tau)^-2)``, stretched exponential (power 0.7), and
``tanh(t / tau)^0.6``. AR laws: a parabola in log time, an asymmetric minimum (quadratic
before, power 1.25 after), a cubic (flat) minimum, a minimum on a slow linear drift, a
pure slow drift (no minimum), an exponential plateau; the AR-minimum time is the exact
minimum of the law (a fine grid), in frames after the first growth frame.

Truth per frame: A and P of the 4096-vertex polygon of the outline (union with the
satellite for ``merge``), R_eff = 2A/P; AR of the base ellipse and of the polygon's
second-moment ellipse; the share of the outline inside the frame. Movies: 14 pre-roll
frames, 44 growth frames, 24 after the collapse.

Outputs (results/benchmarks/): ``redteam4_samples{tag}.csv``, ``redteam4_frames{tag}.csv``,
``redteam4_families{tag}.csv``, ``redteam4_laser{tag}.csv``, ``redteam4{tag}.png``,
``redteam4_workflow{tag}.csv``. Exact commands in docs/notes/vision.md (redteam4).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import imageio_ffmpeg
import matplotlib
import numpy as np
import pandas as pd
import yaml

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from lab_run import run_lab_folder  # noqa: E402

OUT = ROOT / "results" / "benchmarks"
FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
PRE, GROW, POST = 14, 44, 24
N_ANG = 4096
FPS = 240.0


# --------------------------------------------------------------------------- scenes
@dataclass(frozen=True)
class Scene:
    family: str
    seed: int
    width: int = 640
    height: int = 360
    style: str = "linear"  # linear | phone
    codec: str = "h264"  # h264 | hevc | mjpeg
    quality: int = 16  # CRF, or -q:v for MJPEG
    growth: str = "hyper"
    ar_kind: str = "asym"
    rough: float = 0.0  # RMS fraction of the radius
    lobes: float = 0.0
    penny: bool = False
    textured: bool = False
    occluder: bool = False
    rebound: bool = False
    flash: bool = False
    low_contrast: bool = False
    dust: bool = False
    big: bool = False
    remnants: bool = False
    interlaced: bool = False
    slide: bool = False
    merge: bool = False
    needle_side: str = "top"
    illum_ramp: float = 0.0
    gaps: bool = False
    px_um: float = 10.0

    @property
    def k(self) -> float:
        return self.width / 640.0

    @property
    def name(self) -> str:
        return f"{self.family}_{self.width}x{self.height}_{self.seed}"


def scenes(reps: int, big: bool) -> list[Scene]:
    ar_cycle = ["asym", "logparab", "cubic"]
    growth_cycle = ["hyper", "stretched", "tanhpow"]
    fam: list[tuple[str, dict, int]] = [
        ("smooth_e", {}, reps),
        ("rough_ve", {"rough": 0.012}, reps),
        ("rough_2pct", {"rough": 0.02}, 1),
        ("lobed", {"lobes": 0.07, "ar_kind": "plateau"}, 1),
        ("penny", {"penny": True, "ar_kind": "penny"}, 1),
        ("textured", {"textured": True, "rough": 0.006}, reps),
        ("occluded", {"occluder": True}, reps),
        ("rebound", {"rebound": True}, 1),
        ("flash", {"flash": True}, reps),
        ("low_contrast", {"low_contrast": True}, reps),
        ("speckle_dust", {"dust": True}, reps),
        ("past_frame", {"big": True, "ar_kind": "plateau"}, 1),
        ("remnants", {"remnants": True}, reps),
        ("ar_logparab", {"ar_kind": "logparab"}, reps),
        ("ar_asym", {"ar_kind": "asym"}, reps),
        ("ar_cubic", {"ar_kind": "cubic"}, reps),
        ("ar_drift", {"ar_kind": "drift"}, 1),
        ("ar_puredrift", {"ar_kind": "puredrift"}, 1),
        ("gaps", {"gaps": True}, reps),
        ("interlaced", {"interlaced": True}, 1),
        ("mjpeg_yuvj", {"codec": "mjpeg", "quality": 3}, reps),
        ("needle_slide", {"slide": True}, 1),
        ("merge", {"merge": True}, 1),
        ("needle_bottom", {"needle_side": "bottom"}, 1),
        ("needle_right", {"needle_side": "right"}, 1),
        ("illum_ramp", {"illum_ramp": 0.3}, 1),
        ("hevc_linear", {"codec": "hevc", "quality": 18, "rough": 0.008}, 1),
        ("phone709", {"style": "phone", "quality": 18}, reps),
        ("phone709_hevc", {"style": "phone", "codec": "hevc", "quality": 20, "rough": 0.01}, 1),
    ]
    out = []
    for i, (name, kw, n) in enumerate(fam):
        for rep in range(n):
            seed = 4000 + 10 * i + rep
            d = {"ar_kind": ar_cycle[(i + rep) % 3], "growth": growth_cycle[(i + 2 * rep) % 3]}
            d["quality"] = 14 + (seed % 2) * 2 if kw.get("codec", "h264") != "mjpeg" else 3
            d.update(kw)
            out.append(Scene(family=name, seed=seed, **d))
    if big:
        out += [
            Scene("e_720", 4900, 1280, 720, quality=16, growth="hyper", ar_kind="asym"),
            Scene("ve_720", 4901, 1280, 720, quality=18, rough=0.015, growth="stretched",
                  ar_kind="logparab"),
            Scene("e_1080", 4910, 1920, 1080, quality=16, growth="tanhpow", ar_kind="cubic"),
            Scene("ve_1080", 4911, 1920, 1080, quality=18, rough=0.015, codec="hevc",
                  growth="hyper", ar_kind="asym"),
            Scene("phone709_1080", 4912, 1920, 1080, style="phone", quality=18, rough=0.005,
                  growth="stretched", ar_kind="logparab"),
        ]  # fmt: skip
    return out


# --------------------------------------------------------------------------- laws
def radius(sc: Scene, t: float, rng_r=None) -> float:
    """Growth law, t in frames after the first growth frame (t >= 0)."""
    r0, r1, tau = 7.0 * sc.k, (210.0 if sc.big else 95.0) * sc.k, 12.0
    if sc.penny:
        r1 = 70.0 * sc.k
    t = max(t, 0.0)
    if sc.growth == "hyper":
        f = 1.0 - (1.0 + t / tau) ** -2
    elif sc.growth == "stretched":
        f = 1.0 - math.exp(-((t / (0.8 * tau)) ** 0.7))
    else:
        f = math.tanh(t / (1.6 * tau)) ** 0.6
    return r0 + (r1 - r0) * f


T_MIN = {"asym": 17.0, "logparab": 19.0, "cubic": 21.0, "drift": 18.0}


def aspect(sc: Scene, t: float) -> float:
    kind = sc.ar_kind
    if kind == "penny":
        return 3.0 + 2.5 * (1 - math.exp(-t / 10.0))
    if kind == "plateau":
        return 1.0 + 0.45 * math.exp(-t / 9.0)
    if kind == "puredrift":
        return 1.12 + 0.004 * t
    tm, m = T_MIN.get(kind, 18.0), 1.14
    if kind == "logparab":
        return m + 0.09 * math.log((t + 1.0) / (tm + 1.0)) ** 2
    x = (t - tm) / 10.0
    if kind == "asym":
        return m + (0.30 * x * x if x < 0 else 0.10 * x**1.25)
    if kind == "cubic":
        return m + 0.16 * abs(x) ** 3
    if kind == "drift":
        return m + 0.25 * x * x - 0.004 * (t - tm)
    raise ValueError(kind)


def ar_min_time(sc: Scene) -> float:
    if sc.ar_kind not in T_MIN:
        return math.nan
    ts = np.linspace(0, GROW - 1, 20001)
    return float(ts[np.argmin([aspect(sc, t) for t in ts])])


def rough_table(sc: Scene) -> np.ndarray:
    """Static relative roughness on the N_ANG angle grid (plus lobes)."""
    th = np.linspace(0, 2 * np.pi, N_ANG, endpoint=False)
    out = np.zeros(N_ANG)
    rng = np.random.default_rng(sc.seed + 17)
    if sc.rough > 0:
        ks = np.arange(3, 21)
        amp = 1.0 / ks
        ph = rng.uniform(0, 2 * np.pi, ks.size)
        field = (amp[:, None] * np.cos(ks[:, None] * th + ph[:, None])).sum(0)
        out += sc.rough * field / np.sqrt(np.mean(field**2))
    if sc.lobes > 0:
        out += sc.lobes * np.cos(4 * th + 0.3) + 0.4 * sc.lobes * np.cos(3 * th + 1.1)
    return out


def outline_r(sc: Scene, R: float, AR: float, angle: float, rough: np.ndarray) -> np.ndarray:
    th = np.linspace(0, 2 * np.pi, N_ANG, endpoint=False)
    a, b = R * math.sqrt(AR), R / math.sqrt(AR)
    ph = th - angle
    n = 1.5 if sc.penny else 2.0
    base = a * b / (np.abs(b * np.cos(ph)) ** n + np.abs(a * np.sin(ph)) ** n) ** (1 / n)
    return base * (1.0 + rough)


def polygon(cx: float, cy: float, r: np.ndarray) -> np.ndarray:
    th = np.linspace(0, 2 * np.pi, N_ANG, endpoint=False)
    return np.column_stack([cx + r * np.cos(th), cy + r * np.sin(th)])


def area_perimeter(poly: np.ndarray) -> tuple[float, float]:
    x, y = poly[:, 0], poly[:, 1]
    a = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    p = float(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())
    return float(a), p


def moment_ar(poly: np.ndarray) -> float:
    """AR of the ellipse with the polygon's second area moments (Green's theorem)."""
    x, y = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    a = c.sum() / 2
    cx, cy = ((x + x1) * c).sum() / (6 * a), ((y + y1) * c).sum() / (6 * a)
    sxx = ((x * x + x * x1 + x1 * x1) * c).sum() / (12 * a) - cx * cx
    syy = ((y * y + y * y1 + y1 * y1) * c).sum() / (12 * a) - cy * cy
    sxy = ((x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * c).sum() / (24 * a) - cx * cy
    ev = np.linalg.eigvalsh(np.array([[sxx, sxy], [sxy, syy]]))
    return float(math.sqrt(ev[1] / ev[0]))


def visible_share(poly: np.ndarray, w: int, h: int) -> float:
    seg = np.hypot(*(np.roll(poly, -1, 0) - poly).T)
    inside = (poly[:, 0] >= 0) & (poly[:, 0] <= w) & (poly[:, 1] >= 0) & (poly[:, 1] <= h)
    return float(seg[inside].sum() / seg.sum())


# --------------------------------------------------------------------------- geometry
def needle_geometry(sc: Scene):
    """Tip point and unit direction (from the entry side toward the tip)."""
    w, h, k = sc.width, sc.height, sc.k
    rng = np.random.default_rng(sc.seed + 3)
    tilt = math.radians(rng.uniform(-10, 10))
    if sc.needle_side == "top":
        tip, d = (0.5 * w + rng.uniform(-30, 30) * k, 0.36 * h), (math.sin(tilt), math.cos(tilt))
    elif sc.needle_side == "bottom":
        tip, d = (0.5 * w, 0.64 * h), (math.sin(tilt), -math.cos(tilt))
    elif sc.needle_side == "right":
        tip, d = (0.58 * w, 0.5 * h), (-math.cos(tilt), math.sin(tilt))
    else:
        tip, d = (0.5 * w, 0.5 * h), (0.0, 1.0)
    if sc.big:
        tip = (0.5 * w, 0.5 * h - 0.3 * 95 * k)
    return np.array(tip), np.array(d)


def centre(sc: Scene, t: float, R: float) -> tuple[float, float]:
    tip, d = needle_geometry(sc)
    ahead = 0.45 * R
    if sc.slide:
        ahead = 0.45 * R - 1.1 * sc.k * max(t, 0.0)  # slides back along the shaft
    c = tip + d * ahead
    return float(c[0]), float(c[1])


def needle_coverage(sc: Scene) -> np.ndarray:
    """The bar's pixel coverage from s x s sub-samples, evaluated only over the box of
    pixels whose centre lies within 1 px of the bar (the sub-samples of any other pixel
    are within 0.71 px of its centre: coverage 0); the same values as over the full frame."""
    s = 6 if sc.k <= 1 else 3
    w, h, k = sc.width, sc.height, sc.k
    tip, d = needle_geometry(sc)

    def inside(xs, ys, margin):
        along = (xs - tip[0]) * d[0] + (ys - tip[1]) * d[1]  # < 0 behind the tip
        across = -(xs - tip[0]) * d[1] + (ys - tip[1]) * d[0]
        return (along <= margin) & (np.abs(across) <= 5.5 * k + margin)

    py, px = np.mgrid[0:h, 0:w]
    near = inside(px.astype(float), py.astype(float), 1.0)
    cov = np.zeros((h, w))
    if not near.any():
        return cov
    rows, cols = np.nonzero(near.any(axis=1))[0], np.nonzero(near.any(axis=0))[0]
    y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    ys, xs = np.mgrid[y0 * s : y1 * s, x0 * s : x1 * s]
    fine = inside((xs + 0.5) / s, (ys + 0.5) / s, 0.0)
    cov[y0:y1, x0:x1] = fine.reshape(y1 - y0, s, x1 - x0, s).mean(axis=(1, 3))
    return cov


def occluder_coverage(sc: Scene) -> np.ndarray:
    s = 6 if sc.k <= 1 else 3
    w, h, k = sc.width, sc.height, sc.k
    c = centre(sc, 30, radius(sc, 30))
    ang = math.radians(35)
    ox, oy = c[0] + 0.95 * 80 * k * math.cos(ang), c[1] + 0.95 * 80 * k * math.sin(ang)
    ys, xs = np.mgrid[0 : h * s, 0 : w * s]
    rr = np.hypot((xs + 0.5) / s - ox, (ys + 0.5) / s - oy)
    return (rr <= 22 * k).reshape(h, s, w, s).mean(axis=(1, 3))


# --------------------------------------------------------------------------- rendering
def appearance(sc: Scene, u: np.ndarray, rim_w_rel: float, levels) -> np.ndarray:
    """Relative transmission inside the bubble (u < 1); gel = 1 outside."""
    dark, inner = levels
    out = np.where(u < 1 - rim_w_rel, inner, dark)
    return np.where(u < 1, out, 1.0)


def texture_layer(sc: Scene, cx, cy, R, xs, ys, rng_tex):
    """Crack lines and bright specks inside the bubble (relative, multiplicative)."""
    g = np.ones_like(xs)
    for ang, length, dep in rng_tex["cracks"]:
        # a straight crack from the centre region
        x0, y0 = cx + 0.15 * R * math.cos(ang + 1), cy + 0.15 * R * math.sin(ang + 1)
        dx, dy = math.cos(ang), math.sin(ang)
        along = (xs - x0) * dx + (ys - y0) * dy
        across = np.abs(-(xs - x0) * dy + (ys - y0) * dx)
        on = (along >= 0) & (along <= length * R) & (across <= 0.7 * sc.k)
        g = np.where(on, g * (1 - dep), g)
    for fx, fy, amp in rng_tex["specks"]:
        g = g + amp * np.exp(
            -((xs - cx - fx * R) ** 2 + (ys - cy - fy * R) ** 2) / (2 * (1.2 * sc.k) ** 2)
        )
    return g


def bubble_patch(sc: Scene, T: np.ndarray, cx, cy, r_tab, levels, rim_w, tex=None, sat=None):
    """Draw the bubble (and a satellite) into the relative transmission T by coverage."""
    h, w = T.shape
    s = 4 if sc.k <= 1 else 3
    rmax = float(r_tab.max()) + 2
    extra = [] if sat is None else [sat]
    x0, x1 = cx - rmax, cx + rmax
    y0, y1 = cy - rmax, cy + rmax
    for sx, sy, sr in extra:
        x0, x1 = min(x0, sx - sr - 2), max(x1, sx + sr + 2)
        y0, y1 = min(y0, sy - sr - 2), max(y1, sy + sr + 2)
    i0, i1 = max(int(math.floor(x0)), 0), min(int(math.ceil(x1)), w)
    j0, j1 = max(int(math.floor(y0)), 0), min(int(math.ceil(y1)), h)
    if i1 <= i0 or j1 <= j0:
        return
    ys, xs = np.mgrid[j0 * s : j1 * s, i0 * s : i1 * s].astype(np.float64)
    xs = (xs + 0.5) / s
    ys = (ys + 0.5) / s
    dx, dy = xs - cx, ys - cy
    rho = np.hypot(dx, dy)
    th = np.mod(np.arctan2(dy, dx), 2 * np.pi)
    grid = np.linspace(0, 2 * np.pi, N_ANG, endpoint=False)
    rt = np.interp(th, np.append(grid, 2 * np.pi), np.append(r_tab, r_tab[0]))
    u = rho / rt
    val = appearance(sc, u, rim_w / float(np.mean(r_tab)), levels)
    if tex is not None:
        val = np.where(
            u < 1 - rim_w / float(np.mean(r_tab)),
            val * texture_layer(sc, cx, cy, np.mean(r_tab), xs, ys, tex),
            val,
        )
    if sat is not None:
        sx, sy, sr = sat
        us = np.hypot(xs - sx, ys - sy) / sr
        vs = appearance(sc, us, min(0.5, rim_w / sr), levels)
        # merged film gone: inside the main bubble its own look, outside it the satellite's
        val = np.where(u < 1, val, vs)
    blk = val.reshape(j1 - j0, s, i1 - i0, s).mean(axis=(1, 3))
    T[j0:j1, i0:i1] = blk


def union_truth(main_poly: np.ndarray, sat) -> tuple[float, float, np.ndarray]:
    """A and P of the union of the outline with a circle (sx, sy, sr), by exact arcs and
    a fine raster (1/8 px) of the overlap."""
    sx, sy, sr = sat
    th = np.linspace(0, 2 * np.pi, N_ANG, endpoint=False)
    spoly = np.column_stack([sx + sr * np.cos(th), sy + sr * np.sin(th)])
    pm = MplPath(main_poly)
    a_m, _ = area_perimeter(main_poly)
    inside_s = np.hypot(main_poly[:, 0] - sx, main_poly[:, 1] - sy) < sr
    s_in_m = pm.contains_points(spoly)
    if not inside_s.any() and not s_in_m.any():
        return a_m, area_perimeter(main_poly)[1], main_poly
    seg_m = np.hypot(*(np.roll(main_poly, -1, 0) - main_poly).T)
    seg_s = np.hypot(*(np.roll(spoly, -1, 0) - spoly).T)
    p = seg_m[~inside_s].sum() + seg_s[~s_in_m].sum()
    # overlap area on a raster
    q = 8
    xs = np.arange(sx - sr, sx + sr, 1 / q) + 0.5 / q
    X, Y = np.meshgrid(xs, np.arange(sy - sr, sy + sr, 1 / q) + 0.5 / q)
    insc = np.hypot(X - sx, Y - sy) < sr
    pts = np.column_stack([X[insc], Y[insc]])
    inter = pm.contains_points(pts).sum() / q**2
    a = a_m + math.pi * sr**2 - inter
    keep = np.vstack([main_poly[~inside_s], spoly[~s_in_m]])
    return float(a), float(p), keep


def bt709_oetf(L: np.ndarray) -> np.ndarray:
    L = np.clip(L, 0, 1)
    return np.where(L < 0.018, 4.5 * L, 1.099 * L**0.45 - 0.099)


def make_frames(sc: Scene):
    """Yield (uint8 frame, truth dict) for every frame of the movie."""
    rng = np.random.default_rng(sc.seed)
    w, h, k = sc.width, sc.height, sc.k
    gel = rng.uniform(150, 190)
    if sc.low_contrast:
        levels = (0.86, 0.97)
    else:
        levels = (rng.uniform(0.22, 0.38), rng.uniform(0.85, 0.97))
    sigma = rng.uniform(0.8, 1.4) * k
    noise_sd = rng.uniform(3.5, 5.0)
    rough = rough_table(sc)
    angle = rng.uniform(0, np.pi)
    cov_n = needle_coverage(sc) if sc.needle_side != "none" else np.zeros((h, w))
    cov_o = occluder_coverage(sc) if sc.occluder else None
    yy, xx = np.mgrid[0:h, 0:w]
    illum = (1 + 0.18 * (xx / w - 0.5) - 0.10 * (yy / h - 0.5)) * (
        1 - 0.25 * (((xx - w / 2) / w) ** 2 + ((yy - h / 2) / h) ** 2)
    )
    gtex = cv2.GaussianBlur(rng.normal(0, 1, (h, w)), (0, 0), 2.5 * k)
    gtex = 1 + 0.02 * gtex / gtex.std()
    dust = np.ones((h, w))
    if sc.dust:
        for _ in range(int(90 * k * k)):
            x, y = rng.uniform(0, w), rng.uniform(0, h)
            rd, dep = rng.uniform(0.8, 2.5) * k, rng.uniform(0.15, 0.45)
            dust *= 1 - dep * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * rd**2))
        spk = cv2.GaussianBlur(rng.normal(0, 1, (h, w)), (0, 0), 0.9 * k)
        dust *= 1 + 0.06 * spk / spk.std()
    tex = None
    if sc.textured:
        tex = {
            "cracks": [(rng.uniform(0, 2 * np.pi), rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.6)) for _ in range(6)],
            "specks": [(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(0.2, 0.5)) for _ in range(8)],
        }  # fmt: skip
    flash_frames = {PRE + 12, PRE + 13} if sc.flash else set()
    rem = None
    if sc.remnants:
        rem = [(rng.uniform(0, 2 * np.pi), rng.uniform(0.3, 0.8)) for _ in range(7)]
    n_total = PRE + GROW + POST
    last = {}
    for i in range(n_total):
        fields = [0.0, 0.5] if sc.interlaced else [0.0]
        imgs, truths = [], []
        for dt in fields:
            T = np.ones((h, w))
            t = i - PRE + dt
            truth = {
                "frame": i,
                "phase": "pre" if i < PRE else ("growth" if i < PRE + GROW else "post"),
            }
            poly, sat = None, None
            if PRE <= i < PRE + GROW:
                R, AR = radius(sc, t), aspect(sc, t)
                r_tab = outline_r(sc, R, AR, angle, rough)
                cx, cy = centre(sc, t, R)
                rim_w = max(2.5 * k, 0.16 * R)
                if sc.merge:
                    tip, d = needle_geometry(sc)
                    perp = np.array([d[1], -d[0]])
                    c_end = np.array(centre(sc, GROW, radius(sc, GROW)))
                    sp = c_end + perp * 0.92 * radius(sc, 26) + d * 5 * k
                    sr = min(14 * k, 0.2 * (t + 1) * k + 4 * k)
                    if t >= 3:
                        sat = (float(sp[0]), float(sp[1]), float(sr))
                bubble_patch(sc, T, cx, cy, r_tab, levels, rim_w, tex, sat)
                poly = polygon(cx, cy, r_tab)
                truth["ar"] = AR
                truth["ar_moment"] = moment_ar(poly)
                if sat is not None:
                    a, p, keep = union_truth(poly, sat)
                    truth["merged"] = bool(len(keep) != len(poly))
                    if len(keep) == len(poly):  # separate: the main bubble is the truth
                        a, p = area_perimeter(poly)
                else:
                    a, p = area_perimeter(poly)
                truth.update(area_px=a, perim_px=p, r_eff_px=2 * a / p, cx=cx, cy=cy,
                             visible=visible_share(poly, w, h))  # fmt: skip
                last = {"cx": cx, "cy": cy, "R": R}
            elif i >= PRE + GROW:
                j = i - PRE - GROW
                if sc.rebound and 3 <= j < 15:
                    tt = (j - 3) / 11.0
                    Rr = 0.42 * last["R"] * math.sin(math.pi * tt) ** 0.7 + 3 * k
                    r_tab = outline_r(sc, Rr, 1.05, angle, 0.3 * rough)
                    bubble_patch(
                        sc, T, last["cx"], last["cy"], r_tab, levels, max(2.5 * k, 0.16 * Rr)
                    )
                    a, p = area_perimeter(polygon(last["cx"], last["cy"], r_tab))
                    truth.update(phase="rebound", area_px=a, perim_px=p, r_eff_px=2 * a / p)
                if rem is not None and j < 16:
                    fade = 1 - j / 16
                    for ang, ln in rem:
                        x0, y0 = last["cx"], last["cy"]
                        x1 = x0 + ln * last["R"] * math.cos(ang)
                        y1 = y0 + ln * last["R"] * math.sin(ang)
                        lay = np.ones((h, w), np.float64)
                        cv2.line(lay, (int(x0 * 8), int(y0 * 8)), (int(x1 * 8), int(y1 * 8)),
                                 1 - 0.55 * fade, thickness=int(1.6 * 8 * k), lineType=cv2.LINE_AA,
                                 shift=3)  # fmt: skip
                        T *= lay
            if cov_o is not None:
                T = T * (1 - cov_o) + 0.12 * cov_o
            T = T * (1 - cov_n) + 0.15 * cov_n
            gain = 1.0 + sc.illum_ramp * (i / n_total - 0.5)
            if i in flash_frames:
                gain *= 1.45
            Tfull = T * gtex * dust * illum * gain
            if sc.style == "linear":
                img = cv2.GaussianBlur(gel * Tfull, (0, 0), sigma)
                img = img + rng.normal(0, noise_sd, img.shape)
            else:
                L = cv2.GaussianBlur(0.55 * Tfull, (0, 0), sigma)
                L = L + rng.normal(0, 1, L.shape) * np.sqrt(np.clip(L, 0, None) / 3000.0)
                V = bt709_oetf(L) * 255
                Vb = cv2.GaussianBlur(V, (0, 0), 1.3 * k)
                img = V + 0.6 * (V - Vb)
            imgs.append(img)
            truths.append(truth)
        if sc.interlaced:
            img = imgs[0].copy()
            img[1::2] = imgs[1][1::2]
            truth = dict(truths[0])
            if "r_eff_px" in truths[1] and "r_eff_px" in truth:
                truth["r_eff_px"] = 0.5 * (truths[0]["r_eff_px"] + truths[1]["r_eff_px"])
                truth["ar"] = 0.5 * (truths[0]["ar"] + truths[1]["ar"])
                truth["ar_moment"] = 0.5 * (truths[0]["ar_moment"] + truths[1]["ar_moment"])
        else:
            img, truth = imgs[0], truths[0]
        yield np.clip(np.round(img), 0, 255).astype(np.uint8), truth


def dropped_frames(sc: Scene) -> list[int]:
    """Frames missing from a ``gaps`` movie (indices into the rendered sequence)."""
    if not sc.gaps:
        return []
    return [PRE + 9, PRE + 16, PRE + 17, PRE + 18, PRE + 27, PRE + 35, PRE + GROW + 4]


def encode(sc: Scene, frames: list[np.ndarray], path: Path) -> None:
    h, w = frames[0].shape
    cmd = [FFMPEG, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "gray",
           "-s", f"{w}x{h}", "-framerate", f"{FPS:g}", "-i", "-"]  # fmt: skip
    drop = dropped_frames(sc)
    if drop:
        expr = "+".join(f"eq(n\\,{d})" for d in drop)
        cmd += ["-vf", f"select='not({expr})'", "-fps_mode", "passthrough"]
    if sc.codec == "mjpeg":
        cmd += ["-c:v", "mjpeg", "-q:v", str(sc.quality), "-pix_fmt", "yuvj420p"]
    elif sc.codec == "hevc":
        cmd += [
            "-c:v",
            "libx265",
            "-crf",
            str(sc.quality),
            "-preset",
            "fast",
            "-pix_fmt",
            "yuv420p",
            "-tag:v",
            "hvc1",
        ]
        if sc.style == "phone":
            cmd += [
                "-x265-params",
                "log-level=error:transfer=bt709:colorprim=bt709:colormatrix=bt709",
            ]
        else:
            cmd += ["-x265-params", "log-level=error"]
    else:
        cmd += [
            "-c:v",
            "libx264",
            "-crf",
            str(sc.quality),
            "-preset",
            "fast",
            "-pix_fmt",
            "yuv420p",
        ]
        if sc.style == "phone":
            cmd += ["-x264-params", "transfer=bt709:colorprim=bt709:colormatrix=bt709"]
    cmd.append(str(path))
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
    proc.stdin.write(b"".join(f.tobytes() for f in frames))
    proc.stdin.close()
    if proc.wait() != 0:
        raise RuntimeError(f"ffmpeg failed on {path}")


def movie_path(sc: Scene, folder: Path) -> Path:
    ext = {"mjpeg": ".avi", "hevc": ".mov"}.get(sc.codec, ".mp4")
    return folder / f"{sc.name}{ext}"


def make_movie(sc: Scene, folder: Path, reuse: bool) -> tuple[Path, pd.DataFrame]:
    folder.mkdir(parents=True, exist_ok=True)
    path = movie_path(sc, folder)
    tpath = folder / f"{sc.name}_truth.csv"
    if reuse and path.exists() and tpath.exists():
        return path, pd.read_csv(tpath)
    frames, truths = [], []
    for img, tr in make_frames(sc):
        frames.append(img)
        truths.append(tr)
    encode(sc, frames, path)
    truth = pd.DataFrame(truths)
    drop = set(dropped_frames(sc))
    truth["rendered_frame"] = truth["frame"]
    truth = truth[~truth.frame.isin(drop)].reset_index(drop=True)
    truth["frame"] = np.arange(len(truth))  # the decoded frame index
    truth.to_csv(tpath, index=False)
    return path, truth


# --------------------------------------------------------------------------- laser strip
LASER_W, LASER_H, LASER_UM, LASER_FPS = 512, 128, 2.76, 270000.0


def laser_frames(seed: int):
    """512x128 strip: a laser bubble (no needle) past the strip's height, cracks inside,
    collapse, 3 empty frames, a rebound; truth the circle."""
    rng = np.random.default_rng(seed)
    w, h = LASER_W, LASER_H
    cx, cy = 250 + rng.uniform(-20, 20), 64 + rng.uniform(-8, 8)
    gel, noise = rng.uniform(140, 175), rng.uniform(1.5, 2.5)
    n1, gap, n2 = 30, 3, 18
    rmax, rreb = rng.uniform(150, 190), None
    rreb = 0.5 * rmax
    cracks = [(rng.uniform(0, 2 * np.pi), rng.uniform(0.4, 0.9)) for _ in range(9)]
    yy, xx = np.mgrid[0:h, 0:w]
    s = 6
    ys, xs = np.mgrid[0 : h * s, 0 : w * s].astype(np.float64)
    xs = (xs + 0.5) / s
    ys = (ys + 0.5) / s
    rho = np.hypot(xs - cx, ys - cy)
    seq = [("pre", 0.0)] * 8
    seq += [("first", rmax * math.sin(math.pi * (j + 0.5) / n1) ** 0.6) for j in range(n1)]
    seq += [("gone", 0.0)] * gap
    seq += [("rebound", rreb * math.sin(math.pi * (j + 0.5) / n2) ** 0.6) for j in range(n2)]
    seq += [("gone", 0.0)] * 8
    for i, (phase, R) in enumerate(seq):
        T = np.ones((h * s, w * s))
        if R > 0:
            u = rho / R
            T = np.where(u < 1, np.where(u < 1 - max(3.0, 0.08 * R) / R, 0.78, 0.25), 1.0)
            if R > 30:
                ang = np.arctan2(ys - cy, xs - cx)
                for a0, ln in cracks:
                    on = (
                        (np.abs(np.angle(np.exp(1j * (ang - a0)))) * rho < 0.8)
                        & (u < ln)
                        & (u > 0.1)
                    )
                    T = np.where(on, T * 0.45, T)
        img = gel * T.reshape(h, s, w, s).mean(axis=(1, 3))
        img = cv2.GaussianBlur(img, (0, 0), 1.0) * (1 + 0.1 * (xx / w - 0.5))
        img += rng.normal(0, noise, img.shape)
        th = np.linspace(0, 2 * np.pi, N_ANG, endpoint=False)
        vis = (
            visible_share(np.column_stack([cx + R * np.cos(th), cy + R * np.sin(th)]), w, h)
            if R > 0
            else 0.0
        )
        yield np.clip(np.round(img), 0, 255).astype(np.uint8), {
            "frame": i, "phase": phase, "r_true_px": R, "visible": vis}  # fmt: skip


def make_laser(seed: int, folder: Path, reuse: bool) -> tuple[Path, pd.DataFrame]:
    folder.mkdir(parents=True, exist_ok=True)
    path, tpath = folder / f"laser_{seed}.mp4", folder / f"laser_{seed}_truth.csv"
    if reuse and path.exists() and tpath.exists():
        return path, pd.read_csv(tpath)
    frames, truths = zip(*laser_frames(seed), strict=False)
    sc = Scene("laser", seed, LASER_W, LASER_H, quality=16)
    encode(replace(sc, gaps=False), list(frames), path)
    truth = pd.DataFrame(list(truths))
    truth.to_csv(tpath, index=False)
    return path, truth


# --------------------------------------------------------------------------- stage + score
def stage(path: Path, name: str, fps: float, px_um: float, work: Path, cfg: dict):
    from cavrheo.kinetics import sample_kinetics
    from cavrheo.segment import SegmentOptions, segment_sample

    known = set(SegmentOptions.__dataclass_fields__)
    opts = {k: v for k, v in cfg["segment"].items() if k in known}
    if "transfer" in cfg["segment"]:
        opts["transfer"] = cfg["segment"]["transfer"]
    c0 = time.process_time()
    meta = segment_sample(str(path), fps=fps, um_per_px=px_um, options=opts, overrides={},
                          frames_csv=work / f"{name}.csv", outlines_npz=work / f"{name}.npz",
                          qc_dir=work / f"{name}_qc")  # fmt: skip
    cpu = time.process_time() - c0
    frames = pd.read_csv(work / f"{name}.csv")
    kin = {"status": "failed", "reason": meta.get("reason", "")}
    if meta["status"] != "failed":
        try:
            kin = sample_kinetics(frames.copy(), meta, cfg["kinetics"])
        except Exception as err:  # noqa: BLE001  (a benchmark records, never stops)
            kin = {"status": "crashed", "reason": f"{type(err).__name__}: {err}"}
    return frames, meta, kin, cpu


def surviving_noise(path: Path) -> float:
    from cavrheo.video import iter_frames

    it = iter_frames(str(path))
    a = next(it).astype(float)
    b = next(it).astype(float)
    d = (b - a)[10:-10, 10:-10].ravel()
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(2))


def score(sc: Scene, truth: pd.DataFrame, frames: pd.DataFrame, meta: dict, kin: dict, cpu: float):
    f = frames.set_index("frame")
    g = truth[truth.phase == "growth"].set_index("frame")
    r = f["r_eff_mm"].reindex(g.index) * 1000.0 / sc.px_um
    signed = (r / g.r_eff_px - 1) * 100
    ar = f["ar"].reindex(g.index)
    post = truth[truth.phase == "post"].frame
    fp = f["detected"].reindex(post).fillna(0) > 0
    reb = truth[truth.phase == "rebound"].set_index("frame")
    rreb = f["r_eff_mm"].reindex(reb.index) * 1000.0 / sc.px_um
    first_growth = int(g.index.min())
    tt = kin.get("t_ar_turn_ms")
    t_turn = math.nan
    if tt is not None and np.isfinite(tt):
        # time after the first growth frame, in frames (the movie clock is frame / fps)
        t_turn = (kin["growth_t0_movie_s"] + tt / 1000.0) * FPS - first_growth
    tmin = ar_min_time(sc)
    # a gaps movie: truth is the capture clock. A stage timed from the stamps (side JSON
    # clock.source pts) is on it already; one that counts decoded frames is mapped back.
    pts_clock = (meta.get("clock") or {}).get("source") == "pts"
    if sc.gaps and np.isfinite(t_turn) and pts_clock:
        rendered = truth.set_index("frame").rendered_frame
        t_turn = t_turn + first_growth - rendered[first_growth]
    elif sc.gaps and np.isfinite(t_turn):
        rendered = truth.set_index("frame").rendered_frame
        pos = first_growth + t_turn
        lo = int(math.floor(pos))
        if 0 <= lo < len(rendered) - 1:
            t_turn = rendered[lo] + (pos - lo) * (rendered[lo + 1] - rendered[lo]) - PRE
    reason = str(kin.get("reason", ""))
    ok = r.notna()
    on, col = meta.get("onset_frame"), meta.get("collapse_frame")
    first_post = int(post.min()) if len(post) else None
    sheet = {"transfer_used": (meta.get("transfer") or {}).get("used", ""),
             "transfer_source": (meta.get("transfer") or {}).get("source", "")}  # fmt: skip
    row = {
        "scene": sc.name, "family": sc.family, "size": f"{sc.width}x{sc.height}",
        "style": sc.style, "codec": sc.codec, "quality": sc.quality, "growth": sc.growth,
        "ar_kind": sc.ar_kind, "n_growth": len(g), "recall": float(ok.mean()),
        "r_eff_median_pct": float(signed[ok].abs().median()) if ok.any() else math.nan,
        "r_eff_p95_pct": float(signed[ok].abs().quantile(0.95)) if ok.any() else math.nan,
        "r_eff_signed_pct": float(signed[ok].median()) if ok.any() else math.nan,
        "ar_median": float((ar - g.ar).abs().median()) if ar.notna().any() else math.nan,
        "ar_moment_median": float((ar - g.ar_moment).abs().median()) if ar.notna().any() else math.nan,
        "fp_post": float(fp.mean()) if len(fp) else math.nan,
        "rebound_frames": len(reb), "rebound_measured": float(rreb.notna().mean()) if len(reb) else math.nan,
        "rebound_err_median_pct": float(((rreb / reb.r_eff_px - 1).abs() * 100).median()) if len(reb) and rreb.notna().any() else math.nan,
        "onset_err": (on - first_growth) if on is not None else math.nan,
        "collapse_err": (col - first_post) if (col is not None and first_post is not None) else math.nan,
        "segment_status": meta["status"], "kinetics_status": kin.get("status"),
        "reason": reason[:200], "turn_kind": kin.get("ar_turn_kind", ""),
        "t_min_true": tmin, "t_turn": t_turn,
        "turn_err": t_turn - tmin if np.isfinite(tmin) else math.nan,
        "flagged": ("too few" in reason) or ("no growth" in reason),
        "cpu_ms_per_frame": 1000 * cpu / max(len(frames), 1),
        **sheet,
    }  # fmt: skip
    per = pd.DataFrame({
        "scene": sc.name, "family": sc.family, "frame": g.index,
        "r_eff_true_px": g.r_eff_px.to_numpy(), "r_eff_px": r.to_numpy(),
        "signed_pct": signed.to_numpy(), "ar_true": g.ar.to_numpy(), "ar": ar.to_numpy(),
        "ar_moment_true": g.ar_moment.to_numpy(), "visible": g.visible.to_numpy(),
        "quality": f["quality"].reindex(g.index).to_numpy(),
        "r_eff_sd_pct": (100 * f["r_eff_sd_mm"] / f["r_eff_mm"]).reindex(g.index).to_numpy(),
    })  # fmt: skip
    return row, per


def score_laser(seed, truth, frames) -> pd.DataFrame:
    f = frames.set_index("frame")
    t = truth.set_index("frame")
    r = f["r_eff_mm"].reindex(t.index) * 1000.0 / LASER_UM
    t = t.assign(r_px=r, err_pct=(r / t.r_true_px - 1) * 100, seed=seed,
                 quality=f["quality"].reindex(t.index))  # fmt: skip
    return t.reset_index()


def families(samples: pd.DataFrame, frames: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (fam, size), s in samples.groupby(["family", "size"], sort=False):
        fr = frames[frames.scene.isin(s.scene)]
        ok = fr.r_eff_px.notna()
        # frames the segmenter may measure: true semi-minor axis >= min_semi_minor_px (9)
        big = fr.r_eff_true_px / np.sqrt(fr.ar_true.fillna(fr.ar_moment_true)) >= 9.0
        e = fr.signed_pct[ok].abs()
        te = s.turn_err.dropna().abs()
        rows.append({
            "family": fam, "size": size, "style": s["style"].iloc[0], "codec": s.codec.iloc[0],
            "movies": len(s), "recall": ok.mean(), "recall_b9": ok[big].mean() if big.any() else math.nan,
            "r_eff_median_pct": e.median() if ok.any() else math.nan,
            "r_eff_p95_pct": e.quantile(0.95) if ok.any() else math.nan,
            "signed_median_pct": fr.signed_pct[ok].median() if ok.any() else math.nan,
            "ar_median": (fr.ar - fr.ar_true).abs().median(),
            "ar_moment_median": (fr.ar - fr.ar_moment_true).abs().median(),
            "fp_post": s.fp_post.mean(), "turn_err_max": te.max() if te.size else math.nan,
            "onset_exact": int((s.onset_err == 0).sum()), "collapse_exact": int((s.collapse_err == 0).sum()),
            "flagged": int(s.flagged.sum()), "cpu_ms_per_frame": s.cpu_ms_per_frame.median(),
        })  # fmt: skip
    fam = pd.DataFrame(rows)
    fam["pass"] = (
        (fam.recall >= 0.98)
        & (fam.r_eff_median_pct <= 0.3)
        & (fam.r_eff_p95_pct <= 1.5)
        & (fam.ar_median.fillna(0) <= 0.01)
        & (fam.fp_post.fillna(0) <= 0.02)
        & (fam.turn_err_max.fillna(0) <= 1.0)
        & (fam.flagged == 0)
    )
    return fam


def chart(fam: pd.DataFrame, path: Path, tag: str, before: pd.DataFrame | None) -> None:
    cols = [("recall", 0.98, False), ("r_eff_median_pct", 0.3, True), ("r_eff_p95_pct", 1.5, True),
            ("ar_median", 0.01, True), ("fp_post", 0.02, True), ("turn_err_max", 1.0, True)]  # fmt: skip
    fig, axes = plt.subplots(len(cols), 1, figsize=(13, 2.1 * len(cols)), sharex=True)
    labels = [f"{a} {b}" for a, b in zip(fam.family, fam["size"], strict=False)]
    x = np.arange(len(fam))
    for ax, (c, goal, upper) in zip(axes, cols, strict=False):
        v = fam[c].to_numpy(dtype=float)
        bad = v > goal if upper else v < goal
        ax.bar(x, np.nan_to_num(v), color=np.where(bad, "tab:red", "tab:blue"))
        if before is not None and c in before:
            b = before.set_index(["family", "size"])[c]
            bv = [b.get((f, s), np.nan) for f, s in zip(fam.family, fam["size"], strict=False)]
            ax.plot(x, bv, "kx", label="baseline")
        ax.axhline(goal, color="k", lw=0.8, ls="--")
        ax.set_ylabel(c, fontsize=7)
    axes[-1].set_xticks(x)
    axes[-1].set_xticklabels(labels, rotation=70, fontsize=7)
    axes[0].set_title(f"redteam4{tag}: per family (red = goal broken, x = baseline)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --------------------------------------------------------------------------- workflow
def arduino_log(path: Path, rng, pc_kpa: float, t_grow_s: float) -> None:
    """What an Arduino sketch prints with Serial.println: ``millis(),analogRead()`` lines,
    CRLF, 100 Hz, a reset banner, a line cut by the reset; ASDX 0-30 psi on a 10-bit ADC."""
    lines = ["", "Cavitation logger v2", "millis,raw"]
    t, k = 0.0, 0
    while t < t_grow_s + 3.0:
        if t < 1.5:
            kpa = 0.0
        elif t < t_grow_s:
            kpa = pc_kpa * (t - 1.5) / (t_grow_s - 1.5)
        elif t < t_grow_s + 0.2:
            kpa = pc_kpa * (1 - 0.04 * (t - t_grow_s) / 0.2)
        else:
            kpa = 0.96 * pc_kpa * math.exp(-(t - t_grow_s - 0.2) / 0.04)
        counts = 1024 * (0.1 + 0.8 * kpa / 206.843) + rng.normal(0, 0.5)
        lines.append(f"{int(round(t * 1000))},{int(np.clip(round(counts), 0, 1023))}")
        if k == 333:
            lines.append("3339,5")  # cut by a reset? no: a garbled value (a short line)
        k += 1
        t = k / 100.0
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode("ascii"))


def workflow(items, work: Path) -> pd.DataFrame:
    data = work / "lab"
    (data / "movies").mkdir(parents=True, exist_ok=True)
    (data / "logs").mkdir(exist_ok=True)
    rng = np.random.default_rng(44)
    head = ["sample", "gel", "batch", "rate_ul_min", "movie", "pressure", "fps", "um_per_px",
            "onset_frame", "end_frame", "roi_px", "readout_ms", "transfer"]  # fmt: skip
    rows = ["\t".join(head)]
    pcs = [30.0, 34.0, 27.0]
    for k, (sc, path, _) in enumerate(items):
        shutil.copy(path, data / "movies" / path.name)
        arduino_log(data / "logs" / f"{sc.name}.txt", rng, pcs[k], 9.0 + k)
        transfer = "linear" if sc.style == "linear" else ""
        readout = "0" if k == 0 else ""
        rows.append("\t".join([sc.name, "E", f"b{k}", f"{400 * (k + 1)}", f"movies/{path.name}",
                               f"logs/{sc.name}.txt", "240", f"{sc.px_um:g}", "", "", "",
                               readout, transfer]))  # fmt: skip
    # the sheet as Excel's "Unicode Text": UTF-16 LE with BOM, CRLF, a trailing blank line
    (data / "samples.tsv").write_bytes(
        b"\xff\xfe" + ("\r\n".join(rows) + "\r\n\r\n").encode("utf-16-le")
    )
    run = work / "run"
    table = run_lab_folder(data, run, stderr_tail=4000)
    extra = []
    for k, (sc, _, tr) in enumerate(items):
        fr = pd.read_csv(run / "results" / "frames" / f"{sc.name}.csv").set_index("frame")
        side = json.loads((run / "results" / "frames" / f"{sc.name}.json").read_text())
        g = tr[tr.phase == "growth"].set_index("frame")
        r = fr["r_eff_mm"].reindex(g.index) * 1000 / sc.px_um
        e = (r / g.r_eff_px - 1).abs() * 100
        tm = ar_min_time(sc)
        extra.append({"sample": sc.name, "recall": float(r.notna().mean()),
                      "r_eff_median_pct": float(e.median()), "r_eff_p95_pct": float(e.quantile(0.95)),
                      "pc_true_kpa": pcs[k], "t_grow_true_s": 9.0 + k,
                      "t_min_true_ms": 1000 * tm / FPS if np.isfinite(tm) else math.nan,
                      "kind_true": sc.ar_kind, "transfer_used": side.get("transfer", {}).get("used"),
                      "transfer_source": side.get("transfer", {}).get("source"),
                      "overrides": json.dumps(side.get("overrides", {}))})  # fmt: skip
    return table.merge(pd.DataFrame(extra), on="sample", how="left")


# --------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--no-big", action="store_true", help="skip the 720p / 1080p samples")
    ap.add_argument("--families", default="", help="comma-separated subset")
    ap.add_argument("--keep", type=Path, default=Path("/tmp/redteam4/m"))
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--tag", default="")
    ap.add_argument("--config", type=Path, default=None)
    ap.add_argument("--transfer", default="", help="set segment: transfer for every movie")
    ap.add_argument("--baseline", default="")
    ap.add_argument("--laser", type=int, default=2, help="number of laser strips")
    ap.add_argument("--workflow", type=int, default=0)
    ap.add_argument("--workflow-families", default="rough_ve,gaps,phone709")
    args = ap.parse_args()
    cfg = yaml.safe_load((args.config or ROOT / "config" / "config.yaml").read_text())
    if args.transfer:
        cfg["segment"]["transfer"] = args.transfer
    todo = scenes(args.reps, not args.no_big)
    if args.families:
        pick = set(args.families.split(","))
        todo = [s for s in todo if s.family in pick]
    work = args.keep / f"work{args.tag}"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    OUT.mkdir(parents=True, exist_ok=True)
    rows, pers, items = [], [], []
    for sc in todo:
        t0 = time.time()
        path, truth = make_movie(sc, args.keep, args.reuse)
        t1 = time.time()
        frames, meta, kin, cpu = stage(path, sc.name, FPS, sc.px_um, work, cfg)
        row, per = score(sc, truth, frames, meta, kin, cpu)
        row["noise_levels"] = surviving_noise(path)
        rows.append(row)
        pers.append(per)
        items.append((sc, path, truth))
        print(f"{sc.name:28s} {t1 - t0:5.1f}s recall {row['recall']:.3f} med {row['r_eff_median_pct']:.3f} "
              f"p95 {row['r_eff_p95_pct']:.3f} signed {row['r_eff_signed_pct']:+.3f} % AR {row['ar_median']:.4f} "
              f"FP {row['fp_post']:.3f} on {row['onset_err']} col {row['collapse_err']} turn {row['turn_err']:+.2f} "
              f"[{row['turn_kind']}/{sc.ar_kind}] noise {row['noise_levels']:.2f} {row['transfer_used']} "
              f"{row['kinetics_status']} {row['reason'][:70]}", flush=True)  # fmt: skip
    if rows:
        samples, frames = pd.DataFrame(rows), pd.concat(pers, ignore_index=True)
        fam = families(samples, frames)
        samples.to_csv(OUT / f"redteam4_samples{args.tag}.csv", index=False)
        frames.to_csv(OUT / f"redteam4_frames{args.tag}.csv", index=False)
        fam.to_csv(OUT / f"redteam4_families{args.tag}.csv", index=False)
        before = None
        if args.baseline and (OUT / f"redteam4_families{args.baseline}.csv").exists():
            before = pd.read_csv(OUT / f"redteam4_families{args.baseline}.csv")
        chart(fam, OUT / f"redteam4{args.tag}.png", args.tag, before)
        with pd.option_context("display.width", 250, "display.max_columns", 30):
            print(fam.drop(columns=["cpu_ms_per_frame"]).round(4).to_string(index=False))
        for (size, style), s in samples.groupby(["size", "style"]):
            fr = frames[frames.scene.isin(s.scene)]
            ok = fr.r_eff_px.notna()
            e = fr.signed_pct[ok].abs()
            print(f"{args.tag or 'run'} {size} {style}: {len(s)} movies, {len(fr)} growth frames, recall "
                  f"{ok.mean():.4f}, R_eff median {e.median():.3f} % p95 {e.quantile(0.95):.3f} % signed "
                  f"{fr.signed_pct[ok].median():+.3f} %, AR median {(fr.ar - fr.ar_true).abs().median():.4f}, "
                  f"FP {s.fp_post.mean():.4f}, flagged {int(s.flagged.sum())}, onset exact "
                  f"{int((s.onset_err == 0).sum())}, collapse exact {int((s.collapse_err == 0).sum())}")  # fmt: skip
        te = samples.turn_err.dropna().abs()
        print(f"AR-minimum time |err| median {te.median():.2f} max {te.max():.2f} frames over "
              f"{te.size} minimum movies ({int((te <= 1).sum())} within 1 frame)")  # fmt: skip
    if args.laser:
        lz = []
        for j in range(args.laser):
            seed = 4990 + j
            path, truth = make_laser(seed, args.keep, args.reuse)
            name = f"laser_{seed}"
            frames, meta, kin, cpu = stage(path, name, LASER_FPS, LASER_UM, work, cfg)
            lz.append(score_laser(seed, truth, frames))
        lz = pd.concat(lz, ignore_index=True)
        lz.to_csv(OUT / f"redteam4_laser{args.tag}.csv", index=False)
        bub = lz[lz.r_true_px > 0]
        sel = bub[bub.visible >= 0.3]
        m = sel.r_px.notna()
        within = (sel.err_pct[m].abs() <= 3).mean()
        print(f"{args.tag or 'run'} laser: {len(sel)} frames >= 30 % visible, measured {m.mean():.3f} "
              f"(first {sel[sel.phase == 'first'].r_px.notna().mean():.3f}, rebound "
              f"{sel[sel.phase == 'rebound'].r_px.notna().mean():.3f}), within 3 % {within:.3f}, "
              f"median {sel.err_pct[m].abs().median():.3f} % max {sel.err_pct[m].abs().max():.3f} %; "
              f"< 30 % visible: {len(bub) - len(sel)} frames, measured {bub[bub.visible < 0.3].r_px.notna().sum()}; "
              f"false positives on empty frames {int(lz[(lz.r_true_px == 0) & lz.r_px.notna()].shape[0])}")  # fmt: skip
    if args.workflow:
        want = args.workflow_families.split(",")
        pick = [next(it for it in items if it[0].family == f) for f in want
                if any(it[0].family == f for it in items)][: args.workflow]  # fmt: skip
        table = workflow(pick, work)
        table.to_csv(OUT / f"redteam4_workflow{args.tag}.csv", index=False)
        with pd.option_context("display.width", 250, "display.max_columns", 40):
            print(table.T.to_string())


if __name__ == "__main__":
    main()
