"""Bubble-growth kinetics: growth-law fits and the growth velocity gradient (GVG).

Conventions
-----------
Time.  Every ``time_s`` passed in is growth time: t = 0 is the first frame in which the
bubble is detected (onset), and the series ends at the collapse. Times returned with a
``_ms`` suffix are on the same clock, in milliseconds. Radii are in mm, as in the frame
tables.

Growth law (eq. 12, 13).  ``R(t) = R0 + R1 (1 - exp(-t/tau))``; ``R0`` is the radius at
onset, ``R0 + R1`` the plateau. Where the data need it (AICc lower by more than
``richards_delta_aicc``, 10 by default, i.e. the exponential is ~150 times less likely)
the Richards generalisation ``R(t) = R0 + R1 (1 - exp(-t/tau))**nu`` is used instead. It
keeps R(0) = R0 and the plateau R0 + R1, so R0 and R1 mean the same in both laws; ``nu``
shapes the approach (nu = 1 is eq. 12). The law used is recorded in ``GrowthFit.law``.

Fit.  Bounded least squares (``scipy.optimize.least_squares``). Noise: a start from the
MAD of Savitzky-Golay residuals (:func:`noise_sd`), replaced by the MAD of the residuals
of a first robust fit (``loss="soft_l1"`` with that scale), which outlier frames do not
inflate. Collapse: up to ``max_collapse_frames`` (3) trailing frames lying more than
``outlier_k`` noise sd and 5 % of the rise below that fit are the start of the collapse
(the bubble shrinks within 1-2 frames at 240 fps and can still be detected) and are
trimmed from the growth window (``n_collapse_trimmed``, ``t_end_s``). Then a robust
pass finds the outliers (|residual| > ``outlier_k`` = 4 noise sd, judged against the
better-fitting law) and an ordinary least-squares pass on the inliers gives the
parameters; its Jacobian gives the covariance ``s^2 (J^T J)^-1`` (s^2 = RSS / (n - p), as
``curve_fit`` with ``absolute_sigma=False``) and 95 % intervals from the t distribution
with n - p degrees of freedom. These intervals describe noise only, not systematic
segmentation bias. A fit is refused (``ok=False`` with the reason, never a number that
merely looks fine) when there are fewer than ``min_points`` finite frames, when the radius
does not grow beyond the noise, when the smoothed radius (5-frame median, then a
quadratic Savitzky-Golay) falls below its running maximum by more than ``monotonic_k`` (4)
noise sd and 5 % of the rise (non-monotonic growth), when the observed window is shorter
than ``min_window_tau`` (1.5) time constants or the upper half-width of tau's 95 %
interval exceeds ``max_tau_rel_ci`` (50 %) of tau (the plateau is not reached, so tau is
not determined), or when a parameter sits on a bound.

The aspect-ratio turn is in :mod:`cavrheo.aspect_turn`.

GVG.  ``GVG = R Rddot + 1.5 Rdot^2`` (inertial side of eq. 14) in m^2/s^2. With eq. 12
``GVG = (R1/tau^2) u (2.5 R1 u - (R0 + R1))``, ``u = exp(-t/tau)``, whose minimum lies at
``t* = tau ln(5 R1 / (R0 + R1))`` (NaN when ``5 R1 <= R0 + R1``: the minimum would be at
or before onset).

The Deborah number and R_min (eq. 2) are in :mod:`cavrheo.cavitation_scales`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from cavrheo.robust import robust_sd
from cavrheo.units import mm_to_m, ms_to_s, s_to_ms

__all__ = [
    "GVGFromData",
    "GrowthFit",
    "fit_growth",
    "growth_accel_mm_s2",
    "growth_law_mm",
    "growth_velocity_mm_s",
    "gvg_from_data",
    "gvg_min_ms",
    "gvg_series",
    "noise_sd",
]


# --------------------------------------------------------------------------- growth law


def _richards_parts(t_s: NDArray, tau_ms: float) -> tuple[NDArray, NDArray]:
    tau_s = ms_to_s(tau_ms)
    u = np.exp(-t_s / tau_s)
    return u, 1.0 - u


def growth_law_mm(
    t_s: ArrayLike, r0_mm: float, r1_mm: float, tau_ms: float, *, nu: float = 1.0
) -> NDArray[np.float64]:
    """Bubble radius from the growth law.

    Parameters
    ----------
    t_s : array_like
        Growth time, s (t = 0 at onset).
    r0_mm, r1_mm : float
        Radius at onset and rise to the plateau, mm.
    tau_ms : float
        Time constant, ms.
    nu : float, optional
        Richards shape exponent; 1 (default) is eq. 12.

    Returns
    -------
    ndarray
        R(t), mm.

    Notes
    -----
    Eq. 12: ``R = R0 + R1 (1 - exp(-t/tau))``; Richards: ``R0 + R1 (1 - exp(-t/tau))**nu``.
    """
    t = np.asarray(t_s, dtype=float)
    _, g = _richards_parts(t, tau_ms)
    return r0_mm + r1_mm * np.power(np.clip(g, 0.0, None), nu)


def growth_velocity_mm_s(
    t_s: ArrayLike, r0_mm: float, r1_mm: float, tau_ms: float, *, nu: float = 1.0
) -> NDArray[np.float64]:
    """Radial velocity dR/dt of the growth law, mm/s.

    Parameters are those of :func:`growth_law_mm`; ``r0_mm`` does not enter but is kept
    so that the three functions share one signature.

    Notes
    -----
    Eq. 13: ``dR/dt = (R1/tau) exp(-t/tau)``; Richards:
    ``R1 nu g**(nu-1) u / tau`` with ``u = exp(-t/tau)``, ``g = 1 - u``.
    """
    t = np.asarray(t_s, dtype=float)
    tau_s = ms_to_s(tau_ms)
    u, g = _richards_parts(t, tau_ms)
    if nu == 1.0:
        return r1_mm / tau_s * u
    with np.errstate(divide="ignore", invalid="ignore"):
        return r1_mm * nu * np.power(g, nu - 1.0) * u / tau_s


def growth_accel_mm_s2(
    t_s: ArrayLike, r0_mm: float, r1_mm: float, tau_ms: float, *, nu: float = 1.0
) -> NDArray[np.float64]:
    """Radial acceleration d2R/dt2 of the growth law, mm/s^2.

    Notes
    -----
    Derivative of eq. 13: ``-(R1/tau^2) exp(-t/tau)``; Richards:
    ``R1 nu g**(nu-2) (u/tau^2) ((nu - 1) u - g)``.
    """
    t = np.asarray(t_s, dtype=float)
    tau_s = ms_to_s(tau_ms)
    u, g = _richards_parts(t, tau_ms)
    if nu == 1.0:
        return -r1_mm / tau_s**2 * u
    with np.errstate(divide="ignore", invalid="ignore"):
        return r1_mm * nu * np.power(g, nu - 2.0) * (u / tau_s**2) * ((nu - 1.0) * u - g)


def growth_rates_on_frames(
    t_s: ArrayLike, r0_mm: float, r1_mm: float, tau_ms: float, *, nu: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """dR/dt (mm/s) and d2R/dt2 (mm/s^2) of the law at frame times, finite at the onset.

    At the onset (g = 0) a Richards law has an infinite velocity when ``nu < 1`` and an
    infinite acceleration when ``nu < 2`` (``nu != 1``): a fit with nu = 0.99 or 1.003
    of a near-exponential growth is such a law. The radius there is finite, and so is
    what the frames resolve of its rate: where a rate is not finite at the first frame
    it is the mean over the first frame interval, ``(R(t1) - R(t0)) / (t1 - t0)`` for
    the velocity and ``(v(t1) - v(t0)) / (t1 - t0)`` for the acceleration (with that
    velocity). Other frames keep the law's exact derivatives.

    Parameters
    ----------
    t_s : array_like
        Increasing growth times of the frames, s (the first is the onset, t = 0).
    r0_mm, r1_mm, tau_ms, nu : float
        The law (:func:`growth_law_mm`).
    """
    t = np.asarray(t_s, dtype=float)
    v = np.array(growth_velocity_mm_s(t, r0_mm, r1_mm, tau_ms, nu=nu), dtype=float, ndmin=1)
    a = np.array(growth_accel_mm_s2(t, r0_mm, r1_mm, tau_ms, nu=nu), dtype=float, ndmin=1)
    if t.size >= 2 and t[1] > t[0]:
        dt = t[1] - t[0]
        if not np.isfinite(v[0]):
            r = growth_law_mm(t[:2], r0_mm, r1_mm, tau_ms, nu=nu)
            v[0] = (r[1] - r[0]) / dt
        if not np.isfinite(a[0]):
            a[0] = (v[1] - v[0]) / dt
    return v, a


# --------------------------------------------------------------------------- helpers


def _as_series(time_s: ArrayLike, values: ArrayLike, name: str) -> tuple[NDArray, NDArray]:
    """Check a (time, value) pair and drop non-finite rows (undetected frames)."""
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(values, dtype=float)
    if t.ndim != 1 or y.ndim != 1:
        raise ValueError(f"time_s and {name} must be 1-D, got shapes {t.shape} and {y.shape}")
    if t.shape != y.shape:
        raise ValueError(f"time_s and {name} differ in length: {t.size} vs {y.size}")
    keep = np.isfinite(t) & np.isfinite(y)
    t, y = t[keep], y[keep]
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("time_s must be strictly increasing")
    return t, y


def noise_sd(y: ArrayLike, *, window: int = 7, polyorder: int = 3) -> float:
    """Per-point noise sd of a smooth series, from the MAD of Savitzky-Golay residuals.

    A local cubic over 7 frames follows the growth curve at 240 fps to well below the
    noise, so the residual is noise times ``(1 - h0)`` in variance, ``h0`` the filter's
    central weight; the MAD makes the estimate insensitive to a few outlier frames.

    Parameters
    ----------
    y : array_like
        Evenly sampled series (any unit; the sd is returned in the same unit).
    window, polyorder : int, optional
        Savitzky-Golay window (odd) and polynomial order.

    Returns
    -------
    float
        Noise sd; NaN when the series is shorter than ``window``.
    """
    y = np.asarray(y, dtype=float)
    if y.size < window:
        return float("nan")
    # Lazy: scipy.signal/ndimage/stats take ~1 s to import; closed-form callers skip it.
    from scipy import signal

    resid = y - signal.savgol_filter(y, window, polyorder, mode="interp")
    h0 = signal.savgol_coeffs(window, polyorder)[window // 2]
    return float(robust_sd(resid) / np.sqrt(1.0 - h0))


# The robust scale is cavrheo.robust.robust_sd; this name stays while aspect_turn
# (another helper's file) still imports it.
_mad_sd = robust_sd


def _aicc(rss: float, n: int, n_params: int) -> float:
    """AICc of a Gaussian least-squares fit; the noise variance counts as a parameter."""
    k = n_params + 1
    if n - k - 1 <= 0 or rss <= 0:
        return float("nan")
    return float(n * np.log(rss / n) + 2 * k + 2 * k * (k + 1) / (n - k - 1))


def _covariance(jac: NDArray, resid: NDArray) -> NDArray | None:
    n, p = jac.shape
    if n <= p:
        return None
    s2 = float(resid @ resid) / (n - p)
    try:
        return s2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return None


# --------------------------------------------------------------------------- fit_growth


@dataclass(frozen=True, eq=False)
class GrowthFit:
    """Result of :func:`fit_growth`.

    Attributes
    ----------
    ok, reason : bool, str
        False with a reason a person can act on when the fit is not trustworthy.
    law : str
        "exponential" (eq. 12) or "richards".
    r0_mm, r1_mm, tau_ms : float
        Fitted constants (NaN when the fit could not be made at all).
    nu : float or None
        Richards exponent, None for the exponential law.
    se, ci95 : dict
        Standard errors and 95 % t intervals ``(lo, hi)`` keyed by parameter name.
    r2, rmse_mm : float
        Coefficient of determination and RMS residual over the inliers.
    n_points, n_outliers : int
        Inlier frames used by the final fit, and frames rejected as outliers.
    n_collapse_trimmed : int
        Trailing frames removed as the start of the collapse.
    t_end_s : float
        Growth time of the last frame of the (trimmed) growth window, s.
    aic : dict
        AICc of each law tried (same inliers), keyed by law name.
    residuals_mm : ndarray
        Data minus model at every finite input frame (outliers included).
    """

    ok: bool
    reason: str
    law: str = "exponential"
    r0_mm: float = float("nan")
    r1_mm: float = float("nan")
    tau_ms: float = float("nan")
    nu: float | None = None
    se: dict = field(default_factory=dict)
    ci95: dict = field(default_factory=dict)
    r2: float = float("nan")
    rmse_mm: float = float("nan")
    n_points: int = 0
    n_outliers: int = 0
    n_collapse_trimmed: int = 0
    t_end_s: float = float("nan")
    aic: dict = field(default_factory=dict)
    residuals_mm: NDArray = field(default_factory=lambda: np.empty(0))

    def summary(self) -> dict:
        """Flat JSON-ready record (contract names where they exist)."""
        out = {
            "fit_ok": self.ok,
            "fit_reason": self.reason,
            "growth_law": self.law,
            "r0_mm": self.r0_mm,
            "r1_mm": self.r1_mm,
            "tau_ms": self.tau_ms,
            "nu": self.nu,
            "fit_r2": self.r2,
            "fit_rmse_mm": self.rmse_mm,
            "fit_n_points": self.n_points,
            "fit_n_outliers": self.n_outliers,
            "fit_n_collapse_trimmed": self.n_collapse_trimmed,
            "growth_t_end_s": self.t_end_s,
        }
        for name, value in self.se.items():
            out[f"{name}_se"] = value
        for name, (lo, hi) in self.ci95.items():
            out[f"{name}_ci95_lo"] = lo
            out[f"{name}_ci95_hi"] = hi
        for law, value in self.aic.items():
            out[f"aicc_{law}"] = value
        return out


def _model_and_jac(t_ms: NDArray, params: NDArray, richards: bool) -> tuple[NDArray, NDArray]:
    r0, r1, tau = params[:3]
    nu = params[3] if richards else 1.0
    u = np.exp(-t_ms / tau)
    g = 1.0 - u
    gnu = np.power(g, nu)
    model = r0 + r1 * gnu
    # d g^nu / d tau = -nu g^(nu-1) (t/tau^2) u, written with the finite ratio
    # (t u)/(tau g) -> 1 as t -> 0 so that nu < 1 does not produce 0 * inf at onset.
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(g > 0, t_ms * u / (tau * g), 1.0)
        dlog = np.where(g > 0, np.log(np.where(g > 0, g, 1.0)), 0.0)
    cols = [np.ones_like(t_ms), gnu, -r1 * nu * gnu * ratio / tau]
    if richards:
        cols.append(r1 * gnu * dlog)
    return model, np.column_stack(cols)


def _fit_once(
    t_ms: NDArray,
    y: NDArray,
    w: NDArray,
    x0: NDArray,
    lower: NDArray,
    upper: NDArray,
    *,
    richards: bool,
    loss: str,
    f_scale: float,
) -> optimize.OptimizeResult:
    def fun(p: NDArray) -> NDArray:
        return (_model_and_jac(t_ms, p, richards)[0] - y) * w

    def jac(p: NDArray) -> NDArray:
        return _model_and_jac(t_ms, p, richards)[1] * w[:, None]

    x0 = np.clip(x0, lower + 1e-12 * np.abs(lower), upper - 1e-12 * np.abs(upper))
    return optimize.least_squares(
        fun,
        x0,
        jac=jac,
        bounds=(lower, upper),
        loss=loss,
        f_scale=f_scale,
        x_scale="jac",
        max_nfev=2000,
    )


def _initial_guess(t_ms: NDArray, y_smooth: NDArray) -> NDArray:
    r0 = float(y_smooth[0])
    r1 = max(float(y_smooth[-1] - y_smooth[0]), 1e-6)
    # time to 63 % of the observed rise; the observed rise underestimates R1 if the plateau
    # is not reached, which only makes the start conservative.
    target = r0 + (1.0 - np.exp(-1.0)) * r1
    above = np.nonzero(y_smooth >= target)[0]
    tau = float(t_ms[above[0]] - t_ms[0]) if above.size else float(t_ms[-1] - t_ms[0])
    return np.array([r0, r1, max(tau, 1e-3)])


def _smooth(y: NDArray) -> NDArray:
    # A 5-frame median removes isolated outlier frames before the polynomial smoother;
    # mirroring at the ends (without repeating the end frame) keeps an outlier in the
    # first or last frame from surviving the median.
    # Lazy: scipy.signal/ndimage/stats take ~1 s to import; closed-form callers skip it.
    from scipy import ndimage, signal

    med = ndimage.median_filter(y, size=5, mode="mirror") if y.size >= 5 else y
    win = min(11, y.size if y.size % 2 else y.size - 1)
    if win < 5:
        return med
    return signal.savgol_filter(med, win, 2, mode="interp")


def _smooth_in_time(t_ms: NDArray, y: NDArray, frame_ms: float) -> NDArray:
    """:func:`_smooth` on the frame clock: across gaps (undetected frames) the series is
    first interpolated onto the regular frame grid, so that a filter counting samples does
    not read a gap's jump as one frame's step (which it would smooth into a false dip)."""
    steps = np.diff(t_ms) / frame_ms
    if np.all(np.abs(steps - 1.0) < 0.01):
        return _smooth(y)
    grid = t_ms[0] + frame_ms * np.arange(int(round((t_ms[-1] - t_ms[0]) / frame_ms)) + 1)
    return np.interp(t_ms, grid, _smooth(np.interp(grid, t_ms, y)))


def _start(t_ms: NDArray, y: NDArray, frame_ms: float) -> tuple[NDArray, ...]:
    """Smoothed series, initial guess and parameter bounds (r0_mm, r1_mm, tau_ms)."""
    y_s = _smooth_in_time(t_ms, y, frame_ms)
    span = float(np.max(y) - np.min(y))
    lower = np.array([0.0, 0.0, 0.05 * frame_ms])
    upper = np.array([np.max(y) + span, 50.0 * max(span, np.max(y)), 50.0 * (t_ms[-1] - t_ms[0])])
    return y_s, _initial_guess(t_ms, y_s), lower, upper


def _robust_exponential(
    t_ms: NDArray,
    y: NDArray,
    w: NDArray,
    x0: NDArray,
    bounds: tuple[NDArray, NDArray],
    sigma: float,
    w_med: float,
) -> tuple[optimize.OptimizeResult, float]:
    """Robust fit of eq. 12 and the MAD noise sd of its residuals (sigma if degenerate)."""
    res = _fit_once(t_ms, y, w, x0, *bounds, richards=False, loss="soft_l1", f_scale=sigma * w_med)
    sd = _mad_sd((y - _model_and_jac(t_ms, res.x, False)[0]) * w) / w_med
    return res, (sd if np.isfinite(sd) and sd > 0 else sigma)


def _weighted_series(
    time_s: ArrayLike, r_eff_mm: ArrayLike, sigma_mm: float | ArrayLike | None
) -> tuple[NDArray, NDArray, NDArray]:
    """Finite (time, radius) rows and their relative weights ``1/sigma`` (ones by default)."""
    t_s, y = _as_series(time_s, r_eff_mm, "r_eff_mm")
    if sigma_mm is None:
        return t_s, y, np.ones_like(y)
    sig = np.broadcast_to(np.asarray(sigma_mm, dtype=float), np.shape(r_eff_mm))
    if np.any(~np.isfinite(sig)) or np.any(sig <= 0):
        raise ValueError("sigma_mm must be finite and > 0")
    # the same row filter as _as_series applies to the weights
    keep = np.isfinite(np.asarray(time_s, float)) & np.isfinite(np.asarray(r_eff_mm, float))
    return t_s, y, 1.0 / sig[keep]


@dataclass
class _GrowthWindowFit:
    """State of the growth fit after the noise estimate and the collapse trim."""

    t_ms: NDArray
    y: NDArray
    w: NDArray
    lower: NDArray
    upper: NDArray
    robust: optimize.OptimizeResult
    sigma: float
    w_med: float
    rise: float
    drawdown: float
    n_trim: int


def _noise_and_collapse(
    t_ms: NDArray,
    y: NDArray,
    w: NDArray,
    frame_ms: float,
    *,
    outlier_k: float,
    min_points: int,
    max_collapse_frames: int,
) -> _GrowthWindowFit:
    """Noise sd from a first robust fit, then the trailing collapse frames trimmed."""
    # Noise: the local-cubic estimate is only a start (outlier frames spread into the
    # residuals of their neighbours); the MAD of a first robust fit's residuals replaces it.
    y_s, x0, lower, upper = _start(t_ms, y, frame_ms)
    sigma = noise_sd(y)
    if not np.isfinite(sigma) or sigma <= 0:
        sigma = max(1e-6, 1e-3 * float(np.ptp(y)))
    w_med = float(np.median(w))
    robust, sigma = _robust_exponential(t_ms, y, w, x0, (lower, upper), sigma, w_med)
    rise = float(np.max(y_s) - y_s[0])

    # The frames that start the collapse (the bubble shrinks within 1-2 frames at 240 fps
    # and may still be detected) end the growth window: trailing frames far below the
    # growth law are trimmed, at most max_collapse_frames of them.
    n = y.size
    model = _model_and_jac(t_ms, robust.x, False)[0]
    cut = max(outlier_k * sigma, 0.05 * rise)
    n_trim = 0
    while n_trim < min(max_collapse_frames, n - min_points) and (
        y[n - 1 - n_trim] - model[n - 1 - n_trim] < -cut
    ):
        n_trim += 1
    if n_trim:
        t_ms, y, w = t_ms[:-n_trim], y[:-n_trim], w[:-n_trim]
        y_s, _, lower, upper = _start(t_ms, y, frame_ms)
        robust, sigma = _robust_exponential(t_ms, y, w, robust.x, (lower, upper), sigma, w_med)
        rise = float(np.max(y_s) - y_s[0])
    drawdown = float(np.max(np.maximum.accumulate(y_s) - y_s))
    return _GrowthWindowFit(t_ms, y, w, lower, upper, robust, sigma, w_med, rise, drawdown, n_trim)


def _growth_refusal(g: _GrowthWindowFit, monotonic_k: float) -> str:
    """Reason the series is not a growth curve at all (no rise, or non-monotonic); "" if it is."""
    if g.rise <= monotonic_k * g.sigma:
        return (
            f"radius does not grow: rise {g.rise:.4g} mm is within {monotonic_k:g} noise sd "
            f"({g.sigma:.2g} mm)"
        )
    if g.drawdown > max(monotonic_k * g.sigma, 0.05 * g.rise):
        return (
            f"non-monotonic growth: smoothed radius falls {g.drawdown:.3g} mm below its running "
            f"maximum (noise sd {g.sigma:.2g} mm, rise {g.rise:.3g} mm); check the growth window"
        )
    return ""


def _richards_bounds(lower: NDArray, upper: NDArray) -> tuple[NDArray, NDArray]:
    return np.append(lower, 0.2), np.append(upper, 5.0)


def _robust_laws(g: _GrowthWindowFit, use_richards: bool) -> tuple[dict, dict]:
    """Robust (soft_l1) fits of each law: parameters and costs keyed by law name."""
    f_scale = g.sigma * g.w_med
    robust = _fit_once(
        g.t_ms,
        g.y,
        g.w,
        g.robust.x,
        g.lower,
        g.upper,
        richards=False,
        loss="soft_l1",
        f_scale=f_scale,
    )
    robust_x = {"exponential": robust.x}
    robust_cost = {"exponential": robust.cost}
    if use_richards:
        rr = _fit_once(
            g.t_ms,
            g.y,
            g.w,
            np.append(robust.x, 1.0),
            *_richards_bounds(g.lower, g.upper),
            richards=True,
            loss="soft_l1",
            f_scale=f_scale,
        )
        robust_x["richards"], robust_cost["richards"] = rr.x, rr.cost
    return robust_x, robust_cost


def _inlier_mask(g: _GrowthWindowFit, robust_x: dict, robust_cost: dict, outlier_k: float):
    """Frames within ``outlier_k`` MAD sd of the robust fit of the better-fitting law."""
    # Outliers are judged against the robust fit of the better-fitting law, so that a
    # misfitting exponential (data that need Richards) does not hide them; both laws are
    # then refitted on the same inliers so that their AICc values are comparable.
    ref = min(robust_cost, key=robust_cost.get)
    resid_robust = (g.y - _model_and_jac(g.t_ms, robust_x[ref], ref == "richards")[0]) * g.w
    sd_robust = _mad_sd(resid_robust) or g.sigma * g.w_med
    return np.abs(resid_robust) <= outlier_k * sd_robust


def _final_fits(
    g: _GrowthWindowFit, inlier: NDArray, robust_x: dict, richards_delta_aicc: float
) -> tuple[str, dict, dict]:
    """Least-squares fit of each law on the inliers, their AICc, and the law chosen."""
    ti, yi, wi = g.t_ms[inlier], g.y[inlier], g.w[inlier]
    fits: dict[str, optimize.OptimizeResult] = {}
    fits["exponential"] = _fit_once(
        ti,
        yi,
        wi,
        robust_x["exponential"],
        g.lower,
        g.upper,
        richards=False,
        loss="linear",
        f_scale=1.0,
    )
    aic = {"exponential": _aicc(float(np.sum(fits["exponential"].fun ** 2)), ti.size, 3)}
    if "richards" in robust_x:
        fits["richards"] = _fit_once(
            ti,
            yi,
            wi,
            robust_x["richards"],
            *_richards_bounds(g.lower, g.upper),
            richards=True,
            loss="linear",
            f_scale=1.0,
        )
        aic["richards"] = _aicc(float(np.sum(fits["richards"].fun ** 2)), ti.size, 4)
    law = "exponential"
    if "richards" in aic and aic["exponential"] - aic["richards"] > richards_delta_aicc:
        law = "richards"
    return law, fits, aic


def _standard_errors(
    ti: NDArray, wi: NDArray, best: optimize.OptimizeResult, names: list[str], richards: bool
) -> tuple[dict, dict]:
    """Standard errors ``s^2 (J^T J)^-1`` and 95 % t intervals, keyed by parameter name."""
    params = best.x
    jac = _model_and_jac(ti, params, richards)[1] * wi[:, None]
    cov = _covariance(jac, best.fun)
    se: dict = {}
    ci: dict = {}
    if cov is not None and np.all(np.diag(cov) >= 0):
        # Lazy: scipy.signal/ndimage/stats take ~1 s to import; closed-form callers skip it.
        from scipy import stats

        tq = float(stats.t.ppf(0.975, ti.size - len(names)))
        for i, name in enumerate(names):
            s = float(np.sqrt(cov[i, i]))
            se[name] = s
            ci[name] = (float(params[i] - tq * s), float(params[i] + tq * s))
    return se, ci


def _fit_refusal(
    best: optimize.OptimizeResult,
    names: list[str],
    bounds: tuple[NDArray, NDArray],
    se: dict,
    ci: dict,
    window_ms: float,
    *,
    min_window_tau: float,
    max_tau_rel_ci: float,
) -> str:
    """Reason the final fit is not trustworthy (solver, bound, plateau, tau); "" if it is."""
    params = best.x
    # Within 1e-6 of the bound's own interval (of the value where a bound is infinite): a
    # relative tolerance alone is zero at the zero bounds of r0 and r1, where a fit
    # extrapolating below its first measured frame (first growth frames unmeasured) ends
    # at r0 ~ 1e-13 mm.
    on_bound = [
        nm
        for nm, p, lo_, hi_ in zip(names, params, *bounds, strict=True)
        if min(p - lo_, hi_ - p)
        <= 1e-6 * (hi_ - lo_ if np.isfinite(hi_ - lo_) else max(abs(p), 1e-12))
    ]
    tau = float(params[2])
    if not best.success:
        return f"growth fit did not converge: {best.message}"
    if on_bound:
        return f"growth fit parameter(s) on a bound: {', '.join(on_bound)}"
    if not se:
        return "growth fit covariance is singular: parameters not determined"
    if window_ms < min_window_tau * tau:
        return (
            f"plateau not reached: window {window_ms:.1f} ms < {min_window_tau:g} tau "
            f"(tau = {tau:.1f} ms)"
        )
    if (ci["tau_ms"][1] - tau) > max_tau_rel_ci * tau:
        return (
            f"tau not determined: 95 % interval {ci['tau_ms'][0]:.1f}-{ci['tau_ms'][1]:.1f} ms "
            f"for tau = {tau:.1f} ms"
        )
    return ""


def _assemble_fit(
    g: _GrowthWindowFit,
    inlier: NDArray,
    law: str,
    fits: dict,
    aic: dict,
    t_full_ms: NDArray,
    y_full: NDArray,
    *,
    min_window_tau: float,
    max_tau_rel_ci: float,
) -> GrowthFit:
    """The chosen law's fit as a GrowthFit: residuals, r2, standard errors, refusal."""
    best = fits[law]
    richards = law == "richards"
    names = ["r0_mm", "r1_mm", "tau_ms"] + (["nu"] if richards else [])
    params = best.x
    ti, yi, wi = g.t_ms[inlier], g.y[inlier], g.w[inlier]
    residuals = y_full - _model_and_jac(t_full_ms, params, richards)[0]
    resid_in = residuals[: g.y.size][inlier]
    rss = float(resid_in @ resid_in)
    tss = float(np.sum((yi - yi.mean()) ** 2))
    se, ci = _standard_errors(ti, wi, best, names, richards)
    bounds = _richards_bounds(g.lower, g.upper) if richards else (g.lower, g.upper)
    reason = _fit_refusal(
        best,
        names,
        bounds,
        se,
        ci,
        float(g.t_ms[-1] - g.t_ms[0]),
        min_window_tau=min_window_tau,
        max_tau_rel_ci=max_tau_rel_ci,
    )
    return GrowthFit(
        ok=not reason,
        reason=reason,
        law=law,
        r0_mm=float(params[0]),
        r1_mm=float(params[1]),
        tau_ms=float(params[2]),
        nu=float(params[3]) if richards else None,
        se=se,
        ci95=ci,
        r2=float(1.0 - rss / tss if tss > 0 else float("nan")),
        rmse_mm=float(np.sqrt(rss / yi.size)),
        n_points=int(ti.size),
        n_outliers=int(g.y.size - ti.size),
        n_collapse_trimmed=g.n_trim,
        t_end_s=float(ms_to_s(g.t_ms[-1])),
        aic=aic,
        residuals_mm=residuals,
    )


