"""AR-curve families the demo generator does not make, with their true turn (kind, time).

Each family draws a noiseless curve on a 240 fps frame grid over a growth window of
24-77 frames (the demo's E and VE windows), in the demo's AR ranges (AR(0) 1.25-1.35,
minimum 1.03-1.08, AR(T) 1.30-1.50; turn at 0.25-0.65 T). The true time of a minimum is
the argmin of the noiseless curve on a 1/1000-frame grid (drifts move it); of a plateau,
the time at which 95 % of the excess has decayed. ``draw`` adds Gaussian noise and, for
the gap families, removes frames ("none_drift": a drift of at most one noise sd over the
window, which no test can tell from noise, is added there too). "gaussian_dip" and
"logistic_rise" (added in the fifth pass) are shapes none of ``aspect_turn``'s candidates
was designed for: flat ends and a sigmoidal fall, and a minimum where a logistic's tail
and a rising power of time balance (its curvature changes within 1-2 frames).
"biexp_rise" (sixth pass) is held out: a fall by two exponentials and a saturating
(concave) rise; nothing in ``aspect_turn`` was tuned on it. "linex_minimum" (seventh pass)
is held out the same way: the LINEX curve ``c (exp(k d) - 1 - k d) / k^2``, smooth and
analytic at its vertex but exponential on one side and nearly straight on the other.
"""

from __future__ import annotations

import numpy as np

FPS = 240.0
FRAME_MS = 1e3 / FPS

MINIMUM_FAMILIES = (
    "demo_parabola",
    "log_parabola",
    "asymmetric_power",
    "cubic",
    "drift_linear",
    "drift_log",
    "gaps_random",
    "gaps_runs",
    "outliers",
    "log_split_parabola",
    "asymmetric_power_wide",
    "gaussian_dip",
    "logistic_rise",
    "biexp_rise",
    "linex_minimum",
)
PLATEAU_FAMILIES = ("plateau_exp", "plateau_stretched", "plateau_gaps")
NONE_FAMILIES = ("none_flat", "none_rise", "none_drift")
# Families added later go last, so that the earlier ones keep their random draws: the
# tail of MINIMUM_FAMILIES from log_split_parabola on (new ones are appended there).
_LATER = MINIMUM_FAMILIES[MINIMUM_FAMILIES.index("log_split_parabola") :]
FAMILIES = (
    tuple(f for f in MINIMUM_FAMILIES if f not in _LATER)
    + PLATEAU_FAMILIES
    + NONE_FAMILIES
    + _LATER
)


def _window(rng):
    n = int(rng.integers(24, 78))
    return np.arange(n) / FPS * 1e3, n  # ms


def _ends(rng):
    return rng.uniform(1.25, 1.35), rng.uniform(1.03, 1.08), rng.uniform(1.30, 1.50)


def _argmin_time(fun, t_end_ms):
    grid = np.linspace(0.0, t_end_ms, int(t_end_ms / FRAME_MS * 1000) + 1)
    return float(grid[np.argmin(fun(grid))])


def _demo_model(big_t):
    def model(x, th):
        m, a0, a_end, tm = th
        return np.where(
            x <= tm,
            m + (a0 - m) * (1 - x / tm) ** 2,
            m + (a_end - m) * ((x - tm) / (big_t - tm)) ** 2,
        )

    return model


def _log_model(x, th):
    m, c, off, tm = th
    return m + c * np.log((x + off) / (tm + off)) ** 2


def _log_split_model(x, th):
    m, c_left, c_right, off, tm = th
    s = np.log(x + off) - np.log(tm + off)
    return m + np.where(s < 0, c_left, c_right) * s**2


def _power_model(big_t):
    def model(x, th):
        m, a0, a_end, tm, p1, p2 = th
        pre = m + (a0 - m) * np.clip((tm - x) / tm, 0, None) ** p1
        post = m + (a_end - m) * np.clip((x - tm) / (big_t - tm), 0, None) ** p2
        return np.where(x <= tm, pre, post)

    return model


def _cubic_model(x, th):
    m, a, b, tm = th
    d = x - tm
    return m + a * d**2 + b * d**3


def _gaussian_dip_model(big_t):
    def model(x, th):
        a0, a_end, depth, tc, w = th
        return a0 + (a_end - a0) * x / big_t - depth * np.exp(-0.5 * ((x - tc) / w) ** 2)

    return model


def _logistic_rise_model(big_t):
    def model(x, th):
        m, fall, tc, w, rise, q = th
        return m + fall / (1.0 + np.exp((x - tc) / w)) + rise * (x / big_t) ** q

    return model


def _biexp_rise_model(x, th):
    c, amp, f, tau1, tau2, tau_r, b = th
    fall = f * np.exp(-x / tau1) + (1.0 - f) * np.exp(-x / tau2)
    return c + amp * (fall + b * (1.0 - np.exp(-x / tau_r)))


