"""AR error of the segmenter against bubble size, edge blur, orientation and the needle.

Issue 9: at 640x360 the AR turn came out early by ~0.6 frame, half of it from a measured
AR error correlated with time (size). Here a bubble of FIXED true AR grows from b = 9 to
80 px (log-spaced, one clip per condition) so that any size-dependent AR error shows as
a trend. The frames are those of ``bench_vision_families.render`` (4x4 supersampled
polygon, lens rim, needle bar, vignetting, Gaussian PSF of sd ``psf`` px, shot + read noise,
libx264 CRF 16) with the PSF, the AR, the orientation and the needle varied. Each clip is
segmented by ``cavrheo.segment.segment_movie`` (the production path); the points of every
frame (``MovieResult.outlines``) are refitted by other ellipse fits (``cv2.fitEllipse``,
``cv2.fitEllipseAMS``, ``skimage.measure.EllipseModel`` geometric) to separate the fit
from the edge points. The curvature prediction for a blurred step: the 50 % crossing of a
step blurred by a Gaussian of sd s moves inward by s^2 kappa / 2, so the ends of the major
axis (kappa = a / b^2) come in more than those of the minor (b / a^2) and

    AR_measured / AR - 1 ~ -(s^2 / 2) (1 / b^2 - 1 / a^2).

Writes ``results/benchmarks/vision_ar_bias.csv`` (per frame) and ``vision_ar_bias.png``
(AR error against b, per PSF; per family)::

    python benchmarks/bench_vision_ar_bias.py            # the default grid (~44 clips)
    python benchmarks/bench_vision_ar_bias.py --quick    # 6 clips
"""

from __future__ import annotations

import argparse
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
    for name, fn in [("ls", cv2.fitEllipse), ("ams", cv2.fitEllipseAMS)]:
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
    other = list(itertools.product(["rough_1", "rough_2", "textured_rough_1", "low_contrast"],
                                   [0.8], [1.05, 1.3], [0.0, 30.0], [True], ["exact"],
                                   ["h264"]))  # fmt: skip
    return core + clean + other


def chart(df: pd.DataFrame) -> None:
    return  # TODO
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = df[df.phase == "growth"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    ax = axes[0]
    sm = g[(g.family == "smooth") & g.needle]
    for k, (psf, sub) in enumerate(sm.groupby("psf")):
        m = sub.groupby("b_px").agg(err=("ar_rel_err", "median"), pred=("ar_rel_pred", "median"))
        ax.plot(m.index, 1e3 * m.err, "o-", ms=3, color=f"C{k}", label=f"psf {psf:g} px")
        ax.plot(m.index, 1e3 * m.pred, "--", color=f"C{k}", lw=1)
    ax.set_title("smooth, with needle: AR/AR_true - 1 (dashed: -s^2/2 (1/b^2 - 1/a^2))",
                 fontsize=9)  # fmt: skip
    ax = axes[1]
    for k, (fam, sub) in enumerate(g[g.psf == 0.8].groupby("family")):
        m = sub.groupby("b_px").ar_rel_err.median()
        ax.plot(m.index, 1e3 * m, "o-", ms=3, color=f"C{k}", label=fam)
    ax.set_title("families at psf 0.8 px", fontsize=9)
    ax = axes[2]
    for k, col in enumerate(["ar_meas", "ar_direct", "ar_ls", "ar_ams", "ar_geometric"]):
        sub = g[(g.family == "smooth") & (g.psf == 0.8)]
        m = (sub[col] / sub.ar - 1).groupby(sub.b_px).median()
        ax.plot(m.index, 1e3 * m, "o-", ms=3, color=f"C{k}", label=col)
    ax.set_title("smooth, psf 0.8: the fits on the same points", fontsize=9)
    for ax in axes:
        ax.set_xscale("log")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("true semi-minor axis b (px)")
        ax.set_ylabel("AR relative error (x 1e-3)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "vision_ar_bias.png", dpi=110, metadata={"Software": None})


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    g = df[df.phase == "growth"].copy()
    g["b_bin"] = pd.cut(g.b_px, [8, 14, 22, 35, 55, 81])
    return g.pivot_table(index=["family", "renderer", "encode", "psf", "needle"],
                         columns="b_bin", values="ar_rel_err", aggfunc="median",
                         observed=True) * 1e3  # fmt: skip


def run(grid: list[tuple], **options) -> pd.DataFrame:
    parts = []
    for fam_name, psf, ar, angle, needle, renderer, encode in grid:
        source, truth = make_clip(FAMILIES[fam_name], psf=psf, ar=ar, angle_deg=angle,
                                  needle=needle, renderer=renderer, encode=encode)  # fmt: skip
        one = score_clip(source, truth, **options)
        for k, v in zip(KEYS, (fam_name, psf, ar, angle, needle, renderer, encode), strict=True):
            one[k] = v
        parts.append(one)
        print(fam_name, psf, ar, angle, needle, renderer, encode, flush=True)
    df = pd.concat(parts, ignore_index=True)
    df["ar_rel_err"] = df.ar_meas / df.ar - 1
    s2 = df.psf**2 + 1 / 12  # PSF and the pixel's own box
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
    with pd.option_context("display.width", 200):
        print("median AR relative error x 1e-3 by b (px):")
        print(summarise(df).to_string(float_format=lambda v: f"{v:.2f}"))


if __name__ == "__main__":
    main()
