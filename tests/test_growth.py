"""Recovery tests for cavrheo.growth on synthetic series with known truth.

Ground truth: the paper's Table 4 growth constants (E and VE gels, all six rates) sampled at
240 fps over max(4 tau, 100 ms), Gaussian noise of 0.3 % of R plus a few outlier frames; AR
series drawn with the synthetic conventions documented in the module.
"""

import numpy as np
import pytest

from cavrheo import growth, reference

FPS = 240.0
FRAME_MS = 1e3 / FPS
# Table 4 (r0_mm, r1_mm, tau_ms) per rate 500, 1000, 2000, 4000, 6000, 8000 ul/min.
TABLE4_E = [reference.TABLE4_GROWTH["E"][rate] for rate in reference.RATES_UL_MIN]
TABLE4_VE = [reference.TABLE4_GROWTH["VE"][rate] for rate in reference.RATES_UL_MIN]
# Table 3 "GVG_min time" (E gels), whole frames.
TABLE3_GVG_MS = [reference.TABLE3_GVG_MIN_E_MS[rate] for rate in reference.RATES_UL_MIN]
# docs/physics.md section 11: t* = tau ln(5 R1/(R0+R1)) from Table 4.
PHYSICS_TSTAR_MS = [reference.GVG_MIN_TIME_E_MS[rate] for rate in reference.RATES_UL_MIN]


def _growth_series(r0, r1, tau, seed, *, noise_rel=0.003, n_outliers=3, nu=1.0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, max(4.0 * tau, 100.0) * 1e-3, 1.0 / FPS)
    r = growth.growth_law_mm(t, r0, r1, tau, nu=nu)
    y = r + rng.normal(0.0, noise_rel * r)
    idx = rng.choice(np.arange(3, t.size), n_outliers, replace=False)
    y[idx] += rng.choice([-1.0, 1.0], n_outliers) * 0.1 * r1
    return t, y


def test_derivatives_match_finite_differences():
    """Velocity and acceleration are the derivatives of the law (central differences)."""
    t = np.linspace(0.002, 0.1, 50)
    h = 1e-6
    for nu in (1.0, 1.7):
        args = (0.9, 2.0, 25.0)
        fd_v = (
            growth.growth_law_mm(t + h, *args, nu=nu) - growth.growth_law_mm(t - h, *args, nu=nu)
        ) / (2 * h)
        fd_a = (
            growth.growth_velocity_mm_s(t + h, *args, nu=nu)
            - growth.growth_velocity_mm_s(t - h, *args, nu=nu)
        ) / (2 * h)
        # central differences with h = 1 us are accurate to ~1e-7 relative here
        np.testing.assert_allclose(growth.growth_velocity_mm_s(t, *args, nu=nu), fd_v, rtol=1e-6)
        np.testing.assert_allclose(growth.growth_accel_mm_s2(t, *args, nu=nu), fd_a, rtol=1e-5)


@pytest.mark.parametrize("i", range(6))
def test_gvg_min_reproduces_table3(i):
    """Table 4's E constants give Table 3's GVG_min times within one frame (docs/physics.md section 11)."""
    t_star = growth.gvg_min_ms(*TABLE4_E[i])
    assert abs(t_star - PHYSICS_TSTAR_MS[i]) < 0.05  # docs/physics.md rounds to 0.1 ms
    assert abs(t_star - TABLE3_GVG_MS[i]) < FRAME_MS


def test_gvg_min_closed_form_is_the_minimum_of_the_series():
    r0, r1, tau = TABLE4_E[0]
    t = np.linspace(0.0, 0.2, 200001)
    t_num = t[np.argmin(growth.gvg_series(t, r0, r1, tau))] * 1e3
    assert abs(growth.gvg_min_ms(r0, r1, tau) - t_num) < 2e-3  # grid step is 1e-3 ms
    # Richards branch (numeric) with nu = 1 must agree with the closed form
    assert abs(growth.gvg_min_ms(r0, r1, tau, nu=1.0 + 1e-9) - t_num) < 1e-3
    assert np.isnan(growth.gvg_min_ms(2.0, 0.4, 20.0))  # 5 R1 <= R0 + R1


def test_gvg_series_closed_form_value():
    """GVG = (R1/tau^2) u (2.5 R1 u - (R0 + R1)), in m^2/s^2, from docs/physics.md section 5."""
    r0, r1, tau = 0.87, 1.93, 27.58
    t = np.array([0.0, 0.01, 0.05])
    u = np.exp(-t / (tau * 1e-3))
    expected = (r1 * 1e-3 / (tau * 1e-3) ** 2) * u * (2.5 * r1 * 1e-3 * u - (r0 + r1) * 1e-3)
    np.testing.assert_allclose(growth.gvg_series(t, r0, r1, tau), expected, rtol=1e-12)


