"""Fracture quantities of a cavitation: Gc from the critical pressure, the two lengths.

- Eq. 10 (linear-elastic fracture of a penny crack at the needle tip) solved for the
  critical energy release rate: ``Gc = 3 Pc^2 r / (pi E)``, r the needle inner radius.
- Elasto-adhesive length ``Gc / E`` and elasto-cohesive length ``Gc / W_f``: the crack
  opening below which fracture, not elasticity, dominates (docs/physics.md, "Fracture").

Inputs at the table boundary (kPa, um, J/m^2, kJ/m^3), SI inside.
"""

from __future__ import annotations

import math

import numpy as np

from cavrheo.units import kpa_to_pa, m_to_um, um_to_m

__all__ = ["elastoadhesive_length_um", "elastocohesive_length_um", "fracture_energy_j_m2"]


def fracture_energy_j_m2(
    pc_kpa: float | np.ndarray, *, needle_radius_um: float, youngs_modulus_kpa: float
) -> float | np.ndarray:
    """Critical energy release rate from the critical pressure (LEFM, eq. 10).

    Parameters
    ----------
    pc_kpa : float or array_like
        Critical pressure (gauge, kPa).
    needle_radius_um : float
        Needle inner radius r (um).
    youngs_modulus_kpa : float
        Young's modulus E of the gel (kPa).

    Returns
    -------
    float or numpy.ndarray
        Gc (J/m^2).

    Notes
    -----
    Eq. 10 solved for Gc: ``Gc = 3 Pc^2 r / (pi E)``, SI inside. E gel, Pc = 11.39 kPa,
    E = 12.58 kPa, r = 150 um: 1.477 J/m^2 (Table 3: 1.48).
    """
    if not needle_radius_um > 0 or not youngs_modulus_kpa > 0:
        raise ValueError(
            f"needle_radius_um and youngs_modulus_kpa must be positive, got "
            f"{needle_radius_um} and {youngs_modulus_kpa}"
        )
    pc_pa = kpa_to_pa(np.asarray(pc_kpa, dtype=float))
    gc = 3.0 * pc_pa**2 * um_to_m(needle_radius_um) / (math.pi * kpa_to_pa(youngs_modulus_kpa))
    return float(gc) if gc.ndim == 0 else gc


def _length_um(gc_j_m2, modulus_kpa: float, name: str) -> float | np.ndarray:
    """``Gc / modulus`` in um: J/m^2 over kPa (= kJ/m^3) is a length."""
    if not modulus_kpa > 0:
        raise ValueError(f"{name} must be positive, got {modulus_kpa}")
    length = m_to_um(np.asarray(gc_j_m2, dtype=float) / kpa_to_pa(modulus_kpa))
    return float(length) if length.ndim == 0 else length


def elastoadhesive_length_um(
    gc_j_m2: float | np.ndarray, youngs_modulus_kpa: float
) -> float | np.ndarray:
    """Elasto-adhesive length ``Gc / E`` (um) from Gc (J/m^2) and E (kPa)."""
    return _length_um(gc_j_m2, youngs_modulus_kpa, "youngs_modulus_kpa")


def elastocohesive_length_um(
    gc_j_m2: float | np.ndarray, work_of_fracture_kj_m3: float
) -> float | np.ndarray:
    """Elasto-cohesive length ``Gc / W_f`` (um) from Gc (J/m^2) and W_f (kJ/m^3)."""
    return _length_um(gc_j_m2, work_of_fracture_kj_m3, "work_of_fracture_kj_m3")
