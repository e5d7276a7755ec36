"""One sample's mechanics stage: the growth law through RP and the closed form, with the
measured pressure moved onto growth time. Exact answers: the growth law itself (eq. 12),
eq. 15's elastic term and 4 eta Rdot/R for the RP columns, the thick-sphere closed form
for the forced closed-form level."""

import math

import numpy as np
import pandas as pd
import pytest

from cavrheo.contract import MECHANICS_COLUMNS
from cavrheo.mechanics import cavity_pressure_thick_sphere_pa
from cavrheo.reference import TABLE4_GROWTH
from cavrheo.wall_stress import pressure_on_growth_time, sample_wall_stresses

FPS = 240.0
R0, R1, TAU = TABLE4_GROWTH["E"][500]
GEL = {
    "c10_kpa": 2.095,
    "viscosity_pa_s": 6.0,
    "surface_tension_n_m": 0.072,
    "density_kg_m3": 1000.0,
    "prony": {"g1": 0.0, "g2": 0.0, "tau1_min": 9.8, "tau2_min": 133.1},
}
RP = {"p_g0_kpa": 101.325, "p_v_kpa": 2.339, "polytropic_k": 1.0}
OPTIONS = {"level": "closed_form", "tolerance": 0.01, "outer_radius_mm": 7.0}


def _sample(onset=10, n=30):
    frame = np.arange(onset + n + 10)
    t = frame / FPS
    window = (frame >= onset) & (frame < onset + n)
    tg = t - onset / FPS
    frames = pd.DataFrame(
        {
            "frame": frame,
            "time_s": t,
            "detected": window.astype(int),
            "r_eff_mm": np.where(window, R0 + R1 * (1 - np.exp(-tg / (TAU / 1e3))), np.nan),
            "ar": np.where(window, 1.2, np.nan),
        }
    )
    kinetics = {
        "r0_mm": R0,
        "r1_mm": R1,
        "tau_ms": TAU,
        "onset_frame": onset,
        "last_growth_frame": onset + n - 1,
        "n_growth_frames": n,
        "growth_t0_movie_s": onset / FPS,
    }
    # The Arduino clock runs 5 s ahead; the line pressure ramps 10 -> 12 kPa.
    offset = 5.0
    t_p = np.linspace(offset, offset + 0.5, 501)
    trace = pd.DataFrame({"time_s": t_p, "pressure_kpa": np.linspace(10.0, 12.0, 501)})
    return kinetics, {"offset_s": offset}, frames, trace


def test_closed_form_level_on_the_growth_law():
    kinetics, align, frames, trace = _sample()
    table, meta = sample_wall_stresses(
        kinetics, align, frames, trace, material=GEL, options=OPTIONS, rayleigh_plesset=RP
    )
    assert list(table.columns) == list(MECHANICS_COLUMNS)
    assert meta["status"] == "ok" and meta["model"] == "closed_form"
    t = table["time_ms"].to_numpy() / 1e3
    np.testing.assert_allclose(t, np.arange(30) / FPS)
    u = np.exp(-t / (TAU / 1e3))
    np.testing.assert_allclose(table["radius_mm"], R0 + R1 * (1 - u), rtol=1e-12)
    lam = table["stretch"].to_numpy()
    mu = 2 * 2.095e3
    # RP terms: eq. 15 and 4 eta Rdot/R (kPa).
    np.testing.assert_allclose(
        table["rp_elastic_kpa"], mu / 2 * (5 - 4 / lam - lam**-4) / 1e3, rtol=1e-12, atol=1e-15
    )
    rdot = R1 / (TAU / 1e3) * u
    np.testing.assert_allclose(
        table["rp_viscous_kpa"], 4 * 6.0 * rdot / table["radius_mm"] / 1e3, rtol=1e-12
    )
    # Forced closed form, elastic gel (no Prony): the 7 mm thick sphere exactly.
    expected = cavity_pressure_thick_sphere_pa(lam, mu, outer_ratio=7.0 / R0) / 1e3
    np.testing.assert_allclose(table["wall_stress_elastic_kpa"], expected, rtol=1e-12)
    # Pressure: movie time = Arduino time - 5 s, growth time = movie time - onset.
    t_movie = t + 10 / FPS
    np.testing.assert_allclose(table["pressure_kpa"], 10.0 + 4.0 * t_movie, rtol=1e-9)
    # Thick sphere vs infinite body: the FE-RP figures say how far apart they are.
    diff = np.abs(table["wall_stress_elastic_kpa"] - table["rp_elastic_kpa"])
    assert meta["fe_minus_rp_elastic_max_kpa"] == pytest.approx(diff.max())
    assert meta["balance_n_points"] == 30