@pytest.mark.parametrize("gel,i", [("E", i) for i in range(6)] + [("VE", i) for i in range(6)])
def test_fit_growth_recovers_table4(gel, i):
    """Issue accuracy goals: R0, R1 within 2 %, tau within 5 %, t_gvg_min within half a frame."""
    r0, r1, tau = (TABLE4_E if gel == "E" else TABLE4_VE)[i]
    t, y = _growth_series(r0, r1, tau, seed=100 + i + (50 if gel == "VE" else 0))
    fit = growth.fit_growth(t, y)
    assert fit.ok, fit.reason
    assert fit.law == "exponential"
    assert abs(fit.r0_mm / r0 - 1) < 0.02
    assert abs(fit.r1_mm / r1 - 1) < 0.02
    assert abs(fit.tau_ms / tau - 1) < 0.05
    # the three injected outliers are rejected (a low one in the last frame looks like the
    # start of the collapse and is trimmed as such)
    assert fit.n_outliers + fit.n_collapse_trimmed >= 3
    assert fit.r2 > 0.99
    t_fit = growth.gvg_min_ms(fit.r0_mm, fit.r1_mm, fit.tau_ms)
    t_true = growth.gvg_min_ms(r0, r1, tau)
    assert abs(t_fit - t_true) < 0.5 * FRAME_MS
    # the 95 % interval should usually hold the truth; 4 se allows for the rare miss
    for name, truth in (("r0_mm", r0), ("r1_mm", r1), ("tau_ms", tau)):
        value = getattr(fit, name)
        assert abs(value - truth) < 4 * fit.se[name]
        assert fit.ci95[name][0] < value < fit.ci95[name][1]


@pytest.mark.parametrize("n_shrink", [1, 2])
def test_fit_growth_trims_collapse_frames(n_shrink):
    """The demo's collapse: R shrinks linearly to 0 within n_shrink frames after the last
    growth frame, and those frames can still be detected; they end the growth window."""
    r0, r1, tau = TABLE4_E[1]
    t, y = _growth_series(r0, r1, tau, seed=21, n_outliers=0)
    k = np.arange(1, n_shrink + 1)
    t_all = np.append(t, t[-1] + k / FPS)
    y_all = np.append(y, y[-1] * (1 - (k - 0.5) / n_shrink))
    fit = growth.fit_growth(t_all, y_all)
    assert fit.ok, fit.reason
    assert fit.n_collapse_trimmed == n_shrink
    assert fit.t_end_s == pytest.approx(t[-1])
    assert abs(fit.tau_ms / tau - 1) < 0.05 and abs(fit.r1_mm / r1 - 1) < 0.02
    assert fit.residuals_mm.size == t_all.size


def test_fit_growth_interval_coverage():
    """95 % intervals of tau hold the truth in about 95 % of repeated noisy draws."""
    r0, r1, tau = TABLE4_E[0]
    hits = 0
    n_rep = 60
    for seed in range(n_rep):
        t, y = _growth_series(r0, r1, tau, seed=seed, n_outliers=0)
        lo, hi = growth.fit_growth(t, y).ci95["tau_ms"]
        hits += lo <= tau <= hi
    # binomial(60, 0.95): P(hits < 51) ~ 1 %
    assert hits >= 51


def test_fit_growth_selects_richards_only_when_needed():
    r0, r1, tau = 0.9, 2.0, 25.0
    t, y = _growth_series(r0, r1, tau, seed=7, nu=2.0)
    fit = growth.fit_growth(t, y)
    assert fit.ok, fit.reason
    assert fit.law == "richards"
    assert abs(fit.nu - 2.0) < 0.1  # se of nu is ~0.02 at this noise
    assert fit.aic["exponential"] - fit.aic["richards"] > 10
    assert abs(fit.r0_mm / r0 - 1) < 0.02 and abs(fit.r1_mm / r1 - 1) < 0.02
    no = growth.fit_growth(t, y, allow_richards=False)
    assert no.law == "exponential" and "richards" not in no.aic


def test_fit_growth_flags_too_few_points():
    t, y = _growth_series(*TABLE4_E[0], seed=1, n_outliers=0)
    fit = growth.fit_growth(t[:6], y[:6])
    assert not fit.ok and "too few" in fit.reason
    assert np.isnan(fit.tau_ms)


