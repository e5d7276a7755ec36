"""Recovery tests for cavrheo.aspect_turn: the AR turn on the demo's conventions and on
curve families the demo does not make (log-time parabola, asymmetric and cubic minima,
drifts, gaps), with known truth.

Family truths: the time of a minimum is the argmin of the noiseless curve (found on a fine
grid); of a plateau, the time at which 95 % of the excess has decayed.
"""

import numpy as np
import pytest

from cavrheo import aspect_turn

FPS = 240.0
FRAME_MS = 1e3 / FPS
# Table 4 time constants (ms), E and VE gels, rates 500 ... 8000 ul/min: the window lengths.
TABLE4_E_TAU = [27.58, 23.69, 26.66, 30.94, 32.93, 15.20]
TABLE4_VE_TAU = [37.05, 67.83, 67.24, 56.20, 54.55, 79.93]

# ----------------------------------------------------------------------------- AR turn

# Table 3 E inflection times (ms) serve as the vertex times of the synthetic minimum.
E_TURN_MS = [29.2, 43.1, 23.6, 44.4, 27.8, 20.8]


def _ar_minimum(t, t_m, *, ar_min=1.15, a_pre=0.25, a_post=0.25):
    T = t[-1]
    return np.where(
        t <= t_m,
        ar_min + a_pre * (1 - t / t_m) ** 2,
        ar_min + a_post * ((t - t_m) / (T - t_m)) ** 2,
    )


@pytest.mark.parametrize("noise", [0.005, 0.01])
@pytest.mark.parametrize("i", range(6))
def test_ar_turn_minimum(i, noise):
    """E convention: vertex time within one frame (1.5 frames at noise 0.01), AR_min within
    2 noise sd. At noise 0.01 on these 24-32-frame windows the se is 0.5-1.9 frames and
    82 % of draws fall within 1 frame, with or without the power-law candidate (a
    throwaway run of 120 fresh draws of this set-up: p95 1.74 / 1.85 frames, rms 0.853 /
    0.858 before / after it; bench_turn.py's demo family at 0.01, 40 curves: p95 1.61 /
    1.62): one frame there was a property of these seeds, and draw 2 went from 0.72 to
    1.17 frames (se 1.87)."""
    rng = np.random.default_rng(200 + i)
    tau = TABLE4_E_TAU[i]
    t = np.arange(0.0, max(4 * tau, 100.0) * 1e-3, 1.0 / FPS)
    t_m = E_TURN_MS[i] * 1e-3
    drawn = rng.normal(0.0, noise, t.size)
    ar = _ar_minimum(t, t_m) + drawn
    ar[rng.choice(t.size, 2, replace=False)] += 0.08  # segmentation glitches
    turn = aspect_turn.ar_turn(t, ar)
    assert turn.ok, turn.reason
    assert turn.kind == "minimum"
    assert abs(turn.t_ms - E_TURN_MS[i]) < (1.0 if noise < 0.01 else 1.5) * FRAME_MS
    assert abs(turn.ar_at_turn - 1.15) < 2 * noise
    # the se carries the noise, the choice of polynomial and the window: finite, below
    # 2 frames here (3 at noise 0.01: draw 2 has 2.5 frames since the power law plus a
    # line joined the candidates, 1.9 before; its error is 1.4 frames), and covering the
    # error
    assert 0 < turn.t_se_ms < (2.0 if noise < 0.01 else 3.0) * FRAME_MS
    assert abs(turn.t_ms - E_TURN_MS[i]) <= 3 * turn.t_se_ms
    # ~24-30 residuals give the sd to ~15-25 %; a glitch of 8 sd that the spline half
    # absorbs can stay in (one of these 12 draws: 1.56x): allow -40 % / +65 % around the
    # sd of the noise actually drawn
    assert 0.6 < turn.noise_sd / np.std(drawn) < 1.65


