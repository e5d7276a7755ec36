"""Verification of the mechanics hierarchy: closed-form checks and convergence studies.

Each check is a small function registered in :data:`CHECKS`, in the order of the table;
it receives the shared :class:`Setup` (the reference gel and the prescribed histories)
and returns its rows. :func:`verification_table` runs them all. Other verifications
(e.g. of rheometry) add their own rows by concatenating their tables with this one.

Reference gel: Table 1's E-gel mean C10 and Table 2's E-gel Prony series
(:mod:`cavrheo.reference`), a viscosity inside the study's range. Stresses are in Pa.
"Large domain" is 100 R0 (1D) and a 60 R0 x 60 R0 cylinder section (2D), where the
thick-sphere correction (A/B)^3 is below 1e-5. Relative errors of a history are the
largest deviation over the peak of the expected curve.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd

from cavrheo import reference
from cavrheo.fe_cavity import cylinder_axisym, solve_history, sphere_1d
from cavrheo.growth import growth_law_mm, growth_velocity_mm_s
from cavrheo.materials import neo_hookean_nominal_stress
from cavrheo.mechanics import (
    INFINITE_OUTER_FACTOR,
    Material,
    cavity_pressure_infinite_pa,
    cavity_pressure_thick_sphere_pa,
    closed_form_history,
    kelvin_voigt_wall_stress_pa,
)
from cavrheo.units import kpa_to_pa, min_to_s, s_to_ms

__all__ = ["CHECKS", "Setup", "check", "verification_table"]

COLUMNS = ("check", "expected", "got", "rel_error", "model", "cpu_s", "unit", "note")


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


def _elastic_row(check, expected, res, model, cpu_s, note, step=-1):
    """A row comparing the FE elastic wall stress at ``step`` with ``expected`` (Pa)."""
    return _row(
        check, float(expected), float(res.wall_stress_elastic_pa[step]), model, cpu_s, note=note
    )


def _error_row(check, err, model, cpu_s, note):
    """A row whose quantity is itself a relative error (expected 0, rel_error = err)."""
    return _row(check, 0.0, err, model, cpu_s, unit="1", note=note) | {"rel_error": err}


def _timed(fn):
    start = time.process_time()
    out = fn()
    return out, time.process_time() - start


def _max_rel(got, expected) -> float:
    """Largest |got - expected| over the peak |expected|."""
    return float(np.max(np.abs(got - expected)) / np.max(np.abs(expected)))


def growth_history(r0_m, r1_m, tau_s, fps, n_tau=5.0):
    """``(t, R, Rdot)`` of the growth law (eq. 12, 13) sampled at the frame rate, SI.

    The law is linear in R0 and R1, so lengths in m come back in m.
    """
    t = np.arange(0.0, n_tau * tau_s, 1.0 / fps)
    tau_ms = s_to_ms(tau_s)
    return (
        t,
        growth_law_mm(t, r0_m, r1_m, tau_ms),
        growth_velocity_mm_s(t, r0_m, r1_m, tau_ms),
    )


@dataclass(frozen=True)
class Setup:
    """What every check shares: the reference gel and the prescribed histories.

    Attributes
    ----------
    quick : bool
        Small meshes and few steps (well under 30 s of CPU).
    outer_radius_m : float
        Outer radius of the thick-sphere check (m), with ``r0_m``.
    r0_m : float
        Reference cavity radius of every check (m).
    """

    quick: bool = True
    outer_radius_m: float = 5e-3
    r0_m: float = 1e-3

    @property
    def c10_pa(self) -> float:
        return kpa_to_pa(reference.TABLE1_C10_MEAN_E_KPA)

    @property
    def mu_pa(self) -> float:
        return 2.0 * self.c10_pa

    @property
    def elastic(self) -> Material:
        return Material(mu_pa=self.mu_pa)

    @property
    def viscous(self) -> Material:
        return Material(mu_pa=self.mu_pa, eta_pa_s=reference.CHECK_VISCOSITY_PA_S)

    @property
    def prony(self) -> Material:
        g1, g2, tau1_min, tau2_min = reference.TABLE2_PRONY["E"]
        return Material(
            mu_pa=self.mu_pa,
            prony_g=(g1, g2),
            prony_tau_s=(min_to_s(tau1_min), min_to_s(tau2_min)),
        )

    @property
    def viscoelastic(self) -> Material:
        prony = self.prony
        return Material(
            mu_pa=self.mu_pa,
            eta_pa_s=reference.CHECK_VISCOSITY_PA_S,
            prony_g=prony.prony_g,
            prony_tau_s=prony.prony_tau_s,
        )

    @cached_property
    def big_1d(self):
        """The 1D mesh of an infinite body: outer radius 100 R0, 24 elements."""
        return sphere_1d(self.r0_m, INFINITE_OUTER_FACTOR * self.r0_m, n_elements=24)

    @property
    def big_axisym_m(self) -> float:
        """Radius and half-height of the 2D "large domain" (m)."""
        return 60.0 * self.r0_m

    @cached_property
    def load(self):
        """Elastic load steps to stretch 4: ``(t, R, AR = 1, Rdot)``."""
        t = np.linspace(0.0, 1.0, 9)
        a = self.r0_m * np.linspace(1.0, 4.0, 9)
        return t, a, np.ones_like(a), np.full_like(a, 3.0 * self.r0_m)

    @cached_property
    def exact_load(self) -> np.ndarray:
        """Infinite-body cavity pressure (Pa) along :attr:`load`."""
        return cavity_pressure_infinite_pa(self.load[1] / self.r0_m, self.mu_pa)

    def solve_load(self, disc, material: Material | None = None):
        return solve_history(disc, (material or self.elastic).law(), *self.load)

    @cached_property
    def growth(self):
        """A growth history like E 500 ul/min at 240 fps: R0 1 mm, R1 2 mm, tau 30 ms."""
        return growth_history(self.r0_m, 2.0 * self.r0_m, 0.03, 240.0, n_tau=3.0)

    @cached_property
    def kelvin_voigt(self) -> np.ndarray:
        """``4 eta Rdot / R`` (Pa) along :attr:`growth`."""
        _, a, v = self.growth
        eta = reference.CHECK_VISCOSITY_PA_S
        return kelvin_voigt_wall_stress_pa(a, v, eta_pa_s=eta, r0_m=self.r0_m)

    @cached_property
    def relaxation(self):
        """Small ramp to stretch 1.01 over 10 s, then held to 1200 s: ``(t, R, Rdot)``."""
        t = np.r_[np.linspace(0.0, 10.0, 6), np.geomspace(20.0, 1200.0, 12)]
        a = self.r0_m * (1.0 + 0.01 * np.minimum(t / 10.0, 1.0))
        v = np.where(t < 10.0, 0.01 * self.r0_m / 10.0, 0.0)
        return t, a, v

    @cached_property
    def relaxation_exact_pa(self) -> float:
        """The hereditary closed form's elastic wall stress at the end of the hold (Pa)."""
        t, a, v = self.relaxation
        qlv, _ = closed_form_history(t, a, material=self.prony, outer_radius_m=None, velocity_m_s=v)
        return float(qlv[-1])


