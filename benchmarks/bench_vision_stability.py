"""Where the segmentation methods break: error against one scene factor at a time. By hand::

    python benchmarks/bench_vision_stability.py [--reps 8]            # everything
    python benchmarks/bench_vision_stability.py --families-only [--quick] [--jobs 2]
    python benchmarks/bench_vision_stability.py --families-only --families penny_ar

Part 1, scene families the demo does not make (``bench_vision_scenes.FAMILIES``: boundary
roughness, lobes, penny-shaped cracks, textured interiors, occlusion, rebounds, flash
frames, low rim contrast, speckle, dust, a bubble bigger than a 512x128 frame, crack-like
remnants after the collapse). Each point is a demo-like movie (rendered, no codec) with
one factor changed; ``--family-reps`` movies per point (``--quick``: 1 movie, every other
severity). The production method is ``segment.segment_movie`` on the whole movie:
recall = growth frames (truth) with an R_eff inside the detected growth window
[onset, collapse); R_eff error median / p95 over them; false positives = frames after the
collapse (truth ``post``) reported as detected. The baselines of ``bench_vision_methods``
(and the production per-frame robust path) measure up to 8 growth frames per movie from a
pre-roll background (the onset frame left out). A method breaks at the first severity
where its recall < 95 %, its median |R_eff error| > 0.3 %, its p95 > 1.5 % or
(production) false positives > 2 % (the issue's targets). Writes results/benchmarks/vision_stability_families.csv,
vision_stability_families_breaks.csv and vision_stability_families.png (the independent
scenes of ``bench_vision_families.py`` on branch vision write vision_families.*).

Part 2 (below), single frames:

Baseline scene: 640x360, R_eff 30 px, AR 1.3, needle 19.4 px, default ``SceneStyle``
(sensor noise on, PSF sigma 0.7 px, rim at 0.32 of the background). One factor is swept
at a time: sensor noise, PSF blur, rim contrast, H.264 CRF, needle width, the fraction of
the outline outside the frame, bubble size. Each point is ``--reps`` frames at different
angles and noise draws, measured by every method of ``bench_vision_methods``.

Per method and point: median |R_eff error| (%), median |AR error|, the fraction of frames
without a result ("flagged": for the production method, a frame it marks unsure instead
of measuring) and the fraction measured with an R_eff error above 1.5 % ("wrong"). The
break point of a method is the first sweep value where its median error exceeds 1.5 % or
it returns nothing for half the frames. Writes results/benchmarks/vision_stability.csv,
vision_breakpoints.csv and vision_stability.png. A second part times the production
switching rule (cheap path + robust fallback) against the robust path on every frame.
"""

from __future__ import annotations

import argparse
import io
import math
import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import av
import cv2
import numpy as np
import pandas as pd
from bench_vision_methods import METHODS
from bench_vision_scenes import FAMILIES, OUT, family_truth, truth_of

from cavrheo import segment, synth
from cavrheo.synth import scene

# --- Part 1: scene families ----------------------------------------------------------

TARGETS = dict(recall=0.95, median_pct=0.3, p95_pct=1.5, fp=0.02)


def _visible_fraction(truth, state) -> float:
    """Fraction of the drawn outline inside the frame (720 angles)."""
    theta = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    r = scene.outline_polar_radius(state, theta)
    x, y = state.cx_px + r * np.cos(theta), state.cy_px + r * np.sin(theta)
    inside = (x >= 0) & (x <= truth.width_px - 1) & (y >= 0) & (y <= truth.height_px - 1)
    return float(inside.mean())


@dataclass
class ProductionRun:
    """One family movie through ``segment.segment_movie``, scored against its truth."""

    truth: object
    frames: list
    res: object
    table: pd.DataFrame  # synth.frame_truth_table
    growth: np.ndarray  # truth's growth frames
    rel: np.ndarray  # R_eff relative error per growth frame, NaN outside the found window
    detected: np.ndarray  # detected flag of the truth's post-collapse frames
    cpu_ms: float  # segmentation CPU per frame

    @property
    def collapse_ok(self) -> int:
        """The found collapse lies in (peak, collapse] of the truth."""
        c = self.res.collapse_frame
        return int(c is not None and self.truth.peak_frame < c <= self.truth.collapse_frame)


