"""Mechanics hierarchy: closed forms, FE levels against them, model choice, failure reports."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from cavrheo.fe_cavity import (
    MaterialLaw,
    MaterialState,
    Target,
    _HistoryMarch,
    cylinder_axisym,
    newton_step,
    predictor_field,
    solve_history,
    wall_motion,
)
from cavrheo.materials import neo_hookean_nominal_stress, shear_modulus_pa
from cavrheo.mechanics import (
    Material,
    cavity_pressure_infinite_pa,
    cavity_pressure_thick_sphere_pa,
    closed_form_history,
    kelvin_voigt_wall_stress_pa,
    wall_stress_history,
)
from cavrheo.reference import TABLE1_C10_MEAN_E_KPA, TABLE2_PRONY, TABLE_S1_COMPRESSION
from cavrheo.units import kpa_to_pa, min_to_s

MU_PA = shear_modulus_pa(TABLE1_C10_MEAN_E_KPA)  # 2 x 2.095 kPa, Table 1 E-gel mean
# Table 2, E gel: Prony weights and times (s).
PRONY_G = TABLE2_PRONY["E"][:2]
PRONY_TAU_S = tuple(min_to_s(x) for x in TABLE2_PRONY["E"][2:])


def _growth(r0_m, r1_m, tau_s, fps, n):
    t = np.arange(n) / fps
    u = np.exp(-t / tau_s)
    return t, r0_m + r1_m * (1 - u), r1_m / tau_s * u


def test_thick_sphere_closed_form_is_the_integral_and_has_the_infinite_limit():
    """p = int_{l_b}^{l_a} 2 mu (l^-2 + l^-5) dl, l_b^3 = 1 + (l_a^3 - 1)(A/B)^3; B -> inf
    gives mu/2 (5 - 4/l - 1/l^4)."""
    for lam, ratio in [(1.5, 3.0), (4.0, 5.0), (6.0, 20.0)]:
        lam_b = (1 + (lam**3 - 1) / ratio**3) ** (1 / 3)
        integral, _ = quad(lambda x: 2 * MU_PA * (x**-2 + x**-5), lam_b, lam)
        got = cavity_pressure_thick_sphere_pa(lam, MU_PA, outer_ratio=ratio)
        assert got == pytest.approx(integral, rel=1e-10)  # quadrature accuracy
    lam = np.linspace(1.01, 8, 20)
    np.testing.assert_allclose(
        cavity_pressure_thick_sphere_pa(lam, MU_PA, outer_ratio=np.inf),
        cavity_pressure_infinite_pa(lam, MU_PA),
        rtol=1e-12,
    )
    # The elastic cavitation limit 5 mu / 2 as the stretch grows without bound.
    assert cavity_pressure_infinite_pa(1e4, MU_PA) == pytest.approx(2.5 * MU_PA, rel=1e-3)


def test_uniaxial_table_s1_and_kelvin_voigt():
    ref = TABLE_S1_COMPRESSION
    got = neo_hookean_nominal_stress(ref["stretch"], kpa_to_pa(ref["c10_kpa"]))
    assert got == pytest.approx(kpa_to_pa(ref["stress_kpa"]), abs=1.0)
    # Infinite body: exactly 4 eta Rdot / R.
    assert kelvin_voigt_wall_stress_pa(2e-3, 0.07, eta_pa_s=7.0, r0_m=1e-3) == pytest.approx(980.0)
    # Thick sphere: the dissipating shell is thinner, so the stress is lower.
    finite = kelvin_voigt_wall_stress_pa(2e-3, 0.07, eta_pa_s=7.0, r0_m=1e-3, outer_radius_m=5e-3)
    assert finite == pytest.approx(980.0 * (1 - 8 / (125 + 8 - 1)))


def test_closed_form_prony_hereditary_small_step():
    """A step to a small stretch held: the elastic wall stress relaxes as E(t)/E0."""
    mat = Material(mu_pa=MU_PA, prony_g=PRONY_G, prony_tau_s=PRONY_TAU_S)
    t = np.r_[0.0, 1e-6, np.geomspace(1, 14400, 30)]
    a = np.r_[1.0, 1.001, np.full(30, 1.001)] * 1e-3
    el, vi = closed_form_history(t, a, material=mat, outer_radius_m=None, velocity_m_s=0 * t)
    p0 = cavity_pressure_infinite_pa(1.001, MU_PA)
    (g1, g2), (tau1, tau2) = PRONY_G, PRONY_TAU_S
    g = 1 - g1 * (1 - np.exp(-t[2:] / tau1)) - g2 * (1 - np.exp(-t[2:] / tau2))
    # Midpoint of a 1e-6 s step: relaxation error 1e-9.
    np.testing.assert_allclose(el[2:], p0 * g, rtol=1e-6)
    assert np.all(vi == 0)


def test_wall_stress_split_1d_against_closed_form():
    mat = Material(mu_pa=MU_PA, eta_pa_s=7.0, prony_g=PRONY_G, prony_tau_s=PRONY_TAU_S)
    t, a, v = _growth(0.87e-3, 1.93e-3, 27.58e-3, 240.0, 30)
    fe = wall_stress_history(t, a, material=mat, level="fe_1d", velocity_m_s=v)
    cf = wall_stress_history(t, a, material=mat, level="closed_form", velocity_m_s=v)
    assert fe.ok and fe.model == "fe_1d" and cf.model == "closed_form"
    # Both are the 5 mm thick sphere; they differ by compressibility (bulk ratio 1e4)
    # and discretisation, ~1e-4 (verification table), so 0.3 % is generous.
    peak = np.max(cf.wall_stress_elastic_pa)
    assert np.max(np.abs(fe.wall_stress_elastic_pa - cf.wall_stress_elastic_pa)) < 3e-3 * peak
    np.testing.assert_allclose(fe.wall_stress_viscous_pa, cf.wall_stress_viscous_pa, rtol=3e-3)
    assert fe.max_stretch_reached == pytest.approx(a[-1] / a[0])


def test_auto_picks_closed_form_for_a_small_cavity_in_a_big_sample():
    mat = Material(mu_pa=MU_PA, eta_pa_s=5.0)
    t, a, v = _growth(0.2e-3, 0.2e-3, 30e-3, 120.0, 10)
    res = wall_stress_history(
        t,
        a,
        material=mat,
        outer_radius_m=None,
        sample_radius_m=5e-3,
        sample_half_height_m=5e-3,
        velocity_m_s=v,
        n_estimate_steps=4,
    )
    assert res.ok and res.model == "closed_form", res.reason
    assert res.error_estimate < 0.01 and "closed form within" in res.reason


def test_auto_goes_to_axisym_for_a_spheroid_filling_the_sample():
    mat = Material(mu_pa=MU_PA, eta_pa_s=7.0)
    t, a, v = _growth(1.0e-3, 2.0e-3, 30e-3, 60.0, 5)
    # First seen already elongated: the stress-free cavity takes that shape, so a
    # first step with little volume change must not force it round.
    t = np.r_[0.0, 1e-5, t[1:]]
    a = np.r_[a[0], a[0] + v[0] * 1e-5, a[1:]]
    v = np.r_[v[0], v[0], v[1:]]
    ar = np.linspace(1.1, 1.4, t.size)
    res = wall_stress_history(
        t, a, ar, material=mat, velocity_m_s=v, mesh_axisym=(8, 6), mesh_axisym_coarse=(6, 4)
    )
    assert res.ok and res.model == "fe_axisym", res.reason
    assert res.estimates["fe_1d_vs_fe_axisym"] > 0.01  # why the top level was needed
    assert np.all(np.isfinite(res.wall_stress_elastic_pa))


def test_extreme_stretch_is_reported_not_hidden():
    """Stretch 250 (20 um to 5 mm) in five frames on a coarse mesh: Newton gives up
    (measured: the last converged stretch is ~37); the result must say so instead of
    returning numbers. (Stretch 15, the case of this test before the tenth session's
    tangent predictor, now runs through.)"""
    mat = Material(mu_pa=MU_PA)
    t = np.linspace(0, 1, 6)
    a = np.geomspace(2e-5, 5e-3, 6)
    res = wall_stress_history(t, a, material=mat, level="fe_axisym", mesh_axisym=(6, 4))
    assert not res.ok and "stretch" in res.reason
    assert 10.0 < res.max_stretch_reached < 250
    assert f"{res.max_stretch_reached:.4g}" in res.reason
    assert np.isfinite(res.wall_stress_elastic_pa[1]) and np.isnan(res.wall_stress_elastic_pa[-1])


def test_history_from_zero_radius_fails_with_a_reason():
    """A degenerate growth fit (R0 ~1e-13 m, seen on a defocused red-team movie) once
    asked for 1e13 sub-steps and died of a MemoryError: it must fail with a reason."""
    t = np.linspace(0, 0.05, 6)
    a = np.array([1e-13, 2e-4, 4e-4, 6e-4, 8e-4, 1e-3])
    res = wall_stress_history(t, a, material=Material(mu_pa=MU_PA), level="fe_1d")
    assert not res.ok and "sub-steps" in res.reason, res.reason
    assert np.isnan(res.wall_stress_elastic_pa[-1])


def test_spheroid_wall_stress_is_work_conjugate_to_volume():
    """Elastic and quasi-static: the wall stress equals dW/dV, W the stored energy.

    Checked by the generalised force of two nearby prescribed states against the
    energy difference (central difference, error ~ (da)^2).
    """
    r0 = 1e-3
    law = MaterialLaw(MU_PA, 1e4 * MU_PA, 0.0, (0.0, 0.0), (1.0, 1.0))
    disc = cylinder_axisym(r0, 8e-3, 5e-3, n_radial=8, n_theta=6, wall="bonded")
    ar = 1.3

    def solve(a_m):
        state = MaterialState.undeformed(disc.n_qp_total, 0.0, r0)
        x = np.zeros(disc.n_u + disc.n_p)
        ar_old = 1.0
        for k, aa in enumerate(np.linspace(r0, a_m, 7)[1:], start=1):
            ar_k = 1 + (ar - 1) * k / 6
            x[: disc.n_u] += predictor_field(disc, aa, ar_k) - predictor_field(
                disc, state.a_hist[-1], ar_old
            )
            u_wall, direction = wall_motion(disc, aa, ar_k)
            x[disc.wall_dofs] = u_wall
            ar_old = ar_k
            x, out, pieces, r, _ = newton_step(disc, law, x, state, Target(float(k), aa, 0.0, 1.0))
            assert out.converged
            state = MaterialState(pieces[1], pieces[2], [pieces[0]], [aa], float(k))
        comps, p = disc.fields(x)
        F = disc.full_f(comps)
        J = pieces[4].ravel()
        i1 = np.einsum("ij...,ij...->...", F, F)
        w = (
            MU_PA / 2 * (J ** (-2 / 3) * i1 - 3)
            + p.ravel() * (J - 1)
            - p.ravel() ** 2 / (2 * law.kappa_pa)
        )
        energy = float(np.sum(w.reshape(disc.dV.shape) * disc.dV))
        return energy, float(r[disc.wall_dofs] @ direction) / a_m**2

    a, da = 2.0e-3, 1e-6
    e_plus, _ = solve(a + da)
    e_minus, _ = solve(a - da)
    _, wall = solve(a)
    dvolume = ((a + da) ** 3 - (a - da) ** 3) / 3  # per radian, half space
    assert wall == pytest.approx((e_plus - e_minus) / dvolume, rel=1e-4)


def test_bad_input():
    mat = Material(mu_pa=MU_PA)
    with pytest.raises(ValueError, match="strictly increasing"):
        wall_stress_history([0, 0, 1], [1e-3, 2e-3, 3e-3], material=mat)
    with pytest.raises(ValueError, match="level"):
        wall_stress_history([0, 1, 2], [1e-3, 2e-3, 3e-3], material=mat, level="abaqus")
    with pytest.raises(ValueError, match="aspect_ratio"):
        wall_stress_history([0, 1, 2], [1e-3, 2e-3, 3e-3], 0.5, material=mat)
    gaps = wall_stress_history(
        [0, 1, 2], [1e-3, 2e-3, 3e-3], [np.nan, 1.1, 1.2], material=mat, level="closed_form"
    )
    assert gaps.ok and "missing at 1 steps" in gaps.reason
    with pytest.raises(ValueError, match="prony_g"):
        Material(mu_pa=MU_PA, prony_g=(0.6, 0.5))


def test_shape_change_at_constant_volume_is_not_volume_viscosity():
    """AR turning 1 -> 1.25 while the radius has nearly stopped: the viscous wall stress
    (virtual power in the volume mode) stays that of the sphere. Dividing the whole
    dissipation by the small volume rate would multiply it instead."""
    mat = Material(mu_pa=MU_PA, eta_pa_s=7.0)
    t, a, v = _growth(1e-3, 1e-3, 20e-3, 120.0, 12)
    ar = np.where(t > 0.05, 1 + 0.3 * (t - 0.05) / 0.05, 1.0)
    kw = dict(material=mat, velocity_m_s=v, level="fe_axisym", mesh_axisym=(8, 6))
    turning = wall_stress_history(t, a, ar, **kw)
    sphere = wall_stress_history(t, a, **kw)
    peak = sphere.wall_stress_viscous_pa[0]
    # Measured: 4 Pa at most against a 1.4 kPa peak; 1 % leaves room.
    diff = np.abs(turning.wall_stress_viscous_pa - sphere.wall_stress_viscous_pa)
    assert np.max(diff) < 0.01 * peak
    # The shape change does stiffen the elastic share (a spheroid stores more energy).
    assert turning.wall_stress_elastic_pa[-1] > sphere.wall_stress_elastic_pa[-1]


def _march(disc, law, t, a, ar, v):
    """The converged end state of a history (fe_cavity's march, for the energy)."""
    march = _HistoryMarch(disc, law, t, a, ar, v)
    for n in range(1, t.size):
        assert not march.output_step(n, max_da_frac=0.1, max_cutbacks=6)
    return march


def _stored_energy(disc, law, x) -> float:
    comps, p = disc.fields(x)
    F = disc.full_f(comps)
    J = np.linalg.det(np.moveaxis(F, (0, 1), (-2, -1)))
    i1 = np.einsum("ij...,ij...->...", F, F)
    w = (
        law.mu_pa / 2 * (J ** (-2 / 3) * i1 - 3)
        + p.ravel() * (J - 1)
        - p.ravel() ** 2 / (2 * law.kappa_pa)
    )
    return float(np.sum(w.reshape(disc.dV.shape) * disc.dV))


def test_sliding_wall_on_a_sphere_changes_nothing():
    """A sphere in a large body: no tangential traction by symmetry, so the sliding wall
    gives the bonded wall's pressure (measured 1e-5 of the peak, the cylinder's corner
    breaking the symmetry slightly) and the exact mu/2 (5 - 4/l - 1/l^4) to the mesh
    error (3.3e-3 on 8 x 6, docs/notes/mechanics.md)."""
    mat = Material(mu_pa=MU_PA)
    t = np.linspace(0.0, 1.0, 5)
    a = 1e-3 * np.linspace(1.0, 3.0, 5)
    kw = dict(
        material=mat,
        level="fe_axisym",
        mesh_axisym=(8, 6),
        outer_radius_m=0.1,
        sample_radius_m=0.06,
        sample_half_height_m=0.06,
        velocity_m_s=np.full_like(a, 2e-3),
    )
    sliding = wall_stress_history(t, a, **kw)
    bonded = wall_stress_history(t, a, wall_axisym="bonded", **kw)
    assert sliding.ok and bonded.ok
    exact = cavity_pressure_infinite_pa(a / a[0], MU_PA)
    peak = exact[-1]
    assert np.max(np.abs(sliding.wall_stress_elastic_pa - bonded.wall_stress_elastic_pa)) < (
        1e-4 * peak
    )
    assert np.max(np.abs(sliding.wall_stress_elastic_pa - exact)) < 5e-3 * peak
    assert sliding.wall_tangential_ratio < 1e-9


def test_sliding_wall_is_traction_free_minimises_energy_and_is_work_conjugate():
    """Elastic spheroid (AR 1.5 throughout) blown to stretch 1.6: the sliding wall carries
    no tangential force, stores less energy than the bonded wall (it minimises over more
    freedom; measured 3 % less), and its wall stress is dW/dV (central difference)."""
    law = MaterialLaw(MU_PA, 1e4 * MU_PA, 0.0, (0.0, 0.0), (1.0, 1.0))
    r0, n = 1e-3, 7
    t = np.arange(n, dtype=float)

    def solve(a_end, wall):
        disc = cylinder_axisym(r0, 8e-3, 5e-3, n_radial=8, n_theta=6, reference_ar=1.5, wall=wall)
        a = np.linspace(r0, a_end, n)
        march = _march(disc, law, t, a, np.full(n, 1.5), np.zeros(n))
        return disc, march

    a, da = 1.6e-3, 1e-6
    disc_s, sliding = solve(a, "sliding")
    disc_b, bonded = solve(a, "bonded")
    e_sliding = _stored_energy(disc_s, law, sliding.x)
    e_bonded = _stored_energy(disc_b, law, bonded.x)
    assert e_sliding < 0.99 * e_bonded
    disc_p, plus = solve(a + da, "sliding")
    disc_m, minus = solve(a - da, "sliding")
    e_plus = _stored_energy(disc_p, law, plus.x)
    e_minus = _stored_energy(disc_m, law, minus.x)
    dvolume = ((a + da) ** 3 - (a - da) ** 3) / 3  # per radian, half space
    assert sliding.elastic[-1] == pytest.approx((e_plus - e_minus) / dvolume, rel=1e-5)
    assert sliding.elastic[-1] < bonded.elastic[-1]
    assert sliding.tangential < 1e-9 and bonded.tangential > 0.05


def test_falling_aspect_ratio_reaches_large_stretch():
    """AR 1.9 -> 1.15 while the cavity grows 12-fold (the paper's AR minimum seen from a
    small R0): before the tenth session fe_axisym inverted a pole element at stretch
    7.0 on this history (mesh 8 x 6, every other frame). Now it reaches the end with
    J > 0 everywhere and no tangential force on the wall."""
    tau, r1 = 28e-3, 0.9e-3
    t = np.arange(0.0, 5 * tau, 2 / 240.0)
    r0 = r1 / 12
    u = np.exp(-t / tau)
    a, v = r1 - (r1 - r0) * u, (r1 - r0) / tau * u
    ar = 1.9 + (1.15 - 1.9) * t / t[-1]
    mat = Material(mu_pa=MU_PA, eta_pa_s=7.0)
    disc = cylinder_axisym(a[0], 8e-3, 5e-3, n_radial=8, n_theta=6, reference_ar=ar[0])
    res = solve_history(disc, mat.law(), t, a, ar, v)
    assert res.ok, res.reason
    assert res.max_stretch_reached == pytest.approx(a[-1] / a[0])
    assert res.min_jacobian > 0.1
    assert res.wall_tangential_ratio < 1e-8
    total = res.wall_stress_elastic_pa + res.wall_stress_viscous_pa
    assert np.all(np.isfinite(total)) and np.all(total[1:] > 0)
