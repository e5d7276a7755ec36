"""Independent scenes (redteam): an outside check of the movie stage (issue 9). Run by hand::

    python benchmarks/bench_vision_redteam.py                       # all families, 2 reps
    python benchmarks/bench_vision_redteam.py --reps 1 --no-1080    # quick
    python benchmarks/bench_vision_redteam.py --workflow 3          # + 3 samples via the CLI

The renderer is written from scratch here and shares nothing with ``cavrheo.synth``,
``bench_vision_families.py``, ``bench_vision_stability.py`` or ``bench_vision_scenes.py``.
It models the imaging chain of a phone or a lab camera rather than drawing a picture:

- the scene is a transmission field T(x, y) in linear light, evaluated analytically at
  pixel centres and, in a band around every edge (bubble outline, thin rim, needle), as
  the mean over 8 x 8 sub-samples (exact pixel coverage);
- the bubble is a star-shaped polar curve about a centre that is off the needle tip and
  moves as it grows: the base ellipse (AR from a curve family: a parabola in log time, an
  asymmetric minimum, a plateau) times (1 + roughness of modes 3-20, RMS 0-2 %, slowly
  evolving phases); the lens appearance is a function of u = rho / r(theta) (thick rim,
  thin dark rim only, bright specular highlight, darker interior, laser texture);
- the needle enters from any side at an angle (blunt, opaque bar);
- gel particles drift through the field (in front of the bubble too);
- illumination: a linear gradient times vignetting, times an auto-exposure gain that
  flickers frame to frame and steps;
- optics: a defocus PSF (a pillbox of radius 1.5-3 px, not a Gaussian), motion blur from
  sub-frame renders during the fast onset (exposure 1/4 of the frame interval);
- sensor: Poisson-Gaussian noise (full well 2000-6000 e-, read noise 3 e-), then gamma
  2.2 (the phone's transfer), optional unsharp-mask sharpening, 8 bit;
- encoding with imageio-ffmpeg's ffmpeg: colour phone video (RGB rendered with a warm
  illuminant, converted to yuv420p BT.709 limited range by ffmpeg's scaler, libx264 CRF
  20-26), HEVC in a .MOV with a QuickTime time base of 600 (libx265), or grey H.264;
- after the collapse the bubble is replaced by crack-like remnants (branching dark lines
  and a crumpled dark patch) that fade;
- the "laser" family: 512 x 128 px, 2.76 um/px, 270,000 fps given in the sample sheet
  (the container says 30), no needle, the circle grows to 1.3-1.9x the frame height (its visible share of the outline falls to ~20 %), shrinks,
  vanishes and rebounds, with a dark interior carrying radial cracks and mottle.

The truth is exact: the dense polygon (4096 vertices) of the polar curve at the frame's
centre time: A, P, R_eff = 2A/P; AR of the base ellipse; for the laser, the circle.

The production movie stage is run as the workflow runs it: ``cavrheo.segment.segment_sample``
with the ``segment:`` block of config/config.yaml, then ``cavrheo.kinetics.sample_kinetics``
with its ``kinetics:`` block (growth window, fit, AR turn). ``--workflow N`` also lays out a
data folder (samples.tsv, movies, Arduino-style pressure logs) for N of the scenes and runs
``snakemake --cores 2 --workflow-profile none --config data_dir=...`` on it.

Writes under results/benchmarks/: redteam_samples.csv (one row per movie: every hidden
measure of issue 9), redteam_frames.csv (per frame), redteam_families.csv (per family and
size, with a pass/fail per goal), redteam_laser.csv (per laser frame), redteam_workflow.csv
(the CLI run's samples.csv joined with the truth) and redteam.png (measure by family, goal
lines drawn, breaking families marked).
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np
import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from lab_run import run_lab_folder  # noqa: E402

OUT = ROOT / "results" / "benchmarks"
FPS = 240.0
SUB = 8  # sub-samples per pixel side in the edge bands
N_PRE, N_GROW, N_POST = 18, 46, 36

GOALS = {
    "recall": 0.98,
    "r_eff_median_pct": 0.3,
    "r_eff_p95_pct": 1.5,
    "ar_median": 0.01,
    "fp_post": 0.02,
    "turn_frames": 1.0,
    "laser_measured": 0.80,
    "laser_within3": 1.0,
}


# --------------------------------------------------------------------------- scene spec
@dataclass(frozen=True)
class Scene:
    family: str
    seed: int
    width: int = 640
    height: int = 360
    um_per_px: float = 20.0
    r0_px: float = 19.0  # R_eff scale at the first growth frame
    r1_px: float = 115.0  # asymptotic R_eff scale
    tau_frames: float = 14.0  # growth time constant
    ar_kind: str = "logparab"  # logparab | asym | plateau
    ar_min: float = 1.10
    ar_start: float = 1.32
    t_min_frames: float = 17.3  # AR minimum time (frames after the onset frame)
    angle_deg: float = 25.0
    rough_rms: float = 0.0
    lens: str = "thick"  # thick | thin | specular | dark | laser
    codec: str = "phone"  # phone (RGB -> yuv420p BT.709 tv, x264) | hevc_mov | gray264
    crf: int = 22
    gamma: float = 2.2
    sharpen: float = 0.0  # unsharp-mask amount (phone processing)
    flicker: float = 0.0  # auto-exposure gain: RMS frame-to-frame change
    psf_px: float = 1.5  # pillbox radius (defocus)
    motion: bool = False  # motion blur (exposure 1/4 of the frame interval)
    gradient: float = 0.25  # illumination change across the frame (fraction)
    n_particles: int = 120
    needle_side: str = "left"  # left | right | top | bottom
    needle_angle_deg: float = 12.0  # tilt from the side's normal
    full_well: float = 4000.0
    needle_half_px: float = 6.0  # needle half-width at 640x360
    rolling_shutter: float = 0.0  # row readout time across the frame, frame intervals
    tip_offset: float = 0.28  # bubble centre ahead of the needle tip, fraction of its radius
    flash_gain: float = 0.0  # two flash frames (growth frames 10 and 30) this much brighter

    @property
    def name(self) -> str:
        return f"{self.family}_{self.width}_{self.seed}"

    @property
    def scale(self) -> float:
        return self.width / 640.0


def family_scenes(reps: int, with_1080: bool) -> list[Scene]:
    """The families (see docs/notes/vision.md, "Independent scenes (redteam)")."""
    kinds = ["logparab", "asym", "plateau"]
    base = {
        # colour phone video, thick rim, sharpening, gradient, particles
        "phone": dict(codec="phone", crf=22, sharpen=0.6),
        # HEVC .MOV (QuickTime time base 600), thin dark rim only, needle from the top
        "hevc_thin": dict(
            codec="hevc_mov", crf=24, lens="thin", needle_side="top", needle_angle_deg=30.0
        ),
        # bright specular highlight, needle from the right at an angle
        "specular": dict(
            codec="phone", crf=24, lens="specular", needle_side="right", needle_angle_deg=-25.0
        ),
        # darker interior, auto-exposure flicker, grey H.264 CRF 26
        "dark_flicker": dict(
            codec="gray264",
            crf=26,
            lens="dark",
            flicker=0.03,
            needle_side="bottom",
            needle_angle_deg=20.0,
        ),
        # rough VE-like outlines (0.5-2 % RMS), defocus 2.5 px
        "rough_ve": dict(codec="phone", crf=22, psf_px=2.5, rough_rms=0.012),
        # fast onset with motion blur, flicker
        "motion_onset": dict(
            codec="gray264", crf=20, motion=True, tau_frames=7.0, flicker=0.02, r0_px=22.0
        ),
        # defocus 3 px, strong gradient, many drifting particles, HEVC .MOV
        "defocus_particles": dict(
            codec="hevc_mov",
            crf=22,
            psf_px=3.0,
            gradient=0.5,
            n_particles=400,
            needle_side="bottom",
            needle_angle_deg=-35.0,
        ),
        # the bubble grows past the top and bottom of the frame (phone, CRF 24, rough 0.8 %)
        "past_frame": dict(codec="phone", crf=24, r1_px=240.0, tau_frames=18.0,
                           rough_rms=0.008, needle_side="right", needle_angle_deg=8.0),
        # phone rolling shutter (readout 0.8 frame) during a fast onset
        "rolling_shutter": dict(codec="phone", crf=22, rolling_shutter=0.8, tau_frames=8.0,
                                r0_px=22.0),
        # a needle 2.5x as wide (a thick gauge or a closer view), from the top at an angle
        "wide_needle": dict(codec="gray264", crf=22, needle_half_px=15.0, needle_side="top",
                            needle_angle_deg=-15.0),
        # two flash frames 60 % brighter (clipped highlights), flicker, HEVC .MOV
        "flash": dict(codec="hevc_mov", crf=24, flash_gain=0.6, flicker=0.02),
        # low light: full well 600 e- (shot noise 4 % at the background), phone CRF 26
        "low_light": dict(codec="phone", crf=26, full_well=600.0),
        # the needle tip near the bubble's edge (centre 0.75 R ahead of it)
        "tip_at_edge": dict(codec="gray264", crf=22, tip_offset=0.75, needle_side="left",
                            needle_angle_deg=-20.0),
    }  # fmt: skip
    scenes = []
    for i, (fam, kw) in enumerate(base.items()):
        for rep in range(reps):
            seed = 100 * i + rep
            rng = np.random.default_rng(seed)
            kind = kinds[(i + rep) % 3]
            extra = dict(
                ar_kind=kind,
                angle_deg=float(rng.uniform(0, 180)),
                ar_min=float(rng.uniform(1.06, 1.14)),
                ar_start=float(rng.uniform(1.28, 1.4)),
                t_min_frames=float(rng.uniform(13, 22)),
                full_well=float(rng.uniform(2000, 6000)),
            )
            if fam == "rough_ve":
                extra["rough_rms"] = [0.005, 0.012, 0.02][rep % 3]
            if "full_well" in kw:
                extra.pop("full_well")
            scenes.append(Scene(family=fam, seed=seed, **{**kw, **extra}))
    if with_1080:
        for fam in ("phone", "rough_ve", "hevc_thin"):
            sc = next(s for s in scenes if s.family == fam)
            scenes.append(
                replace(
                    sc,
                    width=1920,
                    height=1080,
                    um_per_px=20.0 / 3,
                    crf=20,
                    psf_px=sc.psf_px * 2,
                    r0_px=sc.r0_px * 3,
                    r1_px=sc.r1_px * 3,
                    full_well=6000.0,
                )
            )
    return scenes


# --------------------------------------------------------------------------- geometry
def size_px(sc: Scene, t: float) -> float:
    """Equivalent-radius scale of the base ellipse at t frames after the onset."""
    return sc.r1_px - (sc.r1_px - sc.r0_px) * math.exp(-max(t, 0.0) / sc.tau_frames)


def aspect_ratio(sc: Scene, t: float) -> float:
    t = max(t, 0.0)
    tm = sc.t_min_frames
    if sc.ar_kind == "logparab":  # parabola in log time, starting at ar_start
        c = (sc.ar_start - sc.ar_min) / math.log(1.0 / (tm + 1.0)) ** 2
        return sc.ar_min + c * math.log((t + 1.0) / (tm + 1.0)) ** 2
    if sc.ar_kind == "asym":  # steep fall, slow 3/2-power rise
        if t <= tm:
            return sc.ar_min + (sc.ar_start - sc.ar_min) * ((tm - t) / tm) ** 2
        return sc.ar_min + 0.5 * (sc.ar_start - sc.ar_min) * ((t - tm) / tm) ** 1.5 / 2.0
    # plateau: exponential approach, no minimum
    return sc.ar_min + (sc.ar_start - sc.ar_min) * math.exp(-t / (0.45 * tm))


class Outline:
    """Polar outline r(theta) about a centre, for the frame at t (frames after onset)."""

    def __init__(self, sc: Scene, t: float, rough: tuple, tip_xy, needle_dir):
        self.sc = sc
        s = size_px(sc, t)
        self.ar = aspect_ratio(sc, t)
        self.a, self.b = s * math.sqrt(self.ar), s / math.sqrt(self.ar)
        self.angle = math.radians(sc.angle_deg)
        k, amp, phase, drift = rough
        self.k, self.amp, self.phase = k, amp, phase + drift * t
        # the bubble grows mostly ahead of the needle tip and a little sideways
        d = np.asarray(needle_dir)
        perp = np.array([-d[1], d[0]])
        c = np.asarray(tip_xy) - sc.tip_offset * s * d + 0.12 * s * perp
        self.cx, self.cy = float(c[0]), float(c[1])

    def radius(self, theta: np.ndarray) -> np.ndarray:
        phi = theta - self.angle
        r = self.a * self.b / np.sqrt((self.b * np.cos(phi)) ** 2 + (self.a * np.sin(phi)) ** 2)
        if self.amp.size:
            r = r * (1.0 + np.cos(np.multiply.outer(theta, self.k) + self.phase) @ self.amp)
        return r

    def truth(self) -> tuple[float, float, float]:
        th = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)
        r = self.radius(th)
        x, y = r * np.cos(th), r * np.sin(th)
        area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        perim = float(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())
        return area, perim, 2 * area / perim

    def r_max(self) -> float:
        return float(self.radius(np.linspace(0, 2 * np.pi, 720)).max())


def roughness(rng, rms: float) -> tuple:
    if rms <= 0:
        return (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
    k = np.arange(3, 21).astype(float)
    amp = rng.normal(size=k.size) / k**0.75
    amp *= rms / math.sqrt(0.5 * float(np.sum(amp**2)))
    return k, amp, rng.uniform(0, 2 * np.pi, k.size), rng.normal(0, 0.01, k.size)


# --------------------------------------------------------------------------- transmission
def lens_transmission(
    kind: str, u: np.ndarray, rho: np.ndarray, r: np.ndarray, x, y, ol, texture=None
) -> np.ndarray:
    """Transmission inside the bubble (u = rho / r < 1) for one lens appearance."""
    if kind == "thick":  # dark rim over the outer 40 %, bright centre
        w = np.clip((u - 0.6) / 0.4, 0, 1)
        return 0.92 - 0.62 * w**1.5
    if kind == "thin":  # a thin dark rim only (3 px at 640x360), interior ~ background
        rim = 3.0 * ol.sc.scale
        return np.where(rho > r - rim, 0.35, 0.95 - 0.05 * u**2)
    if kind == "specular":  # thick rim + a bright (saturating) highlight off centre
        w = np.clip((u - 0.55) / 0.45, 0, 1)
        base = 0.85 - 0.6 * w**1.3
        hx = ol.cx + 0.28 * ol.a * math.cos(ol.angle + 0.7)
        hy = ol.cy + 0.28 * ol.a * math.sin(ol.angle + 0.7)
        sig = 0.12 * ol.b
        return base + 0.9 * np.exp(-((x - hx) ** 2 + (y - hy) ** 2) / (2 * sig**2))
    if kind == "dark":  # darker interior, darker still near the edge
        w = np.clip((u - 0.8) / 0.2, 0, 1)
        return 0.5 - 0.2 * w
    if kind == "laser":  # dark interior, mottle and radial cracks
        th = np.arctan2(y - ol.cy, x - ol.cx)
        mott, crack_phases = texture
        cr = np.zeros_like(u)
        for ph in crack_phases:
            cr = np.maximum(
                cr,
                np.exp(-((((th - ph + np.pi) % (2 * np.pi) - np.pi) * rho) ** 2) / (2 * 1.2**2))
                * (u > 0.25),
            )
        m = mott(x, y)
        w = np.clip((u - 0.85) / 0.15, 0, 1)
        return (0.42 + 0.1 * m) * (1 - 0.55 * cr) - 0.15 * w
    raise ValueError(kind)


def bubble_field(ol: Outline, kind: str, xs: np.ndarray, ys: np.ndarray, texture=None):
    """Transmission of the bubble (1 outside) at points xs, ys."""
    dx, dy = xs - ol.cx, ys - ol.cy
    rho = np.hypot(dx, dy)
    th = np.arctan2(dy, dx)
    r = ol.radius(th)
    u = rho / r
    out = np.ones_like(xs)
    inside = u < 1.0
    if inside.any():
        out[inside] = lens_transmission(
            kind, u[inside], rho[inside], r[inside], xs[inside], ys[inside], ol, texture
        )
    return out, rho - r, (rho - (r - 3.0 * ol.sc.scale)) if kind == "thin" else None


def render_bubble(ol: Outline, kind: str, h: int, w: int, texture=None) -> np.ndarray:
    """Pixel-averaged bubble transmission over the whole frame (1 outside)."""
    t = np.ones((h, w))
    rm = ol.r_max() + 3
    x0, x1 = max(int(ol.cx - rm), 0), min(int(ol.cx + rm) + 2, w)
    y0, y1 = max(int(ol.cy - rm), 0), min(int(ol.cy + rm) + 2, h)
    if x1 <= x0 or y1 <= y0:
        return t
    yy, xx = np.mgrid[y0:y1, x0:x1].astype(float)
    val, d1, d2 = bubble_field(ol, kind, xx.ravel(), yy.ravel(), texture)
    band = np.abs(d1) < 1.5
    if d2 is not None:
        band |= np.abs(d2) < 1.5
    if band.any():
        off = (np.arange(SUB) + 0.5) / SUB - 0.5
        ox, oy = np.meshgrid(off, off)
        bx = (xx.ravel()[band][:, None] + ox.ravel()[None, :]).ravel()
        by = (yy.ravel()[band][:, None] + oy.ravel()[None, :]).ravel()
        sv, _, _ = bubble_field(ol, kind, bx, by, texture)
        val[band] = sv.reshape(-1, SUB * SUB).mean(axis=1)
    t[y0:y1, x0:x1] = val.reshape(yy.shape)
    return t


def needle_field(h, w, tip, d, half_width) -> np.ndarray:
    """Opaque blunt needle bar from the tip along d (to the frame side), pixel coverage."""
    yy, xx = np.mgrid[0:h, 0:w].astype(float)

    def inside(x, y):
        along = (x - tip[0]) * d[0] + (y - tip[1]) * d[1]
        perp = -(x - tip[0]) * d[1] + (y - tip[1]) * d[0]
        return (along >= 0) & (np.abs(perp) <= half_width)

    along = (xx - tip[0]) * d[0] + (yy - tip[1]) * d[1]
    perp = -(xx - tip[0]) * d[1] + (yy - tip[1]) * d[0]
    cov = inside(xx, yy).astype(float)
    band = ((np.abs(np.abs(perp) - half_width) < 1.0) & (along > -1.0)) | (
        (np.abs(along) < 1.0) & (np.abs(perp) < half_width + 1.0)
    )
    off = (np.arange(SUB) + 0.5) / SUB - 0.5
    ox, oy = np.meshgrid(off, off)
    bx = xx[band][:, None] + ox.ravel()[None, :]
    by = yy[band][:, None] + oy.ravel()[None, :]
    cov[band] = inside(bx, by).mean(axis=1)
    return 1.0 - 0.94 * cov


def needle_geometry(sc: Scene):
    """Tip position (a little off the frame centre) and the unit vector to the needle base."""
    rng = np.random.default_rng(sc.seed + 7)
    h, w = sc.height, sc.width
    tip = np.array([w * rng.uniform(0.44, 0.56), h * rng.uniform(0.44, 0.56)])
    base = {"left": math.pi, "right": 0.0, "top": -math.pi / 2, "bottom": math.pi / 2}
    a = base[sc.needle_side] + math.radians(sc.needle_angle_deg)
    return tip, np.array([math.cos(a), math.sin(a)])


class Particles:
    """Gel particles: small dark Gaussian spots drifting with a common flow and diffusing."""

    def __init__(self, sc: Scene, rng):
        n = int(sc.n_particles * sc.scale**2)
        self.rng = rng
        self.x = rng.uniform(0, sc.width, n)
        self.y = rng.uniform(0, sc.height, n)
        self.sig = rng.uniform(0.7, 2.0, n) * sc.scale
        self.depth = rng.uniform(0.05, 0.3, n)
        self.v = rng.normal(0, 0.25, 2) * sc.scale
        self.h, self.w = sc.height, sc.width

    def step(self):
        n = self.x.size
        self.x = (self.x + self.v[0] + self.rng.normal(0, 0.1, n)) % self.w
        self.y = (self.y + self.v[1] + self.rng.normal(0, 0.1, n)) % self.h

    def field(self) -> np.ndarray:
        f = np.zeros((self.h, self.w))
        for x, y, s, d in zip(self.x, self.y, self.sig, self.depth, strict=True):
            r = int(3 * s) + 1
            x0, x1 = max(int(x) - r, 0), min(int(x) + r + 2, self.w)
            y0, y1 = max(int(y) - r, 0), min(int(y) + r + 2, self.h)
            if x1 <= x0 or y1 <= y0:
                continue
            yy, xx = np.mgrid[y0:y1, x0:x1]
            f[y0:y1, x0:x1] += d * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * s * s))
        return np.exp(-f)


def pillbox(radius: float) -> np.ndarray:
    n = int(math.ceil(radius)) + 1
    off = (np.arange(SUB) + 0.5) / SUB - 0.5
    yy, xx = np.mgrid[-n : n + 1, -n : n + 1].astype(float)
    ox, oy = np.meshgrid(off, off)
    inside = np.hypot(xx[..., None] + ox.ravel(), yy[..., None] + oy.ravel()) <= radius
    k = inside.mean(axis=-1)
    return k / k.sum()


def illumination(sc: Scene, rng) -> np.ndarray:
    h, w = sc.height, sc.width
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    a = rng.uniform(0, 2 * np.pi)
    g = 1 + sc.gradient * ((xx / w - 0.5) * math.cos(a) + (yy / h - 0.5) * math.sin(a))
    rr = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / (0.25 * (w * w + h * h))
    return 0.62 * g * (1 - 0.3 * rr)


def remnant_field(sc: Scene, rng, centre, r_last, age: int) -> np.ndarray:
    """Crack-like remnants after the collapse: branching dark lines + a crumpled patch."""
    ss = 4
    h, w = sc.height, sc.width
    canvas = np.zeros((h * ss, w * ss), np.float32)
    lr = np.random.default_rng(sc.seed + 99)  # the same cracks every frame
    for _ in range(5):
        x, y = centre + lr.normal(0, 0.15 * r_last, 2)
        ang = lr.uniform(0, 2 * np.pi)
        pts = [(x, y)]
        for _ in range(14):
            ang += lr.normal(0, 0.35)
            step = lr.uniform(0.03, 0.07) * r_last
            x, y = x + step * math.cos(ang), y + step * math.sin(ang)
            pts.append((x, y))
        p = np.round(np.array(pts) * ss * 16).astype(np.int32) + 8 * ss // 2
        width = max(int(round(lr.uniform(1.0, 2.5) * sc.scale * ss)), 1)
        cv2.polylines(canvas, [p], False, 1.0, width, cv2.LINE_AA, shift=4)
    # crumpled patch: a jagged polygon of ~0.2 R_last
    th = np.sort(lr.uniform(0, 2 * np.pi, 23))
    rr = 0.2 * r_last * lr.uniform(0.3, 1.0, th.size)
    poly = np.stack([centre[0] + rr * np.cos(th), centre[1] + rr * np.sin(th)], 1)
    cv2.fillPoly(canvas, [np.round(poly * ss * 16).astype(np.int32)], 0.8, cv2.LINE_AA, shift=4)
    cov = cv2.resize(canvas, (w, h), interpolation=cv2.INTER_AREA).astype(float)
    fade = 0.55 * math.exp(-age / 25.0)
    return 1.0 - fade * np.clip(cov, 0, 1)


# --------------------------------------------------------------------------- sensor + codec
def expose(lin: np.ndarray, sc: Scene, rng, gain: float) -> np.ndarray:
    """Linear radiance (0..1 of full well) -> 8-bit after noise, gamma and sharpening."""
    e = np.clip(lin * gain, 0, None) * sc.full_well
    e = rng.poisson(e).astype(float) + rng.normal(0, 3.0, e.shape)
    v = np.clip(e / sc.full_well, 0, 1) ** (1.0 / sc.gamma)
    if sc.sharpen > 0:
        blur = cv2.GaussianBlur(v, (0, 0), 1.2 * sc.scale)
        v = np.clip(v + sc.sharpen * (v - blur), 0, 1)
    return np.round(v * 255).astype(np.uint8)


def ffmpeg_writer(path: Path, sc: Scene, colour: bool, fps: float = FPS):
    exe = imageio_ffmpeg.get_ffmpeg_exe()
    cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo",
           "-pix_fmt", "rgb24" if colour else "gray", "-s", f"{sc.width}x{sc.height}",
           "-r", f"{fps:g}", "-i", "-"]  # fmt: skip
    if sc.codec == "hevc_mov":
        cmd += ["-c:v", "libx265", "-preset", "fast", "-crf", str(sc.crf), "-tag:v", "hvc1",
                "-x265-params", "log-level=error", "-video_track_timescale", "600"]  # fmt: skip
    else:
        cmd += ["-c:v", "libx264", "-preset", "fast", "-crf", str(sc.crf)]
    if colour:
        cmd += ["-vf", "scale=out_color_matrix=bt709:out_range=tv", "-colorspace", "bt709",
                "-color_primaries", "bt709", "-color_trc", "bt709", "-color_range", "tv"]  # fmt: skip
    cmd += ["-pix_fmt", "yuv420p", str(path)]
    return subprocess.Popen(cmd, stdin=subprocess.PIPE)


TINT = np.array([1.0, 0.9, 0.74])  # warm LED illuminant, per RGB channel


# --------------------------------------------------------------------------- movies
def make_movie(sc: Scene, folder: Path, render: bool = True) -> tuple[Path, pd.DataFrame]:
    """Render and encode one scene; return the movie path and the per-frame truth (with
    ``render=False`` the truth only, for a movie kept from an earlier run)."""
    rng = np.random.default_rng(sc.seed)
    h, w = sc.height, sc.width
    tip, ndir = needle_geometry(sc)
    needle = needle_field(h, w, tip, ndir, sc.needle_half_px * sc.scale)
    illum = illumination(sc, rng)
    particles = Particles(sc, rng)
    rough = roughness(np.random.default_rng(sc.seed + 3), sc.rough_rms)
    kernel = pillbox(sc.psf_px)
    colour = sc.codec == "phone"
    ext = ".mov" if sc.codec == "hevc_mov" else ".mp4"
    path = folder / f"{sc.name}{ext}"
    proc = ffmpeg_writer(path, sc, colour) if render else None
    gain, level, rows = 1.0, 1.0, []
    last = None
    for i in range(N_PRE + N_GROW + N_POST):
        t = i - N_PRE  # frames after the onset frame (growth frame 0 is index N_PRE)
        if sc.flicker:  # auto exposure: correlated frame-to-frame gain, and one step
            level = 1.06 if i >= N_PRE + 25 else 1.0
            gain = level + (gain - level) * 0.6 + rng.normal(0, sc.flicker)
        row = dict(frame=i, phase="pre" if t < 0 else "growth" if t < N_GROW else "post")
        if 0 <= t < N_GROW:
            ol = Outline(sc, t, rough, tip, ndir)
            area, perim, r_eff = ol.truth()
            row.update(area_px2=area, perimeter_px=perim, r_eff_px=r_eff, ar=ol.ar,
                       cx_px=ol.cx, cy_px=ol.cy)  # fmt: skip
            last = ol
            if not render:
                rows.append(row)
                continue
            speed = (size_px(sc, t + 0.5) - size_px(sc, t - 0.5)) * 0.25  # px per exposure
            n_sub = max(1, int(math.ceil(speed / 0.4))) if sc.motion else 1
            subs = [t] if n_sub == 1 else list(t + 0.25 * (np.arange(n_sub) + 0.5) / n_sub - 0.125)
            if sc.rolling_shutter:
                # rows read out top to bottom over rolling_shutter frame intervals, centred
                # on the frame time: 12 bands of rows, each rendered at its own time
                T = np.ones((h, w))
                edges = np.linspace(0, h, 13).astype(int)
                for j in range(12):
                    tj = t + sc.rolling_shutter * ((edges[j] + edges[j + 1]) / (2 * h) - 0.5)
                    band = render_bubble(Outline(sc, tj, rough, tip, ndir), sc.lens, h, w)
                    T[edges[j] : edges[j + 1]] = band[edges[j] : edges[j + 1]]
            else:
                T = np.mean([render_bubble(Outline(sc, s, rough, tip, ndir), sc.lens, h, w)
                             for s in subs], axis=0)  # fmt: skip
        elif not render:
            rows.append(row)
            continue
        elif t >= N_GROW:
            T = remnant_field(sc, rng, np.array([last.cx, last.cy]), last.r_max(), t - N_GROW)
        else:
            T = np.ones((h, w))
        particles.step()
        lin = illum * T * needle * particles.field()
        lin = cv2.filter2D(lin, -1, kernel, borderType=cv2.BORDER_REFLECT)
        g = gain * (1 + sc.flash_gain) if sc.flash_gain and t in (10, 30) else gain
        if colour:
            img = np.stack([expose(lin * c, sc, rng, g) for c in TINT], axis=-1)
        else:
            img = expose(lin, sc, rng, g)
        proc.stdin.write(np.ascontiguousarray(img).tobytes())
        rows.append(row)
    if proc is not None:
        proc.stdin.close()
        if proc.wait() != 0:
            raise RuntimeError(f"ffmpeg failed for {path}")
    return path, pd.DataFrame(rows)


LASER = dict(width=512, height=128, um_per_px=2.76, fps=270000.0, n_frames=98)


def laser_radius(i: int, n: int, rmax: float) -> float:
    """First cycle to rmax (Rayleigh-like), collapse, rebound to 0.45 rmax."""
    t1 = int(0.62 * n)
    if i < 2:
        return 0.0
    if i < t1:
        s = (i - 1) / (t1 - 1)
        return rmax * max(1 - (2 * s - 1) ** 2, 0) ** 0.42
    if i < t1 + 3:
        return 0.0
    s = (i - t1 - 2) / (n - t1 - 2)
    return 0.45 * rmax * max(1 - (2 * s - 1) ** 2, 0) ** 0.42


def make_laser(seed: int, folder: Path) -> tuple[Path, pd.DataFrame]:
    sc = Scene(family="laser", seed=seed, width=512, height=128, um_per_px=2.76, lens="laser",
               codec="gray264", crf=23, psf_px=1.5, n_particles=0, gradient=0.15,
               rough_rms=0.003, gamma=1.0, full_well=3000.0)  # fmt: skip
    rng = np.random.default_rng(seed)
    h, w, n = sc.height, sc.width, LASER["n_frames"]
    rmax = h * rng.uniform(1.3, 1.9)
    centre = np.array([w * rng.uniform(0.42, 0.58), h * rng.uniform(0.35, 0.65)])
    illum = illumination(sc, rng)
    kernel = pillbox(sc.psf_px)
    rough = roughness(np.random.default_rng(seed + 3), sc.rough_rms)
    phases = rng.uniform(-np.pi, np.pi, 9)
    mk = cv2.GaussianBlur(rng.normal(size=(h // 4 + 2, w // 4 + 2)), (0, 0), 1.0)

    def mott(x, y):
        return mk[(np.clip(y, 0, h - 1) // 4).astype(int), (np.clip(x, 0, w - 1) // 4).astype(int)]

    path = folder / f"laser_{seed}.mp4"
    proc = ffmpeg_writer(path, sc, False, fps=30.0)
    rows = []
    for i in range(n):
        r = laser_radius(i, n, rmax)
        row = dict(
            frame=i,
            r_circle_px=r,
            phase="growth" if r > 0 else "none",
            cycle=1 if i < int(0.62 * n) else 2,
        )
        if r > 0:
            sc_r = replace(sc, r0_px=r, r1_px=r, ar_kind="plateau", ar_start=1.0, ar_min=1.0)
            ol = Outline(sc_r, 0.0, rough, centre, np.array([1.0, 0.0]))
            ol.cx, ol.cy = float(centre[0]), float(centre[1])
            th = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
            xs, ys = ol.cx + r * np.cos(th), ol.cy + r * np.sin(th)
            vis = (xs >= -0.5) & (xs <= w - 0.5) & (ys >= -0.5) & (ys <= h - 0.5)
            row.update(visible_fraction=float(vis.mean()), cx_px=ol.cx, cy_px=ol.cy)
            T = render_bubble(ol, "laser", h, w, texture=(mott, phases))
        else:
            row.update(visible_fraction=np.nan)
            T = np.ones((h, w))
        lin = cv2.filter2D(illum * T, -1, kernel, borderType=cv2.BORDER_REFLECT)
        proc.stdin.write(expose(lin, sc, rng, 1.0).tobytes())
        rows.append(row)
    proc.stdin.close()
    if proc.wait() != 0:
        raise RuntimeError(f"ffmpeg failed for {path}")
    return path, pd.DataFrame(rows)


# --------------------------------------------------------------------------- pipeline
def load_config(path: Path | None = None) -> dict:
    return yaml.safe_load((path or ROOT / "config" / "config.yaml").read_text())


def run_stage(path: Path, fps: float, um: float, work: Path, cfg: dict):
    """The workflow's movie stage and kinetics on one movie; (frames, meta, kinetics, cpu_s)."""
    from cavrheo.kinetics import sample_kinetics
    from cavrheo.segment import segment_sample

    stem = path.stem
    t0 = time.process_time()
    meta = segment_sample(str(path), fps=fps, um_per_px=um, options=cfg["segment"],
                          overrides={}, frames_csv=work / f"{stem}.csv",
                          outlines_npz=work / f"{stem}.npz", qc_dir=work / f"{stem}_qc")  # fmt: skip
    cpu = time.process_time() - t0
    frames = pd.read_csv(work / f"{stem}.csv")
    kin = {"status": "failed", "reason": meta["reason"]}
    if meta["status"] != "failed":
        kin = sample_kinetics(frames.copy(), meta, cfg["kinetics"])
    return frames, meta, kin, cpu


