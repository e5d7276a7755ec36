"""Figures (matplotlib, headless Agg backend, deterministic output).

Every function returns a :class:`matplotlib.figure.Figure`; only scripts save them
(with :func:`cavrheo.io.save_figure`, which strips the timestamp metadata). Tables come
in with the contract's column names and units.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

GEL_COLOURS = {"E": "tab:blue", "VE": "tab:red"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"figure.dpi": 100, "font.size": 9, "axes.grid": True, "grid.alpha": 0.3})
    return plt


def close_all() -> None:
    """Free every open figure (loops over many samples)."""
    _pyplot().close("all")


def _colour(gel: str, index: int = 0) -> str:
    return GEL_COLOURS.get(gel, f"C{index % 10}")


def _empty(ax, text: str = "no data") -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.5")


def aligned(
    pressure: pd.DataFrame,
    frames: pd.DataFrame,
    *,
    offset_s: float,
    sample: str,
    t_onset_movie_s: float | None = None,
):
    """Pressure (shifted onto the movie clock) and R_eff on one time axis."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if len(pressure) and np.isfinite(offset_s):
        t = pressure["time_s"].to_numpy() - offset_s
        ax.plot(t, pressure["pressure_kpa"], color="0.2", lw=0.8, label="pressure (aligned)")
    else:
        _empty(ax, "no aligned pressure")
    ax.set_xlabel("movie time (s)")
    ax.set_ylabel("pressure (kPa)")
    twin = ax.twinx()
    detected = frames[frames["detected"] == 1] if len(frames) else frames
    if len(detected):
        twin.plot(detected["time_s"], detected["r_eff_mm"], ".", color="tab:orange", ms=3)
        lo = detected["time_s"].min() - 0.15
        hi = detected["time_s"].max() + 0.1
        ax.set_xlim(lo, hi)
    if t_onset_movie_s is not None and np.isfinite(t_onset_movie_s):
        ax.axvline(t_onset_movie_s, color="tab:green", ls="--", lw=0.8, label="onset")
    twin.set_ylabel("R_eff (mm)", color="tab:orange")
    twin.grid(False)
    ax.set_title(f"{sample}: pressure and R_eff, clocks aligned by the collapse")
    ax.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    return fig


def growth(
    time_ms: np.ndarray,
    r_eff_mm: np.ndarray,
    ar: np.ndarray,
    *,
    fit: Mapping,
    model_ms: np.ndarray | None,
    model_mm: np.ndarray | None,
    turn: Mapping,
    sample: str,
):
    """R_eff with the growth-law fit and residuals, and AR with its turn."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(6, 6.5), sharex=True, height_ratios=[3, 1, 2])
    ax, res, ax_ar = axes
    ax.plot(time_ms, r_eff_mm, ".", ms=3, color="0.3", label="R_eff")
    if model_ms is not None and len(model_ms):
        ax.plot(model_ms, model_mm, "-", color="tab:blue", label=f"{fit.get('law', 'fit')} fit")
        fitted = np.interp(time_ms, model_ms, model_mm)
        res.plot(time_ms, (r_eff_mm - fitted) * 1000, ".", ms=3, color="tab:blue")
        res.axhline(0, color="0.5", lw=0.8)
    title = f"{sample}: R0={fit.get('r0_mm', np.nan):.3g} mm, R1={fit.get('r1_mm', np.nan):.3g} mm"
    title += f", tau={fit.get('tau_ms', np.nan):.3g} ms, r2={fit.get('r2', np.nan):.4f}"
    ax.set_title(title, fontsize=8)
    ax.set_ylabel("R_eff (mm)")
    ax.legend(fontsize=7)
    res.set_ylabel("residual (um)")
    ax_ar.plot(time_ms, ar, ".", ms=3, color="tab:purple")
    t_turn = turn.get("t_ms")
    if t_turn is not None and np.isfinite(t_turn):
        ax_ar.axvline(
            t_turn, color="k", ls="--", lw=0.8, label=f"{turn.get('kind')} at {t_turn:.1f} ms"
        )
        ax_ar.legend(fontsize=7)
    ax_ar.set_ylabel("AR")
    ax_ar.set_xlabel("growth time (ms)")
    fig.tight_layout()
    return fig


def stresses(mechanics: pd.DataFrame, *, sample: str, model: str):
    """Wall stresses of one sample: mechanics model against RP terms and pressure."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    if len(mechanics):
        t = mechanics["time_ms"]
        ax.plot(
            t,
            mechanics["wall_stress_elastic_kpa"],
            "-",
            color="tab:blue",
            label=f"elastic ({model})",
        )
        ax.plot(t, mechanics["rp_elastic_kpa"], "--", color="tab:blue", label="elastic (RP)")
        ax.plot(
            t,
            mechanics["wall_stress_viscous_kpa"],
            "-",
            color="tab:red",
            label=f"viscous ({model})",
        )
        ax.plot(t, mechanics["rp_viscous_kpa"], "--", color="tab:red", label="viscous (RP)")
        ax.plot(t, mechanics["rp_surface_kpa"], ":", color="tab:green", label="surface (RP)")
        ax.plot(t, mechanics["rp_inertia_kpa"], ":", color="0.4", label="inertia (RP)")
        pressure = pd.to_numeric(mechanics["pressure_kpa"], errors="coerce")
        if pressure.notna().any():
            ax.plot(t, pressure, ".", ms=3, color="k", label="measured pressure")
        ax.legend(fontsize=7, ncol=2)
    else:
        _empty(ax)
    ax.set_xlabel("growth time (ms)")
    ax.set_ylabel("stress (kPa)")
    ax.set_title(f"{sample}: wall stresses", fontsize=9)
    fig.tight_layout()
    return fig