@pytest.mark.parametrize("i", range(6))
def test_ar_turn_plateau(i):
    """VE convention: t = tau_AR ln 20 within one frame at noise 0.005."""
    rng = np.random.default_rng(300 + i)
    tau = TABLE4_VE_TAU[i]
    t = np.arange(0.0, max(4 * tau, 100.0) * 1e-3, 1.0 / FPS)
    tau_ar = 0.3 * tau * 1e-3
    ar = 1.03 + 0.3 * np.exp(-t / tau_ar) + rng.normal(0.0, 0.005, t.size)
    ar[rng.choice(t.size, 2, replace=False)] += 0.05
    turn = aspect_turn.ar_turn(t, ar)
    assert turn.ok, turn.reason
    assert turn.kind == "plateau"
    truth_ms = tau_ar * np.log(20.0) * 1e3
    assert abs(turn.t_ms - truth_ms) < FRAME_MS
    assert abs(turn.ar_at_turn - (1.03 + 0.3 / 20)) < 0.005


def test_ar_turn_plateau_noisier_within_its_standard_error():
    """At noise 0.01 the time of 95 % decay is ~3 tau_AR, so its sd can exceed a frame:
    the rule must still name the kind, and its reported se must cover the error."""
    errors = []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        t = np.arange(0.0, 0.2, 1.0 / FPS)
        ar = 1.02 + 0.25 * np.exp(-t / 0.015) + rng.normal(0.0, 0.01, t.size)
        turn = aspect_turn.ar_turn(t, ar)
        assert turn.kind == "plateau"
        errors.append((turn.t_ms - 15.0 * np.log(20.0)) / turn.t_se_ms)
    # standardized errors ~ N(0, 1): their rms within [0.5, 1.6] for 12 draws (chi2 99 %)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert 0.5 < rms < 1.6


@pytest.mark.parametrize("seed", range(4))
def test_ar_turn_plateau_with_a_segmenter_drift_is_no_minimum(seed):
    """A precise AR (noise 1e-4) whose plateau carries a systematic drift of +6e-4 over
    the window's second half (0.25 % of the fall, the size the demo's VE movies show):
    a plateau, not a minimum at the window's end (two demo samples of 36 were, with the
    slope test alone; it fails 3 of these 4 draws), and its time within a frame."""
    rng = np.random.default_rng(700 + seed)
    t = np.arange(0.0, 0.25, 1.0 / FPS)
    tau_ar = 0.025
    drift = 6e-4 * np.clip(2 * t / t[-1] - 1.0, 0.0, None) ** 2
    ar = 1.03 + 0.24 * np.exp(-t / tau_ar) + drift + rng.normal(0.0, 1e-4, t.size)
    turn = aspect_turn.ar_turn(t, ar)
    assert turn.kind == "plateau", (turn.kind, turn.rise, turn.rise_z)
    assert abs(turn.t_ms - tau_ar * np.log(20.0) * 1e3) < FRAME_MS
    # a real minimum, rising by a fifth of its fall, stays one
    rise = 0.05 * np.clip(t - 0.12, 0.0, None) / (t[-1] - 0.12)
    assert aspect_turn.ar_turn(t, ar + rise).kind == "minimum"


def test_ar_turn_none_for_flat_series():
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 0.1, 1.0 / FPS)
    turn = aspect_turn.ar_turn(t, 1.1 + rng.normal(0.0, 0.01, t.size))
    assert turn.kind == "none" and not turn.ok
    assert np.isnan(turn.t_ms)


def test_ar_turn_rise_only_is_not_a_minimum():
    rng = np.random.default_rng(12)
    t = np.arange(0.0, 0.1, 1.0 / FPS)
    ar = 1.05 + 3.0 * t**2 / 0.01 + rng.normal(0.0, 0.005, t.size)
    turn = aspect_turn.ar_turn(t, ar)
    assert turn.kind == "none" and "rises" in turn.reason


def test_ar_turn_too_few_frames():
    turn = aspect_turn.ar_turn(np.arange(5) / FPS, np.ones(5))
    assert not turn.ok and "too few" in turn.reason


def test_ar_turn_bad_method():
    with pytest.raises(ValueError, match="method"):
        aspect_turn.ar_turn(np.arange(20) / FPS, np.ones(20), method="vertex")


