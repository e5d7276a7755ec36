"""The aspect-ratio turn of a growing bubble: a minimum (E gels), a plateau (VE gels) or none.

Conventions
-----------
Time is growth time (t = 0 at onset), passed in s; every ``_ms`` output is on that clock.
The frames need not be evenly spaced: undetected frames are simply absent.

Smoother.  AR(t) is smoothed by a cubic smoothing spline
(``scipy.interpolate.make_smoothing_spline``, time in frame units) whose penalty ``lam``
is chosen by generalised cross-validation (each degree of freedom counted 1.4 times,
against GCV's occasional near-interpolation). The spline is a linear smoother, fitted values
``S y`` with ``S = (I + lam K)^-1``: one fit of the identity at ``lam = 1`` gives ``K``,
whose eigen-decomposition gives GCV(lam) in closed form on a grid of 121 values. A fit of
``[y, I]`` at the chosen ``lam`` gives the curve and, for any time, the weights of the
curve and its derivative on the data; every standard error below comes from those weights
(``se = sigma ||w||``). Outliers (segmentation glitches): frames whose residual exceeds
``outlier_k`` (4) times its own sd ``sigma sqrt([(I-S)(I-S)^T]_ii)``, with sigma from the
MAD, are dropped and the spline refitted (up to 3 rounds); a first screen against a
5-frame running median catches glitches before they can pull the spline. Glitches are
isolated: a run of more than 2 dropped frames is given back (a steep onset that the
spline misfits round after round, or a vertex far sharper than the noise, is not a set of
glitches). Noise: unless ``noise_ar`` is given, ``sigma^2 = sum r_i^2 / sum
[(I-S)(I-S)^T]_ii`` over the kept frames whose studentised residual is within 3 MAD-sd
(divided by 0.9733, the truncated Gaussian's second moment): the plain RMS took a steep
onset's misfit for noise (2-3x on the vision benchmark's AR series). The end frames are judged last, once the interior is clean (the natural spline
has no curvature at its ends, so a steep start misfits there): one far off the spline is
left out of the smoother, the noise and the vertex fits, but kept for the plateau fit (a
fitted exponential follows a steep start; its own 4-sd cut removes a glitch).

Kind: a test against the measured noise, no curve family assumed.  With ``t_low`` the
lowest point of the spline (an interior root of its derivative, or an end), and slopes
tested against their standard errors from the measured noise,
``sigma / sqrt(sum (t - mean t)^2)`` (see :func:`_kind_tests`):

* "minimum" when ``t_low`` is interior, with at least ``min_side_points`` (3) frames on
  each side, and the least-squares slope of the frames before it is negative and that of
  the frames after it positive, each beyond ``k_sigma`` (3) standard errors, and the AR
  comes back up by at least ``min_rise_fraction`` (5 %) of its fall;
* otherwise "plateau" when the slope over all frames is negative beyond ``k_sigma``
  standard errors and the frames after ``t_low`` do not rise significantly (by both
  tests);

The rise fraction is measured against the same series' fall. A segmenter's AR is
precise to ~1e-4 frame to frame on smooth VE bubbles, and its systematic drift over a
growth (~5e-4: the blur and pixel bias change with the radius) then passes a slope test
against that noise: on the demo, two VE plateaus of 36 samples were called minima at
the window's end with rises of 0.2-0.5 % of their falls, where the E gels' minima rise
by 120-670 % of theirs.
* otherwise "none" (``ok=False``): a rise only, or no change beyond the noise.

``k_sigma`` is a significance level, not a scale: on pure noise a slope passes it in
0.1 % of draws (measured: 0.1 % of 2000), whatever the noise level.

Turn time of a minimum (sub-frame), by ``method``:

* ``"split_cubic"`` (default): the vertex of a polynomial with zero slope there, fitted
  by least squares with the vertex profiled on a quarter-frame grid; its terms range from
  one parabola to a separate parabola and cubic on each side (a jump of curvature at the
  vertex is allowed, as in the demo's E shape; the cubic terms take the asymmetry of a
  cubic minimum), on one of four time axes: frames, or log time counted from 1, 4 or 16
  frames before the first frame (a steep onset that flattens, as a log-time parabola; the
  identity axis keeps every frames-only shape). One more candidate on the frames axis is
  not a polynomial: a two-sided power law ``m + a_L |d|^p_L`` before the vertex and
  ``m + a_R |d|^p_R`` after it (exponents in (1.5, 8], fitted by least squares with the
  vertex; six parameters), for a vertex that is not analytic (``|t - tm|^1.6`` against
  ``^2.4``: infinite or zero curvature, which no polynomial in the window follows); and
  the same law plus a line ``s d`` (seven parameters), whose minimum is not at its knot
  but where the slope meets the power law's own, ``p a |d|^(p-1) = |s|``: a slow drift
  on a minimum whose curvature jumps (the demo's shape, asymmetric powers) moves the
  minimum off the jump, where no zero-slope candidate has a vertex (its se by the delta
  method). The vertex is the mean of the 30 candidates' minima weighted by
  ``exp(-BIC / 2)`` (Schwarz weights, the axis counted as a parameter) times the
  precision of each candidate's vertex, ``1 / se_i^2``: "model no more than the data
  need", without betting on one shape, and among the shapes that fit, the ones that pin
  the vertex (:func:`_model_average`). (Akaike weights, used before, put more weight on
  flexible candidates whose vertices scatter at AR noise 0.005.) The
  AICc-best candidate's residuals test the window. The window shrinks from the whole series,
  cutting the side whose RSS most exceeds what the measured noise allows, until both
  sides pass (:func:`_split_minimum`). se: Burnham and Anderson's unconditional se over
  the candidates (each ``sigma sqrt(2 / RSS'')`` from the curvature of its profiled RSS,
  plus their spread), and in quadrature the shift of the vertex when the window is cut by
  a fifth each side (the bias the window leaves). A minimum whose 95 % interval is wider
  than +-1 frame is reported with ``uncertain=True`` and a reason.
* ``"lepski"``: the same zero-slope polynomials (smooth up to a quartic, or with a jump
  of curvature) on every pair of window half-widths (3-80 frames each side), the vertex
  chosen by Lepski's rule: the candidate of least se whose vertex agrees within
  ``_LEPSKI_Z`` (3) se with every candidate of larger se. Honest se (coverage ~0.9) but
  more variance and 2x the CPU of ``split_cubic``; kept for comparison.
* ``"local_cubic"``: one cubic fitted to the frames within ``h`` frames of the spline's
  minimum, the root of its derivative, recentred; ``h`` chosen per curve by the
  intersection-of-confidence-intervals rule (Goldenshluger and Nemirovski 1997; Katkovnik
  1999): the largest ``h`` for which the vertex intervals ``t(h') +- ici_z se(h')`` of all
  ``h' <= h`` still overlap. A cubic, not a quadratic: an asymmetric minimum biases a
  local quadratic's vertex by about ``0.3 h^2 f'''/f''`` (the t^3 term leaks into the
  slope), the reason the piecewise parabola was early on log-time curves. A smooth
  model: it is biased where the curvature jumps at the vertex.
* ``"spline"``: the minimum of the smoothing spline itself; se by the delta method on its
  linear weights, ``sigma ||w'|| / g''``.
* ``"piecewise_parabola"``: the former model, a parabola each side of a vertex with zero
  slope there (exactly the demo generator's E shape); kept for comparison.

Turn time of a plateau.  Defined by the VE convention "when AR reached a constant value":
the time at which 95 % of the excess has decayed, from a robust fit of
``AR_inf + dAR exp(-t/tau_AR)`` (``t = tau_AR ln 20``, ``ar_at_turn = AR_inf + dAR/20``,
se from its Jacobian). The exponential is fitted only to time the plateau once the test
above has found one. A plateau whose 95 % time lies beyond the last frame is reported
with ``ok=False``.

Accuracy (``benchmarks/bench_turn.py``, curve families the demo does not make, errors in
frames) is in ``docs/notes/kinetics.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from cavrheo.growth import _aicc, _as_series, _covariance, _smooth, noise_sd
from cavrheo.robust import robust_sd
from cavrheo.units import s_to_ms

__all__ = ["ARTurn", "TURN_METHODS", "ar_turn"]

TURN_METHODS = ("split_cubic", "lepski", "local_cubic", "spline", "piecewise_parabola")
# GCV grid for the spline penalty, time in frames (lam in frames^3).
_LAM_GRID = np.logspace(-3.0, 9.0, 121)
# GCV with each effective degree of freedom counted 1.4 times (Kim and Gu 2004; mgcv's
# gamma): plain GCV now and then picks a near-interpolating spline, whose residuals then
# understate the noise.
_GCV_GAMMA = 1.4


@dataclass(frozen=True)
class ARTurn:
    """Result of :func:`ar_turn`.

    Attributes
    ----------
    ok, reason : bool, str
        False (with the reason) for kind "none" and for a plateau not reached in the window.
        A minimum whose 95 % interval is wider than one frame each side keeps ``ok`` and
        says so in ``reason`` (see ``uncertain``).
    kind : str
        "minimum" (E-like), "plateau" (VE-like) or "none".
    t_ms : float
        Turn time on the growth clock, ms (NaN for "none").
    ar_at_turn : float
        Aspect ratio at the turn (from the estimator's curve).
    t_se_ms : float
        Standard error of ``t_ms``, ms. For "split_cubic" it carries the noise, the choice
        among the candidate polynomials and the window (module docstring); for the other
        methods the noise only.
    noise_sd : float
        Per-frame AR noise sd used by the test.
    method : str
        Estimator of a minimum's time (see the module docstring).
    fall, rise : float
        Smoothed AR fall from the first frame to the lowest point, rise from it to the last.
    fall_z, rise_z : float
        Least-squares slope of the frames before / after the lowest point over its
        standard error (the kind test; negated for the fall).
    decay : float
        Decay of the fitted exponential over the window (plateau only).
    n_outliers : int
        Frames dropped as outliers.
    uncertain : bool
        A minimum whose time is not known to within one frame: ``1.96 t_se_ms`` exceeds
        one frame interval (or the se could not be had). The frame interval is the
        measurement's own time resolution, not a tuned constant: where the information in
        the curve (its noise, its flatness) does not fix the turn to a frame, the record
        says so rather than reporting a sub-frame time as if it were known.
    """

    ok: bool
    reason: str
    kind: str = "none"
    t_ms: float = float("nan")
    ar_at_turn: float = float("nan")
    t_se_ms: float = float("nan")
    noise_sd: float = float("nan")
    method: str = ""
    fall: float = float("nan")
    rise: float = float("nan")
    fall_z: float = float("nan")
    rise_z: float = float("nan")
    decay: float = float("nan")
    n_outliers: int = 0
    uncertain: bool = False


# --------------------------------------------------------------------------- smoother


@dataclass(frozen=True)
class _Smooth:
    """GCV smoothing spline of y(u), u in frames, with the weights of every evaluation."""

    u: NDArray
    y: NDArray
    spline: object  # BSpline with n + 1 columns: [fit of y, fits of the unit vectors]
    hat: NDArray
    sigma: float

    def value(self, u: float) -> tuple[float, NDArray]:
        v = self.spline(u)
        return float(v[0]), v[1:]

    def deriv(self, u: float, order: int = 1) -> tuple[float, NDArray]:
        v = self.spline.derivative(order)(u)
        return float(v[0]), v[1:]


def _gcv_lam(u: NDArray, y: NDArray) -> float:
    """Penalty minimising GCV, from the eigenvalues of the spline's penalty in data space.

    ``GCV(lam) = n RSS / (n - gamma tr S)^2`` with ``S = V diag(1 / (1 + lam d)) V^T``.
    """
    from scipy.interpolate import make_smoothing_spline

    n = u.size
    s1 = make_smoothing_spline(u, np.eye(n), lam=1.0)(u)
    k = np.linalg.inv(s1) - np.eye(n)
    d, vec = np.linalg.eigh(0.5 * (k + k.T))
    d = np.clip(d, 0.0, None)
    z2 = (vec.T @ y) ** 2
    s = 1.0 / (1.0 + _LAM_GRID[:, None] * d[None, :])
    rss = ((1.0 - s) ** 2 * z2[None, :]).sum(axis=1)
    dof = n - _GCV_GAMMA * s.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        gcv = np.where(dof > 0.5, n * rss / dof**2, np.inf)
    return float(_LAM_GRID[int(np.argmin(gcv))])


def _fit_smooth(u: NDArray, y: NDArray) -> tuple[object, NDArray]:
    from scipy.interpolate import make_smoothing_spline

    lam = _gcv_lam(u, y)
    spline = make_smoothing_spline(u, np.column_stack([y, np.eye(u.size)]), lam=lam)
    return spline, spline(u)[:, 1:]


def _spike_mask(z: NDArray, limit: NDArray | float) -> NDArray:
    """Glitches: runs of one or two same-sign exceedances ``|z| > limit`` that rise above
    the frames either side. Longer runs are a curve a smoother has not followed (a steep
    onset), not glitches; a frame beside a glitch that the smoother's pull pushed past the
    limit with the other sign is not taken, the glitch itself is."""
    big = np.abs(z) > limit
    out = np.zeros(z.size, bool)
    i = 0
    while i < z.size:
        if not big[i]:
            i += 1
            continue
        j = i
        while j + 1 < z.size and big[j + 1] and z[j + 1] * z[i] > 0:
            j += 1
        peak = float(np.max(np.abs(z[i : j + 1])))
        beside = [abs(z[k]) for k in (i - 1, j + 1) if 0 <= k < z.size]
        if j - i < 2 and all(peak >= b for b in beside):
            out[i : j + 1] = True
        i = j + 1
    return out


def _spikes(u: NDArray, y: NDArray, noise_ar: float | None, outlier_k: float) -> NDArray:
    """Glitch frames found before any smoothing: far from the 5-frame running median.

    Glitches pull a GCV spline towards themselves (and make it choose a rougher curve), so
    the first screen uses a median, which they cannot move. The noise is the robust
    Savitzky-Golay estimate (:func:`cavrheo.growth.noise_sd`); the difference from a
    median of 5 has ~1.15 sd (``sqrt(1 + pi / (2 * 5))``). The screen is deliberately
    loose; the spline loop does the rest. A vertex is itself off its running median by
    about its curvature: once the noise is far below that, a run of vertex frames is
    flagged, and runs of more than 2 are given back (:func:`_no_long_runs`). Below AR
    noise ~1e-5 on a vision-style curve two vertex frames can still go (a break point).
    ``u`` (frames) is unused: the screen runs on frame order.
    """
    from scipy import ndimage

    del u
    sigma0 = noise_ar if noise_ar is not None else noise_sd(y)
    spikes = np.zeros(y.size, bool)
    if y.size < 7 or not np.isfinite(sigma0) or sigma0 <= 0:
        return spikes
    for _ in range(3):  # a glitch next to another moves the median: look again without it
        idx = np.flatnonzero(~spikes)
        d = y[idx] - ndimage.median_filter(y[idx], size=5, mode="mirror")
        found = _spike_mask(d, outlier_k * 1.15 * sigma0)
        found[[0, -1]] = False  # a steep end is far from its median; the spline judges it
        trial = spikes.copy()
        trial[idx[found]] = True
        trial = ~_no_long_runs(~spikes, ~trial)
        if np.array_equal(trial, spikes):
            break
        spikes = trial
    return spikes


def _no_long_runs(before: NDArray, after: NDArray, longest: int = 2) -> NDArray:
    """``after`` with newly dropped frames restored where they would make a run of
    dropped frames longer than ``longest``: glitches are isolated frames, while a run
    eaten round after round is a steep stretch the smoother misfits (a fast AR fall at
    onset), not a set of glitches."""
    out = after.copy()
    dropped = ~after
    i = 0
    while i < dropped.size:
        if not dropped[i]:
            i += 1
            continue
        j = i
        while j + 1 < dropped.size and dropped[j + 1]:
            j += 1
        if j - i + 1 > longest:
            out[i : j + 1] |= before[i : j + 1]
        i = j + 1
    return out


def _robust_smooth(
    u: NDArray, y: NDArray, noise_ar: float | None, outlier_k: float
) -> tuple[_Smooth, NDArray, NDArray]:
    """GCV spline with glitch frames removed.

    Returns the smoother, the mask of the frames it uses, and the mask of the frames for
    the plateau fit (those plus an end frame far off the spline, see the module notes).
    """
    keep = ~_spikes(u, y, noise_ar, outlier_k)
    ends_done = False
    for _ in range(6):
        spline, hat = _fit_smooth(u[keep], y[keep])
        resid = y[keep] - hat @ y[keep]
        m = np.eye(hat.shape[0]) - hat
        v = np.sqrt(np.clip(np.einsum("ij,ij->i", m, m), 1e-12, None))
        scale = noise_ar if noise_ar is not None else robust_sd(resid / v)
        # A glitch is a spike: the largest |residual| among its neighbours, which the
        # spline's pull leaves with the opposite sign. A run of same-sign large residuals
        # is a curve the spline has not followed (a steep onset), not a set of outliers.
        bad = _spike_mask(resid / v, outlier_k * scale)
        # The natural spline has no curvature at its ends, so a steep start (a fast AR
        # decay) misfits there: end frames are judged last, once the interior is clean.
        bad[[0, -1]] = False
        if not bad.any() and not ends_done:
            ends_done, plateau_keep = True, keep.copy()
            bad[[0, -1]] = np.abs(resid[[0, -1]] / v[[0, -1]]) > outlier_k * scale
        if not bad.any() or keep.sum() - bad.sum() < 6:
            break
        idx = np.flatnonzero(keep)
        trial = keep.copy()
        trial[idx[bad]] = False
        trial = _no_long_runs(keep, trial)
        if np.array_equal(trial, keep):
            break
        keep = trial
    if not ends_done:
        plateau_keep = keep.copy()
    if noise_ar is not None:
        sigma = float(noise_ar)
    else:
        # RMS over the frames within 3 MAD-sd (a steep onset the spline cannot follow
        # inflated the plain RMS 2-3 fold on the vision benchmark's AR series, widening
        # every window; the MAD alone is too noisy on 24 frames). 0.9733 = E[z^2 | |z| < 3].
        z = resid / v
        inl = np.abs(z) <= 3.0 * robust_sd(z)
        sigma = float(np.sqrt((resid[inl] @ resid[inl]) / (v[inl] @ v[inl]) / 0.9733))
    return _Smooth(u[keep], y[keep], spline, hat, max(sigma, 1e-9)), keep, plateau_keep


def _spline_minimum(sm: _Smooth) -> float | None:
    """Lowest interior local minimum of the spline (frames), or None."""
    from scipy.interpolate import BSpline, PPoly

    sp = sm.spline
    curve = BSpline(sp.t, sp.c[:, 0], sp.k)
    roots = PPoly.from_spline(curve.derivative()).roots(extrapolate=False)
    roots = roots[(roots > sm.u[0]) & (roots < sm.u[-1])]
    roots = roots[curve.derivative(2)(roots) > 0] if roots.size else roots
    if not roots.size:
        return None
    return float(roots[np.argmin(curve(roots))])


# --------------------------------------------------------------------------- minimum time


def _cubic_vertex(x: NDArray, y: NDArray, sigma: float) -> tuple[float, float, float] | None:
    """Vertex (x, se, value) of a least-squares cubic in x, the derivative root near 0."""
    a = np.vander(x, 4, increasing=True)
    try:
        ata_inv = np.linalg.inv(a.T @ a)
    except np.linalg.LinAlgError:
        return None
    b = ata_inv @ (a.T @ y)
    roots = np.roots([3.0 * b[3], 2.0 * b[2], b[1]]) if b[3] != 0 else np.array([-b[1] / b[2]])
    roots = np.real(roots[np.isreal(roots)])
    roots = roots[(2.0 * b[2] + 6.0 * b[3] * roots > 0) & (roots >= x[0]) & (roots <= x[-1])]
    if not roots.size:
        return None
    r = float(roots[np.argmin(np.abs(roots))])
    curv = 2.0 * b[2] + 6.0 * b[3] * r
    grad = np.array([0.0, 1.0, 2.0 * r, 3.0 * r**2]) / curv
    se = sigma * float(np.sqrt(grad @ ata_inv @ grad))
    return r, se, float(b @ r ** np.arange(4))


def _local_cubic_minimum(sm: _Smooth, u0: float, ici_z: float) -> tuple[float, float, float] | None:
    """Local-cubic vertex (u, se, value) with the window chosen by the ICI rule."""
    u, y = sm.u, sm.y
    best = None
    for _ in range(3):
        lo, hi, chosen = -np.inf, np.inf, None
        for h in np.arange(3.0, u[-1] - u[0] + 1.0, 1.0):
            sel = np.abs(u - u0) <= h + 1e-9
            if sel.sum() < 7 or np.sum(u[sel] < u0) < 2 or np.sum(u[sel] > u0) < 2:
                continue
            fit = _cubic_vertex(u[sel] - u0, y[sel], sm.sigma)
            if fit is None:
                continue
            t_h, se_h = u0 + fit[0], fit[1]
            lo, hi = max(lo, t_h - ici_z * se_h), min(hi, t_h + ici_z * se_h)
            if lo > hi:
                break
            chosen = (t_h, se_h, fit[2])
        if chosen is None:
            return best
        best = chosen
        if abs(chosen[0] - u0) < 1e-3:
            break
        u0 = chosen[0]
    return best


def _vpar(t: NDArray, m: float, p: float, q: float, tm: float) -> NDArray:
    d2 = (t - tm) ** 2
    return m + np.where(t < tm, p, q) * d2


def _vpar_jac(t: NDArray, m: float, p: float, q: float, tm: float) -> NDArray:
    before = t < tm
    d = t - tm
    return np.column_stack(
        [
            np.ones_like(t),
            np.where(before, d**2, 0.0),
            np.where(before, 0.0, d**2),
            -2.0 * np.where(before, p, q) * d,
        ]
    )


def _piecewise_parabola_minimum(t: NDArray, y: NDArray, sigma: float) -> tuple[float, float, float]:
    """Piecewise parabola: grid over the vertex (non-negative LS), then LS on the inliers.

    Returns (vertex, se, AR_min) in the units of t.
    """
    grid = np.arange(t[1], t[-2] + 1e-12, 0.25)  # quarter-frame vertex candidates
    best_rss, best = np.inf, np.array([np.median(y), 0.0, 0.0, grid[0]])
    for tm in grid:
        d2 = (t - tm) ** 2
        a = np.column_stack([np.ones_like(t), np.where(t < tm, d2, 0.0), np.where(t < tm, 0.0, d2)])
        coef, rnorm = optimize.nnls(a, y)
        if rnorm < best_rss:
            best_rss, best = rnorm, np.append(coef, tm)
    bounds = ([-np.inf, 0.0, 0.0, t[0]], [np.inf, np.inf, np.inf, t[-1]])
    x = optimize.least_squares(
        lambda x_: _vpar(t, *x_) - y,
        best,
        jac=lambda x_: _vpar_jac(t, *x_),
        bounds=bounds,
        x_scale="jac",
    ).x
    resid = y - _vpar(t, *x)
    cov = _covariance(_vpar_jac(t, *x), resid)
    se = float(np.sqrt(cov[3, 3])) if cov is not None and cov[3, 3] >= 0 else float("nan")
    return float(x[3]), se, float(x[0])


def _warp(u: NDArray, off: float | None) -> NDArray:
    """Time axis of the vertex polynomials: frames (``off`` None) or ``log(u + off)``,
    log time counted from ``off`` frames before the first frame."""
    return u if off is None else np.log(u + off)


def _split_design(u: NDArray, tm: float, shape: tuple[str, ...], off=None) -> NDArray:
    """Columns of a polynomial in ``d = s(u) - s(tm)`` with zero slope at ``tm``.

    ``shape`` names the terms: ``d2``, ``d3`` (both sides), ``Ld2``, ``Ld3`` (before the
    vertex only), ``Rd2``, ``Rd3`` (after it only); the constant is always there. ``s`` is
    the time axis of :func:`_warp`; a zero slope in ``s`` is a zero slope in time.
    """
    d = np.asarray(_warp(u, off) - _warp(np.asarray(tm, float), off))
    left = d < 0
    side = {"": 1.0, "L": left, "R": ~left}
    cols = [np.ones_like(d)] + [side[n[:-2]] * d ** int(n[-1]) for n in shape]
    return np.stack(cols, axis=-1)


def _split_rss(u: NDArray, y: NDArray, grid: NDArray, shape: tuple[str, ...], off) -> NDArray:
    """RSS of the zero-slope polynomial for every vertex of ``grid`` (one batched solve)."""
    a = _split_design(u[None, :], grid[:, None], shape, off)
    scale = np.abs(a).max(axis=-2, keepdims=True)
    a = a / np.where(scale > 0, scale, 1.0)
    q, _ = np.linalg.qr(a)
    r = y - (q @ (np.swapaxes(q, -1, -2) @ y[:, None]))[..., 0]
    return np.einsum("...n,...n->...", r, r)


def _split_profile(u: NDArray, y: NDArray, center: float, shape: tuple[str, ...], off=None):
    """Vertex minimising the RSS profiled over it: (tm, rss, rss curvature, value, resid)."""
    grid = np.arange(max(u[1], center - 4.0), min(u[-2], center + 4.0) + 1e-9, 0.25)
    if grid.size < 3:
        return None
    rss = _split_rss(u, y, grid, shape, off)
    i = int(np.clip(np.argmin(rss), 1, grid.size - 2))
    r0, r1, r2 = rss[i - 1 : i + 2]
    curv = (r0 - 2.0 * r1 + r2) / 0.25**2
    shift = 0.5 * (r0 - r2) / (r0 - 2.0 * r1 + r2) if curv > 0 else 0.0
    tm = float(grid[i] + np.clip(shift, -1.0, 1.0) * 0.25)
    a = _split_design(u, tm, shape, off)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ coef
    return tm, float(r @ r), float(curv), float(coef[0]), r


# Time axes of the vertex polynomials: frames, and log time counted from 1, 4 or 16 frames
# before the first frame (a steep onset that flattens, as a log-time parabola; 64 or more
# is frames again over a 24-77-frame window). AICc chooses, the warp counting as a
# parameter. Measured on benchmarks/bench_turn.py: {1, 4, 16} did as well as 7 offsets
# 1-64 at lower cost.
_WARPS = (None, 1.0, 4.0, 16.0)
# From one parabola to a cubic each side of the vertex: AICc picks the simplest that fits.
_SHAPES = (
    ("d2",),
    ("d2", "d3"),
    ("Ld2", "Rd2"),
    ("Ld2", "Rd2", "d3"),
    ("Ld2", "Rd2", "Ld3"),
    ("Ld2", "Rd2", "Rd3"),
    ("Ld2", "Rd2", "Ld3", "Rd3"),
)


# Two-sided power law (:func:`_power_profile`). Exponents from 1.5 (between a V, 1, and a
# parabola, 2) to a flat bottom (8); the grid 1.5-4 seeds a least-squares fit whose optimum
# must lie inside these bounds. Below 1.5 the near-V law took the AICc weight on analytic
# minima whose rise is concave on the frames axis (log-time curves, drifts): p95 at AR
# noise 0.005 went 1.41 -> 1.79 frames (log time), 0.62 -> 1.01 (split log time) with
# bounds (1, 8], and 1.41 / 0.64 with (1.5, 8] (benchmarks/bench_turn.py families, 20
# curves per cell; docs/notes/kinetics.md). A vertex flatter than 1.5 is left to the
# polynomials, as before. Tried and dropped: a cubic term each side as well (8
# parameters; no better, 2x the CPU), the law on the log axes (never took weight).
_POWER_WARPS = (None,)
_POWER_GRID = np.arange(1.5, 4.01, 0.1)
_POWER_BOUNDS = (1.5, 8.0)
# Fewest frames each side of the power law's vertex (its coefficient and exponent, and one
# more), as the polynomials' per-side minimum.
_POWER_MIN_SIDE = 3


def _two_sided_power(d: NDArray, a_l, a_r, p_l, p_r):
    """Terms of ``a_L |d|^p_L`` (d < 0) and ``a_R |d|^p_R`` (d >= 0): the side mask, the
    coefficient per point, ``|d|^p``, ``log |d|`` (0 at d = 0) and ``a p |d|^(p-1)``
    (the derivative by ``|d|``)."""
    left = d < 0
    ad = np.abs(d)
    p = np.where(left, p_l, p_r)
    a = np.where(left, a_l, a_r)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        pw = ad**p
        lg = np.where(ad > 0, np.log(np.where(ad > 0, ad, 1.0)), 0.0)
        dp = a * p * np.where(ad > 0, ad ** (p - 1.0), 0.0)
    return left, a, pw, lg, dp


def _power_model(u: NDArray, x: NDArray, off) -> tuple[NDArray, NDArray]:
    """Two-sided power law ``m + a_L |d|^p_L`` before the vertex and ``m + a_R |d|^p_R``
    after it, ``d = s(u) - s(tm)`` on the axis of :func:`_warp`, and its Jacobian in
    ``x = (m, a_L, a_R, p_L, p_R, tm)``."""
    m, a_l, a_r, p_l, p_r, tm = x
    s, s_m = _warp(u, off), float(_warp(np.asarray(tm, float), off))
    d = s - s_m
    left, a, pw, lg, dp = _two_sided_power(d, a_l, a_r, p_l, p_r)
    ds_dtm = 1.0 if off is None else 1.0 / (tm + off)
    jac = np.column_stack(
        [
            np.ones_like(d),
            np.where(left, pw, 0.0),
            np.where(left, 0.0, pw),
            np.where(left, a * pw * lg, 0.0),
            np.where(left, 0.0, a * pw * lg),
            np.where(left, 1.0, -1.0) * dp * ds_dtm,  # |d| grows with tm before the vertex
        ]
    )
    return m + a * pw, jac


def _power_grid(u: NDArray, y: NDArray, grid: NDArray, off) -> tuple[NDArray, NDArray]:
    """RSS of the two-sided power law for every vertex of ``grid`` and every pair of
    exponents of ``_POWER_GRID``, shape (vertex, p_L, p_R), and the solved (m, a_L, a_R).
    Closed form: linear in m, a_L, a_R, and the left and right columns have disjoint
    support. The RSS is inf where a coefficient is not positive (not a minimum)."""
    d = _warp(u, off)[None, :] - _warp(grid, off)[:, None]
    scale = np.abs(d).max()
    ad = np.abs(d)[:, None, :] / scale  # (g, 1, n); conditioning only
    left = (d < 0)[:, None, :]
    pw = ad ** _POWER_GRID[None, :, None]  # (g, p, n)
    yc = y - y.mean()
    sums = []
    for side in (left, ~left):
        c = np.where(side, pw, 0.0)
        sums.append((c.sum(-1), (c * c).sum(-1), (c * yc).sum(-1)))  # (g, p) each
    (a, c, f), (b, e, h) = sums
    a, c, f = a[:, :, None], c[:, :, None], f[:, :, None]
    b, e, h = b[:, None, :], e[:, None, :], h[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        # normal equations [[n, a, b], [a, c, 0], [b, 0, e]] (m, a_L, a_R) = (0, f, h)
        m = -(a * f / c + b * h / e) / (y.size - a * a / c - b * b / e)
        a_l, a_r = (f - a * m) / c, (h - b * m) / e
        rss = float(yc @ yc) - (a_l * f + a_r * h)
    good = (a_l > 0) & (a_r > 0) & np.isfinite(rss)
    rss = np.where(good, np.maximum(rss, 0.0), np.inf)
    p = _POWER_GRID
    coef = np.broadcast_arrays(
        m + y.mean(), a_l / scale ** p[None, :, None], a_r / scale ** p[None, None, :]
    )
    return rss, np.stack(coef, axis=-1)


def _power_profile(u: NDArray, y: NDArray, center: float, off=None):
    """Vertex of the two-sided power law (a separate coefficient and exponent each side:
    a vertex that is not analytic, such as ``|t - tm|^1.6`` against ``^2.4``): the grid of
    :func:`_power_grid` seeds a least-squares fit of all six parameters. Returns (tm, rss,
    rss curvature in tm, value, resid) as :func:`_split_profile`, the curvature from the
    fit's Jacobian (``2 / [(J^T J)^-1]_tm``, the profiled RSS'' of the linearised model)."""
    grid = np.arange(max(u[1], center - 4.0), min(u[-2], center + 4.0) + 1e-9, 0.5)
    if grid.size < 3 or min(np.sum(u < center), np.sum(u > center)) < _POWER_MIN_SIDE:
        return None
    rss, coef = _power_grid(u, y, grid, off)
    if not np.isfinite(rss).any():
        return None
    g, i, j = np.unravel_index(int(np.argmin(rss)), rss.shape)
    x0 = np.array([*coef[g, i, j], _POWER_GRID[i], _POWER_GRID[j], grid[g]])
    lo = np.array([-np.inf, 0.0, 0.0, _POWER_BOUNDS[0], _POWER_BOUNDS[0], u[1]])
    hi = np.array([np.inf, np.inf, np.inf, _POWER_BOUNDS[1], _POWER_BOUNDS[1], u[-2]])

    def fun(x):
        return _power_model(u, x, off)[0] - y

    def jac(x):
        return _power_model(u, x, off)[1]

    # Levenberg-Marquardt (MINPACK) from the grid's best point (3-4x faster than a
    # bounded trust region). An optimum outside the bounds is not this candidate's (an
    # exponent at or below the lower bound: see _POWER_GRID); the polynomials stand alone.
    x = optimize.least_squares(fun, x0, jac=jac, method="lm", x_scale="jac").x
    if not np.all((x > lo) & (x <= hi)):
        return None
    fit, jm = _power_model(u, x, off)
    r = y - fit
    try:
        cov = np.linalg.inv(jm.T @ jm)
    except np.linalg.LinAlgError:
        return None
    if not cov[5, 5] > 0 or min(np.sum(u < x[5]), np.sum(u > x[5])) < _POWER_MIN_SIDE:
        return None
    return float(x[5]), float(r @ r), 2.0 / float(cov[5, 5]), float(x[0]), r


# Two-sided power law plus a line (:func:`_power_drift_profile`): its seeding grid of
# exponents is coarser than the plain law's (4 linear coefficients per point).
_DRIFT_GRID = np.arange(1.5, 4.01, 0.2)


def _power_drift_model(u: NDArray, x: NDArray) -> tuple[NDArray, NDArray]:
    """``m + a_L |d|^p_L`` before the knot, ``m + a_R |d|^p_R`` after it, plus ``s d``
    (``d = u - t_k``, frames): the two-sided power law with a slope at its knot, so that
    its minimum is not at the knot. Values and Jacobian in ``x = (m, a_L, a_R, s, p_L,
    p_R, t_k)``."""
    m, a_l, a_r, sl, p_l, p_r, tk = x
    value, jac = _power_model(u, np.array([m, a_l, a_r, p_l, p_r, tk]), None)
    jac[:, 5] -= sl  # the line's own slope moves with the knot too
    d = u - tk
    return value + sl * d, np.column_stack([jac[:, :3], d, jac[:, 3:]])


def _power_drift_minimum(x: NDArray) -> float:
    """Minimum of :func:`_power_drift_model`: where the slope ``s`` meets the power law's
    own slope ``p a |d|^(p-1)`` on the side it points away from."""
    _, a_l, a_r, sl, p_l, p_r, tk = x
    if sl > 0 and a_l > 0 and p_l > 1:
        return float(tk - (sl / (p_l * a_l)) ** (1.0 / (p_l - 1.0)))
    if sl < 0 and a_r > 0 and p_r > 1:
        return float(tk + (-sl / (p_r * a_r)) ** (1.0 / (p_r - 1.0)))
    return float(tk) if sl == 0 else float("nan")


def _power_drift_grid(u: NDArray, y: NDArray, grid: NDArray) -> tuple[NDArray, NDArray]:
    """RSS of the power law plus a line for every knot of ``grid`` and pair of exponents
    of ``_DRIFT_GRID`` (linear in m, a_L, a_R, s: batched 4 x 4 normal equations), and the
    solved coefficients; inf where a coefficient a is not positive."""
    d = u[None, :] - grid[:, None]
    scale = np.abs(d).max()
    ds = d / scale
    ad = np.abs(ds)[:, None, :]
    left = (d < 0)[:, None, :]
    pw = ad ** _DRIFT_GRID[None, :, None]
    lc, rc = np.where(left, pw, 0.0), np.where(left, 0.0, pw)  # (g, p, n)
    yc = y - y.mean()
    g_n, n_p = grid.size, _DRIFT_GRID.size
    gram = np.zeros((g_n, n_p, n_p, 4, 4))
    rhs = np.zeros((g_n, n_p, n_p, 4))
    # columns: 0 constant, 1 left power, 2 right power, 3 line
    s1d, sdd = ds.sum(-1), (ds * ds).sum(-1)
    sl, sll, sld, sly = lc.sum(-1), (lc * lc).sum(-1), (lc * ds[:, None, :]).sum(-1), lc @ yc
    sr, srr, srd, sry = rc.sum(-1), (rc * rc).sum(-1), (rc * ds[:, None, :]).sum(-1), rc @ yc
    gram[..., 0, 0] = y.size
    gram[..., 0, 1] = gram[..., 1, 0] = sl[:, :, None]
    gram[..., 0, 2] = gram[..., 2, 0] = sr[:, None, :]
    gram[..., 0, 3] = gram[..., 3, 0] = s1d[:, None, None]
    gram[..., 1, 1] = sll[:, :, None]
    gram[..., 2, 2] = srr[:, None, :]
    gram[..., 3, 3] = sdd[:, None, None]
    gram[..., 1, 3] = gram[..., 3, 1] = sld[:, :, None]
    gram[..., 2, 3] = gram[..., 3, 2] = srd[:, None, :]
    rhs[..., 1] = sly[:, :, None]
    rhs[..., 2] = sry[:, None, :]
    rhs[..., 3] = (ds @ yc)[:, None, None]
    try:
        coef = np.linalg.solve(gram, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.full((g_n, n_p, n_p), np.inf), np.zeros((g_n, n_p, n_p, 4))
    rss = float(yc @ yc) - np.einsum("...k,...k->...", coef, rhs)
    good = (coef[..., 1] > 0) & (coef[..., 2] > 0) & np.isfinite(rss)
    rss = np.where(good, np.maximum(rss, 0.0), np.inf)
    p = _DRIFT_GRID
    out = np.stack(
        np.broadcast_arrays(
            coef[..., 0] + y.mean(),
            coef[..., 1] / scale ** p[None, :, None],
            coef[..., 2] / scale ** p[None, None, :],
            coef[..., 3] / scale,
        ),
        axis=-1,
    )
    return rss, out


def _power_drift_profile(u: NDArray, y: NDArray, center: float):
    """Minimum of the two-sided power law plus a line (:func:`_power_drift_model`), fitted
    by least squares from the best point of :func:`_power_drift_grid`. The minimum is a
    function of the parameters; its se by the delta method on ``(J^T J)^-1``. Returns
    (t_min, rss, curvature ``2 / var``, value, resid) as :func:`_split_profile`."""
    grid = np.arange(max(u[1], center - 4.0), min(u[-2], center + 4.0) + 1e-9, 0.5)
    if grid.size < 3 or min(np.sum(u < center), np.sum(u > center)) < _POWER_MIN_SIDE:
        return None
    rss, coef = _power_drift_grid(u, y, grid)
    if not np.isfinite(rss).any():
        return None
    g, i, j = np.unravel_index(int(np.argmin(rss)), rss.shape)
    x0 = np.array([*coef[g, i, j], _DRIFT_GRID[i], _DRIFT_GRID[j], grid[g]])
    lo = np.array([-np.inf, 0.0, 0.0, -np.inf, _POWER_BOUNDS[0], _POWER_BOUNDS[0], u[1]])
    hi = np.array([np.inf, np.inf, np.inf, np.inf, _POWER_BOUNDS[1], _POWER_BOUNDS[1], u[-2]])
    x = optimize.least_squares(
        lambda x_: _power_drift_model(u, x_)[0] - y,
        x0,
        jac=lambda x_: _power_drift_model(u, x_)[1],
        method="lm",
        x_scale="jac",
    ).x
    if not np.all((x > lo) & (x <= hi)):
        return None
    t_min = _power_drift_minimum(x)
    fit, jm = _power_drift_model(u, x)
    r = y - fit
    try:
        cov = np.linalg.inv(jm.T @ jm)
    except np.linalg.LinAlgError:
        return None
    grad = np.zeros(x.size)
    for k in range(x.size):
        h = 1e-6 * max(abs(x[k]), 1e-3)
        up, dn = x.copy(), x.copy()
        up[k] += h
        dn[k] -= h
        grad[k] = (_power_drift_minimum(up) - _power_drift_minimum(dn)) / (2.0 * h)
    var = float(grad @ cov @ grad)
    if not (var > 0 and np.isfinite(t_min)) or not u[1] <= t_min <= u[-2]:
        return None
    if min(np.sum(u < t_min), np.sum(u > t_min)) < _POWER_MIN_SIDE:
        return None
    value = float(_power_drift_model(np.array([t_min]), x)[0][0])
    return t_min, float(r @ r), 2.0 / var, value, r


def _best_shape(u: NDArray, y: NDArray, center: float, sigma: float, *, refit: bool = True):
    """Zero-slope polynomials on every axis and shape of ``_SHAPES`` in one window, the
    two-sided power law on the axes of ``_POWER_WARPS``, and that law plus a line on the
    frames axis (:func:`_power_drift_profile`).

    Returns (tm, se, value, rss, n_params, n_frames, excess, t_avg): ``tm``, ``value``,
    ``rss`` and ``excess`` (each side's RSS over what the noise allows, in its sd) of the
    AICc-best candidate; ``t_avg`` and ``se`` the BIC- and precision-weighted vertex and its
    unconditional se (:func:`_model_average`).

    Frames more than 4 sd off the chosen fit (a glitch the smoother kept) are dropped and
    the choice made again once, as the robust-then-inliers passes of the other fits.
    """
    fits = []
    for off in _WARPS:
        for shape in _SHAPES:
            if u.size < len(shape) + 4 + (off is not None):
                continue
            fit = _split_profile(u, y, center, shape, off)
            if fit is not None:
                k = 2 + len(shape) + (off is not None)  # value, terms, vertex, warp
                fits.append((_aicc(fit[1], u.size, k), fit, k, off))
        k = 6 + (off is not None)  # value, two coefficients, two exponents, vertex
        if off in _POWER_WARPS and u.size >= k + 4:
            fit = _power_profile(u, y, center, off)
            if fit is not None:
                fits.append((_aicc(fit[1], u.size, k), fit, k, off))
        if off is None and u.size >= 7 + 4:  # value, coefficients, exponents, slope, knot
            fit = _power_drift_profile(u, y, center)
            if fit is not None:
                fits.append((_aicc(fit[1], u.size, 7), fit, 7, off))
    if not fits:
        return None
    _, (tm, rss, curv, value, resid), k, warp = min(fits, key=lambda f: f[0])
    off = np.abs(resid) > 4.0 * sigma
    # more than two frames off is the model misfitting (the window is too wide), not glitches
    if refit and 0 < off.sum() <= 2 and u.size - off.sum() >= k + 3:
        again = _best_shape(u[~off], y[~off], tm, sigma, refit=False)
        if again is not None:
            return again
    t_avg, se = _model_average(fits, sigma)
    left = u < tm
    # excess of each side's RSS over what the noise allows, in its own sd (k shared out)
    excess = []
    for side in (left, ~left):
        dof = max(side.sum() * (1.0 - k / u.size), 1.0)
        excess.append((float(resid[side] @ resid[side]) / sigma**2 - dof) / np.sqrt(2.0 * dof))
    return tm, se, value, rss, k, u.size, excess, t_avg


def _bic(rss: float, n: int, n_params: int) -> float:
    """BIC of a Gaussian least-squares fit; the noise variance counts as a parameter."""
    if rss <= 0 or n <= n_params + 1:
        return float("nan")
    return float(n * np.log(rss / n) + (n_params + 1) * np.log(n))


def _model_average(fits: list, sigma: float) -> tuple[float, float]:
    """Vertex of the candidates weighted by their BIC and their vertex precision, and its
    unconditional se.

    Weights ``w_i ~ exp(-BIC_i / 2) / se_i^2`` (``se_i`` the candidate's own vertex se
    from the noise): the posterior weight of the candidate times the information it
    carries on the vertex, a choice focused on the vertex rather than on the fit of the
    whole curve. Candidates that fit equally well (within ~2 BIC units at AR noise 0.005:
    a free curvature jump at the vertex, six-parameter shapes) but pin the vertex 2-10x
    less well no longer pull it by their scatter; one that misfits is still ruled out by
    its BIC. Measured (docs/notes/kinetics.md, sixth pass): at noise 0.005 the pooled p95
    went 1.32 -> 1.27 frames and the families with p95 <= 1 from 3 to 5 of 10 (cubic
    0.70 -> 0.29, log drift 1.42 -> 0.59, log time 1.32 -> 1.00); the price is on
    asymmetric powers and linear drifts, whose right candidate (the power law) has the
    loosest vertex. Focused information criteria (Claeskens and Hjort 2003: the bias
    against the widest polynomial on each axis, plus the variance) and an inverse
    estimated-MSE weighting were tried and were worse (same notes).

    se (Burnham and Anderson 2002): ``sqrt(sum b_i (se_i^2 + (t_i - t)^2))`` with the BIC
    weights ``b_i ~ exp(-BIC_i / 2)``: the spread of the candidates the data support
    around the reported vertex, which carries the choice among them. (The choice alone,
    AICc-best with a noise-only se, covered 46-90 % of the errors instead of 95 %.) BIC,
    not AICc, since the fifth pass: Akaike weights put 10-30 % each on the curvature-jump
    candidates at noise 0.005.
    """
    n = fits[0][1][4].size
    a = np.array([_bic(f[1][1], n, f[2]) if np.isfinite(f[0]) else np.nan for f in fits])
    ts = np.array([f[1][0] for f in fits])
    curv = np.array([f[1][2] for f in fits])
    ok = np.isfinite(a) & (curv > 0)
    if not ok.any():
        return float("nan"), float("nan")
    var = sigma**2 * 2.0 / curv[ok]
    b = np.exp(-0.5 * (a[ok] - a[ok].min()))
    b /= b.sum()
    w = b * var.min() / var
    w /= w.sum()
    tm = float(w @ ts[ok])
    return tm, float(np.sqrt(b @ (var + (ts[ok] - tm) ** 2)))


def _window_se(u: NDArray, y: NDArray, sigma: float, best: tuple, lo: float, hi: float):
    """(tm, se, value) with the window's own uncertainty added to the se.

    The vertex is refitted (shape and axis chosen again) on the window cut by a fifth
    each side; the narrower fit has less shape bias and more noise, and its shift from
    the chosen vertex, added in quadrature, measures the bias the window leaves.
    """
    tm, se, value = best
    sel = (u >= tm - 0.8 * (tm - lo) - 1e-9) & (u <= tm + 0.8 * (hi - tm) + 1e-9)
    if np.sum(u[sel] < tm) < 4 or np.sum(u[sel] > tm) < 4:
        return best
    narrow = _best_shape(u[sel], y[sel], tm, sigma)
    if narrow is None or abs(narrow[7] - tm) >= 4.0:
        return best
    return tm, float(np.hypot(se, narrow[7] - tm)), value


def _split_minimum(sm: _Smooth, u_low: float, k_sigma: float) -> tuple[float, float, float] | None:
    """Vertex of a polynomial with zero slope there, over an adaptive window.

    The terms range from one parabola to a separate parabola and cubic on each side (a
    jump of curvature at the vertex, as in the demo's E shape), on a frames or a log-time
    axis; the vertex is their BIC- and precision-weighted mean (:func:`_best_shape`,
    :func:`_model_average`). The residuals that test the window are those of the
    AICc-best candidate (the vertex it centres the next window on). The window starts as the
    whole series. Each side of the vertex is tested on its own: while the RSS of either
    side exceeds what the measured noise allows (``RSS_side / sigma^2 > dof_side +
    k_sigma sqrt(2 dof_side)``, the parameters shared out by frame count), the side with
    the larger excess is cut by a fifth (keeping >= 4 frames a side): the far ends of a
    curve that is not polynomial are left out rather than allowed to bend the vertex.
    (Cutting the longer side instead, as before, kept a steep log-time onset in the
    window and cut the well-fitted side: 5 frames early on 2 of 8 vision-style curves.)
    se: the model-averaged se, with the window's own shift added (:func:`_window_se`).
    """
    u, y, sigma = sm.u, sm.y, sm.sigma
    lo, hi, center, best = u[0], u[-1], u_low, None
    for _ in range(20):
        sel = (u >= lo - 1e-9) & (u <= hi + 1e-9)
        us, ys = u[sel], y[sel]
        fit = _best_shape(us, ys, center, sigma)
        if fit is None:
            break
        tm, se, value, rss, k, n_used, excess, t_avg = fit
        if not np.isfinite(t_avg):
            break
        best = (t_avg, se, value)
        dof = n_used - k
        if dof <= 0 or max(excess) <= k_sigma:
            break
        worse_left = excess[0] > excess[1]
        n_left, n_right = np.sum(us < tm), np.sum(us > tm)
        if (worse_left or n_right <= 4) and n_left > 4:
            lo = tm - 0.8 * (tm - lo)
        elif n_right > 4:
            hi = tm + 0.8 * (hi - tm)
        else:
            break
        center = tm
    if best is not None:
        best = _window_se(u, y, sigma, best, lo, hi)
    return best


# --------------------------------------------------------------------------- adaptive minimum

# Half-widths (frames) of the windows either side of the vertex, and the zero-slope
# polynomials tried on each window: smooth ones (one parabola, + cubic, + quartic) and
# ones with a jump of curvature at the vertex (+ a shared or a per-side cubic).
_ADAPT_H = np.array([3.0, 4.0, 6.0, 8.0, 11.0, 15.0, 20.0, 28.0, 40.0, 80.0])
_ADAPT_SHAPES = (
    ("d2",),
    ("d2", "d3"),
    ("Ld2", "Rd2"),
    ("d2", "d3", "d4"),
    ("Ld2", "Rd2", "d3"),
    ("Ld2", "Rd2", "Ld3", "Rd3"),
)
_ADAPT_STEP = 0.25  # vertex grid of the profiled RSS, frames
# Lepski's rule: a vertex must agree with every less-smoothed one within this many of its
# se (a significance level, as k_sigma; 2 chose too rough a fit on the benchmark).
_LEPSKI_Z = 3.0


def _profile_batch(u: NDArray, y: NDArray, center: float, shape: tuple[str, ...]):
    """Vertex minimising the RSS profiled over a quarter-frame grid within 3 frames of
    ``center`` (all grid points solved at once): (tm, RSS'' at tm) or None."""
    grid = np.arange(center - 3.0, center + 3.0 + 1e-9, _ADAPT_STEP)
    grid = grid[(grid > u[0]) & (grid < u[-1])]
    if grid.size < 3:
        return None
    d = u[None, :] - grid[:, None]
    left = d < 0
    cols = [np.ones_like(d)]
    for name in shape:
        v = d ** int(name[-1])
        if name[0] == "L":
            v = np.where(left, v, 0.0)
        elif name[0] == "R":
            v = np.where(left, 0.0, v)
        cols.append(v)
    a = np.stack(cols, axis=-1)
    try:
        coef = np.linalg.solve(a.transpose(0, 2, 1) @ a, (a.transpose(0, 2, 1) @ y)[..., None])
    except np.linalg.LinAlgError:
        return None
    r = y[None, :] - (a @ coef)[..., 0]
    rss = np.einsum("gn,gn->g", r, r)
    i = int(np.argmin(rss))
    if i == 0 or i == grid.size - 1:
        return None  # the vertex is not inside the grid: not a minimum of this fit
    r0, r1, r2 = rss[i - 1 : i + 2]
    den = r0 - 2.0 * r1 + r2
    if den <= 0:
        return None
    return (
        float(grid[i] + 0.5 * (r0 - r2) / den * _ADAPT_STEP),
        float(den / _ADAPT_STEP**2),
        float(coef[i, 0, 0]),
    )


def _adaptive_candidates(u: NDArray, y: NDArray, center: float, sigma: float) -> list:
    """(tm, se, value) of every zero-slope polynomial on every window around ``center``."""
    out = []
    for h_left in _ADAPT_H:
        for h_right in _ADAPT_H:
            sel = (u >= center - h_left) & (u <= center + h_right)
            us, ys = u[sel], y[sel]
            n_left, n_right = int(np.sum(us < center)), int(np.sum(us > center))
            if n_left < 2 or n_right < 2:
                continue
            for shape in _ADAPT_SHAPES:
                split = shape[0][0] == "L"
                if us.size < len(shape) + 5 or (split and min(n_left, n_right) < 3):
                    continue
                fit = _profile_batch(us, ys, center, shape)
                if fit is not None:
                    out.append((fit[0], sigma * float(np.sqrt(2.0 / fit[1])), fit[2]))
    return out


def _lepski(cands: list, z: float, se_cap: float) -> tuple[float, float, float] | None:
    """Lepski's rule: the candidate of least se whose vertex agrees, within ``z`` se of
    the other, with every candidate of larger se (less smoothing, less bias)."""
    cands = sorted((c for c in cands if np.isfinite(c[1]) and c[1] < se_cap), key=lambda c: c[1])
    if not cands:
        return None
    t = np.array([c[0] for c in cands])
    se = np.array([c[1] for c in cands])
    for i in range(len(cands)):
        if np.all(np.abs(t[i] - t[i + 1 :]) <= z * se[i + 1 :]):
            return cands[i]
    return cands[-1]


def _adaptive_minimum(
    sm: _Smooth, u_low: float, z: float, se_cap: float = 3.0
) -> tuple[float, float, float] | None:
    """Vertex by Lepski's rule over zero-slope polynomials and asymmetric windows."""
    center, best = u_low, None
    for _ in range(2):
        fit = _lepski(_adaptive_candidates(sm.u, sm.y, center, sm.sigma), z, se_cap)
        if fit is None:
            break
        best = fit
        if abs(fit[0] - center) < 0.5:
            break
        center = fit[0]
    return best


def _minimum_time(sm: _Smooth, u_low: float, method: str, ici_z: float, k_sigma: float):
    """(u, se, value) of the minimum in frame units by ``method``."""
    if method == "lepski":
        fit = _adaptive_minimum(sm, u_low, _LEPSKI_Z)
        if fit is not None:
            return fit
    if method == "split_cubic":
        fit = _split_minimum(sm, u_low, k_sigma)
        if fit is not None:
            return fit
    if method == "piecewise_parabola":
        return _piecewise_parabola_minimum(sm.u, sm.y, sm.sigma)
    if method == "local_cubic":
        fit = _local_cubic_minimum(sm, u_low, ici_z)
        if fit is not None:
            return fit
    g, _ = sm.value(u_low)
    g2, _ = sm.deriv(u_low, 2)
    _, w1 = sm.deriv(u_low, 1)
    return u_low, sm.sigma * float(np.linalg.norm(w1)) / g2 if g2 > 0 else float("nan"), g


# --------------------------------------------------------------------------- plateau time


def _decay(t: NDArray, x: NDArray) -> NDArray:
    return x[0] + x[1] * np.exp(-t / x[2])


def _decay_jac(t: NDArray, x: NDArray) -> NDArray:
    e = np.exp(-t / x[2])
    return np.column_stack([np.ones_like(t), e, x[1] * e * t / x[2] ** 2])


def _plateau_time(t: NDArray, y: NDArray, sigma: float) -> tuple[float, float, float, float]:
    """Exponential decay fit on the kept frames: (t95, se, AR at t95, decay), t in frames."""
    window = t[-1] - t[0]
    y_s = _smooth(y)
    lower, upper = [-np.inf, -np.inf, 0.25], [np.inf, np.inf, 50.0 * window]
    x0 = np.array([y_s[-1], y_s[0] - y_s[-1], np.clip(window / 3.0, 0.26, upper[2] / 1.01)])
    x = optimize.least_squares(
        lambda x_: _decay(t, x_) - y,
        x0,
        jac=lambda x_: _decay_jac(t, x_),
        bounds=(lower, upper),
        loss="soft_l1",
        f_scale=sigma,
        x_scale="jac",
    ).x
    # plain least squares on the frames within 4 sd of the robust fit (outliers out); a
    # series the exponential does not follow at all (fewer than 4 frames within 4 sd: the
    # kind test called a plateau what is no decay) keeps every frame and the robust fit
    keep = np.abs(y - _decay(t, x)) <= 4.0 * sigma
    if keep.sum() >= 4:
        t, y = t[keep], y[keep]
        x = optimize.least_squares(
            lambda x_: _decay(t, x_) - y, x, jac=lambda x_: _decay_jac(t, x_), bounds=(lower, upper)
        ).x
    cov = _covariance(_decay_jac(t, x), y - _decay(t, x))
    se = float(np.sqrt(cov[2, 2])) if cov is not None and cov[2, 2] >= 0 else float("nan")
    decay = float(x[1] * (np.exp(-t[0] / x[2]) - np.exp(-t[-1] / x[2])))
    ln20 = float(np.log(20.0))
    return x[2] * ln20, ln20 * se, float(x[0] + x[1] / 20.0), decay


# --------------------------------------------------------------------------- entry point


def _slope_z(u: NDArray, y: NDArray, sigma: float) -> float:
    """Least-squares slope of y(u) over its standard error with the measured noise."""
    if u.size < 3:
        return 0.0
    du = u - u.mean()
    sxx = float(du @ du)
    return float((du @ y) / sxx / (sigma / np.sqrt(sxx))) if sxx > 0 else 0.0


def _kind_tests(
    sm: _Smooth, min_side_points: int, k_sigma: float, min_rise_fraction: float = 0.05
) -> dict:
    """Lowest point of the spline, the slopes either side of it, and the kind they imply.

    A minimum needs a fall and a rise: the least-squares slope of the frames before the
    lowest point, and of those after it, each beyond ``k_sigma`` standard errors from the
    measured noise (``sigma / sqrt(sum (t - mean t)^2)``). A plateau needs a fall of the
    slope over all frames and no significant rise after the lowest point. Straight lines
    over whole sides are tested rather than smoothed differences at the selected point,
    whose selection makes the nominal standard error too small (on a plateau, the
    spline's lowest point is the lowest of its wiggles).
    """
    u_first, u_last = float(sm.u[0]), float(sm.u[-1])
    u_min = _spline_minimum(sm)
    ends = {u_first: sm.value(u_first)[0], u_last: sm.value(u_last)[0]}
    u_low = u_min if u_min is not None and sm.value(u_min)[0] < min(ends.values()) else None
    if u_low is None:
        u_low = min(ends, key=ends.get)
    g_low = sm.value(u_low)[0]
    before, after = sm.u < u_low, sm.u > u_low
    fall_z = -_slope_z(sm.u[before], sm.y[before], sm.sigma)
    rise_z = _slope_z(sm.u[after], sm.y[after], sm.sigma)
    sides = min(int(before.sum()), int(after.sum()))
    sig_fall = fall_z > k_sigma
    # A rise also needs a size: at least min_rise_fraction of the fall (module docstring).
    rise = ends[u_last] - g_low
    sig_rise = rise_z > k_sigma and rise >= min_rise_fraction * max(ends[u_first] - g_low, 0.0)
    # A plateau's fall is tested by the slope over all frames, which no selected point
    # biases (AR falls, then stays; a minimum has been ruled out first).
    overall_fall = -_slope_z(sm.u, sm.y, sm.sigma) > k_sigma
    if u_first < u_low < u_last and sides >= min_side_points and sig_fall and sig_rise:
        kind = "minimum"
    elif overall_fall and not sig_rise:
        kind = "plateau"
    else:
        kind = "none"
    return {
        "kind": kind,
        "u_low": u_low,
        "fall": ends[u_first] - g_low,
        "rise": rise,
        "fall_z": fall_z,
        "rise_z": rise_z,
        "sig_rise": sig_rise,
    }


# Long by its numpydoc (every option and the result's fields); the body is ~43 lines of
# named steps: series, robust smoothing, kind tests, the chosen estimator, the record.
def ar_turn(
    time_s: ArrayLike,
    ar: ArrayLike,
    *,
    method: str = "split_cubic",
    k_sigma: float = 3.0,
    min_rise_fraction: float = 0.05,
    min_points: int = 10,
    min_side_points: int = 3,
    noise_ar: float | None = None,
    outlier_k: float = 4.0,
    ici_z: float = 2.0,
) -> ARTurn:
    """Find the aspect-ratio turn: a minimum (E gels) or the approach to a plateau (VE gels).

    Parameters
    ----------
    time_s : array_like
        Growth time of each frame, s (t = 0 at onset). Non-finite rows are dropped; gaps
        (undetected frames) are allowed.
    ar : array_like
        Aspect ratio major/minor (>= 1) of each frame.
    method : {"split_cubic", "lepski", "local_cubic", "spline", "piecewise_parabola"}, optional
        Estimator of a minimum's time (module docstring); default "split_cubic".
    k_sigma : float, optional
        A fall or rise counts when it exceeds ``k_sigma`` of its standard error.
    min_rise_fraction : float, optional
        A rise also counts only when it is at least this fraction of the fall.
    min_points : int, optional
        Fewest finite frames accepted.
    min_side_points : int, optional
        Fewest frames required on each side of a minimum.
    noise_ar : float, optional
        Per-frame AR noise sd if known; measured from the data otherwise.
    outlier_k : float, optional
        Frames whose smoothing residual exceeds ``outlier_k`` of its sd are dropped.
    ici_z : float, optional
        Width, in standard errors, of the vertex intervals of the ICI window rule.

    Returns
    -------
    ARTurn
        Kind, turn time (ms, sub-frame), AR at the turn and the time's standard error.

    Notes
    -----
    Smoother, test, estimators and conventions are in the module docstring. The turn is
    what the paper's Table 3 calls the "bubble inflection time" (E gels) and the point
    "when AR reached a constant value" (VE gels, Fig. 6).
    """
    if method not in TURN_METHODS:
        raise ValueError(f"method must be one of {TURN_METHODS}, got {method!r}")
    if not 0.0 <= min_rise_fraction < 1.0:
        raise ValueError(f"min_rise_fraction must lie in [0, 1), got {min_rise_fraction}")
    if min_points < 7:
        raise ValueError(f"min_points must be >= 7 (a local cubic + noise), got {min_points}")
    if noise_ar is not None and not (np.isfinite(noise_ar) and noise_ar > 0):
        raise ValueError(f"noise_ar must be finite and > 0, got {noise_ar}")
    t_s, y = _as_series(time_s, ar, "ar")
    if y.size < min_points:
        return ARTurn(False, f"too few frames with an aspect ratio ({y.size} < {min_points})")
    frame_ms = s_to_ms(float(np.min(np.diff(t_s))))
    u = (s_to_ms(t_s) - s_to_ms(t_s[0])) / frame_ms  # frames since the first one: conditioning
    u0_ms = s_to_ms(t_s[0])
    sm, keep, plateau_keep = _robust_smooth(u, y, noise_ar, outlier_k)
    tests = _kind_tests(sm, min_side_points, k_sigma, min_rise_fraction)
    common = {
        "noise_sd": sm.sigma,
        "method": method,
        "n_outliers": int((~keep).sum()),
        **{k: float(tests[k]) for k in ("fall", "rise", "fall_z", "rise_z")},
    }
    if tests["kind"] == "minimum":
        u_t, se, value = _minimum_time(sm, tests["u_low"], method, ici_z, k_sigma)
        uncertain = not 1.96 * se <= 1.0  # se in frames; NaN is uncertain too
        note = (
            f"turn time uncertain: se {se * frame_ms:.2g} ms ({se:.2g} frames), the 95 % "
            f"interval is wider than +-1 frame (AR noise sd {sm.sigma:.2g})"
            if uncertain
            else ""
        )
        t_ms = u0_ms + u_t * frame_ms
        return ARTurn(
            True, note, "minimum", t_ms, value, se * frame_ms, uncertain=uncertain, **common
        )
    if tests["kind"] == "plateau":
        u_t, se, value, decay = _plateau_time(u[plateau_keep], y[plateau_keep], sm.sigma)
        t_ms = u0_ms + u_t * frame_ms
        reason = ""
        if u_t > sm.u[-1]:
            reason = (
                f"AR still changing at the last frame: 95 % of its decay at {t_ms:.1f} ms, "
                f"window ends at {u0_ms + sm.u[-1] * frame_ms:.1f} ms"
            )
        return ARTurn(
            not reason, reason, "plateau", t_ms, value, se * frame_ms, decay=decay, **common
        )
    if tests["sig_rise"]:
        why = f"AR rises from onset without a minimum inside the window (rise {tests['rise']:.3g})"
    else:
        why = (
            f"no significant AR change: fall {tests['fall']:.3g} (slope z {tests['fall_z']:.2g}), "
            f"rise {tests['rise']:.3g} (slope z {tests['rise_z']:.2g}), k_sigma {k_sigma:g}"
        )
    return ARTurn(False, why, "none", **common)
