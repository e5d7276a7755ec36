"""Edge-on pennies (planar cracks) at AR >= 8: rays, tips and the tracked movie. By hand::

    python benchmarks/bench_vision_penny_rays.py [--ars 4,8,12] [--reps 4]
    git show main:src/cavrheo/segment.py > /tmp/seg_main.py
    python benchmarks/bench_vision_penny_rays.py --baseline /tmp/seg_main.py --ars 4,8,12,16,20
    python benchmarks/bench_vision_penny_rays.py --no-movies --cpu-clip CLIP.mp4 \\
        --baseline /tmp/seg_main.py --cpu-reps 5

For the ``penny_ar`` family of ``bench_vision_scenes`` (tip exponent 1, peak semi-major
axis 0.3 x the frame width, 640x360):

1. Rays (sample rep 0, the frame 5 before the peak, ``--rays``): ``polygon``, the exact
   drawn outline sampled at n equal angles about its centre and joined by straight lines
   (the perimeter, area and R_eff lost by equal-angle sampling alone); ``frame``,
   ``segment.measure_frame`` on that frame from the true centre with ``max_rays`` = n
   (``min_rays`` = min(96, n)); ``movie``, ``segment.segment_movie`` with those options,
   median R_eff error over the growth frames measured.
2. Movies (``--reps`` samples per AR, default options, the production method as
   ``bench_vision_stability.production_run`` scores it): recall of the growth frames
   inside the found window, median / p95 of |R_eff error| and the signed median, for this
   tree and, with ``--baseline SEGMENT_PY``, for that segment.py (same frames).
3. CPU (``--cpu-clip``): a movie decoded once into memory, ``segment_movie`` timed by
   ``time.process_time`` with this tree and the baseline, interleaved ``--cpu-reps``
   times; the ratio of the medians.

Writes results/benchmarks/vision_penny_rays.csv (part 2) and vision_penny_rays.png
(R_eff error and recall against AR, both trees).
"""

from __future__ import annotations

import argparse
import math
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from bench_vision import load_baseline  # noqa: E402
from bench_vision_scenes import OUT, family_truth  # noqa: E402
from bench_vision_stability import growth_rel_errors  # noqa: E402

from cavrheo import segment, synth, video  # noqa: E402
from cavrheo.synth import scene  # noqa: E402


def _polygon(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    return area, float(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())


def rays_part(ar: float, rays: list[int]) -> None:
    truth = family_truth("penny_ar", ar, 0)
    frames = list(synth.iter_sample_frames(truth))
    table = synth.frame_truth_table(truth).set_index("frame")
    growth = table.index[table.phase == "growth"]
    model = segment.build_background(np.mean(frames[:10], axis=0), n_frames=10)
    f = truth.peak_frame - 5
    state = synth.ellipse_at(truth, (f - truth.onset_frame) / truth.fps)
    th = np.linspace(-math.pi, math.pi, 20000, endpoint=False)
    r = scene.outline_polar_radius(state, th)
    a0, p0 = _polygon(r * np.cos(th), r * np.sin(th))
    for n in rays:
        t = np.linspace(-math.pi, math.pi, n, endpoint=False) + 0.01
        rr = scene.outline_polar_radius(state, t)
        a, p = _polygon(rr * np.cos(t), rr * np.sin(t))
        opts = segment.SegmentOptions(max_rays=n, min_rays=min(96, n))
        m = segment.measure_frame(frames[f], model, centre_xy_px=(state.cx_px, state.cy_px),
                                  radius_px=state.a_px, options=opts)  # fmt: skip
        res = segment.segment_movie(frames, fps=truth.fps, um_per_px=truth.um_per_px,
                                    options=opts)  # fmt: skip
        got = res.frames.set_index("frame")
        rel = 100 * (got.r_eff_mm[growth] / table.r_eff_mm[growth] - 1)
        print(
            f"AR {ar:g} (a {state.a_px:.0f} px, b {state.b_px:.1f} px), {n} rays: "
            f"polygon P {100 * (p / p0 - 1):+.2f} % A {100 * (a / a0 - 1):+.2f} % "
            f"R_eff {100 * ((a / p) / (a0 / p0) - 1):+.2f} %; "
            f"frame ({'ok' if m.ok else 'not ok'}) P {100 * (m.perimeter_px / p0 - 1):+.2f} % "
            f"A {100 * (m.area_px2 / a0 - 1):+.2f} % "
            f"R_eff {100 * (m.r_eff_px / (2 * a0 / p0) - 1):+.2f} %; "
            f"movie R_eff median {rel.median():+.2f} % recall {rel.notna().mean():.2f}",
            flush=True,
        )


def _score(module, truth, frames, table) -> dict:
    """Recall and R_eff errors of one movie (growth frames inside the found window)."""
    res = module.segment_movie(frames, fps=truth.fps, um_per_px=truth.um_per_px)
    growth, rel, _ = growth_rel_errors(res, table, len(frames))
    return {"n_growth": len(growth), "rel": rel[np.isfinite(rel)]}


def movies_part(ars: list[float], reps: int, baseline) -> pd.DataFrame:
    trees = {"this": segment, **({"baseline": baseline} if baseline is not None else {})}
    rows = []
    for ar in ars:
        for rep in range(reps):
            truth = family_truth("penny_ar", ar, rep)
            frames = list(synth.iter_sample_frames(truth))
            table = synth.frame_truth_table(truth)
            b_peak = synth.ellipse_at(truth, truth.growth_window_s).b_px
            for tree, module in trees.items():
                s = _score(module, truth, frames, table)
                rows.append({"tree": tree, "ar": ar, "rep": rep, "sample": truth.sample,
                             "b_peak_px": b_peak, "n_growth": s["n_growth"],
                             "rel": s["rel"]})  # fmt: skip
    raw = pd.DataFrame(rows)
    out = []
    for (tree, ar), g in raw.groupby(["tree", "ar"], sort=False):
        rel = np.concatenate(list(g.rel))
        n = int(g.n_growth.sum())
        out.append({
            "tree": tree, "ar": ar, "movies": len(g), "b_peak_px": float(g.b_peak_px.median()),
            "growth_frames": n, "recall": len(rel) / n if n else math.nan,
            "r_eff_median_pct": 100 * float(np.median(np.abs(rel))) if len(rel) else math.nan,
            "r_eff_p95_pct": 100 * float(np.quantile(np.abs(rel), 0.95)) if len(rel) else math.nan,
            "r_eff_signed_median_pct": 100 * float(np.median(rel)) if len(rel) else math.nan,
        })  # fmt: skip
    return pd.DataFrame(out)


def chart(table: pd.DataFrame) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for tree, g in table.groupby("tree", sort=False):
        style = "-o" if tree == "this" else "--s"
        axes[0].plot(g.ar, g.r_eff_median_pct, style, label=f"{tree}: median")
        axes[0].plot(g.ar, g.r_eff_p95_pct, style, alpha=0.5, label=f"{tree}: p95")
        axes[1].plot(g.ar, g.recall, style, label=tree)
    axes[0].axhline(1.0, color="k", lw=0.8, ls=":", label="goal: median 1 %")
    axes[0].axhline(1.5, color="r", lw=0.8, ls=":", label="issue: p95 1.5 %")
    axes[0].set(xlabel="penny AR", ylabel="|R_eff error| (%)", yscale="log",
                title="penny_ar movies, 640x360")  # fmt: skip
    axes[1].set(xlabel="penny AR", ylabel="recall (growth frames)", ylim=(0, 1.05))
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "vision_penny_rays.png", dpi=110, metadata={"Software": None})
    plt.close(fig)