# ----------------------------------------------------------------------------- families


def _grid_argmin(fun, t_end_s):
    grid = np.linspace(0.0, t_end_s, 200001)
    return float(grid[np.argmin(fun(grid))]) * 1e3


def _log_parabola(t_end, tm, off, ar0=1.3, m=1.05):
    c = (ar0 - m) / np.log(off / (tm + off)) ** 2
    return lambda x: m + c * np.log((x + off) / (tm + off)) ** 2


def _asymmetric(t_end, tm, p1, p2, ar0=1.3, m=1.05, ar_end=1.4):
    def fun(x):
        pre = m + (ar0 - m) * np.clip((tm - x) / tm, 0, None) ** p1
        post = m + (ar_end - m) * np.clip((x - tm) / (t_end - tm), 0, None) ** p2
        return np.where(x <= tm, pre, post)

    return fun


def _cubic(t_end, tm, b_rel, ar0=1.3, m=1.05):
    a = (ar0 - m) / tm**2
    b = b_rel * a / max(tm, t_end - tm)
    return lambda x: m + a * (x - tm) ** 2 + b * (x - tm) ** 3


def _family_curve(name, rng):
    t_end = rng.uniform(0.1, 0.3)
    tm = rng.uniform(0.3, 0.5) * t_end
    if name == "log_parabola":
        fun = _log_parabola(t_end, tm, tm * rng.uniform(0.3, 1.0))
    elif name == "asymmetric":
        fun = _asymmetric(t_end, tm, *rng.uniform(1.7, 2.5, 2))
    elif name == "cubic":
        fun = _cubic(t_end, tm, rng.uniform(-0.6, 0.6))
    else:  # a linear drift on an asymmetric minimum
        base = _asymmetric(t_end, tm, *rng.uniform(1.7, 2.5, 2))
        slope = rng.choice([-1, 1]) * rng.uniform(0.02, 0.05) / t_end

        def fun(x):
            return base(x) + slope * x

    return np.arange(0.0, t_end, 1.0 / FPS), fun, _grid_argmin(fun, t_end)


# p95 limits: the goal (1 frame) where it is met at this noise with a margin; the measured
# value plus a margin where it is at the edge. On these 12 draws: log-time 0.71, cubic
# 0.42, the drift on asymmetric powers 0.71 (1.07 before the two-sided power law), and
# asymmetric powers 0.995 (1.11 before it: at the goal's edge, so the limit stays 1.3;
# test_ar_turn_asymmetric_power_vertex below asserts the goal at noise 0.001).
@pytest.mark.parametrize(
    "name,p95_max", [("log_parabola", 1.0), ("asymmetric", 1.3), ("cubic", 1.0), ("drift", 1.0)]
)
def test_ar_turn_minimum_families(name, p95_max):
    """Bias <= 0.5 frame at AR noise 0.002 with random gaps in half the draws."""
    errors = []
    for seed in range(12):
        rng = np.random.default_rng([seed, 41])
        t, fun, truth_ms = _family_curve(name, rng)
        ar = fun(t) + rng.normal(0.0, 0.002, t.size)
        keep = rng.random(t.size) > (0.1 if seed % 2 else 0.0)  # gaps in half the draws
        turn = aspect_turn.ar_turn(t[keep], ar[keep])
        assert turn.kind == "minimum", (seed, turn.reason)
        errors.append((turn.t_ms - truth_ms) / FRAME_MS)
    errors = np.array(errors)
    assert abs(np.median(errors)) <= 0.5, errors
    assert np.percentile(np.abs(errors), 95) <= p95_max, errors


def test_ar_turn_old_model_was_biased_on_log_time():
    """The piecewise parabola (the former model) misses a log-time minimum by frames."""
    errors = []
    for seed in range(6):
        rng = np.random.default_rng([seed, 41])
        t, fun, truth_ms = _family_curve("log_parabola", rng)
        ar = fun(t) + rng.normal(0.0, 0.002, t.size)
        turn = aspect_turn.ar_turn(t, ar, method="piecewise_parabola")
        errors.append((turn.t_ms - truth_ms) / FRAME_MS)
    assert np.median(np.abs(errors)) > 1.0


