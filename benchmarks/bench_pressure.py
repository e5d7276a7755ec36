"""Benchmark of cavrheo.pressure: event accuracy across sampling rates, and parse speed.

Run by hand (not by pytest), from the repository root:

    python benchmarks/bench_pressure.py [--seeds 20] [--out results/benchmarks]

Writes ``pressure_accuracy.csv`` (one row per synthetic log: truth, estimates, errors),
``pressure_accuracy_summary.csv`` (per rate: median and 95th-percentile absolute
errors), ``pressure_speed.csv`` (parse and full-analysis time of a 10-minute 1 kHz log)
and ``pressure_accuracy.png``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.pressure import analyse_log, parse_log
from cavrheo.synth.pressure import DEMO_CALIBRATION, simulate_arduino_log

RATES_HZ = (50, 100, 240, 500, 1000, 2000)


def draw_truth(rng: np.random.Generator) -> dict[str, float]:
    """Event times and Pc of one inflation in the study's ranges (Table 3, Fig. 2)."""
    t_start = rng.uniform(1.0, 3.0)
    t_onset = t_start + rng.uniform(2.0, 20.0)
    return {
        "t_start_s": t_start,
        "t_onset_s": t_onset,
        "t_collapse_s": t_onset + rng.uniform(0.05, 0.4),
        "pc_kpa": rng.uniform(10.0, 17.0),
    }


def accuracy(
    seeds: int, folder: Path, events: dict | None = None, noise_counts: float = 0.35
) -> pd.DataFrame:
    rows = []
    for rate in RATES_HZ:
        for seed in range(seeds):
            rng = np.random.default_rng([rate, seed])
            truth = draw_truth(rng)
            path = folder / f"log_{rate}_{seed}.txt"
            text = simulate_arduino_log(
                **truth, sample_rate_hz=rate, rng=rng, noise_counts=noise_counts
            )
            path.write_text(text)
            result = analyse_log(path, calibration=DEMO_CALIBRATION, events=events)
            rows.append(
                {
                    "rate_hz": rate,
                    "seed": seed,
                    **truth,
                    "ok": result.ok,
                    "pc_err_kpa": result.pc_kpa - truth["pc_kpa"],
                    "pc_se_kpa": result.pc_se_kpa,
                    # Gc ~ Pc^2 at fixed r and E (eq. 10): the relative error needs no E.
                    "gc_err_pct": 100 * ((result.pc_kpa / truth["pc_kpa"]) ** 2 - 1),
                    "t_start_err_ms": 1e3 * (result.t_start_s - truth["t_start_s"]),
                    "t_start_se_ms": 1e3 * result.t_start_se_s,
                    "t_collapse_err_ms": 1e3 * (result.t_collapse_s - truth["t_collapse_s"]),
                    "t_collapse_se_ms": 1e3 * result.t_collapse_se_s,
                    "onset_resolved": result.onset_resolved,
                    "t_onset_kink_err_ms": 1e3 * (result.t_onset_s - truth["t_onset_s"]),
                    "t_onset_kink_se_ms": 1e3 * result.t_onset_se_s,
                }
            )
    return pd.DataFrame(rows)


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    columns = ["pc_err_kpa", "gc_err_pct", "t_start_err_ms", "t_collapse_err_ms"]
    out = []
    for rate, group in table.groupby("rate_hz"):
        row = {"rate_hz": rate, "n": len(group), "n_ok": int(group["ok"].sum())}
        for col in columns:
            err = group[col].abs()
            row[f"{col}_median"] = err.median()
            row[f"{col}_p95"] = err.quantile(0.95)
            row[f"{col}_max"] = err.max()
        se_col = columns[0].replace("err", "se")
        row["t_start_z_rms"] = float(
            np.sqrt(np.mean((group["t_start_err_ms"] / group["t_start_se_ms"]) ** 2))
        )
        row["pc_z_rms"] = float(np.sqrt(np.mean((group["pc_err_kpa"] / group[se_col]) ** 2)))
        resolved = group[group["onset_resolved"]]
        row["onset_resolved_fraction"] = len(resolved) / len(group)
        row["t_onset_kink_err_ms_median_resolved"] = resolved["t_onset_kink_err_ms"].abs().median()
        out.append(row)
    return pd.DataFrame(out)


def speed(folder: Path, *, repeats: int = 3) -> pd.DataFrame:
    rng = np.random.default_rng(7)
    text = simulate_arduino_log(
        t_start_s=60.0, t_onset_s=590.0, t_collapse_s=599.8, pc_kpa=12.0,
        sample_rate_hz=1000.0, rng=rng, duration_after_s=0.2,
    )  # fmt: skip
    path = folder / "long.txt"
    path.write_text(text)
    data = path.read_bytes()
    rows = []
    for step, run in (
        ("parse_log", lambda: parse_log(data)),
        ("analyse_log", lambda: analyse_log(path, calibration=DEMO_CALIBRATION)),
    ):
        # Wall time and process CPU time: on a shared machine the CPU time is the one
        # that does not grow with the other users' load.
        wall = cpu = np.inf
        for _ in range(repeats):
            tic, tic_cpu = time.perf_counter(), time.process_time()
            run()
            wall = min(wall, time.perf_counter() - tic)
            cpu = min(cpu, time.process_time() - tic_cpu)
        rows.append(
            {
                "step": step,
                "lines": text.count("\n"),
                "best_of": repeats,
                "wall_s": wall,
                "cpu_s": cpu,
            }
        )
    return pd.DataFrame(rows)


def plot(table: pd.DataFrame, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    specs = (
        ("pc_err_kpa", "Pc error (kPa)", 0.3),
        ("t_start_err_ms", "start error (ms)", 20.0),
        ("t_collapse_err_ms", "collapse error (ms)", None),
    )
    for ax, (col, label, tol) in zip(axes, specs, strict=True):
        for rate, group in table.groupby("rate_hz"):
            ax.plot(np.full(len(group), rate), group[col], "o", ms=3, alpha=0.6)
        if tol is not None:
            ax.axhline(tol, color="k", lw=0.8, ls="--")
            ax.axhline(-tol, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_xlabel("sampling rate (Hz)")
        ax.set_ylabel(label)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--events", type=json.loads, default=None, help="events options, JSON")
    parser.add_argument("--noise-counts", type=float, default=0.35, help="sensor noise sd")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        table = accuracy(args.seeds, folder, args.events, args.noise_counts)
        table.to_csv(args.out / "pressure_accuracy.csv", index=False)
        summary = summarise(table)
        summary.to_csv(args.out / "pressure_accuracy_summary.csv", index=False)
        plot(table, args.out / "pressure_accuracy.png")
        with pd.option_context("display.width", 200, "display.max_columns", 30):
            print(summary.round(3).T.to_string())
        if not args.skip_speed:
            timing = speed(folder)
            timing.to_csv(args.out / "pressure_speed.csv", index=False)
            print(timing.to_string(index=False))


if __name__ == "__main__":
    main()
