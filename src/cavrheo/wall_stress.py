"""One sample's wall stresses: the growth law through Rayleigh-Plesset and the mechanics.

The ``mechanics`` stage of the workflow. The fitted growth law (eq. 12, SI) is sampled at
the frame rate over the growth window; the RP stress terms (eq. 14-16) and the chosen
mechanics level (:func:`cavrheo.mechanics.wall_stress_history`) are evaluated on it,
with the cavity's smoothed aspect ratio and the measured line pressure moved onto the
same growth times. The record says which level was used, why, what each simplification
costs on this history, and how far the FE wall stress is from the RP terms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from cavrheo.contract import MECHANICS_COLUMNS
from cavrheo.io import number
from cavrheo.mechanics import Material, wall_stress_history
from cavrheo.rayleigh_plesset import pressure_balance, rp_terms
from cavrheo.sidecar import GrowthLaw, growth_law
from cavrheo.units import kpa_to_pa, m_to_mm, mm_to_m, pa_to_kpa, s_to_ms
from cavrheo.window import growth_frames, smooth_aspect_ratio

__all__ = [
    "aspect_ratio_on_growth_time",
    "fe_minus_rp",
    "growth_history_si",
    "pressure_on_growth_time",
    "sample_wall_stresses",
]


def growth_history_si(law: GrowthLaw, n_frames: int, fps: float) -> tuple[np.ndarray, ...]:
    """``(t_s, radius_m, velocity_m_s, accel_m_s2)`` of the law at ``n_frames`` frames.

    The rates are finite at the onset frame, where a Richards law's are not
    (:meth:`cavrheo.sidecar.GrowthLaw.rates_on_frames`).
    """
    t_s = np.arange(n_frames) / fps
    velocity, accel = law.rates_on_frames(t_s)
    return t_s, mm_to_m(law.radius_mm(t_s)), mm_to_m(velocity), mm_to_m(accel)


def aspect_ratio_on_growth_time(
    frames: pd.DataFrame, kinetics: Mapping[str, Any], t_s: np.ndarray
) -> np.ndarray | None:
    """The smoothed measured AR at growth times ``t_s`` (None without detected frames).

    Growth time 0 is ``growth_t0_movie_s`` on the movie clock.
    """
    detected = growth_frames(
        frames, onset_frame=kinetics["onset_frame"], last_frame=kinetics["last_growth_frame"]
    )
    if not len(detected):
        return None
    t0 = number(kinetics.get("growth_t0_movie_s"))
    ar_frames = smooth_aspect_ratio(detected["time_s"].to_numpy(), detected["ar"].to_numpy())
    return np.interp(t_s + t0, detected["time_s"], ar_frames)


def pressure_on_growth_time(
    trace: pd.DataFrame, t_s: np.ndarray, *, offset_s: float, t0_movie_s: float
) -> np.ndarray:
    """Measured pressure (kPa) at growth times ``t_s``; NaN outside the log or unaligned.

    ``movie_time = pressure_time - offset_s`` and growth time is movie time minus
    ``t0_movie_s``.
    """
    pressure = np.full(t_s.size, np.nan)
    if len(trace) and math.isfinite(offset_s):
        growth_time = trace["time_s"].to_numpy() - offset_s - t0_movie_s
        inside = (t_s >= growth_time.min()) & (t_s <= growth_time.max())
        pressure[inside] = np.interp(t_s[inside], growth_time, trace["pressure_kpa"])
    return pressure


def fe_minus_rp(table: pd.DataFrame) -> dict[str, float | None]:
    """Largest |mechanics - RP| of the elastic and viscous wall stress (kPa, and relative).

    ``fe_minus_rp_{name}_rel`` is over the peak |RP term|; None when that peak is 0.
    """
    out: dict[str, float | None] = {}
    for name in ("elastic", "viscous"):
        diff = table[f"wall_stress_{name}_kpa"] - table[f"rp_{name}_kpa"]
        peak = np.nanmax(np.abs(table[f"rp_{name}_kpa"]))
        out[f"fe_minus_rp_{name}_max_kpa"] = float(np.nanmax(np.abs(diff)))
        out[f"fe_minus_rp_{name}_rel"] = float(np.nanmax(np.abs(diff)) / peak) if peak else None
    return out


def _frame_rate(frames: pd.DataFrame) -> float:
    return 1.0 / np.median(np.diff(frames["time_s"])) if len(frames) > 1 else math.nan


def _stress_table(t_s, r_m, r0_m, result, terms, pressure_kpa) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "time_ms": s_to_ms(t_s),
            "radius_mm": m_to_mm(r_m),
            "stretch": r_m / r0_m,
            "model": result.model,
            "wall_stress_elastic_kpa": pa_to_kpa(np.asarray(result.wall_stress_elastic_pa)),
            "wall_stress_viscous_kpa": pa_to_kpa(np.asarray(result.wall_stress_viscous_pa)),
            "rp_elastic_kpa": pa_to_kpa(terms["elastic_pa"]),
            "rp_viscous_kpa": pa_to_kpa(terms["viscous_pa"]),
            "rp_surface_kpa": pa_to_kpa(terms["surface_pa"]),
            "rp_inertia_kpa": pa_to_kpa(terms["inertia_pa"]),
            "pressure_kpa": pressure_kpa,
        }
    )


def _wall_stresses(kinetics, align, frames, trace, *, material, options, rp, meta):
    """The stress table of a sample whose growth law exists; fills ``meta``."""
    law = growth_law(kinetics)
    t0 = number(kinetics.get("growth_t0_movie_s"))
    n = int(kinetics.get("n_growth_frames") or 0)
    t_s, r_m, v, a = growth_history_si(law, n, _frame_rate(frames))
    ar = aspect_ratio_on_growth_time(frames, kinetics, t_s)
    mat = Material.from_gel(material)
    terms = rp_terms(
        t_s,
        r_m,
        v,
        a,
        r0_m=mm_to_m(law.r0_mm),
        mu_pa=mat.mu_pa,
        eta_pa_s=mat.eta_pa_s,
        surface_tension_n_m=material["surface_tension_n_m"],
        density_kg_m3=material["density_kg_m3"],
        p_g0_pa=kpa_to_pa(rp["p_g0_kpa"]),
        p_v_pa=kpa_to_pa(rp["p_v_kpa"]),
        polytropic_k=rp["polytropic_k"],
    )
    result = wall_stress_history(
        t_s,
        r_m,
        material=mat,
        aspect_ratio=ar,
        outer_radius_m=mm_to_m(options["outer_radius_mm"]),
        level=options["level"],
        tol=options["tolerance"],
        velocity_m_s=v,
        wall_axisym=options.get("wall", "sliding"),
    )
    # The level estimates quantify what each simplification costs on this history:
    # closed_form_vs_fe_1d is the finite-size / viscoelastic effect of the thick sphere,
    # fe_1d_vs_fe_axisym the cost of ignoring the cavity's shape and the real cylinder.
    meta["level_error_estimates"] = result.estimates
    meta["error_estimate"] = result.error_estimate
    meta.update(
        model=result.model,
        model_reason=result.reason,
        cpu_s=result.cpu_s,
        max_stretch_reached=result.max_stretch_reached,
    )
    if not result.ok:
        meta.update(status="flagged", reason=f"mechanics ({result.model}): {result.reason}")
    pressure = pressure_on_growth_time(
        trace, t_s, offset_s=number(align.get("offset_s")), t0_movie_s=t0
    )
    table = _stress_table(t_s, r_m, mm_to_m(law.r0_mm), result, terms, pressure)
    _, balance = pressure_balance(terms, pressure)
    meta.update({f"balance_{k}": v for k, v in balance.items()})
    meta.update(fe_minus_rp(table))
    return table


def sample_wall_stresses(
    kinetics: Mapping[str, Any],
    align: Mapping[str, Any],
    frames: pd.DataFrame,
    trace: pd.DataFrame,
    *,
    material: Mapping[str, Any],
    options: Mapping[str, Any],
    rayleigh_plesset: Mapping[str, Any],
    logger=None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The ``mechanics`` stage of one sample: the stress table and its record.

    Parameters
    ----------
    kinetics, align : mapping
        The sample's kinetics and align side files.
    frames, trace : pandas.DataFrame
        Its frame table and pressure table (``time_s``, ``pressure_kpa``).
    material : mapping
        The gel's constants in config units (``c10_kpa``, ``viscosity_pa_s``,
        ``surface_tension_n_m``, ``density_kg_m3``, ``prony`` with minutes).
    options : mapping
        The ``mechanics:`` config block (``level``, ``tolerance``, ``outer_radius_mm``).
    rayleigh_plesset : mapping
        The ``rayleigh_plesset:`` config block (``p_g0_kpa``, ``p_v_kpa``,
        ``polytropic_k``).
    logger : logging.Logger, optional
        Receives the traceback of a numerical failure.

    Returns
    -------
    (table, record)
        ``table`` has the contract's mechanics columns (empty without a growth law);
        ``record`` ``status``, ``reason``, ``model`` and the level, balance and FE-RP
        figures. A numerical failure flags the sample (never raises).
    """
    meta: dict[str, Any] = {"status": "ok", "reason": "", "model": None}
    table = pd.DataFrame(columns=list(MECHANICS_COLUMNS))
    law = growth_law(kinetics)
    n = int(kinetics.get("n_growth_frames") or 0)
    if not (law.ok and n >= 2 and math.isfinite(_frame_rate(frames))):
        # The growth fit's own record says why there is no fit; only the status comes along.
        meta.update(status="flagged", reason="")
        return table, meta
    try:
        table = _wall_stresses(
            kinetics,
            align,
            frames,
            trace,
            material=material,
            options=options,
            rp=rayleigh_plesset,
            meta=meta,
        )
    except Exception as err:  # a numerical failure flags this sample, never the batch
        if logger is not None:
            logger.exception("mechanics failed")
        meta.update(status="flagged", reason=f"mechanics failed: {type(err).__name__}: {err}")
    return table, meta