@pytest.mark.parametrize("noise", [0.002, 0.01])
def test_ar_turn_kind_on_gappy_plateau_and_none(noise):
    """Plateau (stretched exponential, a run of missing frames) stays a plateau; a flat
    series with a drift below the noise is "none" (at k_sigma = 3 a trend test calls pure
    noise a fall in ~0.1 % of draws: at most one of 12 is allowed)."""
    wrong_none = 0
    for seed in range(12):
        rng = np.random.default_rng([seed, 43])
        t = np.arange(0.0, 0.2, 1.0 / FPS)
        keep = np.ones(t.size, bool)
        start = int(rng.integers(5, t.size - 10))
        keep[start : start + 4] = False
        beta = rng.uniform(0.7, 1.3)
        plateau = 1.03 + 0.22 * np.exp(-((t / 0.02) ** beta)) + rng.normal(0, noise, t.size)
        if seed < 4:
            turn = aspect_turn.ar_turn(t[keep], plateau[keep])
            assert turn.kind == "plateau", (seed, turn.reason)
        flat = 1.1 + 0.002 * t / t[-1] + rng.normal(0, noise, t.size)
        wrong_none += aspect_turn.ar_turn(t[keep], flat[keep]).kind != "none"
    assert wrong_none <= 1


# ------------------------------------------------------- vision-style: split log-time parabola


def _log_split_truth(seed):
    """The AR of bench_vision_families' scenes: a parabola in log(1 + frame) each side of
    the vertex, with its own curvature (6x steeper after it), steep at onset; 40 frames."""
    rng = np.random.default_rng([seed, 77])
    ar_min, ar0, ar_end = rng.uniform(1.03, 1.08), rng.uniform(1.25, 1.35), rng.uniform(1.3, 1.45)
    lt_m = np.log1p(rng.uniform(0.3, 0.6) * 40)
    lt = np.log1p(np.arange(40.0))
    right = np.log1p(40.0) - lt_m
    scale = np.where(lt < lt_m, (ar0 - ar_min) / lt_m**2, (ar_end - ar_min) / right**2)
    return ar_min + scale * (lt - lt_m) ** 2, float(np.expm1(lt_m))


@pytest.mark.parametrize("noise,p95_max", [(1e-4, 0.25), (5e-4, 0.5)])
def test_ar_turn_vision_style_minimum(noise, p95_max):
    """Bias <= 0.5 frame and p95 within the goal on the vision scenes' AR shape at the
    segmenter's measured AR noise (benchmarks/bench_turn_vision.py: 1e-4 at 1080p,
    5e-4 at 640x360), a third of the draws with random gaps. Before the per-side window
    test, split_cubic was 0.6-5 frames early here; before the log-time axes, p95 was
    0.24 / 0.60 frame (now 0.01 / 0.04: log(1 + frame) is one of the axes, so the
    off-grid test below is the one that counts). The steep onset is not taken for
    glitches (at most three onset frames left out, where 6-8 went before)."""
    errors = []
    for seed in range(9):
        ar, tm = _log_split_truth(seed)
        rng = np.random.default_rng([seed, 78])
        y = ar + rng.normal(0.0, noise, ar.size)
        keep = rng.random(ar.size) > (0.1 if seed % 3 == 0 else 0.0)
        u = np.arange(ar.size, dtype=float)
        turn = aspect_turn.ar_turn(u[keep] / FPS, y[keep])
        assert turn.kind == "minimum", (seed, turn.reason)
        assert turn.n_outliers <= 3, (seed, turn.n_outliers)
        errors.append(turn.t_ms / FRAME_MS - tm)
    errors = np.array(errors)
    assert abs(np.median(errors)) <= 0.5, errors
    assert np.percentile(np.abs(errors), 95) <= p95_max, errors


