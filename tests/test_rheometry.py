"""Cavitation rheometry: criterion closed forms against independent ones and the 1D FE,
the paper's numbers, balance-fit recovery of known mu and eta, identification flags,
Table 5 robustness, and the balance demo."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import quad

from cavrheo import tables
from cavrheo.mechanics import (
    cavity_pressure_infinite_pa,
    cavity_pressure_thick_sphere_pa,
    kelvin_voigt_wall_stress_pa,
)
from cavrheo.rheometry import (
    BalanceSetup,
    Criterion,
    analyse_sample,
    balance_bound,
    balance_columns,
    balance_pressure_pa,
    cavitation_modulus,
    cavity_pressure_pa,
    check_options,
    criterion_factor,
    fit_balance,
    instability,
    joint_estimates,
    spherical_vs_axisym,
    stamp_jitter_s,
)

R_NEEDLE = 150e-6
GAMMA = 0.072


def _growth(r0, r1, tau, t):
    u = np.exp(-t / tau)
    return r0 + r1 * (1 - u), r1 / tau * u, -r1 / tau**2 * u


@pytest.mark.parametrize("beta", [5.0, 46.7, 1e3, math.inf])
def test_neo_hookean_pressure_matches_mechanics_closed_form(beta):
    lam = np.geomspace(1.01, 40.0, 30)
    ours = cavity_pressure_pa(lam, 4190.0, outer_ratio=beta)
    theirs = (
        cavity_pressure_infinite_pa(lam, 4190.0)
        if math.isinf(beta)
        else cavity_pressure_thick_sphere_pa(lam, 4190.0, outer_ratio=beta)
    )
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)


@pytest.mark.parametrize("beta", [8.0, math.inf])
def test_quadratic_law_matches_quadrature_of_the_strain_energy(beta):
    """p = int W'(x) / (x^3 - 1) dx with W = mu/2 [(I1-3) + alpha/2 (I1-3)^2],
    I1 = 2 x^2 + x^-4, W' by central differences: independent of the closed form."""
    mu, alpha = 1.0, 0.2

    def w(x):
        i1 = 2 * x**2 + x**-4
        return mu / 2 * ((i1 - 3) + alpha / 2 * (i1 - 3) ** 2)

    def integrand(x):
        h = 1e-6 * x
        return (w(x + h) - w(x - h)) / (2 * h) / (x**3 - 1)

    for lam in (1.5, 3.0, 7.0):
        lam_b = np.cbrt(1 + (lam**3 - 1) / beta**3)
        expected, _ = quad(integrand, lam_b, lam, limit=200, points=[1.0 + 1e-9])
        got = float(cavity_pressure_pa(lam, mu, outer_ratio=beta, model="quadratic", alpha=alpha))
        assert got == pytest.approx(expected, rel=1e-6)


def test_paper_numbers_infinite_body():
    """Issue 11: Pc = 5E/6 + 2 gamma/r: E gels 11.39 kPa -> ~12.5 (compression 12.58),
    VE gels 14.85 kPa -> ~16.7 (compression 13.09)."""
    crit = Criterion(needle_radius_m=R_NEEDLE, outer_radius_m=None, surface_tension_n_m=GAMMA)
    e = cavitation_modulus(11.39, crit, pc_se_kpa=0.1)
    ve = cavitation_modulus(14.85, crit)
    assert e.e_nic_kpa == pytest.approx(1.2 * (11.39 - 0.96), abs=1e-9)
    assert abs(e.e_nic_kpa - 12.5) < 0.05 and abs(e.e_nic_kpa - 12.58) < 0.1
    assert abs(ve.e_nic_kpa - 16.7) < 0.05
    assert e.e_nic_se_kpa == pytest.approx(0.12)
    assert e.factor == 2.5


def test_finite_size_criterion_limits_and_correction():
    lam_inf, c_inf = instability(math.inf)
    assert math.isinf(lam_inf) and c_inf == 2.5
    cs = [instability(b)[1] for b in (5.0, 10.0, 50.0, 1e3, 1e5)]
    assert np.all(np.diff(cs) > 0) and cs[-1] < 2.5 and cs[-1] > 2.49
    # The peak is a stationary point of the closed form.
    lam_star, c = instability(10.0)
    for k in (0.98, 1.02):
        assert cavity_pressure_pa(lam_star * k, 1.0, outer_ratio=10.0) < c
    # The project's sample (B = 7 mm, r = 150 um): E_nic 7.6 % above the infinite body.
    res = cavitation_modulus(11.39, Criterion(R_NEEDLE, 7e-3, GAMMA))
    assert res.e_nic_kpa / res.e_nic_infinite_kpa == pytest.approx(2.5 / res.factor)
    assert 1.07 < res.e_nic_kpa / res.e_nic_infinite_kpa < 1.08


