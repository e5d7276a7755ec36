"""Independent scenes II (redteam2): a second outside check of the movie stage (issue 9).

Run by hand::

    python benchmarks/bench_vision_redteam2.py --keep /tmp/rt2/movies        # all families
    python benchmarks/bench_vision_redteam2.py --keep /tmp/rt2/movies --reuse --tag _x
    python benchmarks/bench_vision_redteam2.py --families shake,halo --reps 1 --no-1080
    python benchmarks/bench_vision_redteam2.py --keep DIR --reuse --workflow 3  # + the CLI

Written from scratch: nothing is shared with ``cavrheo.synth``, ``bench_vision_redteam.py``
or the other benchmarks. The families are what phone and high-speed footage of
needle-induced cavitation shows and no other generator makes: camera shake with focus
breathing, a portrait movie stored landscape with a display-rotation tag, MJPEG 4:2:2,
10-bit HEVC, high-bitrate 4:2:2 H.264, strong JPEG blocking, 120 and 60 fps captures of
the same growth (large steps between frames, motion blur), a drifting fibre crossing the
rim, a bright refraction halo outside the dark rim, a dark-field (bright) bubble, a
phone's repeated frames, a bubble born at the frame edge, satellite bubbles beside the
main one, and a gel darkening around the bubble while the exposure drifts.

Imaging chain (all in linear light, camera coordinates = world coordinates mapped by the
frame's shake translation and breathing scale):

- world: a gel texture (smoothed Gaussian noise, a few % of the light, moving with the
  camera shake), an opaque needle bar, the bubble, satellites, a fibre;
- the bubble: the ellipse of semi-axes ``R sqrt(AR)``, ``R / sqrt(AR)`` (R an exponential
  approach in physical time, AR an asymmetric power-law minimum or an exponential
  plateau) times a faint roughness (modes 4-12, 0.15 % RMS); its transmission is a lens
  profile in u = rho / r(theta): a bright centre (u < u_c) inside a dark ring, optional
  halo outside, or the dark-field inversion. The bubble and the needle are rendered on a
  sub-pixel grid (4 x 4 per pixel, 3 x 3 at 1080p) over their bounding box and averaged
  down (``cv2.resize`` INTER_AREA): exact coverage up to the grid;
- illumination: a tilted plane and a cos^4 vignette; the exposure drifts;
- optics: a Gaussian PSF (sigma 0.8-2.2 px); at 60/120 fps the exposure is averaged over
  sub-frame renders (motion blur of a fast growth);
- sensor: Poisson (full well 2500-9000 e-) + Gaussian read noise (4-6 e-), BT.709 OETF,
  8 bit (16 bit into the 10-bit encoder);
- encoding with imageio-ffmpeg's ffmpeg (libx264 CRF 16-20 yuv420p, libx265 CRF 18-20,
  libx265 yuv420p10le, MJPEG q 3 yuvj422p in .avi, libx264 high422 at 40 Mb/s), the
  JPEG family first through ``cv2.imencode`` at quality 30.

Truth per frame (the time the frame shows: a repeated frame shows the previous one): A
and P of the exact 4096-vertex polygon of the true outline in pixels of the decoded
frame, R_eff = 2A/P, the base ellipse's AR, and the scene's AR-minimum time in frames
after the first growth frame. The collapse frame is the first frame without the bubble
(a faint crumpled remnant and a damage shadow follow).

Hidden measures of issue 9 scored per family: recall of growth frames (R_eff given),
R_eff median / p95 error, AR median error, flagged samples, false positives after the
collapse, AR-minimum time error; onset and collapse exactness. Outputs under
``results/benchmarks/``: ``redteam2_samples{tag}.csv``, ``redteam2_frames{tag}.csv``,
``redteam2_families{tag}.csv``, ``redteam2{tag}.png``, ``redteam2_workflow{tag}.csv``.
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
import numpy as np
import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from lab_run import run_lab_folder  # noqa: E402

OUT = ROOT / "results" / "benchmarks"
FF = imageio_ffmpeg.get_ffmpeg_exe()
GOALS = {"recall": 0.98, "r_eff_median_pct": 0.3, "r_eff_p95_pct": 1.5, "ar_median": 0.01,
         "fp_post": 0.02, "turn_frames": 1.0}  # fmt: skip
N_PRE = 20  # pre-roll frames at every rate
T_GROW_S = 0.25  # growth duration (s)
T_POST_S = 0.125  # after the collapse (s)
OETF = {"bt709": True}  # --linear: no transfer curve (isolates the gamma's edge bias)


@dataclass(frozen=True)
class Scene:
    family: str
    seed: int
    width: int = 640
    height: int = 360
    fps: float = 240.0
    codec: str = "h264"  # h264 | hevc | hevc10 | mjpeg | h264_422 | jpeg_h264
    crf: int = 18
    rotation: int = 0  # display rotation tag (deg, counter-clockwise); frames are portrait
    um_per_px: float = 5.0
    r0: float = 12.0  # equivalent radius at growth time 0 (px at 640 wide)
    r1: float = 95.0  # asymptote (px at 640 wide)
    tau_s: float = 0.07
    ar_kind: str = "minimum"  # minimum | plateau
    ar0: float = 1.28
    ar_min: float = 1.07
    ar_end: float = 1.13
    t_min_s: float = 0.085
    angle_deg: float = 30.0
    centre: tuple = (0.5, 0.5)  # bubble birthplace, fraction of (width, height)
    needle_deg: float = 180.0  # direction from the tip to where the needle leaves (deg)
    lens: str = "ring"  # ring | halo | bright
    u_core: float = 0.62
    psf: float = 1.0  # Gaussian sigma (px at 640 wide)
    full_well: float = 5000.0
    read_e: float = 5.0
    shake_px: float = 0.0  # random-walk sd per frame + vibration amplitude (px at 640)
    breathing: float = 0.0  # focus-breathing scale amplitude (fraction)
    fibre: bool = False
    satellites: int = 0
    dup_every: int = 0  # every Nth frame repeats the previous one
    darken: float = 0.0  # gel darkening around the bubble at the end (fraction)
    drift: float = 0.0  # exposure drift over the movie (fraction)
    motion_sub: int = 1  # sub-frame renders averaged over the exposure
    options: tuple = ()  # segment options a lab would set for this footage ((key, value), ...)

    @property
    def name(self) -> str:
        return f"{self.family}_{self.width}x{self.height}_{self.seed}"

    @property
    def k(self) -> float:  # scale to 640 wide (portrait: the long side)
        return max(self.width, self.height) / 640.0

    @property
    def n_grow(self) -> int:
        return int(round(T_GROW_S * self.fps))

    @property
    def n_post(self) -> int:
        return int(round(T_POST_S * self.fps))

    @property
    def t_off_s(self) -> float:  # growth time shown by the first growth frame
        return 0.35 / self.fps


def family_scenes(reps: int, with_1080: bool) -> list[Scene]:
    fams = {
        "control": dict(),
        "shake": dict(shake_px=0.8, breathing=0.006, codec="h264", crf=18),
        "portrait_hevc": dict(width=360, height=640, rotation=90, codec="hevc", crf=20,
                              centre=(0.5, 0.42), needle_deg=270.0),
        "mjpeg422": dict(codec="mjpeg", psf=0.9),
        "jpeg_block": dict(codec="jpeg_h264", crf=16),
        "fps120": dict(fps=120.0, codec="hevc", crf=20, motion_sub=3, tau_s=0.05),
        "fps60": dict(fps=60.0, codec="h264", crf=18, motion_sub=3, tau_s=0.05),
        "fibre": dict(fibre=True),
        "halo": dict(lens="halo", codec="hevc", crf=20),
        "bright": dict(lens="bright", options=(("bright_bubble", True),)),
        "dup_frames": dict(dup_every=6),
        "edge_born": dict(centre=(0.08, 0.55), needle_deg=180.0, r1=120.0),
        "satellites": dict(satellites=4),
        "darkening": dict(darken=0.18, drift=-0.25, codec="hevc", crf=20),
    }  # fmt: skip
    out = []
    for i, (fam, kw) in enumerate(fams.items()):
        for rep in range(reps):
            seed = 1000 + 10 * i + rep
            rng = np.random.default_rng(seed)
            kind = "plateau" if (i + rep) % 3 == 2 else "minimum"
            base = dict(
                ar_kind=kind, ar0=float(rng.uniform(1.2, 1.35)),
                ar_min=float(rng.uniform(1.04, 1.1)), t_min_s=float(rng.uniform(0.06, 0.12)),
                angle_deg=float(rng.uniform(0, 180)), r1=float(rng.uniform(80, 105)),
                tau_s=float(rng.uniform(0.06, 0.09)), u_core=float(rng.uniform(0.5, 0.72)),
                psf=float(rng.uniform(0.8, 1.3)), full_well=float(rng.uniform(2500, 9000)),
                needle_deg=float(rng.choice([0.0, 90.0, 180.0, 270.0]) + rng.uniform(-25, 25)),
            )  # fmt: skip
            base["ar_end"] = base["ar_min"] + float(rng.uniform(0.03, 0.08))
            base.update(kw)
            out.append(Scene(family=fam, seed=seed, **base))
    if with_1080:
        for j, (fam, kw) in enumerate([
            ("hevc10_1080", dict(codec="hevc10", crf=18)),
            ("h264_422_1080", dict(codec="h264_422")),
            ("shake_1080", dict(shake_px=0.8, breathing=0.005, codec="h264", crf=18)),
        ]):  # fmt: skip
            rng = np.random.default_rng(5000 + j)
            out.append(Scene(family=fam, seed=5000 + j, width=1920, height=1080,
                             psf=float(rng.uniform(0.8, 1.1)), r1=float(rng.uniform(85, 100)),
                             t_min_s=float(rng.uniform(0.07, 0.1)),
                             angle_deg=float(rng.uniform(0, 180)),
                             full_well=float(rng.uniform(5000, 9000)), **kw))  # fmt: skip
    return out


# --------------------------------------------------------------------------- truth
def radius_eq(sc: Scene, t: float) -> float:
    return sc.k * (sc.r0 + (sc.r1 - sc.r0) * (1.0 - math.exp(-t / sc.tau_s)))


def aspect(sc: Scene, t: float) -> float:
    if sc.ar_kind == "plateau":
        return sc.ar_end + (sc.ar0 - sc.ar_end) * math.exp(-t / (0.3 * T_GROW_S))
    tm = sc.t_min_s
    if t <= tm:  # steep power-1.7 fall
        return sc.ar_min + (sc.ar0 - sc.ar_min) * ((tm - t) / tm) ** 1.7
    return sc.ar_min + (sc.ar_end - sc.ar_min) * ((t - tm) / (T_GROW_S - tm)) ** 1.3


def ar_min_frames(sc: Scene) -> float:
    return (sc.t_min_s - sc.t_off_s) * sc.fps if sc.ar_kind == "minimum" else math.nan


def rough_modes(seed: int):
    rng = np.random.default_rng(seed + 77)
    m = np.arange(4, 13)
    amp = rng.normal(0, 1, m.size) * m**-1.0
    amp *= 0.0015 / math.sqrt(0.5 * np.sum(amp**2))
    return m, amp, rng.uniform(0, 2 * np.pi, m.size)


class Camera:
    """Shake translation (AR(1) sway + 11 Hz vibration) and focus breathing, per frame."""

    def __init__(self, sc: Scene, n: int):
        rng = np.random.default_rng(sc.seed + 5)
        s = sc.shake_px * sc.k
        # a tripod's sway: AR(1) (coefficient 0.9, stationary sd 2.3 s), not a random walk
        walk = np.zeros((n, 2))
        for i, step in enumerate(rng.normal(0, s, (n, 2)) if s else np.zeros((n, 2))):
            walk[i] = (0.9 * walk[i - 1] if i else 2.3 * step) + step
        walk -= walk[:N_PRE].mean(axis=0)
        t = np.arange(n) / sc.fps
        vib = s * 2.0 * np.stack([np.sin(2 * np.pi * 11 * t), np.cos(2 * np.pi * 7 * t)], 1)
        self.shift = walk + vib
        self.scale = 1.0 + sc.breathing * np.sin(2 * np.pi * 2.5 * t + 0.4)
        self.cx, self.cy = (sc.width - 1) / 2.0, (sc.height - 1) / 2.0

    def to_world(self, i: int, x, y):
        s = self.scale[i]
        return ((x - self.cx) / s + self.cx - self.shift[i, 0],
                (y - self.cy) / s + self.cy - self.shift[i, 1])  # fmt: skip

    def to_image(self, i: int, x, y):
        s = self.scale[i]
        return ((x + self.shift[i, 0] - self.cx) * s + self.cx,
                (y + self.shift[i, 1] - self.cy) * s + self.cy)  # fmt: skip


class Bubble:
    """The outline at growth time t, in world pixels."""

    def __init__(self, sc: Scene, t: float):
        self.sc = sc
        self.R = radius_eq(sc, t)
        self.ar = aspect(sc, t)
        self.a = self.R * math.sqrt(self.ar)
        self.b = self.R / math.sqrt(self.ar)
        self.phi = math.radians(sc.angle_deg + 6.0 * t / T_GROW_S)
        cx0, cy0 = sc.centre[0] * (sc.width - 1), sc.centre[1] * (sc.height - 1)
        back = math.radians(sc.needle_deg)
        # the centre moves away from the needle as it grows (the tip stays in the bubble)
        self.cx = cx0 - 0.25 * (self.R - sc.r0 * sc.k) * math.cos(back)
        self.cy = cy0 - 0.25 * (self.R - sc.r0 * sc.k) * math.sin(back)
        self.modes = rough_modes(sc.seed)

    def radius(self, theta):
        d = theta - self.phi
        r = self.a * self.b / np.sqrt((self.b * np.cos(d)) ** 2 + (self.a * np.sin(d)) ** 2)
        m, amp, ph = self.modes
        wobble = np.zeros_like(r)
        for mk, ak, pk in zip(m, amp, ph, strict=True):
            wobble += ak * np.cos(mk * theta + pk)
        return r * (1.0 + wobble)

    def polygon(self, n: int = 4096):
        th = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = self.radius(th)
        return self.cx + r * np.cos(th), self.cy + r * np.sin(th)


def polygon_truth(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    perim = float(np.sum(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0]))))
    return float(area), perim


# --------------------------------------------------------------------------- rendering
def lens_profile(u: np.ndarray, sc: Scene, sat: bool = False) -> np.ndarray:
    """Transmission against u = rho / r(theta); 1 = the gel's light."""
    uc = 0.45 if sat else sc.u_core
    core = 0.5 * (1 + np.tanh((uc - u) / 0.05))  # 1 in the bright centre
    if sc.lens == "bright":  # dark field: the bubble scatters light in, gel stays dark
        t_in = 1.0 + 1.6 * (1 - core) + 0.6 * core
        return np.where(u < 1.0, t_in, 1.0)
    t_in = 0.16 + 0.72 * core
    out = np.where(u < 1.0, t_in, 1.0)
    if sc.lens == "halo":  # refraction: a bright ring just outside the dark rim
        w = 0.07
        out = out + np.where(u >= 1.0, 0.35 * np.exp(-(((u - 1.0 - 0.5 * w) / (0.5 * w)) ** 2)), 0)
    return out