def test_ar_turn_lepski_recovers_cubic_minimum():
    """The Lepski-rule estimator on asymmetric (cubic) minima at AR noise 0.002."""
    errors = []
    for seed in range(8):
        rng = np.random.default_rng([seed, 41])
        t, fun, truth_ms = _family_curve("cubic", rng)
        ar = fun(t) + rng.normal(0.0, 0.002, t.size)
        turn = aspect_turn.ar_turn(t, ar, method="lepski")
        assert turn.kind == "minimum"
        errors.append((turn.t_ms - truth_ms) / FRAME_MS)
    assert abs(np.median(errors)) <= 0.5, errors
    assert np.percentile(np.abs(errors), 95) <= 1.0, errors


def _log_split_offset(seed, off, n=40):
    """A parabola in log(frame + off) each side of the vertex (own curvature each side):
    the vision shape with its log-time origin ``off`` frames before the first frame."""
    rng = np.random.default_rng([seed, 77])
    ar_min, ar0, ar_end = rng.uniform(1.03, 1.08), rng.uniform(1.25, 1.35), rng.uniform(1.3, 1.45)
    tm = rng.uniform(0.3, 0.6) * n
    s = np.log(np.arange(float(n)) + off) - np.log(tm + off)
    left, right = np.log(off) - np.log(tm + off), np.log(n + off) - np.log(tm + off)
    scale = np.where(s < 0, (ar0 - ar_min) / left**2, (ar_end - ar_min) / right**2)
    return ar_min + scale * s**2, tm


def test_ar_turn_log_time_origin_off_the_axis_grid():
    """The log-time axes are log(frame + 1 | 4 | 16): a log-time origin between and
    beyond them (0.3-40 frames before the first frame) is still timed to the goal at AR
    noise 0.002. Measured with 16 draws per origin range: bias -0.02 ... 0.09, p95
    0.11-0.32 frame; frames-only polynomials gave bias -0.47 and p95 1.40 for origins
    0.3-1 frame before onset (a throwaway run; docs/notes/kinetics.md)."""
    errors = []
    for seed in range(12):
        rng = np.random.default_rng([seed, 5])
        off = float(np.exp(rng.uniform(np.log(0.3), np.log(40.0))))
        ar, tm = _log_split_offset(seed, off)
        turn = aspect_turn.ar_turn(np.arange(ar.size) / FPS, ar + rng.normal(0, 0.002, ar.size))
        assert turn.kind == "minimum", (seed, turn.reason)
        errors.append(turn.t_ms / FRAME_MS - tm)
    errors = np.array(errors)
    assert abs(np.median(errors)) <= 0.25, errors
    assert np.percentile(np.abs(errors), 95) <= 1.0, errors


def test_ar_turn_standard_error_covers_the_error():
    """The stated se carries the noise, the choice among the candidate polynomials and
    the window: about 95 % of errors within 1.96 se on families the demo does not make
    (noise-only se: 46-90 %). 24 curves at AR noise 0.002-0.005, four families."""
    inside, z = [], []
    for seed in range(24):
        rng = np.random.default_rng([seed, 61])
        name = ("log_parabola", "asymmetric", "cubic", "drift")[seed % 4]
        t, fun, truth_ms = _family_curve(name, rng)
        ar = fun(t) + rng.normal(0.0, (0.002, 0.005)[seed % 2], t.size)
        turn = aspect_turn.ar_turn(t, ar)
        assert turn.kind == "minimum", (seed, turn.reason)
        err = turn.t_ms - truth_ms
        inside.append(abs(err) <= 1.96 * turn.t_se_ms)
        z.append(err / turn.t_se_ms)
    # 24 draws: coverage 0.95 gives >= 20 inside in 99 % of runs; the se is not inflated
    # into uselessness either (rms z above 0.5)
    assert sum(inside) >= 20, np.round(z, 2)
    assert np.sqrt(np.mean(np.square(z))) > 0.5, np.round(z, 2)


