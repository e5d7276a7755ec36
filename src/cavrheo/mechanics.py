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

Closed forms (derived here, checked by ``cavrheo.verification``)
---------------------------------------------------------------
Incompressible radial motion ``r^3 = R^3 + a^3 - A^3``; hoop stretch ``lambda = r/R``,
radial stretch ``lambda^-2``; neo-Hookean ``sigma_theta - sigma_r = mu (lambda^2 -
lambda^-4)``. Radial equilibrium ``d sigma_r/dr + 2 (sigma_r - sigma_theta)/r = 0`` with a
traction-free outer face gives the cavity pressure ``p = int_a^b 2 (sigma_theta -
sigma_r) dr/r``. From ``lambda^3 - 1 = (a^3 - A^3)/R^3``, ``dr/r = -d lambda / (lambda
(lambda^3 - 1))``, so

    p = int_{lambda_b}^{lambda_a} 2 mu (lambda^6 - 1) / (lambda^5 (lambda^3 - 1)) d lambda
      = int_{lambda_b}^{lambda_a} 2 mu (lambda^-2 + lambda^-5) d lambda
      = 2 mu [1/lambda_b + 1/(4 lambda_b^4) - 1/lambda_a - 1/(4 lambda_a^4)],

``lambda_b^3 = 1 + (lambda_a^3 - 1) (A/B)^3``: the integrand of docs/physics.md (section 9) is right. As
B -> infinity, lambda_b -> 1 and p -> mu/2 (5 - 4/lambda_a - 1/lambda_a^4), the paper's
eq. 15 elastic term. The Kelvin-Voigt dashpot (Cauchy ``2 eta D``) adds
``4 eta adot/a (1 - a^3/b^3)``, ``b^3 = B^3 + a^3 - A^3``: the paper's ``4 eta Rdot/R``
for B -> infinity. Uniaxial compression (Table S1 scene) is homogeneous:
nominal stress ``2 C10 (lambda - 1/lambda^2)``, tension positive
(``cavrheo.materials.neo_hookean_nominal_stress``).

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
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cavrheo.fe_cavity import (
    MaterialLaw,
    cylinder_axisym,
    solve_history,
    sphere_1d,
)
from cavrheo.materials import relaxation_function, shear_modulus_pa
from cavrheo.rayleigh_plesset import neo_hookean_elastic_pa
from cavrheo.units import min_to_s

__all__ = [
    "INFINITE_OUTER_FACTOR",
    "LEVELS",
    "Material",
    "MechanicsResult",
    "cavity_pressure_infinite_pa",
    "cavity_pressure_thick_sphere_pa",
    "closed_form_history",
    "kelvin_voigt_wall_stress_pa",
    "wall_stress_history",
]

LEVELS = ("closed_form", "fe_1d", "fe_axisym")