# Long by its 9 documented options; the body is 9 named steps.
def fit_growth(
    time_s: ArrayLike,
    r_eff_mm: ArrayLike,
    *,
    min_points: int = 8,
    sigma_mm: float | ArrayLike | None = None,
    allow_richards: bool = True,
    richards_delta_aicc: float = 10.0,
    outlier_k: float = 4.0,
    min_window_tau: float = 1.5,
    max_tau_rel_ci: float = 0.5,
    monotonic_k: float = 4.0,
    max_collapse_frames: int = 3,
) -> GrowthFit:
    """Fit the growth law (eq. 12) to an effective-radius series.

    Parameters
    ----------
    time_s : array_like
        Growth time of each frame, s (t = 0 at onset). Non-finite rows are dropped; the
        frames need not be evenly spaced (undetected frames leave gaps).
    r_eff_mm : array_like
        Effective radius ``2A/P`` (eq. 11), mm; NaN for undetected frames.
    min_points : int, optional
        Fewest finite frames accepted.
    sigma_mm : float or array_like, optional
        Per-frame radius uncertainty, mm, used as relative weights ``1/sigma``. Standard
        errors are always scaled by the residual variance.
    allow_richards : bool, optional
        Try the Richards law and use it when AICc is lower by more than
        ``richards_delta_aicc``.
    outlier_k : float, optional
        Frames whose robust-fit residual exceeds ``outlier_k`` noise sd are excluded from
        the final least-squares pass.
    min_window_tau : float, optional
        Shortest observed window accepted, in units of the fitted tau.
    max_tau_rel_ci : float, optional
        Largest accepted half-width of tau's 95 % interval relative to tau.
    monotonic_k : float, optional
        The smoothed radius may fall below its running maximum by at most ``monotonic_k``
        noise sd (and 5 % of the rise) before the series counts as non-monotonic.
    max_collapse_frames : int, optional
        At most this many trailing frames that lie more than ``outlier_k`` noise sd (and
        5 % of the rise) below the robust growth-law fit are taken as the start of the
        collapse and removed from the growth window (``GrowthFit.n_collapse_trimmed``).

    Returns
    -------
    GrowthFit
        See the class. ``ok=False`` carries the reason (too few frames, non-monotonic,
        plateau not reached, tau undetermined, parameter on a bound, solver failure).

    Notes
    -----
    Eq. 12, 13 of the paper; the procedure is described in the module docstring. The
    steps: noise and collapse trim (:func:`_noise_and_collapse`), growth checks, robust
    fits of both laws, outlier mask, least squares on the inliers and the choice of law,
    standard errors, refusal checks.
    """
    if min_points < 4:
        raise ValueError(f"min_points must be >= 4 (3 parameters + noise), got {min_points}")
    t_s, y_full, w_all = _weighted_series(time_s, r_eff_mm, sigma_mm)
    if y_full.size < min_points:
        return GrowthFit(
            False, f"too few detected frames for a growth fit ({y_full.size} < {min_points})"
        )
    t_full_ms = s_to_ms(t_s)
    frame_ms = float(np.median(np.diff(t_full_ms)))
    g = _noise_and_collapse(
        t_full_ms,
        y_full,
        w_all,
        frame_ms,
        outlier_k=outlier_k,
        min_points=min_points,
        max_collapse_frames=max_collapse_frames,
    )
    reason = _growth_refusal(g, monotonic_k)
    if reason:
        return GrowthFit(False, reason)
    robust_x, robust_cost = _robust_laws(g, allow_richards and g.y.size > 6)
    inlier = _inlier_mask(g, robust_x, robust_cost, outlier_k)
    if inlier.sum() < min_points:
        return GrowthFit(False, f"too few inlier frames ({inlier.sum()} < {min_points})")
    law, fits, aic = _final_fits(g, inlier, robust_x, richards_delta_aicc)
    return _assemble_fit(
        g,
        inlier,
        law,
        fits,
        aic,
        t_full_ms,
        y_full,
        min_window_tau=min_window_tau,
        max_tau_rel_ci=max_tau_rel_ci,
    )