def test_finite_size_criterion_against_fe_1d():
    """The closed-form instability pressure at B/A = 10 is the peak of the 1D FE
    pressure-stretch curve (coarse 12-element mesh)."""
    from cavrheo.rheometry import _fe_pressure, _peak

    lam_star, c = instability(10.0)
    lam = np.geomspace(1.0, 3.0 * lam_star, 30)
    p, _ = _fe_pressure(lam, 10.0, n_elements=12)
    assert _peak(np.log(lam), p) == pytest.approx(c, rel=2e-3)


def test_stiffening_needs_a_measured_stretch_and_stiffens():
    with pytest.raises(ValueError, match="measured"):
        criterion_factor(outer_ratio=46.7, model="quadratic", alpha=0.05)
    with pytest.raises(ValueError, match="critical_stretch"):
        check_options({"elastic_model": "quadratic"})
    with pytest.raises(ValueError, match="unknown key"):
        check_options({"elastic_modle": "quadratic"})
    c_nh, _ = criterion_factor(outer_ratio=46.7, critical_stretch=10.0)
    c_q, lam = criterion_factor(
        outer_ratio=46.7, model="quadratic", alpha=0.05, critical_stretch=10.0
    )
    assert c_q > c_nh and lam == pytest.approx(10.0)
    # Neo-Hookean past its instability: the instability pressure.
    lam_star, c = instability(10.0)
    assert criterion_factor(outer_ratio=10.0, critical_stretch=3 * lam_star)[0] == c


def test_bad_pressure_gives_a_reason_not_a_crash():
    crit = Criterion(R_NEEDLE, 7e-3, GAMMA)
    assert not cavitation_modulus(math.nan, crit).ok
    low = cavitation_modulus(0.5, crit)
    assert not low.ok and "surface term" in low.reason


def test_balance_columns_match_rayleigh_plesset_and_kelvin_voigt():
    t = np.linspace(0, 0.1, 50)
    r, v, a = _growth(0.87e-3, 1.93e-3, 0.0276, t)
    setup = BalanceSetup(reference_radius_m=0.87e-3, outer_radius_m=7e-3)
    g, h, known = balance_columns(r, v, a, setup)
    np.testing.assert_allclose(
        g, cavity_pressure_thick_sphere_pa(r / 0.87e-3, 1.0, outer_ratio=7 / 0.87), rtol=1e-12
    )
    kv = kelvin_voigt_wall_stress_pa(r, v, eta_pa_s=1.0, r0_m=0.87e-3, outer_radius_m=7e-3)
    np.testing.assert_allclose(h, kv, rtol=1e-12)
    np.testing.assert_allclose(known, 2 * 0.072 / r + 1000 * (r * a + 1.5 * v**2), rtol=1e-12)


@pytest.mark.parametrize("reference", ["growth_r0", "needle"])
def test_balance_fit_recovers_mu_and_eta_with_honest_intervals(reference):
    """Closed-form balance histories with 0.1 kPa noise at 500 Hz: mu within 3 %, eta
    within 10 %, and the 95 % interval of eta covers the truth in most of 40 draws."""
    t = np.arange(0.0, 0.11, 1 / 500)
    r, v, a = _growth(0.87e-3, 1.93e-3, 0.0276, t)
    ref = 0.87e-3 if reference == "growth_r0" else R_NEEDLE
    setup = BalanceSetup(reference_radius_m=ref, outer_radius_m=7e-3)
    mu, eta = 4190.0, 6.0
    exact = balance_pressure_pa(r, v, a, mu_pa=mu, eta_pa_s=eta, setup=setup) / 1e3
    rng = np.random.default_rng(3)
    covered = 0
    for _ in range(40):
        fit = fit_balance(
            t, exact + rng.normal(0, 0.1, t.size), r, v, a, setup=setup, mu_fixed_pa=mu,
            sigma_kpa=0.1,
        )  # fmt: skip
        assert fit.ok and fit.identified, fit.identify_reason
        assert abs(fit.mu_joint_kpa / 4.19 - 1) < 0.03
        assert abs(fit.eta_joint_pa_s / eta - 1) < 0.10
        assert abs(fit.eta_pa_s / eta - 1) < 0.10
        assert fit.closure_rms_kpa == pytest.approx(0.1, rel=0.35)
        covered += fit.eta_ci95[0] <= eta <= fit.eta_ci95[1]
        assert fit.condition_number < 10
    assert covered >= 34