def turn_truth(sc: Scene) -> tuple[str, float]:
    """(kind, AR-minimum time in frames after the onset frame)."""
    if sc.ar_kind == "plateau":
        return "plateau", math.nan
    return "minimum", sc.t_min_frames


def score_scene(sc: Scene, truth: pd.DataFrame, frames: pd.DataFrame, meta, kin, cpu):
    px = sc.um_per_px / 1000.0
    f = frames.set_index("frame")
    g = truth[truth.phase == "growth"].set_index("frame")
    r_meas = f["r_eff_mm"].reindex(g.index) / px
    ar_meas = f["ar"].reindex(g.index)
    measured = r_meas.notna()
    err = (r_meas / g["r_eff_px"] - 1).abs() * 100
    ar_err = (ar_meas - g["ar"]).abs()
    post = truth[truth.phase == "post"].frame
    det_post = f["detected"].reindex(post).fillna(0)
    kind, tmin = turn_truth(sc)
    t_turn = np.nan
    kind_got = kin.get("ar_turn_kind", "")
    if kin.get("t_ar_turn_ms") is not None and np.isfinite(kin.get("t_ar_turn_ms") or np.nan):
        t_turn = (kin["growth_t0_movie_s"] + kin["t_ar_turn_ms"] / 1000.0) * FPS - N_PRE
    per_frame = pd.DataFrame({
        "scene": sc.name, "family": sc.family, "size": f"{sc.width}x{sc.height}",
        "frame": g.index, "r_eff_true_px": g["r_eff_px"].to_numpy(),
        "r_eff_px": r_meas.to_numpy(), "r_eff_err_pct": err.to_numpy(),
        "ar_true": g["ar"].to_numpy(), "ar": ar_meas.to_numpy(), "ar_err": ar_err.to_numpy(),
        "quality": f["quality"].reindex(g.index).to_numpy(),
        "measures": f["measures"].reindex(g.index).to_numpy(),
        "fit_residual_px": f["fit_residual_px"].reindex(g.index).to_numpy(),
        "edge_noise_px": f["edge_noise_px"].reindex(g.index).to_numpy(),
        "r_eff_sd_pct": (100 * f["r_eff_sd_mm"] / f["r_eff_mm"]).reindex(g.index).to_numpy(),
    })  # fmt: skip
    row = {
        "scene": sc.name, "family": sc.family, "size": f"{sc.width}x{sc.height}",
        "codec": sc.codec, "crf": sc.crf, "lens": sc.lens, "ar_kind": sc.ar_kind,
        "rough_rms": sc.rough_rms, "psf_px": sc.psf_px, "motion": sc.motion,
        "flicker": sc.flicker, "needle_side": sc.needle_side,
        "n_growth": int(len(g)), "recall": float(measured.mean()),
        "r_eff_median_pct": float(err[measured].median()) if measured.any() else np.nan,
        "r_eff_p95_pct": float(err[measured].quantile(0.95)) if measured.any() else np.nan,
        "ar_recall": float(ar_meas.notna().mean()),
        "ar_median": float(ar_err.dropna().median()) if ar_err.notna().any() else np.nan,
        "fp_post": float((det_post > 0).mean()),
        "onset_err_frames": (meta.get("onset_frame") - N_PRE)
        if meta.get("onset_frame") is not None else np.nan,
        "collapse_err_frames": (meta.get("collapse_frame") - (N_PRE + N_GROW))
        if meta.get("collapse_frame") is not None else np.nan,
        "segment_status": meta["status"], "segment_reason": meta.get("reason", ""),
        "kinetics_status": kin.get("status"), "kinetics_reason": kin.get("reason", ""),
        "n_fit_frames": kin.get("n_fit_frames", 0),
        "turn_kind_true": kind, "turn_kind": kind_got,
        "t_min_true_frames": tmin, "t_turn_frames": t_turn,
        "turn_err_frames": (t_turn - tmin) if kind == "minimum" else np.nan,
        "cpu_s": cpu, "cpu_ms_per_frame": 1000 * cpu / max(len(frames), 1),
    }  # fmt: skip
    row["flagged_too_few"] = "too few" in str(row["kinetics_reason"]) or "no growth" in str(
        row["kinetics_reason"]
    )
    return row, per_frame