def supersampled(fn, x0: int, y0: int, x1: int, y1: int, ss: int, to_world) -> np.ndarray:
    """Mean of fn over ss x ss sub-pixels of the pixels [y0, y1) x [x0, x1)."""
    off = (np.arange(ss) + 0.5) / ss - 0.5
    xs = (np.arange(x0, x1)[:, None] + off[None]).ravel()
    ys = (np.arange(y0, y1)[:, None] + off[None]).ravel()
    gx, gy = np.meshgrid(xs, ys)
    wx, wy = to_world(gx, gy)
    v = fn(wx, wy).astype(np.float32)
    return cv2.resize(v, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)


def bubble_fn(b: Bubble, sc: Scene):
    def fn(wx, wy):
        dx, dy = wx - b.cx, wy - b.cy
        th = np.arctan2(dy, dx)
        return lens_profile(np.hypot(dx, dy) / b.radius(th), sc)

    return fn


def gel_texture(sc: Scene, rng) -> np.ndarray:
    pad = 64
    n = rng.normal(0, 1, (sc.height + 2 * pad, sc.width + 2 * pad)).astype(np.float32)
    n = cv2.GaussianBlur(n, (0, 0), 4.0 * sc.k)
    n = 0.025 * n / n.std()
    return 1.0 + n, pad