# Outer radius standing in for an infinite body in the 1D FE: (A/B)^3 = 1e-6.
INFINITE_OUTER_FACTOR = 100.0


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

    @classmethod
    def from_gel(cls, gel: Mapping[str, Any]) -> Material:
        """The SI material of a gel given in config units.

        ``gel`` holds ``c10_kpa`` (``mu = 2 C10``), ``viscosity_pa_s`` and ``prony``
        (``g1``, ``g2``, ``tau1_min``, ``tau2_min``), as a ``gels:`` block of the config.
        """
        prony = gel["prony"]
        return cls(
            mu_pa=shear_modulus_pa(gel["c10_kpa"]),
            eta_pa_s=gel["viscosity_pa_s"],
            prony_g=(prony["g1"], prony["g2"]),
            prony_tau_s=(min_to_s(prony["tau1_min"]), min_to_s(prony["tau2_min"])),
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
    # fe_axisym: largest tangential over normal nodal force at the wall (NaN otherwise).
    wall_tangential_ratio: float = float("nan")


# ------------------------------------------------------------------------ closed forms


def cavity_pressure_infinite_pa(stretch, mu_pa: float) -> np.ndarray:
    """Cavity pressure of an infinite incompressible neo-Hookean solid (eq. 15 term).

    The elastic term of the Rayleigh-Plesset balance at stretch ``R/R0``.
    """
    return neo_hookean_elastic_pa(stretch, 1.0, mu_pa)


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


@dataclass(frozen=True)
class _History:
    """A prescribed cavity history, checked: times, radius, AR and velocity (SI)."""

    t: np.ndarray
    a: np.ndarray
    ar: np.ndarray
    vel: np.ndarray
    note: str

    @property
    def r0(self) -> float:
        return float(self.a[0])

    @property
    def stretch(self) -> np.ndarray:
        return self.a / self.r0

    @property
    def max_stretch(self) -> float:
        return float(self.stretch.max())

    @classmethod
    def checked(cls, time_s, radius_m, aspect_ratio, velocity_m_s) -> _History:
        t, a = _check_times_and_radii(time_s, radius_m)
        ar, note = _check_aspect_ratio(t, a, aspect_ratio)
        if velocity_m_s is None:
            vel = np.gradient(a, t, edge_order=2)
        else:
            vel = np.asarray(velocity_m_s, dtype=float).ravel()
            if vel.shape != a.shape or not np.all(np.isfinite(vel)):
                raise ValueError("velocity_m_s must be finite and match radius_m")
        return cls(t, a, ar, vel, note)


def _check_times_and_radii(time_s, radius_m) -> tuple[np.ndarray, np.ndarray]:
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
    return t, a


def _check_aspect_ratio(t, a, aspect_ratio) -> tuple[np.ndarray, str]:
    """AR per step (>= 1) and a note on how gaps were filled."""
    if aspect_ratio is None:
        return np.ones_like(a), ""
    note = ""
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
    return np.maximum(ar, 1.0), note


class _Levels:
    """The three levels on one history, and the result record (CPU time from creation)."""

    def __init__(
        self,
        history: _History,
        material: Material,
        *,
        outer_radius_m: float | None,
        sample_radius_m: float,
        sample_half_height_m: float,
        n_elements_1d: int,
        wall_axisym: str = "sliding",
    ) -> None:
        self.history = history
        self.wall_axisym = wall_axisym
        self.material = material
        self.outer_radius_m = outer_radius_m
        self.sample_radius_m = sample_radius_m
        self.sample_half_height_m = sample_half_height_m
        self.n_elements_1d = n_elements_1d
        self.start = time.process_time()

    def closed_form(self) -> tuple[np.ndarray, np.ndarray]:
        h = self.history
        return closed_form_history(
            h.t, h.a, material=self.material, outer_radius_m=self.outer_radius_m, velocity_m_s=h.vel
        )

    def _solve(self, disc, idx):
        h = self.history
        sel = slice(None) if idx is None else idx
        return solve_history(disc, self.material.law(), h.t[sel], h.a[sel], h.ar[sel], h.vel[sel])

    def fe_1d(self, idx=None):
        """The 1D FE on all steps or on ``idx``, and the mesh description."""
        disc = _disc_1d(self.history.r0, self.outer_radius_m, self.n_elements_1d)
        return self._solve(disc, idx), disc.description

    def fe_axisym(self, mesh: tuple[int, int], idx=None):
        """The 2D FE of the gel cylinder on ``mesh`` (radial, angular), all steps or ``idx``."""
        disc = cylinder_axisym(
            self.history.r0,
            self.sample_radius_m,
            self.sample_half_height_m,
            n_radial=mesh[0],
            n_theta=mesh[1],
            reference_ar=float(self.history.ar[0]),
            wall=self.wall_axisym,
        )
        return self._solve(disc, idx), disc.description

    def result(
        self,
        ok,
        reason,
        model,
        stresses,
        reached,
        error,
        estimates=None,
        mesh="",
        tangential=np.nan,
    ):
        """The :class:`MechanicsResult` of the level ``model`` with ``(elastic, viscous)``."""
        h = self.history
        return MechanicsResult(
            ok,
            reason + h.note,
            model,
            h.t,
            stresses[0],
            stresses[1],
            reached,
            time.process_time() - self.start,
            error,
            h.stretch,
            {} if estimates is None else estimates,
            mesh,
            tangential,
        )


def _rel_diff(ref, other) -> float:
    """Largest difference of total wall stress over the peak of the reference."""
    ref_tot = ref[0] + ref[1]
    oth_tot = other[0] + other[1]
    scale = float(np.nanmax(np.abs(ref_tot)))
    return float(np.nanmax(np.abs(ref_tot - oth_tot)) / scale) if scale > 0 else 0.0


def _subsample(n: int, k: int) -> np.ndarray:
    return np.unique(np.round(np.linspace(0, n - 1, min(n, k))).astype(int))


def _disc_1d(r0, outer, n_elements):
    b = INFINITE_OUTER_FACTOR * r0 if outer is None else outer
    if not b > r0:
        raise ValueError(f"outer_radius_m ({outer}) must exceed the initial radius {r0}")
    return sphere_1d(r0, b, n_elements=n_elements)


# Long by its numpydoc (15 parameters); the body is ~30 lines over _History and _Levels.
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
    wall_axisym: str = "sliding",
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
    wall_axisym : {"sliding", "bonded"}, optional
        How ``fe_axisym``'s wall follows the prescribed spheroid: free to slide along it
        (no tangential traction, the default) or each node at a fixed parametric angle
        (see ``cavrheo.fe_cavity.cylinder_axisym``).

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
    history = _History.checked(time_s, radius_m, aspect_ratio, velocity_m_s)
    levels = _Levels(
        history,
        material,
        outer_radius_m=outer_radius_m,
        sample_radius_m=sample_radius_m,
        sample_half_height_m=sample_half_height_m,
        n_elements_1d=n_elements_1d,
        wall_axisym=wall_axisym,
    )
    if level == "closed_form":
        return levels.result(
            True, "level forced", "closed_form", levels.closed_form(), history.max_stretch, np.nan
        )
    if level in ("fe_1d", "fe_axisym"):
        res, desc = levels.fe_1d() if level == "fe_1d" else levels.fe_axisym(mesh_axisym)
        why = "level forced" if res.ok else res.reason
        return levels.result(
            res.ok,
            why,
            level,
            _stresses(res),
            res.max_stretch_reached,
            np.nan,
            mesh=desc,
            tangential=res.wall_tangential_ratio,
        )
    return _auto_level(
        levels,
        tol=tol,
        mesh_axisym=mesh_axisym,
        mesh_axisym_coarse=mesh_axisym_coarse,
        n_estimate_steps=n_estimate_steps,
    )


def _stresses(res) -> tuple[np.ndarray, np.ndarray]:
    """(elastic, viscous) wall stress (Pa) of an FE history."""
    return res.wall_stress_elastic_pa, res.wall_stress_viscous_pa


def _auto_level(
    levels: _Levels,
    *,
    tol: float,
    mesh_axisym: tuple[int, int],
    mesh_axisym_coarse: tuple[int, int],
    n_estimate_steps: int,
) -> MechanicsResult:
    """Estimate each step of the hierarchy, then take the cheapest level under ``tol``."""
    cf = levels.closed_form()
    r1d, desc1d = levels.fe_1d()
    if not r1d.ok:
        why = f"fe_1d (for the error estimate): {r1d.reason}"
        return levels.result(
            False, why, "fe_1d", _stresses(r1d), r1d.max_stretch_reached, np.nan, mesh=desc1d
        )
    fe1 = _stresses(r1d)
    err_cf_1d = _rel_diff(fe1, cf)
    idx = _subsample(levels.history.t.size, n_estimate_steps)
    r2c, _ = levels.fe_axisym(mesh_axisym_coarse, idx)
    if r2c.ok:
        # The 1D FE on the same sub-sampled steps, so time discretisation cancels.
        r1s, _ = levels.fe_1d(idx)
        err_1d_2d = _rel_diff(_stresses(r2c), _stresses(r1s))
    else:
        err_1d_2d = np.inf
    estimates = {"closed_form_vs_fe_1d": err_cf_1d, "fe_1d_vs_fe_axisym": err_1d_2d}
    if err_cf_1d + err_1d_2d < tol:
        why = (
            f"closed form within {100 * (err_cf_1d + err_1d_2d):.2g} % of the FE levels "
            f"(tol {100 * tol:.2g} %)"
        )
        reached = levels.history.max_stretch
        return levels.result(
            True, why, "closed_form", cf, reached, err_cf_1d + err_1d_2d, estimates
        )
    if err_1d_2d < tol:
        why = (
            f"closed form off by {100 * err_cf_1d:.2g} % against fe_1d; fe_1d within "
            f"{100 * err_1d_2d:.2g} % of fe_axisym (tol {100 * tol:.2g} %)"
        )
        reached = r1d.max_stretch_reached
        return levels.result(True, why, "fe_1d", fe1, reached, err_1d_2d, estimates, desc1d)
    return _axisym_level(levels, r2c, idx, err_1d_2d, estimates, mesh_axisym=mesh_axisym, tol=tol)


def _axisym_level(levels, coarse, idx, err_1d_2d, estimates, *, mesh_axisym, tol):
    """The full 2D level, with its own coarse-against-fine error as the estimate."""
    r2, desc2 = levels.fe_axisym(mesh_axisym)
    if r2.ok and coarse.ok:
        fine = (r2.wall_stress_elastic_pa[idx], r2.wall_stress_viscous_pa[idx])
        own = _rel_diff(fine, _stresses(coarse))
    else:
        own = np.nan
    estimates["fe_axisym_coarse_vs_fine"] = own
    if r2.ok:
        reason = (
            f"fe_1d off by {100 * err_1d_2d:.2g} % against a coarse fe_axisym "
            f"(tol {100 * tol:.2g} %)"
        )
        if not coarse.ok:
            reason = f"coarse fe_axisym estimate failed ({coarse.reason}); fe_axisym used"
    else:
        reason = f"fe_axisym: {r2.reason}"
    return levels.result(
        r2.ok,
        reason,
        "fe_axisym",
        _stresses(r2),
        r2.max_stretch_reached,
        own,
        estimates,
        desc2,
        r2.wall_tangential_ratio,
    )