def test_joint_fit_is_flagged_where_the_data_cannot_identify_eta():
    """Late in the window Rdot ~ 0: eta is not identified, the sample is flagged."""
    t = np.arange(0.15, 0.25, 1 / 500)
    r, v, a = _growth(0.87e-3, 1.93e-3, 0.0276, t)
    setup = BalanceSetup(reference_radius_m=0.87e-3, outer_radius_m=7e-3)
    p = balance_pressure_pa(r, v, a, mu_pa=4190.0, eta_pa_s=6.0, setup=setup) / 1e3
    fit = fit_balance(
        t, p + np.random.default_rng(0).normal(0, 0.1, t.size), r, v, a, setup=setup,
        mu_fixed_pa=4190.0, sigma_kpa=0.1,
    )  # fmt: skip
    assert fit.ok and not fit.identified
    assert "eta 95 % half-width" in fit.identify_reason
    assert math.isnan(fit.summary()["mu_fit_kpa"])
    short = fit_balance(t[:3], p[:3], r[:3], v[:3], a[:3], setup=setup, mu_fixed_pa=4190.0)
    assert not short.ok and "pressure samples" in short.reason


def test_stamp_jitter_is_measured_from_the_log():
    rng = np.random.default_rng(1)
    true = np.arange(200) / 500.0
    stamps = (np.floor(true * 1e3 + rng.uniform(-1, 1, true.size)) + 0.5) / 1e3
    jit = stamp_jitter_s(stamps)
    assert 0.3e-3 < jit < 0.9e-3  # uniform +-1 ms and the floor: sd 0.65 ms
    # A logger in step with the millisecond: residuals are +-0.5 ms only (a MAD gave ~0).
    for hz in (100, 1000):
        true = np.arange(120) / hz
        stamps = (np.floor(true * 1e3 + rng.uniform(-1, 1, true.size)) + 0.5) / 1e3
        assert 0.4e-3 < stamp_jitter_s(stamps) < 0.8e-3, hz


def test_steady_times_recover_the_sample_times_through_a_dropped_line():
    """A steady logger's stamps (floor of the true ms plus U(-1, 1) ms) with one line lost:
    the index line, with the step found, gives the true times to 0.1-0.3 ms (the stamps:
    ~0.6 ms); unsteady stamps are refused and returned as they are."""
    from cavrheo.rheometry import steady_times_s

    rng = np.random.default_rng(4)
    for hz, lost in ((100, 40), (1000, 70)):
        true = np.delete(2.3456 + np.arange(120) / hz, lost)
        stamps = np.sort((np.floor(true * 1e3 + rng.uniform(-1, 1, true.size)) + 0.5) / 1e3)
        times, se, why = steady_times_s(stamps)
        assert not why and 0 < se < 0.2e-3, hz
        assert np.sqrt(np.mean((times - true) ** 2)) < 0.3e-3, hz
        assert np.sqrt(np.mean((stamps - true) ** 2)) > 0.4e-3
    erratic = np.sort(np.cumsum(rng.exponential(5e-3, 60)))  # no steady rate
    times, se, why = steady_times_s(erratic)
    assert math.isnan(se) and why and np.array_equal(times, erratic)


def test_spherical_vs_axisym_only_for_fe_axisym():
    from cavrheo.mechanics import Material, closed_form_history

    t = np.linspace(0, 0.1, 25)
    r, v, _ = _growth(0.9e-3, 1.9e-3, 0.03, t)
    mat = Material(mu_pa=4190.0, eta_pa_s=6.0)
    el, vi = closed_form_history(t, r, material=mat, outer_radius_m=7e-3, velocity_m_s=v)
    mech = pd.DataFrame(
        {
            "time_ms": t * 1e3,
            "radius_mm": r * 1e3,
            "model": "fe_axisym",
            "wall_stress_elastic_kpa": el / 1e3 * 1.05,  # the FE 5 % stiffer
            "wall_stress_viscous_kpa": vi / 1e3 * 1.05,
        }
    )
    ar = np.linspace(1.3, 1.05, t.size)
    table, summary = spherical_vs_axisym(
        mech, ar, material=mat, outer_radius_m=7e-3, velocity_m_s=v
    )
    assert summary["n_steps_ar_gt"] == int((ar > 1.2).sum())
    assert summary["sphere_vs_axisym_rel_ar_gt"] < summary["sphere_vs_axisym_rel_ar_le"] + 1e-12
    assert 0.03 < summary["sphere_vs_axisym_rel_ar_le"] < 0.05
    _, other = spherical_vs_axisym(
        mech.assign(model="fe_1d"), ar, material=mat, outer_radius_m=7e-3
    )
    assert math.isnan(other["sphere_vs_axisym_rel_ar_gt"])


