"""Per-sample scalars that depend on the gel constants (Gc, lengths, De, R_min)."""

import math

from cavrheo.cavitation_scales import deborah, r_min_mm
from cavrheo.growth import growth_law_mm, growth_velocity_mm_s
from cavrheo.io import merge_status, number, open_log, read_json, write_json
from cavrheo.pressure import (
    elastoadhesive_length_um,
    elastocohesive_length_um,
    fracture_energy_j_m2,
)

log = open_log(snakemake.log[0], "summary")
movie = read_json(snakemake.input.frames_meta)
pressure = read_json(snakemake.input.pressure_meta)
align = read_json(snakemake.input.align)
kinetics = read_json(snakemake.input.kinetics)
row, gel, rp = snakemake.params.row, snakemake.params.gel, snakemake.params.rayleigh_plesset

status, reason = merge_status([movie, pressure, align, kinetics])
pc = number(pressure.get("pc_kpa"))
e_kpa = gel["youngs_modulus_kpa"]
gc = fracture_energy_j_m2(
    pc, needle_radius_um=snakemake.params.needle["inner_radius_um"], youngs_modulus_kpa=e_kpa
)
r0, r1, tau = (number(kinetics.get(k)) for k in ("r0_mm", "r1_mm", "tau_ms"))
nu = kinetics.get("nu") or 1.0
t_turn = number(kinetics.get("t_ar_turn_ms"))
de = math.nan
if math.isfinite(t_turn) and math.isfinite(tau):
    tau2_s = gel["prony"]["tau2_min"] * 60.0
    t_s = t_turn / 1000.0
    de = float(
        deborah(
            tau2_s,
            growth_law_mm(t_s, r0, r1, tau, nu=nu),
            growth_velocity_mm_s(t_s, r0, r1, tau, nu=nu),
        )
    )
r_min = math.nan
if math.isfinite(r0) and math.isfinite(pc):
    r_min = r_min_mm(
        r0_mm=r0,
        mu_pa=2.0 * gel["c10_kpa"] * 1e3,
        density_kg_m3=gel["density_kg_m3"],
        delta_p_pa=pc * 1e3,
        surface_tension_n_m=gel["surface_tension_n_m"],
        p_g0_pa=rp["p_g0_kpa"] * 1e3,
    )
record = {
    "sample": row["sample"],
    "gel": row["gel"],
    "batch": row["batch"],
    "rate_ul_min": row["rate_ul_min"],
    "status": status,
    "reason": reason,
    "pc_kpa": pc,
    "gc_j_m2": gc,
    "t_init_s": number(align.get("t_init_s")),
    "r0_mm": r0,
    "r1_mm": r1,
    "tau_ms": tau,
    "fit_r2": number(kinetics.get("fit_r2")),
    "t_ar_turn_ms": t_turn,
    "ar_turn_kind": kinetics.get("ar_turn_kind") or "none",
    "ar_at_turn": number(kinetics.get("ar_at_turn")),
    "t_gvg_min_ms": number(kinetics.get("t_gvg_min_ms")),
    "deborah": de,
    "r_min_mm": r_min,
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
write_json(snakemake.output[0], record)
log.info("%s: %s %s", row["sample"], status, reason)
