"""Independent scenes III (redteam3): a third outside check of the movie stage (issue 9).

Run by hand::

    python benchmarks/bench_vision_redteam3.py --keep /tmp/redteam3/m          # all families
    python benchmarks/bench_vision_redteam3.py --keep /tmp/redteam3/m --reuse --tag _x
    python benchmarks/bench_vision_redteam3.py --families lens_spot,lowbit --reps 1 --no-big
    python benchmarks/bench_vision_redteam3.py --keep DIR --reuse --workflow 3   # + the CLI

Written from scratch: nothing is shared with ``cavrheo.synth``, ``bench_vision_redteam.py``,
``bench_vision_redteam2.py`` or the other benchmarks. The families are what a lab's phone
movie of needle cavitation, filmed from above through the gel at 240 fps, shows and no
other generator makes: a thick-lens bubble (a small saturated central spot in a wide dark
annulus), hard vignetting with a steep illumination gradient, a dish-wall / meniscus
reflection band crossing the field, a needle entering from a corner with an out-of-focus
tip, a bubble growing off the needle axis and drifting away, auto-exposure pumping
during the growth, the phone's temporal denoise (ghosting) with strong unsharp masking
(halos), a low bitrate (2.5 Mb/s at 640x360: blocking and ringing), a dyed gel whose
contrast is mostly in the chroma, a wrinkled (folded, non-convex) outline, an elliptic
bubble (AR 1.3-2) whose axis turns during the growth, a 720p QuickTime .mov with the 600
time base and jittered (variable) timestamps, a 1080p HLG (BT.2100) 10-bit HEVC, and a
1080p BT.709-tagged phone H.264 at 20 Mb/s with denoise and sharpening.

Imaging chain: geometry in units of a 640-wide frame times k (1, 2 at 720p, 3 at 1080p).

- scene (linear light): gel transmission 1 with a faint static texture; the bubble's
  transmission is a function of u = rho / r(theta) (dark annulus, bright centre or a small
  saturating spot), rendered on a 4 x 4 (3 x 3 at k > 1) sub-pixel grid over its bounding
  box; an opaque needle bar (soft sides whose blur grows toward the tip where asked);
  illumination: vignette (1 + (rho / rv)^2)^-2 times a linear gradient; a meniscus band
  (bright line beside a dark shadow along a large circle); a post-collapse damage ring;
- optics: a Gaussian PSF (sigma 0.9-1.2 px at 640, x k);
- sensor: Poisson (full well 700-1500 e-: high gain) + Gaussian read noise (4 e-), a gain
  (the AE loop: the gain follows the frame's mean with a 3-frame lag), then the transfer
  curve (sRGB, BT.709 or HLG), 8 bit (10 bit for HEVC Main10);
- phone processing (where asked): motion-adaptive temporal recursion (denoise), unsharp
  mask (amount 1.0-1.4, sigma 1.6 px x k);
- encoding (imageio-ffmpeg's ffmpeg): libx264 CRF 12-15, libx264 at 0.6-2.5 / 20 Mb/s,
  libx265 Main10 HLG tagged bt2020 / arib-std-b67, a .mov at time base 1/600 with PTS
  jittered by +-0.3 frame (``-fps_mode passthrough``); the dyed gel is RGB converted to
  yuv420p BT.709 limited range by ffmpeg's scaler.

Truth per frame: A and P of the exact 4096-vertex polygon of the outline at the frame's
time, R_eff = 2A/P (px of the decoded frame), the base ellipse's AR; the AR-minimum time
in frames after the first growth frame (the minimum is exact by construction:
AR = AR_min + a x^2 exp(-0.2 x) / (1 + 0.12 x^2), x = (t - t_min) / w). The collapse frame is the
first frame without the bubble.

Outputs under ``results/benchmarks/``: ``redteam3_samples{tag}.csv``,
``redteam3_frames{tag}.csv``, ``redteam3_families{tag}.csv``, ``redteam3{tag}.png`` (each
hidden measure by family, goal lines, red = goal broken, x = ``--baseline``),
``redteam3_workflow{tag}.csv``.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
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
FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
TARGETS = {"recall": 0.98, "r_eff_median_pct": 0.3, "r_eff_p95_pct": 1.5, "ar_median": 0.01,
           "fp_post": 0.02, "turn_frames": 1.0}  # fmt: skip
PRE, GROW, POST = 16, 48, 24  # frames before, during and after the growth
FPS = 240.0


@dataclass(frozen=True)
class Scene:
    family: str
    seed: int
    width: int = 640
    height: int = 360
    um_per_px: float = 9.0  # at 640 wide (divided by k)
    codec: str = "x264"  # x264 | x264_rate | x265_hlg | mov_vfr
    crf: int = 17
    rate_kbps: int = 0
    transfer: str = "srgb"  # srgb | bt709 | hlg | linear (--linear)
    r0: float = 7.0  # px at 640 wide
    r1: float = 95.0
    tau: float = 14.0  # frames
    ar_kind: str = "minimum"  # minimum | plateau
    ar_min: float = 1.04
    ar_start: float = 1.12
    t_min: float = 17.3  # frames after the first growth frame (minimum kind)
    angle0_deg: float = 20.0
    turn_deg: float = 0.0  # axis rotation over the growth
    psf: float = 1.0  # sigma px at 640
    full_well: float = 1200.0  # e- at full scale: a 240 fps phone's high gain
    spot: bool = False  # thick lens: small saturating spot, wide dark annulus
    vignette: float = 0.15  # corner fall-off (0: none)
    gradient: float = 0.1
    meniscus: bool = False
    needle_deg: float = 0.0  # direction the needle comes from (0: from the left)
    needle_corner: bool = False
    tip_blur: float = 0.0  # extra sigma (px at 640) at the tip
    drift: float = 0.0  # px a frame (640) after detaching
    off_axis: float = 0.0  # centre offset across the needle, in R
    ae_pump: bool = False
    denoise: float = 0.0  # temporal recursion weight
    usm: float = 0.0  # unsharp-mask amount
    dyed: bool = False
    wrinkle: float = 0.0  # fold depth (fraction of R)
    rough: float = 0.002
    vfr: bool = False
    tip: tuple[float, float] = (0.42, 0.52)  # tip position as fractions of width / height
    extra: dict = field(default_factory=dict)

    @property
    def k(self) -> float:
        return self.width / 640.0

    @property
    def name(self) -> str:
        return f"{self.family}_{self.width}x{self.height}_{self.seed}"

    @property
    def px_um(self) -> float:
        return self.um_per_px / self.k


def scenes(reps: int, big: bool) -> list[Scene]:
    base = {
        "lens_spot": {"spot": True, "psf": 1.1},
        "vignette": {"vignette": 0.65, "gradient": 0.45, "tip": (0.3, 0.4)},
        "meniscus": {"meniscus": True, "psf": 1.0},
        "corner_needle": {"needle_corner": True, "tip_blur": 2.5, "tip": (0.5, 0.55)},
        "drift": {"drift": 0.9, "off_axis": 0.35},
        "ae_pump": {"ae_pump": True, "transfer": "bt709"},
        "denoise_usm": {"denoise": 0.55, "usm": 1.3, "crf": 18},
        "lowbit": {"codec": "x264_rate", "rate_kbps": 2500},
        "dyed_gel": {"dyed": True, "crf": 16},
        "wrinkled": {"wrinkle": 0.05, "rough": 0.006},
        "rotating": {"ar_min": 1.32, "ar_start": 1.9, "turn_deg": 55.0, "t_min": 22.4},
        # harsher variants (appended: the seeds above stay)
        "lowbit_1m": {"codec": "x264_rate", "rate_kbps": 1200},
        "ae_clip": {"ae_pump": True, "transfer": "bt709", "extra": {"gain_max": 1.9}},
        # break points (run with --reps 1): the dyed gel's luma rim, the bitrate
        "dyed_gel_8": {"dyed": True, "crf": 16, "extra": {"luma_rim": 0.08}},
        "dyed_gel_4": {"dyed": True, "crf": 16, "extra": {"luma_rim": 0.04}},
        "lowbit_600k": {"codec": "x264_rate", "rate_kbps": 600},
    }
    out = []
    for i, (fam, kw) in enumerate(base.items()):
        for rep in range(reps):
            rng = np.random.default_rng(3000 + 10 * i + rep)
            kind = "minimum" if (i + rep) % 3 != 2 else "plateau"
            sc = Scene(
                family=fam, seed=3000 + 10 * i + rep, ar_kind=kind,
                r0=float(rng.uniform(6, 9)), r1=float(rng.uniform(80, 105)),
                tau=float(rng.uniform(11, 17)), t_min=float(rng.uniform(14, 24)),
                angle0_deg=float(rng.uniform(0, 180)), psf=float(rng.uniform(0.9, 1.2)),
                full_well=float(rng.uniform(700, 1500)),
                needle_deg=float(rng.choice([0.0, 180.0, 90.0, 270.0])) + float(rng.uniform(-12, 12)),
                crf=int(rng.integers(12, 16)),
            )  # fmt: skip
            out.append(replace(sc, **kw))
    if big:
        out += [
            Scene("vfr_720", 3900, 1280, 720, codec="mov_vfr", crf=14, transfer="bt709",
                  vfr=True, psf=1.0, r1=90.0, tau=13.0, t_min=18.2, needle_deg=8.0),
            Scene("vfr_720", 3901, 1280, 720, codec="mov_vfr", crf=13, transfer="bt709",
                  vfr=True, psf=1.1, r1=100.0, tau=15.0, ar_kind="plateau", needle_deg=185.0),
            Scene("hlg_1080", 3910, 1920, 1080, codec="x265_hlg", crf=14, transfer="hlg",
                  psf=1.0, r1=92.0, tau=14.0, t_min=19.1, needle_deg=175.0),
            Scene("hlg_1080", 3911, 1920, 1080, codec="x265_hlg", crf=15, transfer="hlg",
                  psf=1.1, r1=85.0, tau=12.0, ar_kind="plateau", needle_deg=-5.0,
                  vignette=0.5, gradient=0.3),
            Scene("phone_1080", 3920, 1920, 1080, codec="x264_rate", rate_kbps=20000,
                  transfer="bt709", denoise=0.5, usm=1.1, needle_corner=True, tip_blur=2.0,
                  psf=1.0, r1=95.0, tau=15.0, t_min=16.7, tip=(0.5, 0.5)),
            Scene("phone_1080", 3921, 1920, 1080, codec="x264_rate", rate_kbps=20000,
                  transfer="bt709", denoise=0.5, usm=1.1, psf=1.1, r1=88.0, tau=13.0,
                  t_min=21.0, ar_min=1.3, ar_start=1.8, turn_deg=40.0, needle_deg=95.0),
        ]  # fmt: skip
    return out


# --------------------------------------------------------------------------- geometry
def grow_radius(sc: Scene, t: float) -> float:
    """Equivalent radius (px at 640) at t frames after the first growth frame."""
    return sc.r1 - (sc.r1 - sc.r0) * math.exp(-t / sc.tau)


def aspect_ratio(sc: Scene, t: float) -> float:
    if sc.ar_kind == "plateau":  # monotone approach, no minimum
        return sc.ar_min + (sc.ar_start - sc.ar_min) * math.exp(-t / 9.0)
    x = (t - sc.t_min) / (sc.t_min / 2.2)
    return sc.ar_min + (sc.ar_start - sc.ar_min) * _dip(x) / _dip(-2.2)


def _dip(x: float) -> float:
    """>= 0, zero only at x = 0 (the exact minimum); steep before, slow after."""
    return x * x * math.exp(-0.2 * x) / (1 + 0.12 * x * x)


def folds(seed: int, n_folds: int = 7):
    rng = np.random.default_rng(seed + 77)
    return rng.uniform(0, 2 * np.pi, n_folds), rng.uniform(0.6, 1.4, n_folds)


def rough_terms(seed: int):
    rng = np.random.default_rng(seed + 5)
    modes = np.arange(3, 17)
    amp = modes**-0.8
    amp /= np.sqrt(0.5 * np.sum(amp**2))
    return modes, amp, rng.uniform(0, 2 * np.pi, modes.size)


class Outline:
    """The bubble's outline at one time: centre (px), polar radius r(theta) (px)."""

    def __init__(self, sc: Scene, t: float):
        k = sc.k
        self.sc = sc
        self.R = grow_radius(sc, t) * k
        self.ar = aspect_ratio(sc, t)
        self.phi = math.radians(sc.angle0_deg + sc.turn_deg * t / GROW)
        d = math.radians(sc.needle_deg)
        tx, ty = tip_point(sc)
        along = 0.12 * self.R  # the bubble sits just ahead of the tip (toward +d)
        across = sc.off_axis * self.R
        det = max(0.0, t - 18.0) * sc.drift * k
        self.cx = tx + (along + det) * math.cos(d) - across * math.sin(d)
        self.cy = ty + (along + det) * math.sin(d) + across * math.cos(d)
        self.modes, self.amp, self.ph = rough_terms(sc.seed)
        self.fold_at, self.fold_w = folds(sc.seed)
        self.t = t

    def radius(self, theta: np.ndarray) -> np.ndarray:
        a = self.R * math.sqrt(self.ar)
        b = self.R / math.sqrt(self.ar)
        p = theta - self.phi
        r = a * b / np.sqrt((b * np.cos(p)) ** 2 + (a * np.sin(p)) ** 2)
        sc = self.sc
        if sc.rough:
            m = self.modes[:, None]
            r = r * (1 + sc.rough * np.sum(self.amp[:, None]
                                           * np.cos(m * theta[None] + self.ph[:, None] + 0.01 * self.t), 0))  # fmt: skip
        if sc.wrinkle:  # narrow inward folds: non-convex
            dep = np.zeros_like(theta)
            for c, w in zip(self.fold_at, self.fold_w, strict=True):
                dd = np.angle(np.exp(1j * (theta - c)))
                dep += w * np.exp(-0.5 * (dd / 0.06) ** 2)
            r = r * (1 - sc.wrinkle * dep)
        return r

    def truth(self, n: int = 4096) -> tuple[float, float, float]:
        """A, P of the exact polygon, and the AR of the ellipse fitted to its vertices
        (cv2.fitEllipseDirect): the outline's own AR where it is not an ellipse."""
        th = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = self.radius(th)
        x, y = r * np.cos(th), r * np.sin(th)
        area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        per = float(np.sum(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0]))))
        (_, _), (d1, d2), _ = cv2.fitEllipseDirect(np.column_stack([x, y]).astype(np.float32))
        return area, per, max(d1, d2) / min(d1, d2)