def test_table5_survives_nan_failed_and_missing_columns():
    rows = []
    for gel, e in (("E", 12.5), ("VE", 16.0)):
        for i in range(3):
            rows.append(
                {
                    "sample": f"{gel}{i}",
                    "gel": gel,
                    "rate_ul_min": 500,
                    "status": "failed" if i == 2 else "ok",
                    "e_nic_kpa": e + 0.1 * i if i != 1 else math.nan,
                    "eta_fit_pa_s": 6.0 + i,
                    "closure_rms_kpa": 0.1,
                    "e_compression_kpa": 12.58,
                }
            )
    t5 = tables.table5(pd.DataFrame(rows))
    assert list(t5["gel"]) == ["E", "VE"]
    assert (t5["e_nic_kpa_n"] == 1).all() and t5["mu_fit_kpa_mean"].isna().all()
    assert (t5["eta_fit_pa_s_n"] == 2).all() and t5["eta_fit_pa_s_p"].notna().all()
    md = tables.to_markdown(t5, title="t5", quantities=tables.TABLE5_QUANTITIES)
    assert "–" in md  # the missing mu_fit cells
    empty = tables.table5(pd.DataFrame(columns=["sample", "gel", "rate_ul_min", "status"]))
    assert empty.empty


def test_balance_demo_truth_and_unchanged_ramp_draws():
    from cavrheo.synth.dataset import balance_pressure_kpa, sample_truth

    ramp = sample_truth("E_0500_b1", "E", 1, 500, seed=5)
    bal = sample_truth("E_0500_b1", "E", 1, 500, seed=5, pressure_model="balance")
    assert ramp.r0_mm == bal.r0_mm and ramp.tau_ms == bal.tau_ms and ramp.mu_kpa == bal.mu_kpa
    assert bal.pc_kpa == pytest.approx(
        float(balance_pressure_kpa(bal, bal.t_collapse_s - bal.t_onset_s))
    )
    # Both logs drop when the drawn bubble starts to shrink, half a frame after the
    # last growth frame (the ramp demo dropped half a frame early before issue 11).
    assert bal.t_collapse_s == ramp.t_collapse_s
    assert ramp.t_collapse_s - ramp.t_onset_s == pytest.approx(ramp.growth_window_s + 0.5 / 240)
    p = balance_pressure_kpa(bal, np.linspace(0, bal.growth_window_s, 50))
    assert p[-1] > p[0]  # the pressure rises through the window: Pc is the last peak


