"""AR error of the segmenter against bubble size, edge blur, orientation and the needle.

Issue 9: at 640x360 the AR turn came out early by ~0.6 frame, half of it from a measured
AR error correlated with time (size). Here a bubble of FIXED true AR grows from b = 9 to
80 px (log-spaced, one clip per condition), so that any size-dependent AR error shows as
a trend. The frames are those of ``bench_vision_families.render`` (lens rim, needle bar,
vignetting, Gaussian PSF of sd ``psf`` px, shot + read noise, libx264 CRF 16) with the
PSF, the AR, the orientation and the needle varied, the outline drawn either exactly
(``renderer`` ``exact``: pixel coverage from 16 x 16 sub-samples) or by the families' 4x4
polygon fill (``fill4``), and encoded (``h264``) or left noise-free and unencoded
(``clean``: the deterministic part of the error), or noisy but unencoded (``raw``: the
codec's part is the difference to ``h264``). Each clip is segmented by
``cavrheo.segment.segment_movie`` (the production path) with the blur correction on
(``corrected``) and off (``uncorrected``, ``correct_edge_blur: false``) in the same run;
the points of every frame (``MovieResult.outlines``) are refitted by other ellipse fits
(``cv2.fitEllipse``, ``cv2.fitEllipseAMS``, a geometric fit by scipy least squares) to
separate the fit from the edge points. The curvature prediction for a blurred step: the
50 % crossing of a step blurred by a Gaussian of sd s moves inward by s^2 kappa / 2, so
the ends of the major axis (kappa = a / b^2) come in more than those of the minor
(b / a^2), and ``AR_measured / AR - 1 ~ -(s^2 / 2) (1 / b^2 - 1 / a^2)``.

Writes ``results/benchmarks/vision_ar_bias.csv`` (per frame and variant) and
``vision_ar_bias.png`` (AR error against b: per PSF, per family, exact vs 4x4 fill, the
other fits)::

    python benchmarks/bench_vision_ar_bias.py            # the grid (68 clips)
    python benchmarks/bench_vision_ar_bias.py --quick    # 6 clips
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import pathlib
import sys

import cv2
import numpy as np
import pandas as pd

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import bench_vision_families as bvf  # noqa: E402
from bench_vision_scenes import CLIPS, OUT  # noqa: E402

from cavrheo import segment, synth, video  # noqa: E402

H, W = 360, 640
N_PRE, N_GROW, N_POST = 12, 36, 8
B_RANGE_PX = (9.0, 80.0)
FAMILIES = {f.name: f for f in bvf.FAMILIES}


def make_clip(fam: bvf.Family, *, psf: float, ar: float, angle_deg: float, needle: bool,
              renderer: str = "exact", encode: str = "h264", seed: int = 0):  # fmt: skip
    """One clip of a bubble of fixed AR whose semi-minor axis grows over ``B_RANGE_PX``.

    ``renderer``: ``exact`` (``bvf.render(polar=...)``, the outline drawn exactly) or
    ``fill4`` (``bvf.render``'s 4x4 polygon fill, the families' clips so far). ``encode``: ``h264`` (CRF 16, returns the cached path), ``raw``
    (noise, no codec) or ``clean`` (no noise, no codec): these return the frames (list).
    """
    tag = f"arbias_{renderer}_{fam.name}_p{psf:g}_ar{ar:g}_a{angle_deg:g}_n{int(needle)}_s{seed}"
    path = CLIPS / f"{tag}_{W}x{H}.mp4"
    rng = np.random.default_rng([seed, int(100 * psf), int(1000 * ar), int(angle_deg) + 90])
    cx, cy = W / 2 + rng.uniform(-8, 8), H / 2 + rng.uniform(-8, 8)
    base = bvf._static_base(H, W, rng, needle_xy=(cx, cy), texture=fam.texture,
                            needle_width_px=19.4 if needle else 0)  # fmt: skip
    theta = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    b_px = np.geomspace(*B_RANGE_PX, N_GROW)
    rows, frames = [], []
    render = encode != "h264" or not path.exists()
    for i in range(N_PRE + N_GROW + N_POST):
        t = i - N_PRE
        r, row = None, dict(frame=i, phase="pre" if t < 0 else "post")
        scale = 1.0
        if 0 <= t < N_GROW:
            scale = b_px[t] * math.sqrt(ar)  # _outline's scale is sqrt(a b)
            r = bvf._outline(fam, seed * 7 + 1, theta, scale, ar, angle_deg)
            poly = np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)])
            area, perim = bvf._area_perimeter(poly[:, 0], poly[:, 1])
            row.update(phase="growth", b_px=b_px[t], a_px=b_px[t] * ar, ar=ar,
                       r_eff_px=2 * area / perim)  # fmt: skip
        rows.append(row)
        if not render:
            continue
        polar = (cx, cy, theta, r) if renderer == "exact" and r is not None else None
        frame = bvf.render(H, W, None if r is None else poly, fam=fam, scale_px=scale,
                           base=base, rng=_NoNoise() if encode == "clean" else rng,
                           psf_px=psf, polar=polar)  # fmt: skip
        frames.append(frame)
    truth = pd.DataFrame(rows)
    if encode != "h264":
        return frames, truth
    if frames:
        synth.write_movie(path, iter(frames), width_px=W, height_px=H, n_frames=len(frames),
                          crf=16)  # fmt: skip
    return path, truth


class _NoNoise:
    """Stands in for the generator of ``bvf.render``: a noise-free frame."""

    @staticmethod
    def standard_normal(shape, dtype=np.float64):
        return np.zeros(shape, dtype)


def _refits(points: np.ndarray) -> dict:
    """AR of other fits to the same points: OpenCV's LS and AMS, and the geometric fit
    (orthogonal distances, scipy least squares from the direct fit)."""
    from scipy.optimize import least_squares

    out = {}
    pts = points.astype(np.float64)
    mean = pts.mean(axis=0)
    p32 = (pts - mean).astype(np.float32)
    for name, fn in [("ls", cv2.fitEllipse), ("ams", cv2.fitEllipseAMS),
                     ("points", cv2.fitEllipseDirect)]:  # fmt: skip
        (_, _), (w, h), _ = fn(p32)
        out[f"ar_{name}"] = max(w, h) / min(w, h)
    fit = segment.fit_ellipse_direct(pts - mean)
    if fit is not None:
        x, y = (pts - mean).T
        p0 = [fit.cx_px, fit.cy_px, fit.a_px, fit.b_px, math.radians(fit.angle_deg)]
        sol = least_squares(lambda q: segment._ellipse_distance(q, x, y), p0, method="lm")
        a, b = abs(sol.x[2]), abs(sol.x[3])
        out["ar_geometric"] = max(a, b) / min(a, b)
    return out


def score_clip(source, truth: pd.DataFrame, **options) -> pd.DataFrame:
    frames = video.iter_frames(source) if isinstance(source, pathlib.Path) else iter(source)
    res = segment.segment_movie(frames, fps=240.0, um_per_px=36.0, **options)
    got = res.frames.set_index("frame").reindex(truth.frame)
    out = truth.copy()
    out["ar_meas"] = got["ar"].to_numpy()
    out["a_err_px"] = got["major_mm"].to_numpy() / 0.072 - out.a_px
    out["b_err_px"] = got["minor_mm"].to_numpy() / 0.072 - out.b_px
    out["r_eff_rel"] = got["r_eff_mm"].to_numpy() / (out.r_eff_px * 0.036) - 1
    out["edge_noise_px"] = got["edge_noise_px"].to_numpy()
    out["quality"] = got["quality"].to_numpy()
    pts = dict(res.outlines)
    refit = [(_refits(pts[f]) if f in pts and len(pts[f]) >= 6 else {}) for f in out.frame]
    return pd.concat([out.reset_index(drop=True), pd.DataFrame(refit)], axis=1)


KEYS = ["family", "psf", "ar_true", "angle_deg", "needle", "renderer", "encode"]


def _grid(quick: bool) -> list[tuple]:
    """(family, psf px, AR, angle deg, needle, renderer, encode) of every clip."""
    if quick:
        return [("smooth", 0.8, 1.3, 30.0, True, r, e)
                for r, e in [("exact", "clean"), ("exact", "h264"), ("fill4", "clean")]] + [
            ("smooth", p, 1.3, 30.0, True, "exact", "clean") for p in (0.5, 1.2)] + [
            ("smooth", 0.8, 1.3, 30.0, False, "exact", "clean")]  # fmt: skip
    core = list(itertools.product(["smooth"], [0.5, 0.8, 1.2, 1.6], [1.05, 1.3], [0.0, 30.0],
                                  [True, False], ["exact"], ["h264"]))  # fmt: skip
    clean = list(itertools.product(["smooth"], [0.5, 0.8, 1.2, 1.6], [1.3], [30.0], [True],
                                   ["exact", "fill4"], ["clean"]))  # fmt: skip
    raw = list(itertools.product(["smooth"], [0.5, 0.8, 1.2, 1.6], [1.3], [0.0, 30.0], [True],
                                 ["exact"], ["raw"]))  # fmt: skip
    other = list(itertools.product(["rough_0.5", "rough_1", "rough_2", "textured_rough_1",
                                    "low_contrast"],
                                   [0.8], [1.05, 1.3], [0.0, 30.0], [True], ["exact"],
                                   ["h264"]))  # fmt: skip
    return core + clean + raw + other


def _median_by_b(sub: pd.DataFrame, col: str = "ar_rel_err") -> pd.Series:
    return sub.groupby("b_px")[col].median()


def chart(df: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = df[df.phase == "growth"]
    variants = list(dict.fromkeys(g.variant))
    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    ax = axes[0, 0]
    sm = g[(g.family == "smooth") & (g.encode == "h264")]
    for k, (psf, sub) in enumerate(sm.groupby("psf")):
        for variant, ls in zip(variants, ["o-", "x--", "s:"], strict=False):
            m = _median_by_b(sub[sub.variant == variant])
            ax.plot(m.index, 1e3 * m, ls, ms=3, color=f"C{k}", label=f"psf {psf:g}, {variant}")
        pred = _median_by_b(sub, "ar_rel_pred")
        ax.plot(pred.index, 1e3 * pred, "-", color=f"C{k}", lw=0.6, alpha=0.6)
    ax.set_title("smooth, H.264, 640x360 (thin: -(s^2/2)(1/b^2 - 1/a^2), s^2 = psf^2 + 1/4)",
                 fontsize=9)  # fmt: skip
    ax = axes[0, 1]
    fam = g[(g.psf == 0.8) & (g.encode == "h264")]
    for k, (name, sub) in enumerate(fam.groupby("family")):
        for variant, ls in zip(variants, ["o-", "x--", "s:"], strict=False):
            m = _median_by_b(sub[sub.variant == variant])
            ax.plot(m.index, 1e3 * m, ls, ms=3, color=f"C{k}", label=f"{name}, {variant}")
    ax.set_title("families, psf 0.8 px, H.264 (rough: the truth is the base ellipse)",
                 fontsize=9)  # fmt: skip
    ax = axes[1, 0]
    clean = g[(g.encode == "clean") & (g.variant == variants[0])]
    for k, ((renderer, psf), sub) in enumerate(clean.groupby(["renderer", "psf"])):
        m = _median_by_b(sub)
        ax.plot(m.index, 1e3 * m, "o-" if renderer == "exact" else "x--", ms=3,
                color=f"C{k % 4}", label=f"{renderer}, psf {psf:g}")  # fmt: skip
    ax.set_title(f"noise-free, {variants[0]}: exact outline vs the 4x4 polygon fill "
                 "(the fill's own error)", fontsize=9)  # fmt: skip
    ax = axes[1, 1]
    sub = g[(g.family == "smooth") & (g.encode == "h264") & (g.variant == variants[0])]
    for k, col in enumerate(["ar_ls", "ar_ams", "ar_geometric"]):
        if col in sub:
            m = ((sub[col] - sub.ar_points) / sub.ar).groupby(sub.b_px).median()
            ax.plot(m.index, 1e3 * m, "o-", ms=3, color=f"C{k}", label=col[3:])
    ax.set_title("other fits minus cv2.fitEllipseDirect, same points", fontsize=9)
    for ax in axes.flat:
        ax.set_xscale("log")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("true semi-minor axis b (px)")
        ax.set_ylabel("AR relative error (x 1e-3)")
        ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(OUT / "vision_ar_bias.png", dpi=110, metadata={"Software": None})


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    g = df[df.phase == "growth"].copy()
    g["b_bin"] = pd.cut(g.b_px, [8, 14, 22, 35, 55, 81])
    return g.pivot_table(index=["family", "renderer", "encode", "psf", "variant"],
                         columns="b_bin", values="ar_rel_err", aggfunc="median",
                         observed=True) * 1e3  # fmt: skip


def _variants() -> dict[str, dict]:
    """Segmenter settings compared in one run (an older segment.py without the switch:
    the one it has)."""
    if "correct_edge_blur" not in {f.name for f in dataclasses.fields(segment.SegmentOptions)}:
        return {"as is": {}}
    return {"corrected": {}, "uncorrected": {"correct_edge_blur": False}}


def run(grid: list[tuple]) -> pd.DataFrame:
    parts = []
    for fam_name, psf, ar, angle, needle, renderer, encode in grid:
        source, truth = make_clip(FAMILIES[fam_name], psf=psf, ar=ar, angle_deg=angle,
                                  needle=needle, renderer=renderer, encode=encode)  # fmt: skip
        for variant, options in _variants().items():
            one = score_clip(source, truth, **options)
            keys = (fam_name, psf, ar, angle, needle, renderer, encode)
            for k, v in zip(KEYS, keys, strict=True):
                one[k] = v
            one["variant"] = variant
            parts.append(one)
        print(fam_name, psf, ar, angle, needle, renderer, encode, flush=True)
    df = pd.concat(parts, ignore_index=True)
    df["ar_rel_err"] = df.ar_meas / df.ar - 1
    df["ar_err_abs"] = (df.ar_meas - df.ar).abs()
    df["ar_rel_err_small"] = df.ar_rel_err.where(df.b_px < 22)
    # PSF, the pixel's box (1/12) and the bilinear ray samples (1/6, on average).
    s2 = df.psf**2 + 1 / 12 + 1 / 6
    df["ar_rel_pred"] = -s2 / 2 * (1 / df.b_px**2 - 1 / df.a_px**2)
    return df


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="6 clips instead of the grid")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    df = run(_grid(args.quick))
    df.to_csv(OUT / "vision_ar_bias.csv", index=False, float_format="%.6g")
    chart(df)
    g = df[(df.phase == "growth") & df.ar_meas.notna()]
    with pd.option_context("display.width", 200):
        print("median AR relative error x 1e-3 by b (px):")
        print(summarise(df).to_string(float_format=lambda v: f"{v:.2f}"))
        pooled = g.groupby(["renderer", "encode", "variant"]).agg(
            frames=("ar_rel_err", "size"),
            median_abs_ar_err=("ar_err_abs", "median"),
            median_rel_err_1e3=("ar_rel_err", lambda e: 1e3 * e.median()),
            b_under_22_rel_err_1e3=("ar_rel_err_small", lambda e: 1e3 * e.median()),
        )  # fmt: skip
        print(pooled.to_string(float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
