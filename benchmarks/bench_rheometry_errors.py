"""Error budget of the balance fit's eta on the balance demo: each error source alone.

Every demo sample (2 gels x 6 rates x 3 batches) per seed is simulated once
(``cavrheo.synth.rheometry.simulate_experiment``); then ``analyse_sample`` runs with the
inputs replaced by the truth except for one source at a time:

- ``exact``: pressure = the demo's balance at the log's true sample times (no noise, no
  stamp error), R(t) the drawn growth law, the generator's clock;
- ``pressure``: the real log through ``analyse_log`` (ADC noise, quantisation, stamp
  jitter), everything else exact;
- ``growth``: R(t) from ``fit_growth`` on the frames (0.3 % radius noise), else exact;
- ``clock``: the collapse alignment's offset, else exact;
- ``all``: the real inputs (the benchmark's default setting).

Columns: joint eta error, fixed-mu eta error with the true mu (``eta_truemu_err``) and
with the configured mu source (``eta_fixed_err``), mu error, acceptance.

    python benchmarks/bench_rheometry_errors.py --seeds 2 [--options JSON] [--clock]

(``--clock``: only the collapse alignment's offset error on the ramp and balance demos;
``--collapse``: only the calibration of the collapse-time se.)

Writes results/benchmarks/rheometry_errors.csv and prints one line per source.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.rheometry import analyse_sample, joint_estimates
from cavrheo.synth.dataset import balance_pressure_kpa, demo_grid
from cavrheo.synth.rheometry import simulate_experiment

OUT = Path("results/benchmarks")
SOURCES = ("exact", "adc", "stamps", "pressure", "growth", "clock", "all")


def _exact_table(truth, part: str = "exact") -> pd.DataFrame:
    """The balance at the log's true sample times (the generator's grid k / rate);
    ``adc``: with the generator's sensor noise and quantisation (zero offset removed);
    ``stamps``: exact values, times from the generator's stamp model (floor of the true
    ms plus U(-1, 1) ms, read as stamp + 0.5 ms as the pressure stage does)."""
    from cavrheo.synth.pressure import counts_to_kpa

    rate = truth.sample_rate_hz
    k = np.arange(int(truth.t_onset_s * rate) - 5, int(truth.t_collapse_s * rate) + 6)
    t = k / rate
    g = np.clip(t - truth.t_onset_s, 0.0, truth.t_collapse_s - truth.t_onset_s)
    p = balance_pressure_kpa(truth, g)
    rng = np.random.default_rng([truth.seed, k.size, 99])
    if part == "adc":
        analog = 1024 * (0.1 + 0.8 * p / (30 * 6.894757))
        p = counts_to_kpa(np.floor(analog + rng.normal(0.0, 0.35, k.size)) + 0.5)
    elif part == "stamps":
        t = (np.floor(t * 1e3 + rng.uniform(-1.0, 1.0, k.size)) + 0.5) / 1e3
    return pd.DataFrame({"time_s": t, "pressure_kpa": p})


def _variant(inputs: dict, truth, source: str) -> dict:
    out = dict(inputs)
    true_kin = dict(
        inputs["kinetics"], r0_mm=truth.r0_mm, r1_mm=truth.r1_mm, tau_ms=truth.tau_ms, nu=1.0
    )
    true_clock = {"offset_s": truth.clock_offset_s, "offset_se_s": 0.0, "method": "override"}
    if source != "all":
        if source not in ("pressure", "all"):
            out["pressure_table"] = _exact_table(truth, source)
            if source != "adc":
                out["pressure_meta"] = dict(inputs["pressure_meta"], noise_sd_kpa=0.01)
        if source != "growth":
            out["kinetics"] = true_kin
        if source != "clock":
            out["align"] = true_clock
    return out


def run(seeds: int, options: dict) -> pd.DataFrame:
    rows = []
    for seed, sample, gel, batch, rate in demo_grid(seeds):
        inputs, truth = simulate_experiment(sample, gel, batch, rate, seed=seed)
        for source in SOURCES:
            for mu_name, mu_opts in (("config", {}), ("true", {})):
                args = _variant(inputs, truth, source)
                if mu_name == "true":  # fixed mu = the sample's drawn mu
                    args["gel"] = dict(args["gel"], c10_kpa=truth.mu_kpa / 2.0)
                rec, _, _ = analyse_sample(
                    **args,
                    needle_radius_m=150e-6,
                    outer_radius_m=7e-3,
                    options={**options, **mu_opts},
                )
                if mu_name == "config":
                    row = {
                        "seed": seed,
                        "sample": sample,
                        "gel": gel,
                        "pressure_rate_hz": truth.sample_rate_hz,
                        "source": source,
                        "identified": bool(rec.get("joint_identified")),
                        "eta_joint": joint_estimates(rec)[1],
                        "eta_joint_ci_rel": rec.get("joint_eta_ci_rel"),
                        "mu_joint": joint_estimates(rec)[0],
                        "eta_fixed": rec.get("eta_fixed_mu_pa_s"),
                        "eta_reported": rec.get("eta_fit_pa_s"),
                        "eta_reported_se": rec.get("eta_fit_se_pa_s"),
                        "shift_ms": rec.get("balance_shift_ms"),
                        "offset_error_ms": 1e3
                        * (float(args["align"]["offset_s"]) - truth.clock_offset_s),
                        "eta_true": truth.eta_pa_s,
                        "mu_true": truth.mu_kpa,
                    }
                else:
                    row["eta_truemu"] = rec.get("eta_fixed_mu_pa_s")
            rows.append(row)
    table = pd.DataFrame(rows)
    for col in ("eta_joint", "mu_joint", "eta_fixed", "eta_truemu", "eta_joint_ci_rel",
                "eta_reported", "eta_reported_se"):  # fmt: skip
        table[col] = pd.to_numeric(table[col], errors="coerce")
    table["eta_reported_z"] = (table["eta_reported"] - table["eta_true"]) / table["eta_reported_se"]
    table["eta_err"] = table["eta_joint"] / table["eta_true"] - 1
    table["mu_err"] = table["mu_joint"] / table["mu_true"] - 1
    table["eta_fixed_err"] = table["eta_fixed"] / table["eta_true"] - 1
    table["eta_truemu_err"] = table["eta_truemu"] / table["eta_true"] - 1
    return table


def report(table: pd.DataFrame) -> None:
    for source in SOURCES:
        cell = table[table["source"] == source]
        acc = cell[cell["identified"]]
        q = cell["eta_err"].abs()
        print(
            f"{source:9s} joint eta |err| median {q.median():.3f} p90 {q.quantile(0.9):.3f} "
            f"(all {len(cell)}); accepted {len(acc)}, within 10 % "
            f"{(acc['eta_err'].abs() < 0.1).mean():.2f}; mu |err| max "
            f"{cell['mu_err'].abs().max():.3f}; fixed true mu |err| median "
            f"{cell['eta_truemu_err'].abs().median():.3f}; fixed config mu |err| median "
            f"{cell['eta_fixed_err'].abs().median():.3f}; reported eta z rms "
            f"{np.sqrt(np.nanmean(cell['eta_reported_z'] ** 2)):.2f}"
        )
        for hz, sub in cell.groupby("pressure_rate_hz"):
            a = sub[sub["identified"]]
            print(
                f"    {hz:6.0f} Hz n {len(sub):3d} joint median {sub['eta_err'].abs().median():.3f}"
                f" accepted {len(a):3d} within10 {(a['eta_err'].abs() < 0.1).mean():.2f}"
                f" truemu median {sub['eta_truemu_err'].abs().median():.3f}"
            )


def clock_errors(seeds: int, pressure_model: str) -> pd.DataFrame:
    """Collapse-alignment offset error (ms) against the generator's clock, per sample."""
    rows = []
    for seed, sample, gel, batch, rate in demo_grid(seeds):
        inputs, truth = simulate_experiment(
            sample, gel, batch, rate, seed=seed, pressure_model=pressure_model
        )
        offset = inputs["align"]["offset_s"]
        rec, _, _ = analyse_sample(**inputs, needle_radius_m=150e-6, outer_radius_m=7e-3)
        rows.append(
            {
                "pressure_model": pressure_model,
                "gel": gel,
                "pressure_rate_hz": truth.sample_rate_hz,
                "offset_error_ms": 1e3 * (float(offset) - truth.clock_offset_s),
                "e_nic_kpa": rec.get("e_nic_kpa"),
                "closure_fixed_kpa": rec.get("closure_rms_kpa"),
                "closure_joint_kpa": rec.get("closure_rms_joint_kpa"),
                "joint_accepted": bool(rec.get("joint_identified")),
                "eta_fixed_pa_s": rec.get("eta_fixed_mu_pa_s"),
            }
        )
    return pd.DataFrame(rows)