def pressure_traces(
    samples: pd.DataFrame, traces: Mapping[str, pd.DataFrame], offsets_s: Mapping[str, float]
):
    """Pressure traces per gel, coloured by rate, aligned at the collapse (t = 0)."""
    plt = _pyplot()
    gels = list(dict.fromkeys(samples["gel"]))
    fig, axes = plt.subplots(1, len(gels), figsize=(5 * len(gels), 3.6), squeeze=False, sharey=True)
    rates = sorted(samples["rate_ul_min"].unique())
    cmap = plt.get_cmap("viridis")
    for ax, gel in zip(axes[0], gels, strict=True):
        shown = set()
        for _, row in samples[samples["gel"] == gel].iterrows():
            trace = traces.get(row["sample"])
            t_collapse = row.get("t_collapse_s", np.nan)
            if trace is None or not len(trace) or not np.isfinite(t_collapse):
                continue
            colour = cmap(rates.index(row["rate_ul_min"]) / max(1, len(rates) - 1))
            label = f"{row['rate_ul_min']:g}" if row["rate_ul_min"] not in shown else None
            shown.add(row["rate_ul_min"])
            ax.plot(
                trace["time_s"] - t_collapse,
                trace["pressure_kpa"],
                lw=0.7,
                color=colour,
                label=label,
            )
        ax.set_title(f"{gel} gels")
        ax.set_xlabel("time from collapse (s)")
        if shown:
            ax.legend(title="µl/min", fontsize=7)
        else:
            _empty(ax)
    axes[0][0].set_ylabel("gauge pressure (kPa)")
    fig.tight_layout()
    return fig


def _by_rate(ax, samples: pd.DataFrame, column: str, ylabel: str, *, logx: bool = True) -> None:
    used = samples[samples["status"] != "failed"]
    for index, (gel, cell) in enumerate(used.groupby("gel", sort=False)):
        values = pd.to_numeric(cell[column], errors="coerce")
        stats = values.groupby(cell["rate_ul_min"]).agg(["mean", "std"])
        ax.errorbar(
            stats.index,
            stats["mean"],
            yerr=stats["std"],
            fmt="o-",
            capsize=3,
            color=_colour(gel, index),
            label=gel,
            ms=4,
        )
        ax.plot(cell["rate_ul_min"], values, ".", color=_colour(gel, index), alpha=0.35)
    if logx:
        ax.set_xscale("log")
        rates = sorted(samples["rate_ul_min"].unique())
        ax.set_xticks(rates, [f"{rate:g}" for rate in rates])
        ax.minorticks_off()
    ax.set_xlabel("inflation rate (µl/min)")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)