def _solve(disc, material: Material, history):
    """The FE history of ``(t, R, Rdot)`` for a spherical cavity (AR = 1)."""
    t, a, v = history
    return solve_history(disc, material.law(), t, a, np.ones_like(a), v)


def _load_study(s: Setup, cases, model: str):
    """The elastic load history to stretch 4 on each ``(check, disc, note)``: the rows,
    and the last solution."""
    rows, res = [], None
    for name, disc, note in cases:
        res, cpu = _timed(lambda disc=disc: s.solve_load(disc))
        rows.append(_elastic_row(name, float(s.exact_load[-1]), res, model, cpu, note))
    return rows, res


Check = Callable[[Setup], list[dict]]
CHECKS: list[Check] = []


def check(fn: Check) -> Check:
    """Register a check; the table lists the checks in registration order."""
    CHECKS.append(fn)
    return fn


# ----------------------------------------------------------------------- closed forms


@check
def table_s1_compression(s: Setup) -> list[dict]:
    """Table S1 scene: 78 % uniaxial compression, homogeneous, no mesh."""
    ref = reference.TABLE_S1_COMPRESSION
    got, cpu = _timed(lambda: float(neo_hookean_nominal_stress(ref["stretch"], s.c10_pa)))
    note = "2 C10 (lambda - 1/lambda^2), C10 = 2.095 kPa, lambda = 0.22"
    return [
        _row(
            "table_s1_compression_78pct",
            kpa_to_pa(ref["stress_kpa"]),
            got,
            "closed_form",
            cpu,
            note=note,
        )
    ]