def test_module_recovers_mu_and_eta_on_generated_balance_experiments():
    """The balance demo's logs and frames through the pressure, clock and growth stage
    functions, then analyse_sample (joint fit), samples logged at 500-1000 Hz.

    With the clock estimated from the collapse (its uncertainty the prior of the fitted
    clock shift), mu is within 3 % and an accepted eta within 10 %; an eta whose 95 %
    interval is wider than 10 % is flagged. With the generator's clock (an override, taken
    as exact) eta is within 10 % (docs/notes/rheometry.md)."""
    from cavrheo.synth.rheometry import simulate_experiment

    for sample, gel, batch, rate in (
        ("VE_8000_b3", "VE", 3, 8000),
        ("E_2000_b3", "E", 3, 2000),
        ("E_0500_b1", "E", 1, 500),
    ):
        inputs, truth = simulate_experiment(sample, gel, batch, rate, seed=20261214)
        assert truth.sample_rate_hz >= 500
        for phase in (0.2887, 0.0):
            record, balance, _ = analyse_sample(
                **inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3,
                options={"collapse_instant": "midpoint", "movie_collapse_se_frames": phase},
            )  # fmt: skip
            mu, _ = joint_estimates(record)
            assert abs(mu / truth.mu_kpa - 1) < 0.03, sample
            assert len(balance) == record["balance_n_points"]
            assert record["balance_clock_se_ms"] > (1.2 if phase else 0.0)
            if record["joint_identified"]:
                assert abs(record["eta_joint_pa_s"] / truth.eta_pa_s - 1) < 0.10, sample
            else:
                assert "eta 95 % half-width" in record["rheometry_reason"], sample
        # The default: the reported eta is the sound joint fit's, honest about its interval.
        record, _, _ = analyse_sample(**inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3)
        assert record["eta_fit_source"] == "joint", sample
        # the same fit's mu is reported beside its eta, identified to a few per cent
        assert record["mu_fit_kpa"] == joint_estimates(record)[0], sample
        assert abs(record["mu_fit_kpa"] / truth.mu_kpa - 1) < 0.03, sample
        assert record["mu_identified"] and record["mu_fit_se_kpa"] > 0, sample
        err = record["eta_fit_pa_s"] - truth.eta_pa_s
        assert abs(err) < 3 * record["eta_fit_se_pa_s"], sample
        if record["eta_identified"]:
            assert abs(err / truth.eta_pa_s) < 0.10, sample
        # the fixed-mu eta carries the gel mu's 5 % spread: wide, and still covering
        fixed = record["eta_fixed_mu_pa_s"] - truth.eta_pa_s
        assert record["eta_fixed_mu_se_pa_s"] > record["eta_fit_se_pa_s"], sample
        assert abs(fixed) < 3 * record["eta_fixed_mu_se_pa_s"], sample
        # a negative fixed-mu eta is unphysical: flagged even when the joint eta is reported
        negative = record["eta_fixed_mu_pa_s"] < 0
        assert negative == ("eta with mu fixed is negative" in record["rheometry_reason"])
        inputs["align"] = {"offset_s": truth.clock_offset_s, "method": "override"}
        record, _, _ = analyse_sample(**inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3)
        assert record["balance_clock_prior_ms"] == 0.0
        if not record["joint_identified"]:  # accepted or not, eta is within 10 %
            assert "eta 95 % half-width" in record["rheometry_reason"], sample
        key = "" if record["joint_identified"] else "_unidentified"
        assert abs(record[f"eta_joint{key}_pa_s"] / truth.eta_pa_s - 1) < 0.10, sample
        assert abs(record[f"mu_{'fit' if not key else 'joint_unidentified'}_kpa"]
                   / truth.mu_kpa - 1) < 0.03, sample  # fmt: skip
        assert record["closure_rms_joint_kpa"] < 0.2


def test_a_balance_that_does_not_close_is_refused_and_the_clock_widens_eta():
    t = np.arange(0.0, 0.11, 1 / 500)
    r, v, a = _growth(0.87e-3, 1.93e-3, 0.0276, t)
    setup = BalanceSetup(reference_radius_m=0.87e-3, outer_radius_m=7e-3)
    exact = balance_pressure_pa(r, v, a, mu_pa=4190.0, eta_pa_s=6.0, setup=setup) / 1e3
    noisy = exact + np.random.default_rng(2).normal(0, 0.1, t.size)
    # A 0.4 kPa oscillation the balance has no term for: the closure gives it away.
    bad = noisy + 0.4 * np.sin(2 * np.pi * t / 0.03)
    fit = fit_balance(t, bad, r, v, a, setup=setup, mu_fixed_pa=4190.0, sigma_kpa=0.1)
    assert not fit.identified and "does not close" in fit.identify_reason
    assert fit.closure_ratio_joint > 2

    def radius_fn(tt):
        return _growth(0.87e-3, 1.93e-3, 0.0276, tt)

    plain = fit_balance(t, noisy, r, v, a, setup=setup, mu_fixed_pa=4190.0, sigma_kpa=0.1)
    clocked = fit_balance(
        t, noisy, r, v, a, setup=setup, mu_fixed_pa=4190.0, sigma_kpa=0.1,
        radius_fn=radius_fn, clock_se_s=1e-3,
    )  # fmt: skip
    # The clock shift is a nuisance with the alignment's se as prior: eta's interval
    # carries it (a shift of the pressure is, to first order, a change of eta).
    assert clocked.eta_joint_se_pa_s > 1.5 * plain.eta_joint_se_pa_s
    assert abs(clocked.eta_joint_pa_s - 6.0) < 3 * clocked.eta_joint_se_pa_s
    assert abs(clocked.shift_joint_ms) < 3.0 and clocked.clock_prior_ms == pytest.approx(1.0)


def _growth_fn(tt):
    return _growth(0.87e-3, 1.93e-3, 0.0276, tt)


