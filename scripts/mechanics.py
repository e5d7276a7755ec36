"""Wall stresses of one sample: RP terms from the growth law against the chosen
mechanics level (closed form, 1D FE or 2D axisymmetric FE), with the measured pressure."""

import math

import numpy as np
import pandas as pd

from cavrheo.contract import MECHANICS_COLUMNS
from cavrheo.growth import growth_accel_mm_s2, growth_law_mm, growth_velocity_mm_s
from cavrheo.io import number, open_log, read_json, write_csv, write_json
from cavrheo.mechanics import Material, wall_stress_history
from cavrheo.rayleigh_plesset import pressure_balance, rp_terms
from cavrheo.window import growth_frames, smooth_aspect_ratio

log = open_log(snakemake.log[0], "mechanics")
sample = snakemake.wildcards.sample
kinetics = read_json(snakemake.input.kinetics)
align = read_json(snakemake.input.align)
frames = pd.read_csv(snakemake.input.frames)
trace = pd.read_csv(snakemake.input.pressure)
material = dict(snakemake.params.material)
options, rp = snakemake.params.options, snakemake.params.rayleigh_plesset
fitted_path = snakemake.input.get("fitted")
if fitted_path:
    fitted = read_json(fitted_path).get(snakemake.params.gel, {})
    if fitted.get("c10_kpa") is not None:
        material["c10_kpa"] = fitted["c10_kpa"]
    material["prony"] = fitted.get("prony", material["prony"])
    log.info("using fitted materials: %s", material)

meta = {"status": "ok", "reason": "", "model": None}
table = pd.DataFrame(columns=list(MECHANICS_COLUMNS))
r0, r1, tau = (number(kinetics.get(k)) for k in ("r0_mm", "r1_mm", "tau_ms"))
nu = kinetics.get("nu") or 1.0
n = int(kinetics.get("n_growth_frames") or 0)
t0 = number(kinetics.get("growth_t0_movie_s"))
fps = 1.0 / np.median(np.diff(frames["time_s"])) if len(frames) > 1 else math.nan


def wall_stresses():
    """RP terms, the chosen mechanics level and the aligned pressure on the frame times."""
    t_s = np.arange(n) / fps
    r_m = growth_law_mm(t_s, r0, r1, tau, nu=nu) * 1e-3
    v = growth_velocity_mm_s(t_s, r0, r1, tau, nu=nu) * 1e-3
    a = growth_accel_mm_s2(t_s, r0, r1, tau, nu=nu) * 1e-3
    detected = growth_frames(
        frames, onset_frame=kinetics["onset_frame"], last_frame=kinetics["last_growth_frame"]
    )
    ar = None
    if len(detected):
        ar_frames = smooth_aspect_ratio(detected["time_s"].to_numpy(), detected["ar"].to_numpy())
        ar = np.interp(t_s + t0, detected["time_s"], ar_frames)
    prony = material["prony"]
    mat = Material(
        mu_pa=2.0 * material["c10_kpa"] * 1e3,
        eta_pa_s=material["viscosity_pa_s"],
        prony_g=(prony["g1"], prony["g2"]),
        prony_tau_s=(prony["tau1_min"] * 60.0, prony["tau2_min"] * 60.0),
    )
    terms = rp_terms(
        t_s,
        r_m,
        v,
        a,
        r0_m=r0 * 1e-3,
        mu_pa=mat.mu_pa,
        eta_pa_s=mat.eta_pa_s,
        surface_tension_n_m=material["surface_tension_n_m"],
        density_kg_m3=material["density_kg_m3"],
        p_g0_pa=rp["p_g0_kpa"] * 1e3,
        p_v_pa=rp["p_v_kpa"] * 1e3,
        polytropic_k=rp["polytropic_k"],
    )
    result = wall_stress_history(
        t_s,
        r_m,
        material=mat,
        aspect_ratio=ar,
        outer_radius_m=options["outer_radius_mm"] * 1e-3,
        level=options["level"],
        tol=options["tolerance"],
        velocity_m_s=v,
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
    offset = number(align.get("offset_s"))
    pressure = np.full(n, np.nan)
    if len(trace) and math.isfinite(offset):
        growth_time = trace["time_s"].to_numpy() - offset - t0
        inside = (t_s >= growth_time.min()) & (t_s <= growth_time.max())
        pressure[inside] = np.interp(t_s[inside], growth_time, trace["pressure_kpa"])
    table = pd.DataFrame(
        {
            "time_ms": t_s * 1e3,
            "radius_mm": r_m * 1e3,
            "stretch": r_m / (r0 * 1e-3),
            "model": result.model,
            "wall_stress_elastic_kpa": np.asarray(result.wall_stress_elastic_pa) / 1e3,
            "wall_stress_viscous_kpa": np.asarray(result.wall_stress_viscous_pa) / 1e3,
            "rp_elastic_kpa": terms["elastic_pa"] / 1e3,
            "rp_viscous_kpa": terms["viscous_pa"] / 1e3,
            "rp_surface_kpa": terms["surface_pa"] / 1e3,
            "rp_inertia_kpa": terms["inertia_pa"] / 1e3,
            "pressure_kpa": pressure,
        }
    )
    _, balance = pressure_balance(terms, pressure)
    meta.update({f"balance_{k}": v for k, v in balance.items()})
    for name in ("elastic", "viscous"):
        diff = table[f"wall_stress_{name}_kpa"] - table[f"rp_{name}_kpa"]
        peak = np.nanmax(np.abs(table[f"rp_{name}_kpa"]))
        meta[f"fe_minus_rp_{name}_max_kpa"] = float(np.nanmax(np.abs(diff)))
        meta[f"fe_minus_rp_{name}_rel"] = float(np.nanmax(np.abs(diff)) / peak) if peak else None
    return table


if not (math.isfinite(r0) and math.isfinite(tau) and n >= 2 and math.isfinite(fps)):
    # The growth fit's own record says why there is no fit; only the status comes along.
    meta.update(status="flagged", reason="")
else:
    try:
        table = wall_stresses()
    except Exception as err:  # a numerical failure flags this sample, never the batch
        log.exception("mechanics failed")
        meta.update(status="flagged", reason=f"mechanics failed: {type(err).__name__}: {err}")
write_csv(snakemake.output.table, table)
write_json(snakemake.output.meta, meta)
log.info("%s: model %s (%s)", sample, meta["model"], meta.get("model_reason", ""))
log.info("level error estimates: %s", meta.get("level_error_estimates"))
log.info("status %s %s", meta["status"], meta["reason"])
