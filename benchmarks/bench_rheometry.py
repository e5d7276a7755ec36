"""Cavitation rheometry: recovery of mu and eta on the balance demo, over many seeds.

Every demo sample (2 gels x 6 rates x 3 batches) per seed goes through
``cavrheo.synth.rheometry.simulate_experiment`` (the demo's Arduino log and per-frame
truth with 0.3 % radius noise, through the pressure, clock and growth stage functions)
and ``cavrheo.rheometry.analyse_sample``. Errors are against the sample's drawn mu and
eta; the speed column is CPU per experiment (simulation and analysis apart).

    python benchmarks/bench_rheometry.py --seeds 5

Writes results/benchmarks/rheometry_recovery.csv (one row per experiment),
rheometry_summary.csv (per gel x pressure rate) and rheometry_speed_accuracy.png.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from cavrheo.rheometry import analyse_sample
from cavrheo.synth.dataset import demo_grid
from cavrheo.synth.rheometry import simulate_experiment

OUT = Path("results/benchmarks")


# (label, rheometry options, use the generator's clock)
SETTINGS = (
    ("collapse, phase unknown", {}, False),
    ("collapse, phase known", {"movie_collapse_se_frames": 0.0}, False),
    ("collapse, no clock nuisance", {"clock_nuisance": False}, False),
    ("generator's clock", {}, True),
    ("generator's clock, fixed mu from E_nic", {"mu_source": "e_nic"}, True),
)


def run(seeds: int, label: str, options: dict, oracle_clock: bool = False) -> pd.DataFrame:
    rows = []
    for seed, sample, gel, batch, rate in demo_grid(seeds):
        start = time.process_time()
        inputs, truth = simulate_experiment(sample, gel, batch, rate, seed=seed)
        sim = time.process_time() - start
        if oracle_clock:  # the generator's clock offset instead of the estimate
            inputs["align"] = {"offset_s": truth.clock_offset_s, "method": "override"}
        start = time.process_time()
        rec, _, _ = analyse_sample(
            **inputs,
            needle_radius_m=150e-6,
            outer_radius_m=7e-3,
            options=options,
        )
        cpu = time.process_time() - start
        rows.append(
            {
                "seed": seed,
                "sample": sample,
                "gel": gel,
                "rate_ul_min": rate,
                "pressure_rate_hz": truth.sample_rate_hz,
                "setting": label,
                "offset_error_ms": 1e3
                * ((inputs["align"]["offset_s"] or np.nan) - truth.clock_offset_s),
                "mu_true_kpa": truth.mu_kpa,
                "eta_true_pa_s": truth.eta_pa_s,
                "mu_fit_kpa": rec.get("mu_fit_kpa"),
                "mu_joint_any_kpa": rec.get("mu_fit_kpa")
                if rec.get("joint_identified")
                else rec.get("mu_joint_unidentified_kpa"),
                "eta_joint_pa_s": rec.get("eta_joint_pa_s")
                if rec.get("joint_identified")
                else rec.get("eta_joint_unidentified_pa_s"),
                "eta_joint_ci_rel": rec.get("joint_eta_ci_rel"),
                "n_points": rec.get("balance_n_points"),
                "eta_fixed_pa_s": rec.get("eta_fit_pa_s"),
                "eta_fixed_se_pa_s": rec.get("eta_fit_se_pa_s"),
                "identified": bool(rec.get("joint_identified")),
                "condition": rec.get("joint_condition_number"),
                "closure_rms_kpa": rec.get("closure_rms_joint_kpa"),
                "shift_ms": rec.get("balance_shift_ms"),
                "clock_se_ms": rec.get("balance_clock_se_ms"),
                "cpu_simulate_s": sim,
                "cpu_analyse_s": cpu,
            }
        )
    table = pd.DataFrame(rows)
    cols = ("mu_fit_kpa", "mu_joint_any_kpa", "eta_joint_pa_s", "eta_fixed_pa_s",
            "eta_joint_ci_rel", "n_points")  # fmt: skip
    for col in cols:
        table[col] = pd.to_numeric(table[col], errors="coerce")
    table["mu_err"] = table["mu_joint_any_kpa"] / table["mu_true_kpa"] - 1
    table["eta_err"] = table["eta_joint_pa_s"] / table["eta_true_pa_s"] - 1
    table["eta_fixed_err"] = table["eta_fixed_pa_s"] / table["eta_true_pa_s"] - 1
    # se from the 95 % relative half-width (t quantile with n - 2 dof), every joint fit
    tq = stats.t.ppf(0.975, np.maximum(table["n_points"].fillna(3) - 2, 1))
    se = table["eta_joint_ci_rel"] * table["eta_joint_pa_s"].abs() / tq
    table["eta_z"] = (table["eta_joint_pa_s"] - table["eta_true_pa_s"]) / se
    return table


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for keys, cell in table.groupby(["setting", "gel", "pressure_rate_hz"]):
        ident = cell[cell["identified"]]
        rows.append(
            {
                "setting": keys[0],
                "gel": keys[1],
                "pressure_rate_hz": keys[2],
                "n": len(cell),
                "identified_fraction": len(ident) / len(cell),
                "mu_abs_err_median": ident["mu_err"].abs().median(),
                "mu_abs_err_max": ident["mu_err"].abs().max(),
                "mu_within_3pct": (ident["mu_err"].abs() < 0.03).mean(),
                "eta_abs_err_median": ident["eta_err"].abs().median(),
                "eta_abs_err_p90": ident["eta_err"].abs().quantile(0.9),
                "eta_within_10pct": (ident["eta_err"].abs() < 0.10).mean(),
                "eta_z_rms": float(np.sqrt(np.mean(ident["eta_z"] ** 2))) if len(ident) else np.nan,
                "eta_all_abs_err_median": cell["eta_err"].abs().median(),
                "eta_fixed_abs_err_median": cell["eta_fixed_err"].abs().median(),
                "cpu_analyse_ms_median": 1e3 * cell["cpu_analyse_s"].median(),
            }
        )
    return pd.DataFrame(rows)


def chart(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cavrheo.io import save_figure

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    # the fixed-mu setting repeats the generator's-clock joint fits: not drawn
    labels = [lab for lab, _, _ in SETTINGS if "fixed mu" not in lab]
    markers = dict(zip(labels, "oxs+", strict=True))
    for label, marker in markers.items():
        cell = table[(table["setting"] == label) & table["identified"]]
        for gel, colour in (("E", "tab:blue"), ("VE", "tab:red")):
            g = cell[cell["gel"] == gel]
            axes[0].plot(
                1e3 * g["cpu_analyse_s"], 100 * g["eta_err"].abs(), marker, ms=3, color=colour,
                alpha=0.6, label=f"{gel}, {label}",
            )  # fmt: skip
            axes[1].plot(
                g["pressure_rate_hz"] * (1 + 0.05 * np.random.default_rng(0).normal(size=len(g))),
                100 * g["eta_err"], marker, ms=3, color=colour, alpha=0.6,
            )  # fmt: skip
            axes[2].plot(
                g["pressure_rate_hz"] * (1 + 0.05 * np.random.default_rng(1).normal(size=len(g))),
                100 * g["mu_err"], marker, ms=3, color=colour, alpha=0.6,
            )  # fmt: skip
    axes[0].set_xlabel("analysis CPU per experiment (ms)")
    axes[0].set_ylabel("|eta error| (%)")
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=7)
    for ax, name, tol in ((axes[1], "eta", 10), (axes[2], "mu", 3)):
        ax.set_xscale("log")
        ax.set_xlabel("pressure log rate (Hz)")
        ax.set_ylabel(f"{name} error, joint fit (%)")
        ax.axhline(tol, color="k", ls="--", lw=0.8)
        ax.axhline(-tol, color="k", ls="--", lw=0.8)
    fig.suptitle(
        "Balance demo, accepted joint fits:\n"
        + "; ".join(f"{m} {lab}" for lab, m in markers.items()),
        fontsize=9,
    )
    fig.tight_layout()
    save_figure(fig, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--chart-only", action="store_true", help="redraw from the CSV")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.chart_only:
        chart(pd.read_csv(OUT / "rheometry_recovery.csv"), OUT / "rheometry_speed_accuracy.png")
        return
    table = pd.concat(
        [run(args.seeds, label, opts, oracle) for label, opts, oracle in SETTINGS],
        ignore_index=True,
    )
    table.to_csv(OUT / "rheometry_recovery.csv", index=False)
    summary = summarise(table)
    summary.to_csv(OUT / "rheometry_summary.csv", index=False)
    chart(table, OUT / "rheometry_speed_accuracy.png")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(summary.round(4).to_string(index=False))
        for label, cell in table.groupby("setting", sort=False):
            ident = cell[cell["identified"]]
            fast = cell[cell["pressure_rate_hz"] >= 500]
            print(
                f"{label}: accepted {len(ident)}/{len(cell)} ({int(fast['identified'].sum())}/"
                f"{len(fast)} at >= 500 Hz); "
                f"mu |err| < 3 %: {(ident['mu_err'].abs() < 0.03).mean():.3f}; "
                f"eta |err| < 10 %: {(ident['eta_err'].abs() < 0.10).mean():.3f}; "
                f"eta |err| median {ident['eta_err'].abs().median():.4f} (all fits "
                f"{cell['eta_err'].abs().median():.4f}); eta z rms "
                f"{np.sqrt(np.mean(cell['eta_z'] ** 2)):.2f}; fixed-mu eta |err| median "
                f"{cell['eta_fixed_err'].abs().median():.3f}; "
                f"|offset error| median {cell['offset_error_ms'].abs().median():.2f} ms"
            )


if __name__ == "__main__":
    main()
