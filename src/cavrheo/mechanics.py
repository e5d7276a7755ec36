"""Cavity-expansion mechanics: closed forms, 1D spherical FE, 2D axisymmetric FE.

Three levels, cheapest first, all driven by the measured cavity radius history R(t)
(in the workflow: the fitted growth law, eq. 12) prescribed on the cavity wall:

``closed_form``
    Incompressible neo-Hookean thick sphere (inner radius R0, outer radius B in the
    reference state; B = infinity allowed), Prony relaxation as a quasi-linear
    (hereditary) convolution of the elastic pressure, Kelvin-Voigt viscous stress.
``fe_1d``
    Spherically symmetric large-deformation FE, mixed u-p, nearly incompressible
    (``cavrheo.fe_cavity`` gives the formulation).
``fe_axisym``
    2D axisymmetric large-deformation FE of the gel cylinder (default 16 mm diameter x
    10 mm height, cavity at the centre, quarter section by symmetry, free outer faces),
    for spheroidal cavities of aspect ratio AR and the finite sample.

Closed forms (derived here, checked in ``verification_table``)
--------------------------------------------------------------
Incompressible radial motion ``r^3 = R^3 + a^3 - A^3``; hoop stretch ``lambda = r/R``,
radial stretch ``lambda^-2``; neo-Hookean ``sigma_theta - sigma_r = mu (lambda^2 -
lambda^-4)``. Radial equilibrium ``d sigma_r/dr + 2 (sigma_r - sigma_theta)/r = 0`` with a
traction-free outer face gives the cavity pressure ``p = int_a^b 2 (sigma_theta -
sigma_r) dr/r``. From ``lambda^3 - 1 = (a^3 - A^3)/R^3``, ``dr/r = -d lambda / (lambda
(lambda^3 - 1))``, so

    p = int_{lambda_b}^{lambda_a} 2 mu (lambda^6 - 1) / (lambda^5 (lambda^3 - 1)) d lambda
      = int_{lambda_b}^{lambda_a} 2 mu (lambda^-2 + lambda^-5) d lambda
      = 2 mu [1/lambda_b + 1/(4 lambda_b^4) - 1/lambda_a - 1/(4 lambda_a^4)],

``lambda_b^3 = 1 + (lambda_a^3 - 1) (A/B)^3``: the integrand of physics.md is right. As
B -> infinity, lambda_b -> 1 and p -> mu/2 (5 - 4/lambda_a - 1/lambda_a^4), the paper's
eq. 15 elastic term. The Kelvin-Voigt dashpot (Cauchy ``2 eta D``) adds
``4 eta adot/a (1 - a^3/b^3)``, ``b^3 = B^3 + a^3 - A^3``: the paper's ``4 eta Rdot/R``
for B -> infinity. Uniaxial compression (Table S1 scene) is homogeneous:
nominal stress ``2 C10 (lambda - 1/lambda^2)``, tension positive.

Conventions
-----------
- SI throughout (m, s, Pa). ``Material.mu_pa`` is the *instantaneous* shear modulus
  (``mu = 2 C10``, ``E0 = 3 mu = 6 C10``); the Prony weights relax it, eq. 9.
- Wall stress: the cavity pressure that the prescribed motion needs, split into an
  elastic (hyperelastic + Prony) and a viscous share; for spheroids the
  volume-work-equivalent mean normal stress (see ``cavrheo.fe_cavity``).
- The reference (stress-free) state is the first sample: a cavity of volume-equivalent
  radius ``R0 = radius_m[0]``, stretch = R/R0. ``radius_m`` is the volume-equivalent
  radius; ``aspect_ratio`` (major/minor >= 1) makes the cavity a prolate spheroid about
  the cylinder axis and only enters ``fe_axisym``, whose stress-free cavity already has
  ``aspect_ratio[0]`` (a bubble first seen slightly elongated is not forced round).
- Model choice (``level="auto"``): the closed form against the full ``fe_1d`` history
  gives the closed form's error against ``fe_1d``; a coarse ``fe_axisym`` against
  ``fe_1d``, both on a sub-sampled history, estimates ``fe_1d``'s error against
  ``fe_axisym``. A level's estimated error is the
  sum of the steps between it and the top level, as a fraction of the peak total wall
  stress; the cheapest level under ``tol`` is used and ``reason`` says why.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from cavrheo.fe_cavity import (
    MaterialLaw,
    cylinder_axisym,
    solve_history,
    sphere_1d,
)

__all__ = [
    "LEVELS",
    "Material",
    "MechanicsResult",
    "cavity_pressure_infinite_pa",
    "cavity_pressure_thick_sphere_pa",
    "closed_form_history",
    "kelvin_voigt_wall_stress_pa",
    "relaxation_function",
    "uniaxial_engineering_stress_pa",
    "verification_table",
    "wall_stress_history",
]

LEVELS = ("closed_form", "fe_1d", "fe_axisym")

# Outer radius standing in for an infinite body in the 1D FE: (A/B)^3 = 1e-6.
_INFINITE_OUTER_FACTOR = 100.0


@dataclass(frozen=True)
class Material:
    """Gel constants in SI.

    Parameters
    ----------
    mu_pa : float
        Instantaneous shear modulus (Pa), ``2 C10``.
    eta_pa_s : float
        Kelvin-Voigt viscosity (Pa s), >= 0.
    prony_g : tuple of float
        Prony weights ``(g1, g2)`` (eq. 9), >= 0 with sum < 1.
    prony_tau_s : tuple of float
        Prony relaxation times (s), > 0.
    bulk_ratio : float
        Bulk over shear modulus ``kappa/mu`` of the FE levels (the closed forms are
        exactly incompressible); 1e4 is Poisson's ratio 0.49995.
    """

    mu_pa: float
    eta_pa_s: float = 0.0
    prony_g: tuple[float, float] = (0.0, 0.0)
    prony_tau_s: tuple[float, float] = (600.0, 6000.0)
    bulk_ratio: float = 1e4

    def __post_init__(self) -> None:
        if not self.mu_pa > 0:
            raise ValueError(f"mu_pa must be > 0, got {self.mu_pa}")
        if not self.eta_pa_s >= 0:
            raise ValueError(f"eta_pa_s must be >= 0, got {self.eta_pa_s}")
        if len(self.prony_g) != 2 or len(self.prony_tau_s) != 2:
            raise ValueError("prony_g and prony_tau_s need two terms each")
        if min(self.prony_g) < 0 or sum(self.prony_g) >= 1:
            raise ValueError(f"prony_g must be >= 0 with sum < 1, got {self.prony_g}")
        if min(self.prony_tau_s) <= 0:
            raise ValueError(f"prony_tau_s must be > 0, got {self.prony_tau_s}")
        if not self.bulk_ratio > 10:
            raise ValueError(
                f"bulk_ratio must be > 10 (a nearly incompressible gel), got {self.bulk_ratio}"
            )

    def law(self) -> MaterialLaw:
        return MaterialLaw(
            self.mu_pa,
            self.bulk_ratio * self.mu_pa,
            self.eta_pa_s,
            tuple(map(float, self.prony_g)),
            tuple(map(float, self.prony_tau_s)),
        )


@dataclass(frozen=True)
class MechanicsResult:
    """Wall-stress history of one cavity (Pa); see :func:`wall_stress_history`."""

    ok: bool
    reason: str
    model: str
    time_s: np.ndarray
    wall_stress_elastic_pa: np.ndarray
    wall_stress_viscous_pa: np.ndarray
    max_stretch_reached: float
    cpu_s: float
    error_estimate: float
    stretch: np.ndarray = field(default_factory=lambda: np.zeros(0))
    estimates: dict = field(default_factory=dict)
    mesh: str = ""


# ------------------------------------------------------------------------ closed forms


def uniaxial_engineering_stress_pa(stretch, c10_pa: float) -> np.ndarray:
    """Nominal stress of incompressible neo-Hookean uniaxial loading, tension positive.

    ``P = 2 C10 (lambda - 1/lambda^2)``: eq. 6 (Cauchy) divided by the stretch.
    """
    lam = np.asarray(stretch, dtype=float)
    return 2.0 * c10_pa * (lam - 1.0 / lam**2)


def relaxation_function(t_s, prony_g, prony_tau_s) -> np.ndarray:
    """Normalised relaxation modulus ``E(t)/E0 = 1 - sum g_i (1 - exp(-t/tau_i))`` (eq. 9)."""
    t = np.asarray(t_s, dtype=float)
    out = np.ones_like(t)
    for g, tau in zip(prony_g, prony_tau_s, strict=True):
        out = out - g * (1.0 - np.exp(-t / tau))
    return out


def cavity_pressure_infinite_pa(stretch, mu_pa: float) -> np.ndarray:
    """Cavity pressure of an infinite incompressible neo-Hookean solid (eq. 15 term)."""
    lam = np.asarray(stretch, dtype=float)
    return 0.5 * mu_pa * (5.0 - 4.0 / lam - lam**-4)


def cavity_pressure_thick_sphere_pa(stretch, mu_pa: float, *, outer_ratio: float) -> np.ndarray:
    """Cavity pressure of a thick incompressible neo-Hookean sphere, B/A = outer_ratio.

    See the module docstring for the derivation; ``outer_ratio=np.inf`` gives
    :func:`cavity_pressure_infinite_pa`.
    """
    lam = np.asarray(stretch, dtype=float)
    if not outer_ratio > 1:
        raise ValueError(f"outer_ratio must be > 1, got {outer_ratio}")
    lam_b = np.cbrt(1.0 + (lam**3 - 1.0) / outer_ratio**3)

    def antiderivative(x):
        return -1.0 / x - 0.25 / x**4

    return 2.0 * mu_pa * (antiderivative(lam) - antiderivative(lam_b))


def kelvin_voigt_wall_stress_pa(
    radius_m, velocity_m_s, *, eta_pa_s: float, r0_m: float, outer_radius_m: float | None = None
) -> np.ndarray:
    """Viscous wall stress of a Kelvin-Voigt thick sphere: ``4 eta adot/a (1 - a^3/b^3)``.

    ``b^3 = B^3 + a^3 - A^3``; ``outer_radius_m=None`` is an infinite body (eq. 14's
    ``4 eta Rdot/R``).
    """
    a = np.asarray(radius_m, dtype=float)
    adot = np.asarray(velocity_m_s, dtype=float)
    factor = 1.0
    if outer_radius_m is not None and np.isfinite(outer_radius_m):
        factor = 1.0 - a**3 / (outer_radius_m**3 + a**3 - r0_m**3)
    return 4.0 * eta_pa_s * adot / a * factor


def closed_form_history(
    time_s: np.ndarray,
    radius_m: np.ndarray,
    *,
    material: Material,
    outer_radius_m: float | None,
    velocity_m_s: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Elastic and viscous wall stress (Pa) of the closed-form level.

    The elastic share is the hereditary (quasi-linear) convolution
    ``p(t_n) = sum_k G(t_n - t_{k-1/2}) [p0(t_k) - p0(t_{k-1})]`` of the instantaneous
    thick-sphere pressure ``p0`` with ``G = E(t)/E0``; exact for small strain, and the
    difference at large strain is of order ``1 - G`` over the growth window (1e-4 for
    the paper's gels). The velocity defaults to second-order finite differences.
    """
    r0 = float(radius_m[0])
    lam = radius_m / r0
    ratio = np.inf if outer_radius_m is None else outer_radius_m / r0
    p0 = cavity_pressure_thick_sphere_pa(lam, material.mu_pa, outer_ratio=ratio)
    dp = np.diff(p0)
    tmid = 0.5 * (time_s[1:] + time_s[:-1])
    lag = time_s[1:, None] - tmid[None, :]
    kernel = np.where(
        lag > 0,
        relaxation_function(np.maximum(lag, 0.0), material.prony_g, material.prony_tau_s),
        0.0,
    )
    elastic = np.r_[p0[0], p0[0] + kernel @ dp]
    if velocity_m_s is None:
        velocity_m_s = np.gradient(radius_m, time_s, edge_order=2)
    viscous = kelvin_voigt_wall_stress_pa(
        radius_m, velocity_m_s, eta_pa_s=material.eta_pa_s, r0_m=r0, outer_radius_m=outer_radius_m
    )
    return elastic, viscous