def test_clock_offset_is_estimated_as_a_nuisance_and_mu_eta_recovered():
    """A closed-form balance history (mu 4.19 kPa, eta 6 Pa s, 1 kHz) whose pressure
    clock is 0.6 ms late: taken as exact it moves eta by +18 %; as a nuisance with a 1 ms
    prior the fit recovers the offset, mu within 3 % and eta within 10 %, noise-free
    exactly, with 0.05 kPa noise within 3 se; with 0.1 kPa the interval is too wide and
    the joint fit is refused rather than wrong."""
    setup = BalanceSetup(reference_radius_m=0.87e-3, outer_radius_m=7e-3)
    t_true = np.arange(0.0, 0.11, 1e-3)
    exact = balance_pressure_pa(*_growth_fn(t_true), mu_pa=4190.0, eta_pa_s=6.0, setup=setup)
    offset_s = 0.6e-3
    t = t_true - offset_s  # the aligned clock reads each sample 0.6 ms early
    keep = t >= 0
    t, exact = t[keep], exact[keep] / 1e3
    kw = dict(setup=setup, mu_fixed_pa=4190.0, radius_fn=_growth_fn)
    exact_clock = fit_balance(t, exact, *_growth_fn(t), **kw)
    assert exact_clock.eta_joint_pa_s / 6.0 - 1 > 0.15  # the clock error alone
    clean = fit_balance(t, exact, *_growth_fn(t), clock_se_s=1e-3, **kw)
    assert clean.shift_joint_ms == pytest.approx(0.6, abs=1e-4)
    assert clean.mu_joint_kpa == pytest.approx(4.19, rel=1e-5)
    assert clean.eta_joint_pa_s == pytest.approx(6.0, rel=1e-4)
    assert clean.eta_pa_s == pytest.approx(6.0, rel=1e-4)  # mu fixed, shift fitted
    rng = np.random.default_rng(3)
    noisy = fit_balance(
        t, exact + rng.normal(0, 0.05, t.size), *_growth_fn(t), clock_se_s=1e-3,
        sigma_kpa=0.05, **kw,
    )  # fmt: skip
    assert noisy.identified, noisy.identify_reason
    assert abs(noisy.mu_joint_kpa / 4.19 - 1) < 0.03
    assert abs(noisy.eta_joint_pa_s / 6.0 - 1) < 0.10
    assert abs(noisy.eta_joint_pa_s - 6.0) < 3 * noisy.eta_joint_se_pa_s
    assert abs(noisy.shift_joint_ms - 0.6) < 3 * noisy.shift_joint_se_ms
    loud = fit_balance(
        t, exact + rng.normal(0, 0.1, t.size), *_growth_fn(t), clock_se_s=1e-3,
        sigma_kpa=0.1, **kw,
    )  # fmt: skip
    assert not loud.identified and "eta 95 % half-width" in loud.identify_reason


def _held_fn(tt):
    """The growth law with the onset's state before t = 0 (as the rheometry reads it)."""
    return _growth_fn(np.maximum(tt, 0.0))


@pytest.mark.parametrize("shift_ms", [-1.0, -2.0])
def test_an_early_clock_is_recovered_from_a_start_at_zero(shift_ms):
    """A noise-free 1 kHz balance history read ``shift_ms`` early (the first samples
    precede the onset). A local search from a zero shift stopped at the kink a sample
    crossing the law's t = 0 puts in the objective (main: shift 0.00 ms, eta 27 % low at
    -1 ms; +0.40 ms, 68 % low at -2 ms); the profiled start (the shift on a grid, mu
    and eta linear) finds it."""
    setup = BalanceSetup(reference_radius_m=0.87e-3, outer_radius_m=7e-3)
    t = np.arange(0.0, 0.11, 1e-3)
    exact = balance_pressure_pa(
        *_held_fn(t + 1e-3 * shift_ms), mu_pa=4190.0, eta_pa_s=6.0, setup=setup
    )
    fit = fit_balance(
        t, exact / 1e3, *_held_fn(t), setup=setup, mu_fixed_pa=4190.0, sigma_kpa=0.115,
        radius_fn=_held_fn, clock_se_s=1.2e-3,
    )  # fmt: skip
    assert fit.shift_joint_ms == pytest.approx(shift_ms, abs=0.05 * abs(shift_ms))
    assert fit.eta_joint_pa_s == pytest.approx(6.0, rel=0.02)
    assert fit.mu_joint_kpa == pytest.approx(4.19, rel=0.002)
    assert fit.eta_pa_s == pytest.approx(6.0, rel=0.02)  # mu fixed, shift fitted


