"""Across-sample tables: samples.csv, qc.csv, and the paper's Tables 3 and 4.

Tables 3 and 4 hold one row per gel and inflation rate with ``{quantity}_mean``,
``{quantity}_sd`` (sample standard deviation, ddof = 1) and ``{quantity}_n`` columns, ``n``
(samples in the cell with status other than failed), and, where two gels are present,
``{quantity}_p``: the p-value of an unpaired two-sided t-test (Welch's, which does not
assume equal variances) between the first two gels at that rate. The p-value is repeated
on every row of the rate. A quantity is averaged over the samples in which it was
measured; failed samples are left out of every statistic but stay in samples.csv.

Physics bounds: a quantity that can only be positive (Pc, Gc, t_init, R0, R1, tau, De,
R_min, the lengths) or an aspect ratio below 1 marks its sample ``flagged`` in
samples.csv with a reason naming the column and value (the value is kept, nothing
computed is lost), and it is left out of the Table 3/4 statistics. Infinite values are
treated the same way.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from cavrheo.contract import SAMPLE_COLUMNS, TABLE3_QUANTITIES, TABLE4_QUANTITIES
from cavrheo.status import merge_status

# Per-sample mechanics results carried into samples.csv after the contract columns.
MECHANICS_EXTRAS = (
    "fe_minus_rp_elastic_rel",
    "fe_minus_rp_viscous_rel",
    "balance_rms_residual_kpa",
    "balance_mean_residual_kpa",
)

# Per-sample cavitation rheometry (cavrheo.rheometry) carried into samples.csv.
RHEOMETRY_EXTRAS = (
    "e_nic_kpa",
    "e_nic_se_kpa",
    "e_nic_infinite_kpa",
    "e_compression_kpa",
    "e_nic_over_compression",
    "criterion_factor",
    "pc_elastic_kpa",
    "pc_excess_kpa",
    "eta_fit_pa_s",
    "eta_fit_se_pa_s",
    "eta_fit_source",
    "eta_identified",
    "eta_fixed_mu_pa_s",
    "eta_fixed_mu_se_pa_s",
    "closure_rms_fixed_kpa",
    "mu_fixed_kpa",
    "mu_fit_kpa",
    "mu_fit_se_kpa",
    "mu_identified",
    "eta_joint_pa_s",
    "eta_joint_se_pa_s",
    "closure_rms_kpa",
    "closure_rms_joint_kpa",
    "closure_ratio_joint",
    "joint_condition_number",
    "joint_mu_ci_rel",
    "joint_eta_ci_rel",
    "joint_identified",
    "collapse_instant_method",
    "collapse_instant_se_ms",
    "sphere_vs_axisym_rel_ar_gt",
    "sphere_vs_axisym_rel_ar_le",
    "ar_max",
    "rheometry_status",
    "rheometry_reason",
)
# Table 5 quantities: per gel x rate mean, sd, n and Welch p.
TABLE5_QUANTITIES = ("e_nic_kpa", "mu_fit_kpa", "eta_fit_pa_s", "closure_rms_kpa")


# Quantities physics allows only above a bound (strictly): column -> lower bound.
LOWER_BOUNDS = {
    "pc_kpa": 0.0,
    "gc_j_m2": 0.0,
    "t_init_s": 0.0,
    "r0_mm": 0.0,
    "r1_mm": 0.0,
    "tau_ms": 0.0,
    "deborah": 0.0,
    "r_min_mm": 0.0,
    "elastoadhesive_um": 0.0,
    "elastocohesive_um": 0.0,
}
# Quantities that may equal their bound (an aspect ratio is at least 1).
INCLUSIVE_BOUNDS = {"ar_at_turn": 1.0}


def unphysical(column: str, values) -> np.ndarray:
    """Mask of present values of ``column`` that physics does not allow (or infinite)."""
    values = pd.to_numeric(pd.Series(values, dtype=object), errors="coerce").to_numpy(float)
    present = ~np.isnan(values)
    bad = present & ~np.isfinite(values)
    with np.errstate(invalid="ignore"):
        if column in LOWER_BOUNDS:
            bad |= present & (values <= LOWER_BOUNDS[column])
        elif column in INCLUSIVE_BOUNDS:
            bad |= present & (values < INCLUSIVE_BOUNDS[column])
    return bad


def _physics_reasons(table: pd.DataFrame) -> list[list[str]]:
    """Per row, one reason per value outside its physical range."""
    reasons: list[list[str]] = [[] for _ in range(len(table))]
    for column in (*LOWER_BOUNDS, *INCLUSIVE_BOUNDS):
        if column not in table:
            continue
        bad = unphysical(column, table[column])
        rule = (
            f"must be above {LOWER_BOUNDS[column]:g}"
            if column in LOWER_BOUNDS
            else f"must be at least {INCLUSIVE_BOUNDS[column]:g}"
        )
        for index in np.flatnonzero(bad):
            value = table[column].iloc[index]
            reasons[index].append(f"{column} = {value} is outside its physical range ({rule})")
    return reasons


def samples_table(
    summaries: Iterable[Mapping],
    mechanics: Iterable[Mapping] | None = None,
    rheometry: Iterable[Mapping] | None = None,
) -> pd.DataFrame:
    """One row per sample, contract columns first, extras after.

    Parameters
    ----------
    summaries
        Per-sample summary records (``results/samples/{sample}.json``).
    mechanics
        Per-sample mechanics records in the same order; their status and reason are
        merged into the sample's.
    rheometry
        Per-sample rheometry records in the same order; their values
        (:data:`RHEOMETRY_EXTRAS`) are extra columns. Their own ``rheometry_status``
        does not change the sample's status: an unidentified viscosity does not make the
        contract's values doubtful.

    Returns
    -------
    pandas.DataFrame
        Columns of :data:`cavrheo.contract.SAMPLE_COLUMNS`, then any extra keys.
    """
    rows = []
    mechanics = list(mechanics) if mechanics is not None else []
    rheometry = list(rheometry) if rheometry is not None else []
    for index, summary in enumerate(summaries):
        row = dict(summary)
        if index < len(mechanics):
            mech = mechanics[index]
            row["status"], row["reason"] = merge_status([row, mech])
            row["mechanics_model"] = mech.get("model")
            for key in MECHANICS_EXTRAS:
                row[key] = mech.get(key)
        if index < len(rheometry):
            for key in RHEOMETRY_EXTRAS:
                row[key] = rheometry[index].get(key)
        rows.append(row)
    table = pd.DataFrame(rows)
    for column in SAMPLE_COLUMNS:
        if column not in table.columns:
            table[column] = np.nan
    extras = [c for c in table.columns if c not in SAMPLE_COLUMNS]
    table = table[list(SAMPLE_COLUMNS) + extras].reset_index(drop=True)
    table["reason"] = table["reason"].fillna("").astype(str)
    table["status"] = table["status"].fillna("failed")
    for index, reasons in enumerate(_physics_reasons(table)):
        if not reasons:
            continue
        status, reason = merge_status(
            [
                table.loc[index, ["status", "reason"]].to_dict(),
                *({"status": "flagged", "reason": r} for r in reasons),
            ]
        )
        table.loc[index, ["status", "reason"]] = [status, reason]
    return table


def qc_table(samples: pd.DataFrame) -> pd.DataFrame:
    """Every sample that is not ``ok``, with its reason."""
    keep = ["sample", "gel", "batch", "rate_ul_min", "status", "reason"]
    return samples.loc[samples["status"] != "ok", keep].reset_index(drop=True)


def welch_p(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided p-value of Welch's unpaired t-test; NaN with fewer than 2 values a side."""
    a = np.asarray([x for x in a if np.isfinite(x)], dtype=float)
    b = np.asarray([x for x in b if np.isfinite(x)], dtype=float)
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        return 0.0 if a[0] != b[0] else 1.0
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def group_table(samples: pd.DataFrame, quantities: Sequence[str]) -> pd.DataFrame:
    """Mean, sd and n per gel x rate, with E-vs-VE (first two gels) t-test p-values.

    Parameters
    ----------
    samples
        The samples table; rows with status ``failed`` are left out.
    quantities
        Numeric columns to summarise.

    Returns
    -------
    pandas.DataFrame
        Columns ``gel``, ``rate_ul_min``, ``n``, then per quantity ``_mean``, ``_sd``,
        ``_n`` and (two or more gels) ``_p``.
    """
    used = samples[samples["status"] != "failed"].copy()
    for quantity in quantities:
        if quantity not in used:
            used[quantity] = np.nan
        values = pd.to_numeric(used[quantity], errors="coerce")
        used[quantity] = values.mask(unphysical(quantity, values))
    used["rate_ul_min"] = pd.to_numeric(used["rate_ul_min"], errors="coerce")
    used = used[np.isfinite(used["rate_ul_min"])]
    used["gel"] = used["gel"].astype(str)
    gels = list(dict.fromkeys(samples["gel"].astype(str)))
    rows = []
    for (gel, rate), cell in used.groupby(["gel", "rate_ul_min"], sort=True):
        row: dict = {"gel": gel, "rate_ul_min": rate, "n": len(cell)}
        for quantity in quantities:
            values = cell[quantity].dropna()
            row[f"{quantity}_mean"] = values.mean() if len(values) else np.nan
            row[f"{quantity}_sd"] = values.std(ddof=1) if len(values) > 1 else np.nan
            row[f"{quantity}_n"] = len(values)
        rows.append(row)
    table = pd.DataFrame(rows)
    if table.empty:
        return pd.DataFrame(columns=["gel", "rate_ul_min", "n"])
    if len(gels) >= 2:
        first, second = gels[0], gels[1]
        for quantity in quantities:
            p_by_rate = {}
            for rate, cell in used.groupby("rate_ul_min"):
                p_by_rate[rate] = welch_p(
                    cell.loc[cell["gel"] == first, quantity],
                    cell.loc[cell["gel"] == second, quantity],
                )
            table[f"{quantity}_p"] = table["rate_ul_min"].map(p_by_rate)
    order = {gel: i for i, gel in enumerate(gels)}
    table = table.sort_values(
        ["gel", "rate_ul_min"], key=lambda s: s.map(order) if s.name == "gel" else s
    )
    return table.reset_index(drop=True)