def test_no_growth_law_or_a_solver_failure_flags_the_sample():
    kinetics, align, frames, trace = _sample()
    table, meta = sample_wall_stresses(
        {**kinetics, "tau_ms": None}, align, frames, trace,
        material=GEL, options=OPTIONS, rayleigh_plesset=RP,
    )  # fmt: skip
    assert table.empty and meta["status"] == "flagged" and meta["reason"] == ""
    bad = {**GEL, "c10_kpa": -1.0}  # Material rejects mu <= 0: caught, not raised
    table, meta = sample_wall_stresses(
        kinetics, align, frames, trace, material=bad, options=OPTIONS, rayleigh_plesset=RP
    )
    assert meta["status"] == "flagged" and "mu_pa must be > 0" in meta["reason"]
    assert list(table.columns) == list(MECHANICS_COLUMNS) and table.empty


def test_pressure_outside_the_log_or_unaligned_is_nan():
    trace = pd.DataFrame({"time_s": [1.0, 2.0], "pressure_kpa": [3.0, 5.0]})
    got = pressure_on_growth_time(trace, np.array([0.0, 0.5, 2.0]), offset_s=0.5, t0_movie_s=0.0)
    # Growth times 0.5 and 1.5 s are the log's ends: 0 and 2 s lie outside it.
    np.testing.assert_allclose(got, [math.nan, 3.0, math.nan], equal_nan=True)
    unaligned = pressure_on_growth_time(trace, np.array([0.7]), offset_s=math.nan, t0_movie_s=0)
    assert math.isnan(unaligned[0])


@pytest.mark.parametrize("nu", [0.99, 1.0033])
def test_richards_law_near_one_gives_finite_stresses_at_the_onset(nu):
    """A Richards fit with nu just below 1 (infinite dR/dt at the onset) was flagged
    "velocity_m_s must be finite"; just above 1, rp_inertia_kpa was inf at t = 0. The
    onset frame's rates are the law's means over the first frame interval."""
    kinetics, align, frames, trace = _sample()
    table, meta = sample_wall_stresses(
        {**kinetics, "nu": nu}, align, frames, trace,
        material=GEL, options=OPTIONS, rayleigh_plesset=RP,
    )  # fmt: skip
    assert meta["status"] == "ok", meta["reason"]
    numbers = table.drop(columns="model").to_numpy(float)
    assert np.isfinite(numbers).all()
    t = table["time_ms"].to_numpy() / 1e3
    g = 1 - np.exp(-t / (TAU / 1e3))
    r = R0 + R1 * g**nu
    np.testing.assert_allclose(table["radius_mm"], r, rtol=1e-12)
    rdot = R1 * nu * g[1:] ** (nu - 1) * (1 - g[1:]) / (TAU / 1e3)  # exact after the onset
    np.testing.assert_allclose(table["rp_viscous_kpa"][1:], 4 * 6.0 * rdot / r[1:] / 1e3, rtol=1e-9)
    # The onset: for nu < 1 the mean velocity over the first frame interval; for nu > 1
    # the law's own (0, finite), only its infinite acceleration is replaced.
    rdot0 = (r[1] - r[0]) * FPS if nu < 1 else 0.0
    assert table["rp_viscous_kpa"][0] == pytest.approx(4 * 6.0 * rdot0 / r[0] / 1e3, rel=1e-9)