def growth_rel_errors(res, table, n_frames: int):
    """Growth frames (indices), their relative R_eff errors (NaN outside the found
    onset..collapse window or where unmeasured) and the measured rows reindexed on the
    truth's frames, for a segment_movie result against its truth table."""
    growth = table.index[table.phase == "growth"].to_numpy()
    got = res.frames.set_index("frame").reindex(table.frame)
    lo = res.onset_frame if res.onset_frame is not None else n_frames
    hi = res.collapse_frame if res.collapse_frame is not None else n_frames
    in_window = (growth >= lo) & (growth < hi)
    rel = got.r_eff_mm.to_numpy()[growth] / table.r_eff_mm.to_numpy()[growth] - 1
    return growth, np.where(in_window, rel, np.nan), got


def production_run(family: str, value: float, rep: int) -> ProductionRun:
    """Render one movie of a family, segment it and score R_eff inside the found window."""
    truth = family_truth(family, value, rep)
    frames = list(synth.iter_sample_frames(truth))
    table = synth.frame_truth_table(truth)
    t0 = time.process_time()
    res = segment.segment_movie(frames, fps=truth.fps, um_per_px=truth.um_per_px)
    cpu_ms = 1e3 * (time.process_time() - t0) / len(frames)
    growth, rel, got = growth_rel_errors(res, table, len(frames))
    post = table.index[table.phase == "post"].to_numpy()
    detected = got.detected.fillna(0).to_numpy()[post] if len(post) else np.zeros(0)
    return ProductionRun(truth, frames, res, table, growth, rel, detected, cpu_ms)


