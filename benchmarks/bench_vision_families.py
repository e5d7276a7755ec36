"""Vision benchmark on scene families the demo does not make (issue 9). Run by hand::

    python benchmarks/bench_vision_families.py                  # all families
    python benchmarks/bench_vision_families.py --reps 1 --no-1080

The scenes are drawn here, independently of ``cavrheo.synth`` (only its H.264 writer is
used): a polar outline r(theta) = ellipse x (1 + roughness) x (1 + lobes), or a
superellipse "penny", is filled at 4x4 sub-pixel resolution (cv2.fillPoly, 1/16 px
vertices) with a lens profile from the distance to the outline (dark rim, bright centre),
optionally crack lines and bright specks inside, static dust and a needle bar outside,
vignetting, drift, one flash frame, a Gaussian PSF, shot + read noise, and libx264 CRF 16.
After the collapse (the bubble is gone within one frame) crack-like remnant lines stay
where the bubble was, fading. The truth is the exact polygon (2048 vertices): A, P,
R_eff = 2A/P, and the base ellipse's AR (scored only on elliptic families).
``--renderer exact`` draws the same scenes with the outline exact (pixel coverage from
16 x 16 sub-samples; the 4x4 fill moves a small bubble's drawn AR by ~1e-3, see
bench_vision_ar_bias.py); its clips and CSVs carry an ``_exact`` suffix.

The "laser" family copies the real laser-bubble movie of issue 9: 512x128 px, the bubble
grows far past the frame height (visible fraction of the outline from 100 % to ~20 %) and
shrinks back into view before it vanishes, dark interior with crack lines; the truth is
the circle radius.

Writes under results/benchmarks/:
- vision_families.csv: one row per (family, size, sample): recall over the growth frames,
  R_eff median / p95 |error| (%), AR median error, AR recall, post-collapse false positives,
  onset / collapse error, flagged-for-too-few-frames.
- vision_families_frames.csv: per-frame errors.
- vision_families_clipped.csv: laser family per frame (visible fraction, error, measures).
- vision_families.png: recall, R_eff error and post-collapse FP per family; laser error vs
  visible fraction.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import cv2
import numpy as np
import pandas as pd
from bench_vision_scenes import CLIPS, OUT

from cavrheo import segment, synth, transfer, video

SS = 4  # sub-pixel supersampling of the outline
N_PRE, N_GROWTH, N_POST = 15, 40, 20


@dataclass(frozen=True)
class Family:
    name: str
    rough_rms: float = 0.0  # RMS of the radius roughness, fraction (modes 3-20)
    lobes: float = 0.0  # amplitude of modes 3-5, fraction
    penny: bool = False  # superellipse n = 1.6, AR 2.5-3.5
    texture: bool = False  # crack lines + bright specks inside, dust outside, a flash
    rim_level: float = 0.32  # rim transmission (contrast 1 - rim_level)
    elliptic: bool = True  # AR truth is meaningful


FAMILIES = [
    Family("smooth"),
    Family("rough_0.5", rough_rms=0.005),
    Family("rough_1", rough_rms=0.01),
    Family("rough_2", rough_rms=0.02),
    Family("lobed", lobes=0.08, rough_rms=0.005, elliptic=False),
    Family("penny", penny=True, elliptic=False),
    Family("textured_rough_1", rough_rms=0.01, texture=True),
    Family("low_contrast", rim_level=0.7, rough_rms=0.005),
]


def _roughness(rng, theta, rms):
    if rms == 0:
        return np.zeros_like(theta)
    k = np.arange(3, 21)
    amp = rng.normal(size=len(k)) / np.sqrt(k / 3.0)  # gently falling spectrum
    phase = rng.uniform(0, 2 * np.pi, len(k))
    r = (amp[:, None] * np.cos(k[:, None] * theta[None, :] + phase[:, None])).sum(0)
    return r * rms / np.sqrt(np.mean(r**2))


def _outline(fam, rng_shape, theta, scale_px, ar, angle_deg):
    psi = theta - math.radians(angle_deg)
    a, b = math.sqrt(ar), 1 / math.sqrt(ar)
    if fam.penny:
        n = 1.6
        r = (np.abs(np.cos(psi) / a) ** n + np.abs(np.sin(psi) / b) ** n) ** (-1 / n)
    else:
        r = a * b / np.sqrt((b * np.cos(psi)) ** 2 + (a * np.sin(psi)) ** 2)
    r = r * (1 + _roughness(np.random.default_rng(rng_shape), theta, fam.rough_rms))
    if fam.lobes:
        g = np.random.default_rng(rng_shape + 1)
        k = g.integers(3, 6)
        r = r * (1 + fam.lobes * np.cos(k * theta + g.uniform(0, 6.3)))
    return scale_px * r


def _area_perimeter(x, y):
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    return area, float(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())


def _vignette(h, w, v=0.25):
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    rr = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    return 1 - v * rr


def _lens(mask_ss, scale_px, rim_level, interior):
    """Transmission inside the supersampled mask: rim near the edge, bright centre."""
    dist = cv2.distanceTransform(mask_ss, cv2.DIST_L2, 5) / SS
    z = np.clip((dist / max(scale_px, 1) - 0.3) / 0.2 + 0.5, 0, 1)
    t = rim_level + (interior - rim_level) * z * z * (3 - 2 * z)
    return np.where(mask_ss > 0, t, 1.0).astype(np.float32)


def _draw_lines(img_ss, lines, off, value, width_px):
    for pts in lines:
        p = np.rint(((pts - off) + 0.5) * SS * 16 - 8).astype(np.int32)
        cv2.polylines(img_ss, [p], False, float(value), max(1, int(width_px * SS)), cv2.LINE_AA, 4)


def _cracks(rng, cx, cy, radius, n):
    out = []
    for _ in range(n):
        ang = rng.uniform(0, 2 * np.pi)
        r0, r1 = rng.uniform(0, 0.3) * radius, rng.uniform(0.6, 0.95) * radius
        s = np.linspace(r0, r1, 12)
        wob = np.cumsum(rng.normal(0, 0.06, 12))
        out.append(np.column_stack([cx + s * np.cos(ang + wob), cy + s * np.sin(ang + wob)]))
    return out


N_SUB = 16  # exact renderer: sub-samples per pixel side on the outline's band


def _exact_transmission(trans, polar, *, fam, scale_px, interior, cracks):
    """The bubble drawn from its polar outline ``polar = (cx, cy, theta, r_px)``: each
    pixel's covered fraction from N_SUB x N_SUB sub-samples on a 2 px band about the
    outline (1/256 of a pixel: the outline is exact to ~1e-3 px, where the 4x4 fill of
    ``render`` is off by up to ~0.05 px, enough to move a small bubble's AR by 1e-3), the
    lens of ``_lens`` by the radial distance, crack lines drawn at 4x."""
    cx, cy, theta, r_px = polar
    h, w = trans.shape
    r_max = float(r_px.max())
    x0, x1 = max(int(cx - r_max) - 4, 0), min(int(cx + r_max) + 5, w)
    y0, y1 = max(int(cy - r_max) - 4, 0), min(int(cy + r_max) + 5, h)
    if x1 <= x0 or y1 <= y0:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float64)

    def outline_r(x, y):
        return np.interp(np.arctan2(y - cy, x - cx) % (2 * np.pi), theta, r_px, period=2 * np.pi)

    dist = outline_r(xx, yy) - np.hypot(xx - cx, yy - cy)  # radial, inside > 0, px
    cover = (dist > 0).astype(np.float64)
    band = np.abs(dist) < 2.0
    sub = (np.arange(N_SUB) + 0.5) / N_SUB - 0.5
    shape = (int(band.sum()), N_SUB, N_SUB)
    sx = np.broadcast_to(xx[band][:, None, None] + sub[None, None, :], shape).reshape(-1)
    sy = np.broadcast_to(yy[band][:, None, None] + sub[None, :, None], shape).reshape(-1)
    inside = np.hypot(sx - cx, sy - cy) < outline_r(sx, sy)
    cover[band] = inside.reshape(-1, N_SUB * N_SUB).mean(axis=1)
    z = np.clip((np.maximum(dist, 0) / max(scale_px, 1) - 0.3) / 0.2 + 0.5, 0, 1)
    t = fam.rim_level + (interior - fam.rim_level) * z * z * (3 - 2 * z)
    if cracks:
        lines = np.ones(((y1 - y0) * SS, (x1 - x0) * SS), np.float32)
        _draw_lines(lines, cracks, np.array([x0, y0]), 0.55, 1.2)
        t = t * cv2.resize(lines, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    trans[y0:y1, x0:x1] = 1 - cover * (1 - t)


def render(h, w, poly, *, fam, scale_px, base, rng, cracks=(), remnant=(), remnant_level=1.0,
           interior=0.95, flash=1.0, psf_px=0.8, polar=None):  # fmt: skip
    """One frame: the bubble polygon (or None), remnant lines, needle, noise (uint8);
    ``psf_px`` is the sd of the Gaussian PSF applied after the pixel integration. With
    ``polar = (cx, cy, theta, r_px)`` the bubble is drawn exactly from its polar outline
    (:func:`_exact_transmission`) instead of by the 4x4 polygon fill."""
    trans = np.ones((h, w), np.float32)
    if poly is not None and polar is not None:
        _exact_transmission(trans, polar, fam=fam, scale_px=scale_px, interior=interior,
                            cracks=cracks)  # fmt: skip
    elif poly is not None:
        x0 = max(int(math.floor(poly[:, 0].min())) - 4, 0)
        y0 = max(int(math.floor(poly[:, 1].min())) - 4, 0)
        x1 = min(int(math.ceil(poly[:, 0].max())) + 5, w)
        y1 = min(int(math.ceil(poly[:, 1].max())) + 5, h)
        # Pad the box so that a clipped bubble's distance-to-edge stays the outline's.
        pad = int(min(scale_px, 400))
        bx0, by0 = x0 - pad, y0 - pad
        bw, bh = x1 - x0 + 2 * pad, y1 - y0 + 2 * pad
        mask = np.zeros((bh * SS, bw * SS), np.uint8)
        # cv2.fillPoly also fills the pixels the boundary passes through (+0.5 sub-pixel
        # in radius, measured): shrink the star-shaped polygon by that much first.
        c = poly.mean(axis=0)
        d = np.hypot(*(poly - c).T)[:, None]
        shrunk = c + (poly - c) * np.maximum(1 - 0.5 / SS / np.maximum(d, 1e-9), 0)
        p = np.rint(((shrunk - [bx0, by0]) + 0.5) * SS * 16 - 8).astype(np.int32)
        cv2.fillPoly(mask, [p], 1, cv2.LINE_8, 4)
        t = _lens(mask, scale_px, fam.rim_level, interior)
        if cracks:
            lines = np.ones_like(t)
            _draw_lines(lines, cracks, np.array([bx0, by0]), 0.55, 1.2)
            t = np.where(mask > 0, t * lines, t)
        small = cv2.resize(t, (bw, bh), interpolation=cv2.INTER_AREA)
        trans[y0:y1, x0:x1] = small[pad : pad + y1 - y0, pad : pad + x1 - x0]
    if remnant and remnant_level < 1:
        lines = np.ones((h * SS // 2, w * SS // 2), np.float32)
        for pts in remnant:
            q = np.rint((pts + 0.5) * SS / 2 * 16 - 8).astype(np.int32)
            cv2.polylines(lines, [q], False, float(remnant_level), SS, cv2.LINE_AA, 4)
        trans *= cv2.resize(lines, (w, h), interpolation=cv2.INTER_AREA)
    img = base * trans * flash
    img = cv2.GaussianBlur(img, (0, 0), psf_px)
    sigma = np.sqrt(1.5**2 + 0.034 * np.maximum(img, 0))
    img = img + sigma * rng.standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _static_base(h, w, rng, *, needle_xy, texture, needle_width_px):
    base = 200 * _vignette(h, w)
    x, y = needle_xy
    bar = np.ones((h, w), np.float32)
    cv2.rectangle(bar, (int(x - needle_width_px / 2), 0), (int(x + needle_width_px / 2), int(y)),
                  0.18, -1)  # fmt: skip
    base = base * cv2.GaussianBlur(bar, (0, 0), 0.7)
    if texture:  # static dust: dark dots that the background model learns
        for _ in range(int(h * w / 4000)):
            cv2.circle(base, (int(rng.uniform(0, w)), int(rng.uniform(0, h))),
                       int(rng.integers(1, 3)), float(rng.uniform(120, 180)), -1)  # fmt: skip
    return base.astype(np.float32)


def make_clip(fam: Family, seed: int, h: int, w: int, codec: str = "libx264",
              renderer: str = "fill4"):  # fmt: skip
    """Encode (once) one sample of a family; returns path and per-frame truth.

    ``renderer``: ``fill4`` (the 4x4 polygon fill, the families' clips so far) or
    ``exact`` (the outline drawn exactly, ``render(polar=...)``); same draws either way.
    """
    tag = ("" if codec == "libx264" else f"_{codec}") + ("" if renderer == "fill4" else "_exact")
    path = CLIPS / f"family_{fam.name}_{w}x{h}_s{seed}{tag}.mp4"
    cached = path.exists()
    rng = np.random.default_rng([seed, w, 11])
    s = h / 360
    r0, r1, tau = rng.uniform(14, 22) * s, rng.uniform(70, 85) * s, N_GROWTH / rng.uniform(2, 4)
    ar_min, ar0, ar_end = rng.uniform(1.03, 1.08), rng.uniform(1.25, 1.35), rng.uniform(1.3, 1.45)
    if fam.penny:
        ar_min, ar0, ar_end = 2.5, 3.0, 3.5
    lt_m = math.log1p(rng.uniform(0.3, 0.6) * N_GROWTH)
    angle0 = rng.uniform(-90, 90)
    cx = w / 2 + rng.uniform(-0.05, 0.05) * w
    cy = h / 2 + rng.uniform(-0.05, 0.05) * h
    base = _static_base(h, w, rng, needle_xy=(cx, cy), texture=fam.texture,
                        needle_width_px=19.4 * s)  # fmt: skip
    theta = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    shape_seed = seed * 7 + 1
    remnant = _cracks(np.random.default_rng(seed + 5), cx, cy, r1 * 0.9, 6)
    rows, frames = [], []
    n = N_PRE + N_GROWTH + N_POST
    flash_frame = N_PRE + N_GROWTH // 2 if fam.texture else -1
    for i in range(n):
        t = i - N_PRE
        drift = 1 + 0.03 * math.sin(2 * math.pi * i / 480)
        poly, truth = None, dict(frame=i, phase="pre", r_eff_px=np.nan, ar=np.nan)
        cracks, polar = (), None
        if 0 <= t < N_GROWTH:
            lt = math.log1p(t)
            side = ar0 if lt < lt_m else ar_end
            ar = ar_min + (side - ar_min) * ((lt - lt_m) / (lt_m if lt < lt_m else
                                             math.log1p(N_GROWTH) - lt_m)) ** 2  # fmt: skip
            scale = r0 + r1 * (1 - math.exp(-t / tau))
            r = _outline(fam, shape_seed, theta, scale, ar, angle0 + 3 * math.sin(t / 9))
            poly = np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)])
            polar = (cx, cy, theta, r) if renderer == "exact" else None
            area, perim = _area_perimeter(poly[:, 0], poly[:, 1])
            truth.update(
                phase="growth", r_eff_px=2 * area / perim, ar=ar if fam.elliptic else np.nan
            )
            if fam.texture:
                cracks = _cracks(np.random.default_rng(seed + 9), cx, cy, scale * 0.9, 4)
        elif t >= N_GROWTH:
            truth["phase"] = "post"
        remnant_level = 1.0 if t < N_GROWTH else 0.45 + 0.5 * (t - N_GROWTH) / N_POST
        rows.append(truth)
        if cached:  # the truth is all that is needed
            continue
        frame = render(h, w, poly, fam=fam, scale_px=(poly is not None) and scale or 1.0,
                       base=base * drift, rng=rng, cracks=cracks, remnant=remnant,
                       remnant_level=remnant_level, polar=polar,
                       flash=1.25 if i == flash_frame else 1.0)  # fmt: skip
        frames.append(frame)
    if not cached:
        CLIPS.mkdir(parents=True, exist_ok=True)
        synth.write_movie(path, iter(frames), width_px=w, height_px=h, n_frames=n,
                          codec=codec, crf=16)  # fmt: skip
    return path, pd.DataFrame(rows)


def make_laser_clip(seed: int, h: int = 128, w: int = 512):
    """The real-style heavily clipped movie: a circle growing far past the frame height."""
    path = CLIPS / f"family_laser_{w}x{h}_s{seed}.mp4"
    rng = np.random.default_rng([seed, 77])
    cx, cy = w / 2 + rng.uniform(-20, 20), h / 2 + rng.uniform(-12, 12)
    fam = Family("laser", rough_rms=0.004, rim_level=0.25)
    base = _static_base(h, w, rng, needle_xy=(cx, -10), texture=False, needle_width_px=0)
    theta = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    rows, frames = [], []
    n_pre, n_grow, n_post = 6, 60, 12
    r_max = rng.uniform(170, 230)
    for i in range(n_pre + n_grow + n_post):
        t = i - n_pre
        poly, truth = None, dict(frame=i, phase="pre", r_eff_px=np.nan, visible_true=np.nan)
        cracks = ()
        if 0 <= t < n_grow:
            # Grows far past the frame height and shrinks back into view before it goes.
            radius = 25 + (r_max - 25) * math.sin(math.pi * t / (n_grow - 1)) ** 0.8
            r = _outline(fam, seed, theta, radius, 1.0, 0.0)
            poly = np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)])
            inside = (poly[:, 1] >= 1.5) & (poly[:, 1] <= h - 2.5)
            area, perim = _area_perimeter(poly[:, 0], poly[:, 1])
            truth.update(phase="growth", r_eff_px=radius, visible_true=float(inside.mean()),
                         r_eff_outline_px=2 * area / perim)  # fmt: skip
            cracks = _cracks(np.random.default_rng(seed + i // 5), cx, cy, radius * 0.8, 5)
        elif t >= n_grow:
            truth["phase"] = "post"
        frames.append(render(h, w, poly, fam=fam, scale_px=radius if poly is not None else 1.0,
                             base=base, rng=rng, cracks=cracks, interior=0.45))  # fmt: skip
        rows.append(truth)
    if not path.exists():
        CLIPS.mkdir(parents=True, exist_ok=True)
        synth.write_movie(path, iter(frames), width_px=w, height_px=h, n_frames=len(frames),
                          crf=16)  # fmt: skip
    return path, pd.DataFrame(rows)


SEGMENT_SET: dict = {}  # --set: segment options replaced for the run (e.g. transfer=linear)


def score(fam: Family, size: str, seed: int, path, truth: pd.DataFrame, um: float):
    t0 = time.process_time()
    info = video.probe(path)  # transfer auto: the container's tag, as segment_sample reads it
    curve = transfer.resolve_transfer(SEGMENT_SET.get("transfer", "auto"), info.transfer,
                                      info.code_range)[0]  # fmt: skip
    opts = segment.SegmentOptions.from_mapping({**SEGMENT_SET, "transfer": curve})
    res = segment.segment_movie(video.iter_frames(path), fps=240.0, um_per_px=um, options=opts)
    cpu = time.process_time() - t0
    got = res.frames.set_index("frame").reindex(truth.frame)
    frames = truth.copy()
    mm = um / 1000
    frames["r_eff_rel"] = got["r_eff_mm"].to_numpy() / (frames.r_eff_px * mm) - 1
    frames["ar_err"] = (got["ar"].to_numpy() - frames.ar).abs()
    frames["detected"] = got["detected"].to_numpy()
    frames["measures"] = got["measures"].to_numpy()
    frames["quality"] = got["quality"].to_numpy()
    frames["r_eff_sd_pct"] = 100 * (got["r_eff_sd_mm"] / got["r_eff_mm"]).to_numpy()
    grow = frames[frames.phase == "growth"]
    post = frames[frames.phase == "post"]
    meas = grow[np.isfinite(grow.r_eff_rel)]
    rel = meas.r_eff_rel.abs() * 100
    onset_true = int(grow.frame.min())
    collapse_true = int(post.frame.min())
    row = dict(
        family=fam.name, size=size, seed=seed, n_growth=len(grow),
        recall=len(meas) / len(grow),
        r_eff_median_pct=rel.median(), r_eff_p95_pct=rel.quantile(0.95), r_eff_max_pct=rel.max(),
        r_eff_bias_pct=100 * meas.r_eff_rel.median(),
        ar_recall=float(np.isfinite(grow.ar_err).mean()) if fam.elliptic else np.nan,
        ar_median=grow.ar_err.median() if fam.elliptic else np.nan,
        ar_p95=grow.ar_err.quantile(0.95) if fam.elliptic else np.nan,
        post_fp_detected=float((post.detected == 1).mean()),
        post_fp_measured=float(post.quality.isin(["ok", "clipped"]).mean()),
        onset_err=(res.onset_frame - onset_true) if res.onset_frame is not None else np.nan,
        collapse_err=(res.collapse_frame - collapse_true) if res.collapse_frame is not None
        else np.nan,
        too_few_frames=int(len(meas) < 8),
        cpu_ms_per_frame=1000 * cpu / len(frames),
    )  # fmt: skip
    frames.insert(0, "family", fam.name)
    frames.insert(1, "size", size)
    frames.insert(2, "seed", seed)
    return row, frames


def score_laser(seed: int):
    path, truth = make_laser_clip(seed)
    res = segment.segment_movie(video.iter_frames(path), fps=270000.0, um_per_px=2.76)
    got = res.frames.set_index("frame").reindex(truth.frame)
    out = truth.copy()
    out["r_eff_rel"] = got["r_eff_mm"].to_numpy() / (truth.r_eff_px * 2.76e-3) - 1
    out["visible"] = got["visible_fraction"].to_numpy()
    out["measures"] = got["measures"].to_numpy()
    out["quality"] = got["quality"].to_numpy()
    out["r_eff_sd_rel"] = got["r_eff_sd_mm"].to_numpy() / (truth.r_eff_px * 2.76e-3)
    out.insert(0, "seed", seed)
    return out


CONTRASTS = [0.3, 0.2, 0.15, 0.1, 0.07, 0.05, 0.04, 0.03, 0.02]  # rim contrast 1 - level


def _pixel_noise(path) -> float:
    """Robust per-pixel noise of the ratio frame / background, from two pre-roll frames."""
    it = video.iter_frames(path)
    f0, f1 = (next(it).astype(np.float32) for _ in range(2))
    it.close()
    d = (f1 - f0) / np.maximum(0.5 * (f0 + f1), 1.0)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(2))


def contrast_sweep(reps: int) -> pd.DataFrame:
    """Recall and R_eff error against the rim contrast, with the SNR it means (contrast /
    per-pixel noise measured on the clip), 640x360, 0.5 % roughness."""
    rows = []
    for c in CONTRASTS:
        fam = Family(f"contrast_{c:g}", rim_level=round(1 - c, 4), rough_rms=0.005)
        for seed in range(reps):
            path, truth = make_clip(fam, seed, 360, 640)
            row, _ = score(fam, "640x360", seed, path, truth, um=23040 / 640)
            row.update(contrast=c, pixel_noise=_pixel_noise(path))
            row["snr"] = c / row["pixel_noise"]
            rows.append(row)
            print(
                {
                    k: row[k]
                    for k in (
                        "family",
                        "seed",
                        "recall",
                        "r_eff_median_pct",
                        "r_eff_p95_pct",
                        "snr",
                        "post_fp_detected",
                    )
                },
                flush=True,
            )
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "vision_contrast.csv", index=False)
    agg = table.groupby("contrast", sort=False).agg(
        recall=("recall", "mean"), med=("r_eff_median_pct", "median"),
        p95=("r_eff_p95_pct", "max"), snr=("snr", "median"), fp=("post_fp_detected", "mean"),
    ).reset_index()  # fmt: skip
    bad = agg[(agg.recall < 0.98) | ~(agg.med <= 0.3) | ~(agg.p95 <= 1.5) | (agg.fp > 0.02)]
    brk = bad.contrast.max() if len(bad) else math.nan
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(agg.contrast, agg.recall, "o-", label="recall of growth frames")
    ax.plot(agg.contrast, np.minimum(agg.p95, 5) / 5, "s--", label="R_eff p95 |error| / 5 %")
    ax.axhline(0.98, color="r", ls=":", lw=1)
    if math.isfinite(brk):
        ax.axvline(brk, color="k", ls="--", lw=1)
        snr = float(agg.loc[agg.contrast == brk, "snr"].iloc[0])
        ax.annotate(f"break: contrast {brk:g}\n(SNR {snr:.1f} per pixel)", (brk, 0.5),
                    xytext=(5, 0), textcoords="offset points", fontsize=8)  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("rim contrast (1 - rim transmission); SNR = contrast / pixel noise")
    ax.set_ylim(-0.02, 1.05)
    noise = float(np.median(table.pixel_noise))
    top = ax.secondary_xaxis("top", functions=(lambda c: c / noise, lambda q: q * noise))
    top.set_xlabel("SNR per pixel")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(OUT / "vision_contrast.png", dpi=110, metadata={"Software": None})
    print(agg.to_string(index=False))
    print(f"break (largest contrast failing a target): {brk}")
    return table


def _chart(summary: pd.DataFrame, laser: pd.DataFrame, suffix: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agg = summary.groupby(["family", "size"], sort=False).agg(
        recall=("recall", "mean"), med=("r_eff_median_pct", "median"),
        p95=("r_eff_p95_pct", "median"), fp=("post_fp_detected", "mean"),
    ).reset_index()  # fmt: skip
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    for ax, col, label, target in [
        (axes[0, 0], "recall", "recall of growth frames", 0.98),
        (axes[0, 1], "med", "R_eff median |error| (%)  [p95 hatched]", 0.3),
        (axes[1, 0], "fp", "post-collapse false positives (detected)", 0.02),
    ]:
        for j, size in enumerate(agg["size"].unique()):
            sub = agg[agg["size"] == size]
            x = np.arange(len(sub)) + 0.4 * j
            ax.bar(x, sub[col], 0.4, label=size)
            if col == "med":
                ax.bar(x, sub["p95"], 0.4, fill=False, hatch="//", edgecolor="k", lw=0.3)
            ax.set_xticks(np.arange(len(sub)) + 0.2, sub["family"], rotation=30, fontsize=8)
        ax.axhline(target, color="r", lw=1, ls="--")
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=7)
    axes[0, 1].axhline(1.5, color="r", lw=1, ls=":")
    ax = axes[1, 1]
    g = laser[laser.phase == "growth"]
    ax.scatter(
        g.visible_true,
        100 * g.r_eff_rel.abs(),
        s=8,
        c=g.measures.map(
            {"circle": "C0", "ellipse": "C1", "outline+ellipse": "C2", "outline": "C3"}
        ).fillna("k"),
    )
    miss = g[~np.isfinite(g.r_eff_rel)]
    ax.scatter(miss.visible_true, np.full(len(miss), 5.5), marker="x", c="k", s=10)
    ax.axhline(3, color="r", ls="--", lw=1)
    ax.axvline(0.3, color="grey", ls=":", lw=1)
    ax.set_ylim(0, 6)
    ax.set_xlabel("true visible fraction of the outline")
    ax.set_ylabel("|R_eff error| (%)  (x: not measured)")
    ax.set_title("laser-style 512x128: circle (blue), ellipse (orange), outline (green)",
                 fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(OUT / f"vision_families{suffix}.png", dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=3, help="samples per family at 640x360")
    parser.add_argument("--reps-1080", type=int, default=1, help="samples per family at 1080p")
    parser.add_argument("--no-1080", action="store_true")
    parser.add_argument("--laser", type=int, default=3, help="laser-style clips")
    parser.add_argument("--codec", default="libx264", choices=["libx264", "libx265"])
    parser.add_argument("--families", default="", help="comma-separated subset")
    parser.add_argument(
        "--renderer",
        default="fill4",
        choices=["fill4", "exact"],
        help="4x4 polygon fill (default) or the outline drawn exactly",
    )
    parser.add_argument("--contrast-sweep", type=int, default=0, metavar="REPS",
                        help="only the rim-contrast sweep, REPS clips per contrast")  # fmt: skip
    parser.add_argument(
        "--set",
        default="",
        metavar="KEY=VALUE,...",
        help="segment options for the run, e.g. transfer=linear,fading_rim=0",
    )
    parser.add_argument("--tag", default="", help="suffix of the output files")
    args = parser.parse_args()
    for item in filter(None, args.set.split(",")):
        key, _, value = item.partition("=")
        SEGMENT_SET[key.strip()] = value.strip() if key.strip() == "transfer" else float(value)
    if args.contrast_sweep:
        contrast_sweep(args.contrast_sweep)
        return
    rows, frames = [], []
    sizes = [("640x360", 360, 640, args.reps)]
    if not args.no_1080:
        sizes.append(("1920x1080", 1080, 1920, args.reps_1080))
    chosen = [f for f in FAMILIES if not args.families or f.name in args.families.split(",")]
    suffix = (
        ("" if args.codec == "libx264" else f"_{args.codec}")
        + ("" if args.renderer == "fill4" else f"_{args.renderer}")
        + args.tag
    )
    for fam in chosen:
        for size, h, w, reps in sizes:
            for seed in range(reps):
                path, truth = make_clip(fam, seed, h, w, args.codec, args.renderer)
                row, fr = score(fam, size, seed, path, truth, um=23040 / w)
                rows.append(row)
                frames.append(fr)
                print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()},
                      flush=True)  # fmt: skip
    summary = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    summary.to_csv(OUT / f"vision_families{suffix}.csv", index=False)
    allf = pd.concat(frames, ignore_index=True)
    allf.to_csv(OUT / f"vision_families_frames{suffix}.csv", index=False)
    laser = pd.concat([score_laser(s) for s in range(args.laser)] or [pd.DataFrame()],
                      ignore_index=True)  # fmt: skip
    if args.laser:
        laser.to_csv(OUT / "vision_families_clipped.csv", index=False)
        _chart(summary, laser, suffix)
    for size in summary["size"].unique():
        f = allf[(allf["size"] == size) & (allf.phase == "growth")]
        m = f[np.isfinite(f.r_eff_rel)]
        post = allf[(allf["size"] == size) & (allf.phase == "post")]
        print(f"{size}: recall {len(m) / len(f):.3f}, R_eff median "
              f"{100 * m.r_eff_rel.abs().median():.3f} % p95 "
              f"{100 * m.r_eff_rel.abs().quantile(0.95):.3f} %, AR median "
              f"{f.ar_err.median():.4f} (AR given on {np.isfinite(f.ar_err).sum()} / "
              f"{f.ar.notna().sum()} elliptic frames), post-collapse FP "
              f"{(post.detected == 1).mean():.3f}, too-few-frames samples "
              f"{int(summary[summary['size'] == size].too_few_frames.sum())}")  # fmt: skip
    if not args.laser:
        return
    g = laser[(laser.phase == "growth") & (laser.visible_true >= 0.3)]
    ok = np.isfinite(g.r_eff_rel)
    within = ok & (g.r_eff_rel.abs() <= 0.03)
    print(f"laser (>= 30 % visible, {len(g)} frames): measured {ok.mean():.3f}, within 3 % of "
          f"the circle {within.mean():.3f}, median |err| {100 * g.r_eff_rel[ok].abs().median():.2f} %"
          f", models {g.measures[ok].value_counts().to_dict()}")  # fmt: skip
    post = laser[laser.phase == "post"]
    print(f"laser post-collapse FP {(post.quality.isin(['ok', 'clipped', 'unsure'])).mean():.3f}")


if __name__ == "__main__":
    main()