# --------------------------------------------------------------------------- GVG


def gvg_min_ms(r0_mm: float, r1_mm: float, tau_ms: float, *, nu: float = 1.0) -> float:
    """Time of the GVG minimum of the growth law, ms.

    Parameters
    ----------
    r0_mm, r1_mm, tau_ms : float
        Growth-law constants (eq. 12).
    nu : float, optional
        Richards exponent; for nu != 1 the minimum is found numerically on [0, 20 tau].

    Returns
    -------
    float
        ``t* = tau ln(5 R1 / (R0 + R1))`` for eq. 12; NaN when ``5 R1 <= R0 + R1`` (the
        minimum would lie at or before onset) or the constants are not finite.

    Notes
    -----
    GVG is the left side of eq. 14, ``R Rddot + 1.5 Rdot^2``. With u = exp(-t/tau),
    ``GVG = (R1/tau^2) u (2.5 R1 u - (R0 + R1))``; d/du = 0 gives ``u* = (R0+R1)/(5 R1)``.
    """
    vals = np.array([r0_mm, r1_mm, tau_ms], dtype=float)
    if not np.all(np.isfinite(vals)) or tau_ms <= 0:
        return float("nan")
    if nu == 1.0:
        arg = 5.0 * r1_mm / (r0_mm + r1_mm)
        return float(tau_ms * np.log(arg)) if arg > 1.0 else float("nan")
    t_grid = ms_to_s(np.linspace(0.0, 20.0 * tau_ms, 4001)[1:])
    g = gvg_series(t_grid, r0_mm, r1_mm, tau_ms, nu=nu)
    i = int(np.nanargmin(g))
    if i == 0 or i == g.size - 1:
        return float("nan")
    res = optimize.minimize_scalar(
        lambda ts: float(gvg_series(np.array([ts]), r0_mm, r1_mm, tau_ms, nu=nu)[0]),
        bounds=(t_grid[i - 1], t_grid[i + 1]),
        method="bounded",
        options={"xatol": 1e-9},
    )
    return float(s_to_ms(res.x))


