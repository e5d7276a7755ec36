"""Cavitation rheometry: each experiment's modulus and viscosity, with uncertainties.

Two measurements per sample, both from the experiment's own data:

1. **Elastic cavitation modulus** ``E_nic`` from the critical pressure ``Pc``.
2. **Viscosity** ``eta`` (and, where the data identify both, the shear modulus ``mu``)
   from the pressure balance of the growing bubble: the measured, clock-aligned line
   pressure against the fitted radius history R(t).

Elastic cavity pressure (incompressible, spherical, thick sphere)
-----------------------------------------------------------------
A cavity of stress-free radius A in a sphere of outer radius B (``beta = B/A``) is
inflated to radius R, hoop stretch at the wall ``lambda = R/A``; the outer surface moves
to ``lambda_b^3 = 1 + (lambda^3 - 1)/beta^3``. For a strain energy ``W(I1)``, the radial
equilibrium integrated over the shell gives

    p_el(lambda) = int_{lambda_b}^{lambda} W'(x) / (x^3 - 1) dx,   I1 = 2 x^2 + x^-4.

- ``neo_hookean``, ``W = mu/2 (I1 - 3)``: integrand ``2 mu (x^-2 + x^-5)``, so
  ``p_el = 2 mu [Phi(lambda) - Phi(lambda_b)]``, ``Phi(x) = -1/x - 1/(4 x^4)``. For
  ``beta -> inf``: ``mu/2 (5 - 4/lambda - 1/lambda^4)`` (the paper's eq. 15).
- ``quadratic`` (strain stiffening, the quadratic law of the inertial-cavitation
  literature), ``W = mu/2 [(I1 - 3) + alpha/2 (I1 - 3)^2]``: integrand
  ``2 mu [1 + alpha (I1 - 3)] (x^-2 + x^-5)``, so
  ``p_el = (1 - 3 alpha) p_NH + 2 mu alpha [Psi(lambda) - Psi(lambda_b)]``,
  ``Psi(x) = 2 x - x^-2 - x^-5/5 - x^-8/8``. mu stays the small-strain shear modulus.

Elastic cavitation criterion
----------------------------
``Pc = p_el,crit + 2 gamma / r`` with r the needle inner radius (the nucleating defect,
A = r) and ``E = 3 mu`` (incompressible).

- ``critical_stretch: instability`` (default, neo-Hookean only): ``p_el,crit`` is the
  peak of the pressure-stretch curve. For an infinite body it is the limit
  ``lambda -> inf``, ``5 mu / 2 = 5E/6``: the paper's ``Pc = 5E/6 + 2 gamma / r``. A
  finite body has a true maximum at a finite stretch (beyond it the shell thins and the
  pressure falls): ``p_el,crit = c(beta) mu`` with c(5) = 1.595, c(10) = 1.951,
  c(50) = 2.333, c(inf) = 2.5. With the project's equivalent outer radius B = 7 mm and
  r = 150 um (beta = 46.7) c = 2.324: **the finite-size correction raises E_nic by 7.6 %**
  over the paper's infinite-body formula.
- ``critical_stretch: measured``: ``p_el,crit`` is the largest elastic pressure reached
  up to the measured stretch at Pc, ``lambda_c = R_peak / r`` (R_peak the last growth
  radius). This is what a strain-stiffening law needs: the quadratic law has no
  instability (its pressure rises without bound), so an elastic modulus can only be read
  at an observed stretch.

So ``E_nic = 3 (Pc - 2 gamma / r) / c``, with standard error ``3 se(Pc) / c`` (gamma and
the geometry are taken as exact; their uncertainty is a systematic, not a statistical,
error). ``Pc_elastic`` of a gel is the same relation run forwards with the compression E;
``pc_excess = Pc - Pc_elastic`` is what the elastic criterion does not explain (the
viscous contribution in the paper's reading).

Pressure balance of the growing bubble
--------------------------------------
With p the measured gauge line pressure (the bubble is fed from the line, so its
pressure is the line's; the closed-bubble gas law of eq. 16 does not apply and losses in
the needle are neglected, as in ``cavrheo.rayleigh_plesset``):

    p(t) = mu g(t) + eta h(t) + 2 gamma / R + rho (R Rddot + 1.5 Rdot^2)
    g = p_el(R / A; beta) / mu,     h = 4 (Rdot / R) (1 - R^3 / b^3),   b^3 = B^3 + R^3 - A^3

(Kelvin-Voigt dashpot in the thick sphere; ``h -> 4 Rdot / R`` for B -> inf). The
stress-free radius A is the growth law's R0 (``reference: growth_r0``, the default: the
paper's eq. 15 and the mechanics stage), which makes the elastic term vanish at the first
frame and rise steeply after it, or the needle radius (``reference: needle``, consistent
with the criterion; the elastic term is then nearly constant over the window). R, Rdot,
Rddot come from the fitted growth law, the pressure from the aligned log inside the
growth window.

The balance is linear in (mu, eta). Weighted least squares, weights
``1 / (sigma_p^2 + (dp/dt s_t)^2)`` (``sigma_p`` the pressure stage's noise estimate,
``s_t`` the stamp jitter measured in the same log, dp/dt the local slope of a first fit:
with A = R0 the elastic term rises by ~1 kPa/ms at the first frame, where a stamp off by
half a millisecond weighs as several counts of noise), gives

- ``eta`` with mu fixed (from compression or from E_nic, a config choice), its standard
  error and 95 % interval, and the closure residual (rms of measured - balance);
- the joint (mu, eta) fit, accepted only where the data identify both: the condition
  number of the column-normalised weighted design below ``max_condition``, both 95 %
  relative half-widths below their limits, and the weighted rms residual below
  ``max_closure_ratio`` times the noise model (a balance that does not close identifies
  nothing); otherwise the sample's rheometry is flagged.

Clock shift (``clock_nuisance``, default on). The pressure's times come from the
collapse alignment, whose error is common to every sample. Both fits therefore carry a
third parameter, a clock shift ``delta`` with ``p(t) = balance(R(t + delta))``, under the
Gaussian prior ``delta ~ N(0, s_c^2)``. Here ``s_c`` is
:func:`cavrheo.alignment.collapse_offset_se_s`: the pressure stage's collapse-time se,
the stamp jitter over sqrt(2), and the collapse instant's uncertainty within the movie,
``movie_collapse_se_frames`` x the frame interval. Its default, 1/sqrt(12), is a collapse
at an unknown moment between two frames. A per-sample override of the offset is taken as
exact. The shift's covariance with eta enters eta's standard error. A sample the shift
moves before the law's t = 0 reads the onset's state (R, Rdot, Rddot at t = 0: the line
pressure has just reached the onset pressure; the law itself holds R at R0 there but
not Rdot). The balance is linear in (mu, eta) at a given shift but not in the shift, and
a sample crossing t = 0 puts a kink in the objective: both fits start from the shift of
a grid over +-4 prior sd (mu and eta solved linearly at each), not from zero.

Why the clock matters so much: a Kelvin-Voigt stress ``mu eps + eta eps_dot`` is, to
first order, the elastic stress read ``eta / mu`` earlier. That lead is 1.4 ms for the E
gels (4.2 kPa, 6 Pa s) and 2.4 ms for the VE gels. A clock error ``delta`` thus looks like
a change of eta by about ``mu delta``, 25-35 % per millisecond. Only the nonlinearity of
the elastic law at finite stretch breaks the degeneracy, so the balance hardly narrows
the prior: eta is only as good as the clock.

The movie's side of ``s_c`` (``collapse_instant: shrink``, the default): the collapse
instant within its frame gap from the frames that catch the bubble shrinking
(:func:`cavrheo.window.collapse_instant`: shape and width of the shrink marginalised,
the uniform frame prior where the frames carry no information, i.e. with fewer than
three shrinking frames). The clock offset moves by that instant's difference from the
gap's midpoint, and its posterior sd replaces ``movie_collapse_se_frames``. The pressure
side: a collapse fitted on steady sample times (the pressure event option
``steady_times``) carries the index line's se, and the stamps' ``s_t / sqrt(2)`` is
left out.

Growth-law uncertainty (``growth_uncertainty``): the growth law's parameter covariance
(``s^2 (J^T J)^-1`` on the growth frames) is added to the se of mu and eta by the delta
method, each parameter moved by its se and the balance refitted. The fixed mu is the
gel's, not the sample's: its relative spread ``mu_fixed_rel_sd`` (5 %; compression
12.58 +- 0.62 kPa) is added to the fixed-mu eta's se the same way. With the elastic term
dominating, that spread alone is an se of 100-200 % of eta on the balance demo.

What a sample reports (``eta_reported``): ``eta_fit_pa_s`` is the joint fit's eta
wherever that fit is sound (condition number, closure, physical values, the clock shift
within 3 s_c), with its honest se, even when its interval is wider than
``max_rel_ci_eta``; else the fixed-mu eta. ``eta_fit_source`` names which,
``eta_identified`` whether it is identified (``identify_by``: ``bound``, the
information limit at the estimate, module section below; ``interval``, the fit's own
95 % interval passes the limits); the fixed-mu values stay
as ``eta_fixed_mu_pa_s``. ``identified`` reports the joint eta only where identified,
``fixed_mu`` the fixed-mu eta always (the behaviour before).

Standard errors come from the noise model when ``sigma_p`` is given (it is measured
on the log's own baseline), and are scaled by the residual variance only where the
residuals reject the noise model (the 95 % chi-square quantile of their degrees of
freedom: the balance does not quite close, and the misfit widens the interval); without
``sigma_p`` always by the residual variance. They are also inflated
by ``sqrt((1 + rho1) / (1 - rho1))`` for the lag-1 autocorrelation rho1 of the residuals
(an AR(1) effective sample size) where rho1 is significant (above 1.645 / sqrt(n)), so a
smooth misfit is not mistaken for many independent samples. The prior's precision is added unscaled.

Information limit (:func:`balance_bound`)
-----------------------------------------
The Cramer-Rao bound of eta with every nuisance free: the (eta, eta) element of the
inverse of ``I = J^T W J + diag(0, 0, 1 / s_c^2, Sigma_g^-1)`` over
``theta = (mu, eta, delta, r0, r1, tau)``, J the balance's Jacobian at the pressure
samples, W the noise model's weights, s_c the clock prior, Sigma_g the growth law's
covariance from the frames. ``benchmarks/bench_rheometry_bound.py`` compares the
estimator's error with it per log rate.

Departures from the paper
-------------------------
- The paper's criterion is the infinite-body limit; here the finite sample enters
  (7.6 % on E_nic at beta = 46.7) and the infinite-body value is reported beside it.
- The paper takes eta = E''/omega from DMA and never fits it; here it is fitted per
  experiment from the balance (eq. 14 read as a regression, not a forward model).
- The balance keeps eq. 15's stress-free radius (R0) by default, while the criterion
  uses the needle radius (Crosby's): the two are different idealisations of one event.

Limits measured on the balance demo (docs/notes/rheometry.md,
``benchmarks/bench_rheometry.py`` and ``bench_rheometry_errors.py``):
- mu is recovered within 3 % everywhere.
- The clock is the largest single error of eta; pressure noise and stamp jitter come
  next, the growth fit last.
- Accepted joint fits (95 % interval within 10 %) are within 10 % of the truth.
- Acceptance is limited by the clock's honest uncertainty. With the collapse instant
  unknown within a 240 fps frame (1.2 ms), few eta are identified. With the clock
  exact, the 500-1000 Hz logs are identified.
- The joint eta is at the Cramer-Rao bound (``bench_rheometry_bound.py``: error over
  bound 0.8-1.2 rms per log rate), so eta's +-10 % at the demo's noise is a limit of
  the data: the bound is 19 / 14 / 8.7 / 6.8 % at 100 / 200 / 500 / 1000 Hz with the
  1.2 ms clock prior, 9.6 / 6.3 / 3.9 / 3.0 % with the clock exact.
- ``eta_identified`` (``identify_by: bound``): the bound at the estimate, or the
  profile over the clock shift where that is wider, gives a 95 % half-width within
  ``max_rel_ci_eta``; every identified eta of the bench is within 10 %.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from cavrheo.stamps import stamp_jitter_s, steady_times_s
from cavrheo.units import kpa_to_pa, min_to_s, mm_to_m, ms_to_s, pa_to_kpa, s_to_ms
from cavrheo.window import frame_time_s

__all__ = [
    "ELASTIC_MODELS",
    "BalanceBound",
    "BalanceFit",
    "BalanceSetup",
    "CavitationModulus",
    "Criterion",
    "balance_bound",
    "balance_columns",
    "analyse_sample",
    "stamp_jitter_s",
    "steady_times_s",
    "balance_pressure_pa",
    "check_options",
    "cavitation_modulus",
    "cavity_pressure_pa",
    "criterion_factor",
    "elastic_cavitation_pressure_kpa",
    "fit_balance",
    "instability",
    "joint_estimates",
    "spherical_vs_axisym",
    "verification_rows",
]

ELASTIC_MODELS = ("neo_hookean", "quadratic")
CRITICAL_STRETCH = ("instability", "measured")
REFERENCES = ("needle", "growth_r0")


# --------------------------------------------------------------------- elastic laws


def _check_model(model: str, alpha: float) -> None:
    if model not in ELASTIC_MODELS:
        raise ValueError(f"model must be one of {ELASTIC_MODELS}, got {model!r}")
    if not (np.isfinite(alpha) and alpha >= 0):
        raise ValueError(f"alpha must be finite and >= 0, got {alpha}")


def cavity_pressure_pa(
    stretch: ArrayLike,
    mu_pa: float,
    *,
    outer_ratio: float = math.inf,
    model: str = "neo_hookean",
    alpha: float = 0.0,
) -> np.ndarray:
    """Elastic pressure of a thick incompressible sphere at wall hoop stretch ``R/A``.

    Parameters
    ----------
    stretch : array_like
        Hoop stretch at the cavity wall, ``lambda = R/A`` (> 0).
    mu_pa : float
        Small-strain shear modulus, Pa.
    outer_ratio : float, optional
        ``B/A`` in the reference state (> 1); ``inf`` for an infinite body.
    model : {"neo_hookean", "quadratic"}
    alpha : float, optional
        Stiffening parameter of the quadratic law (>= 0; 0 is neo-Hookean).

    Returns
    -------
    ndarray
        Pa; closed forms in the module docstring.
    """
    _check_model(model, alpha)
    if not outer_ratio > 1:
        raise ValueError(f"outer_ratio must be > 1, got {outer_ratio}")
    lam = np.asarray(stretch, dtype=float)
    if np.any(~(lam > 0)):
        raise ValueError("stretch must be > 0")
    lam_b = np.cbrt(1.0 + (lam**3 - 1.0) / outer_ratio**3)

    def phi(x):
        return -1.0 / x - 0.25 / x**4

    p = 2.0 * mu_pa * (phi(lam) - phi(lam_b))
    if model == "quadratic" and alpha > 0:

        def psi(x):
            return 2.0 * x - x**-2 - x**-5 / 5.0 - x**-8 / 8.0

        p = (1.0 - 3.0 * alpha) * p + 2.0 * mu_pa * alpha * (psi(lam) - psi(lam_b))
    return p


def instability(outer_ratio: float) -> tuple[float, float]:
    """Peak of the neo-Hookean thick-sphere pressure: ``(lambda*, p_max / mu)``.

    ``outer_ratio = inf`` gives ``(inf, 2.5)``: the pressure rises to 5 mu / 2 only in
    the limit. A finite body peaks at a finite stretch (module docstring).
    """
    from scipy.optimize import minimize_scalar

    if not outer_ratio > 1:
        raise ValueError(f"outer_ratio must be > 1, got {outer_ratio}")
    if not np.isfinite(outer_ratio):
        return math.inf, 2.5

    def neg(s):
        return -float(cavity_pressure_pa(math.exp(s), 1.0, outer_ratio=outer_ratio))

    # The peak lies well inside 1 < lambda < 10 beta (lambda* ~ 0.3 beta at large beta).
    grid = np.linspace(0.0, math.log(10.0 * outer_ratio), 400)
    k = int(np.argmin([neg(s) for s in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(neg, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return math.exp(res.x), -float(res.fun)


def criterion_factor(
    *,
    outer_ratio: float,
    model: str = "neo_hookean",
    alpha: float = 0.0,
    critical_stretch: float | None = None,
) -> tuple[float, float]:
    """``c = p_el,crit / mu`` of the cavitation criterion and the stretch it is read at.

    ``critical_stretch=None`` is the neo-Hookean instability (the paper's 5/2 for an
    infinite body). A number is the measured stretch at Pc: ``c`` is then the largest
    elastic pressure over ``1 <= lambda <= critical_stretch`` (the instability, if it lies
    before). The quadratic law has no instability and needs a measured stretch.
    """
    _check_model(model, alpha)
    if critical_stretch is None:
        if model != "neo_hookean" or alpha > 0:
            raise ValueError(
                "the quadratic law has no cavitation instability: give the measured "
                "critical stretch (rheometry.critical_stretch: measured)"
            )
        lam_star, c = instability(outer_ratio)
        return c, lam_star
    lam_c = float(critical_stretch)
    if not (np.isfinite(lam_c) and lam_c > 1):
        raise ValueError(f"critical_stretch must be finite and > 1, got {critical_stretch}")
    lam = np.geomspace(1.0, lam_c, 2001)
    p = cavity_pressure_pa(lam, 1.0, outer_ratio=outer_ratio, model=model, alpha=alpha)
    k = int(np.argmax(p))
    if model == "neo_hookean" and alpha == 0 and k < lam.size - 1:
        lam_star, c = instability(outer_ratio)
        return c, lam_star
    return float(p[k]), float(lam[k])


@dataclass(frozen=True)
class CavitationModulus:
    """Elastic cavitation modulus of one sample (kPa); see :func:`cavitation_modulus`."""

    ok: bool
    reason: str
    e_nic_kpa: float = math.nan
    e_nic_se_kpa: float = math.nan
    mu_kpa: float = math.nan
    factor: float = math.nan
    critical_stretch: float = math.nan
    surface_kpa: float = math.nan
    e_nic_infinite_kpa: float = math.nan

    def summary(self) -> dict:
        return {
            "e_nic_kpa": self.e_nic_kpa,
            "e_nic_se_kpa": self.e_nic_se_kpa,
            "e_nic_infinite_kpa": self.e_nic_infinite_kpa,
            "criterion_factor": self.factor,
            "criterion_stretch": self.critical_stretch,
            "criterion_surface_kpa": self.surface_kpa,
        }


@dataclass(frozen=True)
class Criterion:
    """Geometry, surface tension and elastic law of the cavitation criterion (SI).

    ``needle_radius_m`` is the needle inner radius r = the cavity's stress-free radius A;
    ``outer_radius_m`` the outer radius B of the equivalent thick sphere (None: infinite
    body); ``model``, ``alpha``, ``critical_stretch`` as :func:`criterion_factor`.
    """

    needle_radius_m: float
    outer_radius_m: float | None
    surface_tension_n_m: float
    model: str = "neo_hookean"
    alpha: float = 0.0
    critical_stretch: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.needle_radius_m) and self.needle_radius_m > 0):
            raise ValueError(f"needle_radius_m must be > 0, got {self.needle_radius_m}")

    @property
    def outer_ratio(self) -> float:
        """B / r (inf for an infinite body)."""
        return (
            math.inf if self.outer_radius_m is None else self.outer_radius_m / self.needle_radius_m
        )

    @property
    def surface_kpa(self) -> float:
        """The surface term 2 gamma / r, kPa."""
        return pa_to_kpa(2.0 * self.surface_tension_n_m / self.needle_radius_m)

    def factor(self) -> tuple[float, float]:
        """``(c, lambda)`` of :func:`criterion_factor` for this criterion."""
        return criterion_factor(
            outer_ratio=self.outer_ratio,
            model=self.model,
            alpha=self.alpha,
            critical_stretch=self.critical_stretch,
        )


def cavitation_modulus(
    pc_kpa: float, criterion: Criterion, *, pc_se_kpa: float = math.nan
) -> CavitationModulus:
    """``E_nic = 3 (Pc - 2 gamma / r) / c(B/r)`` with its standard error (module docstring).

    Parameters
    ----------
    pc_kpa, pc_se_kpa : float
        Critical pressure and its standard error, kPa.
    criterion : Criterion

    Returns
    -------
    CavitationModulus
        ``ok=False`` with a reason when Pc is missing or does not exceed the surface term.
    """
    surface = criterion.surface_kpa
    if not np.isfinite(pc_kpa):
        return CavitationModulus(False, "no critical pressure", surface_kpa=surface)
    try:
        c, lam = criterion.factor()
    except ValueError as err:
        return CavitationModulus(False, f"criterion: {err}", surface_kpa=surface)
    elastic = pc_kpa - surface
    if not elastic > 0:
        return CavitationModulus(
            False,
            f"Pc {pc_kpa:.3g} kPa does not exceed the surface term 2 gamma/r = {surface:.3g} kPa",
            surface_kpa=surface,
        )
    se = 3.0 * pc_se_kpa / c if np.isfinite(pc_se_kpa) else math.nan
    return CavitationModulus(
        True,
        "",
        e_nic_kpa=3.0 * elastic / c,
        e_nic_se_kpa=se,
        mu_kpa=elastic / c,
        factor=c,
        critical_stretch=lam,
        surface_kpa=surface,
        e_nic_infinite_kpa=1.2 * elastic,
    )


def elastic_cavitation_pressure_kpa(e_kpa: float, criterion: Criterion) -> float:
    """``Pc_elastic = c E / 3 + 2 gamma / r``: the criterion run forwards (kPa)."""
    c, _ = criterion.factor()
    return c * e_kpa / 3.0 + criterion.surface_kpa


# ------------------------------------------------------------------ pressure balance


@dataclass(frozen=True)
class BalanceSetup:
    """Geometry and constants of the balance (SI).

    ``reference_radius_m`` is the stress-free cavity radius A; ``outer_radius_m`` the
    equivalent outer radius B (None: infinite body).
    """

    reference_radius_m: float
    outer_radius_m: float | None = 7e-3
    surface_tension_n_m: float = 0.072
    density_kg_m3: float = 1000.0
    model: str = "neo_hookean"
    alpha: float = 0.0

    def __post_init__(self) -> None:
        _check_model(self.model, self.alpha)
        if not (np.isfinite(self.reference_radius_m) and self.reference_radius_m > 0):
            raise ValueError(f"reference_radius_m must be > 0, got {self.reference_radius_m}")
        if self.outer_radius_m is not None and not self.outer_radius_m > self.reference_radius_m:
            raise ValueError("outer_radius_m must exceed reference_radius_m")


def balance_columns(
    radius_m: ArrayLike, velocity_m_s: ArrayLike, accel_m_s2: ArrayLike, setup: BalanceSetup
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The balance's regressors: ``g`` (elastic per unit mu), ``h`` (viscous per unit eta,
    1/s) and the known part (surface + inertia, Pa); module docstring."""
    r = np.asarray(radius_m, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    if np.any(~(r > 0)):
        raise ValueError("radius_m must be > 0")
    big_a = setup.reference_radius_m
    beta = math.inf if setup.outer_radius_m is None else setup.outer_radius_m / big_a
    g = cavity_pressure_pa(r / big_a, 1.0, outer_ratio=beta, model=setup.model, alpha=setup.alpha)
    factor = 1.0
    if setup.outer_radius_m is not None:
        factor = 1.0 - r**3 / (setup.outer_radius_m**3 + r**3 - big_a**3)
    h = 4.0 * v / r * factor
    known = 2.0 * setup.surface_tension_n_m / r + setup.density_kg_m3 * (r * a + 1.5 * v**2)
    return g, h, known


def balance_pressure_pa(
    radius_m: ArrayLike,
    velocity_m_s: ArrayLike,
    accel_m_s2: ArrayLike,
    *,
    mu_pa: float,
    eta_pa_s: float,
    setup: BalanceSetup,
) -> np.ndarray:
    """Gauge bubble pressure (Pa) the balance needs for a radius history."""
    g, h, known = balance_columns(radius_m, velocity_m_s, accel_m_s2, setup)
    return mu_pa * g + eta_pa_s * h + known


@dataclass(frozen=True)
class BalanceFit:
    """Result of :func:`fit_balance` (kPa, Pa s).

    ``eta_pa_s`` etc. are the fixed-mu fit (``mu_fixed_kpa``); ``*_joint`` the joint fit,
    whose mu and eta are reported only where ``identified`` (``identify_reason`` says
    why not otherwise). ``condition_number`` of the column-normalised weighted design;
    ``*_ci_rel`` the 95 % half-widths over the estimates. ``table`` holds the per-point
    series (growth time, measured, fixed-mu and joint balance, residuals).
    """

    ok: bool
    reason: str
    n_points: int = 0
    mu_fixed_kpa: float = math.nan
    eta_pa_s: float = math.nan
    eta_se_pa_s: float = math.nan
    eta_ci95: tuple[float, float] = (math.nan, math.nan)
    closure_rms_kpa: float = math.nan
    closure_mean_kpa: float = math.nan
    mu_joint_kpa: float = math.nan
    mu_joint_se_kpa: float = math.nan
    eta_joint_pa_s: float = math.nan
    eta_joint_se_pa_s: float = math.nan
    closure_rms_joint_kpa: float = math.nan
    closure_ratio_joint: float = math.nan
    condition_number: float = math.nan
    mu_ci_rel: float = math.nan
    eta_ci_rel: float = math.nan
    identified: bool = False
    identify_reason: str = ""
    se_inflation: float = math.nan
    noise_sd_kpa: float = math.nan
    shift_fixed_ms: float = 0.0
    shift_joint_ms: float = 0.0
    shift_joint_se_ms: float = 0.0
    eta_profile_se_pa_s: float = math.nan
    clock_prior_ms: float = 0.0
    table: pd.DataFrame = field(default_factory=pd.DataFrame)

    def summary(self) -> dict:
        ident = self.identified
        return {
            "eta_fit_pa_s": self.eta_pa_s,
            "eta_fit_se_pa_s": self.eta_se_pa_s,
            "eta_fit_ci95_lo_pa_s": self.eta_ci95[0],
            "eta_fit_ci95_hi_pa_s": self.eta_ci95[1],
            "mu_fixed_kpa": self.mu_fixed_kpa,
            "closure_rms_kpa": self.closure_rms_kpa,
            "closure_mean_kpa": self.closure_mean_kpa,
            "mu_fit_kpa": self.mu_joint_kpa if ident else math.nan,
            "mu_fit_se_kpa": self.mu_joint_se_kpa if ident else math.nan,
            "eta_joint_pa_s": self.eta_joint_pa_s if ident else math.nan,
            "eta_joint_se_pa_s": self.eta_joint_se_pa_s if ident else math.nan,
            "mu_joint_unidentified_kpa": math.nan if ident else self.mu_joint_kpa,
            "eta_joint_unidentified_pa_s": math.nan if ident else self.eta_joint_pa_s,
            "closure_rms_joint_kpa": self.closure_rms_joint_kpa,
            "closure_ratio_joint": self.closure_ratio_joint,
            "joint_condition_number": self.condition_number,
            "joint_mu_ci_rel": self.mu_ci_rel,
            "joint_eta_ci_rel": self.eta_ci_rel,
            "joint_identified": self.identified,
            "joint_reason": self.identify_reason,
            "balance_n_points": self.n_points,
            "balance_se_inflation": self.se_inflation,
            "balance_shift_ms": self.shift_joint_ms,
            "balance_shift_se_ms": self.shift_joint_se_ms,
            "balance_shift_fixed_ms": self.shift_fixed_ms,
            "balance_clock_prior_ms": self.clock_prior_ms,
        }


def joint_estimates(record: Mapping) -> tuple[float, float]:
    """The joint fit's ``(mu_kpa, eta_pa_s)`` from an :func:`analyse_sample` record,
    identified or not (the record keeps them under ``mu_fit_kpa`` / ``eta_joint_pa_s``
    when identified, else under the ``*_unidentified`` keys); NaN where there is none."""
    key = "" if record.get("joint_identified") else "_unidentified"
    mu = record.get("mu_fit_kpa" if not key else "mu_joint_unidentified_kpa")
    eta = record.get(f"eta_joint{key}_pa_s")
    return (math.nan if mu is None else mu), (math.nan if eta is None else eta)


def _ar1_inflation(resid: np.ndarray) -> float:
    """``sqrt((1 + rho1) / (1 - rho1))`` for the residuals' lag-1 autocorrelation rho1,
    where it is significant (above 1.645 / sqrt(n), one-sided 95 % for white noise);
    1 otherwise. Clipped at 0 but applied to any rho1 > 0, white noise was inflated by
    ~1 + 0.4 / sqrt(n) on average (8 % at 22 samples, measured against the bound)."""
    if resid.size < 4 or not np.any(resid):
        return 1.0
    r = resid - resid.mean()
    rho = float(np.dot(r[1:], r[:-1]) / np.dot(r, r))
    if not rho > 1.645 / math.sqrt(resid.size):
        return 1.0
    rho = min(rho, 0.95)
    return math.sqrt((1.0 + rho) / (1.0 - rho))


def _fit(fun, x0, *, prior_sd=None, n_core=None, floor_scale=False):
    """Least squares of weighted residuals ``fun(x)``, optionally with a Gaussian prior
    ``x[-1] ~ N(0, prior_sd^2)`` on the last parameter (the clock shift).

    Returns the estimates, their standard errors, the data residuals, the condition
    number of the column-normalised data Jacobian over the first ``n_core`` parameters
    and the AR(1) inflation. The covariance is ``(J^T J / (s^2 f^2) + P)^-1``: the data's
    information scaled by the residual variance ``s^2`` and the AR(1) factor ``f^2``,
    plus the prior's precision ``P`` (which the residual scale does not touch).
    """
    from scipy.optimize import least_squares

    x0 = np.asarray(x0, dtype=float)
    k = x0.size
    n_core = k if n_core is None else n_core

    def full(x):
        r = fun(x)
        return np.append(r, x[-1] / prior_sd) if prior_sd else r

    res = least_squares(full, x0, x_scale="jac", xtol=1e-12, ftol=1e-12)
    resid_w = fun(res.x)
    n = resid_w.size
    jac = res.jac[:n]
    s2 = float(np.sum(resid_w**2) / max(n - n_core, 1))
    if floor_scale:
        # Residuals in noise units, the noise measured on the log's own baseline: the
        # noise model holds unless the residuals reject it (above the 95 % chi-square
        # quantile of their degrees of freedom); max(s2, 1) would inflate every se of a
        # fit that closes by E[max(s2, 1)] (~1.1 at 20 samples).
        from scipy import stats

        dof = max(n - n_core, 1)
        s2 = s2 if s2 > float(stats.chi2.ppf(0.95, dof)) / dof else 1.0
    infl = _ar1_inflation(resid_w)
    info = jac.T @ jac / max(s2 * infl**2, 1e-300)
    if prior_sd:
        info[-1, -1] += 1.0 / prior_sd**2
    cov = np.linalg.pinv(info)
    core = jac[:, :n_core]
    norms = np.linalg.norm(core, axis=0)
    cond = float(np.linalg.cond(core / np.where(norms > 0, norms, 1.0))) if n_core > 1 else 1.0
    return res.x, np.sqrt(np.maximum(np.diag(cov), 0.0)), resid_w, cond, infl


def fit_balance(
    time_s: ArrayLike,
    pressure_kpa: ArrayLike,
    radius_m: ArrayLike,
    velocity_m_s: ArrayLike,
    accel_m_s2: ArrayLike,
    *,
    setup: BalanceSetup,
    mu_fixed_pa: float,
    sigma_kpa: float | None = None,
    max_condition: float = 10.0,
    max_rel_ci_mu: float = 0.10,
    max_rel_ci_eta: float = 0.10,
    min_points: int = 8,
    radius_fn=None,
    time_jitter_s: float = 0.0,
    clock_se_s: float = 0.0,
    max_closure_ratio: float = 2.0,
    shift_start_ms: tuple[float, float] | None = None,
) -> BalanceFit:
    """Fit the pressure balance (module docstring) to a measured pressure history.

    Parameters
    ----------
    time_s : array_like
        Growth time of each pressure sample, s (0 = first frame with the bubble), on the
        aligned clock.
    pressure_kpa : array_like
        Measured gauge pressure, kPa; NaN samples are left out.
    radius_m, velocity_m_s, accel_m_s2 : array_like
        R, Rdot, Rddot at those times (the fitted growth law).
    setup : BalanceSetup
    mu_fixed_pa : float
        Shear modulus of the fixed-mu fit, Pa (NaN: only the joint fit).
    sigma_kpa : float, optional
        Pressure noise sd (weights ``1/sigma^2``; one value: every sample alike).
    max_condition, max_rel_ci_mu, max_rel_ci_eta : float
        Identification limits of the joint fit: condition number of the (mu, eta)
        design, 95 % half-widths over the estimates.
    max_closure_ratio : float
        Largest rms of the weighted joint residuals (1 = the noise model, sensor noise
        plus stamp jitter) for which the joint fit is accepted; only with ``sigma_kpa``.
        A balance that does not close describes a misfit, not a material.
    min_points : int
        Fewest pressure samples accepted.
    radius_fn : callable, optional
        ``t -> (R, Rdot, Rddot)`` (the growth law); needed for the clock shift.
    time_jitter_s : float
        Standard deviation of the pressure time stamps about their true times, s
        (:func:`stamp_jitter_s`); each sample's weight is ``1 / (sigma^2 + (dp/dt
        jitter)^2)`` with dp/dt the slope of a first linear fit.
    clock_se_s : float
        Standard error of the pressure-movie clock alignment, s. With ``radius_fn`` and
        ``clock_se_s > 0`` both fits also estimate a clock shift ``delta`` between
        pressure and radius, ``p(t) ~ balance(R(t + delta))``, with the Gaussian prior
        ``delta ~ N(0, clock_se^2)`` (the alignment's estimate and its uncertainty):
        the shift is a nuisance parameter whose covariance with eta enters eta's
        standard error. To first order a shift is a change of eta (a Kelvin-Voigt
        stress is the elastic stress read ``eta / mu`` earlier), so the balance itself
        hardly narrows the prior: eta is only as good as the clock.

    shift_start_ms : (float, float), optional
        Start the clock shifts of the fixed-mu and the joint fit here (a refit near a
        known solution) instead of the grid search over +-4 prior sd.

    Returns
    -------
    BalanceFit
    """
    # Over 80 lines only by its signature and parameter docstring; the body is its steps.
    t, p, r, v, a = _balance_arrays(time_s, pressure_kpa, radius_m, velocity_m_s, accel_m_s2)
    n = int(t.size)
    if n < min_points:
        return BalanceFit(
            False, f"{n} pressure samples in the growth window (need {min_points})", n
        )
    clock_ms = s_to_ms(clock_se_s) if radius_fn is not None and clock_se_s > 0 else 0.0
    cols0 = balance_columns(r, v, a, setup)
    model = _balance_model(t, cols0, setup, radius_fn)
    has_sigma = bool(sigma_kpa) and np.isfinite(sigma_kpa)
    sigma = kpa_to_pa(float(sigma_kpa)) if has_sigma else 1.0
    g, h, known = cols0
    lin, sw = _balance_start(t, p, cols0, setup, radius_fn, sigma, time_jitter_s)
    out: dict = {"n_points": n, "noise_sd_kpa": pa_to_kpa(sigma) if has_sigma else math.nan}
    table = _balance_table(t, p, cols0)
    mu0 = float(lin[0]) if lin[0] > 0 else 4e3
    eta0 = float(lin[1])
    prior = clock_ms or None
    fit = _BalanceProblem(p, sw, model, n, prior, has_sigma, shift_start_ms)

    limits = (max_condition, max_rel_ci_mu, max_rel_ci_eta, max_closure_ratio)
    reason, ident, why = _balance_fits(fit, g, h, float(mu_fixed_pa), mu0, eta0, limits, out, table)
    ok = np.isfinite(out.get("eta_pa_s", math.nan)) or ident
    return BalanceFit(
        bool(ok),
        reason if not ok else "",
        identified=ident,
        identify_reason=why,
        clock_prior_ms=clock_ms,
        table=table,
        **out,
    )


def _balance_start(t, p, cols0, setup, radius_fn, sigma, time_jitter_s):
    """Start values from the linear joint fit, and the samples' weights (sensor noise
    plus stamp jitter times the first fit's slope)."""
    g, h, known = cols0
    lin, *_ = np.linalg.lstsq(np.column_stack([g, h]), p - known, rcond=None)
    slope = _balance_slope(t, lin, cols0, setup, radius_fn) if time_jitter_s > 0 else 0.0
    sw = 1.0 / np.sqrt(sigma**2 + (slope * time_jitter_s) ** 2) * np.ones(t.size)
    return lin, sw


def _balance_fits(fit, g, h, mu_fixed, mu0, eta0, limits, out, table):
    """The fixed-mu and the joint fit of :func:`fit_balance`, where their regressors do
    not vanish; adds their values to ``out`` and their columns to ``table``. Returns why
    there is no fixed-mu fit, whether mu and eta are identified and why not."""
    # Fixed mu: eta (and the clock shift).
    reason = ""
    if np.isfinite(mu_fixed) and mu_fixed > 0 and np.any(h != 0):
        values, columns = _fit_balance_fixed(fit, mu_fixed, eta0)
        out.update(values)
        for name, column in columns.items():
            table[name] = column
    elif not np.any(h != 0):
        reason = "no bubble growth in the window (Rdot = 0): eta not identified"
    else:
        reason = "no fixed shear modulus: only the joint fit"

    # Joint (mu, eta) (and the clock shift).
    ident, why = False, ""
    if np.any(g != 0) and np.any(h != 0):
        ident, why, values, columns = _fit_balance_joint(fit, mu0, eta0, limits)
        out.update(values)
        for name, column in columns.items():
            table[name] = column
    else:
        why = "a regressor vanishes in the window: mu and eta not identified"
    return reason, ident, why


def _balance_arrays(time_s, pressure_kpa, radius_m, velocity_m_s, accel_m_s2):
    """The samples of :func:`fit_balance` (s, Pa, m, m/s, m/s^2) with every value finite
    and R > 0."""
    t = np.asarray(time_s, dtype=float)
    p = kpa_to_pa(np.asarray(pressure_kpa, dtype=float))
    r = np.asarray(radius_m, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    if not (t.shape == p.shape == r.shape == v.shape == a.shape):
        raise ValueError("time, pressure, radius, velocity and acceleration differ in shape")
    good = np.isfinite(t) & np.isfinite(p) & np.isfinite(r) & np.isfinite(v) & np.isfinite(a)
    good &= r > 0
    return t[good], p[good], r[good], v[good], a[good]


def _balance_model(t, cols0, setup, radius_fn):
    """``(mu_pa, eta, delta_ms) -> balance pressure (Pa)`` at the samples, the growth law
    read ``delta_ms`` later (the columns of ``t`` where there is no shift)."""

    def columns(delta_ms):
        if radius_fn is None or delta_ms == 0:
            return cols0
        return balance_columns(*radius_fn(t + ms_to_s(delta_ms)), setup)

    def model(mu_pa, eta, delta_ms):
        gg, hh, kk = columns(delta_ms)
        return mu_pa * gg + eta * hh + kk

    model.columns = columns
    return model


def _profile_grid(fit, mu_fixed_pa=None):
    """The shift on a grid over +-4 prior sd (steps of 1/16 sd), mu and eta (or eta
    alone, with ``mu_fixed_pa``) solved linearly at each: the shifts (ms), the weighted
    RSS plus prior (noise units) and the (mu_pa, eta) at each."""
    deltas = np.linspace(-4.0, 4.0, 129) * fit.prior
    if fit.shift_start is not None:  # a refit near a known solution: no search
        deltas = np.array([fit.shift_start[0 if mu_fixed_pa is not None else 1]])
    costs = np.full(deltas.size, np.inf)
    coefs = np.full((deltas.size, 2), np.nan)
    for i, delta in enumerate(deltas):
        gg, hh, kk = fit.model.columns(delta)
        y = fit.sw * (fit.p - kk)
        if mu_fixed_pa is not None:
            y = y - fit.sw * mu_fixed_pa * gg
            design = (fit.sw * hh)[:, None]
        else:
            design = np.column_stack([fit.sw * gg, fit.sw * hh])
        if not (np.all(np.isfinite(design)) and np.all(np.isfinite(y))):
            continue  # a shift beyond the growth law's domain: no cost there
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        if np.all(np.isfinite(coef)):
            costs[i] = float(np.sum((y - design @ coef) ** 2)) + (delta / fit.prior) ** 2
            coefs[i] = (mu_fixed_pa, coef[0]) if mu_fixed_pa is not None else coef
    return deltas, costs, coefs


def _profile_start(grid):
    """Start values ``(mu_pa, eta, delta_ms)`` of a fit with the clock shift: the lowest
    cost of :func:`_profile_grid` (None if none is finite). The balance is linear in
    (mu, eta) at a given shift, but not in the shift: a sample crossing the growth
    law's t = 0 puts a kink in the objective, and a local search from delta = 0 stops
    there (measured: a 1 ms shift of a 1 kHz log recovered as 0, eta 27 % low,
    noise-free)."""
    deltas, costs, coefs = grid
    if not np.any(np.isfinite(costs)):
        return None
    k = int(np.argmin(costs))
    return float(coefs[k, 0]), float(coefs[k, 1]), float(deltas[k])


def _profile_eta_se(fit, grid, delta_ms: float) -> float:
    """eta's 95 % half-width from the profile over the clock shift (:func:`_profile_grid`
    of the joint fit), expressed as an se (over 1.96; noise units): the half-range of
    eta over the shifts within the 95 % chi-square quantile (3.84) of the lowest cost
    plus prior, and 1.96 x eta's conditional se at the fitted shift, in quadrature.
    Where the objective is not quadratic in the shift (a sample crossing the law's
    t = 0 bends it) the local curvature, and with it the Cramer-Rao bound at the
    estimate, is narrower than the data allow: measured on E_6000_b2 of the demo
    (seed 0, 1 kHz), eta +22 % with a bound of 6 % (95 % half-width 9.8 %), the
    profile's half-width 12 %."""
    _, costs, coefs = grid
    near = costs <= np.min(costs) + 3.841  # chi-square(1) 95 %
    half = 0.5 * float(np.ptp(coefs[near, 1])) if near.any() else math.inf
    gg, hh, _ = fit.model.columns(delta_ms)
    design = np.column_stack([fit.sw * gg, fit.sw * hh])
    cond = math.sqrt(float(np.linalg.pinv(design.T @ design)[1, 1]))
    return math.hypot(half, 1.96 * cond) / 1.96


def _balance_table(t, p, cols0) -> pd.DataFrame:
    """Per-sample table of :class:`BalanceFit` before the fits' columns."""
    g, h, known = cols0
    return pd.DataFrame(
        {
            "time_ms": s_to_ms(t),
            "pressure_kpa": pa_to_kpa(p),
            "elastic_per_mu": g,
            "viscous_per_eta_1_s": h,
            "known_kpa": pa_to_kpa(known),
        }
    )


@dataclass(frozen=True)
class _BalanceProblem:
    """What the fixed-mu and the joint fit of :func:`fit_balance` share: the pressures
    (Pa), their weights, the balance model, the sample count, the clock prior (ms, None
    without the clock shift) and whether the weights are the noise model."""

    p: np.ndarray
    sw: np.ndarray
    model: object
    n: int
    prior: float | None
    has_sigma: bool
    shift_start: tuple[float, float] | None = None

    @property
    def extra(self) -> list:
        return [0.0] if self.prior else []


def _fit_balance_fixed(fit: _BalanceProblem, mu_fixed: float, eta0: float):
    """Fixed-mu fit: eta (and the clock shift). Returns the :class:`BalanceFit` values
    and the table columns."""
    from scipy import stats

    p, sw, model, prior = fit.p, fit.sw, fit.model, fit.prior

    def fun_fixed(x):
        return sw * (p - model(mu_fixed, x[0], x[1] if prior else 0.0))

    x0 = [eta0, *fit.extra]
    start = _profile_start(_profile_grid(fit, mu_fixed)) if prior else None
    if start is not None:
        x0 = [start[1], start[2]]
    est, se, resid_w, _, infl = _fit(
        fun_fixed, x0, prior_sd=prior, n_core=1, floor_scale=fit.has_sigma
    )
    resid = resid_w / sw
    tq = float(stats.t.ppf(0.975, max(fit.n - 1, 1)))
    values = dict(
        mu_fixed_kpa=pa_to_kpa(mu_fixed),
        eta_pa_s=float(est[0]),
        eta_se_pa_s=float(se[0]),
        eta_ci95=(float(est[0] - tq * se[0]), float(est[0] + tq * se[0])),
        closure_rms_kpa=pa_to_kpa(float(np.sqrt(np.mean(resid**2)))),
        closure_mean_kpa=pa_to_kpa(float(np.mean(resid))),
        se_inflation=infl,
        shift_fixed_ms=float(est[1]) if prior else 0.0,
    )
    columns = {
        "balance_fixed_kpa": pa_to_kpa(p - resid),
        "residual_fixed_kpa": pa_to_kpa(resid),
    }
    return values, columns


def _fit_balance_joint(fit: _BalanceProblem, mu0: float, eta0: float, limits: tuple):
    """Joint (mu, eta) fit (and the clock shift). ``limits``: the condition number, the
    relative 95 % half-widths of mu and eta and the closure ratio accepted. Returns
    whether mu and eta are identified, why not, the :class:`BalanceFit` values and the
    table columns."""
    from scipy import stats

    p, sw, model, prior = fit.p, fit.sw, fit.model, fit.prior

    def fun_joint(x):
        return sw * (p - model(kpa_to_pa(x[0]), x[1], x[2] if prior else 0.0))

    x0 = [pa_to_kpa(mu0), eta0, *fit.extra]
    grid = _profile_grid(fit) if prior else None
    start = _profile_start(grid) if prior else None
    if start is not None and start[0] > 0:
        x0 = [pa_to_kpa(start[0]), start[1], start[2]]
    est, se, resid_w, cond, _ = _fit(
        fun_joint, x0, prior_sd=prior, n_core=2, floor_scale=fit.has_sigma
    )
    resid = resid_w / sw
    tq = float(stats.t.ppf(0.975, max(fit.n - 2, 1)))
    mu_j, eta_j = kpa_to_pa(float(est[0])), float(est[1])
    se_mu, se_eta = kpa_to_pa(float(se[0])), float(se[1])
    rel_mu = tq * se_mu / abs(mu_j) if mu_j else math.inf
    rel_eta = tq * se_eta / abs(eta_j) if eta_j else math.inf
    closure_ratio = float(np.sqrt(np.mean(resid_w**2))) if fit.has_sigma else math.nan
    shift = float(est[2]) if prior else 0.0
    problems = _joint_problems(
        cond, rel_mu, rel_eta, mu_j, eta_j, closure_ratio, shift, prior, limits
    )
    values = dict(
        eta_profile_se_pa_s=_profile_eta_se(fit, grid, shift)
        if prior and fit.shift_start is None
        else math.nan,
        mu_joint_kpa=pa_to_kpa(mu_j),
        mu_joint_se_kpa=pa_to_kpa(se_mu),
        eta_joint_pa_s=eta_j,
        eta_joint_se_pa_s=se_eta,
        closure_rms_joint_kpa=pa_to_kpa(float(np.sqrt(np.mean(resid**2)))),
        closure_ratio_joint=closure_ratio,
        condition_number=cond,
        mu_ci_rel=rel_mu,
        eta_ci_rel=rel_eta,
        shift_joint_ms=shift,
        shift_joint_se_ms=float(se[2]) if prior else 0.0,
    )
    columns = {
        "balance_joint_kpa": pa_to_kpa(p - resid),
        "residual_joint_kpa": pa_to_kpa(resid),
    }
    return not problems, "; ".join(problems), values, columns


def _joint_problems(cond, rel_mu, rel_eta, mu_j, eta_j, closure_ratio, shift, prior, limits):
    """Why a joint fit does not identify mu and eta (empty: it does)."""
    max_condition, max_rel_ci_mu, max_rel_ci_eta, max_closure_ratio = limits
    problems = []
    if not cond <= max_condition:
        problems.append(f"condition number {cond:.3g} > {max_condition:g}")
    if not rel_mu <= max_rel_ci_mu:
        problems.append(f"mu 95 % half-width {100 * rel_mu:.3g} % > {100 * max_rel_ci_mu:g} %")
    if not rel_eta <= max_rel_ci_eta:
        problems.append(f"eta 95 % half-width {100 * rel_eta:.3g} % > {100 * max_rel_ci_eta:g} %")
    if mu_j <= 0 or eta_j < 0:
        problems.append(
            f"unphysical joint fit (mu {pa_to_kpa(mu_j):.3g} kPa, eta {eta_j:.3g} Pa s)"
        )
    if closure_ratio > max_closure_ratio:
        problems.append(
            f"the balance does not close (rms residual {closure_ratio:.3g} x the noise "
            f"> {max_closure_ratio:g})"
        )
    if prior and abs(shift) > 3.0 * prior:
        problems.append(
            f"clock shift {shift:.3g} ms beyond 3 se ({prior:.3g} ms) of the "
            "alignment: the balance and the collapse disagree"
        )
    return problems


def _balance_slope(t, lin, cols, setup, radius_fn) -> np.ndarray:
    """dp/dt of a first linear fit of the balance at each sample (Pa/s): the weights
    turn the stamp jitter into pressure error through it (the elastic term rises by
    ~1 kPa/ms at the first frame, so a stamp off by 0.6 ms weighs as much as several
    counts of noise there)."""
    n = t.size
    slope = np.zeros(n)
    if n <= 2:
        return slope
    if radius_fn is not None:
        eps = 1e-4

        def at(dt):
            gg, hh, kk = balance_columns(*radius_fn(t + dt), setup)
            return lin[0] * gg + lin[1] * hh + kk

        slope = (at(eps) - at(-eps)) / (2 * eps)
    else:  # sorted unique times: equal stamps (ms stamps at >= 1 kHz) share a slope
        g, h, known = cols
        times, inverse = np.unique(t, return_inverse=True)
        if times.size > 2:
            start = lin[0] * g + lin[1] * h + known
            mean = np.bincount(inverse, start) / np.bincount(inverse)
            slope = np.gradient(mean, times)[inverse]
    return np.nan_to_num(slope, nan=0.0, posinf=0.0, neginf=0.0)


# ------------------------------------------------------------- information limit


@dataclass(frozen=True)
class BalanceBound:
    """Cramer-Rao bound of the balance fit (:func:`balance_bound`): the smallest standard
    errors of mu (kPa) and eta (Pa s) any unbiased estimator can reach with the given
    samples, noise, clock prior and growth-law uncertainty; the clock shift's (ms); the
    number of pressure samples; eta's bound over eta."""

    mu_se_kpa: float
    eta_se_pa_s: float
    shift_se_ms: float
    n_points: int
    eta_rel: float


def balance_bound(
    time_s: ArrayLike,
    law: tuple[float, float, float, float],
    *,
    setup: BalanceSetup,
    mu_pa: float,
    eta_pa_s: float,
    sigma_kpa: float,
    time_jitter_s: float = 0.0,
    clock_se_s: float = 0.0,
    growth_cov: np.ndarray | None = None,
    reference_is_r0: bool = True,
) -> BalanceBound:
    """Cramer-Rao bound of (mu, eta) from the pressure balance, with every nuisance free.

    The parameters are ``theta = (mu, eta, delta, r0, r1, tau[, nu])``: the material,
    the clock shift ``delta`` (the fit's ``p(t) = balance(R(t + delta))``) and the
    growth law (``law = (r0_mm, r1_mm, tau_ms, nu)``; ``nu`` is a parameter only where
    ``growth_cov`` is 4 x 4). The information is the pressure samples'
    ``J^T W J``, ``W = diag 1 / (sigma^2 + (dp/dt s_t)^2)`` (the fit's noise model:
    sensor noise plus stamp jitter through the local slope), plus the clock prior's
    ``1 / clock_se^2`` on delta and the frames' information ``growth_cov^-1`` on the
    growth law. The bound is the (mu, eta) block of the inverse.

    Parameters
    ----------
    time_s : array_like
        Growth times of the pressure samples (s, the true clock).
    law : tuple
        Growth law ``(r0_mm, r1_mm, tau_ms, nu)`` at which the bound is evaluated.
    setup : BalanceSetup
        Geometry; with ``reference_is_r0`` its reference radius follows r0 (the
        ``growth_r0`` reference: A moves with the growth law's R0).
    mu_pa, eta_pa_s : float
        The material at which the bound is evaluated.
    sigma_kpa : float
        Pressure noise sd per sample, kPa.
    time_jitter_s : float
        Stamp jitter sd, s.
    clock_se_s : float
        Clock prior's sd, s: 0 = the clock exact (no delta), ``inf`` = delta free with
        no prior.
    growth_cov : ndarray, optional
        Covariance of the growth law from the frames (3 x 3 or 4 x 4, mm, ms); None: the
        growth law exact.
    """
    t = np.asarray(time_s, dtype=float)
    t = t[np.isfinite(t)]
    n = int(t.size)
    r0, r1, tau, nu = (float(x) for x in law)
    k_growth = 0 if growth_cov is None else int(np.shape(growth_cov)[0])
    with_clock = clock_se_s > 0

    def pressure(x):
        mu, eta, delta = x[0], x[1], x[2]
        g_law = [r0, r1, tau, nu]
        g_law[:k_growth] = x[3 : 3 + k_growth]
        ref = mm_to_m(g_law[0]) if reference_is_r0 else setup.reference_radius_m
        s = dataclasses.replace(setup, reference_radius_m=ref)
        return balance_pressure_pa(
            *_law_onset_held(t + delta, g_law), mu_pa=mu, eta_pa_s=eta, setup=s
        )

    x0 = np.array([mu_pa, eta_pa_s, 0.0, r0, r1, tau, nu][: 3 + k_growth], dtype=float)
    steps = np.maximum(np.abs(x0) * 1e-6, 1e-9)
    steps[2] = 1e-7  # s
    jac = np.empty((n, x0.size))
    for j, h in enumerate(steps):
        up, down = x0.copy(), x0.copy()
        up[j] += h
        down[j] -= h
        jac[:, j] = (pressure(up) - pressure(down)) / (2.0 * h)
    var = kpa_to_pa(sigma_kpa) ** 2 + (jac[:, 2] * time_jitter_s) ** 2
    info = jac.T @ (jac / var[:, None])
    keep = np.ones(x0.size, dtype=bool)
    if not with_clock:
        keep[2] = False
    elif np.isfinite(clock_se_s):
        info[2, 2] += 1.0 / clock_se_s**2
    if k_growth:
        info[3:, 3:] += np.linalg.inv(np.asarray(growth_cov, dtype=float))
    try:
        cov = np.linalg.inv(info[np.ix_(keep, keep)])
    except np.linalg.LinAlgError:
        return BalanceBound(math.inf, math.inf, math.inf, n, math.inf)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    eta_se = float(se[1])
    return BalanceBound(
        mu_se_kpa=pa_to_kpa(float(se[0])),
        eta_se_pa_s=eta_se,
        shift_se_ms=s_to_ms(float(se[2])) if with_clock else 0.0,
        n_points=n,
        eta_rel=eta_se / abs(eta_pa_s) if eta_pa_s else math.inf,
    )


# --------------------------------------------------------- where sphericity is weak


def spherical_vs_axisym(
    mechanics_table: pd.DataFrame,
    aspect_ratio: ArrayLike,
    *,
    material,
    outer_radius_m: float | None,
    velocity_m_s: ArrayLike | None = None,
    ar_threshold: float = 1.2,
) -> tuple[pd.DataFrame, dict]:
    """The mechanics stage's FE wall stress against the spherical thick-sphere closed form.

    Parameters
    ----------
    mechanics_table : DataFrame
        ``results/mechanics/{sample}.csv`` (contract columns).
    aspect_ratio : array_like
        AR at each of its time steps (the smoothed AR the FE was driven with).
    material : cavrheo.mechanics.Material
        The constants the mechanics stage used.
    outer_radius_m : float or None
        Outer radius of the thick sphere, m.
    velocity_m_s : array_like, optional
        dR/dt at the steps (default: finite differences).
    ar_threshold : float
        AR above which the spherical balance is suspected.

    Returns
    -------
    table : DataFrame
        ``time_ms``, ``ar``, ``fe_wall_stress_kpa``, ``sphere_wall_stress_kpa``,
        ``sphere_minus_fe_rel`` (over the peak FE wall stress).
    summary : dict
        ``sphere_vs_axisym_rel_ar_gt`` / ``_ar_le`` (largest |relative difference| where
        AR > threshold / <= threshold), ``n_steps_ar_gt``, ``ar_threshold``,
        ``sphere_vs_axisym_model``; NaN unless the level is ``fe_axisym`` (the other
        levels are spherical themselves).
    """
    from cavrheo.mechanics import closed_form_history

    model = str(mechanics_table["model"].iloc[0]) if len(mechanics_table) else "none"
    summary = {
        "sphere_vs_axisym_model": model,
        "ar_threshold": ar_threshold,
        "sphere_vs_axisym_rel_ar_gt": math.nan,
        "sphere_vs_axisym_rel_ar_le": math.nan,
        "n_steps_ar_gt": 0,
    }
    empty = pd.DataFrame(
        columns=["time_ms", "ar", "fe_wall_stress_kpa", "sphere_wall_stress_kpa",
                 "sphere_minus_fe_rel"]
    )  # fmt: skip
    if len(mechanics_table) < 3 or model != "fe_axisym":
        return empty, summary
    t = ms_to_s(mechanics_table["time_ms"].to_numpy(float))
    radius = mm_to_m(mechanics_table["radius_mm"].to_numpy(float))
    fe = _fe_wall_stress_kpa(mechanics_table)
    ar = np.asarray(aspect_ratio, dtype=float)
    if ar.shape != t.shape or not np.all(np.isfinite(radius)):
        return empty, summary
    el, vi = closed_form_history(
        t, radius, material=material, outer_radius_m=outer_radius_m, velocity_m_s=velocity_m_s
    )
    sphere = pa_to_kpa(el + vi)
    peak = float(np.nanmax(np.abs(fe))) if np.any(np.isfinite(fe)) else math.nan
    rel = (sphere - fe) / peak if peak and np.isfinite(peak) else np.full_like(fe, np.nan)
    table = pd.DataFrame(
        {
            "time_ms": s_to_ms(t),
            "ar": ar,
            "fe_wall_stress_kpa": fe,
            "sphere_wall_stress_kpa": sphere,
            "sphere_minus_fe_rel": rel,
        }
    )
    summary.update(_ar_split(rel, ar, ar_threshold))
    return table, summary


def _fe_wall_stress_kpa(mechanics_table: pd.DataFrame) -> np.ndarray:
    """Elastic plus viscous FE wall stress of the mechanics table, kPa."""
    return mechanics_table["wall_stress_elastic_kpa"].to_numpy(float) + mechanics_table[
        "wall_stress_viscous_kpa"
    ].to_numpy(float)


def _ar_split(rel: np.ndarray, ar: np.ndarray, ar_threshold: float) -> dict:
    """Largest |relative difference| above and at or below the AR threshold, and the
    number of steps above (the :func:`spherical_vs_axisym` summary values)."""
    finite = np.isfinite(rel)
    high = finite & (ar > ar_threshold)
    low = finite & (ar <= ar_threshold)
    return dict(
        sphere_vs_axisym_rel_ar_gt=float(np.max(np.abs(rel[high]))) if high.any() else math.nan,
        sphere_vs_axisym_rel_ar_le=float(np.max(np.abs(rel[low]))) if low.any() else math.nan,
        n_steps_ar_gt=int(high.sum()),
    )


# ------------------------------------------------------------------- verification


def _row(check, expected, got, model, cpu_s, unit="Pa", note=""):
    rel = abs(got - expected) / abs(expected) if expected != 0 else abs(got)
    return {
        "check": check,
        "expected": float(expected),
        "got": float(got),
        "rel_error": float(rel),
        "model": model,
        "cpu_s": float(cpu_s),
        "unit": unit,
        "note": note,
    }


def _fe_pressure(stretch, outer_ratio, *, n_elements, bulk_ratio=1e4, r0=1e-3, mu=1000.0):
    """1D FE elastic cavity pressure over mu along a stretch history (quasi-static)."""
    from cavrheo.fe_cavity import solve_history, sphere_1d
    from cavrheo.mechanics import Material

    lam = np.asarray(stretch, dtype=float)
    disc = sphere_1d(r0, outer_ratio * r0, n_elements=n_elements)
    t = np.linspace(0.0, 1.0, lam.size)
    a = r0 * lam
    res = solve_history(
        disc, Material(mu_pa=mu, bulk_ratio=bulk_ratio).law(), t, a, np.ones_like(a),
        np.gradient(a, t),
    )  # fmt: skip
    if not res.ok:
        raise RuntimeError(res.reason)
    return res.wall_stress_elastic_pa / mu, disc.description


def _peak(x, y):
    """Vertex of the parabola through the largest sample and its neighbours."""
    k = int(np.clip(np.argmax(y), 1, y.size - 2))
    c = np.polyfit(x[k - 1 : k + 2], y[k - 1 : k + 2], 2)
    return float(c[2] - c[1] ** 2 / (4.0 * c[0])) if c[0] < 0 else float(y[k])


def _growth(r0, r1, tau, t):
    u = np.exp(-t / tau)
    return r0 + r1 * (1 - u), r1 / tau * u, -r1 / tau**2 * u


def verification_rows(*, quick: bool = True) -> pd.DataFrame:
    """Checks of the criterion and of the balance fit (mechanics verification format).

    Rows: the paper's E and VE criterion numbers; the criterion's lambda -> inf limit
    5 mu / 2 against the 1D FE (Richardson extrapolation of lambda = 10, 20 in a
    B/A = 1e4 body); the finite-size instability pressure against the peak of the 1D FE
    pressure-stretch curve at B/A = 5, 10, 50; eta (and mu) recovery on a closed-form
    balance history with sensor-like noise, and on a pressure history computed by the 1D
    FE (viscous Kelvin-Voigt gel, A = 150 um, B = 7 mm).
    """
    rows = []
    n_el = 24 if quick else 48
    gamma, r_needle = 0.072, 150e-6
    rows += _verify_criterion(gamma, r_needle)
    rows += _verify_fe_criterion(n_el)
    # eta recovery on closed-form balance histories (E 500 ul/min-like growth).
    setup = BalanceSetup(reference_radius_m=r_needle, outer_radius_m=7e-3)
    mu, eta = 4190.0, 6.0
    t = np.arange(0.0, 0.11, 1.0 / 500.0)
    r, v, a = _growth(0.87e-3, 1.93e-3, 0.0276, t)
    rows += _verify_balance(setup, mu, eta, t, r, v, a)
    rows += _verify_fe_history(setup, mu, eta, t, r, v, a, r_needle, n_el)
    return pd.DataFrame(rows)


def _verify_criterion(gamma, r_needle) -> list:
    """:func:`verification_rows`: the paper's E and VE criterion numbers."""
    rows = []
    for gel, pc, expected, note in (
        ("e", 11.39, 12.5, "issue: ~12.5 kPa (compression 12.58)"),
        ("ve", 14.85, 16.7, "issue: ~16.7 kPa (compression 13.09; the excess is viscous)"),
    ):
        start = time.process_time()
        res = cavitation_modulus(pc, Criterion(r_needle, None, gamma))
        rows.append(
            _row(
                f"criterion_infinite_body_{gel}_gel_pc_{pc:g}kpa",
                expected,
                res.e_nic_kpa,
                "closed_form",
                time.process_time() - start,
                unit="kPa",
                note=f"E = 6/5 (Pc - 2 gamma/r), gamma 0.072 N/m, r 150 um; {note}",
            )
        )

    return rows


def _verify_fe_criterion(n_el) -> list:
    """:func:`verification_rows`: the criterion's limits against the 1D FE."""
    rows = []
    # lambda -> inf: p = 5/2 mu - 2 mu / lambda + O(lambda^-4), so 2 p(20) - p(10).
    start = time.process_time()
    lam = np.r_[np.geomspace(1.0, 10.0, 24), np.geomspace(10.0, 20.0, 8)[1:]]
    p, desc = _fe_pressure(lam, 1e4, n_elements=48, bulk_ratio=1e5)
    i10, i20 = int(np.argmin(abs(lam - 10))), int(np.argmin(abs(lam - 20)))
    rows.append(
        _row(
            "criterion_limit_5mu_over_2_fe_1d",
            2.5,
            2.0 * p[i20] - p[i10],
            "fe_1d",
            time.process_time() - start,
            unit="1 (p/mu)",
            note=f"Richardson 2 p(20) - p(10); {desc}, kappa/mu 1e5",
        )
    )
    for beta in (5.0, 10.0, 50.0):
        start = time.process_time()
        lam_star, c = instability(beta)
        lam = np.geomspace(1.0, 3.0 * lam_star, 40)
        p, desc = _fe_pressure(lam, beta, n_elements=n_el)
        rows.append(
            _row(
                f"finite_size_criterion_b_over_a_{beta:g}_fe_1d",
                c,
                _peak(np.log(lam), p),
                "fe_1d",
                time.process_time() - start,
                unit="1 (p/mu)",
                note=f"peak of p(lambda) at lambda* = {lam_star:.4g}; {desc}",
            )
        )

    return rows


def _verify_balance(setup, mu, eta, t, r, v, a) -> list:
    """:func:`verification_rows`: eta and mu recovery on closed-form balance histories."""
    rows = []
    exact = pa_to_kpa(balance_pressure_pa(r, v, a, mu_pa=mu, eta_pa_s=eta, setup=setup))
    rng = np.random.default_rng(11)
    for label, noise in (("noise_free", 0.0), ("noise_0.1kpa", 0.1)):
        start = time.process_time()
        measured = exact + rng.normal(0.0, noise, t.size) if noise else exact
        fit = fit_balance(t, measured, r, v, a, setup=setup, mu_fixed_pa=mu,
                          sigma_kpa=noise or None)  # fmt: skip
        cpu = time.process_time() - start
        note = f"{t.size} samples at 500 Hz, mu 4.19 kPa, eta 6 Pa s, {label}"
        rows.append(_row(f"eta_recovery_balance_{label}", eta, fit.eta_pa_s, "closed_form",
                         cpu, unit="Pa s", note="mu fixed; " + note))  # fmt: skip
        rows.append(_row(f"eta_joint_recovery_balance_{label}", eta, fit.eta_joint_pa_s,
                         "closed_form", cpu, unit="Pa s", note="joint fit; " + note))  # fmt: skip
        rows.append(_row(f"mu_joint_recovery_balance_{label}", pa_to_kpa(mu), fit.mu_joint_kpa,
                         "closed_form", cpu, unit="kPa", note="joint fit; " + note))  # fmt: skip

    return rows


def _verify_fe_history(setup, mu, eta, t, r, v, a, r_needle, n_el) -> list:
    """:func:`verification_rows`: eta and mu recovery on a 1D FE pressure history."""
    rows = []
    # The same history computed by the 1D FE: A = 150 um grown to R0, then the growth law.
    from cavrheo.fe_cavity import solve_history, sphere_1d
    from cavrheo.mechanics import Material

    start = time.process_time()
    t_pre = np.linspace(-0.02, 0.0, 12)[:-1]
    r_pre = r_needle + (0.87e-3 - r_needle) * np.sin(0.5 * np.pi * (t_pre + 0.02) / 0.02) ** 2
    v_pre = np.gradient(r_pre, t_pre)
    t_fe = np.r_[t_pre, t[::2]]
    r_fe = np.r_[r_pre, r[::2]]
    v_fe = np.r_[v_pre, v[::2]]
    disc = sphere_1d(r_needle, 7e-3, n_elements=n_el)
    law = Material(mu_pa=mu, eta_pa_s=eta).law()
    res = solve_history(disc, law, t_fe, r_fe, np.ones_like(r_fe), v_fe)
    grow = t_fe >= 0
    p_fe = (res.wall_stress_elastic_pa + res.wall_stress_viscous_pa)[grow]
    _, _, known = balance_columns(r_fe[grow], v_fe[grow], a[::2], setup)
    fit = fit_balance(t_fe[grow], pa_to_kpa(p_fe + known), r_fe[grow], v_fe[grow], a[::2],
                      setup=setup, mu_fixed_pa=mu)  # fmt: skip
    cpu = time.process_time() - start
    note = f"FE pressure history ({disc.description}), mu fixed 4.19 kPa"
    rows.append(_row("eta_recovery_fe_1d_history", eta, fit.eta_pa_s, "fe_1d", cpu,
                     unit="Pa s", note=note))  # fmt: skip
    rows.append(_row("mu_joint_recovery_fe_1d_history", pa_to_kpa(mu), fit.mu_joint_kpa, "fe_1d",
                     cpu, unit="kPa", note="joint fit; " + note))  # fmt: skip
    return rows


# ------------------------------------------------------------------ one experiment

DEFAULT_OPTIONS = {
    "elastic_model": "neo_hookean",
    "quadratic_alpha": 0.0,
    "critical_stretch": "instability",
    "reference": "growth_r0",
    "mu_source": "compression",
    "max_condition": 10.0,
    "max_rel_ci_mu": 0.10,
    "max_rel_ci_eta": 0.10,
    "ar_threshold": 1.2,
    "min_points": 8,
    "clock_nuisance": True,
    "steady_sampling": True,
    "movie_collapse_se_frames": 0.2887,  # 1/sqrt(12): a uniform phase within the frame
    "collapse_instant": "shrink",  # or "midpoint"
    "movie_exposure_frames": 0.5,  # exposure / frame interval (1/480 s at 240 fps)
    "growth_uncertainty": True,  # the growth law's covariance in the balance's se
    "mu_fixed_rel_sd": 0.05,  # a sample's mu about the gel's fixed value (relative sd)
    "eta_reported": "joint",  # joint | identified | fixed_mu (_reported_eta)
    "identify_by": "bound",  # bound | interval (_identified_by_bound)
    "max_closure_ratio": 2.0,
}


def _num(value) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        return math.nan
    return out if math.isfinite(out) else math.nan


def check_options(options: dict | None) -> dict:
    """The rheometry options merged over :data:`DEFAULT_OPTIONS`; ValueError naming the
    key for an unknown key or an inconsistent combination."""
    opts = dict(DEFAULT_OPTIONS)
    for key, value in (options or {}).items():
        if key not in DEFAULT_OPTIONS:
            raise ValueError(f"rheometry.{key}: unknown key (known: {sorted(DEFAULT_OPTIONS)})")
        opts[key] = value
    _check_model(opts["elastic_model"], float(opts["quadratic_alpha"]))
    if opts["critical_stretch"] not in CRITICAL_STRETCH:
        raise ValueError(f"rheometry.critical_stretch must be one of {CRITICAL_STRETCH}")
    if opts["reference"] not in REFERENCES:
        raise ValueError(f"rheometry.reference must be one of {REFERENCES}")
    if opts["identify_by"] not in IDENTIFY_BY:
        raise ValueError(f"rheometry.identify_by must be one of {IDENTIFY_BY}")
    if opts["eta_reported"] not in ETA_REPORTED:
        raise ValueError(f"rheometry.eta_reported must be one of {ETA_REPORTED}")
    if not float(opts["mu_fixed_rel_sd"]) >= 0:
        raise ValueError("rheometry.mu_fixed_rel_sd must be >= 0")
    if opts["collapse_instant"] not in ("shrink", "midpoint"):
        raise ValueError("rheometry.collapse_instant must be 'shrink' or 'midpoint'")
    if not 0.0 <= float(opts["movie_exposure_frames"]) <= 1.0:
        raise ValueError("rheometry.movie_exposure_frames must lie in [0, 1]")
    if opts["mu_source"] not in ("compression", "e_nic"):
        raise ValueError("rheometry.mu_source must be 'compression' or 'e_nic'")
    if opts["elastic_model"] == "quadratic" and opts["critical_stretch"] == "instability":
        raise ValueError(
            "rheometry.critical_stretch: the quadratic law has no cavitation instability; "
            "use 'measured' with elastic_model: quadratic"
        )
    return opts


def analyse_sample(
    *,
    pressure_table: pd.DataFrame,
    pressure_meta: dict,
    kinetics: dict,
    align: dict,
    frames: pd.DataFrame,
    mechanics_table: pd.DataFrame,
    gel: dict,
    needle_radius_m: float,
    outer_radius_m: float | None,
    options: dict | None = None,
    fitted: dict | None = None,
) -> tuple[dict, pd.DataFrame, pd.DataFrame]:
    """Criterion, balance fit and sphericity check of one experiment.

    Parameters
    ----------
    pressure_table, pressure_meta
        ``results/pressure/{sample}.csv`` and its JSON (``pc_kpa``, ``pc_se_kpa``,
        ``noise_sd_kpa``).
    kinetics, align
        The growth fit and the clock alignment records.
    frames, mechanics_table
        ``results/frames/{sample}.csv`` and ``results/mechanics/{sample}.csv``.
    gel : dict
        The gel's config entry (``youngs_modulus_kpa``, ``c10_kpa``, ``viscosity_pa_s``,
        ``surface_tension_n_m``, ``density_kg_m3``, ``prony``).
    needle_radius_m, outer_radius_m : float
        Needle inner radius (criterion, and the ``needle`` reference) and the equivalent
        outer radius of the sample.
    options : dict
        ``rheometry:`` config block (:data:`DEFAULT_OPTIONS`).
    fitted : dict, optional
        Fitted materials of this gel (``c10_kpa``): the compression modulus then comes
        from the fit, not from the config.

    Returns
    -------
    record : dict
        ``rheometry_status`` (``ok`` / ``flagged``), ``rheometry_reason`` and the values
        (kPa, Pa s) that go into samples.csv.
    balance : DataFrame
        Per pressure sample in the growth window (:class:`BalanceFit` ``table``).
    sphericity : DataFrame
        :func:`spherical_vs_axisym` table.
    """
    # Over 80 lines only by its signature and parameter docstring; the body is its steps.
    opts = check_options(options)
    reasons: list[str] = []
    gamma, e_comp, mu_comp_kpa = _sample_gel(gel, fitted)
    record: dict = {
        "rheometry_status": "ok",
        "rheometry_reason": "",
        "elastic_model": opts["elastic_model"],
        "balance_reference": opts["reference"],
        "mu_source": opts["mu_source"],
        "e_compression_kpa": e_comp,
    }
    law, fps, has_growth, t_end = _sample_growth(kinetics, frames)

    # 1. Criterion.
    geometry = (needle_radius_m, outer_radius_m, gamma)
    modulus = _sample_criterion(opts, law, t_end, geometry, pressure_meta, e_comp, record, reasons)

    # 2. Balance.
    offset = _num(align.get("offset_s"))
    t0 = _num(kinetics.get("growth_t0_movie_s"))
    fit = None
    if not has_growth:
        reasons.append("balance: no growth-law fit")
    elif not (np.isfinite(offset) and np.isfinite(t0)) or not len(pressure_table):
        reasons.append("balance: no aligned pressure")
    else:
        mu_fixed = mu_comp_kpa if opts["mu_source"] == "compression" else modulus.mu_kpa
        movie_se = math.nan
        if align.get("method", "collapse") == "collapse":
            shift, movie_se = _sample_collapse_instant(
                opts, law, kinetics, frames, fps, align, record
            )
            offset += shift
        pressure = (pressure_table, pressure_meta, align)
        growth_cov = _growth_covariance(law, kinetics, frames, t0)
        fit = _sample_balance(
            opts,
            law,
            (offset, t0, t_end, fps, movie_se, growth_cov),
            geometry,
            gel,
            mu_fixed,
            pressure,
            record,
            reasons,
        )
    balance = fit.table if fit is not None else pd.DataFrame()

    # 3. Where the spherical assumption is weak: the mechanics FE against the sphere.
    sphericity = pd.DataFrame()
    if has_growth and len(mechanics_table) >= 3 and np.isfinite(t0):
        sphericity = _sample_sphericity(
            opts, law, t0, kinetics, frames, mechanics_table, gel, mu_comp_kpa, geometry, record
        )
    if reasons:
        record.update(rheometry_status="flagged", rheometry_reason="; ".join(reasons))
    return record, balance, sphericity


def _sample_gel(gel: dict, fitted: dict | None):
    """Surface tension (N/m), compression Young's modulus and shear modulus (kPa) of
    the gel (the fitted C10 where there is one)."""
    gamma = _num(gel.get("surface_tension_n_m"))
    gamma = gamma if np.isfinite(gamma) else 0.072
    c10 = _num((fitted or {}).get("c10_kpa"))
    e_comp = 6.0 * c10 if np.isfinite(c10) else float(gel["youngs_modulus_kpa"])
    # The neo-Hookean fit of the compression data, mu = 2 C10 (as the mechanics stage),
    # not E/3: the paper's stated VE modulus (13.09 kPa) is not 6 C10 (11.88 kPa).
    mu_comp_kpa = 2.0 * (c10 if np.isfinite(c10) else float(gel["c10_kpa"]))
    return gamma, e_comp, mu_comp_kpa


def _law_m(tt, law):
    """Growth law ``(r0, r1, tau, nu)`` at ``tt`` (s): R, Rdot, Rddot in m, m/s, m/s^2."""
    from cavrheo.growth import growth_accel_mm_s2, growth_law_mm, growth_velocity_mm_s

    r0, r1, tau, nu = law
    return (
        mm_to_m(growth_law_mm(tt, r0, r1, tau, nu=nu)),
        mm_to_m(growth_velocity_mm_s(tt, r0, r1, tau, nu=nu)),
        mm_to_m(growth_accel_mm_s2(tt, r0, r1, tau, nu=nu)),
    )


def _law_onset_held(tt, law):
    """:func:`_law_m` with the onset's state before the law's t = 0 (R, Rdot, Rddot of
    t = 0): the balance's model of a sample the clock shift moves before the first
    frame with the bubble, where the line pressure has just reached the onset pressure
    (the law itself holds R at R0 there but lets Rdot grow as exp(-t/tau), a viscous
    term no sample measures)."""
    return _law_m(np.maximum(np.asarray(tt, dtype=float), 0.0), law)


def _sample_growth(kinetics: dict, frames: pd.DataFrame):
    """Growth law ``(r0_mm, r1_mm, tau_ms, nu)`` of the kinetics record, the movie's
    frame rate, whether there is a growth fit and the window's end (s)."""
    from cavrheo.sidecar import growth_law  # here: importing scipy costs each start-up

    law = growth_law(kinetics)
    r0, r1, tau = law.r0_mm, law.r1_mm, law.tau_ms
    nu = _num(law.nu)
    nu = nu if np.isfinite(nu) else 1.0
    n_frames = _num(kinetics.get("n_growth_frames"))
    n_frames = int(n_frames) if np.isfinite(n_frames) and n_frames > 0 else 0
    fps = math.nan
    if len(frames) > 1:
        fps = 1.0 / float(np.median(np.diff(frames["time_s"].to_numpy(float))))
    has_growth = np.isfinite(r0) and np.isfinite(r1) and np.isfinite(tau) and n_frames >= 2
    t_end = (n_frames - 1) / fps if has_growth and np.isfinite(fps) else math.nan
    last, t0 = _num(kinetics.get("last_growth_frame")), _num(kinetics.get("growth_t0_movie_s"))
    if np.isfinite(t_end) and np.isfinite(last) and np.isfinite(t0):
        t_end = frame_time_s(frames, int(last), fps) - t0  # the frames' clock: drops counted
    return (r0, r1, tau, nu), fps, has_growth, t_end


def _sample_criterion(opts, law, t_end, geometry, pressure_meta, e_comp, record, reasons):
    """Step 1 of :func:`analyse_sample`: the cavitation modulus; adds to ``record`` and
    ``reasons``."""
    from cavrheo.growth import growth_law_mm

    needle_radius_m, outer_radius_m, gamma = geometry
    r0, r1, tau, nu = law
    lam_c = None
    if opts["critical_stretch"] == "measured":
        lam_c = math.nan
        if np.isfinite(t_end):
            lam_c = mm_to_m(float(growth_law_mm(t_end, r0, r1, tau, nu=nu))) / needle_radius_m
    crit = Criterion(
        needle_radius_m=needle_radius_m,
        outer_radius_m=outer_radius_m,
        surface_tension_n_m=gamma,
        model=opts["elastic_model"],
        alpha=float(opts["quadratic_alpha"]),
        critical_stretch=lam_c,
    )
    pc = _num(pressure_meta.get("pc_kpa"))
    modulus = cavitation_modulus(pc, crit, pc_se_kpa=_num(pressure_meta.get("pc_se_kpa")))
    record.update(modulus.summary())
    if modulus.ok:
        pc_el = elastic_cavitation_pressure_kpa(e_comp, crit)
        record.update(
            pc_elastic_kpa=pc_el,
            pc_excess_kpa=pc - pc_el,
            e_nic_over_compression=modulus.e_nic_kpa / e_comp,
        )
    else:
        reasons.append(f"E_nic: {modulus.reason}")
    return modulus


def _sample_balance_times(opts, t_log, offset, t0, t_end, record):
    """Growth times of the pressure samples (s, the steady sampling's where asked) and
    the mask of those in the growth window; adds the time source to ``record``."""
    t_g = t_log - offset - t0
    # The growth window and a margin of 5 % of it each side (at least 5 ms), on the log.
    margin = max(0.05 * t_end, 5e-3)
    near = (t_g >= -margin) & (t_g <= t_end + margin)
    steady_se = math.nan
    if opts["steady_sampling"]:
        steady, steady_se, steady_why = steady_times_s(t_log[near])
        record["balance_times"] = "steady" if np.isfinite(steady_se) else "stamps"
        if np.isfinite(steady_se):
            t_g[near] = steady - offset - t0
        else:
            record["balance_times_reason"] = steady_why
    inside = near & (t_g >= 0.0) & (t_g <= t_end)
    jitter = stamp_jitter_s(t_g[inside])
    if np.isfinite(steady_se):
        record["balance_stamp_jitter_ms"] = s_to_ms(stamp_jitter_s(t_log[inside]))
        jitter = steady_se
    return t_g[inside], inside, jitter


def _sample_balance(opts, law, window, geometry, gel, mu_fixed_kpa, pressure, record, reasons):
    """Step 2 of :func:`analyse_sample`: the balance fit on the aligned pressure; adds to
    ``record`` and ``reasons``."""
    from cavrheo.alignment import collapse_offset_se_s

    needle_radius_m, outer_radius_m, gamma = geometry
    offset, t0, t_end, fps, movie_se, growth_cov = window
    pressure_table, pressure_meta, align = pressure
    t_log = pressure_table["time_s"].to_numpy(float)
    t_g, inside, jitter = _sample_balance_times(opts, t_log, offset, t0, t_end, record)
    p_g = pressure_table["pressure_kpa"].to_numpy(float)[inside]
    clock_se = 0.0  # a per-sample override is taken as exact (the align stage's se 0)
    if align.get("method", "collapse") == "collapse":
        clock_se = collapse_offset_se_s(
            pressure_collapse_se_s=_num(pressure_meta.get("t_collapse_se_s")),
            # a collapse fitted on steady times carries the line's se, not the stamps'
            stamp_jitter_s=0.0
            if pressure_meta.get("t_collapse_times") == "steady"
            else stamp_jitter_s(t_log[inside]),
            pressure_dt_s=1.0 / _num(pressure_meta.get("sample_rate_hz")),
            frame_dt_s=1.0 / fps,
            movie_se_frames=movie_se * fps
            if np.isfinite(movie_se)
            else float(opts["movie_collapse_se_frames"]),
        )

    def setup_of(law_i):
        ref = needle_radius_m if opts["reference"] == "needle" else mm_to_m(law_i[0])
        return BalanceSetup(
            reference_radius_m=ref,
            outer_radius_m=outer_radius_m,
            surface_tension_n_m=gamma,
            density_kg_m3=float(gel.get("density_kg_m3", 1000.0)),
            model=opts["elastic_model"],
            alpha=float(opts["quadratic_alpha"]),
        )

    def run(law_i, mu_scale=1.0, shift_start_ms=None):
        r, v, a = _law_onset_held(t_g, law_i)
        setup = setup_of(law_i)
        return fit_balance(
            t_g,
            p_g,
            r,
            v,
            a,
            setup=setup,
            mu_fixed_pa=kpa_to_pa(mu_fixed_kpa) * mu_scale,
            sigma_kpa=_num(pressure_meta.get("noise_sd_kpa")),
            max_condition=float(opts["max_condition"]),
            max_rel_ci_mu=float(opts["max_rel_ci_mu"]),
            max_rel_ci_eta=float(opts["max_rel_ci_eta"]),
            min_points=int(opts["min_points"]),
            radius_fn=lambda tt: _law_onset_held(tt, law_i),
            time_jitter_s=jitter,
            max_closure_ratio=float(opts["max_closure_ratio"]),
            clock_se_s=clock_se if opts["clock_nuisance"] else 0.0,
            shift_start_ms=shift_start_ms,
        )

    run.setup = setup_of
    fit = run(law)
    if opts["growth_uncertainty"] and fit.ok and growth_cov is not None:
        fit = _with_growth_uncertainty(fit, law, growth_cov, run, opts, record)
    rel_mu = float(opts["mu_fixed_rel_sd"])
    if rel_mu > 0 and fit.ok and np.isfinite(fit.eta_pa_s):
        # the fixed mu is the gel's, not this sample's: its spread enters eta's se
        moved = run(law, 1.0 + rel_mu, (fit.shift_fixed_ms, fit.shift_joint_ms))
        from_mu = abs(moved.eta_pa_s - fit.eta_pa_s) if np.isfinite(moved.eta_pa_s) else 0.0
        record["eta_fixed_se_from_mu_pa_s"] = from_mu
        se = math.hypot(fit.eta_se_pa_s, from_mu)
        half = (fit.eta_ci95[1] - fit.eta_ci95[0]) / 2.0
        tq = half / fit.eta_se_pa_s if fit.eta_se_pa_s > 0 else 1.96
        fit = dataclasses.replace(
            fit, eta_se_pa_s=se, eta_ci95=(fit.eta_pa_s - tq * se, fit.eta_pa_s + tq * se)
        )
    record["balance_clock_se_ms"] = s_to_ms(clock_se)
    record["balance_time_jitter_ms"] = s_to_ms(jitter)
    record.update(fit.summary())
    record.update(_reported_eta(opts, fit))
    by_bound = opts["identify_by"] == "bound" and record["eta_fit_source"] == "joint"
    if by_bound:
        clock = clock_se if opts["clock_nuisance"] else 0.0
        noise = (_num(pressure_meta.get("noise_sd_kpa")), jitter, clock)
        record.update(_identified_by_bound(opts, fit, t_g, law, run, noise, growth_cov))
    if not fit.ok:
        reasons.append(f"balance: {fit.reason}")
    elif by_bound and not record["eta_identified"]:
        reasons.append(f"eta not identified: {record['eta_identify_reason']}")
    elif not by_bound and not fit.identified:
        reasons.append(f"mu and eta not jointly identified: {fit.identify_reason}")
    # A negative viscosity is unphysical whichever eta is reported: with the joint eta in
    # eta_fit_pa_s it says the fixed mu (eta_fixed_mu_pa_s) does not fit this sample.
    if fit.ok and fit.eta_pa_s < 0:
        reasons.append(
            f"eta with mu fixed is negative ({fit.eta_pa_s:.3g} Pa s): the fixed mu does "
            "not fit this sample"
        )
    return fit


ETA_REPORTED = ("joint", "identified", "fixed_mu")
IDENTIFY_BY = ("bound", "interval")


def _identified_by_bound(opts, fit, t_g, law, run, noise, growth_cov) -> dict:
    """``eta_identified`` of a joint-sourced eta by the information limit at the
    estimate (``identify_by: bound``): the Cramer-Rao bound (:func:`balance_bound`) at
    the joint fit's mu, eta and shift, with the fit's noise model, clock prior and the
    growth law's covariance, gives 95 % half-widths of mu and eta within
    ``max_rel_ci_mu`` / ``max_rel_ci_eta``. The fit's own se is the bound plus hedges
    (the AR(1) inflation, a residual variance above the noise model, the delta method's
    finite steps): on the balance demo 5-17 % above it (median per log rate) while the
    error itself is at the bound, so the interval rule missed about half of the
    identifiable samples. The soundness checks (condition, closure, physical values,
    clock shift) have already passed where the eta is joint-sourced."""
    from scipy import stats

    sigma_kpa, jitter_s, clock_se_s = noise
    setup = run.setup(law)
    cov = growth_cov if opts["growth_uncertainty"] else None
    mu_pa, eta = kpa_to_pa(fit.mu_joint_kpa), fit.eta_joint_pa_s
    try:
        bound = balance_bound(
            t_g + ms_to_s(fit.shift_joint_ms), law, setup=setup, mu_pa=mu_pa, eta_pa_s=eta,
            sigma_kpa=sigma_kpa, time_jitter_s=jitter_s, clock_se_s=clock_se_s,
            growth_cov=cov, reference_is_r0=opts["reference"] == "growth_r0",
        )  # fmt: skip
    except (ValueError, np.linalg.LinAlgError) as err:
        return {"eta_identified": False, "eta_identify_reason": f"no information bound: {err}"}
    tq = float(stats.t.ppf(0.975, max(fit.n_points - 2, 1)))
    # the bound is local: where the profile over the shift is wider, the profile's
    profile = fit.eta_profile_se_pa_s if np.isfinite(fit.eta_profile_se_pa_s) else 0.0
    se_eta = max(float(bound.eta_se_pa_s), float(profile))
    rel_eta = tq * se_eta / abs(eta) if eta else math.inf
    rel_mu = tq * kpa_to_pa(bound.mu_se_kpa) / abs(mu_pa) if mu_pa else math.inf
    why = []
    if not rel_eta <= float(opts["max_rel_ci_eta"]):
        why.append(f"eta 95 % half-width {100 * rel_eta:.3g} % > "
                   f"{100 * float(opts['max_rel_ci_eta']):g} % at the information limit")  # fmt: skip
    if not rel_mu <= float(opts["max_rel_ci_mu"]):
        why.append(f"mu 95 % half-width {100 * rel_mu:.3g} % > "
                   f"{100 * float(opts['max_rel_ci_mu']):g} % at the information limit")  # fmt: skip
    return {
        "eta_bound_se_pa_s": bound.eta_se_pa_s,
        "eta_profile_se_pa_s": fit.eta_profile_se_pa_s,
        "mu_bound_se_kpa": bound.mu_se_kpa,
        "eta_bound_ci_rel": rel_eta,
        "eta_identified": not why,
        "eta_identify_reason": "; ".join(why),
    }


def _reported_eta(opts: dict, fit: BalanceFit) -> dict:
    """The sample's eta in ``eta_fit_pa_s`` (its se, interval and ``closure_rms_kpa``
    with it) and ``eta_fit_source``, by ``eta_reported``:

    - ``joint`` (default): the joint fit's eta wherever that fit is sound (condition
      number, closure, a physical mu and eta, the clock shift within 3 se) even when its
      interval is wider than ``max_rel_ci_eta``; the fixed-mu eta otherwise. On the
      balance demo it is 5 % off (median) where the fixed-mu eta is 55 % off: a 5 %
      error of the gel's mu is a large error of eta, the elastic term dominating.
    - ``identified``: the joint eta only where identified (``joint_identified``).
    - ``fixed_mu``: always the fixed-mu eta.

    ``eta_identified`` says whether the reported eta's 95 % interval passes the
    identification limits (a fixed-mu eta: its own half-width within
    ``max_rel_ci_eta``). The fixed-mu values stay in ``eta_fixed_mu_pa_s`` etc.
    Where the joint eta is reported, ``mu_fit_kpa`` / ``mu_fit_se_kpa`` are the same
    fit's mu (the pair the closure was computed with), and ``mu_identified`` says
    whether its 95 % half-width is within ``max_rel_ci_mu``: mu is often identified
    to a few per cent where eta is not.
    """
    from scipy import stats

    out = {
        "eta_fixed_mu_pa_s": fit.eta_pa_s,
        "eta_fixed_mu_se_pa_s": fit.eta_se_pa_s,
        "closure_rms_fixed_kpa": fit.closure_rms_kpa,
        "eta_fit_source": "fixed_mu",
    }
    fixed_rel = (fit.eta_ci95[1] - fit.eta_ci95[0]) / 2.0 / abs(fit.eta_pa_s)
    out["eta_identified"] = bool(fit.ok and fixed_rel <= float(opts["max_rel_ci_eta"]))
    if not np.isfinite(fit.eta_joint_pa_s):
        return out
    sound = not _joint_problems(
        fit.condition_number, 0.0, 0.0, kpa_to_pa(fit.mu_joint_kpa), fit.eta_joint_pa_s,
        fit.closure_ratio_joint, fit.shift_joint_ms, fit.clock_prior_ms or None,
        (float(opts["max_condition"]), math.inf, math.inf, float(opts["max_closure_ratio"])),
    )  # fmt: skip
    choice = opts["eta_reported"]
    if (choice == "joint" and sound) or (choice == "identified" and fit.identified):
        tq = float(stats.t.ppf(0.975, max(fit.n_points - 2, 1)))
        eta, se = fit.eta_joint_pa_s, fit.eta_joint_se_pa_s
        out.update(
            eta_fit_pa_s=eta,
            eta_fit_se_pa_s=se,
            eta_fit_ci95_lo_pa_s=eta - tq * se,
            eta_fit_ci95_hi_pa_s=eta + tq * se,
            closure_rms_kpa=fit.closure_rms_joint_kpa,
            eta_fit_source="joint",
            eta_identified=bool(fit.identified),
            # The same fit's mu beside its eta: a pair, whether or not eta is identified.
            mu_fit_kpa=fit.mu_joint_kpa,
            mu_fit_se_kpa=fit.mu_joint_se_kpa,
        )
    out["mu_identified"] = bool(
        np.isfinite(out.get("mu_fit_kpa", math.nan))
        and fit.mu_ci_rel <= float(opts["max_rel_ci_mu"])
    )
    return out


def _growth_covariance(law, kinetics, frames, t0):
    """Covariance of the growth law's parameters ``(r0_mm, r1_mm, tau_ms[, nu])`` from
    its Jacobian on the growth frames (``s^2 (J^T J)^-1``, frames beyond 4 robust sd of
    the residuals left out, as the growth fit's outliers); None when it cannot be
    formed."""
    from cavrheo.growth import _covariance, _model_and_jac
    from cavrheo.robust import robust_sd
    from cavrheo.window import growth_frames

    onset, last = kinetics.get("onset_frame"), _num(kinetics.get("last_growth_frame"))
    if onset is None or not np.isfinite(last):
        return None
    grow = growth_frames(frames, onset_frame=onset, last_frame=int(last))
    r0, r1, tau, nu = law
    richards = abs(nu - 1.0) > 1e-12
    params = np.array([r0, r1, tau, nu] if richards else [r0, r1, tau], dtype=float)
    t_ms = s_to_ms(grow["time_s"].to_numpy(float) - t0)
    model, jac = _model_and_jac(t_ms, params, richards)
    resid = grow["r_eff_mm"].to_numpy(float) - model
    keep = np.isfinite(resid)
    if keep.sum() > params.size + 2:
        keep &= np.abs(resid - np.median(resid[keep])) <= 4.0 * robust_sd(resid[keep])
    cov = _covariance(jac[keep], resid[keep]) if keep.sum() > params.size else None
    return cov if cov is not None and np.all(np.isfinite(cov)) else None


def _with_growth_uncertainty(fit, law, cov, run, opts, record):
    """``fit`` with the growth law's parameter covariance ``cov`` added to the standard
    errors of eta (fixed mu), mu and eta (joint) by the delta method: each parameter
    moved by its se, the balance refitted (``run(law)``), the slopes ``d est / d param``
    through ``cov``. The joint fit's identification is judged again on the new se."""
    from scipy import stats

    base = np.array([fit.eta_pa_s, fit.mu_joint_kpa, fit.eta_joint_pa_s])
    n_par = cov.shape[0]
    slopes = np.zeros((3, n_par))
    for i in range(n_par):
        step = math.sqrt(max(cov[i, i], 0.0))
        if not step > 0:
            continue
        moved = list(law)
        moved[i] += step
        other = run(tuple(moved), 1.0, (fit.shift_fixed_ms, fit.shift_joint_ms))
        est = np.array([other.eta_pa_s, other.mu_joint_kpa, other.eta_joint_pa_s])
        slopes[:, i] = np.where(np.isfinite(est) & np.isfinite(base), (est - base) / step, 0.0)
    var = np.einsum("ki,ij,kj->k", slopes, cov, slopes)
    se_fixed = math.hypot(fit.eta_se_pa_s, math.sqrt(var[0]))
    se_mu = math.hypot(fit.mu_joint_se_kpa, math.sqrt(var[1]))
    se_eta = math.hypot(fit.eta_joint_se_pa_s, math.sqrt(var[2]))
    record.update(
        balance_growth_eta_fixed_se_pa_s=math.sqrt(var[0]),
        balance_growth_mu_se_kpa=math.sqrt(var[1]),
        balance_growth_eta_se_pa_s=math.sqrt(var[2]),
    )
    tq1 = float(stats.t.ppf(0.975, max(fit.n_points - 1, 1)))
    tq2 = float(stats.t.ppf(0.975, max(fit.n_points - 2, 1)))
    mu_j, eta_j = kpa_to_pa(fit.mu_joint_kpa), fit.eta_joint_pa_s
    rel_mu = tq2 * kpa_to_pa(se_mu) / abs(mu_j) if mu_j else math.inf
    rel_eta = tq2 * se_eta / abs(eta_j) if eta_j else math.inf
    limits = (
        float(opts["max_condition"]),
        float(opts["max_rel_ci_mu"]),
        float(opts["max_rel_ci_eta"]),
        float(opts["max_closure_ratio"]),
    )
    problems = _joint_problems(
        fit.condition_number, rel_mu, rel_eta, mu_j, eta_j, fit.closure_ratio_joint,
        fit.shift_joint_ms, fit.clock_prior_ms or None, limits,
    )  # fmt: skip
    return dataclasses.replace(
        fit,
        eta_se_pa_s=se_fixed,
        eta_ci95=(fit.eta_pa_s - tq1 * se_fixed, fit.eta_pa_s + tq1 * se_fixed),
        mu_joint_se_kpa=se_mu,
        eta_joint_se_pa_s=se_eta,
        mu_ci_rel=rel_mu,
        eta_ci_rel=rel_eta,
        identified=not problems and np.isfinite(eta_j),
        identify_reason="; ".join(problems),
    )


def _sample_collapse_instant(opts, law, kinetics, frames, fps, align, record):
    """The movie's collapse instant within its frame gap (:func:`cavrheo.window.
    collapse_instant`, ``collapse_instant: shrink``) or the gap's midpoint: the change
    of the clock offset (s, added to the alignment's, which used the midpoint) and the
    instant's se (s; NaN with ``midpoint``: ``movie_collapse_se_frames`` then)."""
    from cavrheo.growth import growth_law_mm
    from cavrheo.window import collapse_instant, growth_frames

    last = _num(kinetics.get("last_growth_frame"))
    t0 = _num(kinetics.get("growth_t0_movie_s"))
    if opts["collapse_instant"] != "shrink" or not (
        np.isfinite(last) and np.isfinite(fps) and np.isfinite(t0)
    ):
        record["collapse_instant_method"] = "midpoint"
        return 0.0, math.nan
    r0, r1, tau, nu = law

    def radius_mm(t_movie):
        return growth_law_mm(np.asarray(t_movie) - t0, r0, r1, tau, nu=nu)

    grow = growth_frames(frames, onset_frame=kinetics["onset_frame"], last_frame=int(last))
    resid = grow["r_eff_mm"].to_numpy(float) / radius_mm(grow["time_s"].to_numpy(float)) - 1
    rel_sd = float(np.sqrt(np.mean(resid**2))) if resid.size else 0.003
    after = frames[frames["frame"] > last].sort_values("frame")
    seen = (after["detected"] == 1) & after["r_eff_mm"].notna()
    if "quality" in after:
        seen &= after["quality"].isin(["ok", "clipped"])
    # the run of frames that still show the bubble, up to the first that does not
    run = after[np.cumprod(seen.to_numpy()) == 1]
    at_last = frames.loc[frames["frame"] == last, "time_s"]
    t_last = float(at_last.iloc[0]) if len(at_last) else last / fps
    t_mid = _num(align.get("t_collapse_movie_s"))
    t_mid = t_mid if np.isfinite(t_mid) else t_last + 0.5 / fps
    est = collapse_instant(
        run["time_s"].to_numpy(float)[:6],
        run["r_eff_mm"].to_numpy(float)[:6],
        t_last_s=t_last,
        frame_dt_s=1.0 / fps,
        peak_radius_mm=radius_mm,
        radius_rel_sd=rel_sd,
        exposure_frames=float(opts["movie_exposure_frames"]),
    )
    record.update(
        collapse_instant_method=est.method,
        collapse_instant_frames=est.n_frames,
        collapse_instant_shift_ms=s_to_ms(t_mid - est.t_s),
        collapse_instant_se_ms=s_to_ms(est.se_s),
    )
    return t_mid - est.t_s, est.se_s


def _sample_sphericity(
    opts, law, t0, kinetics, frames, mechanics_table, gel, mu_comp_kpa, geometry, record
):
    """Step 3 of :func:`analyse_sample`: the mechanics FE against the sphere where the
    bubble is not round; adds the summary to ``record``."""
    from cavrheo.mechanics import Material
    from cavrheo.window import growth_frames, smooth_aspect_ratio

    outer_radius_m = geometry[1]
    t_s = ms_to_s(mechanics_table["time_ms"].to_numpy(float))
    ar = np.ones_like(t_s)
    detected = growth_frames(
        frames, onset_frame=kinetics["onset_frame"], last_frame=kinetics["last_growth_frame"]
    )
    if len(detected):
        smooth = smooth_aspect_ratio(detected["time_s"].to_numpy(), detected["ar"].to_numpy())
        ar = np.interp(t_s + t0, detected["time_s"], smooth)
    prony = gel["prony"]
    material = Material(
        mu_pa=kpa_to_pa(mu_comp_kpa),
        eta_pa_s=float(gel["viscosity_pa_s"]),
        prony_g=(prony["g1"], prony["g2"]),
        prony_tau_s=(min_to_s(prony["tau1_min"]), min_to_s(prony["tau2_min"])),
    )
    sphericity, summary = spherical_vs_axisym(
        mechanics_table,
        ar,
        material=material,
        outer_radius_m=outer_radius_m,
        velocity_m_s=_law_m(t_s, law)[1],
        ar_threshold=float(opts["ar_threshold"]),
    )
    record.update(summary)
    record["ar_max"] = float(np.nanmax(ar)) if ar.size else math.nan
    return sphericity