# --------------------------------------------------------------------------- driver


def _check_history(time_s, radius_m, aspect_ratio):
    t = np.asarray(time_s, dtype=float).ravel()
    a = np.asarray(radius_m, dtype=float).ravel()
    if t.size != a.size:
        raise ValueError(f"time_s and radius_m differ in length: {t.size} vs {a.size}")
    if t.size < 3:
        raise ValueError(f"need at least 3 time steps, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
        raise ValueError("time_s and radius_m must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("time_s must be strictly increasing")
    if np.any(a <= 0):
        raise ValueError("radius_m must be > 0")
    note = ""
    if aspect_ratio is None:
        ar = np.ones_like(a)
    else:
        ar = np.broadcast_to(np.asarray(aspect_ratio, dtype=float), a.shape).copy()
        known = np.isfinite(ar)
        # major/minor is >= 1 by definition; allow round-off below it.
        if np.any(ar[known] < 1 - 1e-9):
            raise ValueError("aspect_ratio must be >= 1 (major/minor)")
        # Frames without an outline leave gaps: fill them from the neighbours in time
        # (nearest at the ends) and say so, rather than drop the sample.
        if not known.all():
            if known.any():
                ar = np.interp(t, t[known], ar[known])
                note = f"; aspect ratio missing at {int((~known).sum())} steps, interpolated"
            else:
                ar = np.ones_like(a)
                note = "; no aspect ratio measured, cavity taken as spherical"
        ar = np.maximum(ar, 1.0)
    return t, a, ar, note


def _rel_diff(ref, other) -> float:
    """Largest difference of total wall stress over the peak of the reference."""
    ref_tot = ref[0] + ref[1]
    oth_tot = other[0] + other[1]
    scale = float(np.nanmax(np.abs(ref_tot)))
    return float(np.nanmax(np.abs(ref_tot - oth_tot)) / scale) if scale > 0 else 0.0


def _subsample(n: int, k: int) -> np.ndarray:
    return np.unique(np.round(np.linspace(0, n - 1, min(n, k))).astype(int))


def _disc_1d(r0, outer, n_elements):
    b = _INFINITE_OUTER_FACTOR * r0 if outer is None else outer
    if not b > r0:
        raise ValueError(f"outer_radius_m ({outer}) must exceed the initial radius {r0}")
    return sphere_1d(r0, b, n_elements=n_elements)


def wall_stress_history(
    time_s,
    radius_m,
    aspect_ratio=None,
    *,
    material: Material,
    outer_radius_m: float | None = 5e-3,
    level: str = "auto",
    tol: float = 0.01,
    sample_radius_m: float = 8e-3,
    sample_half_height_m: float = 5e-3,
    velocity_m_s=None,
    n_elements_1d: int = 24,
    mesh_axisym: tuple[int, int] = (12, 8),
    mesh_axisym_coarse: tuple[int, int] = (8, 6),
    n_estimate_steps: int = 8,
) -> MechanicsResult:
    """Elastic and viscous wall stress for a prescribed cavity-radius history.

    Parameters
    ----------
    time_s : array_like
        Times (s), strictly increasing; the first is the reference state.
    radius_m : array_like
        Volume-equivalent cavity radius (m) at those times; ``radius_m[0]`` is R0.
    aspect_ratio : float or array_like, optional
        Cavity aspect ratio (major/minor, >= 1) per time; used by ``fe_axisym`` (prolate
        spheroid about the cylinder axis). None: spherical.
    material : Material
        Gel constants (SI).
    outer_radius_m : float or None, optional
        Outer radius B of the thick sphere of ``closed_form`` and ``fe_1d`` (reference
        state, m); None for an infinite body. Default 5 mm: the half-height of the
        10 mm sample, the nearest free surface.
    level : {"auto", "closed_form", "fe_1d", "fe_axisym"}, optional
        Force a level, or pick the cheapest one within ``tol``.
    tol : float, optional
        Tolerated estimated error, as a fraction of the peak total wall stress.
    sample_radius_m, sample_half_height_m : float, optional
        Gel cylinder of ``fe_axisym`` (m): 16 mm x 10 mm by default.
    velocity_m_s : array_like, optional
        dR/dt (m/s) at the same times (pass eq. 13 when R comes from the growth law):
        the closed-form viscous term, the FE deformation rate and the cubic Hermite
        interpolation of R between frames use it. Default: second-order finite
        differences of ``radius_m``.
    n_elements_1d : int, optional
        Elements of the 1D mesh.
    mesh_axisym, mesh_axisym_coarse : (int, int), optional
        (radial, angular) elements of the full and of the error-estimate 2D meshes.
    n_estimate_steps : int, optional
        Output steps of the sub-sampled history the 2D error estimate runs on.

    Returns
    -------
    MechanicsResult
        ``model`` is the level used; ``error_estimate`` its estimated error against
        ``fe_axisym`` (NaN when the level was forced); ``estimates`` the pieces;
        arrays (Pa) are NaN after a solver failure (``ok=False``, the reason gives the
        stretch reached).

    Notes
    -----
    Closed forms in the module docstring (eq. 14-15 terms for an infinite body).
    """
    if level not in ("auto",) + LEVELS:
        raise ValueError(f"level must be 'auto' or one of {LEVELS}, got {level!r}")
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    t, a, ar, ar_note = _check_history(time_s, radius_m, aspect_ratio)
    if velocity_m_s is None:
        vel = np.gradient(a, t, edge_order=2)
    else:
        vel = np.asarray(velocity_m_s, dtype=float).ravel()
        if vel.shape != a.shape or not np.all(np.isfinite(vel)):
            raise ValueError("velocity_m_s must be finite and match radius_m")
    r0 = float(a[0])
    stretch = a / r0
    start = time.process_time()

    def result(ok, reason, model, el, vi, reached, err, estimates, mesh=""):
        return MechanicsResult(
            ok,
            reason + ar_note,
            model,
            t,
            el,
            vi,
            reached,
            time.process_time() - start,
            err,
            stretch,
            estimates,
            mesh,
        )

    def closed():
        return closed_form_history(
            t, a, material=material, outer_radius_m=outer_radius_m, velocity_m_s=vel
        )

    def fe_1d():
        disc = _disc_1d(r0, outer_radius_m, n_elements_1d)
        return solve_history(disc, material.law(), t, a, ar, vel), disc.description

    def fe_axisym(mesh, idx=None):
        disc = cylinder_axisym(
            r0,
            sample_radius_m,
            sample_half_height_m,
            n_radial=mesh[0],
            n_theta=mesh[1],
            reference_ar=float(ar[0]),
        )
        sel = slice(None) if idx is None else idx
        return solve_history(
            disc, material.law(), t[sel], a[sel], ar[sel], vel[sel]
        ), disc.description

    if level == "closed_form":
        el, vi = closed()
        return result(True, "level forced", "closed_form", el, vi, float(stretch.max()), np.nan, {})
    if level in ("fe_1d", "fe_axisym"):
        res, desc = fe_1d() if level == "fe_1d" else fe_axisym(mesh_axisym)
        why = "level forced" if res.ok else res.reason
        return result(
            res.ok,
            why,
            level,
            res.wall_stress_elastic_pa,
            res.wall_stress_viscous_pa,
            res.max_stretch_reached,
            np.nan,
            {},
            desc,
        )

    # auto: estimate each step of the hierarchy, then take the cheapest level under tol.
    cf = closed()
    r1d, desc1d = fe_1d()
    if not r1d.ok:
        return result(
            False,
            f"fe_1d (for the error estimate): {r1d.reason}",
            "fe_1d",
            r1d.wall_stress_elastic_pa,
            r1d.wall_stress_viscous_pa,
            r1d.max_stretch_reached,
            np.nan,
            {},
            desc1d,
        )
    fe1 = (r1d.wall_stress_elastic_pa, r1d.wall_stress_viscous_pa)
    err_cf_1d = _rel_diff(fe1, cf)
    idx = _subsample(t.size, n_estimate_steps)
    r2c, _ = fe_axisym(mesh_axisym_coarse, idx)
    if r2c.ok:
        # The 1D FE on the same sub-sampled steps, so time discretisation cancels.
        d1 = _disc_1d(r0, outer_radius_m, n_elements_1d)
        r1s = solve_history(d1, material.law(), t[idx], a[idx], ar[idx], vel[idx])
        err_1d_2d = _rel_diff(
            (r2c.wall_stress_elastic_pa, r2c.wall_stress_viscous_pa),
            (r1s.wall_stress_elastic_pa, r1s.wall_stress_viscous_pa),
        )
    else:
        err_1d_2d = np.inf
    estimates = {"closed_form_vs_fe_1d": err_cf_1d, "fe_1d_vs_fe_axisym": err_1d_2d}
    if err_cf_1d + err_1d_2d < tol:
        why = (
            f"closed form within {100 * (err_cf_1d + err_1d_2d):.2g} % of the FE levels "
            f"(tol {100 * tol:.2g} %)"
        )
        return result(
            True,
            why,
            "closed_form",
            cf[0],
            cf[1],
            float(stretch.max()),
            err_cf_1d + err_1d_2d,
            estimates,
        )
    if err_1d_2d < tol:
        why = (
            f"closed form off by {100 * err_cf_1d:.2g} % against fe_1d; fe_1d within "
            f"{100 * err_1d_2d:.2g} % of fe_axisym (tol {100 * tol:.2g} %)"
        )
        return result(
            True,
            why,
            "fe_1d",
            fe1[0],
            fe1[1],
            r1d.max_stretch_reached,
            err_1d_2d,
            estimates,
            desc1d,
        )
    r2, desc2 = fe_axisym(mesh_axisym)
    if r2.ok and r2c.ok:
        own = _rel_diff(
            (r2.wall_stress_elastic_pa[idx], r2.wall_stress_viscous_pa[idx]),
            (r2c.wall_stress_elastic_pa, r2c.wall_stress_viscous_pa),
        )
    else:
        own = np.nan
    estimates["fe_axisym_coarse_vs_fine"] = own
    if r2.ok:
        reason = (
            f"fe_1d off by {100 * err_1d_2d:.2g} % against a coarse fe_axisym "
            f"(tol {100 * tol:.2g} %)"
        )
        if not r2c.ok:
            reason = f"coarse fe_axisym estimate failed ({r2c.reason}); fe_axisym used"
    else:
        reason = f"fe_axisym: {r2.reason}"
    return result(
        r2.ok,
        reason,
        "fe_axisym",
        r2.wall_stress_elastic_pa,
        r2.wall_stress_viscous_pa,
        r2.max_stretch_reached,
        own,
        estimates,
        desc2,
    )


# ----------------------------------------------------------------------- verification

# Reference gel of the checks: Table 1 E-gel mean C10 (2.095 kPa), viscosity in the
# 5-10 Pa s range of the study, Table 2 E-gel Prony constants.
_C10_CHECK_PA = 2095.0
_ETA_CHECK_PA_S = 7.0
_PRONY_E = ((0.14, 0.19), (9.8 * 60.0, 133.1 * 60.0))


def _growth(r0_m, r1_m, tau_s, fps, n_tau=5.0):
    """Growth law (eq. 12, 13) sampled at the frame rate."""
    t = np.arange(0.0, n_tau * tau_s, 1.0 / fps)
    u = np.exp(-t / tau_s)
    return t, r0_m + r1_m * (1.0 - u), r1_m / tau_s * u


def _row(check, expected, got, model, cpu_s, unit="Pa", note=""):
    rel = abs(got - expected) / abs(expected) if expected != 0 else abs(got)
    return {
        "check": check,
        "expected": expected,
        "got": got,
        "rel_error": rel,
        "model": model,
        "cpu_s": cpu_s,
        "unit": unit,
        "note": note,
    }


def _timed(fn):
    start = time.process_time()
    out = fn()
    return out, time.process_time() - start


def verification_table(*, quick: bool = True, outer_radius_m: float = 5e-3) -> pd.DataFrame:
    """Closed-form checks of every level, and mesh and time-step convergence studies.

    Parameters
    ----------
    quick : bool, optional
        Small meshes and few steps (well under 30 s of CPU); False adds finer meshes
        and time steps to the studies.
    outer_radius_m : float, optional
        Outer radius of the thick-sphere check (m), with R0 = 1 mm.

    Returns
    -------
    pandas.DataFrame
        ``check``, ``expected``, ``got``, ``rel_error``, ``model``, ``cpu_s``, plus
        ``unit`` and ``note``. For the convergence studies ``expected`` is the closed
        form, so ``rel_error`` is the discretisation error of that mesh / step.

    Notes
    -----
    Stresses are in Pa. "Large domain" is 100 R0 (1D) and a 60 R0 x 60 R0 cylinder
    section (2D), where the thick-sphere correction (A/B)^3 is below 1e-5. Relative
    errors of a history are the largest deviation over the peak of the expected curve.
    """
    rows = []
    r0 = 1e-3
    mu = 2.0 * _C10_CHECK_PA
    elastic = Material(mu_pa=mu)

    # Table S1 scene and Table 1 -> E: homogeneous closed forms, no mesh needed.
    got, cpu = _timed(lambda: float(uniaxial_engineering_stress_pa(0.22, _C10_CHECK_PA)))
    rows.append(
        _row(
            "table_s1_compression_78pct",
            -85.648e3,
            got,
            "closed_form",
            cpu,
            note="2 C10 (lambda - 1/lambda^2), C10 = 2.095 kPa, lambda = 0.22",
        )
    )
    rows.append(
        _row(
            "table1_youngs_modulus_e_gel",
            12.58e3,
            6.0 * np.mean([2.12, 2.13, 2.42, 1.71]) * 1e3,
            "closed_form",
            0.0,
            note="E = 6 C10 (mean of Table 1, E gels) against 12.58 kPa",
        )
    )
    got, cpu = _timed(lambda: float(cavity_pressure_thick_sphere_pa(4.0, mu, outer_ratio=1e4)))
    rows.append(
        _row(
            "thick_sphere_limit_b_to_infinity",
            float(cavity_pressure_infinite_pa(4.0, mu)),
            got,
            "closed_form",
            cpu,
            note="B/A = 1e4 against mu/2 (5 - 4/l - 1/l^4), l = 4",
        )
    )

    # Elastic cavity expansion: load-stepped to stretch 4.
    t_load = np.linspace(0.0, 1.0, 9)
    a_load = r0 * np.linspace(1.0, 4.0, 9)
    v_load = np.full_like(a_load, 3.0 * r0)
    ones = np.ones_like(a_load)
    exact_inf = cavity_pressure_infinite_pa(a_load / r0, mu)
    d_big = sphere_1d(r0, _INFINITE_OUTER_FACTOR * r0, n_elements=24)
    res, cpu = _timed(lambda: solve_history(d_big, elastic.law(), t_load, a_load, ones, v_load))
    for k in (4, 8):
        rows.append(
            _row(
                f"fe_1d_elastic_large_domain_stretch_{a_load[k] / r0:.0f}",
                float(exact_inf[k]),
                float(res.wall_stress_elastic_pa[k]),
                "fe_1d",
                cpu,
                note=d_big.description,
            )
        )
    d_thick = sphere_1d(r0, outer_radius_m, n_elements=24)
    exact_thick = cavity_pressure_thick_sphere_pa(4.0, mu, outer_ratio=outer_radius_m / r0)
    res, cpu = _timed(lambda: solve_history(d_thick, elastic.law(), t_load, a_load, ones, v_load))
    rows.append(
        _row(
            "fe_1d_elastic_thick_sphere_stretch_4",
            float(exact_thick),
            float(res.wall_stress_elastic_pa[-1]),
            "fe_1d",
            cpu,
            note=d_thick.description,
        )
    )

    # Kelvin-Voigt viscous wall stress on a growth history (E 500 ul/min-like, 240 fps).
    t_g, a_g, v_g = _growth(r0, 2.0 * r0, 0.03, 240.0, n_tau=3.0)
    visc_mat = Material(mu_pa=mu, eta_pa_s=_ETA_CHECK_PA_S)
    kv = kelvin_voigt_wall_stress_pa(a_g, v_g, eta_pa_s=_ETA_CHECK_PA_S, r0_m=r0)
    res, cpu = _timed(
        lambda: solve_history(d_big, visc_mat.law(), t_g, a_g, np.ones_like(a_g), v_g)
    )
    err = float(np.max(np.abs(res.wall_stress_viscous_pa - kv)) / np.max(kv))
    rows.append(
        _row(
            "fe_1d_viscous_kelvin_voigt_history",
            0.0,
            err,
            "fe_1d",
            cpu,
            unit="1",
            note="max |FE - 4 eta Rdot/R| / max(4 eta Rdot/R), eta = 7 Pa s",
        )
        | {"rel_error": err}
    )

    # Prony relaxation: small ramp then hold over one fast relaxation time.
    t_r = np.r_[np.linspace(0.0, 10.0, 6), np.geomspace(20.0, 1200.0, 12)]
    a_r = r0 * (1.0 + 0.01 * np.minimum(t_r / 10.0, 1.0))
    v_r = np.where(t_r < 10.0, 0.01 * r0 / 10.0, 0.0)
    prony_mat = Material(mu_pa=mu, prony_g=_PRONY_E[0], prony_tau_s=_PRONY_E[1])
    qlv, _ = closed_form_history(
        t_r, a_r, material=prony_mat, outer_radius_m=None, velocity_m_s=v_r
    )
    res, cpu = _timed(
        lambda: solve_history(d_big, prony_mat.law(), t_r, a_r, np.ones_like(a_r), v_r)
    )
    rows.append(
        _row(
            "fe_1d_prony_relaxation_1200s",
            float(qlv[-1]),
            float(res.wall_stress_elastic_pa[-1]),
            "fe_1d",
            cpu,
            note="stretch 1.01 held; hereditary closed form, Table 2 E gel",
        )
    )

    # 2D axisymmetric: large domain, Prony, elastic, and the viscous history.
    big = 60.0 * r0
    disc = cylinder_axisym(r0, big, big, n_radial=8, n_theta=6)
    res, cpu = _timed(
        lambda: solve_history(disc, prony_mat.law(), t_r, a_r, np.ones_like(a_r), v_r)
    )
    rows.append(
        _row(
            "fe_axisym_prony_relaxation_1200s",
            float(qlv[-1]),
            float(res.wall_stress_elastic_pa[-1]),
            "fe_axisym",
            cpu,
            note="as fe_1d_prony_relaxation_1200s; " + disc.description,
        )
    )
    meshes = [(6, 4), (8, 6), (12, 8), (16, 12)] + ([] if quick else [(24, 16), (32, 24)])
    for nr, nt in meshes:
        disc = cylinder_axisym(r0, big, big, n_radial=nr, n_theta=nt)
        res, cpu = _timed(
            lambda disc=disc: solve_history(disc, elastic.law(), t_load, a_load, ones, v_load)
        )
        rows.append(
            _row(
                f"mesh_study_fe_axisym_{nr}x{nt}_stretch_4",
                float(exact_inf[-1]),
                float(res.wall_stress_elastic_pa[-1]),
                "fe_axisym",
                cpu,
                note=f"{nr * nt} Q2-Q1 elements (Table S1 analogue)",
            )
        )
    disc = cylinder_axisym(r0, big, big, n_radial=16, n_theta=12)
    rows.append(
        _row(
            "fe_axisym_elastic_large_domain_stretch_2",
            float(exact_inf[4]),
            float(res.wall_stress_elastic_pa[4]),
            "fe_axisym",
            0.0,
            note=disc.description,
        )
    )
    disc = cylinder_axisym(r0, big, big, n_radial=12, n_theta=8)
    t_s, a_s, v_s = t_g[:13], a_g[:13], v_g[:13]
    res, cpu = _timed(lambda: solve_history(disc, visc_mat.law(), t_s, a_s, np.ones_like(a_s), v_s))
    err = float(np.max(np.abs(res.wall_stress_viscous_pa - kv[:13])) / np.max(kv[:13]))
    rows.append(
        _row(
            "fe_axisym_viscous_kelvin_voigt_history",
            0.0,
            err,
            "fe_axisym",
            cpu,
            unit="1",
            note="max |FE - 4 eta Rdot/R| / max, first 50 ms at 240 fps",
        )
        | {"rel_error": err}
    )
    for n_el in (6, 12, 24) + (() if quick else (48,)):
        d = sphere_1d(r0, _INFINITE_OUTER_FACTOR * r0, n_elements=n_el)
        res, cpu = _timed(lambda d=d: solve_history(d, elastic.law(), t_load, a_load, ones, v_load))
        rows.append(
            _row(
                f"mesh_study_fe_1d_{n_el}el_stretch_4",
                float(exact_inf[-1]),
                float(res.wall_stress_elastic_pa[-1]),
                "fe_1d",
                cpu,
                note=d.description,
            )
        )

    # Time-step study (Table S2 analogue): viscous + Prony growth history, frame rate.
    full = Material(
        mu_pa=mu, eta_pa_s=_ETA_CHECK_PA_S, prony_g=_PRONY_E[0], prony_tau_s=_PRONY_E[1]
    )
    for fps in (60.0, 120.0, 240.0) + (() if quick else (480.0, 960.0)):
        t_f, a_f, v_f = _growth(r0, 2.0 * r0, 0.03, fps, n_tau=3.0)
        el_cf, vi_cf = closed_form_history(
            t_f, a_f, material=full, outer_radius_m=None, velocity_m_s=v_f
        )
        res, cpu = _timed(
            lambda t_f=t_f, a_f=a_f, v_f=v_f: solve_history(
                d_big, full.law(), t_f, a_f, np.ones_like(a_f), v_f
            )
        )
        tot_fe = res.wall_stress_elastic_pa + res.wall_stress_viscous_pa
        tot_cf = el_cf + vi_cf
        err = float(np.max(np.abs(tot_fe - tot_cf)) / np.max(np.abs(tot_cf)))
        rows.append(
            _row(
                f"time_step_study_fe_1d_dt_{1e3 / fps:.3g}ms",
                0.0,
                err,
                "fe_1d",
                cpu,
                unit="1",
                note="max |total FE - closed form| / peak, growth law R0 1 mm, R1 2 mm, tau 30 ms",
            )
            | {"rel_error": err}
        )
        if fps <= 240.0:
            d2 = cylinder_axisym(r0, big, big, n_radial=12, n_theta=8)
            res, cpu = _timed(
                lambda t_f=t_f, a_f=a_f, v_f=v_f, d2=d2: solve_history(
                    d2, full.law(), t_f, a_f, np.ones_like(a_f), v_f
                )
            )
            tot_fe = res.wall_stress_elastic_pa + res.wall_stress_viscous_pa
            err = float(np.max(np.abs(tot_fe - tot_cf)) / np.max(np.abs(tot_cf)))
            rows.append(
                _row(
                    f"time_step_study_fe_axisym_dt_{1e3 / fps:.3g}ms",
                    0.0,
                    err,
                    "fe_axisym",
                    cpu,
                    unit="1",
                    note="as the fe_1d rows; " + d2.description,
                )
                | {"rel_error": err}
            )

    # Table S2 analogue proper: the 4 h relaxation hold after a 1 min ramp (stretch
    # 1.01), few against many log-spaced hold steps. The Prony recursion is exact for
    # a stress that is linear within a step, so the step count should not matter.
    def hold(n_hold):
        t = np.r_[np.linspace(0.0, 60.0, 4), np.geomspace(120.0, 14400.0, n_hold)]
        return t, r0 * (1 + 0.01 * np.minimum(t / 60.0, 1.0)), np.where(t < 60, r0 / 6e3, 0.0)

    t_h, a_h, v_h = hold(4000)
    ref_hold, _ = closed_form_history(
        t_h, a_h, material=prony_mat, outer_radius_m=None, velocity_m_s=v_h
    )
    for n_hold in (3, 6, 24):
        t_h, a_h, v_h = hold(n_hold)
        res, cpu = _timed(
            lambda t_h=t_h, a_h=a_h, v_h=v_h: solve_history(
                d_big, prony_mat.law(), t_h, a_h, np.ones_like(a_h), v_h
            )
        )
        rows.append(
            _row(
                f"time_step_study_prony_hold_{n_hold}steps",
                float(ref_hold[-1]),
                float(res.wall_stress_elastic_pa[-1]),
                "fe_1d",
                cpu,
                note="wall stress after 4 h against the closed form on 4000 steps",
            )
        )

    # The floor of the 1D errors above is compressibility: it scales as mu/kappa.
    for ratio in (1e3, 1e4, 1e5):
        mat = Material(mu_pa=mu, bulk_ratio=ratio)
        res, cpu = _timed(
            lambda mat=mat: solve_history(d_big, mat.law(), t_load, a_load, ones, v_load)
        )
        rows.append(
            _row(
                f"bulk_ratio_study_fe_1d_{ratio:.0e}_stretch_4",
                float(exact_inf[-1]),
                float(res.wall_stress_elastic_pa[-1]),
                "fe_1d",
                cpu,
                note=f"kappa/mu = {ratio:.0e} against the incompressible closed form",
            )
        )
    return pd.DataFrame(rows)