def gvg_series(
    time_s: ArrayLike, r0_mm: float, r1_mm: float, tau_ms: float, *, nu: float = 1.0
) -> NDArray[np.float64]:
    """Growth velocity gradient ``R Rddot + 1.5 Rdot^2`` of the growth law, m^2/s^2.

    Parameters
    ----------
    time_s : array_like
        Growth time, s.
    r0_mm, r1_mm, tau_ms : float
        Growth-law constants; ``nu`` the Richards exponent (1 = eq. 12).

    Returns
    -------
    ndarray
        GVG, m^2/s^2 (mm -> m conversion applied).

    Notes
    -----
    Inertial side of eq. 14 with eq. 12, 13.
    """
    r = mm_to_m(growth_law_mm(time_s, r0_mm, r1_mm, tau_ms, nu=nu))
    v = mm_to_m(growth_velocity_mm_s(time_s, r0_mm, r1_mm, tau_ms, nu=nu))
    a = mm_to_m(growth_accel_mm_s2(time_s, r0_mm, r1_mm, tau_ms, nu=nu))
    return r * a + 1.5 * v**2


@dataclass(frozen=True, eq=False)
class GVGFromData:
    """Result of :func:`gvg_from_data`.

    Attributes
    ----------
    ok, reason : bool, str
        False when the series is too short/uneven or the minimum sits at a window edge.
    time_s : ndarray
        Times of the evaluated frames, s.
    gvg_m2_s2 : ndarray
        ``R Rddot + 1.5 Rdot^2`` from Savitzky-Golay derivatives, m^2/s^2.
    t_min_ms : float
        Time of the GVG minimum (parabolic interpolation between frames), ms.
    gvg_min_m2_s2 : float
        GVG at that frame, m^2/s^2.
    window_frames, polyorder : int
        Savitzky-Golay settings used.
    """

    ok: bool
    reason: str
    time_s: NDArray = field(default_factory=lambda: np.empty(0))
    gvg_m2_s2: NDArray = field(default_factory=lambda: np.empty(0))
    t_min_ms: float = float("nan")
    gvg_min_m2_s2: float = float("nan")
    window_frames: int = 0
    polyorder: int = 0


