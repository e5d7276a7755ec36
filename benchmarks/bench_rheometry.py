"""Cavitation rheometry: recovery of mu and eta on the balance demo, over many seeds.

Every demo sample (2 gels x 6 rates x 3 batches) per seed goes through
``cavrheo.synth.rheometry.simulate_experiment`` (the demo's Arduino log and per-frame
truth with 0.3 % radius noise, through the pressure, clock and growth stage functions)
and ``cavrheo.rheometry.analyse_sample``. Errors are against the sample's drawn mu and
eta; the speed column is CPU per experiment (simulation and analysis apart).

    python benchmarks/bench_rheometry.py --seeds 5

Writes results/benchmarks/rheometry_recovery.csv (one row per experiment),
rheometry_summary.csv (per gel x pressure rate), rheometry_reported_by_rate.csv (the
reported ``eta_fit_pa_s`` and ``eta_identified`` per setting and log rate) and
rheometry_speed_accuracy.png.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from cavrheo.rheometry import analyse_sample, joint_estimates
from cavrheo.synth.dataset import demo_grid
from cavrheo.synth.rheometry import simulate_experiment

OUT = Path("results/benchmarks")


# (label, rheometry options, use the generator's clock)
SETTINGS = (
    ("collapse clock (default)", {}, False),
    ("collapse, midpoint instant", {"collapse_instant": "midpoint"}, False),
    ("collapse, phase known", {"collapse_instant": "midpoint", "movie_collapse_se_frames": 0.0},
     False),
    ("collapse, no clock nuisance", {"clock_nuisance": False}, False),
    ("collapse, instant uniform in the gap", {}, "uniform"),
    ("generator's clock", {}, True),
    ("generator's clock, fixed mu from E_nic", {"mu_source": "e_nic"}, True),
)  # fmt: skip
DEFAULT = SETTINGS[0][0]
_SIMULATED: dict = {}


def _simulate(seed, sample, gel, batch, rate):
    """One experiment's inputs (simulated once, shared by every setting) and CPU s."""
    key = (seed, sample)
    if key not in _SIMULATED:
        start = time.process_time()
        inputs, truth = simulate_experiment(sample, gel, batch, rate, seed=seed)
        _SIMULATED[key] = (inputs, truth, time.process_time() - start)
    return _SIMULATED[key]


def run(seeds: int, label: str, options: dict, oracle_clock: bool | str = False) -> pd.DataFrame:
    rows = []
    for seed, sample, gel, batch, rate in demo_grid(seeds):
        inputs, truth, sim = _simulate(seed, sample, gel, batch, rate)
        inputs = dict(inputs)
        if oracle_clock == "uniform":
            # the demo's collapse lies at the midpoint of its frame gap; a real one lies
            # anywhere in it (what the clock prior says): the offset moved by u / fps
            u = np.random.default_rng([seed, batch, rate, 5]).uniform(-0.5, 0.5)
            align = dict(inputs["align"])
            align["offset_s"] = float(align["offset_s"]) + u / truth.fps
            inputs["align"] = align
        elif oracle_clock:  # the generator's clock offset instead of the estimate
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
                "mu_joint_any_kpa": joint_estimates(rec)[0],
                "eta_joint_pa_s": joint_estimates(rec)[1],
                "eta_joint_ci_rel": rec.get("joint_eta_ci_rel"),
                "n_points": rec.get("balance_n_points"),
                "eta_fixed_pa_s": rec.get("eta_fixed_mu_pa_s"),
                "eta_fixed_se_pa_s": rec.get("eta_fixed_mu_se_pa_s"),
                "eta_reported_pa_s": rec.get("eta_fit_pa_s"),
                "eta_reported_se_pa_s": rec.get("eta_fit_se_pa_s"),
                "eta_source": rec.get("eta_fit_source"),
                "eta_identified": bool(rec.get("eta_identified")),
                "collapse_instant": rec.get("collapse_instant_method"),
                "collapse_instant_se_ms": rec.get("collapse_instant_se_ms"),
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
            "eta_joint_ci_rel", "n_points", "eta_reported_pa_s", "eta_reported_se_pa_s",
            "eta_fixed_se_pa_s")  # fmt: skip
    for col in cols:
        table[col] = pd.to_numeric(table[col], errors="coerce")
    table["mu_err"] = table["mu_joint_any_kpa"] / table["mu_true_kpa"] - 1
    table["eta_err"] = table["eta_joint_pa_s"] / table["eta_true_pa_s"] - 1
    table["eta_fixed_err"] = table["eta_fixed_pa_s"] / table["eta_true_pa_s"] - 1
    # se from the 95 % relative half-width (t quantile with n - 2 dof), every joint fit
    tq = stats.t.ppf(0.975, np.maximum(table["n_points"].fillna(3) - 2, 1))
    se = table["eta_joint_ci_rel"] * table["eta_joint_pa_s"].abs() / tq
    table["eta_z"] = (table["eta_joint_pa_s"] - table["eta_true_pa_s"]) / se
    table["eta_reported_err"] = table["eta_reported_pa_s"] / table["eta_true_pa_s"] - 1
    table["eta_reported_z"] = (table["eta_reported_pa_s"] - table["eta_true_pa_s"]) / table[
        "eta_reported_se_pa_s"
    ]
    table["eta_fixed_z"] = (table["eta_fixed_pa_s"] - table["eta_true_pa_s"]) / table[
        "eta_fixed_se_pa_s"
    ]
    return table