def tip_point(sc: Scene) -> tuple[float, float]:
    return sc.tip[0] * sc.width, sc.tip[1] * sc.height


def needle_direction(sc: Scene) -> float:
    """Angle (rad) of the needle's axis pointing from the tip into the bubble."""
    if sc.needle_corner:  # from the top-left corner toward the tip
        tx, ty = tip_point(sc)
        return math.atan2(ty, tx)
    return math.radians(sc.needle_deg)


# --------------------------------------------------------------------------- render
def lens(u: np.ndarray, sc: Scene) -> np.ndarray:
    """Transmission of the bubble (gel = 1) at u = rho / r(theta)."""
    if sc.spot:  # thick lens: a small focus spot brighter than the gel, the rest dark
        inner = 0.08 + 1.55 * np.exp(-0.5 * (u / 0.11) ** 2)
        return np.where(u < 1, inner, 1.0)
    centre = 0.72 / (1 + np.exp((u - 0.55) / 0.04))
    return np.where(u < 1, 0.13 + centre, 1.0)


def render_bubble(img: np.ndarray, ol: Outline, sc: Scene, fn=lens) -> None:
    h, w = img.shape
    rmax = ol.R * math.sqrt(max(ol.ar, 1.0)) * 1.1 + 3
    x0, x1 = max(int(ol.cx - rmax), 0), min(int(ol.cx + rmax) + 2, w)
    y0, y1 = max(int(ol.cy - rmax), 0), min(int(ol.cy + rmax) + 2, h)
    if x1 <= x0 or y1 <= y0:
        return
    ss = 4 if sc.k == 1 else 2
    xs = x0 + (np.arange((x1 - x0) * ss) + 0.5) / ss - 0.5
    ys = y0 + (np.arange((y1 - y0) * ss) + 0.5) / ss - 0.5
    gx, gy = np.meshgrid(xs - ol.cx, ys - ol.cy)
    rho = np.hypot(gx, gy)
    th = np.arctan2(gy, gx)
    grid = np.linspace(-np.pi, np.pi, 8193)  # r(theta) tabulated: 8192 angles, periodic
    r_th = np.interp(th, grid, ol.radius(grid))
    tr = fn(rho / r_th, sc)
    tr = tr.reshape(y1 - y0, ss, x1 - x0, ss).mean(axis=(1, 3))
    img[y0:y1, x0:x1] *= tr