def rate_summary(samples: pd.DataFrame):
    """Pc, Gc, initiation time and the two lengths against rate (Figs. 2C-E, 3E-F)."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    _by_rate(axes[0][0], samples, "pc_kpa", "Pc (kPa)")
    _by_rate(axes[0][1], samples, "gc_j_m2", "Gc (J/m²)")
    _by_rate(axes[0][2], samples, "t_init_s", "initiation time (s)")
    axes[0][2].set_yscale("log")
    _by_rate(axes[1][0], samples, "elastoadhesive_um", "elasto-adhesive length Gc/E (µm)")
    if "elastocohesive_um" in samples:
        _by_rate(axes[1][1], samples, "elastocohesive_um", "elasto-cohesive length Gc/W_f (µm)")
    _by_rate(axes[1][2], samples, "r0_mm", "R0 (mm)")
    fig.tight_layout()
    return fig


def shape_vs_time(samples: pd.DataFrame, frames: Mapping[str, pd.DataFrame]):
    """R_eff and AR against growth time, one panel column per gel."""
    plt = _pyplot()
    gels = list(dict.fromkeys(samples["gel"]))
    fig, axes = plt.subplots(2, len(gels), figsize=(5 * len(gels), 6), squeeze=False, sharex="col")
    rates = sorted(samples["rate_ul_min"].unique())
    cmap = plt.get_cmap("viridis")
    for column, gel in enumerate(gels):
        for _, row in samples[samples["gel"] == gel].iterrows():
            table = frames.get(row["sample"])
            onset = row.get("onset_frame", np.nan)
            if table is None or not np.isfinite(onset):
                continue
            growth_rows = table[(table["detected"] == 1) & (table["frame"] >= onset)]
            t_ms = (growth_rows["time_s"] - growth_rows["time_s"].min()) * 1000
            colour = cmap(rates.index(row["rate_ul_min"]) / max(1, len(rates) - 1))
            axes[0][column].plot(t_ms, growth_rows["r_eff_mm"], "-", lw=0.8, color=colour)
            axes[1][column].plot(t_ms, growth_rows["ar"], "-", lw=0.8, color=colour)
        axes[0][column].set_title(f"{gel} gels (colour: rate)")
        axes[0][column].set_ylabel("R_eff (mm)")
        axes[1][column].set_ylabel("AR")
        axes[1][column].set_xlabel("growth time (ms)")
    fig.tight_layout()
    return fig


def growth_fits(samples: pd.DataFrame):
    """Growth law and dR/dt from the per-sample fits, per gel and rate (mean constants)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    used = samples[(samples["status"] != "failed")]
    rates = sorted(samples["rate_ul_min"].unique())
    styles = {
        gel: ls
        for gel, ls in zip(dict.fromkeys(samples["gel"]), ["-", "--", ":", "-."], strict=False)
    }
    cmap = plt.get_cmap("viridis")
    for (gel, rate), cell in used.groupby(["gel", "rate_ul_min"]):
        r0, r1, tau = (
            pd.to_numeric(cell[c], errors="coerce").mean() for c in ("r0_mm", "r1_mm", "tau_ms")
        )
        if not np.all(np.isfinite([r0, r1, tau])):
            continue
        t = np.linspace(0, 4 * tau, 200)
        colour = cmap(rates.index(rate) / max(1, len(rates) - 1))
        axes[0].plot(
            t, r0 + r1 * (1 - np.exp(-t / tau)), styles[gel], color=colour, label=f"{gel} {rate:g}"
        )
        axes[1].plot(t, r1 / tau * np.exp(-t / tau) * 1000, styles[gel], color=colour)
    axes[0].set_xlabel("growth time (ms)")
    axes[0].set_ylabel("R (mm), eq. 12")
    axes[1].set_xlabel("growth time (ms)")
    axes[1].set_ylabel("dR/dt (mm/s), eq. 13")
    axes[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return fig


def ar_vs_deborah(samples: pd.DataFrame):
    """AR at the turn against the Deborah number, marker per batch (compare Fig. 6)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    used = samples[samples["status"] != "failed"]
    markers = ["o", "s", "^", "D", "v", "P"]
    batches = list(dict.fromkeys(used["batch"].astype(str)))
    for index, (gel, cell) in enumerate(used.groupby("gel", sort=False)):
        for _, row in cell.iterrows():
            marker = markers[batches.index(str(row["batch"])) % len(markers)]
            ax.plot(
                row["deborah"],
                row["ar_at_turn"],
                marker,
                color=_colour(gel, index),
                ms=5,
                alpha=0.8,
            )
        ax.plot([], [], "o", color=_colour(gel, index), label=gel)
    ax.set_xscale("log")
    ax.set_xlabel("Deborah number De = tau2 / (R/Rdot)")
    ax.set_ylabel("AR at the turn")
    ax.legend(fontsize=7, title="marker: batch", title_fontsize=7)
    fig.tight_layout()
    return fig


def fe_vs_rp(samples: pd.DataFrame, mechanics: Mapping[str, pd.DataFrame]):
    """Elastic and viscous wall stress, mechanics model against RP, every sample."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for index, (_, row) in enumerate(samples.iterrows()):
        table = mechanics.get(row["sample"])
        if table is None or not len(table):
            continue
        colour = _colour(row["gel"], index)
        axes[0].plot(
            table["rp_elastic_kpa"],
            table["wall_stress_elastic_kpa"],
            "-",
            color=colour,
            lw=0.8,
            alpha=0.7,
        )
        axes[1].plot(
            table["rp_viscous_kpa"],
            table["wall_stress_viscous_kpa"],
            "-",
            color=colour,
            lw=0.8,
            alpha=0.7,
        )
    for ax, name in zip(axes, ("elastic", "viscous"), strict=True):
        lo, hi = ax.get_xlim()
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.set_xlabel(f"{name} stress, Rayleigh-Plesset (kPa)")
        ax.set_ylabel(f"{name} wall stress, mechanics model (kPa)")
    for index, gel in enumerate(dict.fromkeys(samples["gel"])):
        axes[0].plot([], [], "-", color=_colour(gel, index), label=gel)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def recovered_vs_truth(samples: pd.DataFrame, truth: pd.DataFrame, columns: Sequence[str]):
    """Recovered per-sample values against the demo's ground truth (identity dashed)."""
    plt = _pyplot()
    n = len(columns)
    ncols = 4
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 3 * nrows), squeeze=False)
    merged = samples.merge(truth, on="sample", suffixes=("", "_truth")) if len(truth) else None
    for ax, column in zip(axes.flat, columns, strict=False):
        ax.set_title(column, fontsize=8)
        if merged is None or f"{column}_truth" not in merged:
            _empty(ax, "no truth")
            continue
        x = pd.to_numeric(merged[f"{column}_truth"], errors="coerce")
        y = pd.to_numeric(merged[column], errors="coerce")
        for index, gel in enumerate(dict.fromkeys(merged["gel"])):
            pick = merged["gel"] == gel
            ax.plot(x[pick], y[pick], "o", ms=3, color=_colour(gel, index), label=gel)
        finite = np.isfinite(x) & np.isfinite(y)
        if finite.any():
            lo, hi = min(x[finite].min(), y[finite].min()), max(x[finite].max(), y[finite].max())
            ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.set_xlabel("truth", fontsize=7)
        ax.set_ylabel("recovered", fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def materials(curves: Sequence[Mapping]):
    """Compression and relaxation data with their fits (one panel each)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for index, curve in enumerate(curves):
        ax = axes[0] if curve["test"] == "compression" else axes[1]
        colour = _colour(curve["gel"], index)
        ax.plot(curve["x"], curve["y"], ".", ms=2, color=colour, alpha=0.4)
        ax.plot(
            curve["x"],
            curve["model"],
            "-",
            lw=0.8,
            color=colour,
            label=f"{curve['gel']} {curve['specimen']}",
        )
    axes[0].set_xlabel("engineering strain (compressive)")
    axes[0].set_ylabel("engineering stress (kPa)")
    axes[0].set_title("neo-Hookean fits (Table 1)")
    axes[1].set_xscale("log")
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel("stress (kPa)")
    axes[1].set_title("Prony fits (Table 2)")
    for ax in axes:
        ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return fig


def montage(images: Sequence[np.ndarray], labels: Sequence[str], *, ncols: int = 6):
    """A grid of QC images with their sample ids."""
    plt = _pyplot()
    n = max(1, len(images))
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.4 * ncols, 1.6 * nrows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, image, label in zip(axes.flat, images, labels, strict=False):
        ax.imshow(image)
        ax.set_title(label, fontsize=7)
    fig.tight_layout()
    return fig


def _finite_xy(x, y):
    x = pd.to_numeric(pd.Series(x), errors="coerce").to_numpy(float)
    y = pd.to_numeric(pd.Series(y), errors="coerce").to_numpy(float)
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def rheometry_vs_rate(samples: pd.DataFrame, references: Mapping[str, Mapping[str, float]]):
    """E_nic and eta_fit (and the joint mu_fit as 3 mu) against rate, per gel, with the
    compression E and the DMA viscosity as horizontal lines.

    ``references``: gel -> ``{"e_kpa": ..., "eta_pa_s": ...}``. NaN or missing values
    are left out; a panel without any value says so.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    panels = (
        (axes[0], "e_nic_kpa", "e_nic_se_kpa", "e_kpa", "E (kPa)"),
        (axes[1], "eta_fit_pa_s", "eta_fit_se_pa_s", "eta_pa_s", "viscosity (Pa s)"),
    )
    gels = list(dict.fromkeys(samples["gel"])) if "gel" in samples else []
    for ax, column, se_column, ref_key, label in panels:
        drawn = False
        for index, gel in enumerate(gels):
            colour = _colour(gel, index)
            rows = samples[samples["gel"] == gel]
            if column in rows:
                x = pd.to_numeric(rows["rate_ul_min"], errors="coerce").to_numpy(float)
                y = pd.to_numeric(rows[column], errors="coerce").to_numpy(float)
                se = np.zeros_like(y)
                if se_column in rows:
                    se = pd.to_numeric(rows[se_column], errors="coerce").to_numpy(float)
                keep = np.isfinite(x) & np.isfinite(y)
                if keep.any():
                    yerr = np.nan_to_num(np.abs(se[keep]), nan=0.0, posinf=0.0)
                    ax.errorbar(x[keep], y[keep], yerr=yerr, fmt="o", ms=4, color=colour,
                                label=f"{gel}")  # fmt: skip
                    drawn = True
            if column == "e_nic_kpa" and "mu_fit_kpa" in rows:
                x, y = _finite_xy(rows["rate_ul_min"], rows["mu_fit_kpa"])
                if len(x):
                    ax.plot(x, 3.0 * y, "s", mfc="none", color=colour, label=f"{gel} 3 mu_fit")
                    drawn = True
            ref = (references.get(gel) or {}).get(ref_key)
            if ref is not None and np.isfinite(ref):
                name = "compression" if ref_key == "e_kpa" else "DMA"
                ax.axhline(ref, color=colour, ls="--", lw=1, label=f"{gel} {name}")
        if not drawn:
            _empty(ax)
        ax.set_xscale("log")
        ax.set_xlabel("inflation rate (µl/min)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    axes[0].set_title("E_nic from Pc (finite-size criterion)", fontsize=9)
    axes[1].set_title("eta from the pressure balance (mu fixed)", fontsize=9)
    fig.tight_layout()
    return fig


def balance_closure(samples: pd.DataFrame, balances: Mapping[str, pd.DataFrame]):
    """Measured pressure against the fitted balance, every sample, and the residuals
    against growth time: the joint (mu, eta) fit where it exists (solid), the fixed-mu
    fit otherwise (dotted)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    drawn = False
    for index, (_, row) in enumerate(samples.iterrows()):
        table = balances.get(row["sample"])
        if table is None or not len(table):
            continue
        kind = "joint" if "balance_joint_kpa" in table else "fixed"
        if f"balance_{kind}_kpa" not in table:
            continue
        colour = _colour(row["gel"], index)
        style = "-" if kind == "joint" else ":"
        axes[0].plot(table[f"balance_{kind}_kpa"], table["pressure_kpa"], ".", ms=2, color=colour)
        axes[1].plot(table["time_ms"], table[f"residual_{kind}_kpa"], style, lw=0.7, color=colour)
        drawn = True
    if not drawn:
        _empty(axes[0])
        _empty(axes[1])
    else:
        lo, hi = axes[0].get_xlim()
        axes[0].plot([lo, hi], [lo, hi], "k--", lw=0.8)
    for index, gel in enumerate(dict.fromkeys(samples.get("gel", []))):
        axes[0].plot([], [], ".", color=_colour(gel, index), label=gel)
    if drawn:
        axes[0].legend(fontsize=7)
    axes[0].set_xlabel("fitted balance (kPa)")
    axes[0].set_ylabel("measured pressure (kPa)")
    axes[1].set_xlabel("growth time (ms)")
    axes[1].set_ylabel("measured - balance (kPa)")
    axes[1].axhline(0.0, color="k", lw=0.8)
    fig.tight_layout()
    return fig


def sphere_vs_axisym(
    samples: pd.DataFrame, tables: Mapping[str, pd.DataFrame], *, ar_threshold: float = 1.2
):
    """Spherical thick-sphere wall stress minus the axisymmetric FE (over its peak)
    against the cavity aspect ratio, every time step of every sample."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    drawn = False
    for index, (_, row) in enumerate(samples.iterrows()):
        table = tables.get(row["sample"])
        if table is None or not len(table) or "sphere_minus_fe_rel" not in table:
            continue
        x, y = _finite_xy(table["ar"], table["sphere_minus_fe_rel"])
        if len(x):
            ax.plot(x, 100.0 * y, ".", ms=3, color=_colour(row["gel"], index), alpha=0.7)
            drawn = True
    if not drawn:
        _empty(ax, "no fe_axisym sample")
    ax.axvline(ar_threshold, color="k", ls="--", lw=0.8, label=f"AR = {ar_threshold:g}")
    for index, gel in enumerate(dict.fromkeys(samples.get("gel", []))):
        ax.plot([], [], ".", color=_colour(gel, index), label=gel)
    ax.legend(fontsize=7)
    ax.set_xlabel("aspect ratio (smoothed)")
    ax.set_ylabel("sphere - axisymmetric FE (% of peak FE wall stress)")
    fig.tight_layout()
    return fig
