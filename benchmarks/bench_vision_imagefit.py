"""First growth frames below ``min_semi_minor_px`` by the image-model fit (segment step 12d).

python benchmarks/bench_vision_imagefit.py [--reps 3]

A scene family the demo does not make (drawn here, independently of ``cavrheo.synth`` and
the red-team generators): one first growth frame, b 3-9 px, AR 1-2, any angle, a dark rim
``max(2.5 k, 0.16 R)`` px wide (level 0.22-0.38 of the gel; "low" contrast: 0.86, interior
0.97) around a bright interior (0.85-0.97), drawn by 16 x 16 sub-pixel coverage, the needle
bar (8 k px wide, level 0.15) ending at the centre, Gaussian PSF of sd 0.5-2 px, then
Gaussian noise of 2.1-3.2 grey levels on a gel of 150-190 (redteam4's surviving noise
after its codec), rounded to 8 bit. k = 1 at "640x360" and 3 at "1080p" (redteam4's scale
of the needle and the rim's least width; the fit sees a patch, so the frame is a 96 x 96
px crop). The background is the mean of 10 such frames without the bubble. The start is
the truth off by 0.7 px, 10 % in the axes, 10 deg; the blur's start 1.15 x the PSF (as
the edge width / 1.349 of a good frame reads it).

Each case: :func:`cavrheo.segment.small_bubble_patch` + :func:`fit_small_bubble`; taken
when its R_eff sd is within ``max_clipped_r_eff_sd_fraction`` (1 %). Writes
results/benchmarks/vision_imagefit.csv (one row per fit) and prints, per (scale, b, PSF,
contrast): taken share, |error| median / max of the taken, the error over the stated sd
(spread), CPU per fit.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from cavrheo import segment

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"
N = 96


def frame(rng, cx, cy, a, b, ang, sigma, k, gel, levels, noise, bubble=True):
    s = 16
    ys, xs = np.mgrid[0 : N * s, 0 : N * s]
    xs = (xs + 0.5) / s - 0.5
    ys = (ys + 0.5) / s - 0.5
    t = np.ones((N * s, N * s))
    if bubble:
        c, sn = math.cos(ang), math.sin(ang)
        xr, yr = c * (xs - cx) + sn * (ys - cy), -sn * (xs - cx) + c * (ys - cy)
        u = np.sqrt((xr / a) ** 2 + (yr / b) ** 2)
        r = math.sqrt(a * b)
        q = 1 - max(2.5 * k, 0.16 * r) / r
        t = np.where(u < q, levels[1], np.where(u < 1, levels[0], 1.0))
    t = np.where((np.abs(xs - cx) <= 4.0 * k) & (ys <= cy), 0.15, t)
    img = gel * t.reshape(N, s, N, s).mean(axis=(1, 3))
    img = cv2.GaussianBlur(img, (0, 0), sigma) + rng.normal(0, noise, (N, N))
    return np.clip(np.round(img), 0, 255)


def case(seed, b, ar, sigma, k, contrast):
    rng = np.random.default_rng(seed)
    gel, noise = rng.uniform(150, 190), rng.uniform(2.1, 3.2)
    if contrast == "low":
        levels = (0.86, 0.97)
    else:
        levels = (rng.uniform(0.22, 0.38), rng.uniform(0.85, 0.97))
    cx, cy = N / 2 + rng.uniform(-0.5, 0.5), N / 2 + rng.uniform(-0.5, 0.5)
    ang = rng.uniform(0, math.pi)
    bgs = [frame(rng, cx, cy, 1, 1, 0, sigma, k, gel, levels, noise, False) for _ in range(10)]
    bg = segment.build_background(np.mean(bgs, axis=0).astype(np.float32), n_frames=10)
    img = frame(rng, cx, cy, ar * b, b, ang, sigma, k, gel, levels, noise)
    start = segment.EllipseFit(cx + 0.7, cy - 0.5, 1.1 * ar * b, 0.9 * b,
                               math.degrees(ang) + 10, 0.0, 0, (0.0,) * 6)  # fmt: skip
    opts = segment.SegmentOptions(transfer="linear")
    t0 = time.process_time()
    patch = segment.small_bubble_patch(img, bg, start, 1.15 * sigma, opts)
    fit = None if patch is None else segment.fit_small_bubble(*patch, start, 1.15 * sigma)
    cpu = time.process_time() - t0
    area, perim = segment.ellipse_area_perimeter_px(ar * b, b)
    truth = 2 * area / perim
    row = dict(seed=seed, b_px=b, ar=ar, psf_px=sigma, scale="1080p" if k > 1 else "640x360",
               contrast=contrast, r_eff_true_px=truth, cpu_s=cpu, fitted=fit is not None)  # fmt: skip
    if fit is not None:
        row.update(r_eff_px=fit.r_eff_px, err_pct=100 * (fit.r_eff_px / truth - 1),
                   sd_pct=100 * fit.r_eff_sd_px / fit.r_eff_px, psf_fit_px=fit.sigma_px,
                   residual_ratio=fit.residual_ratio, inflation=fit.inflation,
                   taken=fit.r_eff_sd_px <= 0.01 * fit.r_eff_px)  # fmt: skip
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    rows = []
    seed = 0
    for k in (1, 3):
        for contrast in ("normal", "low"):
            for b in (3.0, 4.0, 5.0, 6.0, 7.0, 9.0):
                for sigma in (0.5, 1.0, 1.5, 2.0):
                    for _ in range(args.reps):
                        seed += 1
                        ar = 1.0 + np.random.default_rng(seed + 1000).uniform(0, 1)
                        rows.append(case(seed, b, ar, sigma, k, contrast))
    df = pd.DataFrame(rows)
    df["taken"] = df.get("taken", False).fillna(False).astype(bool)
    OUT.mkdir(parents=True, exist_ok=True)
    df.to_csv(OUT / "vision_imagefit.csv", index=False)
    g = df.groupby(["scale", "contrast", "b_px", "psf_px"])
    summ = g.apply(lambda d: pd.Series({
        "n": len(d), "taken": int(d.taken.sum()),
        "abs_err_med_pct": d.err_pct[d.taken].abs().median(),
        "abs_err_max_pct": d.err_pct[d.taken].abs().max(),
        "z_rms": math.sqrt(np.nanmean((d.err_pct / d.sd_pct) ** 2)) if d.fitted.any() else math.nan,
        "cpu_ms": 1000 * d.cpu_s.median()}), include_groups=False)  # fmt: skip
    with pd.option_context("display.width", 200, "display.max_rows", 200):
        print(summ.round(2).to_string())
    t = df[df.taken]
    print(f"{len(df)} cases, {len(t)} taken; taken |error| median {t.err_pct.abs().median():.2f} % "
          f"p95 {t.err_pct.abs().quantile(0.95):.2f} % max {t.err_pct.abs().max():.2f} %; "
          f"error / stated sd RMS {math.sqrt(np.nanmean((df.err_pct / df.sd_pct) ** 2)):.2f}; "
          f"CPU per fit median {1000 * df.cpu_s.median():.0f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