def needle_layer(sc: Scene) -> np.ndarray:
    """Needle transmission (0.04 in the bar) with soft sides; the tip may be defocused."""
    h, w = sc.height, sc.width
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    tx, ty = tip_point(sc)
    d = needle_direction(sc)
    # s: distance from the tip back along the needle (>0 on the needle), q: across
    s = -((xx - tx) * math.cos(d) + (yy - ty) * math.sin(d))
    q = -(xx - tx) * math.sin(d) + (yy - ty) * math.cos(d)
    half = 6.0 * sc.k
    sig = 0.35 * sc.k + sc.tip_blur * sc.k * np.exp(-np.clip(s, 0, None) / (40 * sc.k))
    from scipy.special import erf as verf

    cover = 0.5 * (1 + verf((half - np.abs(q)) / (math.sqrt(2) * sig)))
    cover *= 0.5 * (1 + verf(s / (math.sqrt(2) * sig)))
    return 1 - 0.96 * cover


def illumination(sc: Scene) -> np.ndarray:
    h, w = sc.height, sc.width
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    cx, cy = 0.55 * w, 0.45 * h
    rho = np.hypot(xx - cx, yy - cy) / math.hypot(w / 2, h / 2)
    light = np.ones((h, w))
    if sc.vignette:
        rv = math.sqrt(1 / (math.sqrt(1 - sc.vignette) ** -1 - 1 + 1e-9))  # corner = 1 - vignette
        light *= (1 + (rho / rv) ** 2) ** -2
    light *= 1 + sc.gradient * ((xx / w - 0.5) * 0.8 + (yy / h - 0.5) * 0.6)
    if sc.meniscus:  # a dish-wall reflection: bright line beside its shadow, a big arc
        # a big arc that passes 0.6 of the final radius from the tip: the growing rim
        # crosses it
        k = sc.k
        tx, ty = tip_point(sc)
        ox, oy = -0.9 * w, 1.6 * h
        rr = math.hypot(tx - ox, ty - oy) - 0.6 * sc.r1 * k
        dist = np.hypot(xx - ox, yy - oy) - rr
        light *= 1 + 0.55 * np.exp(-0.5 * (dist / (2.2 * k)) ** 2) \
            - 0.35 * np.exp(-0.5 * ((dist - 9 * k) / (5 * k)) ** 2)  # fmt: skip
    return light