@pytest.mark.parametrize("first_frame", [0, 2, 3])
def test_fit_growth_flags_r0_on_its_zero_bound(first_frame):
    # A growth curve outside eq. 12's family (R0 + dR (t / (t + 14 frames))**0.9, the
    # shape of a red-team scene) whose first growth frames went unmeasured: the Richards
    # fit extrapolates R(onset) to ~1e-14 mm, on r0's zero bound. Flagged, not ok; with
    # every frame measured the same curve is fitted within 10 % of R0 (-6 %: not its law).
    frames = np.arange(first_frame, 40)
    r_mm = 0.064 + (0.73 - 0.064) * (frames / (frames + 14.0)) ** 0.9
    r_mm = r_mm + np.random.default_rng(0).normal(0.0, 0.0005, frames.size)
    fit = growth.fit_growth(frames / 240.0, r_mm)
    if first_frame == 0:
        assert fit.ok, fit.reason
        assert fit.r0_mm == pytest.approx(0.064, rel=0.1)
    else:
        assert fit.r0_mm < 1e-9
        assert not fit.ok
        assert fit.reason == "growth fit parameter(s) on a bound: r0_mm"


def test_fit_growth_flags_missing_plateau():
    """A window of 0.8 tau never shows the plateau: tau is not determined."""
    r0, r1, tau = TABLE4_VE[5]
    t = np.arange(0.0, 0.8 * tau * 1e-3, 1.0 / FPS)
    rng = np.random.default_rng(3)
    r = growth.growth_law_mm(t, r0, r1, tau)
    fit = growth.fit_growth(t, r + rng.normal(0.0, 0.003 * r))
    assert not fit.ok
    assert "plateau" in fit.reason or "tau" in fit.reason


def test_fit_growth_flags_linear_growth():
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 0.1, 1.0 / FPS)
    r = 1.0 + 20.0 * t
    fit = growth.fit_growth(t, r + rng.normal(0.0, 0.003 * r))
    assert not fit.ok


def test_fit_growth_flags_non_monotonic():
    """Growth followed by a shrink of 20 % of the rise (window runs past the collapse)."""
    r0, r1, tau = TABLE4_E[0]
    t = np.arange(0.0, 0.15, 1.0 / FPS)
    r = growth.growth_law_mm(t, r0, r1, tau) - np.where(t > 0.1, 8.0 * (t - 0.1), 0.0)
    rng = np.random.default_rng(5)
    fit = growth.fit_growth(t, r + rng.normal(0.0, 0.003 * r))
    assert not fit.ok and "non-monotonic" in fit.reason


def test_fit_growth_bad_input():
    with pytest.raises(ValueError, match="differ in length"):
        growth.fit_growth(np.arange(10.0), np.arange(9.0))
    with pytest.raises(ValueError, match="increasing"):
        growth.fit_growth(np.zeros(10), np.arange(10.0))


@pytest.mark.parametrize("gaps", ["random", "runs"])
def test_fit_growth_tolerates_gaps(gaps):
    """Uneven sampling (undetected frames: 15 % at random, or runs of 2-5) keeps the goals."""
    rng = np.random.default_rng(17)
    for i, (r0, r1, tau) in enumerate(TABLE4_E + TABLE4_VE):
        t, y = _growth_series(r0, r1, tau, seed=400 + i, n_outliers=2)
        keep = np.ones(t.size, bool)
        if gaps == "random":
            keep[1:-1] = rng.random(t.size - 2) > 0.15
        else:
            for _ in range(2):
                n = int(rng.integers(2, 6))
                start = int(rng.integers(1, t.size - n - 1))
                keep[start : start + n] = False
        fit = growth.fit_growth(t[keep], y[keep])
        assert fit.ok, fit.reason
        assert abs(fit.r0_mm / r0 - 1) < 0.02 and abs(fit.r1_mm / r1 - 1) < 0.02
        assert abs(fit.tau_ms / tau - 1) < 0.05


def test_fit_growth_skips_undetected_frames():
    t, y = _growth_series(*TABLE4_E[2], seed=9, n_outliers=0)
    y[[0, 10, 11]] = np.nan
    fit = growth.fit_growth(t, y)
    assert fit.ok and fit.residuals_mm.size == t.size - 3


# ----------------------------------------------------------------------------- GVG from data


def test_gvg_from_data_finds_minimum():
    """Savitzky-Golay GVG on noise-free Table 4 E data puts the minimum at t* (within a frame
    for the window-15 cubic, whose bias on this curve is below a millisecond)."""
    r0, r1, tau = TABLE4_E[0]
    t = np.arange(0.0, 0.12, 1.0 / FPS)
    res = growth.gvg_from_data(t, growth.growth_law_mm(t, r0, r1, tau))
    assert res.ok, res.reason
    assert abs(res.t_min_ms - growth.gvg_min_ms(r0, r1, tau)) < FRAME_MS


def test_gvg_from_data_rejects_gaps():
    t = np.arange(0.0, 0.1, 1.0 / FPS)
    t = np.delete(t, 10)
    res = growth.gvg_from_data(t, 1.0 + t)
    assert not res.ok and "evenly" in res.reason