def reported_by_rate(table: pd.DataFrame) -> pd.DataFrame:
    """What a user reads: ``eta_fit_pa_s`` (and ``eta_identified``) per setting and log
    rate, against the truth."""
    rows = []
    for keys, cell in table.groupby(["setting", "pressure_rate_hz"], sort=False):
        ident = cell[cell["eta_identified"]]
        rows.append(
            {
                "setting": keys[0],
                "pressure_rate_hz": keys[1],
                "n": len(cell),
                "identified": len(ident),
                "identified_fraction": len(ident) / len(cell),
                "identified_within_10pct": (ident["eta_reported_err"].abs() < 0.10).mean()
                if len(ident)
                else np.nan,
                "reported_from_joint": (cell["eta_source"] == "joint").mean(),
                "reported_abs_err_median": cell["eta_reported_err"].abs().median(),
                "reported_within_10pct": (cell["eta_reported_err"].abs() < 0.10).mean(),
                "reported_z_rms": float(np.sqrt(np.nanmean(cell["eta_reported_z"] ** 2))),
                "fixed_mu_abs_err_median": cell["eta_fixed_err"].abs().median(),
                "fixed_mu_z_rms": float(np.sqrt(np.nanmean(cell["eta_fixed_z"] ** 2))),
            }
        )
    return pd.DataFrame(rows)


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

    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    # the fixed-mu setting repeats the generator's-clock joint fits: not drawn
    labels = [lab for lab, _, _ in SETTINGS if "fixed mu" not in lab]
    markers = dict(zip(labels, "oxs+v^", strict=True))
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
    cell = table[table["setting"] == DEFAULT]
    for ident, marker, name in ((True, "o", "identified"), (False, ".", "not identified")):
        g = cell[cell["eta_identified"] == ident]
        jitter = 1 + 0.05 * np.random.default_rng(2).normal(size=len(g))
        axes[3].plot(g["pressure_rate_hz"] * jitter, 100 * g["eta_reported_err"], marker,
                     ms=4, alpha=0.6, label=name)  # fmt: skip
    axes[3].set_xscale("log")
    axes[3].set_xlabel("pressure log rate (Hz)")
    axes[3].set_ylabel("eta_fit_pa_s error (%), default")
    axes[3].axhline(10, color="k", ls="--", lw=0.8)
    axes[3].axhline(-10, color="k", ls="--", lw=0.8)
    axes[3].set_ylim(-60, 60)
    axes[3].legend(fontsize=7)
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
    by_rate = reported_by_rate(table)
    by_rate.to_csv(OUT / "rheometry_reported_by_rate.csv", index=False)
    chart(table, OUT / "rheometry_speed_accuracy.png")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(summary.round(4).to_string(index=False))
        print(by_rate.round(3).to_string(index=False))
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
