"""Fifth independent scene generator for the movie stage (issue 9): optics and camera faults.

Written from scratch: no rendering code is shared with ``cavrheo.synth``,
``bench_vision_families.py`` or the four earlier red teams. Only the project's public API
runs the movie stage (``segment_sample`` + ``sample_kinetics``, as the other red-team
benches call it) and, with ``--workflow N``, the CLI (``benchmarks/lab_run.py``).

How a frame is drawn (analytic edges, no supersampling):

* Every outline is an implicit function u(x, y) (u = 1 on the outline: an ellipse in its
  own axes, or the same after a barrel warp of the pixel grid). The signed distance of a
  pixel centre to the outline is d = (u - 1) / |grad u| (analytic gradient), and the
  pixel's coverage is clip(0.5 - d, 0, 1): a straight-edge box integral. The needle is the
  same with the distance to a segment. No pixel is sampled twice.
* Light, not code values: gel 0.45-0.6 of full scale; the bubble's look is a function of
  u inside it. ``backlit``: a thick dark refraction ring (0.05-0.15 of the gel) from the
  outline in to u = c (c 0.35-0.55, so the ring is 45-65 % of the radius) and a soft bright
  central spot (0.9-1.25 of the gel). ``frontlit``: a darker gel (0.3), a bright specular
  rim (0.8) on the outline, a grey interior and an off-centre highlight.
* Optics: a Gaussian PSF (0.7-1.1 px at 640x360); ``defocus``: a disc PSF on the bubble
  layer whose radius grows with R (0.5 + 0.05 R px); ``motion``: the exposure (0.9 of a
  frame) integrated from 7 sub-frames of the growth; vignetting (cos^4) and a barrel warp
  (k1 -0.10 at the half diagonal) for ``barrel``.
* Sensor: shot noise (full well 1200-3000 e- at full scale) and read noise in light, row
  noise, the BT.709 OETF, phone sharpening (unsharp mask 0.35), 8 or 10 bit; lights: mains
  flicker at 100 / 120 Hz against 240 fps with a rolling-shutter row phase, auto-exposure
  steps with recovery and white-balance steps (RGB frames).
* Codec (imageio-ffmpeg's ffmpeg): libx264 CRF 20-28 (preset medium, yuv420p, BT.709 tags
  in the VUI as phones write them), libx265 CRF 22-26 (hvc1), yuv420p10le (High 10 and
  Main 10), full range (``color_range pc``), and a display-matrix rotation (remuxed with
  ``-display_rotation``).

Truth per frame (CSV beside each movie): A and P of the 4096-vertex polygon of the outline
as rendered (after the barrel warp where there is one), R_eff = 2A/P, AR of the ellipse
law and the polygon's second-moment AR, the angle, the centre; onset = first growth frame,
collapse = first post frame. With ``motion`` the truth is the outline at mid-exposure.
Movies: 12 pre-roll frames, 40 growth frames, 20 after the collapse (72).

Outputs (results/benchmarks/): ``redteam5_samples{tag}.csv``, ``redteam5_frames{tag}.csv``,
``redteam5_families{tag}.csv``, ``redteam5{tag}.png``, ``redteam5_workflow{tag}.csv``.
Exact commands in docs/notes/vision.md (redteam5).
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import imageio_ffmpeg
import matplotlib
import numpy as np
import pandas as pd
import yaml

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from lab_run import run_lab_folder  # noqa: E402

OUT = ROOT / "results" / "benchmarks"
FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
PRE, GROW, POST = 12, 40, 20
FPS = 240.0
NV = 4096


# --------------------------------------------------------------------------- scenes
@dataclass(frozen=True)
class Scene:
    family: str
    seed: int
    width: int = 640
    height: int = 360
    look: str = "backlit"  # backlit | frontlit
    codec: str = "h264"  # h264 | hevc
    crf: int = 23
    bits: int = 8
    full_range: bool = False
    rotate: int = 0  # display-matrix rotation, degrees
    defocus: bool = False
    motion: bool = False
    barrel: bool = False
    flicker_hz: float = 0.0
    exposure_steps: bool = False
    needle: str = "top"  # top | tilted | corner
    shadow: bool = False
    satellite: bool = False
    meniscus: bool = False
    drift: bool = False
    plateau: bool = False
    ring_c: float = 0.0  # 0: drawn from the seed
    tagged: bool = True  # BT.709 transfer tag in the VUI (False: the tag lost)
    px_um: float = 8.0

    @property
    def k(self) -> float:
        return self.height / 360.0

    @property
    def name(self) -> str:
        return f"{self.family}_{self.width}x{self.height}_{self.seed}"

    @property
    def ext(self) -> str:
        return ".mov" if self.codec == "hevc" else ".mp4"


def scenes(big: bool) -> list[Scene]:
    fam = [
        ("backlit_ring", {}, 3),
        ("frontlit", {"look": "frontlit", "crf": 22}, 2),
        ("defocus", {"defocus": True}, 2),
        ("motion_blur", {"motion": True}, 2),
        ("ae_wb_steps", {"exposure_steps": True}, 2),
        ("flicker_mains", {}, 2),  # 100 Hz, then 120 Hz
        ("vignette_barrel", {"barrel": True}, 2),
        ("needle_tilt_shadow", {"needle": "tilted", "shadow": True}, 2),
        ("satellite_pocket", {"satellite": True}, 2),
        ("meniscus_line", {"meniscus": True}, 2),
        ("offaxis_plateau", {"drift": True, "plateau": True}, 2),
        ("pc_10bit_rot", {}, 3),  # full range 8 bit / 10 bit H.264 rot 90 / 10 bit HEVC
        ("untagged_phone", {"tagged": False}, 1),  # the BT.709 tag lost (known: linear)
    ]
    out = []
    for i, (name, kw, n) in enumerate(fam):
        for rep in range(n):
            seed = 5000 + 10 * i + rep
            d = {"crf": (20, 24, 28)[(i + rep) % 3]}
            d.update(kw)
            if name == "flicker_mains":
                d["flicker_hz"] = (100.0, 120.0)[rep]
            if name == "needle_tilt_shadow" and rep == 1:
                d["needle"] = "corner"
            if name == "pc_10bit_rot":
                d.update([{"full_range": True}, {"bits": 10, "rotate": 90},
                          {"bits": 10, "codec": "hevc", "crf": 24}][rep])  # fmt: skip
            if name == "backlit_ring" and rep == 2:
                d["ring_c"] = 0.35  # the thickest ring: 65 % of the radius
            out.append(Scene(family=name, seed=seed, **d))
    if big:
        out += [
            Scene("backlit_ring", 5900, 1920, 1080, crf=23),
            Scene("backlit_ring", 5901, 1280, 720, crf=26, codec="hevc"),
            Scene("defocus", 5910, 1920, 1080, crf=22, defocus=True),
            Scene("ae_wb_flicker", 5920, 1280, 720, crf=24, exposure_steps=True,
                  flicker_hz=100.0),
            Scene("needle_tilt_shadow", 5930, 1920, 1080, crf=25, needle="tilted",
                  shadow=True, look="frontlit"),
        ]  # fmt: skip
    return out


# --------------------------------------------------------------------------- laws
def growth_time(sc: Scene, t: float) -> float:
    """Plateau: growth pauses for 8 frames from t = 14, then restarts."""
    if not sc.plateau:
        return t
    return t if t < 14 else (14.0 if t < 22 else t - 8.0)


def radius_px(sc: Scene, t: float) -> float:
    r0, r1, tau, p = 8.0 * sc.k, 92.0 * sc.k, 14.0, 0.9
    tt = max(growth_time(sc, t), 0.0)
    return r0 + (r1 - r0) * (tt / (tt + tau)) ** p


def aspect(sc: Scene, t: float) -> float:
    rng = np.random.default_rng(sc.seed + 1)
    a, tau, s = rng.uniform(0.35, 0.5), rng.uniform(5.0, 7.0), rng.uniform(0.004, 0.007)
    tt = max(t, 0.0)  # in capture time, also through a growth plateau (a defined minimum)
    return 1.04 + a * math.exp(-tt / tau) + s * tt


def ar_min_time(sc: Scene) -> float:
    ts = np.linspace(0, GROW - 1, 40001)
    v = np.array([aspect(sc, t) for t in ts])
    return float(ts[int(np.argmin(v))])


def angle_rad(sc: Scene, t: float) -> float:
    rng = np.random.default_rng(sc.seed + 2)
    return float(rng.uniform(0, np.pi) + math.radians(0.3) * t)


# --------------------------------------------------------------------------- geometry
def needle_line(sc: Scene):
    """Tip (x, y) and unit direction from the entry toward the tip."""
    w, h = sc.width, sc.height
    rng = np.random.default_rng(sc.seed + 3)
    if sc.needle == "tilted":
        a = math.radians(rng.uniform(25, 40)) * rng.choice([-1, 1])
    elif sc.needle == "corner":
        a = math.radians(rng.uniform(48, 58))
    else:
        a = math.radians(rng.uniform(-4, 4))
    d = np.array([math.sin(a), math.cos(a)])
    tip = np.array([0.5 * w + rng.uniform(-20, 20) * sc.k, 0.40 * h])
    if sc.barrel:
        tip = np.array([0.34 * w, 0.36 * h])
    return tip, d


def centre_px(sc: Scene, t: float, R: float) -> np.ndarray:
    tip, d = needle_line(sc)
    c = tip + d * 0.42 * R
    if sc.drift:
        perp = np.array([d[1], -d[0]])
        c = c + perp * 0.55 * sc.k * max(t, 0.0)
    return c


def barrel_params(sc: Scene):
    w, h = sc.width, sc.height
    return np.array([w / 2.0, h / 2.0]), math.hypot(w / 2.0, h / 2.0), -0.10


def undistort_grid(sc: Scene, X: np.ndarray, Y: np.ndarray):
    """Scene coordinates seen at the distorted pixel centres (X, Y): p_d = p_u (1 + k1 r_u^2)
    inverted by fixed-point iteration."""
    c, s, k1 = barrel_params(sc)
    xd, yd = (X - c[0]) / s, (Y - c[1]) / s
    xu, yu = xd.copy(), yd.copy()
    for _ in range(8):
        f = 1 + k1 * (xu * xu + yu * yu)
        xu, yu = xd / f, yd / f
    return c[0] + xu * s, c[1] + yu * s


def distort_points(sc: Scene, P: np.ndarray) -> np.ndarray:
    c, s, k1 = barrel_params(sc)
    q = (P - c) / s
    return c + q * (1 + k1 * (q**2).sum(1, keepdims=True)) * s


def outline_polygon(sc: Scene, c: np.ndarray, R: float, AR: float, ang: float) -> np.ndarray:
    th = np.linspace(0, 2 * np.pi, NV, endpoint=False)
    a, b = R * math.sqrt(AR), R / math.sqrt(AR)
    x, y = a * np.cos(th), b * np.sin(th)
    P = np.column_stack([c[0] + x * math.cos(ang) - y * math.sin(ang),
                         c[1] + x * math.sin(ang) + y * math.cos(ang)])  # fmt: skip
    return distort_points(sc, P) if sc.barrel else P


def poly_area_perim(P: np.ndarray) -> tuple[float, float]:
    x, y = P[:, 0], P[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    return float(0.5 * abs((x * yn - xn * y).sum())), float(np.hypot(xn - x, yn - y).sum())


def poly_moment_ar(P: np.ndarray) -> float:
    x, y = P[:, 0], P[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    A = cr.sum() / 2
    mx, my = ((x + xn) * cr).sum() / (6 * A), ((y + yn) * cr).sum() / (6 * A)
    ixx = ((x * x + x * xn + xn * xn) * cr).sum() / (12 * A) - mx * mx
    iyy = ((y * y + y * yn + yn * yn) * cr).sum() / (12 * A) - my * my
    ixy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cr).sum() / (24 * A) - mx * my
    lo, hi = np.linalg.eigvalsh([[ixx, ixy], [ixy, iyy]])
    return float(math.sqrt(hi / lo))


# --------------------------------------------------------------------------- drawing
def ellipse_field(X, Y, c, R, AR, ang):
    """u (1 on the outline) and the signed distance d = (u - 1) / |grad u| in px."""
    a, b = R * math.sqrt(AR), R / math.sqrt(AR)
    co, si = math.cos(ang), math.sin(ang)
    xr = (X - c[0]) * co + (Y - c[1]) * si
    yr = -(X - c[0]) * si + (Y - c[1]) * co
    u = np.sqrt((xr / a) ** 2 + (yr / b) ** 2)
    g = np.sqrt((xr / a**2) ** 2 + (yr / b**2) ** 2) / np.maximum(u, 1e-6)
    return u, (u - 1) / np.maximum(g, 1e-9)


def smooth(x):
    x = np.clip(x, 0, 1)
    return x * x * (3 - 2 * x)


def bubble_look(sc: Scene, u: np.ndarray, R: float, X, Y, c, look) -> np.ndarray:
    """Transmission relative to the gel inside the outline, a function of u."""
    if sc.look == "backlit":
        cring, dark, spot, wsoft = look["c"], look["dark"], look["spot"], look["soft"]
        # the dark ring darkens toward the outline; the spot is a soft disc of radius c
        ring = dark * (1.0 + 0.6 * np.clip((1 - u) / (1 - cring), 0, 1))
        m = smooth((cring + wsoft - u) / (2 * wsoft))
        return ring * (1 - m) + spot * m
    rim_w = max(2.2 * sc.k / R, 0.07)
    val = np.full_like(u, look["interior"])
    val = np.where(u > 1 - rim_w, look["rim"], val)
    hx, hy = c[0] - 0.33 * R, c[1] - 0.30 * R
    val = val + 0.9 * np.exp(-((X - hx) ** 2 + (Y - hy) ** 2) / (2 * (0.07 * R + sc.k) ** 2))
    return val


def bubble_layer(sc, shape, c, R, AR, ang, look, box_pad):
    """Relative transmission (1 outside) on a crop; returns (layer, (j0, j1, i0, i1))."""
    h, w = shape
    ext = R * math.sqrt(max(AR, 1 / AR)) * (1.25 if sc.barrel else 1.0) + box_pad
    if sc.barrel:
        cd = distort_points(sc, np.array([c]))[0]
    else:
        cd = c
    i0, i1 = max(int(cd[0] - ext), 0), min(int(cd[0] + ext) + 2, w)
    j0, j1 = max(int(cd[1] - ext), 0), min(int(cd[1] + ext) + 2, h)
    if i1 <= i0 or j1 <= j0:
        return None, None
    Y, X = np.mgrid[j0:j1, i0:i1].astype(np.float64)
    if sc.barrel:
        X, Y = undistort_grid(sc, X, Y)
    u, d = ellipse_field(X, Y, c, R, AR, ang)
    if sc.barrel:  # the distance in output px: divide by the local magnification
        cc, s, k1 = barrel_params(sc)
        r2 = ((X - cc[0]) ** 2 + (Y - cc[1]) ** 2) / s**2
        d = d * (1 + k1 * r2)
    cov = np.clip(0.5 - d, 0, 1)
    inside = bubble_look(sc, u, R, X, Y, c, look)
    return 1 - cov + cov * inside, (j0, j1, i0, i1)


def disc_kernel(r: float) -> np.ndarray:
    n = int(math.ceil(r)) + 1
    yy, xx = np.mgrid[-n : n + 1, -n : n + 1]
    q = 4
    acc = np.zeros(xx.shape)
    for sy in range(q):
        for sx in range(q):
            acc += np.hypot(xx + (sx + 0.5) / q - 0.5, yy + (sy + 0.5) / q - 0.5) <= r
    return (acc / acc.sum()).astype(np.float32)


def segment_cov(X, Y, p0, p1, half_w):
    """Coverage of a thick segment p0 -> p1 (flat end at p1 rounded)."""
    d = p1 - p0
    L = float(np.hypot(*d))
    ux, uy = d / L
    along = (X - p0[0]) * ux + (Y - p0[1]) * uy
    acr = np.abs(-(X - p0[0]) * uy + (Y - p0[1]) * ux)
    beyond = np.clip(along - L, 0, None)
    dist = np.hypot(np.clip(acr - 0, 0, None), beyond)  # distance to the axis
    return np.clip(0.5 - (dist - half_w), 0, 1)


def bt709(L):
    L = np.clip(L, 0, 1)
    return np.where(L < 0.018, 4.5 * L, 1.099 * np.power(L, 0.45) - 0.099)


class Renderer:
    def __init__(self, sc: Scene):
        self.sc = sc
        rng = np.random.default_rng(sc.seed)
        self.rng = rng
        w, h, k = sc.width, sc.height, sc.k
        Y, X = np.mgrid[0:h, 0:w].astype(np.float64)
        self.gel = rng.uniform(0.45, 0.6) if sc.look == "backlit" else 0.30
        cb = rng.uniform(0.35, 0.55) if sc.ring_c == 0 else sc.ring_c
        self.look = {"c": cb, "dark": rng.uniform(0.05, 0.15), "spot": rng.uniform(0.9, 1.25),
                     "soft": rng.uniform(0.06, 0.12), "interior": 0.85, "rim": 2.6}  # fmt: skip
        self.psf = rng.uniform(0.7, 1.1) * k
        self.fw = rng.uniform(1200, 3000)
        self.read = rng.uniform(0.002, 0.004)
        # illumination: a gentle gradient, vignetting (strong for barrel), static gel texture
        rr = np.hypot((X - w / 2) / (w / 2), (Y - h / 2) / (h / 2)) / math.sqrt(2)
        vig = np.cos(np.arctan(rr * (1.0 if sc.barrel else 0.45))) ** 4
        grad = 1 + 0.10 * (X / w - 0.5) + 0.06 * (Y / h - 0.5)
        tex = cv2.GaussianBlur(rng.normal(0, 1, (h, w)), (0, 0), 3.0 * k)
        self.bg = vig * grad * (1 + 0.012 * tex / tex.std())
        # the needle (opaque steel, drawn over the bubble), its shadow on the gel
        tip, d = needle_line(sc)
        far = tip - d * 3 * (w + h)
        Xn, Yn = undistort_grid(sc, X, Y) if sc.barrel else (X, Y)
        self.needle = segment_cov(Xn, Yn, far, tip, 4.5 * k)
        self.shadow = None
        if sc.shadow:
            off = np.array([14.0, 9.0]) * k
            sh = segment_cov(X, Y, far + off, tip + off, 6.5 * k)
            self.shadow = cv2.GaussianBlur(sh, (0, 0), 4.0 * k)
        self.pocket = None
        if sc.satellite:
            pc = tip - d * 75 * k
            u, dd = ellipse_field(X, Y, pc + np.array([d[1], -d[0]]) * 6 * k, 7 * k, 2.2,
                                  math.atan2(d[1], d[0]))  # fmt: skip
            self.pocket = np.clip(0.5 - dd, 0, 1)
            self.sat_c = tip + np.array([d[1], -d[0]]) * 128 * k + d * 30 * k
        self.men = None
        if sc.meniscus:
            y0 = tip[1] + 0.42 * 92 * k - 0.85 * 92 * k
            yl = y0 + 0.00035 * (X - w / 2) ** 2 / k
            self.men = 0.35 * np.exp(-((Y - yl) ** 2) / (2 * (1.0 * k) ** 2)) - 0.25 * np.exp(
                -((Y - yl - 3.2 * k) ** 2) / (2 * (1.6 * k) ** 2)
            )
        self.rows = Y[:, 0]

    def light_gain(self, i: int) -> np.ndarray | float:
        sc = self.sc
        g = 1.0
        if sc.flicker_hz:
            readout_s = 0.0035
            ph = 2 * np.pi * sc.flicker_hz * (i / FPS + self.rows / sc.height * readout_s)
            g = (1 + 0.09 * np.sin(ph + 0.7))[:, None]
        if sc.exposure_steps:  # AE: a step down at onset + 9 and up at + 27, each recovering
            for i0, step in ((PRE + 9, 0.78), (PRE + 27, 1.25)):
                if i >= i0:
                    g = g * (1 + (step - 1) * math.exp(-(i - i0) / 5.0))
        return g

    def wb(self, i: int) -> np.ndarray:
        if not self.sc.exposure_steps:
            return np.array([1.0, 1.0, 1.0])
        if i < PRE + 18:
            return np.array([1.0, 1.0, 1.0])
        return np.array([1.09, 1.0, 0.90])  # a white-balance step (R, G, B)

    def scene_light(self, i: int) -> tuple[np.ndarray, dict]:
        sc, k = self.sc, self.sc.k
        h, w = sc.height, sc.width
        T = np.ones((h, w))
        truth = {
            "frame": i,
            "phase": "pre" if i < PRE else ("growth" if i < PRE + GROW else "post"),
        }
        if PRE <= i < PRE + GROW:
            t0 = i - PRE
            subs = [t0 + 0.9 * (j + 0.5) / 7 for j in range(7)] if sc.motion else [t0]
            t_mid = t0 + 0.45 if sc.motion else t0
            acc = None
            for t in subs:
                R, AR, ang = radius_px(sc, t), aspect(sc, t), angle_rad(sc, t)
                c = centre_px(sc, t, R)
                lay, box = bubble_layer(sc, (h, w), c, R, AR, ang, self.look, 6 + 4 * k)
                full = np.ones((h, w))
                if lay is not None:
                    full[box[0] : box[1], box[2] : box[3]] = lay
                acc = full if acc is None else acc + full
            B = acc / len(subs)
            if sc.defocus:
                rd = (0.5 + 0.05 * radius_px(sc, t_mid) / k) * k
                B = 1 - cv2.filter2D(1 - B, -1, disc_kernel(rd).astype(np.float64))
            T *= B
            R, AR, ang = radius_px(sc, t_mid), aspect(sc, t_mid), angle_rad(sc, t_mid)
            c = centre_px(sc, t_mid, R)
            P = outline_polygon(sc, c, R, AR, ang)
            A, Pm = poly_area_perim(P)
            cen = P.mean(0)
            truth.update(r_eff_px=2 * A / Pm, area_px=A, perim_px=Pm, r_law_px=R, ar=AR,
                         ar_moment=poly_moment_ar(P), angle_rad=ang % np.pi, cx=cen[0],
                         cy=cen[1])  # fmt: skip
            if sc.satellite and t0 >= 6:
                rs = min(3 * k + 0.35 * (t0 - 6) * k, 10 * k)
                lay, box = bubble_layer(sc, (h, w), self.sat_c, rs, 1.1, 0.4, self.look, 5)
                if lay is not None:
                    T[box[0] : box[1], box[2] : box[3]] *= lay
        if self.pocket is not None and i >= PRE:
            T = T * (1 - self.pocket) + 0.2 * self.pocket
        if self.shadow is not None:
            T = T * (1 - 0.5 * self.shadow)
        T = T * (1 - self.needle) + 0.06 * self.needle
        L = self.gel * T * self.bg
        L = cv2.GaussianBlur(L, (0, 0), self.psf)
        if self.men is not None:
            L = L + self.gel * self.men
        return L * self.light_gain(i), truth

    def sensor(self, L: np.ndarray, i: int) -> np.ndarray:
        """Light -> code values (float, full scale 1): noise, OETF, sharpening; RGB when
        the white balance moves, else grey."""
        sc, rng = self.sc, self.rng
        chans = self.wb(i)[None, None, :] * L[:, :, None] if sc.exposure_steps else L[:, :, None]
        e = np.clip(chans, 0, None) * self.fw
        noisy = (e + rng.normal(0, 1, e.shape) * np.sqrt(e)) / self.fw
        noisy = noisy + rng.normal(0, self.read, e.shape)
        noisy = noisy + rng.normal(0, 0.0015, (e.shape[0], 1, e.shape[2]))  # row noise
        V = bt709(noisy).astype(np.float32)
        Vb = cv2.GaussianBlur(V, (0, 0), 1.2 * sc.k)
        if Vb.ndim == 2:
            Vb = Vb[:, :, None]
        return np.clip(V + 0.35 * (V - Vb), 0, 1)

    def frames(self):
        for i in range(PRE + GROW + POST):
            L, truth = self.scene_light(i)
            yield self.sensor(L, i), truth


# --------------------------------------------------------------------------- encoding
def encode(sc: Scene, frames: list[np.ndarray], path: Path) -> None:
    h, w, ch = frames[0].shape
    if sc.bits == 10:
        raw_fmt = "gray16le" if ch == 1 else "rgb48le"
        data = b"".join(np.round(f * 65535).astype("<u2").tobytes() for f in frames)
    else:
        raw_fmt = "gray" if ch == 1 else "rgb24"
        data = b"".join(np.round(f * 255).astype(np.uint8).tobytes() for f in frames)
    out_fmt = "yuv420p10le" if sc.bits == 10 else "yuv420p"
    rng_s = "pc" if sc.full_range else "tv"
    trc = "bt709" if sc.tagged else "unknown"  # the VUI tags as a phone writes them
    tmp = path.with_name(path.stem + "_norot" + path.suffix) if sc.rotate else path
    cmd = [FFMPEG, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", raw_fmt,
           "-s", f"{w}x{h}", "-framerate", f"{FPS:g}", "-i", "-",
           "-vf", f"scale=out_color_matrix=bt709:out_range={rng_s},format={out_fmt},setparams="
           f"color_trc={trc}:color_primaries=bt709:colorspace=bt709:range={rng_s}"]  # fmt: skip
    if sc.codec == "hevc":
        cmd += ["-c:v", "libx265", "-crf", str(sc.crf), "-preset", "fast", "-tag:v", "hvc1",
                "-x265-params", "log-level=error"]  # fmt: skip
    else:
        cmd += ["-c:v", "libx264", "-crf", str(sc.crf), "-preset", "medium"]
    cmd.append(str(tmp))
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
    proc.stdin.write(data)
    proc.stdin.close()
    if proc.wait() != 0:
        raise RuntimeError(f"ffmpeg failed on {path}")
    if sc.rotate:
        subprocess.run([FFMPEG, "-y", "-loglevel", "error", "-display_rotation", str(sc.rotate),
                        "-i", str(tmp), "-c", "copy", str(path)], check=True)  # fmt: skip
        tmp.unlink()


def make_movie(sc: Scene, folder: Path, reuse: bool) -> tuple[Path, pd.DataFrame]:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{sc.name}{sc.ext}"
    tpath = folder / f"{sc.name}_truth.csv"
    if reuse and path.exists() and tpath.exists():
        return path, pd.read_csv(tpath)
    frames, truths = [], []
    for img, tr in Renderer(sc).frames():
        frames.append(img)
        truths.append(tr)
    encode(sc, frames, path)
    truth = pd.DataFrame(truths)
    truth["onset_frame"] = PRE
    truth["collapse_frame"] = PRE + GROW
    truth["t_ar_min_frames"] = ar_min_time(sc)
    truth.to_csv(tpath, index=False)
    return path, truth


# --------------------------------------------------------------------------- stage + score
REASONS: dict[int, str] = {}  # frame -> the segmenter's last FrameMeasure.reason for it


def _watch_reasons() -> None:
    """Record each frame's FrameMeasure.reason as the tracker writes its row (the frames
    table has no reason column); read only, the row is returned unchanged."""
    from cavrheo import segment

    if getattr(segment._MovieTracker._row, "_redteam5", False):
        return
    orig = segment._MovieTracker._row

    def _row(self, index, m, quality):
        REASONS[int(index)] = "" if m is None else str(m.reason)
        return orig(self, index, m, quality)

    _row._redteam5 = True
    segment._MovieTracker._row = _row


def stage(path: Path, name: str, px_um: float, work: Path, cfg: dict):
    """The movie stage as the other red-team benches call it."""
    from cavrheo.kinetics import sample_kinetics
    from cavrheo.segment import SegmentOptions, segment_sample

    _watch_reasons()
    REASONS.clear()

    known = set(SegmentOptions.__dataclass_fields__)
    opts = {k: v for k, v in cfg["segment"].items() if k in known}
    if "transfer" in cfg["segment"]:
        opts["transfer"] = cfg["segment"]["transfer"]
    c0 = time.process_time()
    meta = segment_sample(str(path), fps=FPS, um_per_px=px_um, options=opts, overrides={},
                          frames_csv=work / f"{name}.csv", outlines_npz=work / f"{name}.npz",
                          qc_dir=work / f"{name}_qc")  # fmt: skip
    cpu = time.process_time() - c0
    frames = pd.read_csv(work / f"{name}.csv")
    frames["reason"] = frames["frame"].map(REASONS).fillna("")
    kin = {"status": "failed", "reason": meta.get("reason", "")}
    if meta["status"] != "failed":
        try:
            kin = sample_kinetics(frames.copy(), meta, cfg["kinetics"])
        except Exception as err:  # noqa: BLE001  (a benchmark records, never stops)
            kin = {"status": "crashed", "reason": f"{type(err).__name__}: {err}"}
    return frames, meta, kin, cpu


def score(sc: Scene, truth: pd.DataFrame, frames: pd.DataFrame, meta: dict, kin: dict, cpu):
    f = frames.set_index("frame")
    g = truth[truth.phase == "growth"].set_index("frame")
    r = f["r_eff_mm"].reindex(g.index) * 1000.0 / sc.px_um
    signed = (r / g.r_eff_px - 1) * 100
    ar = f["ar"].reindex(g.index)
    post = truth[truth.phase == "post"].frame
    fp = f["detected"].reindex(post).fillna(0) > 0
    tt = kin.get("t_ar_turn_ms")
    t_turn = math.nan
    if tt is not None and np.isfinite(tt):
        t_turn = (kin["growth_t0_movie_s"] + tt / 1000.0) * FPS - PRE
    tmin = float(truth.t_ar_min_frames.iloc[0])
    reason = str(kin.get("reason", ""))
    ok = r.notna()
    on, col = meta.get("onset_frame"), meta.get("collapse_frame")
    e = signed[ok].abs()
    row = {
        "scene": sc.name, "family": sc.family, "size": f"{sc.width}x{sc.height}",
        "look": sc.look, "codec": sc.codec, "crf": sc.crf, "bits": sc.bits,
        "n_growth": len(g), "recall": float(ok.mean()),
        "r_eff_median_pct": float(e.median()) if ok.any() else math.nan,
        "r_eff_p95_pct": float(e.quantile(0.95)) if ok.any() else math.nan,
        "r_eff_signed_pct": float(signed[ok].median()) if ok.any() else math.nan,
        "ar_median": float((ar - g.ar_moment).abs().median()) if ar.notna().any() else math.nan,
        "fp_post": float(fp.mean()), "onset_err": (on - PRE) if on is not None else math.nan,
        "collapse_err": (col - PRE - GROW) if col is not None else math.nan,
        "segment_status": meta["status"], "segment_reason": str(meta.get("reason", ""))[:200],
        "kinetics_status": kin.get("status"), "reason": reason[:200],
        "turn_kind": kin.get("ar_turn_kind", ""), "t_min_true": tmin, "t_turn": t_turn,
        "turn_err": t_turn - tmin, "flagged": ("too few" in reason) or ("no growth" in reason),
        "transfer_used": (meta.get("transfer") or {}).get("used", ""),
        "cpu_ms_per_frame": 1000 * cpu / max(len(frames), 1),
    }  # fmt: skip
    cols = [c for c in ("quality", "measures", "method", "reason") if c in f.columns]
    per = pd.DataFrame({
        "scene": sc.name, "family": sc.family, "size": row["size"], "frame": g.index,
        "r_eff_true_px": g.r_eff_px.to_numpy(), "r_eff_px": r.to_numpy(),
        "signed_pct": signed.to_numpy(), "ar_true": g.ar_moment.to_numpy(), "ar": ar.to_numpy(),
    })  # fmt: skip
    for c in cols:
        per[f"seg_{c}"] = f[c].reindex(g.index).to_numpy()
    return row, per


def families(samples: pd.DataFrame, frames: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (fam, size), s in samples.groupby(["family", "size"], sort=False):
        fr = frames[frames.scene.isin(s.scene)]
        ok = fr.r_eff_px.notna()
        # frames the segmenter may measure: true semi-minor axis >= min_semi_minor_px (9)
        big = fr.r_eff_true_px / np.sqrt(fr.ar_true) >= 9.0
        e = fr.signed_pct[ok].abs()
        te = s.turn_err.abs()
        rows.append({
            "family": fam, "size": size, "movies": len(s), "growth_frames": len(fr),
            "recall": ok.mean(), "recall_b9": ok[big].mean(), "r_eff_median_pct": e.median() if ok.any() else math.nan,
            "r_eff_p95_pct": e.quantile(0.95) if ok.any() else math.nan,
            "signed_median_pct": fr.signed_pct[ok].median() if ok.any() else math.nan,
            "ar_median": (fr.ar - fr.ar_true).abs().median(), "fp_post": s.fp_post.mean(),
            "turn_err_max": te.max(), "turn_found": int(te.notna().sum()),
            "onset_exact": int((s.onset_err == 0).sum()),
            "collapse_exact": int((s.collapse_err == 0).sum()), "flagged": int(s.flagged.sum()),
        })  # fmt: skip
    fam = pd.DataFrame(rows)
    rest = (
        (fam.r_eff_median_pct <= 0.3)
        & (fam.r_eff_p95_pct <= 1.5)
        & (fam.ar_median.fillna(1) <= 0.01)
        & (fam.fp_post <= 0.02)
        & (fam.turn_err_max.fillna(99) <= 1.0)
        & (fam.flagged == 0)
    )
    fam["pass"] = (fam.recall >= 0.98) & rest
    # recall over the frames above the size floor (the 640x360 first frame, b ~ 6.5 px)
    fam["pass_b9"] = (fam.recall_b9 >= 0.98) & rest
    return fam


def chart(fam: pd.DataFrame, path: Path, tag: str) -> None:
    cols = [("recall", 0.98, False), ("r_eff_median_pct", 0.3, True), ("r_eff_p95_pct", 1.5, True),
            ("ar_median", 0.01, True), ("fp_post", 0.02, True), ("turn_err_max", 1.0, True)]  # fmt: skip
    fig, axes = plt.subplots(len(cols), 1, figsize=(12, 2.0 * len(cols)), sharex=True)
    x = np.arange(len(fam))
    for ax, (c, goal, upper) in zip(axes, cols, strict=True):
        v = fam[c].to_numpy(dtype=float)
        bad = ~np.isfinite(v) | ((v > goal) if upper else (v < goal))
        ax.bar(x, np.nan_to_num(np.minimum(v, 5 * goal) if upper else v),
               color=np.where(bad, "tab:red", "tab:blue"))  # fmt: skip
        if c == "recall" and "recall_b9" in fam:
            ax.plot(x, fam.recall_b9, "kx", label="recall, b >= 9 px")
            ax.legend(fontsize=7, loc="lower right")
        ax.axhline(goal, color="k", lw=0.8, ls="--")
        ax.set_ylabel(c + (" (clipped at 5x)" if upper else ""), fontsize=7)
    axes[-1].set_xticks(x)
    axes[-1].set_xticklabels([f"{a} {b}" for a, b in zip(fam.family, fam["size"], strict=True)],
                             rotation=60, fontsize=7, ha="right")  # fmt: skip
    axes[0].set_title(f"redteam5{tag}: hidden measures per family (red = goal broken or none)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --------------------------------------------------------------------------- workflow
def arduino_log(path: Path, rng, pc_kpa: float, t_peak_s: float) -> None:
    """An Arduino serial-monitor capture: a boot line, ``millis<TAB>analogRead`` at ~50 Hz
    with jitter, a half-written line, CRLF; ASDX 0-30 psi, 10 % - 90 % of a 10-bit ADC."""
    out = ["ets Jun  8 2016 00:22:57", "ready"]
    t = 0.0
    while t < t_peak_s + 2.5:
        if t < 1.0:
            kpa = 0.2
        elif t < t_peak_s:
            kpa = 0.2 + (pc_kpa - 0.2) * ((t - 1.0) / (t_peak_s - 1.0)) ** 1.3
        else:
            kpa = 0.2 + (pc_kpa - 0.2) * math.exp(-(t - t_peak_s) / 0.05)
        counts = 1023 * (0.1 + 0.8 * kpa / 206.843) + rng.normal(0, 0.6)
        out.append(f"{int(round(t * 1000))}\t{int(np.clip(round(counts), 0, 1023))}")
        if len(out) == 120:
            out.append("23")  # a line cut short
        t += 0.02 + rng.uniform(-0.002, 0.002)
    path.write_bytes(("\r\n".join(out) + "\r\n").encode("ascii"))


def workflow(items, work: Path) -> pd.DataFrame:
    data = work / "lab"
    (data / "movies").mkdir(parents=True, exist_ok=True)
    (data / "logs").mkdir(exist_ok=True)
    rng = np.random.default_rng(55)
    rows = ["\t".join(["sample", "gel", "batch", "rate_ul_min", "movie", "pressure", "fps",
                       "um_per_px"])]  # fmt: skip
    pcs = [31.0, 26.0, 35.0]
    for j, (sc, path, _) in enumerate(items):
        shutil.copy(path, data / "movies" / path.name)
        arduino_log(data / "logs" / f"{sc.name}.txt", rng, pcs[j], 8.0 + j)
        rows.append("\t".join([sc.name, "E", f"r5b{j}", f"{300 * (j + 1)}", f"movies/{path.name}",
                               f"logs/{sc.name}.txt", "240", f"{sc.px_um:g}"]))  # fmt: skip
    (data / "samples.tsv").write_text("\n".join(rows) + "\n")
    run = work / "run"
    table = run_lab_folder(data, run, stderr_tail=4000)
    extra = []
    for sc, _, tr in items:
        fr = pd.read_csv(run / "results" / "frames" / f"{sc.name}.csv").set_index("frame")
        g = tr[tr.phase == "growth"].set_index("frame")
        r = fr["r_eff_mm"].reindex(g.index) * 1000 / sc.px_um
        e = (r / g.r_eff_px - 1).abs() * 100
        extra.append({"sample": sc.name, "cli_recall": float(r.notna().mean()),
                      "cli_r_eff_median_pct": float(e.median()),
                      "cli_r_eff_p95_pct": float(e.quantile(0.95)),
                      "t_min_true_ms": 1000 * float(tr.t_ar_min_frames.iloc[0]) / FPS})  # fmt: skip
    return table.merge(pd.DataFrame(extra), on="sample", how="left")


# --------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-big", action="store_true", help="skip the 720p / 1080p movies")
    ap.add_argument("--families", default="", help="comma-separated subset")
    ap.add_argument("--keep", type=Path, default=Path("/tmp/redteam5/m"))
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--tag", default="")
    ap.add_argument("--config", type=Path, default=None)
    ap.add_argument("--workflow", type=int, default=0, help="samples through the CLI")
    ap.add_argument("--workflow-scenes", default="backlit_ring_640x360_5000,defocus_640x360_5020")
    args = ap.parse_args()
    cfg = yaml.safe_load((args.config or ROOT / "config" / "config.yaml").read_text())
    todo = scenes(not args.no_big)
    if args.families:
        pick = set(args.families.split(","))
        todo = [s for s in todo if s.family in pick or s.name in pick]
    work = args.keep / f"work{args.tag}"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    OUT.mkdir(parents=True, exist_ok=True)
    rows, pers, items = [], [], {}
    for sc in todo:
        t0 = time.time()
        path, truth = make_movie(sc, args.keep, args.reuse)
        t1 = time.time()
        frames, meta, kin, cpu = stage(path, sc.name, sc.px_um, work, cfg)
        row, per = score(sc, truth, frames, meta, kin, cpu)
        rows.append(row)
        pers.append(per)
        items[sc.name] = (sc, path, truth)
        print(f"{sc.name:36s} {t1 - t0:5.1f}s rec {row['recall']:.3f} med {row['r_eff_median_pct']:.3f} "
              f"p95 {row['r_eff_p95_pct']:.3f} sg {row['r_eff_signed_pct']:+.3f} AR {row['ar_median']:.4f} "
              f"FP {row['fp_post']:.2f} on {row['onset_err']} col {row['collapse_err']} "
              f"turn {row['turn_err']:+.2f} {row['kinetics_status']} {row['segment_status']} "
              f"{row['reason'][:60]}", flush=True)  # fmt: skip
    if rows:
        samples, frames = pd.DataFrame(rows), pd.concat(pers, ignore_index=True)
        fam = families(samples, frames)
        samples.to_csv(OUT / f"redteam5_samples{args.tag}.csv", index=False)
        frames.to_csv(OUT / f"redteam5_frames{args.tag}.csv", index=False)
        fam.to_csv(OUT / f"redteam5_families{args.tag}.csv", index=False)
        chart(fam, OUT / f"redteam5{args.tag}.png", args.tag)
        with pd.option_context("display.width", 250, "display.max_columns", 30):
            print(fam.round(4).to_string(index=False))
        for size, s in samples.groupby("size"):
            fr = frames[frames.scene.isin(s.scene)]
            ok = fr.r_eff_px.notna()
            e = fr.signed_pct[ok].abs()
            print(f"{args.tag or 'run'} {size}: {len(s)} movies, {len(fr)} growth frames, recall "
                  f"{ok.mean():.4f}, R_eff median {e.median():.3f} % p95 {e.quantile(0.95):.3f} %, "
                  f"AR median {(fr.ar - fr.ar_true).abs().median():.4f}, FP {s.fp_post.mean():.4f}, "
                  f"flagged {int(s.flagged.sum())}, turn within 1 frame "
                  f"{int((s.turn_err.abs() <= 1).sum())}/{len(s)}")  # fmt: skip
    if args.workflow:
        names = args.workflow_scenes.split(",")[: args.workflow]
        pick = [items[n] for n in names if n in items]
        table = workflow(pick, work)
        table.to_csv(OUT / f"redteam5_workflow{args.tag}.csv", index=False)
        with pd.option_context("display.width", 250, "display.max_columns", 60):
            print(table.T.to_string())


if __name__ == "__main__":
    main()
