"""Decoding the stages' side files: the growth law and the fitted materials."""

import math

import numpy as np
import pytest

from cavrheo.reference import TABLE4_GROWTH
from cavrheo.sidecar import growth_law, with_fitted_materials


def test_growth_law_from_a_kinetics_record():
    r0, r1, tau = TABLE4_GROWTH["E"][500]
    law = growth_law({"r0_mm": r0, "r1_mm": r1, "tau_ms": tau, "nu": None})
    assert law.ok and law.nu == 1.0
    t = np.array([0.0, tau / 1e3, 1.0])
    # Eq. 12 and 13: R(0) = R0, R(tau) = R0 + R1 (1 - 1/e), Rdot(0) = R1/tau.
    np.testing.assert_allclose(law.radius_mm(t)[:2], [r0, r0 + r1 * (1 - math.exp(-1))])
    assert law.velocity_mm_s(0.0) == pytest.approx(r1 / (tau / 1e3))
    assert law.accel_mm_s2(0.0) == pytest.approx(-r1 / (tau / 1e3) ** 2)
    failed = growth_law({"r0_mm": None, "tau_ms": None})
    assert not failed.ok and math.isnan(failed.r1_mm)


def test_fitted_materials_lay_over_the_config():
    gel = {"c10_kpa": 2.0, "viscosity_pa_s": 6.0, "prony": {"g1": 0.1}}
    fitted = {"E": {"c10_kpa": 2.2, "prony": {"g1": 0.2}}, "VE": {"c10_kpa": None}}
    assert with_fitted_materials(gel, fitted, "E") == {
        "c10_kpa": 2.2,
        "viscosity_pa_s": 6.0,
        "prony": {"g1": 0.2},
    }
    assert with_fitted_materials(gel, fitted, "VE") == gel  # nothing fitted: unchanged
    assert with_fitted_materials(gel, {}, "E") == gel
    assert gel["c10_kpa"] == 2.0  # the config's mapping is not modified
