"""Gc from the critical pressure (eq. 10) and the two fracture lengths, against the paper."""

from __future__ import annotations

import numpy as np
import pytest

from cavrheo.fracture import (
    elastoadhesive_length_um,
    elastocohesive_length_um,
    fracture_energy_j_m2,
)
from cavrheo.reference import (
    GC_CHECKS,
    NEEDLE_INNER_RADIUS_UM,
    TABLE3_GC_J_M2,
    TABLE3_PC_KPA,
    YOUNGS_MODULUS_KPA,
)


def _gc(pc_kpa, gel):
    return fracture_energy_j_m2(
        pc_kpa, needle_radius_um=NEEDLE_INNER_RADIUS_UM, youngs_modulus_kpa=YOUNGS_MODULUS_KPA[gel]
    )


@pytest.mark.parametrize("gel", ["E", "VE"])
def test_gc_reference_values(gel):
    """docs/physics.md, "Reference checks": E 11.39 kPa -> 1.477 J/m2, VE 14.85 -> 2.413."""
    pc, gc = GC_CHECKS[gel]
    assert _gc(pc, gel) == pytest.approx(gc, abs=5e-4)


@pytest.mark.parametrize("gel", ["E", "VE"])
def test_gc_reproduces_table3(gel):
    """All six cells of a gel within 0.02 J/m2 (the table averages per-sample Gc, not Pc)."""
    rates = sorted(TABLE3_PC_KPA[gel])
    pc = np.array([TABLE3_PC_KPA[gel][r][0] for r in rates])
    expected = np.array([TABLE3_GC_J_M2[gel][r] for r in rates])
    np.testing.assert_allclose(_gc(pc, gel), expected, atol=0.02)


def test_lengths():
    # Gc/E: 1.477 J/m2 / 12.58 kPa = 117.4 um; Gc/W_f with W_f = 10 kJ/m3: 147.7 um.
    assert elastoadhesive_length_um(1.477, 12.58) == pytest.approx(117.41, abs=0.01)
    assert elastocohesive_length_um(1.477, 10.0) == pytest.approx(147.7, abs=1e-9)
    with pytest.raises(ValueError):
        fracture_energy_j_m2(11.0, needle_radius_um=0.0, youngs_modulus_kpa=12.58)
    with pytest.raises(ValueError):
        elastoadhesive_length_um(1.0, -1.0)