def collapse_errors(seeds: int) -> pd.DataFrame:
    """The pressure stage's collapse time against the generator's, with its stated se
    alone and with the stamp jitter added (``alignment.collapse_offset_se_s``, movie part
    0; on steady times the stamps' term is left out, as the rheometry does): z = error /
    se, both pressure models, the collapse fitted on the stamps and on steady times."""
    import os
    import tempfile

    from cavrheo.alignment import collapse_offset_se_s
    from cavrheo.pressure import analyse_log
    from cavrheo.rheometry import stamp_jitter_s
    from cavrheo.synth.dataset import sample_log, sample_truth
    from cavrheo.synth.pressure import DEMO_CALIBRATION

    rows = []
    for seed, sample, gel, batch, rate in demo_grid(seeds):
        for model in ("ramp", "balance"):
            truth = sample_truth(sample, gel, batch, rate, seed=seed,
                                 pressure_model=model)  # fmt: skip
            fd, path = tempfile.mkstemp(suffix=".txt")
            with os.fdopen(fd, "w") as handle:
                handle.write(sample_log(truth, seed=seed))
            for steady in (False, True):
                res = analyse_log(path, calibration=DEMO_CALIBRATION,
                                  events={"steady_times": steady})  # fmt: skip
                t = res.table["time_s"].to_numpy(float)
                near = np.abs(t - res.t_collapse_s) < 0.1
                on_steady = res.t_collapse_times == "steady"
                se = collapse_offset_se_s(
                    pressure_collapse_se_s=res.t_collapse_se_s,
                    stamp_jitter_s=0.0 if on_steady else stamp_jitter_s(t[near]),
                    pressure_dt_s=1.0 / res.sample_rate_hz,
                    frame_dt_s=1.0 / truth.fps,
                    movie_se_frames=0.0,
                )
                err = res.t_collapse_s - truth.t_collapse_s
                rows.append({"pressure_model": model, "times": res.t_collapse_times,
                             "asked_steady": steady, "pressure_rate_hz":
                             truth.sample_rate_hz, "error_ms": 1e3 * err, "se_ms": 1e3 * se,
                             "z_fit": err / res.t_collapse_se_s, "z_se": err / se})  # fmt: skip
            os.unlink(path)
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--options", default="{}", help="rheometry options, JSON")
    parser.add_argument(
        "--clock", action="store_true", help="only the alignment's offset error, both demos"
    )
    parser.add_argument(
        "--collapse", action="store_true", help="only the collapse-time se calibration"
    )
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.collapse:
        table = collapse_errors(args.seeds)
        print(
            table.groupby(["pressure_model", "asked_steady", "pressure_rate_hz"])
            .agg(
                n=("error_ms", "size"),
                n_steady=("times", lambda x: int((x == "steady").sum())),
                sd_ms=("error_ms", "std"),
                rms_ms=("error_ms", lambda e: float(np.sqrt(np.mean(e**2)))),
                se_rms_ms=("se_ms", lambda e: float(np.sqrt(np.mean(e**2)))),
                z_rms_fit=("z_fit", lambda z: float(np.sqrt(np.mean(z**2)))),
                z_rms_se=("z_se", lambda z: float(np.sqrt(np.mean(z**2)))),
            )
            .round(2)
            .to_string()
        )
        return
    if args.clock:
        table = pd.concat([clock_errors(args.seeds, m) for m in ("ramp", "balance")])
        print(
            table.groupby(["pressure_model", "pressure_rate_hz"])["offset_error_ms"]
            .describe()[["count", "mean", "50%", "min", "max"]]
            .round(3)
            .to_string()
        )
        print(
            table.groupby(["pressure_model", "gel"])[
                ["e_nic_kpa", "closure_fixed_kpa", "closure_joint_kpa", "eta_fixed_pa_s",
                 "joint_accepted"]
            ].median().round(3).to_string()
        )  # fmt: skip
        return
    table = run(args.seeds, json.loads(args.options))
    table.to_csv(OUT / "rheometry_errors.csv", index=False)
    with pd.option_context("display.width", 200):
        report(table)


if __name__ == "__main__":
    main()