@check
def table1_youngs_modulus(s: Setup) -> list[dict]:
    """E = 6 C10 (incompressible, E = 3 mu) of Table 1's E gels against the printed E."""
    got = kpa_to_pa(6.0 * np.mean(reference.TABLE1_C10_KPA["E"]))
    expected = kpa_to_pa(reference.YOUNGS_MODULUS_KPA["E"])
    note = "E = 6 C10 (mean of Table 1, E gels) against 12.58 kPa"
    return [_row("table1_youngs_modulus_e_gel", expected, got, "closed_form", 0.0, note=note)]


@check
def thick_sphere_limit(s: Setup) -> list[dict]:
    """The thick sphere tends to the infinite body as B/A grows."""
    got, cpu = _timed(lambda: float(cavity_pressure_thick_sphere_pa(4.0, s.mu_pa, outer_ratio=1e4)))
    expected = float(cavity_pressure_infinite_pa(4.0, s.mu_pa))
    note = "B/A = 1e4 against mu/2 (5 - 4/l - 1/l^4), l = 4"
    return [_row("thick_sphere_limit_b_to_infinity", expected, got, "closed_form", cpu, note=note)]


# ------------------------------------------------------------------- 1D FE, one level


@check
def fe_1d_elastic_large_domain(s: Setup) -> list[dict]:
    """Load-stepped elastic expansion of an infinite body, at stretch 2.5 and 4."""
    res, cpu = _timed(lambda: s.solve_load(s.big_1d))
    _, a, _, _ = s.load
    return [
        _row(
            f"fe_1d_elastic_large_domain_stretch_{a[k] / s.r0_m:.0f}",
            float(s.exact_load[k]),
            float(res.wall_stress_elastic_pa[k]),
            "fe_1d",
            cpu,
            note=s.big_1d.description,
        )
        for k in (4, 8)
    ]


@check
def fe_1d_elastic_thick_sphere(s: Setup) -> list[dict]:
    """Elastic expansion of the thick sphere B = ``outer_radius_m`` to stretch 4."""
    disc = sphere_1d(s.r0_m, s.outer_radius_m, n_elements=24)
    exact = cavity_pressure_thick_sphere_pa(4.0, s.mu_pa, outer_ratio=s.outer_radius_m / s.r0_m)
    res, cpu = _timed(lambda: s.solve_load(disc))
    return [
        _elastic_row(
            "fe_1d_elastic_thick_sphere_stretch_4",
            float(exact),
            res,
            "fe_1d",
            cpu,
            disc.description,
        )
    ]


@check
def fe_1d_viscous(s: Setup) -> list[dict]:
    """Kelvin-Voigt viscous wall stress on a growth history against ``4 eta Rdot/R``."""
    res, cpu = _timed(lambda: _solve(s.big_1d, s.viscous, s.growth))
    err = _max_rel(res.wall_stress_viscous_pa, s.kelvin_voigt)
    note = "max |FE - 4 eta Rdot/R| / max(4 eta Rdot/R), eta = 7 Pa s"
    return [_error_row("fe_1d_viscous_kelvin_voigt_history", err, "fe_1d", cpu, note)]


