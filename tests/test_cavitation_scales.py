"""Deborah number and R_min (eq. 2): hand values, the equation solved to round-off, limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavrheo import cavitation_scales, reference

# ----------------------------------------------------------------------------- Deborah


def test_deborah_hand_value():
    # tau2 = 133.1 min (Table 2, E), R = 2 mm, Rdot = 70 mm/s: De = 7986 s * 35 /s
    tau2_s = reference.TAU2_MIN["E"] * 60
    assert cavitation_scales.deborah(tau2_s, 2.0, 70.0) == pytest.approx(tau2_s * 35.0)
    np.testing.assert_allclose(cavitation_scales.deborah(1.0, [1.0, 2.0], [1.0, 1.0]), [1.0, 0.5])
    with pytest.raises(ValueError):
        cavitation_scales.deborah(-1.0, 1.0, 1.0)


# ----------------------------------------------------------------------------- R_min


def _equation_residual(x, a, b, c):
    """Residual of A x ln x + C x + B relative to the largest term and to A x.

    A x is how much A x ln x changes per unit relative change of x; it sets the scale
    near x = 1, where x ln x cancels and a double x cannot make the terms agree to better
    than ~1e-16 A x."""
    terms = np.array([a * x * np.log(x), c * x, b])
    return abs(terms.sum()) / max(np.max(np.abs(terms)), abs(a * x))


@pytest.mark.parametrize(
    "mu_pa,dp_pa,r0_m",
    [(4190.0, 11390.0, 0.87e-3), (3940.0, 14850.0, 1.08e-3), (500.0, 0.0, 1e-4), (2e5, 5e4, 1e-3)],
)
def test_r_min_solves_equation(mu_pa, dp_pa, r0_m):
    rho, s, pg0 = 1000.0, 0.072, 101325.0
    x = cavitation_scales.r_min_ratio(
        mu_pa=mu_pa,
        density_kg_m3=rho,
        delta_p_pa=dp_pa,
        surface_tension_n_m=s,
        r0_m=r0_m,
        p_g0_pa=pg0,
    )
    a, b = pg0 / rho, -mu_pa / rho
    c = 2 * dp_pa / (3 * rho) + 2 * s / (rho * r0_m) + 2 * mu_pa / (3 * rho)
    assert _equation_residual(x, a, b, c) < 1e-10
    r_mm = cavitation_scales.r_min_mm(
        r0_mm=r0_m * 1e3,
        mu_pa=mu_pa,
        density_kg_m3=rho,
        delta_p_pa=dp_pa,
        surface_tension_n_m=s,
        p_g0_pa=pg0,
    )
    assert r_mm == pytest.approx(x * r0_m * 1e3, rel=1e-12)


def test_r_min_mu_to_zero_limit():
    """mu -> 0 gives exp(-C/A) (docs/physics.md section 10), not the printed exp(A/C)."""
    rho, dp, s, r0, pg0 = 1000.0, 11390.0, 0.072, 0.87e-3, 101325.0
    c_over_a = (2 * dp / (3 * rho) + 2 * s / (rho * r0)) / (pg0 / rho)
    kw = dict(density_kg_m3=rho, delta_p_pa=dp, surface_tension_n_m=s, r0_m=r0, p_g0_pa=pg0)
    assert cavitation_scales.r_min_ratio(mu_pa=0.0, **kw) == pytest.approx(
        np.exp(-c_over_a), rel=1e-14
    )
    # continuity: x(mu) - x(0) = O(mu log mu)
    assert cavitation_scales.r_min_ratio(mu_pa=1e-6, **kw) == pytest.approx(
        np.exp(-c_over_a), rel=1e-6
    )


def test_solve_x_log_x_branches_and_no_root():
    # -b/a < 0: two real roots when -(b/a) e^(c/a) >= -1/e; both must solve the equation
    a, b, c = 1.0, 0.2, 0.0  # x ln x = -0.2: x = exp(W(-0.2)), W0 = -0.2592, W-1 = -2.5426
    x0 = cavitation_scales.solve_x_log_x(a, b, c, branch=0)
    xm = cavitation_scales.solve_x_log_x(a, b, c, branch=-1)
    assert x0 == pytest.approx(np.exp(-0.2591711018190737), rel=1e-12)
    assert xm == pytest.approx(np.exp(-2.5426413577735265), rel=1e-12)
    assert _equation_residual(x0, a, b, c) < 1e-10
    assert _equation_residual(xm, a, b, c) < 1e-10
    assert np.isnan(cavitation_scales.solve_x_log_x(1.0, 0.5, 0.0))  # x ln x >= -1/e: no real root
    with pytest.raises(ValueError):
        cavitation_scales.solve_x_log_x(0.0, 1.0, 1.0)


def test_r_min_bad_input():
    with pytest.raises(ValueError, match="mu_pa"):
        cavitation_scales.r_min_ratio(
            mu_pa=-1.0, density_kg_m3=1000.0, delta_p_pa=1.0, surface_tension_n_m=0.0, r0_m=1e-3
        )


@settings(max_examples=200, deadline=None)
@given(
    a=st.floats(1e-2, 1e4),
    b=st.floats(-1e4, -1e-6),
    c=st.floats(-50.0, 1e4),
)
def test_solve_x_log_x_property(a, b, c):
    """With a > 0 > b (the physical signs of eq. 2) the root is real, unique and exact."""
    x = cavitation_scales.solve_x_log_x(a, b, c)
    if np.isfinite(x):
        assert _equation_residual(x, a, b, c) < 1e-10
    else:  # only when x overflows: x ~ exp(-c/a) with c/a < -700
        assert c / a < -700
