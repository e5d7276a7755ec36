"""Oracle bounds for the AR-minimum time: what no model-free estimator can beat.

* ``oracle_fit``: least squares of the TRUE parametric family of ``turn_families``
  (started at the true parameters; soft-L1 loss when the family carries glitches), the
  turn taken as the argmin of the fitted curve. An estimator that is told the curve
  family; its errors are noise only.
* ``crb_sd``: the Cramér-Rao bound on the argmin time for the same family, per unit AR
  noise sd: ``sd(t*) = sigma sqrt(g^T (J^T J)^-1 g)``, ``J`` the model's Jacobian in its
  parameters at the truth on the observed frames, ``g = d t* / d theta`` (numerical; the
  pseudo-inverse where the parameters are not all identifiable, as a drift on a cubic). It
  scales with sigma, so the noise at which its p95 reaches 1 frame follows from one number
  per curve.

Times in ms (the families' clock).
"""

from __future__ import annotations

import numpy as np
from scipy import optimize, special


def _argmin(model, theta, lo: float, hi: float, guess: float) -> float:
    grid = np.linspace(lo, hi, max(int((hi - lo) / 0.05) + 1, 3))
    i = int(np.argmin(model(grid, theta)))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = optimize.minimize_scalar(
        lambda x: float(model(np.array([x]), theta)[0]), bounds=(a, b), method="bounded",
        options={"xatol": 1e-10},
    )  # fmt: skip
    return float(res.x)


def _jac(model, t, theta):
    cols = []
    for k in range(theta.size):
        h = 1e-6 * abs(theta[k]) if theta[k] != 0 else 1e-10
        up, dn = theta.copy(), theta.copy()
        up[k] += h
        dn[k] -= h
        cols.append((model(t, up) - model(t, dn)) / (2 * h))
    return np.column_stack(cols)


def crb_sd(model, theta, t_ms: np.ndarray) -> float:
    """Cramér-Rao sd of the argmin time (ms) per unit noise sd, on the frames ``t_ms``."""
    lo, hi = float(t_ms[0]), float(t_ms[-1])
    t0 = _argmin(model, theta, lo, hi, 0.0)
    j = _jac(model, t_ms, theta)
    scale = np.linalg.norm(j, axis=0)  # columns differ by orders of magnitude
    # Pseudo-inverse: a drift on a polynomial base is not identifiable apart from the
    # base's own terms (a cubic plus a line has 5 parameters for 4 coefficients), but the
    # argmin, a function of the curve, is; its gradient lies in the identifiable span.
    # (The plain inverse gave 60-50000 frames on the drift families.)
    cov = np.linalg.pinv((j / scale).T @ (j / scale), rcond=1e-9) / np.outer(scale, scale)
    g = np.empty(theta.size)
    for k in range(theta.size):
        h = 1e-5 * abs(theta[k]) if theta[k] != 0 else 1e-9
        up, dn = theta.copy(), theta.copy()
        up[k] += h
        dn[k] -= h
        g[k] = (_argmin(model, up, lo, hi, t0) - _argmin(model, dn, lo, hi, t0)) / (2 * h)
    return float(np.sqrt(max(g @ cov @ g, 0.0)))


def oracle_fit(model, theta, t_ms: np.ndarray, ar: np.ndarray, noise: float, robust: bool):
    """Turn time (ms) from a least-squares fit of the true family, started at the truth."""
    res = optimize.least_squares(
        lambda th: model(t_ms, th) - ar, theta, x_scale="jac",
        loss="soft_l1" if robust else "linear", f_scale=noise,
    )  # fmt: skip
    return _argmin(model, res.x, float(t_ms[0]), float(t_ms[-1]), 0.0)


def mixture_p95(sds: np.ndarray) -> float:
    """p95 of |e| when each curve's error is N(0, sd_i): solves mean P(|e_i| > x) = 0.05."""
    sds = np.asarray(sds, float)
    sds = sds[np.isfinite(sds) & (sds > 0)]
    if not sds.size:
        return float("nan")

    def excess(x):
        return float(np.mean(special.erfc(x / (np.sqrt(2.0) * sds)))) - 0.05

    return float(optimize.brentq(excess, 0.0, 10.0 * sds.max()))