@check
def fe_1d_prony(s: Setup) -> list[dict]:
    """Prony relaxation of a small held stretch against the hereditary closed form."""
    res, cpu = _timed(lambda: _solve(s.big_1d, s.prony, s.relaxation))
    note = "stretch 1.01 held; hereditary closed form, Table 2 E gel"
    return [
        _elastic_row(
            "fe_1d_prony_relaxation_1200s",
            s.relaxation_exact_pa,
            res,
            "fe_1d",
            cpu,
            note,
        )
    ]


# -------------------------------------------------------------------------- 2D FE


@check
def fe_axisym_prony(s: Setup) -> list[dict]:
    """As :func:`fe_1d_prony`, on the 2D large domain."""
    big = s.big_axisym_m
    disc = cylinder_axisym(s.r0_m, big, big, n_radial=8, n_theta=6)
    res, cpu = _timed(lambda: _solve(disc, s.prony, s.relaxation))
    return [
        _elastic_row(
            "fe_axisym_prony_relaxation_1200s",
            s.relaxation_exact_pa,
            res,
            "fe_axisym",
            cpu,
            "as fe_1d_prony_relaxation_1200s; " + disc.description,
        )
    ]


@check
def fe_axisym_mesh_study(s: Setup) -> list[dict]:
    """Elastic expansion to stretch 4 on refined 2D meshes (Table S1 analogue).

    The finest mesh's solution also gives the stretch-2.5 check of the 2D level.
    """
    big = s.big_axisym_m
    meshes = [(6, 4), (8, 6), (12, 8), (16, 12)] + ([] if s.quick else [(24, 16), (32, 24)])
    cases = [
        (
            f"mesh_study_fe_axisym_{nr}x{nt}_stretch_4",
            cylinder_axisym(s.r0_m, big, big, n_radial=nr, n_theta=nt),
            f"{nr * nt} Q2-Q1 elements (Table S1 analogue)",
        )
        for nr, nt in meshes
    ]
    rows, res = _load_study(s, cases, "fe_axisym")
    disc = cylinder_axisym(s.r0_m, big, big, n_radial=16, n_theta=12)
    rows.append(
        _elastic_row(
            "fe_axisym_elastic_large_domain_stretch_2",
            float(s.exact_load[4]),
            res,
            "fe_axisym",
            0.0,
            disc.description,
            step=4,
        )
    )
    return rows


@check
def fe_axisym_viscous(s: Setup) -> list[dict]:
    """Kelvin-Voigt viscous history on the 2D level, first 50 ms at 240 fps."""
    big = s.big_axisym_m
    disc = cylinder_axisym(s.r0_m, big, big, n_radial=12, n_theta=8)
    first = tuple(x[:13] for x in s.growth)
    res, cpu = _timed(lambda: _solve(disc, s.viscous, first))
    err = _max_rel(res.wall_stress_viscous_pa, s.kelvin_voigt[:13])
    note = "max |FE - 4 eta Rdot/R| / max, first 50 ms at 240 fps"
    return [_error_row("fe_axisym_viscous_kelvin_voigt_history", err, "fe_axisym", cpu, note)]


# ------------------------------------------------------------------ convergence studies


@check
def fe_1d_mesh_study(s: Setup) -> list[dict]:
    """Elastic expansion to stretch 4 on refined 1D meshes of the infinite body."""
    cases = []
    for n_el in (6, 12, 24) + (() if s.quick else (48,)):
        d = sphere_1d(s.r0_m, INFINITE_OUTER_FACTOR * s.r0_m, n_elements=n_el)
        cases.append((f"mesh_study_fe_1d_{n_el}el_stretch_4", d, d.description))
    rows, _ = _load_study(s, cases, "fe_1d")
    return rows