def gel_texture(sc: Scene) -> np.ndarray:
    rng = np.random.default_rng(sc.seed + 1)
    n = rng.normal(size=(sc.height, sc.width))
    n = cv2.GaussianBlur(n, (0, 0), 3 * sc.k)
    return 1 + 0.02 * n / (n.std() + 1e-12)


def damage_ring(img: np.ndarray, sc: Scene, ol: Outline, fade: float) -> None:
    """After the collapse: a faint broken damage ring where the rim was, fading out."""
    h, w = img.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    rho = np.hypot(xx - ol.cx, yy - ol.cy)
    th = np.arctan2(yy - ol.cy, xx - ol.cx)
    ring = np.exp(-0.5 * ((rho - 0.55 * ol.R) / (1.2 * sc.k)) ** 2) * (np.sin(3 * th + 1) > -0.3)
    img *= 1 - 0.18 * fade * ring


def transfer(v: np.ndarray, kind: str) -> np.ndarray:
    v = np.clip(v, 0, 1)
    if kind == "linear":
        return v
    if kind == "srgb":
        return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)
    if kind == "bt709":
        return np.where(v < 0.018, 4.5 * v, 1.099 * v**0.45 - 0.099)
    a, b, c = 0.17883277, 0.28466892, 0.55991073  # HLG (BT.2100)
    return np.where(v <= 1 / 12, np.sqrt(3 * v), a * np.log(np.maximum(12 * v - b, 1e-9)) + c)


def dye_rgb(lin: np.ndarray, bubble_mask: np.ndarray) -> np.ndarray:
    """Dyed gel: blue-green gel, the bubble (no dye in its path) reddish at equal luma."""
    gel = np.array([0.30, 0.62, 0.95])
    air = np.array([0.86, 0.50, 0.42])  # BT.709 luma of both ~ 0.575
    col = gel[None, None] * (1 - bubble_mask[..., None]) + air[None, None] * bubble_mask[..., None]
    return lin[..., None] * col / 0.575