def score_laser(seed: int, truth: pd.DataFrame, frames: pd.DataFrame, meta) -> pd.DataFrame:
    px = LASER["um_per_px"] / 1000.0
    f = frames.set_index("frame")
    t = truth.set_index("frame")
    out = pd.DataFrame({
        "seed": seed, "frame": t.index, "cycle": t["cycle"], "r_true_px": t["r_circle_px"],
        "visible_fraction_true": t["visible_fraction"],
        "r_eff_px": (f["r_eff_mm"] / px).reindex(t.index),
        "quality": f["quality"].reindex(t.index),
        "measures": f["measures"].reindex(t.index),
        "visible_fraction": f["visible_fraction"].reindex(t.index),
    })  # fmt: skip
    out["err_pct"] = (out.r_eff_px / out.r_true_px - 1).abs() * 100
    return out


# --------------------------------------------------------------------------- workflow
def pressure_log(path: Path, n_frames: int, onset_frame: int, rng) -> None:
    """Arduino-style log (tab-separated, CRLF, a boot banner and one half-written line):
    4 s at zero, a linear rise to 0.96 Pc over 15 s, a slower rise to Pc while the bubble
    grows (the movie's growth frames at 240 fps), then the collapse (tau 20 ms). ADC
    counts of an ASDX 0-30 psi gauge sensor (10-90 % of the supply), ~100 Hz, noise 0.6."""
    pc_kpa, t0_s = 32.0, 4.0
    t_on = t0_s + 15.0
    t_col = t_on + (N_GROW / FPS)
    lines = ["\x00\xffboot", "ASDX logger v1.2 ready", "millis\tadc"]
    for k in range(int((t_col + 3.0) * 100)):
        t = k / 100.0 + rng.uniform(0, 0.002)
        if t < t0_s:
            kpa = 0.0
        elif t < t_on:
            kpa = 0.96 * pc_kpa * (t - t0_s) / (t_on - t0_s)
        elif t < t_col:
            kpa = pc_kpa * (0.96 + 0.04 * (t - t_on) / (t_col - t_on))
        else:
            kpa = pc_kpa * math.exp(-(t - t_col) / 0.02)
        counts = 1024 * (0.1 + 0.8 * kpa / 206.843) + rng.normal(0, 0.6)
        lines.append(f"{int(t * 1000)}\t{int(np.clip(counts, 0, 1023))}")
        if k == 777:
            lines.append(f"{int(t * 1000) + 3}\t")
    path.write_text("\r\n".join(lines) + "\r\n", encoding="latin-1")


