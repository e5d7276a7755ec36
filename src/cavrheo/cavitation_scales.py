"""Characteristic scales of a cavitation bubble: the Deborah number and the minimum
radius R_min (eq. 2).

Units: radii in mm at the interface (as in the frame tables and the growth fit); R_min
is computed in SI and returned in mm.

Deborah number.  ``De = tau2 / (R / Rdot)`` with tau2 the slow Prony time; the workflow
evaluates R and Rdot from the growth law (:mod:`cavrheo.growth`) at the AR turn (E: the
minimum; VE: the time AR becomes constant, see :func:`cavrheo.aspect_turn.ar_turn`).

R_min (eq. 2).  See :func:`solve_x_log_x` and :func:`r_min_ratio`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from cavrheo.units import mm_to_m

__all__ = ["deborah", "r_min_mm", "r_min_ratio", "solve_x_log_x"]


def deborah(tau2_s: float, r_mm: ArrayLike, rdot_mm_s: ArrayLike) -> NDArray[np.float64] | float:
    """Deborah number ``De = tau2 / (R / Rdot)``.

    Parameters
    ----------
    tau2_s : float
        Slow Prony relaxation time (Table 2's tau2), s.
    r_mm : array_like
        Bubble radius, mm (> 0).
    rdot_mm_s : array_like
        Radial velocity, mm/s.

    Returns
    -------
    float or ndarray
        De (dimensionless); a float for scalar input.

    Notes
    -----
    As defined in the paper's results (Fig. 6). The workflow evaluates R and Rdot from
    the growth law at the AR turn (E gels) or where AR becomes constant (VE gels).
    """
    if not np.isfinite(tau2_s) or tau2_s <= 0:
        raise ValueError(f"tau2_s must be finite and > 0, got {tau2_s}")
    r = np.asarray(r_mm, dtype=float)
    v = np.asarray(rdot_mm_s, dtype=float)
    if np.any(r <= 0):
        raise ValueError("r_mm must be > 0")
    de = tau2_s * v / r
    return float(de) if de.ndim == 0 else de


# --------------------------------------------------------------------------- R_min


def _root_from_omega(omega: float, ratio: float, c_over_a: float) -> float:
    """x = exp(omega - c/a) = (-b/a) / omega, whichever form is accurate.

    For |omega| > 1 the quotient avoids the cancellation of omega against a large c/a;
    for |omega| <= 1 (omega may underflow to 0) the exponential has no cancellation.
    """
    if abs(omega) > 1.0:
        return ratio / omega
    return float(np.exp(omega - c_over_a))


def solve_x_log_x(a: float, b: float, c: float, *, branch: int = 0) -> float:
    """Positive real root x of ``a x ln x + c x + b = 0`` through the Wright omega function.

    Parameters
    ----------
    a, b, c : float
        Coefficients; ``a != 0``.
    branch : {0, -1}, optional
        Lambert-W branch when two real roots exist (only if ``-b/a < 0``); 0 gives the
        larger root. Ignored when the root is unique.

    Returns
    -------
    float
        The root; NaN when no real root exists (``-b/a < 0`` and
        ``-(b/a) exp(c/a) < -1/e``) or it overflows.

    Notes
    -----
    With x = e^y: ``e^y (a y + c) = -b``. Put z = y + c/a: ``z e^z = -(b/a) e^{c/a}``, so
    ``z = W(-(b/a) e^{c/a}) = omega(ln(-b/a) + c/a)`` and ``x = exp(omega - c/a)``, which
    is eq. 2, ``R_min/R0 = exp(W(log(-B/A) + C/A)) / exp(C/A)``, W there being the Wright
    omega ``omega(z) = W(e^z)``. Working with omega of ln(...) avoids overflowing
    ``e^{c/a}``. Since ``omega + ln(omega) = z`` exactly, ``omega - c/a = ln(-b/a) -
    ln(omega)``, i.e. ``x = (-b/a) / omega`` too; that form is evaluated for |omega| > 1,
    because ``exp(omega - c/a)`` loses digits to cancellation when c/a is large, and the
    exponential form otherwise (omega may underflow to 0).
    For ``-b/a > 0`` the argument of W is positive and the principal branch is the only
    real one, so the root is unique. For ``-b/a < 0``, ``ln(-b/a) = ln|b/a| +- i pi``;
    ``omega(z + i pi)`` and ``omega(z - i pi)`` are then W_0 and W_-1 of the negative
    argument (which sign gives which is a convention of the implementation, so the two are
    told apart by value, W_0 >= -1), real iff the argument is >= -1/e.
    For b = 0: x = exp(-c/a).
    """
    if not np.isfinite(a) or a == 0 or not np.isfinite(b) or not np.isfinite(c):
        raise ValueError(f"need finite a != 0, b, c; got a={a}, b={b}, c={c}")
    if branch not in (0, -1):
        raise ValueError(f"branch must be 0 or -1, got {branch}")
    ratio = -b / a
    ca = c / a
    with np.errstate(over="ignore"):
        if ratio == 0:
            x = float(np.exp(-ca))
        elif ratio > 0:
            x = _root_from_omega(float(special.wrightomega(np.log(ratio) + ca)), ratio, ca)
        else:
            re = np.log(-ratio) + ca
            if re > -1.0:  # argument of W below -1/e: complex roots only
                return float("nan")
            # Which side of the cut (+i pi or -i pi) scipy maps to W_0 is a convention of
            # its implementation; W_0 >= -1 >= W_-1, so pick by value instead.
            pair = [special.wrightomega(complex(re, sgn * np.pi)) for sgn in (1.0, -1.0)]
            if any(abs(w.imag) > 1e-9 * max(1.0, abs(w.real)) for w in pair):
                return float("nan")
            reals = [w.real for w in pair]
            x = _root_from_omega(max(reals) if branch == 0 else min(reals), ratio, ca)
    return x if np.isfinite(x) and x > 0 else float("nan")


def r_min_ratio(
    *,
    mu_pa: float,
    density_kg_m3: float,
    delta_p_pa: float,
    surface_tension_n_m: float,
    r0_m: float,
    p_g0_pa: float = 101325.0,
) -> float:
    """Ratio ``R_min / R0`` of the minimum to the initial bubble radius (eq. 2).

    Parameters
    ----------
    mu_pa : float
        Shear modulus ``mu = 2 C10``, Pa (>= 0).
    density_kg_m3 : float
        Gel density, kg/m^3 (> 0).
    delta_p_pa : float
        Driving pressure difference across the bubble wall, Pa. The paper does not
        define it; the workflow passes the measured critical (gauge) pressure Pc, the
        pressure difference between bubble and far field when the bubble collapses.
    surface_tension_n_m : float
        Surface tension, N/m (>= 0).
    r0_m : float
        Initial radius R0, m (> 0), e.g. the fitted growth-law R0.
    p_g0_pa : float, optional
        Initial gas pressure in the bubble, Pa absolute (> 0). Default: atmospheric,
        101325 Pa, for a bubble of air injected from a line at ambient pressure.

    Returns
    -------
    float
        ``x = R_min / R0``, the root of ``A x ln x + C x + B = 0`` with ``A = p_G0/rho``,
        ``B = -mu/rho``, ``C = 2 dp/(3 rho) + 2 S/(rho R0) + 2 mu/(3 rho)``. With these
        signs (A > 0, -B/A >= 0) the root is real and unique (principal branch); NaN only
        if it overflows.

    Notes
    -----
    Eq. 2 via :func:`solve_x_log_x` (derivation there). The coefficients are the paper's
    (after Gaudron et al., ref. 39); we solve the equation they define. In the mu -> 0
    limit the root is ``exp(-C/A)``; the printed eq. 3, ``exp(A/C)``, contradicts eq. 2
    and is not used.
    """
    checks = {
        "mu_pa": (mu_pa, mu_pa >= 0),
        "density_kg_m3": (density_kg_m3, density_kg_m3 > 0),
        "surface_tension_n_m": (surface_tension_n_m, surface_tension_n_m >= 0),
        "r0_m": (r0_m, r0_m > 0),
        "p_g0_pa": (p_g0_pa, p_g0_pa > 0),
        "delta_p_pa": (delta_p_pa, True),
    }
    for name, (value, good) in checks.items():
        if not np.isfinite(value) or not good:
            raise ValueError(f"{name} out of range: {value}")
    a = p_g0_pa / density_kg_m3
    b = -mu_pa / density_kg_m3
    c = (
        2.0 * delta_p_pa / (3.0 * density_kg_m3)
        + 2.0 * surface_tension_n_m / (density_kg_m3 * r0_m)
        + 2.0 * mu_pa / (3.0 * density_kg_m3)
    )
    return solve_x_log_x(a, b, c)


def r_min_mm(
    *,
    r0_mm: float,
    mu_pa: float,
    density_kg_m3: float,
    delta_p_pa: float,
    surface_tension_n_m: float,
    p_g0_pa: float = 101325.0,
) -> float:
    """Minimum bubble radius R_min (eq. 2), mm.

    Parameters are those of :func:`r_min_ratio`, with the initial radius ``r0_mm`` in mm
    (converted to m for the surface term).

    Returns
    -------
    float
        ``R0 * r_min_ratio(...)``, mm; NaN when eq. 2 has no real solution.
    """
    return r0_mm * r_min_ratio(
        mu_pa=mu_pa,
        density_kg_m3=density_kg_m3,
        delta_p_pa=delta_p_pa,
        surface_tension_n_m=surface_tension_n_m,
        r0_m=mm_to_m(r0_mm),
        p_g0_pa=p_g0_pa,
    )
