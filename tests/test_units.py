"""Unit conversions are exact inverses and carry the factors the contract implies."""

import numpy as np
import pytest

from cavrheo import units


@pytest.mark.parametrize(
    ("forward", "back", "factor"),
    [
        (units.kpa_to_pa, units.pa_to_kpa, 1e3),
        (units.min_to_s, units.s_to_min, 60.0),
        (units.mm_to_m, units.m_to_mm, 1e-3),
        (units.um_to_m, units.m_to_um, 1e-6),
        (units.s_to_ms, units.ms_to_s, 1e3),
        (units.mm_to_um, units.um_to_mm, 1e3),
    ],
)
def test_conversions(forward, back, factor):
    x = np.array([0.0, 1.0, 12.58, -85.648])
    np.testing.assert_allclose(forward(x), x * factor, rtol=1e-15)
    np.testing.assert_allclose(back(forward(x)), x, rtol=1e-15)
    assert forward(2.0) == pytest.approx(2.0 * factor)


def test_one_way_conversions():
    assert units.us_to_s(2.5e6) == pytest.approx(2.5)
    assert units.ms_to_s(1.0) == 1e-3 and units.us_to_s(1.0) == 1e-6
    # 1 psi = 6.894757 kPa (NIST SP 811); a 30 psi sensor spans 206.84 kPa.
    assert units.psi_to_kpa(30.0) == pytest.approx(206.84271)
    assert units.UM_PER_MM / 36.0 == pytest.approx(1.0 / units.um_to_mm(36.0))