def run_workflow(items: list, work: Path) -> pd.DataFrame:
    data = work / "lab"
    (data / "movies").mkdir(parents=True, exist_ok=True)
    (data / "logs").mkdir(exist_ok=True)
    rows = ["sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"]
    rng = np.random.default_rng(5)
    for k, (sc, path, _) in enumerate(items):
        shutil.copy(path, data / "movies" / path.name)
        pressure_log(data / "logs" / f"{sc.name}.txt", N_PRE + N_GROW + N_POST, N_PRE, rng)
        gel = "VE" if sc.rough_rms > 0 else "E"
        rows.append(
            f"{sc.name}\t{gel}\tb{k}\t{500 * (k + 1)}\tmovies/{path.name}"
            f"\tlogs/{sc.name}.txt\t240\t{sc.um_per_px:g}"
        )
    (data / "samples.tsv").write_text("\n".join(rows) + "\n")
    run = work / "run"
    table = run_lab_folder(data, run)
    truth = pd.DataFrame([{"sample": sc.name, "turn_kind_true": turn_truth(sc)[0],
                           "t_min_true_ms": 1000 * turn_truth(sc)[1] / FPS}
                          for sc, _, _ in items])  # fmt: skip
    table = table.merge(truth, on="sample", how="left")
    frames_ok = []
    for sc, _, tr in items:
        fr = pd.read_csv(run / "results" / "frames" / f"{sc.name}.csv")
        g = tr[tr.phase == "growth"].frame
        frames_ok.append(float(fr.set_index("frame")["r_eff_mm"].reindex(g).notna().mean()))
    table["recall"] = frames_ok
    return table


