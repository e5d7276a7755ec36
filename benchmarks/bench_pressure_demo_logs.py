"""Pressure events on the demo's own Arduino logs, both pressure models, over seeds.

Run by hand (not by pytest), from the repository root::

    python benchmarks/bench_pressure_demo_logs.py [--seeds 6] [--out results/benchmarks]

The balance model's logs peak at the onset and fall to a lower growth plateau before
the collapse drop (the ramp model's rise to it). Writes ``pressure_demo_logs.csv`` (one
row per log: collapse-time and Pc errors against the generator's truth),
``pressure_demo_logs_summary.csv`` (per model and rate: gross misses > 5 ms, rms and
p95 of the rest) and ``pressure_demo_logs.png``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cavrheo.pressure import analyse_log  # noqa: E402
from cavrheo.synth.dataset import sample_log, sample_truth  # noqa: E402
from cavrheo.synth.pressure import DEMO_CALIBRATION  # noqa: E402

SEEDS = (20261214, 1, 2, 3, 4, 5, 6, 7)
GROSS_MS = 5.0


def run(n_seeds: int) -> pd.DataFrame:
    rows = []
    for model in ("ramp", "balance"):
        for seed in SEEDS[:n_seeds]:
            for gel in ("E", "VE"):
                for rate in (500, 1000, 2000, 4000, 6000, 8000):
                    for batch in (1, 2, 3):
                        sample = f"{gel}_{rate:04d}_b{batch}"
                        truth = sample_truth(
                            sample, gel, batch, rate, seed=seed, pressure_model=model
                        )
                        fd, path = tempfile.mkstemp(suffix=".txt")
                        with os.fdopen(fd, "w") as handle:
                            handle.write(sample_log(truth, seed=seed))
                        try:
                            res = analyse_log(path, calibration=DEMO_CALIBRATION)
                        finally:
                            os.unlink(path)
                        rows.append(
                            {
                                "model": model,
                                "seed": seed,
                                "sample": sample,
                                "log_rate_hz": truth.sample_rate_hz,
                                "ok": res.ok,
                                "t_collapse_error_ms": 1e3
                                * (res.t_collapse_s - truth.t_collapse_s),
                                "pc_error_kpa": res.pc_kpa - truth.pc_kpa,
                            }
                        )
    return pd.DataFrame(rows)


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    def stats(g: pd.DataFrame) -> pd.Series:
        err = g["t_collapse_error_ms"].abs()
        fine = g[err <= GROSS_MS]
        return pd.Series(
            {
                "n": len(g),
                "gross_misses": int((~(err <= GROSS_MS)).sum()),
                "t_collapse_rms_ms": float(np.sqrt(np.mean(fine["t_collapse_error_ms"] ** 2))),
                "t_collapse_p95_ms": float(fine["t_collapse_error_ms"].abs().quantile(0.95)),
                "pc_rms_kpa": float(np.sqrt(np.mean(fine["pc_error_kpa"] ** 2))),
            }
        )

    return df.groupby(["model", "log_rate_hz"]).apply(stats, include_groups=False).reset_index()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    df = run(args.seeds)
    summary = summarise(df)
    df.to_csv(args.out / "pressure_demo_logs.csv", index=False)
    summary.to_csv(args.out / "pressure_demo_logs_summary.csv", index=False)
    print(summary.to_string(index=False))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax, column, label in (
        (axes[0], "t_collapse_error_ms", "collapse time error (ms)"),
        (axes[1], "pc_error_kpa", "Pc error (kPa)"),
    ):
        data = [df.loc[df["model"] == m, column].clip(-20, 20) for m in ("ramp", "balance")]
        ax.boxplot(data, tick_labels=["ramp", "balance"], whis=(5, 95))
        ax.set_ylabel(label + ", clipped at +-20")
    fig.suptitle(f"demo logs, {args.seeds} seeds x 36 samples a model")
    fig.tight_layout()
    fig.savefig(args.out / "pressure_demo_logs.png", dpi=110, metadata={"Software": None})


if __name__ == "__main__":
    main()