def gvg_from_data(
    time_s: ArrayLike, r_mm: ArrayLike, *, window_frames: int = 15, polyorder: int = 3
) -> GVGFromData:
    """GVG from measured radii via Savitzky-Golay derivatives, and the time of its minimum.

    Parameters
    ----------
    time_s : array_like
        Growth time, s, evenly spaced (one frame apart; gaps from undetected frames are
        refused).
    r_mm : array_like
        Radius, mm.
    window_frames, polyorder : int, optional
        Savitzky-Golay window (odd, frames) and polynomial order. The second derivative
        amplifies noise by ~1/dt^2, so the window trades resolution (the GVG minimum of
        the E gels is ~8 frames from onset) against noise.

    Returns
    -------
    GVGFromData

    Notes
    -----
    Model-free counterpart of :func:`gvg_series` (eq. 14, inertial side).
    """
    t, r = _as_series(time_s, r_mm, "r_mm")
    if window_frames % 2 == 0 or window_frames <= polyorder:
        raise ValueError(
            f"window_frames must be odd and > polyorder, got {window_frames}, {polyorder}"
        )
    if t.size < window_frames:
        return GVGFromData(False, f"too few frames ({t.size} < window {window_frames})")
    dt = np.diff(t)
    step = float(np.median(dt))
    if np.any(np.abs(dt - step) > 0.01 * step):
        return GVGFromData(False, "frames are not evenly spaced (missing detections?)")
    r_m = mm_to_m(r)
    # Lazy: scipy.signal/ndimage/stats take ~1 s to import; closed-form callers skip it.
    from scipy import signal

    rs = signal.savgol_filter(r_m, window_frames, polyorder, mode="interp")
    v = signal.savgol_filter(r_m, window_frames, polyorder, deriv=1, delta=step, mode="interp")
    a = signal.savgol_filter(r_m, window_frames, polyorder, deriv=2, delta=step, mode="interp")
    gvg = rs * a + 1.5 * v**2
    i = int(np.argmin(gvg))
    common = {"time_s": t, "gvg_m2_s2": gvg, "window_frames": window_frames, "polyorder": polyorder}
    if i == 0 or i == gvg.size - 1:
        return GVGFromData(False, "GVG minimum at the edge of the window", **common)
    g0, g1, g2 = gvg[i - 1 : i + 2]
    denom = g0 - 2.0 * g1 + g2
    shift = 0.5 * (g0 - g2) / denom if denom > 0 else 0.0
    t_min = s_to_ms(t[i] + np.clip(shift, -0.5, 0.5) * step)
    return GVGFromData(True, "", t_min_ms=float(t_min), gvg_min_m2_s2=float(g1), **common)
