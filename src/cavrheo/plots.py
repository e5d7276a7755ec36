"""Figures (matplotlib, headless Agg backend, deterministic output).

Every function returns a :class:`matplotlib.figure.Figure`; only scripts save them
(with :func:`cavrheo.io.save_figure`, which strips the timestamp metadata). Tables come
in with the contract's column names and units.

No sample's values can break a figure: a value that cannot be drawn (missing, infinite,
or zero/negative on a logarithmic axis) is left out of that panel, the figure carries a
footnote saying what was left out, and the same lines are in ``figure.omitted`` (a list
of str) for the script's log. A logarithmic axis with no positive value to show falls
back to a linear one with a "no positive values" note instead of raising.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from cavrheo.growth import growth_law_mm, growth_velocity_mm_s
from cavrheo.units import mm_to_um, ms_to_s, s_to_ms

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


def _numeric(values) -> np.ndarray:
    """Float array of any column (text, None or NaN become NaN)."""
    return pd.to_numeric(pd.Series(values, dtype=object), errors="coerce").to_numpy(float)


def _drawable(values, *, log: bool = False) -> np.ndarray:
    """Mask of the values a (log) axis can show: finite, and positive on a log axis."""
    values = _numeric(values)
    ok = np.isfinite(values)
    if log:
        ok &= values > 0
    return ok


def _count_left_out(notes: list[str], what: str, values, ok: np.ndarray, *, log: bool) -> None:
    """Note how many present values of ``what`` were left out, and why."""
    values = _numeric(values)
    present = ~np.isnan(values)
    bad = present & ~ok
    if not bad.any():
        return
    infinite = int((bad & ~np.isfinite(values)).sum())
    nonpositive = int((bad & np.isfinite(values)).sum())
    parts = []
    if infinite:
        parts.append(f"{infinite} infinite")
    if nonpositive:
        parts.append(f"{nonpositive} not positive{' (log axis)' if log else ''}")
    notes.append(f"{what}: left out {' and '.join(parts)}")


def _set_log(ax, axis: str, any_positive: bool) -> None:
    """Log scale on ``axis`` when something positive is drawn, else leave it linear.

    Matplotlib raises at draw time on a log axis with nothing positive on it; the values
    that were left out are already counted in the figure's notes.
    """
    if any_positive:
        (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    else:
        _empty(ax, "no positive values" if ax.has_data() else "no data")


def _finish(fig, notes: list[str]):
    """Attach the left-out notes (footnote and ``fig.omitted``) and lay out."""
    fig.omitted = list(dict.fromkeys(notes))
    fig.tight_layout()
    if fig.omitted:
        text = "Left out: " + "; ".join(fig.omitted)
        if len(text) > 300:
            text = text[:297] + "..."
        fig.text(0.005, 0.002, text, fontsize=6, color="0.35", ha="left", va="bottom", wrap=True)
    return fig


def _rate_colour(cmap, rates: Sequence[float], rate: float):
    """Colour of an inflation rate among the sorted finite ``rates``."""
    if rate not in rates:
        return "0.5"
    return cmap(rates.index(rate) / max(1, len(rates) - 1))


def _finite_rates(samples: pd.DataFrame) -> list[float]:
    rates = _numeric(samples["rate_ul_min"]) if len(samples) else np.empty(0)
    return sorted({float(r) for r in rates if np.isfinite(r)})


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
    notes: list[str] = []
    fig, ax = plt.subplots(figsize=(7, 3.5))
    offset_s = _numeric([offset_s])[0]
    if len(pressure) and np.isfinite(offset_s):
        t = _numeric(pressure["time_s"]) - offset_s
        p = _numeric(pressure["pressure_kpa"])
        ok = np.isfinite(t) & np.isfinite(p)
        _count_left_out(notes, "pressure", p, ok, log=False)
        ax.plot(t[ok], p[ok], color="0.2", lw=0.8, label="pressure (aligned)")
    else:
        _empty(ax, "no aligned pressure")
    ax.set_xlabel("movie time (s)")
    ax.set_ylabel("pressure (kPa)")
    twin = ax.twinx()
    if len(frames):
        t = _numeric(frames["time_s"])
        r = _numeric(frames["r_eff_mm"])
        ok = (_numeric(frames["detected"]) == 1) & np.isfinite(t) & np.isfinite(r)
        _count_left_out(notes, "R_eff", r, ok | np.isnan(r), log=False)
        if ok.any():
            twin.plot(t[ok], r[ok], ".", color="tab:orange", ms=3)
            lo, hi = t[ok].min(), t[ok].max()
            pad = max(0.1 * (hi - lo), 1e-9)
            ax.set_xlim(lo - pad, hi + pad)
    t_onset_movie_s = _numeric([t_onset_movie_s])[0]
    if np.isfinite(t_onset_movie_s):
        ax.axvline(t_onset_movie_s, color="tab:green", ls="--", lw=0.8, label="onset")
    twin.set_ylabel("R_eff (mm)", color="tab:orange")
    twin.grid(False)
    ax.set_title(f"{sample}: pressure and R_eff, clocks aligned by the collapse")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=7)
    return _finish(fig, notes)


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
    notes: list[str] = []
    fig, axes = plt.subplots(3, 1, figsize=(6, 6.5), sharex=True, height_ratios=[3, 1, 2])
    ax, res, ax_ar = axes
    time_ms, r_eff_mm, ar = _numeric(time_ms), _numeric(r_eff_mm), _numeric(ar)
    ok = np.isfinite(time_ms) & np.isfinite(r_eff_mm)
    _count_left_out(notes, "R_eff", r_eff_mm, ok | np.isnan(r_eff_mm), log=False)
    ax.plot(time_ms[ok], r_eff_mm[ok], ".", ms=3, color="0.3", label="R_eff")
    if model_ms is not None and len(model_ms):
        model_ms, model_mm = _numeric(model_ms), _numeric(model_mm)
        good = np.isfinite(model_ms) & np.isfinite(model_mm)
        if good.sum() >= 2:
            ax.plot(
                model_ms[good],
                model_mm[good],
                "-",
                color="tab:blue",
                label=f"{fit.get('law', 'fit')} fit",
            )
            fitted = np.interp(time_ms[ok], model_ms[good], model_mm[good])
            residual = mm_to_um(r_eff_mm[ok] - fitted)
            keep = np.isfinite(residual)
            res.plot(time_ms[ok][keep], residual[keep], ".", ms=3, color="tab:blue")
            res.axhline(0, color="0.5", lw=0.8)
        else:
            notes.append("growth-law curve: not finite")
    r0, r1, tau, r2 = (_numeric([fit.get(k)])[0] for k in ("r0_mm", "r1_mm", "tau_ms", "r2"))
    title = f"{sample}: R0={r0:.3g} mm, R1={r1:.3g} mm, tau={tau:.3g} ms, r2={r2:.4f}"
    ax.set_title(title, fontsize=8)
    ax.set_ylabel("R_eff (mm)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    res.set_ylabel("residual (um)")
    ok_ar = np.isfinite(time_ms) & np.isfinite(ar)
    _count_left_out(notes, "AR", ar, ok_ar | np.isnan(ar), log=False)
    ax_ar.plot(time_ms[ok_ar], ar[ok_ar], ".", ms=3, color="tab:purple")
    t_turn = _numeric([turn.get("t_ms")])[0]
    if np.isfinite(t_turn):
        ax_ar.axvline(
            t_turn, color="k", ls="--", lw=0.8, label=f"{turn.get('kind')} at {t_turn:.1f} ms"
        )
        ax_ar.legend(fontsize=7)
    ax_ar.set_ylabel("AR")
    ax_ar.set_xlabel("growth time (ms)")
    return _finish(fig, notes)


STRESS_CURVES = (
    ("wall_stress_elastic_kpa", "-", "tab:blue", "elastic ({model})"),
    ("rp_elastic_kpa", "--", "tab:blue", "elastic (RP)"),
    ("wall_stress_viscous_kpa", "-", "tab:red", "viscous ({model})"),
    ("rp_viscous_kpa", "--", "tab:red", "viscous (RP)"),
    ("rp_surface_kpa", ":", "tab:green", "surface (RP)"),
    ("rp_inertia_kpa", ":", "0.4", "inertia (RP)"),
)


def stresses(mechanics: pd.DataFrame, *, sample: str, model: str):
    """Wall stresses of one sample: mechanics model against RP terms and pressure."""
    plt = _pyplot()
    notes: list[str] = []
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    drawn = False
    if len(mechanics) and "time_ms" in mechanics:
        t = _numeric(mechanics["time_ms"])
        for column, style, colour, label in STRESS_CURVES:
            if column not in mechanics:
                continue
            y = _numeric(mechanics[column])
            ok = np.isfinite(t) & np.isfinite(y)
            _count_left_out(notes, column, y, ok | np.isnan(y), log=False)
            if ok.any():
                ax.plot(t[ok], y[ok], style, color=colour, label=label.format(model=model))
                drawn = True
        if "pressure_kpa" in mechanics:
            pressure = _numeric(mechanics["pressure_kpa"])
            ok = np.isfinite(t) & np.isfinite(pressure)
            if ok.any():
                ax.plot(t[ok], pressure[ok], ".", ms=3, color="k", label="measured pressure")
    if drawn:
        ax.legend(fontsize=7, ncol=2)
    else:
        _empty(ax)
    ax.set_xlabel("growth time (ms)")
    ax.set_ylabel("stress (kPa)")
    ax.set_title(f"{sample}: wall stresses", fontsize=9)
    return _finish(fig, notes)


def _gels(samples: pd.DataFrame) -> list[str]:
    gels = list(dict.fromkeys(samples["gel"].astype(str))) if len(samples) else []
    return gels or ["(no samples)"]


def pressure_traces(
    samples: pd.DataFrame, traces: Mapping[str, pd.DataFrame], offsets_s: Mapping[str, float]
):
    """Pressure traces per gel, coloured by rate, aligned at the collapse (t = 0)."""
    plt = _pyplot()
    notes: list[str] = []
    gels = _gels(samples)
    fig, axes = plt.subplots(1, len(gels), figsize=(5 * len(gels), 3.6), squeeze=False, sharey=True)
    rates = _finite_rates(samples)
    cmap = plt.get_cmap("viridis")
    for ax, gel in zip(axes[0], gels, strict=True):
        shown = set()
        for _, row in samples[samples["gel"].astype(str) == gel].iterrows():
            trace = traces.get(row["sample"])
            t_collapse = _numeric([row.get("t_collapse_s", np.nan)])[0]
            if trace is None or not len(trace) or not np.isfinite(t_collapse):
                continue
            t = _numeric(trace["time_s"]) - t_collapse
            p = _numeric(trace["pressure_kpa"])
            ok = np.isfinite(t) & np.isfinite(p)
            _count_left_out(notes, f"{row['sample']} pressure", p, ok | np.isnan(p), log=False)
            if not ok.any():
                continue
            rate = _numeric([row["rate_ul_min"]])[0]
            label = f"{rate:g}" if rate not in shown else None
            shown.add(rate)
            ax.plot(t[ok], p[ok], lw=0.7, color=_rate_colour(cmap, rates, rate), label=label)
        ax.set_title(f"{gel} gels")
        ax.set_xlabel("time from collapse (s)")
        if shown:
            ax.legend(title="µl/min", fontsize=7)
        else:
            _empty(ax)
    axes[0][0].set_ylabel("gauge pressure (kPa)")
    return _finish(fig, notes)


def _by_rate(
    ax,
    samples: pd.DataFrame,
    column: str,
    ylabel: str,
    notes: list[str],
    *,
    logx: bool = True,
    logy: bool = False,
) -> None:
    used = samples[samples["status"] != "failed"]
    rates_all = _numeric(used["rate_ul_min"]) if len(used) else np.empty(0)
    values_all = (
        _numeric(used[column]) if column in used and len(used) else np.full(len(used), np.nan)
    )
    ok = _drawable(rates_all, log=logx) & _drawable(values_all, log=logy)
    _count_left_out(notes, column, values_all, ok | np.isnan(values_all), log=logy)
    gels = used["gel"].astype(str).to_numpy() if len(used) else np.empty(0, dtype=object)
    for index, gel in enumerate(dict.fromkeys(gels)):
        pick = ok & (gels == gel)
        if not pick.any():
            continue
        rates, values = rates_all[pick], values_all[pick]
        stats = pd.Series(values).groupby(rates).agg(["mean", "std"])
        yerr = stats["std"].fillna(0.0).to_numpy()
        if logy:
            # A lower bar at or below zero cannot be drawn on a log axis: clip it short.
            yerr = np.vstack([np.minimum(yerr, 0.999 * stats["mean"].to_numpy()), yerr])
        ax.errorbar(
            stats.index,
            stats["mean"],
            yerr=yerr,
            fmt="o-",
            capsize=3,
            color=_colour(gel, index),
            label=gel,
            ms=4,
        )
        ax.plot(rates, values, ".", color=_colour(gel, index), alpha=0.35)
    any_drawn = bool(ok.any())
    if logx:
        _set_log(ax, "x", any_drawn)
        if any_drawn:
            rates = sorted(set(rates_all[ok].tolist()))
            if len(rates) <= 12:
                ax.set_xticks(rates, [f"{rate:g}" for rate in rates])
                ax.minorticks_off()
    if logy and any_drawn:
        _set_log(ax, "y", any_drawn)
    ax.set_xlabel("inflation rate (µl/min)")
    ax.set_ylabel(ylabel)
    if any_drawn:
        ax.legend(fontsize=7)


def rate_summary(samples: pd.DataFrame):
    """Pc, Gc, initiation time and the two lengths against rate (Figs. 2C-E, 3E-F)."""
    plt = _pyplot()
    notes: list[str] = []
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    _by_rate(axes[0][0], samples, "pc_kpa", "Pc (kPa)", notes)
    _by_rate(axes[0][1], samples, "gc_j_m2", "Gc (J/m²)", notes)
    _by_rate(axes[0][2], samples, "t_init_s", "initiation time (s)", notes, logy=True)
    _by_rate(axes[1][0], samples, "elastoadhesive_um", "elasto-adhesive length Gc/E (µm)", notes)
    if "elastocohesive_um" in samples:
        _by_rate(
            axes[1][1], samples, "elastocohesive_um", "elasto-cohesive length Gc/W_f (µm)", notes
        )
    else:
        axes[1][1].axis("off")
    _by_rate(axes[1][2], samples, "r0_mm", "R0 (mm)", notes)
    return _finish(fig, notes)


def shape_vs_time(samples: pd.DataFrame, frames: Mapping[str, pd.DataFrame]):
    """R_eff and AR against growth time, one panel column per gel."""
    plt = _pyplot()
    notes: list[str] = []
    gels = _gels(samples)
    fig, axes = plt.subplots(2, len(gels), figsize=(5 * len(gels), 6), squeeze=False, sharex="col")
    rates = _finite_rates(samples)
    cmap = plt.get_cmap("viridis")
    for column, gel in enumerate(gels):
        drawn = False
        for _, row in samples[samples["gel"].astype(str) == gel].iterrows():
            table = frames.get(row["sample"])
            onset = _numeric([row.get("onset_frame", np.nan)])[0]
            if table is None or not len(table) or not np.isfinite(onset):
                continue
            frame = _numeric(table["frame"])
            t_s = _numeric(table["time_s"])
            keep = (_numeric(table["detected"]) == 1) & (frame >= onset) & np.isfinite(t_s)
            if not keep.any():
                continue
            t_ms = s_to_ms(t_s[keep] - t_s[keep].min())
            colour = _rate_colour(cmap, rates, _numeric([row["rate_ul_min"]])[0])
            for axis, name in ((axes[0][column], "r_eff_mm"), (axes[1][column], "ar")):
                y = _numeric(table[name])[keep]
                ok = np.isfinite(y)
                _count_left_out(notes, f"{row['sample']} {name}", y, ok | np.isnan(y), log=False)
                if ok.any():
                    axis.plot(t_ms[ok], y[ok], "-", lw=0.8, color=colour)
                    drawn = True
        if not drawn:
            _empty(axes[0][column])
        axes[0][column].set_title(f"{gel} gels (colour: rate)")
        axes[0][column].set_ylabel("R_eff (mm)")
        axes[1][column].set_ylabel("AR")
        axes[1][column].set_xlabel("growth time (ms)")
    return _finish(fig, notes)


def growth_fits(samples: pd.DataFrame):
    """Growth law and dR/dt from the per-sample fits, per gel and rate (mean constants)."""
    plt = _pyplot()
    notes: list[str] = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    used = samples[(samples["status"] != "failed")].copy()
    for column in ("rate_ul_min", "r0_mm", "r1_mm", "tau_ms"):
        used[column] = _numeric(used[column]) if column in used and len(used) else np.nan
    rates = _finite_rates(samples)
    styles = dict(zip(_gels(samples), ["-", "--", ":", "-."] * 100, strict=False))
    cmap = plt.get_cmap("viridis")
    used["gel"] = used["gel"].astype(str)
    for (gel, rate), cell in used.groupby(["gel", "rate_ul_min"]):
        r0, r1, tau = (cell[c].mean() for c in ("r0_mm", "r1_mm", "tau_ms"))
        if not (np.all(np.isfinite([r0, r1, tau])) and tau > 0):
            if np.isfinite(tau):
                notes.append(f"growth law {gel} {rate:g} µl/min: tau {tau:.3g} ms not positive")
            continue
        t = np.linspace(0, 4 * tau, 200)
        colour = _rate_colour(cmap, rates, rate)
        style = styles.get(gel, "-")
        law = (ms_to_s(t), r0, r1, tau)
        axes[0].plot(t, growth_law_mm(*law), style, color=colour, label=f"{gel} {rate:g}")
        axes[1].plot(t, growth_velocity_mm_s(*law), style, color=colour)
    axes[0].set_xlabel("growth time (ms)")
    axes[0].set_ylabel("R (mm), eq. 12")
    axes[1].set_xlabel("growth time (ms)")
    axes[1].set_ylabel("dR/dt (mm/s), eq. 13")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=6, ncol=2)
    else:
        _empty(axes[0])
    return _finish(fig, notes)


def ar_vs_deborah(samples: pd.DataFrame):
    """AR at the turn against the Deborah number, marker per batch (compare Fig. 6)."""
    plt = _pyplot()
    notes: list[str] = []
    fig, ax = plt.subplots(figsize=(5.5, 4))
    used = samples[samples["status"] != "failed"]
    markers = ["o", "s", "^", "D", "v", "P"]
    de = _numeric(used["deborah"]) if "deborah" in used and len(used) else np.empty(0)
    ar = _numeric(used["ar_at_turn"]) if "ar_at_turn" in used and len(used) else np.empty(0)
    ok = _drawable(de, log=True) & _drawable(ar)
    _count_left_out(notes, "deborah", de, ok | np.isnan(de), log=True)
    batches = list(dict.fromkeys(used["batch"].astype(str)))
    gels = used["gel"].astype(str).to_numpy()
    batch_of = used["batch"].astype(str).to_numpy()
    for index, gel in enumerate(dict.fromkeys(gels)):
        for batch in batches:
            pick = ok & (gels == gel) & (batch_of == batch)
            if pick.any():
                marker = markers[batches.index(batch) % len(markers)]
                ax.plot(
                    de[pick], ar[pick], marker, ls="", color=_colour(gel, index), ms=5, alpha=0.8
                )
        ax.plot([], [], "o", color=_colour(gel, index), label=gel)
    _set_log(ax, "x", bool(ok.any()))
    ax.set_xlabel("Deborah number De = tau2 / (R/Rdot)")
    ax.set_ylabel("AR at the turn")
    if ok.any():
        ax.legend(fontsize=7, title="marker: batch", title_fontsize=7)
    return _finish(fig, notes)


def fe_vs_rp(samples: pd.DataFrame, mechanics: Mapping[str, pd.DataFrame]):
    """Elastic and viscous wall stress, mechanics model against RP, every sample."""
    plt = _pyplot()
    notes: list[str] = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    pairs = (
        ("rp_elastic_kpa", "wall_stress_elastic_kpa"),
        ("rp_viscous_kpa", "wall_stress_viscous_kpa"),
    )
    for index, (_, row) in enumerate(samples.iterrows()):
        table = mechanics.get(row["sample"])
        if table is None or not len(table):
            continue
        colour = _colour(str(row["gel"]), index)
        for ax, (xc, yc) in zip(axes, pairs, strict=True):
            if xc not in table or yc not in table:
                continue
            x, y = _numeric(table[xc]), _numeric(table[yc])
            ok = np.isfinite(x) & np.isfinite(y)
            _count_left_out(notes, f"{row['sample']} {yc}", y, ok | np.isnan(y), log=False)
            if ok.any():
                ax.plot(x[ok], y[ok], "-", color=colour, lw=0.8, alpha=0.7)
    for ax, name in zip(axes, ("elastic", "viscous"), strict=True):
        lo, hi = ax.get_xlim()
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.set_xlabel(f"{name} stress, Rayleigh-Plesset (kPa)")
        ax.set_ylabel(f"{name} wall stress, mechanics model (kPa)")
    for index, gel in enumerate(dict.fromkeys(samples["gel"].astype(str))):
        axes[0].plot([], [], "-", color=_colour(gel, index), label=gel)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7)
    return _finish(fig, notes)


def recovered_vs_truth(samples: pd.DataFrame, truth: pd.DataFrame, columns: Sequence[str]):
    """Recovered per-sample values against the demo's ground truth (identity dashed)."""
    plt = _pyplot()
    notes: list[str] = []
    n = len(columns)
    ncols = 4
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 3 * nrows), squeeze=False)
    merged = samples.merge(truth, on="sample", suffixes=("", "_truth")) if len(truth) else None
    for ax, column in zip(axes.flat, columns, strict=False):
        ax.set_title(column, fontsize=8)
        if merged is None or f"{column}_truth" not in merged or column not in merged:
            _empty(ax, "no truth")
            continue
        x = _numeric(merged[f"{column}_truth"])
        y = _numeric(merged[column])
        finite = np.isfinite(x) & np.isfinite(y)
        _count_left_out(notes, column, y, finite | np.isnan(y), log=False)
        gels = merged["gel"].astype(str).to_numpy()
        for index, gel in enumerate(dict.fromkeys(gels)):
            pick = finite & (gels == gel)
            ax.plot(x[pick], y[pick], "o", ms=3, color=_colour(gel, index), label=gel)
        if finite.any():
            lo = min(x[finite].min(), y[finite].min())
            hi = max(x[finite].max(), y[finite].max())
            ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.set_xlabel("truth", fontsize=7)
        ax.set_ylabel("recovered", fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend(fontsize=7)
    return _finish(fig, notes)


def materials(curves: Sequence[Mapping]):
    """Compression and relaxation data with their fits (one panel each)."""
    plt = _pyplot()
    notes: list[str] = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    positive_time = False
    for index, curve in enumerate(curves):
        relaxation = curve["test"] != "compression"
        ax = axes[1] if relaxation else axes[0]
        colour = _colour(curve["gel"], index)
        x, y, model = _numeric(curve["x"]), _numeric(curve["y"]), _numeric(curve["model"])
        ok = _drawable(x, log=relaxation) & np.isfinite(y)
        _count_left_out(notes, f"{curve['gel']} {curve['specimen']}", x, ok, log=relaxation)
        positive_time |= relaxation and bool(ok.any())
        ax.plot(x[ok], y[ok], ".", ms=2, color=colour, alpha=0.4)
        fit = ok & np.isfinite(model)
        ax.plot(
            x[fit],
            model[fit],
            "-",
            lw=0.8,
            color=colour,
            label=f"{curve['gel']} {curve['specimen']}",
        )
    axes[0].set_xlabel("engineering strain (compressive)")
    axes[0].set_ylabel("engineering stress (kPa)")
    axes[0].set_title("neo-Hookean fits (Table 1)")
    _set_log(axes[1], "x", positive_time)
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel("stress (kPa)")
    axes[1].set_title("Prony fits (Table 2)")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, ncol=2)
    return _finish(fig, notes)