def cpu_part(clip: str, baseline, reps: int) -> None:
    frames = list(video.iter_frames(clip))
    trees = {"this": segment, **({"baseline": baseline} if baseline is not None else {})}
    cpu = {k: [] for k in trees}
    # One untimed pass each (imports, caches); its tables are compared.
    first = {k: m.segment_movie(iter(frames), fps=240.0, um_per_px=5.0) for k, m in trees.items()}
    if "baseline" in first:
        a, b = (first[k].frames.drop(columns=["method"]) for k in ("this", "baseline"))
        print(f"frame tables identical: {a.equals(b)}; R_eff max |difference| "
              f"{float((a.r_eff_mm - b.r_eff_mm).abs().max()):.3g} mm")  # fmt: skip
    for _ in range(reps):
        for tree, module in trees.items():
            t0 = time.process_time()
            module.segment_movie(iter(frames), fps=240.0, um_per_px=5.0)
            cpu[tree].append(1e3 * (time.process_time() - t0) / len(frames))
    med = {k: float(np.median(v)) for k, v in cpu.items()}
    text = ", ".join(f"{k} {med[k]:.2f} ms (all {np.round(cpu[k], 2).tolist()})" for k in med)
    print(f"CPU per frame, {len(frames)} frames of {clip}, median of {reps}: {text}")
    if "baseline" in med:
        print(f"ratio this / baseline: {med['this'] / med['baseline']:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ars", default="4,8,12", help="comma-separated penny ARs")
    parser.add_argument("--rays", default="128,256,512", help="comma-separated max_rays")
    parser.add_argument("--reps", type=int, default=4, help="movies per AR (part 2)")
    parser.add_argument("--baseline", default="", metavar="SEGMENT_PY", help="compare with")
    parser.add_argument("--no-rays", action="store_true", help="skip part 1")
    parser.add_argument("--no-movies", action="store_true", help="skip part 2")
    parser.add_argument("--cpu-clip", default="", help="movie for part 3")
    parser.add_argument("--cpu-reps", type=int, default=5, help="interleaved repetitions")
    args = parser.parse_args()
    baseline = load_baseline(args.baseline) if args.baseline else None
    ars = [float(v) for v in args.ars.split(",")]
    if not args.no_rays:
        for ar in ars:
            rays_part(ar, [int(v) for v in args.rays.split(",")])
    if not args.no_movies:
        table = movies_part(ars, args.reps, baseline)
        OUT.mkdir(parents=True, exist_ok=True)
        table.to_csv(OUT / "vision_penny_rays.csv", index=False)
        chart(table)
        with pd.option_context("display.width", 200):
            print(table.round(3).to_string(index=False))
    if args.cpu_clip:
        cpu_part(args.cpu_clip, baseline, args.cpu_reps)


if __name__ == "__main__":
    main()
