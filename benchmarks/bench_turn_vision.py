"""AR turn on the segmenter's own AR series, on vision scenes the demo does not make.

The scenes are those of ``bench_vision_families`` (independent of ``cavrheo.synth``):
smooth, rough 0.5/1/2 %, textured and low-contrast elliptic outlines, whose true AR is a
parabola in log(1 + frame) with its minimum between frames (``t_min = exp(lt_m) - 1``).
Each clip is segmented (``cavrheo.segment.segment_movie``) and the measured AR of the
growth frames goes to ``cavrheo.aspect_turn.ar_turn`` with every method. Reports the
frame-to-frame AR noise the segmenter actually produces (sd of the measured-minus-true AR
around its own running median, and the ``noise_sd`` the turn measures on the curve) and
the turn error in frames. Writes ``results/benchmarks/turn_vision.csv``::

    python benchmarks/bench_turn_vision.py --reps 4 --reps-1080 1
    python benchmarks/bench_turn_vision.py --reps 4 --reps-1080 1 --renderer exact
    python benchmarks/bench_turn_vision.py --reuse --methods split_cubic \
        --baseline /tmp/main_aspect_turn.py

``--baseline`` runs an older ``aspect_turn.py`` (its default estimator) as method
"baseline" on the same series.

``--renderer exact`` draws the same scenes with the outline exact (``bvf.render(polar=)``):
the default 4x4 polygon fill is itself off by up to ~0.05 px on a small bubble, which moves
its AR by ~1e-3, i.e. part of the "measured minus true" AR is the truth's own error.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import bench_vision_families as bvf  # noqa: E402

from cavrheo import aspect_turn, segment, video  # noqa: E402
from cavrheo.robust import robust_sd  # noqa: E402

FPS = 240.0


def true_minimum_frames(seed: int, w: int) -> float:
    """Growth frame of the true AR minimum: the draws of ``bvf.make_clip`` replayed."""
    rng = np.random.default_rng([seed, w, 11])
    rng.uniform(14, 22), rng.uniform(70, 85), rng.uniform(2, 4)
    rng.uniform(1.03, 1.08), rng.uniform(1.25, 1.35), rng.uniform(1.3, 1.45)
    lt_m = math.log1p(rng.uniform(0.3, 0.6) * bvf.N_GROWTH)
    return math.expm1(lt_m)


def segment_series(reps: int, reps_1080: int, renderer: str = "fill4") -> list[dict]:
    """Measured and true AR of the growth frames of every clip (segmenting is the cost)."""
    out = []
    sizes = [("640x360", 360, 640, reps), ("1920x1080", 1080, 1920, reps_1080)]
    for fam in [f for f in bvf.FAMILIES if f.elliptic]:
        for size, h, w, n_rep in sizes:
            for seed in range(n_rep):
                path, truth = bvf.make_clip(fam, seed, h, w, renderer=renderer)
                res = segment.segment_movie(video.iter_frames(path), fps=FPS, um_per_px=23040 / w)
                got = res.frames.set_index("frame").reindex(truth.frame)
                grow = truth.phase.to_numpy() == "growth"
                out.append(dict(family=fam.name, size=size, seed=seed,
                                ar_true=truth.ar.to_numpy()[grow], ar=got["ar"].to_numpy()[grow],
                                tm=true_minimum_frames(seed, w)))  # fmt: skip
    return out


def run(series: list[dict], methods: list[str], baseline=None) -> pd.DataFrame:
    rows = []
    for one in series:
        if True:
            if True:
                fam_name, size, seed = one["family"], one["size"], one["seed"]
                ar_true, ar, tm = one["ar_true"], one["ar"], one["tm"]
                t_frames = np.arange(ar.size, dtype=float)
                # the replayed draw must give the clip's own truth at the minimum frame
                fin = np.isfinite(ar)
                err = ar[fin] - ar_true[fin]
                d = err - pd.Series(err).rolling(5, center=True, min_periods=1).median().to_numpy()
                row = dict(family=fam_name, size=size, seed=seed, n_frames=int(fin.sum()),
                           true_min_frame=tm, ar_noise_sd=robust_sd(d) / math.sqrt(1 + math.pi / 10),
                           ar_bias=float(np.median(err)))  # fmt: skip
                for method in methods + (["baseline"] if baseline else []):
                    if method == "baseline":
                        turn = baseline.ar_turn(t_frames[fin] / FPS, ar[fin])
                    else:
                        turn = aspect_turn.ar_turn(t_frames[fin] / FPS, ar[fin], method=method)
                    e = turn.t_ms * FPS / 1e3 - tm if turn.kind == "minimum" else np.nan
                    rows.append({**row, "method": method, "kind": turn.kind,
                                 "error_frames": e, "se_frames": turn.t_se_ms * FPS / 1e3,
                                 "turn_noise_sd": turn.noise_sd})  # fmt: skip
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=4, help="clips per family at 640x360")
    parser.add_argument("--reps-1080", type=int, default=1, help="clips per family at 1080p")
    parser.add_argument("--methods", nargs="+", default=list(aspect_turn.TURN_METHODS))
    parser.add_argument("--reuse", action="store_true", help="reuse the segmented AR series")
    parser.add_argument(
        "--renderer",
        default="fill4",
        choices=["fill4", "exact"],
        help="the families' 4x4 polygon fill, or the outline drawn exactly",
    )
    parser.add_argument(
        "--baseline", default=None, help="an older aspect_turn.py, run as method 'baseline'"
    )
    args = parser.parse_args()
    bvf.OUT.mkdir(parents=True, exist_ok=True)
    tag = "" if args.renderer == "fill4" else f"_{args.renderer}"
    cache = bvf.OUT / f"turn_vision_series{tag}.pkl"
    if args.reuse and cache.exists():
        series = pd.read_pickle(cache)
    else:
        series = segment_series(args.reps, args.reps_1080, args.renderer)
        pd.to_pickle(series, cache)
    baseline = None
    if args.baseline:
        sys.path.insert(0, str(pathlib.Path(__file__).parent))
        from bench_turn import _load_baseline

        baseline = _load_baseline(args.baseline)
    df = run(series, args.methods, baseline)
    df.to_csv(bvf.OUT / f"turn_vision{tag}.csv", index=False, float_format="%.5g")
    g = df.groupby(["size", "method"])
    summary = pd.DataFrame(
        {
            "n": g.size(),
            "kind_minimum": g["kind"].apply(lambda k: (k == "minimum").mean()),
            "bias_frames": g["error_frames"].median(),
            "p95_abs_frames": g["error_frames"].apply(lambda e: e.abs().quantile(0.95)),
            "max_abs_frames": g["error_frames"].apply(lambda e: e.abs().max()),
            "within_1_frame": g["error_frames"].apply(lambda e: (e.abs() <= 1).mean()),
            "coverage_95": g.apply(
                lambda x: (x["error_frames"].abs() <= 1.96 * x["se_frames"]).mean(),
                include_groups=False,
            ),
            "ar_noise_sd_median": g["ar_noise_sd"].median(),
            "turn_noise_sd_median": g["turn_noise_sd"].median(),
        }
    )
    with pd.option_context("display.width", 200):
        print(summary.to_string(float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