def illumination(sc: Scene, rng) -> np.ndarray:
    y, x = np.mgrid[0 : sc.height, 0 : sc.width].astype(np.float32)
    nx, ny = (x - sc.width / 2) / sc.width, (y - sc.height / 2) / sc.height
    g = rng.uniform(0.15, 0.35)
    ang = rng.uniform(0, 2 * np.pi)
    plane = 1.0 + g * (nx * math.cos(ang) + ny * math.sin(ang))
    rr2 = (nx**2 + ny**2) * 1.2
    return (plane / (1 + rr2) ** 2).astype(np.float32)


class World:
    def __init__(self, sc: Scene):
        self.sc = sc
        rng = np.random.default_rng(sc.seed)
        self.tex, self.pad = gel_texture(sc, rng)
        self.light = illumination(sc, rng)
        self.level = float(rng.uniform(0.55, 0.75))  # exposure: gel light / full well
        self.tip = (sc.centre[0] * (sc.width - 1), sc.centre[1] * (sc.height - 1))
        self.sats = []
        for _ in range(sc.satellites):
            ang = rng.uniform(0, 2 * np.pi)
            if abs(((ang - math.radians(sc.needle_deg)) + np.pi) % (2 * np.pi) - np.pi) < 0.6:
                ang += np.pi
            rad = rng.uniform(3.0, 7.0) * sc.k
            dist = sc.r1 * sc.k * math.sqrt(sc.ar0) * rng.uniform(1.05, 1.35) + rad + 4 * sc.k
            self.sats.append((ang, dist, rad, rng.uniform(0.1, 0.6) * T_GROW_S))
        d = math.radians(sc.needle_deg)
        self.fibre_v = rng.uniform(0.8, 1.6) * sc.k  # px per 240-fps frame
        self.fibre_ang = d + np.pi / 2 + rng.uniform(-0.4, 0.4)
        self.remnant = rng.normal(0, 1, 6), rng.uniform(0, 2 * np.pi, 6)

    def ground(self, i: int, cam: Camera) -> np.ndarray:
        """Gel light in camera coordinates (texture moved by the shake)."""
        sc = self.sc
        y, x = np.mgrid[0 : sc.height, 0 : sc.width].astype(np.float32)
        wx, wy = cam.to_world(i, x, y)
        return cv2.remap(self.tex, (wx + self.pad).astype(np.float32),
                         (wy + self.pad).astype(np.float32), cv2.INTER_LINEAR)  # fmt: skip

    def render(self, i: int, cam: Camera, t_grow: float | None, t_post: float | None,
               t_movie: float) -> np.ndarray:  # fmt: skip
        sc = self.sc
        ss = 3 if sc.k > 2 else 4
        img = self.ground(i, cam)
        h, w = img.shape
        ctw = lambda x, y: cam.to_world(i, x, y)  # noqa: E731

        def paste(fn, wx0, wy0, wx1, wy1):
            xs, ys = cam.to_image(i, np.array([wx0, wx1]), np.array([wy0, wy1]))
            x0, x1 = max(int(math.floor(xs.min())) - 3, 0), min(int(math.ceil(xs.max())) + 4, w)
            y0, y1 = max(int(math.floor(ys.min())) - 3, 0), min(int(math.ceil(ys.max())) + 4, h)
            if x1 > x0 and y1 > y0:
                img[y0:y1, x0:x1] *= supersampled(fn, x0, y0, x1, y1, ss, ctw)

        if sc.darken and t_movie > 0:
            y, x = np.mgrid[0:h, 0:w].astype(np.float32)
            wx, wy = cam.to_world(i, x, y)
            rr = np.hypot(wx - self.tip[0], wy - self.tip[1]) / (2.2 * sc.r1 * sc.k)
            frac = min(t_movie / (T_GROW_S + T_POST_S), 1.0)
            img *= 1.0 - sc.darken * frac * np.exp(-(rr**2))
        if t_grow is not None:
            b = Bubble(sc, t_grow)
            m = 1.12 * max(b.a, b.b) * 1.02 + 3
            paste(bubble_fn(b, sc), b.cx - m, b.cy - m, b.cx + m, b.cy + m)
        if t_post is not None:
            self._remnant(img, i, cam, t_post)
        for ang, dist, rad, t_app in self.sats:
            if t_grow is None or t_grow < t_app:
                continue
            sx, sy = self.tip[0] + dist * math.cos(ang), self.tip[1] + dist * math.sin(ang)
            rs = rad * min(1.0, 0.5 + (t_grow - t_app) / 0.05)

            def sat(wx, wy, sx=sx, sy=sy, rs=rs):
                return lens_profile(np.hypot(wx - sx, wy - sy) / rs, sc, sat=True)

            paste(sat, sx - rs - 2, sy - rs - 2, sx + rs + 2, sy + rs + 2)
        img *= self._needle(i, cam)
        if sc.fibre:
            self._fibre(img, i, cam, t_movie)
        return img

    def _needle(self, i, cam) -> np.ndarray:
        """Opaque needle bar, anti-aliased by its signed distance (not scored)."""
        sc = self.sc
        y, x = np.mgrid[0 : sc.height, 0 : sc.width].astype(np.float32)
        wx, wy = cam.to_world(i, x, y)
        d = math.radians(sc.needle_deg)
        ux, uy = math.cos(d), math.sin(d)
        along = (wx - self.tip[0]) * ux + (wy - self.tip[1]) * uy
        across = np.abs(-(wx - self.tip[0]) * uy + (wy - self.tip[1]) * ux)
        inside = np.clip(6.0 * sc.k - across + 0.5, 0, 1) * np.clip(along + 0.5, 0, 1)
        return 1.0 - 0.96 * inside

    def _fibre(self, img, i, cam, t_movie):
        """An out-of-focus fibre drifting across the bubble's rim (blurred dark line)."""
        sc = self.sc
        h, w = img.shape
        y, x = np.mgrid[0:h, 0:w].astype(np.float32)
        wx, wy = cam.to_world(i, x, y)
        nx, ny = math.cos(self.fibre_ang), math.sin(self.fibre_ang)
        r_end = sc.r1 * sc.k * 0.8
        off = -r_end * 1.3 + self.fibre_v * t_movie * 240.0
        dist = (wx - self.tip[0]) * nx + (wy - self.tip[1]) * ny - off
        img *= 1.0 - 0.45 * np.exp(-0.5 * (dist / (1.8 * sc.k)) ** 2)

    def _remnant(self, img, i, cam, t_post):
        """A crumpled open film loop and a damage shadow where the bubble was, fading."""
        sc = self.sc
        last = Bubble(sc, T_GROW_S)
        fade = math.exp(-t_post / 0.03)
        h, w = img.shape
        m = int(last.R * 1.2) + 6
        cx, cy = cam.to_image(i, np.array(last.cx), np.array(last.cy))
        x0, x1 = max(int(cx) - m, 0), min(int(cx) + m, w)
        y0, y1 = max(int(cy) - m, 0), min(int(cy) + m, h)
        if x1 <= x0 or y1 <= y0:
            return
        y, x = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        wx, wy = cam.to_world(i, x, y)
        dx, dy = wx - last.cx, wy - last.cy
        th = np.arctan2(dy, dx)
        amp, ph = self.remnant
        rr = 0.45 * last.R * (1 + 0.18 * sum(amp[k] * np.cos((k + 2) * th + ph[k]) / (k + 2)
                                             for k in range(6)))  # fmt: skip
        rho = np.hypot(dx, dy)
        open_ = (np.cos(th - 1.0) < 0.75) & (np.cos(th + 2.2) < 0.8)  # two breaks
        line = np.exp(-0.5 * ((rho - rr) / (0.9 * sc.k)) ** 2) * open_
        shadow = 0.05 * np.exp(-0.5 * (rho / last.R) ** 4)
        img[y0:y1, x0:x1] *= 1.0 - fade * (0.3 * line + shadow)


