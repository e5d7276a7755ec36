"""What the stages' JSON side files hold, decoded once for every reader.

A side file (``results/<stage>/{sample}.json``) is written by one stage and read by
the later ones and the across-sample jobs. Values are plain JSON: a missing or null
number is NaN here, never an error, so one sample's gaps cannot break a reader.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cavrheo.growth import (
    growth_accel_mm_s2,
    growth_law_mm,
    growth_rates_on_frames,
    growth_velocity_mm_s,
)
from cavrheo.io import number

__all__ = ["GrowthLaw", "growth_law", "with_fitted_materials"]


@dataclass(frozen=True)
class GrowthLaw:
    """The fitted growth law of one sample (eq. 12, or Richards with ``nu != 1``).

    Attributes
    ----------
    r0_mm, r1_mm, tau_ms : float
        Constants of the law (NaN where the fit did not run or failed).
    nu : float
        Richards shape exponent; 1 is the exponential law.
    """

    r0_mm: float
    r1_mm: float
    tau_ms: float
    nu: float = 1.0

    @property
    def ok(self) -> bool:
        """Whether the law can be evaluated (finite R0 and tau)."""
        return math.isfinite(self.r0_mm) and math.isfinite(self.tau_ms)

    def radius_mm(self, t_s) -> np.ndarray:
        """R_eff (mm) at growth times ``t_s`` (s from the first detected frame)."""
        return growth_law_mm(t_s, self.r0_mm, self.r1_mm, self.tau_ms, nu=self.nu)

    def velocity_mm_s(self, t_s) -> np.ndarray:
        """dR/dt (mm/s) at growth times ``t_s`` (s)."""
        return growth_velocity_mm_s(t_s, self.r0_mm, self.r1_mm, self.tau_ms, nu=self.nu)

    def accel_mm_s2(self, t_s) -> np.ndarray:
        """d^2R/dt^2 (mm/s^2) at growth times ``t_s`` (s)."""
        return growth_accel_mm_s2(t_s, self.r0_mm, self.r1_mm, self.tau_ms, nu=self.nu)

    def rates_on_frames(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """dR/dt and d^2R/dt^2 at frame times, finite at the onset
        (:func:`cavrheo.growth.growth_rates_on_frames`)."""
        return growth_rates_on_frames(t_s, self.r0_mm, self.r1_mm, self.tau_ms, nu=self.nu)


def growth_law(kinetics: Mapping[str, Any]) -> GrowthLaw:
    """The growth law recorded in a kinetics side file (``results/kinetics/{s}.json``)."""
    r0, r1, tau = (number(kinetics.get(k)) for k in ("r0_mm", "r1_mm", "tau_ms"))
    return GrowthLaw(r0, r1, tau, kinetics.get("nu") or 1.0)


def with_fitted_materials(
    material: Mapping[str, Any], fitted: Mapping[str, Any], gel: str
) -> dict[str, Any]:
    """A gel's constants with the values fitted from materials.tsv laid over them.

    Parameters
    ----------
    material : mapping
        The gel's block of the configuration (``gels: <gel>:``).
    fitted : mapping
        The materials stage's ``results/materials/fitted.json`` (gel -> fitted values).
    gel : str
        The sample's gel.

    Returns
    -------
    dict
        A copy of ``material``; ``c10_kpa`` replaced when one was fitted, ``prony`` when
        the relaxation fits gave one.
    """
    out = dict(material)
    mine = fitted.get(gel, {})
    if mine.get("c10_kpa") is not None:
        out["c10_kpa"] = mine["c10_kpa"]
    out["prony"] = mine.get("prony", out["prony"])
    return out