# --------------------------------------------------------------------------- summary + chart
def summarise(samples: pd.DataFrame, frames: pd.DataFrame, laser: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (fam, size), s in samples.groupby(["family", "size"], sort=False):
        fr = frames[(frames.family == fam) & (frames["size"] == size)]
        ok = fr.r_eff_px.notna()
        te = s.turn_err_frames.dropna().abs()
        row = {
            "family": fam, "size": size, "n_movies": len(s), "n_growth": int(len(fr)),
            "recall": float(ok.mean()),
            "r_eff_median_pct": float(fr.r_eff_err_pct[ok].median()),
            "r_eff_p95_pct": float(fr.r_eff_err_pct[ok].quantile(0.95)),
            "ar_median": float(fr.ar_err.dropna().median()) if fr.ar_err.notna().any() else np.nan,
            "ar_recall": float(fr.ar.notna().mean()),
            "fp_post": float(s.fp_post.mean()),
            "flagged_too_few": int(s.flagged_too_few.sum()),
            "turn_max_err_frames": float(te.max()) if te.size else np.nan,
            "turn_kind_right": int((s.turn_kind == s.turn_kind_true).sum()),
            "onset_exact": int((s.onset_err_frames == 0).sum()),
            "collapse_exact": int((s.collapse_err_frames == 0).sum()),
            "cpu_ms_per_frame": float(s.cpu_ms_per_frame.median()),
        }  # fmt: skip
        big = size != "640x360"
        row["pass_recall"] = row["recall"] >= GOALS["recall"]
        row["pass_r_eff"] = (
            (row["r_eff_median_pct"] <= GOALS["r_eff_median_pct"])
            and (row["r_eff_p95_pct"] <= GOALS["r_eff_p95_pct"])
            if not big
            else True
        )
        row["pass_ar"] = not (row["ar_median"] > GOALS["ar_median"])
        row["pass_fp"] = row["fp_post"] <= GOALS["fp_post"]
        row["pass_flag"] = row["flagged_too_few"] == 0
        row["pass_turn"] = not (row["turn_max_err_frames"] > GOALS["turn_frames"])
        out.append(row)
    if len(laser):
        vis = laser[laser.visible_fraction_true >= 0.3]
        m = vis.r_eff_px.notna()
        out.append({
            "family": "laser", "size": "512x128", "n_movies": laser.seed.nunique(),
            "n_growth": int(len(vis)), "recall": float(m.mean()),
            "r_eff_median_pct": float(vis.err_pct[m].median()) if m.any() else np.nan,
            "r_eff_p95_pct": float(vis.err_pct[m].quantile(0.95)) if m.any() else np.nan,
            "within3": float((vis.err_pct[m] <= 3).mean()) if m.any() else np.nan,
            "recall_cycle1": float(vis[vis.cycle == 1].r_eff_px.notna().mean()),
            "recall_cycle2": float(vis[vis.cycle == 2].r_eff_px.notna().mean()),
            "pass_recall": float(m.mean()) >= GOALS["laser_measured"],
            "pass_r_eff": bool(m.any() and (vis.err_pct[m] <= 3).all()),
        })  # fmt: skip
    return pd.DataFrame(out)


def chart(fam: pd.DataFrame, path: Path, title: str, before: pd.DataFrame | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{a}\n{b}" for a, b in zip(fam.family, fam["size"], strict=True)]
    x = np.arange(len(fam))
    panels = [
        ("recall", "recall of growth frames", [GOALS["recall"], GOALS["laser_measured"]], "pass_recall"),
        ("r_eff_median_pct", "R_eff median |error| %", [GOALS["r_eff_median_pct"]], "pass_r_eff"),
        ("r_eff_p95_pct", "R_eff p95 |error| %", [GOALS["r_eff_p95_pct"], 3.0], "pass_r_eff"),
        ("ar_median", "AR median |error|", [GOALS["ar_median"]], "pass_ar"),
        ("fp_post", "false positives after collapse", [GOALS["fp_post"]], "pass_fp"),
        ("turn_max_err_frames", "AR-minimum time, max |error| (frames)", [GOALS["turn_frames"]],
         "pass_turn"),
    ]  # fmt: skip
    fig, axes = plt.subplots(len(panels), 1, figsize=(max(8, 0.9 * len(fam)), 2.3 * len(panels)),
                             sharex=True)  # fmt: skip
    for ax, (col, lab, goals, ok) in zip(axes, panels, strict=True):
        vals = fam[col].to_numpy(dtype=float) if col in fam else np.full(len(fam), np.nan)
        good = (
            fam[ok].fillna(True).astype(bool).to_numpy() if ok in fam else np.ones(len(fam), bool)
        )
        ax.bar(x, np.nan_to_num(vals), color=np.where(good, "tab:blue", "tab:red"))
        for gl in goals:
            ax.axhline(gl, color="k", ls="--", lw=0.8)
        for xi, v, gd in zip(x, vals, good, strict=True):
            if not gd:
                ax.text(
                    xi,
                    np.nan_to_num(v),
                    "breaks",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                    color="tab:red",
                )
        if before is not None and col in before:
            old = fam[["family", "size"]].merge(before, on=["family", "size"], how="left")[col]
            ax.plot(x, old.to_numpy(dtype=float), "kx", ms=7, label="before (b1c07a3)")
        ax.set_ylabel(lab, fontsize=8)
        ax.set_ylim(bottom=0)
        if col.startswith("r_eff") or col == "turn_max_err_frames":
            ax.set_yscale("symlog", linthresh=0.1)
        if col == "recall":
            ax.set_ylim(0, 1.05)
    axes[0].set_title(title, fontsize=9)
    if before is not None:
        axes[0].legend(fontsize=7, loc="lower left")
    axes[-1].set_xticks(x, labels, fontsize=7, rotation=45, ha="right")
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=2, help="movies per family at 640x360")
    ap.add_argument("--no-1080", action="store_true", help="skip the 1920x1080 movies")
    ap.add_argument("--laser", type=int, default=2, help="laser-style clipped strips")
    ap.add_argument("--families", default="", help="comma-separated subset")
    ap.add_argument("--workflow", type=int, default=0, help="also run N scenes via the CLI")
    ap.add_argument("--tag", default="", help="suffix of the output files (e.g. _before)")
    ap.add_argument("--keep", default="", help="folder to keep the movies in")
    ap.add_argument("--reuse", action="store_true", help="reuse the movies kept in --keep")
    ap.add_argument("--config", default="", help="config file (default config/config.yaml)")
    ap.add_argument("--gamma", type=float, default=0.0, help="override every scene's gamma")
    ap.add_argument("--no-sharpen", action="store_true", help="no phone sharpening")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    cfg = load_config(Path(args.config) if args.config else None)
    scenes = family_scenes(args.reps, not args.no_1080)
    if args.families:
        keep = set(args.families.split(","))
        scenes = [s for s in scenes if s.family in keep]
    if args.gamma:
        scenes = [replace(s, gamma=args.gamma) for s in scenes]
    if args.no_sharpen:
        scenes = [replace(s, sharpen=0.0) for s in scenes]
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="redteam_"))
    tmp.mkdir(parents=True, exist_ok=True)
    samples, frames, laser, items = [], [], [], []
    for sc in scenes:
        t0 = time.time()
        ext = ".mov" if sc.codec == "hevc_mov" else ".mp4"
        reuse = args.reuse and (tmp / f"{sc.name}{ext}").exists()
        path, truth = make_movie(sc, tmp, render=not reuse)
        t_render = time.time() - t0
        fr, meta, kin, cpu = run_stage(path, FPS, sc.um_per_px, tmp, cfg)
        row, pf = score_scene(sc, truth, fr, meta, kin, cpu)
        samples.append(row)
        frames.append(pf)
        items.append((sc, path, truth))
        print(f"{sc.name:28s} render {t_render:5.1f}s  recall {row['recall']:.3f} "
              f"R_eff med {row['r_eff_median_pct']:.3f}% p95 {row['r_eff_p95_pct']:.3f}% "
              f"AR {row['ar_median']:.4f} FP {row['fp_post']:.2f} on/col "
              f"{row['onset_err_frames']}/{row['collapse_err_frames']} kin {row['kinetics_status']}"
              f" turn {row['turn_kind']}/{row['turn_kind_true']} {row['turn_err_frames']:.2f} "
              f"{row['kinetics_reason'][:60]}", flush=True)  # fmt: skip
    for k in range(args.laser):
        path, truth = make_laser(1000 + k, tmp)
        fr, meta, _, _ = (*run_stage(path, LASER["fps"], LASER["um_per_px"], tmp, cfg)[:2], 0, 0)
        lz = score_laser(1000 + k, truth, fr, meta)
        laser.append(lz)
        vis = lz[lz.visible_fraction_true >= 0.3]
        m = vis.r_eff_px.notna()
        print(
            f"laser_{1000 + k}: >=30 % visible {len(vis)} frames, measured {m.mean():.3f}, "
            f"median {vis.err_pct[m].median():.2f}% max {vis.err_pct[m].max():.2f}%",
            flush=True,
        )
    s_df, f_df = pd.DataFrame(samples), pd.concat(frames) if frames else pd.DataFrame()
    l_df = pd.concat(laser) if laser else pd.DataFrame(columns=["seed", "visible_fraction_true"])
    tag = args.tag
    s_df.to_csv(OUT / f"redteam_samples{tag}.csv", index=False)
    f_df.to_csv(OUT / f"redteam_frames{tag}.csv", index=False)
    l_df.to_csv(OUT / f"redteam_laser{tag}.csv", index=False)
    fam = summarise(s_df, f_df, l_df)
    fam.to_csv(OUT / f"redteam_families{tag}.csv", index=False)
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(fam.drop(columns=[c for c in fam if c.startswith("pass_")]).round(4).to_string())
    before = OUT / "redteam_families_before.csv"
    chart(fam, OUT / f"redteam{tag}.png", "independent scenes (redteam); red = breaks a goal",
          pd.read_csv(before) if before.exists() and tag != "_before" else None)  # fmt: skip
    if args.workflow:
        wf = run_workflow(items[: args.workflow], tmp / "workflow")
        wf.to_csv(OUT / f"redteam_workflow{tag}.csv", index=False)
        cols = ["sample", "status", "reason", "ar_turn_kind", "turn_kind_true", "t_ar_turn_ms",
                "t_min_true_ms", "r0_mm", "fit_r2", "recall"]  # fmt: skip
        with pd.option_context("display.width", 250, "display.max_colwidth", 70):
            print(wf[[c for c in cols if c in wf]].to_string())
    if not args.keep:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