def test_ar_turn_asymmetric_power_vertex():
    """A minimum |t - tm|^p_L before and ^p_R after the vertex (p 1.7-2.5 each side: an
    infinite or a zero curvature at the vertex, which no zero-slope polynomial follows)
    is timed to the goal at AR noise 0.001, a third of the draws with random gaps. The
    two-sided power law among split_cubic's candidates does it; before it, split_cubic
    gave p95 ~1.5 frames on these shapes (benchmarks/bench_turn.py, asymmetric_power)."""
    errors, inside = [], 0
    for seed in range(15):
        rng = np.random.default_rng([seed, 83])
        t, fun, truth_ms = _family_curve("asymmetric", rng)
        ar = fun(t) + rng.normal(0.0, 0.001, t.size)
        keep = rng.random(t.size) > (0.1 if seed % 3 == 0 else 0.0)
        turn = aspect_turn.ar_turn(t[keep], ar[keep])
        assert turn.kind == "minimum", (seed, turn.reason)
        errors.append((turn.t_ms - truth_ms) / FRAME_MS)
        inside += abs(turn.t_ms - truth_ms) <= 1.96 * turn.t_se_ms
    errors = np.array(errors)
    assert abs(np.median(errors)) <= 0.5, errors
    assert np.percentile(np.abs(errors), 95) <= 1.0, errors
    assert inside >= 12, (inside, errors)


def _demo_shape(t_end, tm, ar0=1.3, m=1.05, ar_end=1.4):
    return lambda x: np.where(
        x <= tm,
        m + (ar0 - m) * (1 - x / tm) ** 2,
        m + (ar_end - m) * ((x - tm) / (t_end - tm)) ** 2,
    )


def test_ar_turn_minimum_with_a_linear_drift_at_low_noise():
    """A linear drift on a minimum whose curvature jumps at its vertex (the demo's split
    parabola, or asymmetric powers p 1.7-2.5 each side) moves the minimum off that vertex,
    where no zero-slope candidate has its own: the power law plus a line times it. At the
    segmenter's AR noise (5e-4 at 640x360), 16 draws, a third with random gaps: p95 0.19,
    largest 0.20 frame with BIC weights; main's code before it gave p95 0.73, largest 1.28
    frames. Since the weights carry the vertex precision (sixth pass) the drifting law,
    whose vertex is the loosest, takes less weight: largest 0.50 frame (draw 2)."""
    errors, inside = [], 0
    for seed in range(16):
        rng = np.random.default_rng([seed, 89])
        t_end = rng.uniform(0.1, 0.3)
        tm = rng.uniform(0.3, 0.5) * t_end
        base = (
            _demo_shape(t_end, tm)
            if seed % 2
            else _asymmetric(t_end, tm, *rng.uniform(1.7, 2.5, 2))
        )
        slope = rng.choice([-1, 1]) * rng.uniform(0.03, 0.06) / t_end

        def fun(x, base=base, slope=slope):
            return base(x) + slope * x

        t = np.arange(0.0, t_end, 1.0 / FPS)
        truth_ms = _grid_argmin(fun, t_end)
        ar = fun(t) + rng.normal(0.0, 5e-4, t.size)
        keep = rng.random(t.size) > (0.1 if seed % 3 == 0 else 0.0)
        turn = aspect_turn.ar_turn(t[keep], ar[keep])
        assert turn.kind == "minimum", (seed, turn.reason)
        errors.append((turn.t_ms - truth_ms) / FRAME_MS)
        inside += abs(turn.t_ms - truth_ms) <= 1.96 * turn.t_se_ms
    errors = np.array(errors)
    assert abs(np.median(errors)) <= 0.25, errors
    assert np.max(np.abs(errors)) <= 0.75, errors
    assert inside >= 13, (inside, errors)