def table3(samples: pd.DataFrame) -> pd.DataFrame:
    """Table 3: failure and bubble dynamics per gel x rate."""
    return group_table(samples, TABLE3_QUANTITIES + ("deborah", "ar_at_turn"))


def table4(samples: pd.DataFrame) -> pd.DataFrame:
    """Table 4: growth-law constants and R_min per gel x rate."""
    return group_table(samples, TABLE4_QUANTITIES)


def table5(samples: pd.DataFrame) -> pd.DataFrame:
    """Table 5: cavitation rheometry per gel x rate (E_nic, mu_fit, eta_fit, closure).

    Mean, sd and n over the samples in which each value was measured (NaN values, i.e.
    failed criteria or unidentified joint fits, are left out of that quantity only),
    Welch p-values between the first two gels, and the gel's compression modulus
    (median of ``e_compression_kpa``) for reference. Missing columns give NaN cells.
    """
    samples = samples.copy()
    for column in TABLE5_QUANTITIES + ("e_compression_kpa",):
        if column not in samples.columns:
            samples[column] = np.nan
    table = group_table(samples, TABLE5_QUANTITIES)
    if len(table):
        e_comp = pd.to_numeric(samples["e_compression_kpa"], errors="coerce")
        reference = e_comp.groupby(samples["gel"]).median()
        table["e_compression_kpa"] = table["gel"].map(reference)
    return table


def to_markdown(table: pd.DataFrame, *, title: str, quantities: Sequence[str]) -> str:
    """A Markdown table a person reads: "mean ± sd (n)" per quantity, p-values last."""
    header = ["gel", "rate (µl/min)"] + list(quantities)
    p_columns = [q for q in quantities if f"{q}_p" in table.columns]
    header += [f"p {q}" for q in p_columns]
    lines = [f"### {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for _, row in table.iterrows():
        cells = [str(row["gel"]), f"{row['rate_ul_min']:g}"]
        for q in quantities:
            mean, sd, n = row.get(f"{q}_mean"), row.get(f"{q}_sd"), row.get(f"{q}_n", 0)
            if mean is None or not np.isfinite(mean):
                cells.append("–")
            elif sd is None or not np.isfinite(sd):
                cells.append(f"{mean:.4g} ({int(n)})")
            else:
                cells.append(f"{mean:.4g} ± {sd:.2g} ({int(n)})")
        for q in p_columns:
            p = row[f"{q}_p"]
            cells.append("–" if not np.isfinite(p) else f"{p:.2g}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
