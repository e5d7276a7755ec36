"""Sample times of a steady logger from its stamps (numpy only: cheap to import).

A logger samples at a steady rate and prints each line a variable time later, so each
stamp is off by the jitter while the index line through a window of stamps is good to
a fraction of it. Used by the pressure stage's collapse fit (:mod:`cavrheo.pressure`)
and the rheometry's growth window (:mod:`cavrheo.rheometry`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from cavrheo.robust import robust_sd
from cavrheo.units import s_to_ms

__all__ = ["stamp_jitter_s", "steady_times_s"]


def stamp_jitter_s(time_s: ArrayLike) -> float:
    """Clock jitter of a pressure log's stamps, s, measured in the log itself.

    A logger samples at a steady rate, so the sorted stamps of a short window lie on a
    line in the sample index; the scatter of the residuals is the stamp error, rounding
    to whole ticks included (uniform rounding alone is 0.29 ms). The scatter is the rms
    of the residuals within ``max(4 robust sd, 2 ticks)`` of their median (the tick: the
    smallest step between distinct stamps): a dropped line shifts the later indices by
    one and the trim leaves those out, while a MAD alone breaks down on integer stamps
    (a logger in step with the millisecond gives residuals of +-0.5 ms only, whose MAD
    can be 0; measured on the demo's stamps it gave 0.09-0.25 ms for a true 0.5-0.7).
    """
    t = np.sort(np.asarray(time_s, dtype=float))
    t = t[np.isfinite(t)]
    if t.size < 6:
        return 0.0
    index = np.arange(t.size, dtype=float)
    return _trimmed_scatter(t - np.polyval(np.polyfit(index, t, 1), index), t)


def steady_times_s(time_s: ArrayLike, *, max_steps: int = 3) -> tuple[np.ndarray, float, str]:
    """Sample times of a steady logger from its sorted stamps: the line in the index.

    The project's logger model (:mod:`cavrheo.pressure`): the ADC samples at a steady
    rate and the printed stamp is read a variable time later, so each stamp is off by the
    jitter (0.5-0.7 ms on the demo) while the index line through a window of n stamps is
    good to about ``2 s_t / sqrt(n)``. A dropped line (half-written) shifts the later
    indices by one: the split whose one-step index beats the plain line by 25 residual
    variances moves the later indices by one, up to ``max_steps`` times.

    Returns
    -------
    times : ndarray
        The line's times, in the input's (sorted) order; the stamps when refused.
    se : float
        Their standard error, s (``2 s_t / sqrt(n)``); NaN when refused.
    reason : str
        Why the line was refused (fewer than 12 stamps, no steady rate, a step left over,
        or scatter of a period or more: the order of the stamps is then not the order of
        the samples).
    """
    t = np.asarray(time_s, dtype=float)
    if t.size < 12 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        return t, math.nan, "fewer than 12 sorted stamps"
    index = np.arange(t.size, dtype=float)
    period = float(np.median(np.diff(t)))
    if not period > 0:
        period = float((t[-1] - t[0]) / (t.size - 1))
    if not period > 0:
        return t, math.nan, "no steady rate"

    def rss(x):
        c = np.polyfit(x, t, 1)
        return float(np.sum((t - np.polyval(c, x)) ** 2))

    for _ in range(max_steps + 1):
        base = rss(index)
        trials = [rss(index + (np.arange(t.size) >= m)) for m in range(2, t.size - 1)]
        k = int(np.argmin(trials))
        s2 = trials[k] / max(t.size - 3, 1)
        # one index step (a dropped line) must beat the plain line by 25 variances
        if not (base - trials[k]) > 25.0 * s2:
            break
        index[k + 2 :] += 1.0
    else:
        return t, math.nan, "steps left in the stamps after the dropped lines"
    coef = np.polyfit(index, t, 1)
    scatter = _trimmed_scatter(t - np.polyval(coef, index), t)
    if not scatter < coef[0]:
        return t, math.nan, f"stamp scatter {s_to_ms(scatter):.3g} ms >= the period"
    return np.polyval(coef, index), 2.0 * scatter / math.sqrt(t.size), ""


def _trimmed_scatter(resid: np.ndarray, stamps: np.ndarray) -> float:
    """rms of residuals within max(4 robust sd, 2 ticks) of their median (the tick: the
    smallest step between distinct stamps); :func:`stamp_jitter_s`."""
    resid = resid - np.median(resid)
    steps = np.diff(np.unique(stamps))
    tick = float(steps.min()) if steps.size else 0.0
    kept = resid[np.abs(resid) <= max(4.0 * robust_sd(resid), 2.0 * tick)]
    return float(np.sqrt(np.mean(kept**2))) if kept.size else 0.0