@check
def time_step_study(s: Setup) -> list[dict]:
    """Viscous + Prony growth history at several frame rates (Table S2 analogue)."""
    big = s.big_axisym_m
    rows = []
    for fps in (60.0, 120.0, 240.0) + (() if s.quick else (480.0, 960.0)):
        history = growth_history(s.r0_m, 2.0 * s.r0_m, 0.03, fps, n_tau=3.0)
        t_f, a_f, v_f = history
        el_cf, vi_cf = closed_form_history(
            t_f, a_f, material=s.viscoelastic, outer_radius_m=None, velocity_m_s=v_f
        )
        tot_cf = el_cf + vi_cf
        res, cpu = _timed(lambda history=history: _solve(s.big_1d, s.viscoelastic, history))
        err = _max_rel(res.wall_stress_elastic_pa + res.wall_stress_viscous_pa, tot_cf)
        note = "max |total FE - closed form| / peak, growth law R0 1 mm, R1 2 mm, tau 30 ms"
        rows.append(
            _error_row(
                f"time_step_study_fe_1d_dt_{s_to_ms(1.0 / fps):.3g}ms", err, "fe_1d", cpu, note
            )
        )
        if fps <= 240.0:
            d2 = cylinder_axisym(s.r0_m, big, big, n_radial=12, n_theta=8)
            res, cpu = _timed(lambda history=history, d2=d2: _solve(d2, s.viscoelastic, history))
            err = _max_rel(res.wall_stress_elastic_pa + res.wall_stress_viscous_pa, tot_cf)
            rows.append(
                _error_row(
                    f"time_step_study_fe_axisym_dt_{s_to_ms(1.0 / fps):.3g}ms",
                    err,
                    "fe_axisym",
                    cpu,
                    "as the fe_1d rows; " + d2.description,
                )
            )
    return rows


def _hold(r0_m: float, n_hold: int):
    """A 1 min ramp to stretch 1.01, held 4 h on ``n_hold`` log-spaced steps."""
    t = np.r_[np.linspace(0.0, 60.0, 4), np.geomspace(120.0, 14400.0, n_hold)]
    return t, r0_m * (1 + 0.01 * np.minimum(t / 60.0, 1.0)), np.where(t < 60, r0_m / 6e3, 0.0)


@check
def prony_hold_study(s: Setup) -> list[dict]:
    """Table S2 analogue proper: the 4 h relaxation hold, few against many steps.

    The Prony recursion is exact for a stress that is linear within a step, so the step
    count should not matter.
    """
    t_h, a_h, v_h = _hold(s.r0_m, 4000)
    ref_hold, _ = closed_form_history(
        t_h, a_h, material=s.prony, outer_radius_m=None, velocity_m_s=v_h
    )
    rows = []
    for n_hold in (3, 6, 24):
        history = _hold(s.r0_m, n_hold)
        res, cpu = _timed(lambda history=history: _solve(s.big_1d, s.prony, history))
        rows.append(
            _elastic_row(
                f"time_step_study_prony_hold_{n_hold}steps",
                float(ref_hold[-1]),
                res,
                "fe_1d",
                cpu,
                "wall stress after 4 h against the closed form on 4000 steps",
            )
        )
    return rows


@check
def bulk_ratio_study(s: Setup) -> list[dict]:
    """The floor of the 1D errors above is compressibility: it scales as mu/kappa."""
    rows = []
    for ratio in (1e3, 1e4, 1e5):
        mat = Material(mu_pa=s.mu_pa, bulk_ratio=ratio)
        res, cpu = _timed(lambda mat=mat: s.solve_load(s.big_1d, mat))
        rows.append(
            _elastic_row(
                f"bulk_ratio_study_fe_1d_{ratio:.0e}_stretch_4",
                float(s.exact_load[-1]),
                res,
                "fe_1d",
                cpu,
                f"kappa/mu = {ratio:.0e} against the incompressible closed form",
            )
        )
    return rows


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
        ``unit`` and ``note``: the rows of every check in :data:`CHECKS`. For the
        convergence studies ``expected`` is the closed form, so ``rel_error`` is the
        discretisation error of that mesh / step.
    """
    setup = Setup(quick=quick, outer_radius_m=outer_radius_m)
    return pd.DataFrame([row for fn in CHECKS for row in fn(setup)], columns=list(COLUMNS))
