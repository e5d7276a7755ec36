"""One sample's summary record: the stages joined, with Gc, lengths, De and R_min."""

import math

import pytest

from cavrheo.reference import GC_CHECKS, NEEDLE_INNER_RADIUS_UM, TABLE4_GROWTH
from cavrheo.sidecar import GrowthLaw
from cavrheo.summary import deborah_at_turn, minimum_radius_mm, sample_summary

GEL_E = {
    "youngs_modulus_kpa": 12.58,
    "c10_kpa": 2.095,
    "density_kg_m3": 1000.0,
    "surface_tension_n_m": 0.072,
    "work_of_fracture_kj_m3": 20.0,
    "prony": {"g1": 0.14, "g2": 0.19, "tau1_min": 9.8, "tau2_min": 133.1},
}
ROW = {"sample": "E_0500_b1", "gel": "E", "batch": 1, "rate_ul_min": 500}


def _records():
    r0, r1, tau = TABLE4_GROWTH["E"][500]
    movie = {"status": "ok", "reason": "", "onset_frame": 30, "collapse_frame": 60}
    pressure = {"status": "flagged", "reason": "pressure log p.txt: x", "pc_kpa": GC_CHECKS["E"][0]}
    align = {"status": "ok", "reason": "", "t_init_s": 8.0, "offset_s": 1.5}
    kinetics = {"status": "ok", "r0_mm": r0, "r1_mm": r1, "tau_ms": tau, "t_ar_turn_ms": 29.2}
    return movie, pressure, align, kinetics


def test_sample_summary_joins_the_stages_and_computes_the_gel_quantities():
    movie, pressure, align, kinetics = _records()
    record = sample_summary(
        ROW,
        GEL_E,
        needle_radius_um=NEEDLE_INNER_RADIUS_UM,
        p_g0_kpa=101.325,
        movie=movie,
        pressure=pressure,
        align=align,
        kinetics=kinetics,
    )
    assert record["status"] == "flagged" and record["reason"] == "pressure log p.txt: x"
    # Eq. 10 at 11.39 kPa, E = 12.58 kPa, r = 150 um: 1.477 J/m^2.
    assert record["gc_j_m2"] == pytest.approx(GC_CHECKS["E"][1], abs=5e-4)
    assert record["elastoadhesive_um"] == pytest.approx(record["gc_j_m2"] / 12.58e3 * 1e6)
    assert record["elastocohesive_um"] == pytest.approx(record["gc_j_m2"] / 20e3 * 1e6)
    # De = tau2 Rdot / R at the turn, the growth law of Table 4 (E, 500 ul/min).
    r0, r1, tau = TABLE4_GROWTH["E"][500]
    u = math.exp(-29.2 / tau)
    de = 133.1 * 60 * (r1 / (tau / 1e3) * u) / (r0 + r1 * (1 - u))
    assert record["deborah"] == pytest.approx(de, rel=1e-12)
    assert 0 < record["r_min_mm"] < r0
    assert record["clock_offset_s"] == 1.5 and math.isnan(record["pc_se_kpa"])
    assert record["ar_turn_kind"] == "none" and record["collapse_frame"] == 60


def test_missing_inputs_give_nan_not_errors():
    law = GrowthLaw(math.nan, math.nan, math.nan)
    assert math.isnan(deborah_at_turn(law, 20.0, 133.1))
    assert math.isnan(deborah_at_turn(GrowthLaw(1.0, 2.0, 30.0), math.nan, 133.1))
    assert math.isnan(minimum_radius_mm(math.nan, 11.0, GEL_E, p_g0_kpa=101.325))
    assert math.isnan(minimum_radius_mm(1.0, math.nan, GEL_E, p_g0_kpa=101.325))
    record = sample_summary(
        ROW,
        GEL_E,
        needle_radius_um=150.0,
        p_g0_kpa=101.325,
        movie={"status": "failed", "reason": "movie m.mp4: unreadable"},
        pressure={},
        align={},
        kinetics={},
    )
    assert record["status"] == "failed" and "unreadable" in record["reason"]
    assert math.isnan(record["gc_j_m2"]) and math.isnan(record["deborah"])
