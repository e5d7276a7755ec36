"""One sample's scalars: the stages' records joined, with the gel-dependent quantities.

The ``summary`` stage: Gc and the two fracture lengths (:mod:`cavrheo.fracture`), the
Deborah number at the AR turn and the minimum radius of eq. 2 need the gel constants,
so they are computed here rather than in the stage that measured their inputs; editing
a gel re-runs only this and what reads it. The record's names are the contract's
``results/samples.csv`` columns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from cavrheo.cavitation_scales import deborah, r_min_mm
from cavrheo.fracture import (
    elastoadhesive_length_um,
    elastocohesive_length_um,
    fracture_energy_j_m2,
)
from cavrheo.io import number
from cavrheo.materials import shear_modulus_pa
from cavrheo.sidecar import GrowthLaw, growth_law
from cavrheo.status import merge_status
from cavrheo.units import kpa_to_pa, min_to_s, ms_to_s

__all__ = ["deborah_at_turn", "minimum_radius_mm", "sample_summary"]


def deborah_at_turn(law: GrowthLaw, t_turn_ms: float, tau2_min: float) -> float:
    """``De = tau2 Rdot / R`` of the growth law at the AR turn (NaN without either)."""
    if not (math.isfinite(t_turn_ms) and math.isfinite(law.tau_ms)):
        return math.nan
    t_s = ms_to_s(t_turn_ms)
    return float(deborah(min_to_s(tau2_min), law.radius_mm(t_s), law.velocity_mm_s(t_s)))


def minimum_radius_mm(
    r0_mm: float, pc_kpa: float, gel: Mapping[str, Any], *, p_g0_kpa: float
) -> float:
    """R_min of eq. 2 for a growth-law R0 and the critical pressure (NaN without either)."""
    if not (math.isfinite(r0_mm) and math.isfinite(pc_kpa)):
        return math.nan
    return r_min_mm(
        r0_mm=r0_mm,
        mu_pa=shear_modulus_pa(gel["c10_kpa"]),
        density_kg_m3=gel["density_kg_m3"],
        delta_p_pa=kpa_to_pa(pc_kpa),
        surface_tension_n_m=gel["surface_tension_n_m"],
        p_g0_pa=kpa_to_pa(p_g0_kpa),
    )


def sample_summary(
    row: Mapping[str, Any],
    gel: Mapping[str, Any],
    *,
    needle_radius_um: float,
    p_g0_kpa: float,
    movie: Mapping[str, Any],
    pressure: Mapping[str, Any],
    align: Mapping[str, Any],
    kinetics: Mapping[str, Any],
) -> dict[str, Any]:
    """The ``results/samples/{s}.json`` record of one sample.

    Parameters
    ----------
    row : mapping
        The sample sheet row (``sample``, ``gel``, ``batch``, ``rate_ul_min``).
    gel : mapping
        The gel's constants in config units (``youngs_modulus_kpa``, ``c10_kpa``,
        ``density_kg_m3``, ``surface_tension_n_m``, ``work_of_fracture_kj_m3``,
        ``prony``).
    needle_radius_um : float
        Needle inner radius r of eq. 10 (um).
    p_g0_kpa : float
        Initial gas pressure of eq. 2 (kPa, absolute).
    movie, pressure, align, kinetics : mapping
        The stages' side files.

    Returns
    -------
    dict
        The worst status and every reason of the stages, and the sample's scalars
        (contract names, NaN where a stage did not produce one).
    """
    status, reason = merge_status([movie, pressure, align, kinetics])
    pc = number(pressure.get("pc_kpa"))
    e_kpa = gel["youngs_modulus_kpa"]
    gc = fracture_energy_j_m2(pc, needle_radius_um=needle_radius_um, youngs_modulus_kpa=e_kpa)
    law = growth_law(kinetics)
    t_turn = number(kinetics.get("t_ar_turn_ms"))
    return {
        "sample": row["sample"],
        "gel": row["gel"],
        "batch": row["batch"],
        "rate_ul_min": row["rate_ul_min"],
        "status": status,
        "reason": reason,
        "pc_kpa": pc,
        "gc_j_m2": gc,
        "t_init_s": number(align.get("t_init_s")),
        "r0_mm": law.r0_mm,
        "r1_mm": law.r1_mm,
        "tau_ms": law.tau_ms,
        "fit_r2": number(kinetics.get("fit_r2")),
        "t_ar_turn_ms": t_turn,
        "ar_turn_kind": kinetics.get("ar_turn_kind") or "none",
        "ar_at_turn": number(kinetics.get("ar_at_turn")),
        "t_gvg_min_ms": number(kinetics.get("t_gvg_min_ms")),
        "deborah": deborah_at_turn(law, t_turn, gel["prony"]["tau2_min"]),
        "r_min_mm": minimum_radius_mm(law.r0_mm, pc, gel, p_g0_kpa=p_g0_kpa),
        "elastoadhesive_um": elastoadhesive_length_um(gc, e_kpa),
        "elastocohesive_um": elastocohesive_length_um(gc, gel["work_of_fracture_kj_m3"]),
        "pc_se_kpa": number(pressure.get("pc_se_kpa")),
        "t_init_se_s": number(align.get("t_init_se_s")),
        "r0_se_mm": number(kinetics.get("r0_mm_se")),
        "r1_se_mm": number(kinetics.get("r1_mm_se")),
        "tau_se_ms": number(kinetics.get("tau_ms_se")),
        "t_ar_turn_se_ms": number(kinetics.get("t_ar_turn_se_ms")),
        "t_gvg_min_data_ms": number(kinetics.get("t_gvg_min_data_ms")),
        "growth_law": kinetics.get("growth_law"),
        "clock_offset_s": number(align.get("offset_s")),
        "clock_offset_se_s": number(align.get("offset_se_s")),
        "t_collapse_s": number(pressure.get("t_collapse_s")),
        "onset_frame": movie.get("onset_frame"),
        "collapse_frame": movie.get("collapse_frame"),
        "n_frames": movie.get("n_frames"),
        "n_dropped_lines": pressure.get("n_dropped"),
    }