@pytest.mark.parametrize(("rate_hz", "clock_se_s"), [(200, 0.0), (1000, 1.2e-3)])
def test_balance_bound_is_the_fit_error_on_gaussian_noise(rate_hz, clock_se_s):
    """The Cramer-Rao bound of eta (``balance_bound``) on a closed-form history (mu
    4.19 kPa, eta 6 Pa s, the demo's 0.115 kPa noise): the joint fit's rms error over
    150 noise draws is within 25 % of it, with the clock exact (200 Hz: an efficient
    linear fit) and with the clock shift drawn from the fit's 1.2 ms prior (1 kHz; the
    prior's shrinkage may go a little below). On main the fit with the clock prior
    missed it by 3.4x (rms 25 % against 7.3 %: the local search stuck at zero shift)."""
    setup = BalanceSetup(reference_radius_m=0.87e-3, outer_radius_m=7e-3)
    law = (0.87, 1.93, 27.6, 1.0)
    t = np.arange(0.0, 0.11, 1.0 / rate_hz)
    bound = balance_bound(t, law, setup=setup, mu_pa=4190.0, eta_pa_s=6.0, sigma_kpa=0.115,
                          clock_se_s=clock_se_s)  # fmt: skip
    rng = np.random.default_rng(5)
    errors = []
    for _ in range(150):
        shift = rng.normal(0.0, clock_se_s) if clock_se_s else 0.0
        p = balance_pressure_pa(*_held_fn(t + shift), mu_pa=4190.0, eta_pa_s=6.0, setup=setup)
        fit = fit_balance(
            t, p / 1e3 + rng.normal(0.0, 0.115, t.size), *_held_fn(t), setup=setup,
            mu_fixed_pa=4190.0, sigma_kpa=0.115, radius_fn=_held_fn, clock_se_s=clock_se_s,
        )  # fmt: skip
        errors.append(fit.eta_joint_pa_s / 6.0 - 1.0)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert 0.75 < rms / bound.eta_rel < 1.25, (rms, bound.eta_rel)
    assert bound.n_points == t.size
    # A growth law known from the frames only widens the bound; known exactly, not at all.
    cov = np.diag([0.003, 0.01, 0.5]) ** 2
    wide = balance_bound(t, law, setup=setup, mu_pa=4190.0, eta_pa_s=6.0, sigma_kpa=0.115,
                         clock_se_s=clock_se_s, growth_cov=cov)  # fmt: skip
    exact = balance_bound(t, law, setup=setup, mu_pa=4190.0, eta_pa_s=6.0, sigma_kpa=0.115,
                          clock_se_s=clock_se_s, growth_cov=cov * 1e-12)  # fmt: skip
    assert wide.eta_se_pa_s > bound.eta_se_pa_s
    assert exact.eta_se_pa_s == pytest.approx(bound.eta_se_pa_s, rel=1e-3)


def test_eta_identified_by_the_information_limit_on_balance_experiments():
    """Two 1 kHz balance-demo experiments (seed 0) through the stage functions.

    VE_6000_b1: the fit's own 95 % interval (10.1 %) misses the +-10 % rule, the
    information limit at the estimate (9.2 %) passes it, and eta is 4 % off: identified
    by default (``identify_by: bound``; main: not), not with ``interval``. E_6000_b2: eta
    is 22 % high (the data prefer a 0.8 ms clock shift); the bound at the estimate (9.8 %)
    alone would pass, but the profile over the shift is wider (12 %): not identified."""
    from cavrheo.synth.rheometry import simulate_experiment

    inputs, truth = simulate_experiment("VE_6000_b1", "VE", 1, 6000, seed=0)
    record, _, _ = analyse_sample(**inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3)
    assert record["eta_identified"] and record["eta_fit_source"] == "joint"
    assert abs(record["eta_fit_pa_s"] / truth.eta_pa_s - 1) < 0.10
    assert record["eta_bound_ci_rel"] < 0.10 < record["joint_eta_ci_rel"]
    assert 0 < record["eta_bound_se_pa_s"] < record["eta_fit_se_pa_s"]
    interval, _, _ = analyse_sample(
        **inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3,
        options={"identify_by": "interval"},
    )  # fmt: skip
    assert not interval["eta_identified"]
    assert interval["eta_fit_pa_s"] == record["eta_fit_pa_s"]

    inputs, truth = simulate_experiment("E_6000_b2", "E", 2, 6000, seed=0)
    record, _, _ = analyse_sample(**inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3)
    assert record["eta_fit_pa_s"] / truth.eta_pa_s - 1 > 0.15
    assert not record["eta_identified"]
    assert record["eta_profile_se_pa_s"] > record["eta_bound_se_pa_s"]
    assert "at the information limit" in record["rheometry_reason"]