class Encoder:
    def __init__(self, path: Path, sc: Scene, color: bool):
        self.sc = sc
        deep = sc.codec == "x265_hlg"
        pix_in = "rgb24" if color else ("gray16le" if deep else "gray")
        cmd = [FFMPEG, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", pix_in,
               "-s", f"{sc.width}x{sc.height}", "-r", f"{FPS:g}", "-i", "-"]  # fmt: skip
        # phones tag BT.709 whatever curve they applied (sRGB here); --linear tags linear
        trc = "linear" if sc.transfer == "linear" else "bt709"
        tags = ["-color_primaries", "bt709", "-color_trc", trc, "-colorspace", "bt709",
                "-color_range", "tv"]  # fmt: skip
        if sc.codec == "x264":
            cmd += ["-c:v", "libx264", "-preset", "fast", "-crf", str(sc.crf), "-pix_fmt",
                    "yuv420p", *tags]  # fmt: skip
            cmd += ["-vf", "scale=out_color_matrix=bt709:out_range=tv"] if color else []
        elif sc.codec == "x264_rate":
            r = sc.rate_kbps
            cmd += ["-c:v", "libx264", "-preset", "fast", "-b:v", f"{r}k", "-maxrate", f"{r}k",
                    "-bufsize", f"{r // 2}k", "-pix_fmt", "yuv420p", *tags]  # fmt: skip
        elif sc.codec == "x265_hlg":
            cmd += ["-c:v", "libx265", "-preset", "fast", "-crf", str(sc.crf), "-pix_fmt",
                    "yuv420p10le", "-tag:v", "hvc1", "-x265-params", "log-level=error",
                    "-color_primaries", "bt2020", "-color_trc", "arib-std-b67",
                    "-colorspace", "bt2020nc", "-color_range", "tv"]  # fmt: skip
        elif sc.codec == "mov_vfr":
            cmd += ["-vf", "setpts='(N+0.3*sin(1.7*N))/(240*TB)'", "-fps_mode", "passthrough",
                    "-c:v", "libx264", "-preset", "fast", "-crf", str(sc.crf), "-pix_fmt",
                    "yuv420p", "-video_track_timescale", "600", *tags]  # fmt: skip
        cmd.append(str(path))
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)

    def write(self, frame: np.ndarray) -> None:
        self.proc.stdin.write(np.ascontiguousarray(frame).tobytes())

    def close(self) -> None:
        self.proc.stdin.close()
        if self.proc.wait() != 0:
            raise RuntimeError(f"ffmpeg failed for {self.sc.name}")


def movie_path(sc: Scene, folder: Path) -> Path:
    return folder / f"{sc.name}{'.mov' if sc.codec in ('mov_vfr', 'x265_hlg') else '.mp4'}"


def make_movie(sc: Scene, folder: Path, reuse: bool) -> tuple[Path, pd.DataFrame]:
    folder.mkdir(parents=True, exist_ok=True)
    path = movie_path(sc, folder)
    rows = []
    for i in range(PRE + GROW + POST):
        t = i - PRE + 1.0  # growth time (frames) shown by frame i; the first shows t = 1
        phase = "pre" if i < PRE else ("growth" if i < PRE + GROW else "post")
        row = {"frame": i, "phase": phase}
        if phase == "growth":
            ol = Outline(sc, t)
            a, p, ar_fit = ol.truth()
            row.update(area_px=a, perim_px=p, r_eff_px=2 * a / p, ar=ol.ar, ar_fit=ar_fit)
        rows.append(row)
    truth = pd.DataFrame(rows)
    if reuse and path.exists():
        return path, truth
    rng = np.random.default_rng(sc.seed)
    light = illumination(sc) * gel_texture(sc)
    needle = needle_layer(sc)
    level = 0.62 if sc.transfer != "hlg" else 0.3  # gel's exposure (linear, of full scale)
    enc = Encoder(path, sc, color=sc.dyed)
    gains = [1.0] * 4
    ref_mean = None
    prev = None
    last = Outline(sc, GROW)
    for i in range(PRE + GROW + POST):
        t = i - PRE + 1.0
        img = np.ones((sc.height, sc.width))
        mask = None
        if PRE <= i < PRE + GROW:
            ol = Outline(sc, t)
            render_bubble(img, ol, sc)
            if sc.dyed:  # the outline's coverage carries the colour; luma: a weak rim only
                mask = np.ones_like(img)
                render_bubble(mask, ol, sc, fn=lambda u, _: (u >= 1).astype(np.float64))
                mask = 1 - mask
                img = 1 - sc.extra.get("luma_rim", 0.15) * (1 - img)
        elif i >= PRE + GROW:
            damage_ring(img, sc, last, math.exp(-(i - PRE - GROW) / 10))
        img *= needle
        img *= light
        img = cv2.GaussianBlur(img, (0, 0), sc.psf * sc.k)
        gain = gains[-3] if sc.ae_pump else 1.0  # the AE's correction lands 3 frames late
        lin = img * level * gain
        if sc.dyed:
            lin = dye_rgb(lin, cv2.GaussianBlur(mask if mask is not None else np.zeros_like(img),
                                                (0, 0), sc.psf * sc.k))  # fmt: skip
        e = rng.poisson(np.clip(lin, 0, 2) * sc.full_well).astype(np.float64)
        e += rng.normal(0, 4.0, e.shape)
        sig = transfer(e / sc.full_well, sc.transfer)
        if sc.ae_pump:  # centre-weighted metering, fed back with the 3-frame lag: pumping
            h3, w3 = sc.height // 3, sc.width // 3
            m = float(np.mean(img[h3 : 2 * h3, w3 : 2 * w3])) * gain
            ref_mean = ref_mean or m
            top_gain = sc.extra.get("gain_max", 1.5)  # 1.9: the gel clips at full scale
            gains.append(float(np.clip(gains[-1] * (ref_mean / m) ** 0.6, 0.7, top_gain)))
        if sc.denoise:  # motion-adaptive temporal recursion (in the encoded domain)
            if prev is not None:
                diff = np.abs(sig - prev)
                wgt = sc.denoise * np.exp(-((diff / 0.04) ** 2))
                if wgt.ndim == 3:
                    wgt = wgt.mean(axis=2, keepdims=True)
                sig = wgt * prev + (1 - wgt) * sig
            prev = sig
        if sc.usm:
            blur = cv2.GaussianBlur(sig, (0, 0), 1.6 * sc.k)
            sig = sig + sc.usm * (sig - blur)
        top = 1023 if sc.codec == "x265_hlg" else 255
        q = np.clip(np.round(sig * top), 0, top)
        if sc.codec == "x265_hlg":
            enc.write((q * 64).astype("<u2"))  # 10-bit values in gray16le
        else:
            enc.write(q.astype(np.uint8))
    enc.close()
    return path, truth


