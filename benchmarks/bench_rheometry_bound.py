"""Is the balance fit's eta efficient? Its error against the Cramer-Rao bound, per log rate.

Every demo sample (2 gels x 6 rates x 3 batches) per seed is simulated once
(``cavrheo.synth.rheometry.simulate_experiment``: the demo's Arduino log and per-frame
truth with 0.3 % radius noise through the pressure, clock and growth stage functions)
and analysed by ``cavrheo.rheometry.analyse_sample``. For each experiment the bound
(``cavrheo.rheometry.balance_bound``) is evaluated at the truth, with mu, eta, the clock
shift and the growth law (r0, r1, tau) free:

- the pressure samples the fit uses (the log's true sample times inside the fit's growth
  window) with the generator's noise: read noise 0.35 count before the ADC's floor, so
  ``sqrt(0.35^2 + 1/12)`` counts per sample (the quantisation as uniform noise);
- the fit's stamp jitter (``balance_time_jitter_ms``) and clock prior
  (``balance_clock_se_ms``, the alignment's stated se);
- the frames' information on the growth law (the growth frames, 0.3 % radius noise).

Two clocks:

- ``demo``: the demo's collapse lies exactly at the midpoint of its frame gap (so the
  movie's half of the clock prior, 1.2 ms at 240 fps, is never drawn: the bound with the
  stated prior is then above what the estimator can reach);
- ``instant uniform``: the alignment offset moved by ``u / fps``, ``u ~ U(-1/2, 1/2)``
  per experiment, as a real collapse anywhere in its frame gap (what the prior says).

    python benchmarks/bench_rheometry_bound.py --seeds 4
    python benchmarks/bench_rheometry_bound.py --ideal 200   (closed-form history only)

Writes results/benchmarks/rheometry_bound.csv (one row per experiment and clock),
rheometry_bound_by_rate.csv and rheometry_bound.png (estimator rms against the bound,
per rate).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.rheometry import BalanceSetup, analyse_sample, balance_bound, joint_estimates
from cavrheo.synth.dataset import (
    BALANCE_DENSITY_KG_M3,
    BALANCE_OUTER_RADIUS_MM,
    BALANCE_SURFACE_TENSION_N_M,
    demo_grid,
)
from cavrheo.synth.pressure import counts_to_kpa
from cavrheo.synth.rheometry import simulate_experiment

OUT = Path("results/benchmarks")
READ_NOISE_COUNTS = 0.35  # cavrheo.synth.pressure.simulate_arduino_log's default
R_NOISE = 0.003  # simulate_experiment's default relative radius noise
COUNT_KPA = float(counts_to_kpa(1.0) - counts_to_kpa(0.0))
SIGMA_KPA = COUNT_KPA * math.sqrt(READ_NOISE_COUNTS**2 + 1.0 / 12.0)
CLOCKS = ("demo", "instant uniform")


def frames_growth_cov(truth, n_frames: int) -> np.ndarray:
    """Covariance of (r0_mm, r1_mm, tau_ms) from ``n_frames`` growth frames with
    ``R_NOISE`` relative noise, at the truth (the frames' Fisher information)."""
    from cavrheo.growth import _model_and_jac

    t_ms = 1e3 * np.arange(n_frames) / truth.fps
    params = np.array([truth.r0_mm, truth.r1_mm, truth.tau_ms])
    model, jac = _model_and_jac(t_ms, params, False)
    w = 1.0 / (R_NOISE * model) ** 2
    return np.linalg.inv(jac.T @ (jac * w[:, None]))


def true_sample_times(truth, t_end_s: float) -> np.ndarray:
    """Growth times (true clock) of the log's samples inside ``[0, t_end_s]``."""
    rate = truth.sample_rate_hz
    k = np.arange(math.ceil(truth.t_onset_s * rate), math.floor(
        (truth.t_onset_s + t_end_s) * rate) + 1)  # fmt: skip
    return k / rate - truth.t_onset_s


def bound_for(truth, rec: dict, kinetics: dict, *, clock_se_s=None, t_end_s=None):
    """``balance_bound`` at the truth for the samples (and noise, jitter, clock prior)
    the fit used; ``clock_se_s`` / ``t_end_s`` override the fit's."""
    n_frames = int(kinetics["n_growth_frames"])
    t_end = (n_frames - 1) / truth.fps if t_end_s is None else t_end_s
    times = true_sample_times(truth, t_end)
    setup = BalanceSetup(
        reference_radius_m=1e-3 * truth.r0_mm,
        outer_radius_m=1e-3 * BALANCE_OUTER_RADIUS_MM,
        surface_tension_n_m=BALANCE_SURFACE_TENSION_N_M,
        density_kg_m3=BALANCE_DENSITY_KG_M3,
    )
    clock = 1e-3 * float(rec.get("balance_clock_se_ms", 0.0)) if clock_se_s is None else clock_se_s
    return balance_bound(
        times,
        (truth.r0_mm, truth.r1_mm, truth.tau_ms, 1.0),
        setup=setup,
        mu_pa=1e3 * truth.mu_kpa,
        eta_pa_s=truth.eta_pa_s,
        sigma_kpa=SIGMA_KPA,
        time_jitter_s=1e-3 * float(rec.get("balance_time_jitter_ms", 0.0)),
        clock_se_s=clock,
        growth_cov=frames_growth_cov(truth, n_frames),
    )


def run(seeds: int, options: dict) -> pd.DataFrame:
    rows = []
    for seed, sample, gel, batch, rate in demo_grid(seeds):
        inputs, truth = simulate_experiment(sample, gel, batch, rate, seed=seed)
        u = np.random.default_rng([seed, batch, rate, 5]).uniform(-0.5, 0.5)
        for clock in CLOCKS:
            args = dict(inputs)
            if clock == "instant uniform":
                align = dict(args["align"])
                align["offset_s"] = float(align["offset_s"]) + u / truth.fps
                args["align"] = align
            start = time.process_time()
            rec, _, _ = analyse_sample(
                **args, needle_radius_m=150e-6, outer_radius_m=7e-3, options=options
            )
            cpu = time.process_time() - start
            b = bound_for(truth, rec, inputs["kinetics"])
            b_free = bound_for(truth, rec, inputs["kinetics"], clock_se_s=math.inf)
            b_exact = bound_for(truth, rec, inputs["kinetics"], clock_se_s=0.0)
            b_full = bound_for(
                truth, rec, inputs["kinetics"], t_end_s=truth.growth_window_s + 0.5 / truth.fps
            )
            rows.append(
                {
                    "seed": seed,
                    "sample": sample,
                    "gel": gel,
                    "pressure_rate_hz": truth.sample_rate_hz,
                    "clock": clock,
                    "eta_true_pa_s": truth.eta_pa_s,
                    "mu_true_kpa": truth.mu_kpa,
                    "eta_reported_pa_s": rec.get("eta_fit_pa_s"),
                    "eta_reported_se_pa_s": rec.get("eta_fit_se_pa_s"),
                    "eta_source": rec.get("eta_fit_source"),
                    "eta_identified": bool(rec.get("eta_identified")),
                    "eta_joint_pa_s": joint_estimates(rec)[1],
                    "mu_joint_kpa": joint_estimates(rec)[0],
                    "noise_sd_kpa_stated": inputs["pressure_meta"].get("noise_sd_kpa"),
                    "n_points_fit": rec.get("balance_n_points"),
                    "n_points_bound": b.n_points,
                    "clock_se_ms": rec.get("balance_clock_se_ms"),
                    "bound_eta_rel": b.eta_rel,
                    "bound_mu_rel": b.mu_se_kpa / truth.mu_kpa,
                    "bound_eta_rel_clock_free": b_free.eta_rel,
                    "bound_eta_rel_clock_exact": b_exact.eta_rel,
                    "bound_eta_rel_to_collapse": b_full.eta_rel,
                    "n_points_to_collapse": b_full.n_points,
                    "cpu_analyse_s": cpu,
                }
            )
    table = pd.DataFrame(rows)
    for col in ("eta_reported_pa_s", "eta_reported_se_pa_s", "eta_joint_pa_s", "mu_joint_kpa"):
        table[col] = pd.to_numeric(table[col], errors="coerce")
    table["eta_err"] = table["eta_reported_pa_s"] / table["eta_true_pa_s"] - 1
    table["mu_err"] = table["mu_joint_kpa"] / table["mu_true_kpa"] - 1
    table["eta_se_rel"] = table["eta_reported_se_pa_s"] / table["eta_true_pa_s"]
    table["eta_z"] = table["eta_err"] / table["eta_se_rel"]
    return table


def by_rate(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (clock, hz), cell in table.groupby(["clock", "pressure_rate_hz"], sort=False):
        ident = cell["eta_identified"]
        within = cell["eta_err"].abs() < 0.10

        def rms(x):
            return float(np.sqrt(np.nanmean(np.asarray(x, float) ** 2)))

        rows.append(
            {
                "clock": clock,
                "pressure_rate_hz": hz,
                "n": len(cell),
                "estimator_rms_rel": rms(cell["eta_err"]),
                "bound_rms_rel": rms(cell["bound_eta_rel"]),
                "efficiency": rms(cell["bound_eta_rel"]) ** 2 / rms(cell["eta_err"]) ** 2,
                "error_over_bound_rms": rms(cell["eta_err"] / cell["bound_eta_rel"]),
                "error_over_bound_median": float(
                    np.nanmedian(cell["eta_err"].abs() / cell["bound_eta_rel"])
                ),
                "bound_clock_free_rms_rel": rms(cell["bound_eta_rel_clock_free"]),
                "bound_clock_exact_rms_rel": rms(cell["bound_eta_rel_clock_exact"]),
                "bound_to_collapse_rms_rel": rms(cell["bound_eta_rel_to_collapse"]),
                "stated_se_rms_rel": rms(cell["eta_se_rel"]),
                "z_rms": rms(cell["eta_z"]),
                "within_10pct": within.mean(),
                "bound_predicts_within_10pct": float(
                    np.mean([math.erf(0.1 / (math.sqrt(2) * b)) for b in cell["bound_eta_rel"]])
                ),
                "identified": int(ident.sum()),
                "identified_within_10pct": (within & ident).sum() / max(int(ident.sum()), 1),
                "within_10pct_identified": (within & ident).sum() / max(int(within.sum()), 1),
                "mu_abs_err_max": cell["mu_err"].abs().max(),
                "n_points_median": cell["n_points_bound"].median(),
                "noise_stated_over_true": cell["noise_sd_kpa_stated"].median() / SIGMA_KPA,
            }
        )
    return pd.DataFrame(rows)


def chart(summary: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cavrheo.io import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, clock in zip(axes, CLOCKS, strict=True):
        s = summary[summary["clock"] == clock].sort_values("pressure_rate_hz")
        hz = s["pressure_rate_hz"]
        ax.plot(hz, 100 * s["estimator_rms_rel"], "o-", label="estimator rms error")
        ax.plot(hz, 100 * s["bound_rms_rel"], "s--", label="Cramer-Rao bound (fit's clock prior)")
        ax.plot(hz, 100 * s["bound_clock_exact_rms_rel"], "^:", label="bound, clock exact")
        ax.plot(hz, 100 * s["stated_se_rms_rel"], "x-.", label="stated se (rms)")
        ax.axhline(5.1, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("pressure log rate (Hz)")
        ax.set_title(f"clock: {clock}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("eta relative error / se (%)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Balance demo: eta_fit_pa_s against its information limit (dashed line: "
                 "the se whose 95 % interval is +-10 %)", fontsize=9)  # fmt: skip
    fig.tight_layout()
    save_figure(fig, path)


def ideal(draws: int) -> pd.DataFrame:
    """The fit on a closed-form history (E 500 ul/min-like growth, mu 4.19 kPa, eta
    6 Pa s, the demo's 0.115 kPa noise, the growth law exact), the clock shift drawn
    from the fit's prior: rms error and stated se of eta against the bound."""
    from cavrheo.rheometry import balance_pressure_pa, fit_balance
    from cavrheo.units import mm_to_m

    law = (0.87, 1.93, 27.6)

    def held(tt):
        u = np.exp(-np.maximum(tt, 0.0) / (1e-3 * law[2]))
        tau = 1e-3 * law[2]
        return (mm_to_m(law[0] + law[1] * (1 - u)), mm_to_m(law[1] / tau * u),
                mm_to_m(-law[1] / tau**2 * u))  # fmt: skip

    setup = BalanceSetup(reference_radius_m=0.87e-3, outer_radius_m=7e-3)
    rows = []
    for rate, clock in ((200, 0.0), (200, 1.2e-3), (1000, 0.0), (1000, 1.2e-3)):
        t = np.arange(0.0, 0.11, 1.0 / rate)
        b = balance_bound(t, (*law, 1.0), setup=setup, mu_pa=4190.0, eta_pa_s=6.0,
                          sigma_kpa=SIGMA_KPA, clock_se_s=clock)  # fmt: skip
        rng = np.random.default_rng([rate, int(1e4 * clock)])
        err, se, wide = [], [], []
        start = time.process_time()
        for _ in range(draws):
            shift = rng.normal(0.0, clock) if clock else 0.0
            p = balance_pressure_pa(*held(t + shift), mu_pa=4190.0, eta_pa_s=6.0, setup=setup)
            fit = fit_balance(
                t, p / 1e3 + rng.normal(0.0, SIGMA_KPA, t.size), *held(t), setup=setup,
                mu_fixed_pa=4190.0, sigma_kpa=SIGMA_KPA, radius_fn=held, clock_se_s=clock,
            )  # fmt: skip
            err.append(fit.eta_joint_pa_s / 6.0 - 1.0)
            se.append(fit.eta_joint_se_pa_s / 6.0)
            wide.append(max(fit.eta_joint_se_pa_s, np.nan_to_num(fit.eta_profile_se_pa_s)) / 6.0)
        rows.append({
            "rate_hz": rate, "clock_prior_ms": 1e3 * clock, "bound_rel": b.eta_rel,
            "rms_rel": float(np.sqrt(np.mean(np.square(err)))), "mean_rel": float(np.mean(err)),
            "stated_se_rms_rel": float(np.sqrt(np.mean(np.square(se)))),
            "with_profile_se_rms_rel": float(np.sqrt(np.mean(np.square(wide)))),
            "cpu_ms_per_fit": 1e3 * (time.process_time() - start) / draws,
        })  # fmt: skip
    return pd.DataFrame(rows)


def main() -> None:
    import json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--options", default="{}", help="rheometry options, JSON")
    parser.add_argument("--tag", default="", help="suffix of the output files")
    parser.add_argument("--ideal", type=int, default=0, help="only the closed-form check, draws")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.ideal:
        print(ideal(args.ideal).round(4).to_string(index=False))
        return
    table = run(args.seeds, json.loads(args.options))
    table.to_csv(OUT / f"rheometry_bound{args.tag}.csv", index=False)
    summary = by_rate(table)
    summary.to_csv(OUT / f"rheometry_bound_by_rate{args.tag}.csv", index=False)
    chart(summary, OUT / f"rheometry_bound{args.tag}.png")
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        print(summary.round(3).to_string(index=False))


if __name__ == "__main__":
    main()
