"""Recovered per-sample values of a finished demo run against the generator's truth.

Run after ``snakemake --cores 2`` (demo): ``python benchmarks/demo_truth_report.py``.
Writes ``results/benchmarks/demo_truth.csv`` (one row per sample, signed errors) and
prints the worst absolute error of each quantity with the issue goals beside them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

RESULTS = Path("results")
TRUTH = RESULTS / "demo" / "truth" / "samples"
# quantity -> (kind, goal): "abs" errors in the quantity's unit, "rel" in percent.
GOALS = {
    "pc_kpa": ("abs", 0.3),
    "gc_j_m2": ("rel", 3.0),
    "t_init_s": ("abs", 0.020),
    "r0_mm": ("rel", 2.0),
    "r1_mm": ("rel", 2.0),
    "tau_ms": ("rel", 5.0),
    "t_ar_turn_ms": ("abs", 1000 / 240),
    "t_gvg_min_ms": ("abs", 500 / 240),
}


def main() -> None:
    samples = pd.read_csv(RESULTS / "samples.csv")
    rows = []
    for _, got in samples.iterrows():
        truth = json.loads((TRUTH / f"{got['sample']}.json").read_text())
        row = {"sample": got["sample"], "status": got["status"]}
        for quantity, (kind, _) in GOALS.items():
            value, true = got[quantity], truth.get(quantity)
            if true is None or not np.isfinite(value):
                row[quantity] = np.nan
            elif kind == "abs":
                row[quantity] = value - true
            else:
                row[quantity] = 100 * (value / true - 1)
        row["ar_turn_kind_ok"] = got["ar_turn_kind"] == truth["ar_turn_kind"]
        rows.append(row)
    table = pd.DataFrame(rows)
    out = RESULTS / "benchmarks" / "demo_truth.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out, index=False)
    print(f"{len(table)} samples, status: {table['status'].value_counts().to_dict()}")
    print(f"AR turn kind right: {table['ar_turn_kind_ok'].sum()}/{len(table)}")
    for quantity, (kind, goal) in GOALS.items():
        errors = table[quantity].abs()
        unit = "%" if kind == "rel" else ""
        print(
            f"{quantity:14s} max |error| {errors.max():.4g}{unit}  median {errors.median():.3g}{unit}"
            f"  goal {goal:.3g}{unit}  within goal {int((errors <= goal).sum())}/{errors.notna().sum()}"
        )


if __name__ == "__main__":
    main()