# --------------------------------------------------------------------------- stage + score
def stage(path: Path, sc: Scene, work: Path, cfg: dict):
    from cavrheo.kinetics import sample_kinetics
    from cavrheo.segment import SegmentOptions, segment_sample

    known = set(SegmentOptions.__dataclass_fields__)
    opts = {k: v for k, v in cfg["segment"].items() if k in known}
    c0 = time.process_time()
    meta = segment_sample(str(path), fps=FPS, um_per_px=sc.px_um, options=opts, overrides={},
                          frames_csv=work / f"{sc.name}.csv",
                          outlines_npz=work / f"{sc.name}.npz", qc_dir=work / f"{sc.name}_qc")  # fmt: skip
    cpu = time.process_time() - c0
    frames = pd.read_csv(work / f"{sc.name}.csv")
    meta["noise_levels"] = decoded_noise(path)
    kin = {"status": "failed", "reason": meta["reason"]}
    if meta["status"] != "failed":
        kin = sample_kinetics(frames.copy(), meta, cfg["kinetics"])
    return frames, meta, kin, cpu


def decoded_noise(path: Path) -> float:
    """Temporal noise that survived the codec (8-bit levels): robust sd of the difference
    of two pre-roll frames (a static scene) over sqrt 2."""
    from cavrheo.video import iter_frames

    it = iter_frames(str(path))
    a, b = (next(it).astype(np.float64) for _ in range(2))
    d = (b - a).ravel()
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(2))


def turn_truth(sc: Scene) -> float:
    return sc.t_min - 1.0 if sc.ar_kind == "minimum" else math.nan  # frames after frame PRE


def score(sc: Scene, truth: pd.DataFrame, frames: pd.DataFrame, meta: dict, kin: dict, cpu: float):
    f = frames.set_index("frame")
    g = truth[truth.phase == "growth"].set_index("frame")
    px_mm = sc.px_um / 1000.0
    r = f["r_eff_mm"].reindex(g.index) / px_mm
    signed = (r / g.r_eff_px - 1) * 100
    ar = f["ar"].reindex(g.index)
    ar_err = (ar - g.ar).abs()
    post = truth[truth.phase == "post"].frame
    fp = f["detected"].reindex(post).fillna(0) > 0
    tt = kin.get("t_ar_turn_ms")
    t_turn = math.nan
    if tt is not None and np.isfinite(tt):
        t_turn = (kin["growth_t0_movie_s"] + tt / 1000.0) * FPS - PRE
    reason = str(kin.get("reason", ""))
    ok = r.notna()
    on, col = meta.get("onset_frame"), meta.get("collapse_frame")
    row = {
        "scene": sc.name, "family": sc.family, "size": f"{sc.width}x{sc.height}",
        "codec": sc.codec, "transfer": sc.transfer, "ar_kind": sc.ar_kind, "n_growth": len(g),
        "recall": float(ok.mean()),
        "r_eff_median_pct": float(signed[ok].abs().median()) if ok.any() else math.nan,
        "r_eff_p95_pct": float(signed[ok].abs().quantile(0.95)) if ok.any() else math.nan,
        "r_eff_signed_pct": float(signed[ok].median()) if ok.any() else math.nan,
        "ar_median": float(ar_err.dropna().median()) if ar_err.notna().any() else math.nan,
        "ar_fit_median": float((ar - g.ar_fit).abs().median()) if ar.notna().any() else math.nan,
        "fp_post": float(fp.mean()),
        "onset_err": on - PRE if on is not None else math.nan,
        "collapse_err": col - (PRE + GROW) if col is not None else math.nan,
        "segment_status": meta["status"], "kinetics_status": kin.get("status"),
        "reason": reason[:200], "turn_kind": kin.get("ar_turn_kind", ""),
        "t_min_true": turn_truth(sc), "t_turn": t_turn,
        "turn_err": t_turn - turn_truth(sc) if sc.ar_kind == "minimum" else math.nan,
        "flagged": ("too few" in reason) or ("no growth" in reason),
        "cpu_ms_per_frame": 1000 * cpu / max(len(frames), 1),
        "noise_levels": meta.get("noise_levels", math.nan),
    }  # fmt: skip
    per = pd.DataFrame({
        "scene": sc.name, "family": sc.family, "frame": g.index,
        "r_eff_true_px": g.r_eff_px.to_numpy(), "r_eff_px": r.to_numpy(),
        "signed_pct": signed.to_numpy(), "ar_true": g.ar.to_numpy(), "ar": ar.to_numpy(),
        "ar_fit_true": g.ar_fit.to_numpy(),
        "quality": f["quality"].reindex(g.index).to_numpy(),
        "measures": f["measures"].reindex(g.index).to_numpy(),
        "r_eff_sd_pct": (100 * f["r_eff_sd_mm"] / f["r_eff_mm"]).reindex(g.index).to_numpy(),
    })  # fmt: skip
    return row, per


