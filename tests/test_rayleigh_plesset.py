"""Checks of cavrheo.rayleigh_plesset against limits and hand-computed values."""

import numpy as np
import pandas as pd
import pytest

from cavrheo import growth, reference
from cavrheo.rayleigh_plesset import neo_hookean_elastic_pa, pressure_balance, rp_terms

RHO = 1000.0
# Atmospheric gas pressure and water's vapour pressure at 20 C, isothermal.
GAS = {"p_g0_pa": 101325.0, "p_v_pa": 2339.0, "polytropic_k": 1.0}
MU = 2 * reference.TABLE1_C10_MEAN_E_KPA * 1e3  # mu = 2 C10 (Table 1 mean, E gels)


def _terms(r, v, a, **kw):
    r = np.atleast_1d(np.asarray(r, float))
    args = dict(r0_m=1e-3, mu_pa=MU, eta_pa_s=10.0, surface_tension_n_m=0.072, density_kg_m3=RHO)
    args.update(GAS)
    args.update(kw)
    return rp_terms(
        np.arange(r.size) / 240.0,
        r,
        np.broadcast_to(v, r.shape),
        np.broadcast_to(a, r.shape),
        **args,
    )


def test_columns():
    df = _terms([1e-3, 2e-3], 0.07, 0.0)
    assert list(df.columns) == [
        "time_s",
        "inertia_pa",
        "viscous_pa",
        "surface_pa",
        "elastic_pa",
        "gas_pa",
    ]


def test_elastic_limits():
    """E_NH = 0 at R = R0; -> 2.5 mu = 5E/6 (E = 3 mu) as R/R0 -> infinity."""
    assert neo_hookean_elastic_pa(1e-3, 1e-3, MU) == pytest.approx(0.0, abs=1e-12)
    far = neo_hookean_elastic_pa(1e3, 1e-3, MU)
    assert far == pytest.approx(2.5 * MU, rel=1e-5)  # 4 R0/R = 4e-6 relative
    assert far == pytest.approx(5 * (3 * MU) / 6, rel=1e-5)
    # at R = 2 R0: mu/2 (5 - 2 - 1/16)
    assert neo_hookean_elastic_pa(2.0, 1.0, MU) == pytest.approx(MU / 2 * (3 - 1 / 16), rel=1e-14)


def test_inertia_is_a_few_pascal():
    """docs/physics.md section 7: R ~ 2 mm, Rdot ~ 0.07 m/s, Rddot = 0 gives rho 1.5 Rdot^2 ~ 7 Pa."""
    df = _terms(2e-3, 0.07, 0.0)
    assert df["inertia_pa"].iloc[0] == pytest.approx(1.5 * RHO * 0.07**2, rel=1e-14)
    assert 1.0 < df["inertia_pa"].iloc[0] < 10.0
    # against kPa-scale elastic stress at R = 2 R0
    assert df["elastic_pa"].iloc[0] > 100 * df["inertia_pa"].iloc[0]


def test_viscous_and_surface_hand_values():
    # eta = 10 Pa s, Rdot = 0.07 m/s, R = 2 mm: 4 * 10 * 0.07 / 0.002 = 1400 Pa
    df = _terms(2e-3, 0.07, 0.0)
    assert df["viscous_pa"].iloc[0] == pytest.approx(1400.0, rel=1e-14)
    # 2 * 0.072 / 0.002 = 72 Pa
    assert df["surface_pa"].iloc[0] == pytest.approx(72.0, rel=1e-14)


def test_gas_term_isothermal():
    df = _terms([1e-3, 2e-3], 0.0, 0.0, p_g0_pa=101325.0, p_v_pa=2339.0)
    np.testing.assert_allclose(df["gas_pa"], [2339.0 + 101325.0, 2339.0 + 101325.0 / 8])


def test_terms_from_growth_law_match_gvg():
    """Inertia from the growth-law derivatives equals rho * gvg_series."""
    r0, r1, tau = 0.87, 1.93, 27.58
    t = np.arange(0.0, 0.1, 1 / 240)
    r = growth.growth_law_mm(t, r0, r1, tau) * 1e-3
    v = growth.growth_velocity_mm_s(t, r0, r1, tau) * 1e-3
    a = growth.growth_accel_mm_s2(t, r0, r1, tau) * 1e-3
    df = rp_terms(
        t,
        r,
        v,
        a,
        r0_m=r0 * 1e-3,
        mu_pa=MU,
        eta_pa_s=1.0,
        surface_tension_n_m=0.0,
        density_kg_m3=RHO,
        **GAS,
    )
    np.testing.assert_allclose(df["inertia_pa"], RHO * growth.gvg_series(t, r0, r1, tau))


def test_pressure_balance_recovers_known_offset():
    """A measured pressure equal to the sum plus 0.3 kPa leaves a 0.3 kPa residual."""
    df = _terms(np.linspace(1e-3, 3e-3, 20), 0.05, -10.0)
    total_kpa = df[["inertia_pa", "viscous_pa", "surface_pa", "elastic_pa"]].sum(axis=1) / 1e3
    measured = total_kpa.to_numpy() + 0.3
    measured[3] = np.nan  # a missing sample is skipped
    table, summary = pressure_balance(df, measured)
    assert list(table.columns) == ["time_s", "pressure_kpa", "sum_kpa", "residual_kpa"]
    assert summary["n_points"] == 19
    assert summary["mean_residual_kpa"] == pytest.approx(0.3, rel=1e-12)
    assert summary["rms_residual_kpa"] == pytest.approx(0.3, rel=1e-12)


def test_bad_input():
    with pytest.raises(ValueError, match="radius_m"):
        _terms([1e-3, 0.0], 0.0, 0.0)
    with pytest.raises(ValueError, match="shape"):
        rp_terms(
            np.zeros(3),
            np.ones(2),
            np.ones(3),
            np.ones(3),
            r0_m=1.0,
            mu_pa=1.0,
            eta_pa_s=0.0,
            surface_tension_n_m=0.0,
            density_kg_m3=1.0,
            **GAS,
        )
    with pytest.raises(ValueError, match="density"):
        _terms(1e-3, 0.0, 0.0, density_kg_m3=0.0)
    with pytest.raises(ValueError, match="lacks"):
        pressure_balance(pd.DataFrame({"time_s": [0.0]}), [1.0])
