"""Score a workflow run of the balance demo against the generator's truth.

Run by hand (not by pytest), from the run's working directory, after::

    cat > /tmp/balance_all.yaml <<'YAML'
    demo: {dir: results/demo_balance, pressure_model: balance}
    YAML
    snakemake --cores 2 --configfile config/config.yaml /tmp/balance_all.yaml --until results/samples.csv
    python benchmarks/score_balance_demo.py [--demo-dir results/demo_balance]

Prints per sample the reported eta's and mu's error against the truth, the flags and
z = error / se, then the fractions within 10 % (eta) and 3 % (mu), and the same by the
Arduino log's rate.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd


def score(samples_csv: Path, truth_dir: Path) -> pd.DataFrame:
    rows = []
    for _, r in pd.read_csv(samples_csv).iterrows():
        t = json.loads((truth_dir / f"{r['sample']}.json").read_text())
        rows.append(
            {
                "sample": r["sample"],
                "log_rate_hz": t["sample_rate_hz"],
                "eta_error_pct": 100 * (r["eta_fit_pa_s"] / t["eta_pa_s"] - 1),
                "mu_error_pct": 100 * (r["mu_fit_kpa"] / t["mu_kpa"] - 1),
                "eta_fit_source": r["eta_fit_source"],
                "eta_identified": r["eta_identified"],
                "mu_identified": r.get("mu_identified"),
                "eta_se_pct": 100 * r["eta_fit_se_pa_s"] / abs(r["eta_fit_pa_s"]),
                "z": (r["eta_fit_pa_s"] - t["eta_pa_s"]) / r["eta_fit_se_pa_s"],
            }
        )
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=Path, default=Path("results/samples.csv"))
    parser.add_argument("--demo-dir", type=Path, default=Path("results/demo_balance"))
    args = parser.parse_args()
    d = score(args.samples, args.demo_dir / "truth" / "samples")
    pd.set_option("display.width", 200)
    print(d.round(2).to_string(index=False))
    within = d.eta_error_pct.abs() <= 10
    ident = d.eta_identified.fillna(False).astype(bool)
    print(
        f"eta within 10 %: {within.mean():.3f} (median |error| {d.eta_error_pct.abs().median():.1f} %)"
        f"; mu within 3 %: {(d.mu_error_pct.abs() <= 3).mean():.3f}"
        f" (largest {d.mu_error_pct.abs().max():.2f} %); eta identified {int(ident.sum())},"
        f" of them within 10 %: {int((ident & within).sum())}; z rms {np.sqrt(np.mean(d.z**2)):.2f}"
        f"; n {len(d)}"
    )
    by_rate = d.assign(within=within, ident=ident).groupby("log_rate_hz")
    print(
        by_rate.agg(n=("sample", "size"), within_10=("within", "mean"), identified=("ident", "sum"))
    )


if __name__ == "__main__":
    main()