def families(samples: pd.DataFrame, frames: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for fam, s in samples.groupby("family", sort=False):
        fr = frames[frames.family == fam]
        ok = fr.r_eff_px.notna()
        e = fr.signed_pct[ok].abs()
        te = s.turn_err.dropna().abs()
        ae = (fr.ar - fr.ar_true).abs().dropna()
        row = {
            "family": fam, "size": s["size"].iloc[0], "n_movies": len(s), "n_growth": len(fr),
            "recall": float(ok.mean()),
            "r_eff_median_pct": float(e.median()) if e.size else math.nan,
            "r_eff_p95_pct": float(e.quantile(0.95)) if e.size else math.nan,
            "r_eff_signed_pct": float(fr.signed_pct[ok].median()) if e.size else math.nan,
            "ar_median": float(ae.median()) if ae.size else math.nan,
            "ar_fit_median": float((fr.ar - fr.ar_fit_true).abs().median()) if ae.size else math.nan,
            "fp_post": float(s.fp_post.mean()), "flagged": int(s.flagged.sum()),
            "turn_max_err": float(te.max()) if te.size else math.nan,
            "kind_right": int(((s.turn_kind == "minimum") == (s.ar_kind == "minimum")).sum()),
            "onset_exact": int((s.onset_err == 0).sum()),
            "collapse_exact": int((s.collapse_err == 0).sum()),
            "cpu_ms_per_frame": float(s.cpu_ms_per_frame.median()),
        }  # fmt: skip
        row["pass"] = bool(
            row["recall"] >= TARGETS["recall"]
            and row["r_eff_median_pct"] <= TARGETS["r_eff_median_pct"]
            and row["r_eff_p95_pct"] <= TARGETS["r_eff_p95_pct"]
            and not row["ar_median"] > TARGETS["ar_median"]
            and row["fp_post"] <= TARGETS["fp_post"]
            and row["flagged"] == 0
            and not row["turn_max_err"] > TARGETS["turn_frames"]
        )
        rows.append(row)
    return pd.DataFrame(rows)


def chart(fam: pd.DataFrame, path: Path, tag: str, before: pd.DataFrame | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("recall", "recall of growth frames"), ("r_eff_median_pct", "R_eff median |err| %"),
              ("r_eff_p95_pct", "R_eff p95 |err| %"), ("ar_median", "AR median |err|"),
              ("fp_post", "FP after collapse"), ("turn_max_err", "AR-min time max |err| (frames)")]  # fmt: skip
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.0 * len(panels)), sharex=True)
    x = np.arange(len(fam))
    labels = [f"{a}\n{b}" for a, b in zip(fam.family, fam["size"], strict=True)]
    for ax, (col, label) in zip(axes, panels, strict=True):
        v = fam[col].to_numpy(float)
        goal = TARGETS["turn_frames" if col == "turn_max_err" else col]
        bad = v < goal if col == "recall" else v > goal
        ax.bar(x, np.nan_to_num(v), color=np.where(bad, "tab:red", "tab:green"))
        if before is not None and col in before:
            b = before.set_index(["family", "size"])[col]
            ax.plot(x, [b.get((f, s), np.nan) for f, s in zip(fam.family, fam["size"], strict=True)],
                    "kx", label="before")  # fmt: skip
        ax.axhline(goal, color="k", lw=0.8, ls="--")
        ax.set_ylabel(label, fontsize=7)
    axes[-1].set_xticks(x, labels, rotation=45, ha="right", fontsize=7)
    fig.suptitle(f"Independent scenes III (redteam3){tag}: red = goal broken, x = before")
    fig.tight_layout()
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)


# --------------------------------------------------------------------------- workflow
def arduino_log(path: Path, rng) -> None:
    """Tab-separated ``millis<TAB>counts`` with a boot banner and a half line: a 10 s ramp
    to Pc = 35 kPa, the growth (0.2 s), then the release; ASDX 0-30 psi counts."""
    pc = 35.0
    lines = ["Booting...", "ready", "12\t10"]
    for k in range(int(14.0 * 100)):
        t = k / 100.0
        if t < 2.0:
            kpa = 0.0
        elif t < 12.0:
            kpa = pc * (t - 2.0) / 10.0
        elif t < 12.2:
            kpa = pc * (1 - 0.05 * (t - 12.0) / 0.2)
        else:
            kpa = 0.95 * pc * math.exp(-(t - 12.2) / 0.05)
        counts = 1024 * (0.1 + 0.8 * kpa / 206.843) + rng.normal(0, 0.4)
        lines.append(f"{int(t * 1000)}\t{int(np.clip(counts, 0, 1023))}")
        if k == 700:
            lines.append("70")  # a half-written line
    path.write_text("\n".join(lines) + "\n")