def _biexp_rise(rng, big_t, tm, a0, m):
    """A fall by two exponentials (time constants 0.2-0.5 and 0.6-1.5 tm) plus a
    saturating rise ``b (1 - exp(-t / tau_r))`` (tau_r 0.5-2 times the time after the
    minimum), ``b`` set so that the slopes cancel at ``tm``; redrawn until the curve has
    one minimum and a rise of 0.25-2.5 times its fall (the held-out family of the sixth
    pass: a concave rise, and a fall whose curvature is no power of anything)."""
    while True:
        tau1, tau2 = tm * rng.uniform(0.2, 0.5), tm * rng.uniform(0.6, 1.5)
        tau_r, f = (big_t - tm) * rng.uniform(0.5, 2.0), rng.uniform(0.3, 0.8)
        slope = f / tau1 * np.exp(-tm / tau1) + (1 - f) / tau2 * np.exp(-tm / tau2)
        b = slope * tau_r * np.exp(tm / tau_r)
        x = np.linspace(0.0, big_t, 2001)
        g = _biexp_rise_model(x, [0.0, 1.0, f, tau1, tau2, tau_r, b])
        dg = np.diff(g)
        ratio = (g[-1] - g.min()) / max(g[0] - g.min(), 1e-12)
        if np.sum((dg[:-1] < 0) & (dg[1:] >= 0)) == 1 and 0.25 <= ratio <= 2.5:
            break
        tm = rng.uniform(0.25, 0.65) * big_t
    g_m = float(_biexp_rise_model(np.array(tm), [0.0, 1.0, f, tau1, tau2, tau_r, b]))
    amp = (a0 - m) / (g[0] - g_m)
    return [m - amp * g_m, amp, f, tau1, tau2, tau_r, b]


def _linex_model(x, th):
    m, c, k, tm = th
    kd = k * (x - tm)
    return m + c * (np.expm1(kd) - kd) / k**2


def _linex(rng, big_t, tm, a0, m, a_end):
    """LINEX minimum at ``tm``: exponential on the side ``k`` points to (``|k| L`` of
    1.5-4 over that side's length L), nearly linear on the other; scaled so that the
    exponential side's end takes its target AR (the held-out family of the seventh pass)."""
    sign = rng.choice([-1.0, 1.0])
    length = big_t - tm if sign > 0 else tm
    k = sign * rng.uniform(1.5, 4.0) / length
    d_end = (big_t - tm) if sign > 0 else -tm
    target = a_end if sign > 0 else a0
    c = (target - m) * k**2 / (np.expm1(k * d_end) - k * d_end)
    return [m, c, k, tm]


def _with_drift(model, shape):
    def drifted(x, th):
        return model(x, th[:-1]) + th[-1] * shape(x)

    return drifted


def _minimum_curve(family, rng):
    """(t_ms, noiseless AR, true turn ms, model(x_ms, theta), theta): the parametric
    family itself, for the oracle fit of ``bench_turn_oracle``."""
    t, n = _window(rng)
    big_t = t[-1]
    a0, m, a_end = _ends(rng)
    tm = rng.uniform(0.25, 0.65) * big_t
    base = family
    if family in ("log_parabola", "drift_log"):
        tm = rng.uniform(0.25, 0.5) * big_t  # later, the log-time rise is within the noise
    if family in ("drift_linear", "gaps_random", "gaps_runs", "outliers"):
        base = rng.choice(["demo_parabola", "log_parabola", "asymmetric_power", "cubic"])
    if family == "drift_log":
        base = "log_parabola"
    if base == "demo_parabola":
        model, theta = _demo_model(big_t), [m, a0, a_end, tm]
    elif base == "log_parabola":
        # one parabola in log(t + off): log time counted from an origin before onset
        off = tm * rng.uniform(0.3, 1.0)
        model, theta = _log_model, [m, (a0 - m) / np.log(off / (tm + off)) ** 2, off, tm]
    elif base == "log_split_parabola":
        # a parabola in log(t + off) each side, with its own curvature: the shape of the
        # vision benchmark's scenes (origin 0.05-1 tm before onset, curvature jump at tm)
        off = tm * rng.uniform(0.05, 1.0)
        lm = np.log(tm + off)
        c_left = (a0 - m) / (np.log(off) - lm) ** 2
        c_right = (a_end - m) / (np.log(big_t + off) - lm) ** 2
        model, theta = _log_split_model, [m, c_left, c_right, off, tm]
    elif base == "asymmetric_power":
        p1, p2 = rng.uniform(1.6, 2.6, 2)
        model, theta = _power_model(big_t), [m, a0, a_end, tm, p1, p2]
    elif base == "asymmetric_power_wide":
        # exponents log-uniform over 1.2-4 each side: beyond the estimator's power-law
        # bounds (1.5-8) at the low end, and flatter than the family above at the high end
        p1, p2 = np.exp(rng.uniform(np.log(1.2), np.log(4.0), 2))
        model, theta = _power_model(big_t), [m, a0, a_end, tm, p1, p2]
    elif base == "gaussian_dip":
        # a Gaussian dip on a straight baseline from AR(0) to AR(T): flat ends, a
        # sigmoidal fall and rise; the sloped baseline moves the minimum off the centre
        w = tm / rng.uniform(2.5, 3.5)
        depth = a0 + (a_end - a0) * tm / big_t - m
        model, theta = _gaussian_dip_model(big_t), [a0, a_end, depth, tm, w]
    elif base == "logistic_rise":
        # a falling logistic plus a rising power of time: the minimum is where the two
        # slopes cancel, neither a vertex of either nor a polynomial
        # (the logistic's centre 1.5-2.5 widths before tm, most of the fall done by then)
        w = tm * rng.uniform(0.12, 0.25)
        tc = tm - rng.uniform(1.5, 2.5) * w
        q = rng.uniform(1.5, 3.0)
        fall = (a0 - m) * (1.0 + np.exp(-tc / w))
        model, theta = _logistic_rise_model(big_t), [m, fall, tc, w, a_end - m, q]
    elif base == "biexp_rise":
        model, theta = _biexp_rise_model, _biexp_rise(rng, big_t, tm, a0, m)
    elif base == "linex_minimum":
        model, theta = _linex_model, _linex(rng, big_t, tm, a0, m, a_end)
    else:  # cubic: a d^2 + b d^3, the other stationary point outside the window
        d_end = max(tm, big_t - tm)
        a = (a0 - m) / tm**2
        model, theta = _cubic_model, [m, a, rng.uniform(-0.6, 0.6) * a / d_end, tm]
    if family == "drift_linear":
        slope = rng.choice([-1, 1]) * rng.uniform(0.02, 0.06) / big_t
        model, theta = _with_drift(model, lambda x: x), [*theta, slope]
    elif family == "drift_log":
        amp = rng.choice([-1, 1]) * rng.uniform(0.02, 0.06)
        shape = lambda x: np.log1p(x / big_t * 9.0) / np.log(10.0)  # noqa: E731
        model, theta = _with_drift(model, shape), [*theta, amp]
    theta = np.array(theta, dtype=float)

    def curve(x):
        return model(x, theta)

    return t, curve(t), _argmin_time(curve, big_t), model, theta


