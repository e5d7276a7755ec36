"""The movie tracker's growth window on the stability families: collapse, recall, clipping.

By hand (production method only, no baselines; a few seconds per movie)::

    python benchmarks/bench_vision_collapse.py                      # the default points
    python benchmarks/bench_vision_collapse.py --points diameter_over_height:4 --reps 4

Each point is a movie of ``bench_vision_scenes.family_truth(family, value, rep)`` (rendered,
no codec) measured by ``segment.segment_movie``. Per movie: onset and collapse against the
truth (``collapse_ok``: the collapse lies in (peak, collapse], the bench_vision_stability
rule), recall of the growth frames inside the detected window, the same over the growth
frames with at least 30 % of the drawn outline inside the frame (``recall_vis30``) and
the share of those within 3 % of the truth's R_eff (``within3_vis30``), R_eff median /
p95 |error| (%), and false positives after the collapse (truth ``post`` frames reported
as detected). Writes results/benchmarks/vision_collapse.csv and prints one line a movie
and the pooled numbers per family.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
from bench_vision_scenes import OUT
from bench_vision_stability import _visible_fraction, production_run

from cavrheo import synth

DEFAULT_POINTS = [
    "diameter_over_height:1.5",
    "diameter_over_height:2.5",
    "diameter_over_height:4",
    "occlusion_pct:10",
    "occlusion_pct:30",
    "rim_level:0.8",
    "rim_level:0.9",
    "rim_level:0.93",
    "remnant_branches:4",
    "remnant_branches:16",
    "rebound_pct:40",
    "rebound_pct:80",
]


def movie_row(job: tuple[str, float, int]) -> dict:
    """Scores of one movie of a family at one severity."""
    family, value, rep = job
    run = production_run(family, value, rep)
    truth, res, growth, rel = run.truth, run.res, run.growth, run.rel
    vis = np.array(
        [
            _visible_fraction(truth, synth.ellipse_at(truth, (f - truth.onset_frame) / truth.fps))
            for f in growth
        ]
    )
    v30 = vis >= 0.3
    err = 100 * np.abs(rel[np.isfinite(rel)])
    detected = run.detected
    return dict(
        family=family,
        value=value,
        rep=rep,
        sample=truth.sample,
        onset_true=truth.onset_frame,
        peak_true=truth.peak_frame,
        collapse_true=truth.collapse_frame,
        onset=res.onset_frame,
        collapse=res.collapse_frame,
        collapse_ok=run.collapse_ok,
        n_growth=len(growth),
        recall=float(np.isfinite(rel).mean()),
        n_vis30=int(v30.sum()),
        recall_vis30=float(np.isfinite(rel[v30]).mean()) if v30.any() else math.nan,
        within3_vis30=float((np.abs(rel[v30]) <= 0.03).mean()) if v30.any() else math.nan,
        r_eff_median_pct=float(np.median(err)) if len(err) else math.nan,
        r_eff_p95_pct=float(np.percentile(err, 95)) if len(err) else math.nan,
        r_eff_max_pct=float(err.max()) if len(err) else math.nan,
        fp=float(np.mean(detected > 0)) if len(detected) else math.nan,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", default=",".join(DEFAULT_POINTS),
                        help="comma-separated family:value")  # fmt: skip
    parser.add_argument("--reps", type=int, default=2, help="movies per point (rep 0..)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    args = parser.parse_args()
    jobs = []
    for point in args.points.split(","):
        family, value = point.split(":")
        jobs += [(family, float(value), rep) for rep in range(args.reps)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(movie_row, jobs))
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "vision_collapse.csv", index=False)
    cols = ["family", "value", "rep", "sample", "peak_true", "collapse_true", "onset",
            "collapse", "collapse_ok", "recall", "recall_vis30", "within3_vis30",
            "r_eff_median_pct", "r_eff_p95_pct", "fp"]  # fmt: skip
    with pd.option_context("display.width", 200, "display.max_rows", 500):
        print(table[cols].round(4).to_string(index=False))
        pooled = table.groupby(["family", "value"], sort=False).agg(
            collapse_ok=("collapse_ok", "mean"),
            recall=("recall", "mean"),
            recall_vis30=("recall_vis30", "mean"),
            within3_vis30=("within3_vis30", "mean"),
            fp=("fp", "mean"),
        )
        print(pooled.round(3).to_string())


if __name__ == "__main__":
    main()
