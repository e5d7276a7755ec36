"""R_eff edge bias by scene set and transfer-curve choice (segment: transfer, fading_rim).

The transfer curve of an untagged movie cannot be read from its frames, so the default
for ``segment: transfer: auto`` on an untagged file is a bet on where such files come
from; this script measures what each candidate (a curve and the fading-rim level on or
off) costs on five scene sets made by four generators, linear-light and gamma-encoded,
and prints the worst pooled median |R_eff error| per candidate (the seventh session's
minimax picked the power 1.35; the eighth chose ``linear``, the grey levels as they are,
because the issue's own scenes behave like linear light: docs/notes/vision.md). The sets:

- ``families`` (linear light, Gaussian PSF): ``bench_vision_families.py --reps 1 --laser 0``;
- ``redteam1`` (gamma 2.2, phone sharpening, pillbox defocus): ``bench_vision_redteam.py``
  on its kept movies;
- ``redteam2`` (BT.709 OETF): ``bench_vision_redteam2.py --reps 2`` on its kept movies;
- ``redteam2_linear`` (the same generator without the OETF): ``--reps 1 --no-1080 --linear``;
- ``redteam3`` (sRGB / BT.709 / HLG, phone processing; its files are untagged although
  the generator meant BT.709: this ffmpeg drops ``-color_trc``): ``bench_vision_redteam3.py``.

``--sets`` picks a subset (comma-separated); ``--quick`` runs one movie per family on the
three red-team sets (``--reps 1``: their first seeds, a subset of the full run); frame sizes are pooled in three classes
(640-class: 640x360 and 360x640; 1280x720; 1920x1080).

Usage::

    python benchmarks/bench_vision_transfer.py --run main,709fade,linfade,g15fade \
        --rt1 /tmp/blur/rt --rt2 /tmp/rt2/m1 --rt2-linear /tmp/rt2/lin --rt3 /tmp/redteam3/m
    python benchmarks/bench_vision_transfer.py --run linfade --sets redteam3
    python benchmarks/bench_vision_transfer.py            # summarise the CSVs only

Candidates (``--run`` names): ``main`` (linear, fading off: the segmenter before this
change), ``linfade``, ``709fade``, ``709nofade``, ``g11fade`` ... ``g17fade`` (power 1.1 - 1.7
with the fading rim). Each set's benchmark writes its CSVs with the tag ``_tr_<name>``
(``_trlin_<name>`` for the linear redteam2 renders); this script pools the growth frames
per set and frame size (640-class: 640x360 and 360x640; 1920x1080) and writes
``results/benchmarks/vision_transfer.csv`` and ``vision_transfer.png``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks"
CANDIDATES = {
    "main": ("linear", False),
    "linfade": ("linear", True),
    "709fade": ("bt709", True),
    "709nofade": ("bt709", False),
    "g11fade": ("1.1", True),
    "g115fade": ("1.15", True),
    "g12fade": ("1.2", True),
    "g13fade": ("1.3", True),
    "g135fade": ("1.35", True),
    "g14fade": ("1.4", True),
    "g15fade": ("1.5", True),
    "g17fade": ("1.7", True),
}
SETS = ("families", "redteam1", "redteam2", "redteam2_linear", "redteam3")


def _run(name: str, rt1: str, rt2: str, rt2_linear: str, rt3: str, sets: tuple,
         quick: bool = False) -> None:  # fmt: skip
    curve, fading = CANDIDATES[name]
    cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    cfg["segment"].update(transfer=curve, fading_rim=fading)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "config.yaml"
        path.write_text(yaml.safe_dump(cfg))
        py, b = sys.executable, ROOT / "benchmarks"
        reps = "1" if quick else "2"
        runs = {
            "redteam2": [py, b / "bench_vision_redteam2.py", "--reps", reps, "--keep", rt2,
                         "--reuse", "--tag", f"_tr_{name}", "--config", path],
            "redteam2_linear": [py, b / "bench_vision_redteam2.py", "--reps", "1", "--no-1080",
                                "--linear", "--keep", rt2_linear, "--reuse", "--tag",
                                f"_trlin_{name}", "--config", path],
            "redteam1": [py, b / "bench_vision_redteam.py", "--reps", reps, "--laser", "0", "--keep", rt1,
                         "--reuse", "--tag", f"_tr_{name}", "--config", path],
            "families": [py, b / "bench_vision_families.py", "--reps", "1", "--laser", "0",
                         "--set", f"transfer={curve},fading_rim={int(fading)}", "--tag",
                         f"_tr_{name}"],
            "redteam3": [py, b / "bench_vision_redteam3.py", "--reps", reps, "--keep", rt3, "--reuse", "--tag",
                         f"_tr_{name}", "--config", path],
        }  # fmt: skip
        for set_name in sets:
            subprocess.run([str(c) for c in runs[set_name]], check=True, cwd=ROOT)


def _size_class(text: str) -> str:
    return "1920x1080" if "1920" in text else ("1280x720" if "1280" in text else "640x360")


def _read(stem: str) -> pd.DataFrame | None:
    """``OUT/<stem>.csv`` and its parts ``OUT/<stem>__<part>.csv`` (runs on subsets of a
    set's families or sizes, by hand: the tag ``_tr_<name>__<part>``), concatenated."""
    paths = [OUT / f"{stem}.csv", *sorted(OUT.glob(f"{stem}__*.csv"))]
    frames = [pd.read_csv(p) for p in paths if p.exists()]
    return pd.concat(frames, ignore_index=True) if frames else None


def _frames(set_name: str, name: str) -> pd.DataFrame | None:
    """Growth frames of one set and candidate: size class, signed error % (NaN: missed)."""
    if set_name == "families":
        d = _read(f"vision_families_frames_tr_{name}")
        if d is None:
            return None
        d = d[d["phase"] == "growth"]
        return pd.DataFrame({"size": d["size"], "signed": 100 * d["r_eff_rel"]})
    if set_name == "redteam1":
        d = _read(f"redteam_frames_tr_{name}")
        if d is None:
            return None
        signed = 100 * (d["r_eff_px"] / d["r_eff_true_px"] - 1)
        return pd.DataFrame({"size": d["size"].map(_size_class), "signed": signed})
    if set_name == "redteam3":
        d = _read(f"redteam3_frames_tr_{name}")
        if d is None:
            return None
        sizes = _read(f"redteam3_samples_tr_{name}").set_index("scene")["size"]
        size = d["scene"].map(sizes).map(_size_class)
        return pd.DataFrame({"size": size, "signed": d["signed_pct"]})
    tag = "_tr_" if set_name == "redteam2" else "_trlin_"
    d = _read(f"redteam2_frames{tag}{name}")
    if d is None:
        return None
    return pd.DataFrame({"size": d["scene"].map(_size_class), "signed": d["r_eff_signed_pct"]})


def summarise() -> pd.DataFrame:
    rows = []
    for name in CANDIDATES:
        for set_name in SETS:
            d = _frames(set_name, name)
            if d is None:
                continue
            for size, g in d.groupby("size"):
                s = g["signed"].to_numpy(float)
                ok = np.isfinite(s)
                rows.append(dict(candidate=name, set=set_name, size=size, n_growth=len(s),
                                 recall=ok.mean(), median_pct=np.median(np.abs(s[ok])),
                                 p95_pct=np.percentile(np.abs(s[ok]), 95),
                                 signed_median_pct=np.median(s[ok])))  # fmt: skip
    return pd.DataFrame(rows)


def chart(table: pd.DataFrame) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), sharey=True)
    names = [c for c in CANDIDATES if c in set(table.candidate)]
    width = 0.8 / max(len(names), 1)
    for ax, size in zip(axes, ("640x360", "1280x720", "1920x1080"), strict=True):
        sub = table[table["size"] == size]
        sets = [s for s in SETS if s in set(sub["set"])]
        for k, name in enumerate(names):
            vals = [sub[(sub.candidate == name) & (sub["set"] == s)]["signed_median_pct"]
                    for s in sets]  # fmt: skip
            y = [float(v.iloc[0]) if len(v) else np.nan for v in vals]
            ax.bar(np.arange(len(sets)) + (k - (len(names) - 1) / 2) * width, y, width,
                   label=name)  # fmt: skip
        ax.axhline(0.3, color="k", ls=":", lw=0.8)
        ax.axhline(-0.3, color="k", ls=":", lw=0.8)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(range(len(sets)), sets, fontsize=8)
        ax.set_title(f"{size}: signed median R_eff error per set")
    axes[0].set_ylabel("signed median R_eff error, %  (goal |median| <= 0.3)")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "vision_transfer.png", dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", default="", help="comma-separated candidates to run first")
    ap.add_argument("--rt1", default="/tmp/blur/rt", help="kept redteam1 movies")
    ap.add_argument("--rt2", default="/tmp/rt2/m1", help="kept redteam2 movies")
    ap.add_argument("--rt2-linear", default="/tmp/rt2/lin", help="kept linear redteam2 movies")
    ap.add_argument("--rt3", default="/tmp/redteam3/m", help="kept redteam3 movies")
    ap.add_argument("--sets", default=",".join(SETS), help="comma-separated sets to run")
    ap.add_argument("--quick", action="store_true", help="one movie per red-team family")
    args = ap.parse_args()
    sets = tuple(filter(None, args.sets.split(",")))
    for set_name in sets:
        if set_name not in SETS:
            ap.error(f"--sets: unknown set {set_name!r} (one of {', '.join(SETS)})")
    for name in filter(None, args.run.split(",")):
        _run(name, args.rt1, args.rt2, args.rt2_linear, args.rt3, sets, args.quick)
    table = summarise()
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "vision_transfer.csv", index=False)
    with pd.option_context("display.width", 160, "display.max_rows", 200):
        print(table.round(4).to_string(index=False))
    worst = table.groupby("candidate")["median_pct"].max().sort_values()
    print("worst pooled median |error| over sets and sizes, %:")
    print(worst.round(4).to_string())
    print("\n| candidate | set | size | recall | median / p95 % | signed median % |")
    print("|---|---|---|---|---|---|")
    for r in table.itertuples():
        print(
            f"| {r.candidate} | {r.set} | {r.size} | {r.recall:.3f} | "
            f"{r.median_pct:.3f} / {r.p95_pct:.3f} | {r.signed_median_pct:+.3f} |"
        )
    chart(table)


if __name__ == "__main__":
    main()