def _plateau_curve(family, rng):
    t, n = _window(rng)
    big_t = t[-1]
    a_inf = rng.uniform(1.02, 1.05)
    a0 = rng.uniform(1.20, 1.30)
    t95 = rng.uniform(0.2, 0.5) * big_t
    if family == "plateau_stretched":
        beta = rng.uniform(0.6, 1.5)
        tau = t95 / np.log(20.0) ** (1.0 / beta)
        y = a_inf + (a0 - a_inf) * np.exp(-((t / tau) ** beta))
    else:
        y = a_inf + (a0 - a_inf) * np.exp(-t / (t95 / np.log(20.0)))
    return t, y, t95


def curve(family: str, rng: np.random.Generator):
    """(t_ms, noiseless AR, true kind, true turn time ms or NaN)."""
    return _curve_model(family, rng)[:4]


def _curve_model(family, rng):
    if family in MINIMUM_FAMILIES:
        t, y, tt, model, theta = _minimum_curve(family, rng)
        return t, y, "minimum", tt, model, theta
    if family in PLATEAU_FAMILIES:
        t, y, tt = _plateau_curve(family, rng)
        return t, y, "plateau", tt, None, None
    t, n = _window(rng)
    if family == "none_flat":
        y = np.full(n, rng.uniform(1.03, 1.3))
    elif family == "none_rise":
        y = 1.05 + rng.uniform(0.1, 0.3) * (t / t[-1]) ** rng.uniform(1.0, 2.5)
    else:  # flat; draw() adds a slow drift of at most one noise sd over the window
        y = np.full(n, 1.1)
    return t, y, "none", float("nan"), None, None


def draw(family: str, rng: np.random.Generator, noise: float):
    """Noisy draw: (t_s, ar, true kind, true turn ms); gaps and outliers per family."""
    return draw_model(family, rng, noise)[:4]


def draw_model(family: str, rng: np.random.Generator, noise: float):
    """As :func:`draw`, plus the true parametric model ``model(t_ms, theta)`` and
    ``theta`` of a minimum family (None otherwise)."""
    t, y, kind, tt, model, theta = _curve_model(family, rng)
    obs = y + rng.normal(0.0, noise, t.size)
    if family == "none_drift":
        obs += rng.uniform(-1.0, 1.0) * noise * t / t[-1]
    keep = np.ones(t.size, bool)
    if family in ("gaps_random", "plateau_gaps"):
        keep[1:-1] = rng.random(t.size - 2) > 0.15
    elif family == "gaps_runs":
        for _ in range(int(rng.integers(1, 3))):
            length = int(rng.integers(2, 6))
            start = int(rng.integers(1, t.size - length - 1))
            keep[start : start + length] = False
    elif family == "outliers":
        idx = rng.choice(np.arange(1, t.size - 1), 2, replace=False)
        obs[idx] += rng.choice([-1.0, 1.0], 2) * rng.uniform(0.05, 0.08, 2)
    return t[keep] * 1e-3, obs[keep], kind, tt, model, theta