def family_point(job: tuple[str, float, int]) -> list[dict]:
    """Rows (one per method) for one movie of a family at one severity."""
    family, value, rep = job
    run = production_run(family, value, rep)
    truth, frames, growth, table = run.truth, run.frames, run.growth, run.table
    rel, detected, cpu_ms = run.rel, run.detected, run.cpu_ms
    vis = [
        _visible_fraction(truth, synth.ellipse_at(truth, (f - truth.onset_frame) / truth.fps))
        for f in growth[:: max(1, len(growth) // 8)]
    ]
    base = {
        "family": family,
        "value": value,
        "rep": rep,
        "sample": truth.sample,
        "visible_fraction": float(np.median(vis)),
    }
    rows = [
        {
            **base,
            "method": "production",
            "n": len(growth),
            "abs_rel": np.abs(rel).tolist(),
            "fp": float(np.mean(detected > 0)) if len(detected) else math.nan,
            "collapse_ok": run.collapse_ok,
            "cpu_ms_per_frame": cpu_ms,
        }
    ]
    n_bg = min(10, truth.onset_frame)
    model = segment.build_background(np.mean(frames[:n_bg], axis=0), n_frames=n_bg)
    tip = (truth.cx_px, truth.cy_px) if truth.variant.needle else None
    # The onset frame (motion-blurred in fast growths, a factor of part 2) is left out.
    later = growth[1:]
    pick = later[np.linspace(0, len(later) - 1, min(8, len(later))).round().astype(int)]
    for name, fn in METHODS.items():
        errs = []
        for f in pick:
            try:
                r_eff, _ = fn(frames[f], model, tip)
            except (ValueError, cv2.error, IndexError, ZeroDivisionError):
                r_eff = math.nan
            true_px = table.r_eff_mm[f] * 1e3 / truth.um_per_px
            errs.append(abs(r_eff / true_px - 1))
        rows.append(
            {
                **base,
                "method": name,
                "n": len(pick),
                "abs_rel": errs,
                "fp": math.nan,
                "collapse_ok": math.nan,
                "cpu_ms_per_frame": math.nan,
            }
        )
    return rows


def families(reps: int, quick: bool, jobs: int, only: list[str] | None = None) -> pd.DataFrame:
    todo = []
    for family, values in FAMILIES.items():
        if only and family not in only:
            continue
        vals = values[::2] if quick and len(values) > 3 else values
        if quick and values[-1] not in vals:
            vals = [*vals, values[-1]]
        todo += [(family, v, k) for v in vals for k in range(reps)]
    rows = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for out in pool.map(family_point, todo):
            rows += out
    return pd.DataFrame(rows)


def aggregate_families(raw: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (family, value, method), g in raw.groupby(["family", "value", "method"], sort=False):
        errs = np.array([e for lst in g.abs_rel for e in lst], dtype=float)
        ok = errs[np.isfinite(errs)]
        out.append(
            {
                "family": family,
                "value": value,
                "method": method,
                "n_frames": len(errs),
                "recall": len(ok) / len(errs) if len(errs) else math.nan,
                "r_eff_median_pct": 100 * float(np.median(ok)) if len(ok) else math.nan,
                "r_eff_p95_pct": 100 * float(np.quantile(ok, 0.95)) if len(ok) else math.nan,
                "fp_after_collapse": float(g.fp.mean()),
                "collapse_ok": float(g.collapse_ok.mean()),
                "visible_fraction": float(g.visible_fraction.median()),
                "cpu_ms_per_frame": float(g.cpu_ms_per_frame.mean()),
            }
        )
    return pd.DataFrame(out)


def _broken(row) -> bool:
    return bool(
        not row.recall >= TARGETS["recall"]
        or not row.r_eff_median_pct <= TARGETS["median_pct"]
        or not row.r_eff_p95_pct <= TARGETS["p95_pct"]
        or (
            row.fp_after_collapse == row.fp_after_collapse and row.fp_after_collapse > TARGETS["fp"]
        )
    )


def family_breaks(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (family, method), g in table.groupby(["family", "method"], sort=False):
        bad = g[[_broken(r) for r in g.itertuples()]]
        rows.append(
            {
                "family": family,
                "method": method,
                "break_value": bad.value.iloc[0] if len(bad) else None,
                "recall_min": g.recall.min(),
                "r_eff_p95_pct_max": g.r_eff_p95_pct.max(),
            }
        )
    return pd.DataFrame(rows)


def plot_families(table: pd.DataFrame, breaks: pd.DataFrame, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = list(dict.fromkeys(table.family))
    ncol = 4
    nrow = math.ceil(len(fams) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(16, 3.6 * nrow), squeeze=False)
    methods = list(dict.fromkeys(table.method))
    colours = dict(zip(methods, plt.cm.tab10.colors, strict=False))
    for ax, family in zip(axes.ravel(), fams, strict=False):
        g = table[table.family == family]
        ax2 = ax.twinx()
        for method in methods:
            m = g[g.method == method]
            c = colours[method]
            lw = 2.2 if method == "production" else 1.0
            ax.plot(
                m.value, m.r_eff_median_pct.clip(lower=1e-3), "o-", color=c, lw=lw, label=method
            )
            if method in ("production", "rays_robust"):
                ax2.plot(m.value, m.recall, "s:", color=c, lw=lw, alpha=0.6)
            if method == "production":
                ax.plot(
                    m.value,
                    m.r_eff_p95_pct.clip(lower=1e-3),
                    "^--",
                    color=c,
                    lw=1,
                    label="production p95",
                )
                if m.fp_after_collapse.notna().any():
                    ax2.plot(
                        m.value,
                        m.fp_after_collapse,
                        "x-",
                        color="crimson",
                        lw=1,
                        label="production FP after collapse",
                    )
            br = breaks[(breaks.family == family) & (breaks.method == method)].break_value
            if len(br) and br.iloc[0] is not None and br.iloc[0] == br.iloc[0]:
                # Break marks: a line for production, a triangle at the top for the others.
                if method == "production":
                    ax.axvline(br.iloc[0], color=c, lw=2, alpha=0.35)
                else:
                    ax.plot([br.iloc[0]], [50], "v", color=c, ms=7, clip_on=False)
        ax.axhline(TARGETS["median_pct"], color="grey", ls="--", lw=0.8)
        ax.axhline(TARGETS["p95_pct"], color="grey", ls=":", lw=0.8)
        ax.set_yscale("log")
        ax.set_ylim(1e-3, 100)
        ax2.set_ylim(-0.03, 1.03)
        ax.set_title(family, fontsize=10)
        ax.set_xlabel("severity", fontsize=8)
        ax.set_ylabel("|R_eff error| (%)", fontsize=8)
        ax2.set_ylabel("recall (squares) / FP", fontsize=7)
    for ax in axes.ravel()[len(fams) :]:
        ax.axis("off")
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    fig.suptitle(
        "Scene families: median (circles) and p95 (production, triangles) |R_eff error|, "
        "recall (squares), FP after collapse (x); break (recall < 95 %, median > 0.3 %, p95 > 1.5 % "
        "or FP > 2 %): production = vertical line, others = triangle at the top",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)


# --- Part 2: single frames, one optical factor at a time ------------------------------

H, W = 360, 640
BASE = dict(r_eff_px=30.0, ar=1.3, noise=1.0, psf=0.7, rim=0.32, crf=None, needle=19.4, out=0.0)
SWEEPS = {
    "noise": [1.0, 2.0, 4.0, 8.0, 16.0],  # x the default read noise and shot gain
    "psf": [0.7, 1.5, 3.0, 5.0, 8.0],  # PSF sigma, px
    "rim": [0.32, 0.5, 0.7, 0.8, 0.9],  # rim transmission (contrast = 1 - rim)
    "crf": [16, 23, 28, 33, 38, 45],  # H.264 CRF of an 8-frame clip
    "needle": [0.0, 19.4, 40.0, 60.0, 80.0],  # needle width, px
    "out": [0.0, 0.1, 0.25, 0.4, 0.55],  # fraction of the bubble's height out of frame
    "r_eff_px": [3.0, 5.0, 8.0, 12.0, 20.0, 60.0, 140.0],
}


def _scene(p: dict, angle: float, rng: np.random.Generator):
    """Background frame, bubble frame and the true ellipse for one parameter set."""
    style = scene.SceneStyle(
        psf_sigma_px=p["psf"],
        rim_level=p["rim"],
        needle_width_px=max(p["needle"], 1e-3),
        read_noise=1.5 * p["noise"],
        shot_gain=0.034 * p["noise"] ** 2,
    )
    a, b = synth.semi_axes_from_r_eff(p["r_eff_px"], p["ar"])
    # "out": the bubble centre is moved down until that fraction of its height (2a at
    # worst, the major axis is not vertical in general) lies below the bottom edge.
    cy = 175.0 if p["out"] == 0 else (H - 0.5) - (1 - 2 * p["out"]) * float(a)
    e = scene.EllipseState(317.3, cy, float(a), float(b), angle)
    tip = (317.3, cy) if p["needle"] > 0 else None
    frames = [
        scene.render_frame(H, W, None, style=style, needle_tip_xy_px=tip, rng=rng) for _ in range(6)
    ]
    frames += [scene.render_frame(H, W, e, style=style, needle_tip_xy_px=tip, rng=rng)] * 2
    if p["crf"] is not None:
        frames = _through_h264(frames, int(p["crf"]))
    return frames, e, tip


def _through_h264(frames: list[np.ndarray], crf: int) -> list[np.ndarray]:
    buf = io.BytesIO()
    with av.open(buf, "w", format="mp4") as out:
        st = out.add_stream("libx264", rate=240)
        st.width, st.height, st.pix_fmt = W, H, "yuv420p"
        st.options = {"crf": str(crf), "preset": "veryfast"}
        for f in frames:
            out.mux(st.encode(av.VideoFrame.from_ndarray(f, format="gray")))
        out.mux(st.encode())
    buf.seek(0)
    with av.open(buf) as cont:
        return [f.to_ndarray(format="gray") for f in cont.decode(video=0)]


def sweep(reps: int) -> pd.DataFrame:
    rows = []
    for factor, values in SWEEPS.items():
        for value in values:
            p = {**BASE, factor: value}
            rng = np.random.default_rng([zlib.crc32(factor.encode()), int(value * 100)])
            for k in range(reps):
                angle = -90 + 180 * (k + 0.37) / reps
                frames, e, tip = _scene(p, angle, rng)
                model = segment.build_background(np.mean(frames[:6], axis=0), n_frames=6)
                area, perim = scene.ellipse_area_perimeter(e.a_px, e.b_px)
                for name, fn in METHODS.items():
                    try:
                        r_eff, ar = fn(frames[-1], model, tip)
                    except (ValueError, cv2.error):
                        r_eff, ar = math.nan, math.nan
                    rows.append(
                        {
                            "factor": factor,
                            "value": value,
                            "method": name,
                            "rep": k,
                            "r_eff_rel": r_eff / (2 * area / perim) - 1,
                            "ar_abs": abs(ar - e.a_px / e.b_px),
                        }
                    )
        print(factor, flush=True)
    return pd.DataFrame(rows)


def aggregate(df: pd.DataFrame) -> pd.DataFrame:
    def agg(g):
        ok = g.dropna(subset=["r_eff_rel"])
        rel = ok.r_eff_rel.abs()
        return pd.Series(
            {
                "r_eff_median_pct": 100 * rel.median() if len(ok) else math.nan,
                "ar_median": ok.ar_abs.median() if len(ok) else math.nan,
                "flagged_fraction": 1 - len(ok) / len(g),
                "wrong_fraction": float((rel > 0.015).sum()) / len(g),
            }
        )

    cols = ["r_eff_rel", "ar_abs"]
    return df.groupby(["factor", "value", "method"], sort=False)[cols].apply(agg).reset_index()


def breakpoints(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (factor, method), g in table.groupby(["factor", "method"], sort=False):
        order = g if factor != "r_eff_px" else g.iloc[::-1]  # small bubbles are the hard end
        bad = order[(order.r_eff_median_pct > 1.5) | (order.flagged_fraction >= 0.5)]
        rows.append(
            {
                "factor": factor,
                "method": method,
                "break_value": bad.value.iloc[0] if len(bad) else None,
                "wrong_fraction_max": g.wrong_fraction.max(),
            }
        )
    return pd.DataFrame(rows)


def switching(n_samples: int) -> pd.DataFrame:
    """Cheap path + robust fallback (production) against the robust path on every frame."""
    rows = []
    for sample in ["E_8000_b1", "VE_1000_b2", "E_2000_b3", "VE_4000_b1"][:n_samples]:
        truth = truth_of(sample, W, H)
        frames = list(synth.iter_sample_frames(truth))
        table = synth.frame_truth_table(truth)
        growth = slice(truth.onset_frame, truth.onset_frame + truth.n_growth + 1)
        for robust_only in (False, True):
            t0 = time.perf_counter()
            res = segment.segment_movie(
                frames, fps=truth.fps, um_per_px=truth.um_per_px, robust_only=robust_only
            )
            dt = time.perf_counter() - t0
            got, ref = res.frames.iloc[growth], table.iloc[growth]
            rel = (got.r_eff_mm / ref.r_eff_mm - 1).abs()
            rows.append(
                {
                    "sample": sample,
                    "rule": "robust_every_frame" if robust_only else "cheap_then_robust",
                    "ms_per_frame": 1e3 * dt / len(frames),
                    "robust_fraction_growth": float((got.method == "rays-robust").mean()),
                    "r_eff_median_pct": 100 * rel.median(),
                    "r_eff_p95_pct": 100 * rel.quantile(0.95),
                    "ar_median": (got.ar - ref.ar).abs().median(),
                }
            )
            print(rows[-1], flush=True)
    return pd.DataFrame(rows)


def plot(table: pd.DataFrame, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    factors = list(SWEEPS)
    fig, axes = plt.subplots(2, 4, figsize=(14, 6.5))
    colours = dict(zip(METHODS, plt.cm.tab10.colors, strict=False))
    for ax, factor in zip(axes.ravel(), factors, strict=False):
        g = table[table.factor == factor]
        for method, c in colours.items():
            m = g[g.method == method]
            ax.plot(m.value, m.r_eff_median_pct.clip(lower=1e-3), "o-", color=c, label=method)
            if method == "rays_robust":
                ax2 = ax.twinx()
                ax2.plot(m.value, m.flagged_fraction, "s--", color=c, alpha=0.5)
                ax2.set_ylim(-0.05, 1.05)
                ax2.set_ylabel("production: flagged fraction", fontsize=7)
        ax.axhline(1.5, color="grey", ls="--", lw=1)
        ax.set_yscale("log")
        ax.set_title(factor)
        ax.set_ylabel("median |R_eff error| (%)", fontsize=8)
    axes.ravel()[-1].axis("off")
    axes.ravel()[0].legend(fontsize=7)
    fig.suptitle("Error against scene factors (dashed grey: 1.5 %); production flags beyond")
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=8, help="frames per sweep point")
    parser.add_argument("--switch-samples", type=int, default=4, help="clips for the rule")
    parser.add_argument("--family-reps", type=int, default=2, help="movies per family point")
    parser.add_argument("--quick", action="store_true", help="families: 1 movie, fewer points")
    parser.add_argument("--families-only", action="store_true", help="skip part 2")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (families)")
    parser.add_argument("--families", default="", help="comma-separated families (default all)")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    only = [f for f in args.families.split(",") if f]
    raw = families(1 if args.quick else args.family_reps, args.quick, args.jobs, only)
    fam = aggregate_families(raw)
    fam.to_csv(OUT / "vision_stability_families.csv", index=False)
    fb = family_breaks(fam)
    fb.to_csv(OUT / "vision_stability_families_breaks.csv", index=False)
    plot_families(fam, fb, OUT / "vision_stability_families.png")
    with pd.option_context("display.width", 200):
        print(fam.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        print(fb.to_string(index=False))
    print(f"families: {time.perf_counter() - t0:.0f} s wall", flush=True)
    if args.families_only:
        return
    per_frame = sweep(args.reps)
    table = aggregate(per_frame)
    table.to_csv(OUT / "vision_stability.csv", index=False)
    bp = breakpoints(table)
    bp.to_csv(OUT / "vision_breakpoints.csv", index=False)
    plot(table, OUT / "vision_stability.png")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(bp.to_string(index=False))
    sw = switching(args.switch_samples)
    sw.to_csv(OUT / "vision_switching.csv", index=False)
    print(sw.groupby("rule")[sw.columns[2:]].median().to_string())


if __name__ == "__main__":
    main()
