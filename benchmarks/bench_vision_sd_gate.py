"""A frame's own R_eff sd against its R_eff error: would a gate on the stated sd of an
unclipped frame drop only wrong frames? Run by hand, never by pytest::

    python benchmarks/bench_vision_redteam4.py --keep /tmp/rt4 --no-big --laser 0   # the movies
    python benchmarks/bench_vision_sd_gate.py /tmp/rt4

Every ``*_640x360_*.mp4`` with its ``*_truth.csv`` (redteam4's layout: ``frame``, ``phase``,
``r_eff_px``) goes through ``segment_movie`` (default options); for the growth frames with
an R_eff it prints, per sd level, how many frames state a larger relative sd
(``r_eff_sd_mm / r_eff_mm``) and how many of those are more than 1.5 % off (the p95 goal).
Writes results/benchmarks/vision_sd_gate.csv (one row per frame).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo import segment, video

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"


def frames_of(folder: Path) -> pd.DataFrame:
    rows = []
    for movie in sorted(folder.glob("*_640x360_*.mp4")):
        truth_csv = movie.with_name(movie.stem + "_truth.csv")
        if not truth_csv.exists():
            continue
        truth = pd.read_csv(truth_csv)[["frame", "phase", "r_eff_px"]]
        res = segment.segment_movie(
            video.iter_frames(movie, gray=True), fps=240.0, um_per_px=1000.0
        )
        f = res.frames.merge(truth, on="frame")  # um_per_px 1000: r_eff_mm is in px
        f = f[(f["phase"] == "growth") & np.isfinite(f["r_eff_mm"])].copy()
        f["err"] = f["r_eff_mm"] / f["r_eff_px"] - 1.0
        f["sd_rel"] = f["r_eff_sd_mm"] / f["r_eff_mm"]
        f["movie"] = movie.name
        rows.append(f[["movie", "frame", "err", "sd_rel", "quality", "clipped", "measures"]])
    if not rows:
        raise SystemExit(f"no *_640x360_*.mp4 with a _truth.csv in {folder}")
    return pd.concat(rows, ignore_index=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folder", type=Path)
    args = parser.parse_args()
    d = frames_of(args.folder)
    OUT.mkdir(parents=True, exist_ok=True)
    d.to_csv(OUT / "vision_sd_gate.csv", index=False)
    wrong = d["err"].abs() > 0.015
    print(f"{len(d)} growth frames with an R_eff, {int(wrong.sum())} more than 1.5 % off")
    for level in (0.01, 0.02, 0.05):
        above = d["sd_rel"] > level
        print(f"sd > {100 * level:g} %: {int(above.sum())} frames, "
              f"{int((above & wrong).sum())} of them more than 1.5 % off")  # fmt: skip


if __name__ == "__main__":
    main()