def expose(lin: np.ndarray, sc: Scene, light: np.ndarray, level: float, gain: float,
           rng, bits: int = 8) -> np.ndarray:  # fmt: skip
    """Poisson-Gaussian sensor, BT.709 OETF, quantised."""
    sig = cv2.GaussianBlur(lin, (0, 0), sc.psf * sc.k) if sc.psf > 0 else lin
    if sc.lens == "bright":
        sig = 0.22 * sig  # dark field: the gel is dim, the bubble lit
    e = np.clip(sig * light * level * gain, 0, None) * sc.full_well
    e = rng.poisson(e).astype(np.float32) + rng.normal(0, sc.read_e, e.shape).astype(np.float32)
    v = np.clip(e / sc.full_well, 0, 1)
    if OETF["bt709"]:
        v = np.where(v < 0.018, 4.5 * v, 1.099 * v**0.45 - 0.099)
    top = (1 << bits) - 1
    return np.round(v * top).astype(np.uint8 if bits == 8 else np.uint16)


def encoder(path: Path, sc: Scene, w: int, h: int):
    rate = f"{sc.fps:g}"
    pix_in = "gray16le" if sc.codec == "hevc10" else "gray"
    head = [FF, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", pix_in,
            "-s", f"{w}x{h}", "-r", rate, "-i", "-"]  # fmt: skip
    enc = {
        "h264": ["-c:v", "libx264", "-preset", "medium", "-crf", str(sc.crf), "-pix_fmt", "yuv420p"],
        "jpeg_h264": ["-c:v", "libx264", "-preset", "medium", "-crf", str(sc.crf), "-pix_fmt", "yuv420p"],
        "hevc": ["-c:v", "libx265", "-crf", str(sc.crf), "-pix_fmt", "yuv420p", "-tag:v", "hvc1",
                 "-x265-params", "log-level=error"],
        "hevc10": ["-c:v", "libx265", "-crf", str(sc.crf), "-pix_fmt", "yuv420p10le", "-tag:v", "hvc1",
                   "-x265-params", "log-level=error"],
        "mjpeg": ["-c:v", "mjpeg", "-q:v", "3", "-pix_fmt", "yuvj422p"],
        "h264_422": ["-c:v", "libx264", "-profile:v", "high422", "-b:v", "40M", "-pix_fmt", "yuv422p"],
    }[sc.codec]  # fmt: skip
    return subprocess.Popen(head + enc + [str(path)], stdin=subprocess.PIPE)