def test_ar_turn_cubic_minimum_at_noise_0005_weights_the_vertex_precision():
    """A cubic minimum ``a d^2 + b d^3`` (|b| up to 0.6 a over the longer side) at AR noise
    0.005, 16 draws of 30-69 frames: the model average weights each candidate by its BIC
    times its vertex precision, so the split-curvature and six-parameter shapes, which
    fit as well but scatter their vertices by 1-2 frames, no longer pull the vertex. Now
    p95 0.56, largest 0.82 frame; main's BIC weights alone gave p95 1.04, largest 1.11
    (benchmarks/bench_turn_weights.py, cubic at 0.005: 0.70 -> 0.29 over 40 curves)."""
    errors, inside = [], 0
    for seed in range(16):
        rng = np.random.default_rng([seed, 7])
        n = int(rng.integers(30, 70))
        t_ms = np.arange(n) * FRAME_MS
        tm = rng.uniform(0.3, 0.6) * t_ms[-1]
        ar0, m = rng.uniform(1.25, 1.35), rng.uniform(1.03, 1.08)
        a = (ar0 - m) / tm**2
        b = rng.uniform(-0.6, 0.6) * a / max(tm, t_ms[-1] - tm)

        def fun(x, a=a, b=b, m=m, tm=tm):
            return m + a * (x - tm) ** 2 + b * (x - tm) ** 3

        grid = np.linspace(0.0, t_ms[-1], 200001)
        truth_ms = grid[np.argmin(fun(grid))]
        ar = fun(t_ms) + rng.normal(0.0, 0.005, n)
        turn = aspect_turn.ar_turn(t_ms * 1e-3, ar)
        assert turn.kind == "minimum", (seed, turn.reason)
        errors.append((turn.t_ms - truth_ms) / FRAME_MS)
        inside += abs(turn.t_ms - truth_ms) <= 1.96 * turn.t_se_ms
    errors = np.array(errors)
    assert abs(np.median(errors)) <= 0.25, errors
    assert np.percentile(np.abs(errors), 95) <= 0.75, errors
    assert np.max(np.abs(errors)) <= 1.0, errors
    assert inside >= 14, (inside, errors)


def test_ar_turn_plateau_fit_of_a_series_no_exponential_follows():
    """A fall of 6.4 -> 1.0 as a power law with a rise of 1 % of the fall is a plateau by
    the rise-fraction rule, and no exponential follows it within 4 sd of any frame: the
    plateau fit's inlier refit was handed no frame and raised IndexError (a crash of the
    sample's dynamics job). It keeps the robust fit now, and the turn lies in the window."""
    rng = np.random.default_rng(1)
    for _ in range(8):  # the 8th draw of this generator is the one that raised
        tm = rng.uniform(20, 40)
        p_l, p_r = rng.uniform(1.6, 3, 2)
        d = np.arange(60) - tm
        y = 1.0 + np.where(d < 0, 2e-4 * np.abs(d) ** p_l, 3e-4 * np.abs(d) ** p_r)
        y = y + 7e-4 * d / 60 + rng.normal(0, 0.001, 60)
    turn = aspect_turn.ar_turn(np.arange(60) / 240.0, y)
    assert turn.kind == "plateau"
    assert 0 < turn.t_ms < 60 / 0.240


def test_ar_turn_uncertain_minimum_is_flagged():
    """The demo's E shape on 24-32-frame windows: at AR noise 0.01 the information in the
    curve does not fix the vertex to a frame (Cramer-Rao p95 above 1 frame on most
    families there), so every draw whose error exceeds 1 frame must say so
    (``uncertain``, with the reason); at noise 0.0005 none is uncertain and the reason is
    empty."""
    for noise in (0.0005, 0.01):
        flagged, missed = 0, []
        for seed in range(12):
            rng = np.random.default_rng([seed, 5])
            n = int(rng.integers(24, 33))
            t = np.arange(n) / FPS
            t_m = rng.uniform(0.3, 0.6) * t[-1]
            ar = _ar_minimum(t, t_m) + rng.normal(0.0, noise, n)
            turn = aspect_turn.ar_turn(t, ar)
            assert turn.ok and turn.kind == "minimum", (seed, turn.reason)
            error = abs(turn.t_ms - t_m * 1e3) / FRAME_MS
            assert turn.uncertain == (1.96 * turn.t_se_ms > FRAME_MS)
            assert ("uncertain" in turn.reason) == turn.uncertain
            flagged += turn.uncertain
            if error > 1.0 and not turn.uncertain:
                missed.append((seed, error))
        assert not missed, missed
        if noise < 0.001:
            assert flagged == 0
        else:
            assert flagged >= 6, flagged