def workflow(items, work: Path) -> pd.DataFrame:
    data = work / "lab"
    (data / "video").mkdir(parents=True, exist_ok=True)
    (data / "arduino").mkdir(exist_ok=True)
    rng = np.random.default_rng(33)
    sheet = ["sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"]
    for k, (sc, path, _) in enumerate(items):
        shutil.copy(path, data / "video" / path.name)
        arduino_log(data / "arduino" / f"{sc.name}.txt", rng)
        sheet.append(f"{sc.name}\tE\tr{k}\t{500 * (k + 1)}\tvideo/{path.name}"
                     f"\tarduino/{sc.name}.txt\t240\t{sc.px_um:g}")  # fmt: skip
    (data / "samples.tsv").write_text("\n".join(sheet) + "\n")
    run = work / "run"
    table = run_lab_folder(data, run)
    extra = []
    for sc, _, tr in items:
        fr = pd.read_csv(run / "results" / "frames" / f"{sc.name}.csv").set_index("frame")
        g = tr[tr.phase == "growth"].set_index("frame")
        r = fr["r_eff_mm"].reindex(g.index) * 1000 / sc.px_um
        e = (r / g.r_eff_px - 1).abs() * 100
        tm = turn_truth(sc)
        extra.append({"sample": sc.name, "recall": float(r.notna().mean()),
                      "r_eff_median_pct": float(e.median()),
                      "t_min_true_ms": 1000 * tm / FPS, "kind_true": sc.ar_kind,
                      "tau_true_ms": 1000 * sc.tau / FPS})  # fmt: skip
    return table.merge(pd.DataFrame(extra), on="sample", how="left")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--no-big", action="store_true", help="skip the 720p / 1080p families")
    ap.add_argument("--families", default="", help="comma-separated subset")
    ap.add_argument("--keep", type=Path, default=Path("/tmp/redteam3/m"), help="movie folder")
    ap.add_argument("--reuse", action="store_true", help="reuse the movies in --keep")
    ap.add_argument("--tag", default="")
    ap.add_argument("--config", type=Path, default=None)
    ap.add_argument("--baseline", default="", help="tag of an earlier run (chart's x)")
    ap.add_argument("--workflow", type=int, default=0, help="N samples through the CLI too")
    ap.add_argument("--workflow-families", default="lens_spot,lowbit,hlg_1080")
    ap.add_argument("--linear", action="store_true",
                    help="no transfer curve (isolates the known gamma offset; own --keep)")  # fmt: skip
    args = ap.parse_args()
    cfg = yaml.safe_load((args.config or ROOT / "config" / "config.yaml").read_text())
    todo = scenes(args.reps, not args.no_big)
    if args.linear:
        todo = [replace(s, transfer="linear") for s in todo]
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
        frames, meta, kin, cpu = stage(path, sc, work, cfg)
        row, per = score(sc, truth, frames, meta, kin, cpu)
        rows.append(row)
        pers.append(per)
        items.append((sc, path, truth))
        print(f"{sc.name:26s} {t1 - t0:5.1f}s recall {row['recall']:.3f} R_eff med "
              f"{row['r_eff_median_pct']:.3f} p95 {row['r_eff_p95_pct']:.3f} signed "
              f"{row['r_eff_signed_pct']:+.3f} % AR {row['ar_median']:.4f} FP {row['fp_post']:.3f} "
              f"onset {row['onset_err']} collapse {row['collapse_err']} turn {row['turn_err']:+.2f} "
              f"[{row['turn_kind']}/{sc.ar_kind}] noise {row['noise_levels']:.2f} "
              f"{row['kinetics_status']} {row['reason'][:80]}",
              flush=True)  # fmt: skip
    samples, frames = pd.DataFrame(rows), pd.concat(pers, ignore_index=True)
    fam = families(samples, frames)
    samples.to_csv(OUT / f"redteam3_samples{args.tag}.csv", index=False)
    frames.to_csv(OUT / f"redteam3_frames{args.tag}.csv", index=False)
    fam.to_csv(OUT / f"redteam3_families{args.tag}.csv", index=False)
    before = None
    if args.baseline and (OUT / f"redteam3_families{args.baseline}.csv").exists():
        before = pd.read_csv(OUT / f"redteam3_families{args.baseline}.csv")
    chart(fam, OUT / f"redteam3{args.tag}.png", args.tag, before)
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(fam.drop(columns=["cpu_ms_per_frame"]).round(4).to_string(index=False))
    for size in sorted(samples["size"].unique()):
        s = samples[samples["size"] == size]
        fr = frames[frames.scene.isin(s.scene)]
        ok = fr.r_eff_px.notna()
        e = fr.signed_pct[ok].abs()
        print(f"{args.tag or 'run'} {size}: {len(s)} movies, {len(fr)} growth frames, recall "
              f"{ok.mean():.4f}, R_eff median {e.median():.3f} % p95 {e.quantile(0.95):.3f} %, "
              f"AR median {(fr.ar - fr.ar_true).abs().median():.4f}, FP {s.fp_post.mean():.4f}, "
              f"flagged {int(s.flagged.sum())}, onset exact {int((s.onset_err == 0).sum())}, "
              f"collapse exact {int((s.collapse_err == 0).sum())}")  # fmt: skip
    te = samples.turn_err.dropna().abs()
    print(f"AR-minimum time |err| median {te.median():.2f} max {te.max():.2f} frames over "
          f"{te.size} minimum movies ({int((te <= 1).sum())} within 1 frame)")  # fmt: skip
    if args.workflow:
        want = args.workflow_families.split(",")
        pick = [next(it for it in items if it[0].family == f) for f in want
                if any(it[0].family == f for it in items)][: args.workflow]  # fmt: skip
        table = workflow(pick, work)
        table.to_csv(OUT / f"redteam3_workflow{args.tag}.csv", index=False)
        cols = ["sample", "status", "reason", "pc_kpa", "t_init_s", "tau_ms", "tau_true_ms",
                "fit_r2", "ar_turn_kind", "kind_true", "t_ar_turn_ms", "t_min_true_ms",
                "recall", "r_eff_median_pct"]  # fmt: skip
        print(table[[c for c in cols if c in table]].to_string(index=False))


if __name__ == "__main__":
    main()
