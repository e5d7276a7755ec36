"""A frame's own R_eff sd against its R_eff error: would a gate on the stated sd of an
unclipped frame drop only wrong frames? Run by hand, never by pytest::

    python benchmarks/bench_vision_redteam4.py --keep /tmp/rt4 --no-big --laser 0   # the movies
    python benchmarks/bench_vision_sd_gate.py /tmp/rt4
    python benchmarks/bench_vision_sd_gate.py --csv results/benchmarks/redteam2_frames_X.csv \\
        --csv results/benchmarks/vision_families_frames_X.csv ...   # any bench's frames CSV
    python benchmarks/bench_vision_sd_gate.py --demo /work/ci10/results   # a finished demo run

Folder mode: every ``*_640x360_*.mp4`` with its ``*_truth.csv`` (redteam4's layout:
``frame``, ``phase``, ``r_eff_px``) goes through ``segment_movie`` (default options).
``--csv``: a per-frame table of bench_vision_small / _families / _redteam / _redteam2 /
_redteam3 / _redteam4 (their ``r_eff_sd_pct`` column: 100 ``r_eff_sd_mm / r_eff_mm``, and
their error column: ``r_eff_rel``, ``r_eff_signed_pct``, ``signed_pct`` or
``r_eff_err_pct``); growth frames only (``phase``, where the table has one); with a
``tree`` column (bench_vision_small ``--baseline``) each tree is its own set.
``--demo RESULTS``: ``RESULTS/frames/*.csv`` against ``RESULTS/demo/truth/frames/*.csv``.

For each set, over the growth frames with an R_eff: how many there are, how many are more
than 1.5 % off (the p95 goal), and per sd level (0.5, 1, 1.5, 2 % of R_eff) how many state a
larger relative sd and how many of those are more than 1.5 % off. ``clipped`` frames (their
own gate, ``max_clipped_r_eff_sd_fraction``) are counted apart where the table says which
they are. Frames above 1 % are listed. Writes results/benchmarks/vision_sd_gate.csv (one
row per set and level).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo import segment, video

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"
LEVELS = (0.005, 0.01, 0.015, 0.02)
WRONG = 0.015  # the p95 goal: a frame further off should have been unsure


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


def frames_of_csv(path: Path) -> dict[str, pd.DataFrame]:
    """The growth frames with an R_eff of one bench's per-frame table: err and sd_rel as
    fractions (err signed where the table has the sign), per tree."""
    t = pd.read_csv(path)
    if "phase" in t:
        t = t[t["phase"] == "growth"]
    if "r_eff_sd_pct" not in t:
        raise SystemExit(f"{path}: no r_eff_sd_pct column (re-run the bench)")
    for col, scale in (("r_eff_rel", 1.0), ("r_eff_signed_pct", 0.01), ("signed_pct", 0.01),
                       ("r_eff_err_pct", 0.01)):  # fmt: skip
        if col in t:
            t = t.assign(err=t[col] * scale)
            break
    else:
        raise SystemExit(f"{path}: no R_eff error column")
    t = t.assign(sd_rel=t["r_eff_sd_pct"] / 100.0)
    t = t[np.isfinite(t["err"])]
    name = path.stem
    movie = next((c for c in ("scene", "variant", "family") if c in t), None)
    t = t.assign(movie=t[movie].astype(str) + ("_s" + t["seed"].astype(str) if "seed" in t else ""))
    if "tree" in t:
        return {f"{name}[{tree}]": s for tree, s in t.groupby("tree", sort=False)}
    return {name: t}


def frames_of_demo(results: Path) -> pd.DataFrame:
    rows = []
    for got_csv in sorted((results / "frames").glob("*.csv")):
        truth_csv = results / "demo" / "truth" / "frames" / got_csv.name
        if not truth_csv.exists():
            continue
        got = pd.read_csv(got_csv)
        truth = pd.read_csv(truth_csv)[["frame", "phase", "r_eff_mm"]]
        f = got.merge(truth, on="frame", suffixes=("", "_true"))
        f = f[(f["phase"] == "growth") & np.isfinite(f["r_eff_mm"])].copy()
        f["err"] = f["r_eff_mm"] / f["r_eff_mm_true"] - 1.0
        f["sd_rel"] = f["r_eff_sd_mm"] / f["r_eff_mm"]
        f["movie"] = got_csv.stem
        rows.append(f[["movie", "frame", "err", "sd_rel", "quality", "clipped", "measures"]])
    if not rows:
        raise SystemExit(f"no frames with a truth under {results}")
    return pd.concat(rows, ignore_index=True)


def table(name: str, d: pd.DataFrame) -> list[dict]:
    """One row per level: frames above it, and how many of them are more than 1.5 % off."""
    clipped = d["clipped"].astype(bool) if "clipped" in d else pd.Series(False, index=d.index)
    if "quality" in d:
        clipped = clipped | (d["quality"] == "clipped")
    u = d[~clipped]
    wrong = u["err"].abs() > WRONG
    rows = []
    for level in LEVELS:
        above = u["sd_rel"] > level
        rows.append(dict(set=name, frames=len(d), clipped=int(clipped.sum()), unclipped=len(u),
                         wrong=int(wrong.sum()), level_pct=100 * level, above=int(above.sum()),
                         above_wrong=int((above & wrong).sum())))  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folder", type=Path, nargs="?", help="redteam4-style movie folder")
    parser.add_argument("--csv", type=Path, action="append", default=[], help="frames CSV")
    parser.add_argument("--demo", type=Path, help="a finished demo run's results folder")
    parser.add_argument("--out", default="vision_sd_gate.csv")
    args = parser.parse_args()
    sets: dict[str, pd.DataFrame] = {}
    if args.folder is not None:
        d = frames_of(args.folder)
        OUT.mkdir(parents=True, exist_ok=True)
        d.to_csv(OUT / "vision_sd_gate_frames.csv", index=False)
        sets[args.folder.name] = d
    for path in args.csv:
        sets.update(frames_of_csv(path))
    if args.demo is not None:
        sets["demo"] = frames_of_demo(args.demo)
    if not sets:
        parser.error("give a folder, --csv or --demo")
    rows = []
    for name, d in sets.items():
        rows += table(name, d)
        r = [x for x in rows if x["set"] == name]
        print(f"{name}: {r[0]['frames']} growth frames with an R_eff ({r[0]['clipped']} clipped), "
              f"{r[0]['wrong']} unclipped more than 1.5 % off")  # fmt: skip
        for x in r:
            print(f"  sd > {x['level_pct']:g} %: {x['above']} unclipped frames, "
                  f"{x['above_wrong']} of them more than 1.5 % off")  # fmt: skip
        u = d[(d["sd_rel"] > 0.01) & ~(d.get("quality", pd.Series("", index=d.index)) == "clipped")]
        for _, f in u.iterrows():
            print(f"    {f['movie']} frame {int(f['frame'])}: sd {100 * f['sd_rel']:.2f} %, "
                  f"error {100 * f['err']:+.2f} %")  # fmt: skip
    OUT.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(OUT / args.out, index=False)


if __name__ == "__main__":
    main()