def test_a_failed_sample_gives_a_flagged_record_not_an_exception():
    from cavrheo.synth.rheometry import DEMO_GELS

    record, balance, sphericity = analyse_sample(
        pressure_table=pd.DataFrame(columns=["time_s", "pressure_kpa"]),
        pressure_meta={"pc_kpa": None},
        kinetics={"status": "failed"},
        align={"offset_s": None},
        frames=pd.DataFrame(columns=["frame", "time_s", "detected", "r_eff_mm", "ar"]),
        mechanics_table=pd.DataFrame(),
        gel=DEMO_GELS["E"],
        needle_radius_m=R_NEEDLE,
        outer_radius_m=7e-3,
    )
    assert record["rheometry_status"] == "flagged"
    assert "no critical pressure" in record["rheometry_reason"]
    assert "no growth-law fit" in record["rheometry_reason"]
    assert balance.empty and sphericity.empty


def test_growth_fit_covariance_enters_the_balance_standard_errors():
    """The growth law's covariance (from its Jacobian on the growth frames) matches the
    growth fit's own standard errors, and the delta method adds it to eta's se (and the
    fixed mu's spread to the fixed-mu eta's): wider intervals, same estimates."""
    from cavrheo.growth import fit_growth
    from cavrheo.rheometry import _growth_covariance
    from cavrheo.sidecar import growth_law
    from cavrheo.synth.rheometry import simulate_experiment
    from cavrheo.window import growth_frames

    inputs, truth = simulate_experiment("VE_8000_b3", "VE", 3, 8000, seed=20261214)
    kin, frames = inputs["kinetics"], inputs["frames"]
    law = growth_law(kin)
    cov = _growth_covariance((law.r0_mm, law.r1_mm, law.tau_ms, 1.0), kin, frames,
                             kin["growth_t0_movie_s"])  # fmt: skip
    grow = growth_frames(
        frames, onset_frame=kin["onset_frame"], last_frame=kin["last_growth_frame"]
    )
    fit = fit_growth(grow["time_s"] - kin["growth_t0_movie_s"], grow["r_eff_mm"])
    for i, name in enumerate(("r0_mm", "r1_mm", "tau_ms")):
        assert math.sqrt(cov[i, i]) == pytest.approx(fit.se[name], rel=0.05), name
    opts = {"mu_fixed_rel_sd": 0.0}
    plain, _, _ = analyse_sample(**inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3,
                                 options={**opts, "growth_uncertainty": False})  # fmt: skip
    full, _, _ = analyse_sample(**inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3,
                                options=opts)  # fmt: skip
    assert full["eta_fit_pa_s"] == plain["eta_fit_pa_s"]
    assert full["balance_growth_eta_se_pa_s"] > 0
    assert full["eta_fit_se_pa_s"] == pytest.approx(
        math.hypot(plain["eta_fit_se_pa_s"], full["balance_growth_eta_se_pa_s"])
    )
    spread, _, _ = analyse_sample(**inputs, needle_radius_m=R_NEEDLE, outer_radius_m=7e-3)
    assert spread["eta_fixed_mu_se_pa_s"] > 3 * full["eta_fixed_mu_se_pa_s"]


def test_profile_grid_skips_shifts_where_the_growth_law_has_no_value():
    """A clock shift that reads the growth law outside its domain gives non-finite
    regressors there: that shift has no cost, the others are solved (a demo sample's
    rheometry failed with "SVD did not converge" before)."""
    from types import SimpleNamespace

    from cavrheo.rheometry import _profile_grid, _profile_start

    n = 40
    g, h = np.linspace(1.0, 2.0, n), np.linspace(3.0, 1.0, n)
    p = 4000.0 * g + 6.0 * h

    def columns(delta_ms):
        gg, hh = g.copy(), h.copy()
        if delta_ms < -3.0:  # beyond the law's domain
            gg[:5] = np.nan
        return gg, hh, np.zeros(n)

    fit = SimpleNamespace(
        prior=1.0, shift_start=None, sw=np.ones(n), p=p, model=SimpleNamespace(columns=columns)
    )
    deltas, costs, coefs = _profile_grid(fit)
    assert np.all(np.isinf(costs[deltas < -3.0])) and np.all(np.isfinite(costs[deltas >= -3.0]))
    mu, eta, delta = _profile_start((deltas, costs, coefs))
    assert mu == pytest.approx(4000.0) and eta == pytest.approx(6.0) and delta == 0.0