def placeholder(text: str):
    """A small figure that says why the real one is missing (the script logs the error)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 2))
    ax.axis("off")
    ax.text(0.5, 0.5, text[:300], ha="center", va="center", wrap=True, fontsize=8)
    fig.omitted = [text]
    return fig


def montage(images: Sequence[np.ndarray], labels: Sequence[str], *, ncols: int = 6):
    """A grid of QC images with their sample ids (any size, grey or colour, any dtype)."""
    plt = _pyplot()
    n = max(1, len(images))
    ncols = max(1, min(ncols, n))
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.4 * ncols, 1.6 * nrows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, image, label in zip(axes.flat, images, labels, strict=False):
        image = np.asarray(image)
        if image.dtype != np.uint8:
            finite = np.nan_to_num(image.astype(float), nan=0.0, posinf=0.0, neginf=0.0)
            top = finite.max() if finite.size and finite.max() > 0 else 1.0
            image = np.clip(finite / top * 255, 0, 255).astype(np.uint8)
        ax.imshow(image, cmap="gray" if image.ndim == 2 else None, vmin=0, vmax=255)
        ax.set_title(label, fontsize=7)
    if not images:
        _empty(axes[0][0], "no QC images")
    return _finish(fig, [])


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
        _set_log(ax, "x", drawn)
        ax.set_xlabel("inflation rate (µl/min)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    axes[0].set_title("E_nic from Pc (finite-size criterion)", fontsize=9)
    axes[1].set_title("eta from the pressure balance (mu fixed)", fontsize=9)
    return _finish(fig, [])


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
    return _finish(fig, [])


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
    return _finish(fig, [])