def suffix(sc: Scene) -> str:
    return {"mjpeg": ".avi", "hevc": ".mov", "hevc10": ".mov"}.get(sc.codec, ".mp4")


def make_movie(sc: Scene, folder: Path, render: bool = True) -> tuple[Path, pd.DataFrame]:
    """Render and encode one scene; return (movie path, truth per frame)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{sc.name}{suffix(sc)}"
    n = N_PRE + sc.n_grow + sc.n_post
    cam = Camera(sc, n)
    rows = []
    for i in range(n):
        shown = i - 1 if (sc.dup_every and i > N_PRE and (i - N_PRE) % sc.dup_every == 0) else i
        phase = "pre" if shown < N_PRE else ("growth" if shown < N_PRE + sc.n_grow else "post")
        row = {"frame": i, "shown": shown, "phase": phase}
        if phase == "growth":
            t = sc.t_off_s + (shown - N_PRE) / sc.fps
            b = Bubble(sc, t)
            x, y = b.polygon()
            x, y = cam.to_image(shown, x, y)
            area, perim = polygon_truth(x, y)
            row.update(t_grow_s=t, area_px=area, perim_px=perim, r_eff_px=2 * area / perim,
                       ar=b.ar)  # fmt: skip
        rows.append(row)
    truth = pd.DataFrame(rows)
    if render and not path.exists():
        world = World(sc)
        rng = np.random.default_rng(sc.seed + 1)
        w, h = (sc.height, sc.width) if sc.rotation in (90, 270) else (sc.width, sc.height)
        part = folder / f"{sc.name}.part{suffix(sc)}"  # renamed when complete
        proc = encoder(folder / "tmp_landscape.mov" if sc.rotation else part, sc, w, h)
        bits = 10 if sc.codec == "hevc10" else 8
        last = None
        for i in range(n):
            r = truth.iloc[i]
            if r.shown != i and last is not None:
                frame = last
            else:
                lin = 0.0
                for s in range(sc.motion_sub):  # exposure: half the frame interval
                    dt = (s + 0.5) / sc.motion_sub * 0.5 / sc.fps - 0.25 / sc.fps
                    tm = (i - N_PRE) / sc.fps + sc.t_off_s + dt
                    tg = tm if 0 <= i - N_PRE < sc.n_grow else None
                    tp = (i - N_PRE - sc.n_grow) / sc.fps if i >= N_PRE + sc.n_grow else None
                    lin = lin + world.render(i, cam, tg, tp, max(tm, 0.0))
                lin = lin / sc.motion_sub
                gain = 1.0 + sc.drift * i / n
                frame = expose(lin, sc, world.light, world.level, gain, rng, bits=bits)
                if bits == 10:
                    frame = (frame.astype(np.uint16) << 6).astype("<u2")
                if sc.codec == "jpeg_h264":
                    ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 30])
                    frame = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
            last = frame
            out = np.rot90(frame, -1 if sc.rotation == 90 else 1) if sc.rotation else frame
            proc.stdin.write(np.ascontiguousarray(out).tobytes())
        proc.stdin.close()
        if proc.wait() != 0:
            raise RuntimeError(f"ffmpeg failed on {sc.name}")
        if sc.rotation:
            subprocess.run([FF, "-y", "-loglevel", "error", "-display_rotation", str(sc.rotation),
                            "-i", str(folder / "tmp_landscape.mov"), "-c", "copy", str(part)],
                           check=True)  # fmt: skip
            (folder / "tmp_landscape.mov").unlink()
        part.rename(path)
    return path, truth


# --------------------------------------------------------------------------- scoring
DROPPED_OPTIONS: set[str] = set()  # scene options a lab would set, left out (--auto-polarity)


def run_stage(path: Path, sc: Scene, work: Path, cfg: dict):
    from cavrheo.kinetics import sample_kinetics
    from cavrheo.segment import SegmentOptions, segment_sample

    known = set(SegmentOptions.__dataclass_fields__)
    # keys this segmenter does not know are dropped (a "before" run on an older tree)
    scene = [(k, v) for k, v in sc.options if k not in DROPPED_OPTIONS]
    opts = {k: v for k, v in [*cfg["segment"].items(), *scene] if k in known}
    t0 = time.process_time()
    meta = segment_sample(str(path), fps=sc.fps, um_per_px=sc.um_per_px, options=opts,
                          overrides={}, frames_csv=work / f"{sc.name}.csv",
                          outlines_npz=work / f"{sc.name}.npz", qc_dir=work / f"{sc.name}_qc")  # fmt: skip
    cpu = time.process_time() - t0
    frames = pd.read_csv(work / f"{sc.name}.csv")
    kin = {"status": "failed", "reason": meta["reason"]}
    if meta["status"] != "failed":
        kin = sample_kinetics(frames.copy(), meta, cfg["kinetics"])
    return frames, meta, kin, cpu


def score(sc: Scene, truth: pd.DataFrame, frames: pd.DataFrame, meta, kin, cpu):
    px_mm = sc.um_per_px / 1000.0
    f = frames.set_index("frame")
    g = truth[truth.phase == "growth"].set_index("frame")
    r = f["r_eff_mm"].reindex(g.index) / px_mm
    ar = f["ar"].reindex(g.index)
    err = (r / g.r_eff_px - 1).abs() * 100
    ar_err = (ar - g.ar).abs()
    post = truth[truth.phase == "post"].frame
    fp = f["detected"].reindex(post).fillna(0) > 0
    t_turn = math.nan
    tt = kin.get("t_ar_turn_ms")
    if tt is not None and np.isfinite(tt):
        t_turn = (kin["growth_t0_movie_s"] + tt / 1000.0) * sc.fps - N_PRE
    tmin = ar_min_frames(sc)
    per = pd.DataFrame({
        "scene": sc.name, "family": sc.family, "frame": g.index,
        "r_eff_true_px": g.r_eff_px.to_numpy(), "r_eff_px": r.to_numpy(),
        "r_eff_err_pct": err.to_numpy(), "r_eff_signed_pct": ((r / g.r_eff_px - 1) * 100).to_numpy(),
        "ar_true": g.ar.to_numpy(), "ar": ar.to_numpy(), "ar_err": ar_err.to_numpy(),
        "quality": f["quality"].reindex(g.index).to_numpy(),
        "measures": f["measures"].reindex(g.index).to_numpy(),
        "r_eff_sd_pct": (100 * f["r_eff_sd_mm"] / f["r_eff_mm"]).reindex(g.index).to_numpy(),
    })  # fmt: skip
    m = r.notna()
    reason = str(kin.get("reason", ""))
    row = {
        "scene": sc.name, "family": sc.family, "size": f"{sc.width}x{sc.height}",
        "fps": sc.fps, "codec": sc.codec, "ar_kind": sc.ar_kind, "n_growth": len(g),
        "recall": float(m.mean()),
        "r_eff_median_pct": float(err[m].median()) if m.any() else math.nan,
        "r_eff_p95_pct": float(err[m].quantile(0.95)) if m.any() else math.nan,
        "ar_median": float(ar_err.dropna().median()) if ar_err.notna().any() else math.nan,
        "fp_post": float(fp.mean()),
        "onset_err": (meta.get("onset_frame") - N_PRE) if meta.get("onset_frame") is not None
        else math.nan,
        "collapse_err": (meta.get("collapse_frame") - int(post.min()))
        if meta.get("collapse_frame") is not None else math.nan,
        "segment_status": meta["status"], "kinetics_status": kin.get("status"),
        "reason": reason[:200], "turn_kind": kin.get("ar_turn_kind", ""),
        "turn_kind_true": sc.ar_kind, "t_min_true": tmin, "t_turn": t_turn,
        "turn_err": t_turn - tmin if sc.ar_kind == "minimum" else math.nan,
        "flagged": ("too few" in reason) or ("no growth" in reason),
        "cpu_ms_per_frame": 1000 * cpu / max(len(frames), 1),
    }  # fmt: skip
    return row, per


def summarise(samples: pd.DataFrame, frames: pd.DataFrame) -> pd.DataFrame:
    out = []
    for fam, s in samples.groupby("family", sort=False):
        fr = frames[frames.family == fam]
        ok = fr.r_eff_px.notna()
        te = s.turn_err.dropna().abs()
        kind_ok = ((s.turn_kind == "minimum") == (s.turn_kind_true == "minimum")).sum()
        row = {
            "family": fam, "size": s["size"].iloc[0], "n_movies": len(s), "n_growth": len(fr),
            "recall": float(ok.mean()),
            "r_eff_median_pct": float(fr.r_eff_err_pct[ok].median()) if ok.any() else math.nan,
            "r_eff_p95_pct": float(fr.r_eff_err_pct[ok].quantile(0.95)) if ok.any() else math.nan,
            "r_eff_signed_median_pct": float(fr.r_eff_signed_pct[ok].median()) if ok.any() else math.nan,
            "ar_median": float(fr.ar_err.dropna().median()) if fr.ar_err.notna().any() else math.nan,
            "fp_post": float(s.fp_post.mean()), "flagged": int(s.flagged.sum()),
            "turn_max_err": float(te.max()) if te.size else math.nan,
            "turn_kind_right": int(kind_ok),
            "onset_exact": int((s.onset_err == 0).sum()),
            "collapse_exact": int((s.collapse_err == 0).sum()),
            "cpu_ms_per_frame": float(s.cpu_ms_per_frame.median()),
        }  # fmt: skip
        row["pass"] = bool(
            row["recall"] >= GOALS["recall"]
            and row["r_eff_median_pct"] <= GOALS["r_eff_median_pct"]
            and row["r_eff_p95_pct"] <= GOALS["r_eff_p95_pct"]
            and not (row["ar_median"] > GOALS["ar_median"])
            and row["fp_post"] <= GOALS["fp_post"]
            and row["flagged"] == 0
            and not (row["turn_max_err"] > GOALS["turn_frames"])
        )
        out.append(row)
    return pd.DataFrame(out)


def chart(fam: pd.DataFrame, path: Path, tag: str, before: pd.DataFrame | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = [("recall", GOALS["recall"], "recall (growth frames)"),
            ("r_eff_median_pct", GOALS["r_eff_median_pct"], "R_eff median error %"),
            ("r_eff_p95_pct", GOALS["r_eff_p95_pct"], "R_eff p95 error %"),
            ("ar_median", GOALS["ar_median"], "AR median error"),
            ("fp_post", GOALS["fp_post"], "false positives after collapse"),
            ("turn_max_err", GOALS["turn_frames"], "AR-min time max error (frames)")]  # fmt: skip
    fig, axes = plt.subplots(len(cols), 1, figsize=(11, 2.1 * len(cols)), sharex=True)
    x = np.arange(len(fam))
    for ax, (c, goal, label) in zip(axes, cols, strict=True):
        v = fam[c].to_numpy(float)
        bad = v < goal if c == "recall" else v > goal
        ax.bar(x, np.nan_to_num(v), color=np.where(bad, "tab:red", "tab:blue"))
        if before is not None and c in before:
            b = before.set_index("family")[c].reindex(fam.family).to_numpy(float)
            ax.plot(x, b, "kx", label="before")
        ax.axhline(goal, color="k", lw=0.8, ls="--")
        ax.set_ylabel(label, fontsize=7)
    axes[-1].set_xticks(x, fam.family, rotation=40, ha="right", fontsize=8)
    fig.suptitle(f"Independent scenes II (redteam2){tag}: red = goal broken, x = before")
    fig.tight_layout()
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)


# --------------------------------------------------------------------------- workflow
def pressure_log(path: Path, sc: Scene, rng) -> None:
    """Comma-separated Arduino log with a header: 3 s of zero, a rise to Pc = 28 kPa at
    the onset, a plateau during the growth, then the collapse; ADC counts (ASDX 0-30 psi)."""
    pc, t_ramp = 28.0, 12.0
    t_on = 3.0 + t_ramp
    t_col = t_on + T_GROW_S
    lines = ["Pressure logger", "time_ms,adc"]
    for k in range(int((t_col + 2.0) * 80)):
        t = k / 80.0
        if t < 3.0:
            kpa = 0.0
        elif t < t_on:
            kpa = 0.97 * pc * (t - 3.0) / t_ramp
        elif t < t_col:
            kpa = pc * (0.97 + 0.03 * (t - t_on) / T_GROW_S)
        else:
            kpa = pc * math.exp(-(t - t_col) / 0.03)
        counts = 1024 * (0.1 + 0.8 * kpa / 206.843) + rng.normal(0, 0.5)
        lines.append(f"{int(t * 1000)},{int(np.clip(counts, 0, 1023))}")
    path.write_text("\n".join(lines) + "\n")


def run_workflow(items, work: Path) -> pd.DataFrame:
    data = work / "lab"
    (data / "movies").mkdir(parents=True, exist_ok=True)
    (data / "logs").mkdir(exist_ok=True)
    rng = np.random.default_rng(9)
    rows = ["sample\tgel\tbatch\trate_ul_min\tmovie\tpressure\tfps\tum_per_px"]
    for k, (sc, path, _) in enumerate(items):
        shutil.copy(path, data / "movies" / path.name)
        pressure_log(data / "logs" / f"{sc.name}.csv", sc, rng)
        rows.append(f"{sc.name}\tE\tb{k}\t{1000 * (k + 1)}\tmovies/{path.name}"
                    f"\tlogs/{sc.name}.csv\t{sc.fps:g}\t{sc.um_per_px:g}")  # fmt: skip
    (data / "samples.tsv").write_text("\n".join(rows) + "\n")
    run = work / "run"
    table = run_lab_folder(data, run)
    extra = []
    for sc, _, tr in items:
        fr = pd.read_csv(run / "results" / "frames" / f"{sc.name}.csv").set_index("frame")
        g = tr[tr.phase == "growth"].set_index("frame")
        r = fr["r_eff_mm"].reindex(g.index) * 1000 / sc.um_per_px
        e = (r / g.r_eff_px - 1).abs() * 100
        extra.append({"sample": sc.name, "recall": float(r.notna().mean()),
                      "r_eff_median_pct": float(e.median()),
                      "t_min_true_ms": 1000 * (sc.t_min_s - sc.t_off_s)
                      if sc.ar_kind == "minimum" else math.nan,
                      "turn_kind_true": sc.ar_kind})  # fmt: skip
    return table.merge(pd.DataFrame(extra), on="sample", how="left")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--no-1080", action="store_true")
    ap.add_argument("--families", default="", help="comma-separated subset")
    ap.add_argument("--keep", type=Path, default=None, help="folder for the movies (kept)")
    ap.add_argument("--reuse", action="store_true", help="reuse movies in --keep")
    ap.add_argument("--tag", default="", help="suffix of the output files")
    ap.add_argument("--config", type=Path, default=None, help="config.yaml (default: repo)")
    ap.add_argument("--baseline", default="", help="tag of an earlier run to chart as before")
    ap.add_argument("--workflow", type=int, default=0, help="run N samples through the CLI")
    ap.add_argument("--linear", action="store_true", help="linear light (no BT.709 OETF)")
    ap.add_argument("--auto-polarity", action="store_true",
                    help="the lab sets no bright_bubble: the config's (default auto) decides")  # fmt: skip
    args = ap.parse_args()
    if args.auto_polarity:
        DROPPED_OPTIONS.add("bright_bubble")
    OETF["bt709"] = not args.linear
    cfg = yaml.safe_load((args.config or ROOT / "config" / "config.yaml").read_text())
    scenes = family_scenes(args.reps, not args.no_1080)
    if args.families:
        keep = set(args.families.split(","))
        scenes = [s for s in scenes if s.family in keep]
    movies = args.keep or Path("/tmp/redteam2_movies")
    work = movies / f"work{args.tag}"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    OUT.mkdir(parents=True, exist_ok=True)
    rows, pers, items = [], [], []
    for sc in scenes:
        t0 = time.time()
        path, truth = make_movie(sc, movies, render=True)
        t1 = time.time()
        frames, meta, kin, cpu = run_stage(path, sc, work, cfg)
        row, per = score(sc, truth, frames, meta, kin, cpu)
        rows.append(row)
        pers.append(per)
        items.append((sc, path, truth))
        print(f"{sc.name:28s} render {t1 - t0:5.1f}s  recall {row['recall']:.3f}  "
              f"R_eff med {row['r_eff_median_pct']:.3f} p95 {row['r_eff_p95_pct']:.3f} %  "
              f"AR {row['ar_median']:.4f}  FP {row['fp_post']:.3f}  onset {row['onset_err']} "
              f"collapse {row['collapse_err']}  turn {row['turn_err']:+.2f} "
              f"[{row['turn_kind']}/{sc.ar_kind}]  {row['kinetics_status']} {row['reason'][:90]}",
              flush=True)  # fmt: skip
    samples, frames = pd.DataFrame(rows), pd.concat(pers, ignore_index=True)
    fam = summarise(samples, frames)
    samples.to_csv(OUT / f"redteam2_samples{args.tag}.csv", index=False)
    frames.to_csv(OUT / f"redteam2_frames{args.tag}.csv", index=False)
    fam.to_csv(OUT / f"redteam2_families{args.tag}.csv", index=False)
    before = None
    if args.baseline and (OUT / f"redteam2_families{args.baseline}.csv").exists():
        before = pd.read_csv(OUT / f"redteam2_families{args.baseline}.csv")
    chart(fam, OUT / f"redteam2{args.tag}.png", args.tag, before)
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(fam.drop(columns=["cpu_ms_per_frame"]).round(4).to_string(index=False))
    for big, lab in [(False, "640-class"), (True, "1920x1080")]:
        s = samples[samples["size"].isin(["1920x1080"]) == big]
        if not len(s):
            continue
        fr = frames[frames.scene.isin(s.scene)]
        ok = fr.r_eff_px.notna()
        print(f"{args.tag or 'run'} {lab}: {len(s)} movies, {len(fr)} growth frames, recall "
              f"{ok.mean():.4f}, R_eff median {fr.r_eff_err_pct[ok].median():.3f} % p95 "
              f"{fr.r_eff_err_pct[ok].quantile(0.95):.3f} %, AR median "
              f"{fr.ar_err.dropna().median():.4f}, FP {s.fp_post.mean():.4f}, flagged "
              f"{int(s.flagged.sum())}, onset exact {int((s.onset_err == 0).sum())}, collapse "
              f"exact {int((s.collapse_err == 0).sum())}")  # fmt: skip
    te = samples.turn_err.dropna().abs()
    print(
        f"AR-minimum time |err| median {te.median():.2f} max {te.max():.2f} frames over "
        f"{te.size} minimum movies ({int((te <= 1).sum())} within 1 frame)"
    )
    if args.workflow:
        pick = [it for it in items if it[0].family in ("shake", "fps120", "halo")][: args.workflow]
        table = run_workflow(pick or items[: args.workflow], work)
        table.to_csv(OUT / f"redteam2_workflow{args.tag}.csv", index=False)
        cols = ["sample", "status", "reason", "pc_kpa", "tau_ms", "fit_r2", "ar_turn_kind",
                "t_ar_turn_ms", "t_min_true_ms", "recall", "r_eff_median_pct"]  # fmt: skip
        print(table[[c for c in cols if c in table]].to_string(index=False))


if __name__ == "__main__":
    main()
