"""Material fits recover the parameters the synthetic curves were drawn with (Tables 1, 2)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cavrheo.materials import (
    fit_materials_table,
    fit_neo_hookean,
    fit_prony,
    fitted_gel_materials,
    material_curves,
    neo_hookean_engineering_stress_kpa,
    neo_hookean_nominal_stress,
)
from cavrheo.reference import RELAXATION_STRAIN as HELD_STRAIN
from cavrheo.reference import TABLE1_C10_KPA, TABLE_S1_COMPRESSION
from cavrheo.reference import TABLE2_PRONY as TABLE2
from cavrheo.synth.materials import compression_curve, relaxation_curve


def _e0_kpa(gel: str) -> float:
    return 6.0 * float(np.mean(TABLE1_C10_KPA[gel]))


@pytest.mark.parametrize("gel", ["E", "VE"])
@pytest.mark.parametrize("seed", [0, 1])
def test_neo_hookean_recovers_table1(gel, seed):
    rng = np.random.default_rng(seed)
    for c10 in TABLE1_C10_KPA[gel]:
        curve = compression_curve(c10, rng=rng)
        fit = fit_neo_hookean(curve["strain"], curve["stress_kpa"])
        assert fit.ok and fit.stress_measure == "engineering"
        # 2 % noise of the range on 120 points gives an OLS SE of ~0.5 % of C10;
        # 2 % allows four SE.
        assert fit.c10_kpa == pytest.approx(c10, rel=0.02)
        assert abs(fit.c10_kpa - c10) < 4 * fit.c10_se_kpa
        assert fit.r2 > 0.98


def test_neo_hookean_noise_free_is_exact_and_cauchy_option():
    strain = np.linspace(0, 0.5, 30)
    stress = neo_hookean_engineering_stress_kpa(strain, 2.095)
    fit = fit_neo_hookean(strain, stress)
    assert fit.c10_kpa == pytest.approx(2.095, rel=1e-12)
    assert fit.rmse_kpa < 1e-12
    stretch = 1 - strain
    cauchy = stress * stretch  # true stress = nominal * current/initial height ratio
    fit_c = fit_neo_hookean(strain, cauchy, stress_measure="cauchy")
    assert fit_c.c10_kpa == pytest.approx(2.095, rel=1e-12)
    # Fitting Cauchy data with the engineering model is biased low: the two differ.
    assert fit_neo_hookean(strain, cauchy).c10_kpa < 0.95 * 2.095


def test_table_s1_scene_closed_form():
    """78 % compression, C10 = 2.095 kPa: engineering stress magnitude 85.648 kPa."""
    ref = TABLE_S1_COMPRESSION
    got = neo_hookean_engineering_stress_kpa(np.array([1 - ref["stretch"]]), ref["c10_kpa"])[0]
    assert got == pytest.approx(-ref["stress_kpa"], abs=5e-4)
    # The same law, tension positive, in the stretch: P = 2 C10 (lambda - 1/lambda^2).
    lam = np.linspace(0.3, 2.0, 7)
    np.testing.assert_allclose(
        neo_hookean_nominal_stress(lam, 1.0), 2 * (lam - lam**-2.0), rtol=1e-14
    )
    with pytest.raises(ValueError, match="strain"):
        neo_hookean_engineering_stress_kpa([1.0], 2.0)


def test_neo_hookean_bad_input():
    with pytest.raises(ValueError, match="differ in length"):
        fit_neo_hookean([0.1, 0.2], [1.0])
    fit = fit_neo_hookean([0.1, 0.2], [1.0, 2.0])
    assert not fit.ok and "finite points" in fit.reason
    fit = fit_neo_hookean(-np.linspace(0, 0.5, 10), np.ones(10))
    assert not fit.ok and "compressive positive" in fit.reason


@pytest.mark.parametrize("gel", ["E", "VE"])
def test_prony_recovers_table2(gel):
    g1, g2, tau1_min, tau2_min = TABLE2[gel]
    rng = np.random.default_rng(7)
    curve = relaxation_curve(
        _e0_kpa(gel), g1, g2, tau1_min * 60, tau2_min * 60, strain=HELD_STRAIN, rng=rng
    )
    fit = fit_prony(curve["time_s"], curve["stress_kpa"], strain=HELD_STRAIN)
    assert fit.ok, fit.reason
    # The asymptotic standard errors are honest (rms z-score 0.9-1.0 over 40 seeds,
    # measured); 4 SE fails with probability ~1e-4. tau2 (about half the 4 h record
    # for E) is the least identified: its SE is ~10 % at the default 2 % noise.
    for got, true, se in [
        (fit.g1, g1, fit.g1_se),
        (fit.g2, g2, fit.g2_se),
        (fit.tau1_s / 60, tau1_min, fit.tau1_se_s / 60),
        (fit.tau2_s / 60, tau2_min, fit.tau2_se_s / 60),
    ]:
        assert abs(got - true) < 4 * se
    assert fit.tau1_se_s / fit.tau1_s < 0.05 and fit.tau2_se_s / fit.tau2_s < 0.15
    assert fit.e0_kpa == pytest.approx(_e0_kpa(gel), rel=0.02)
    assert fit.r2 > 0.99


def test_prony_noise_free_exact():
    curve = relaxation_curve(
        12.0, 0.14, 0.19, 588.0, 7986.0, strain=0.1, rng=np.random.default_rng(0), noise_kpa=0.0
    )
    fit = fit_prony(curve["time_s"], curve["stress_kpa"], strain=0.1)
    assert fit.ok
    # Noise-free data: only the optimiser's tolerance remains.
    assert fit.tau1_s == pytest.approx(588.0, rel=1e-4)
    assert fit.tau2_s == pytest.approx(7986.0, rel=1e-4)
    assert fit.e_inf_kpa == pytest.approx(12.0 * 0.67, rel=1e-5)


def test_prony_unresolved_mode_is_reported():
    # A single exponential has no second mode to find.
    t = np.geomspace(1, 14400, 200)
    stress = 0.1 * (8.0 + 4.0 * np.exp(-t / 600.0))
    fit = fit_prony(t, stress, strain=0.1)
    assert not fit.ok and "not resolved" in fit.reason


def test_fit_materials_table(tmp_path):
    rng = np.random.default_rng(3)
    rows = []
    (tmp_path / "materials").mkdir()
    for gel in ("E", "VE"):
        for k, c10 in enumerate(TABLE1_C10_KPA[gel][:2], start=1):
            name = f"materials/{gel}_{k}_compression.csv"
            compression_curve(c10, rng=rng).to_csv(tmp_path / name, index=False)
            rows.append((gel, k, "compression", name))
        g1, g2, t1, t2 = TABLE2[gel]
        name = f"materials/{gel}_1_relaxation.csv"
        curve = relaxation_curve(_e0_kpa(gel), g1, g2, t1 * 60, t2 * 60, strain=0.1, rng=rng)
        curve.to_csv(tmp_path / name, index=False)
        rows.append((gel, 1, "relaxation", name))
    rows.append(("E", 9, "compression", "materials/missing.csv"))
    sheet = pd.DataFrame(rows, columns=["gel", "specimen", "test", "path"])
    table1, table2 = fit_materials_table(sheet, tmp_path, held_strain=0.1)
    assert list(table1.columns[:5]) == ["gel", "specimen", "c10_kpa", "r2", "rmse_kpa"]
    assert len(table1) == 5 and len(table2) == 2
    good = table1[table1["ok"]]
    expected = [
        TABLE1_C10_KPA[g][s - 1] for g, s in zip(good["gel"], good["specimen"], strict=True)
    ]
    np.testing.assert_allclose(good["c10_kpa"], expected, rtol=0.02)  # as above
    failed = table1[~table1["ok"]].iloc[0]
    assert "missing.csv" in failed["reason"] and np.isnan(failed["c10_kpa"])
    ve = table2.set_index("gel").loc["VE"]
    assert ve["tau1_min"] == pytest.approx(9.4, rel=0.10)
    with pytest.raises(ValueError, match="unknown test"):
        fit_materials_table(sheet.assign(test="tension"), tmp_path, held_strain=0.1)

    # What use_fitted_materials applies: the mean of the good fits per gel.
    fitted = fitted_gel_materials(["E", "VE"], table1, table2)
    assert fitted["E"]["n_compression"] == 2
    assert fitted["E"]["c10_kpa"] == pytest.approx(np.mean(TABLE1_C10_KPA["E"][:2]), rel=0.02)
    assert fitted["VE"]["prony"]["tau1_min"] == pytest.approx(ve["tau1_min"])
    # The figure's curves: one per good fit, the model through the data it was fitted to.
    curves = material_curves(sheet, tmp_path, table1, table2, held_strain=0.1)
    assert len(curves) == int(table1["ok"].sum() + table2["ok"].sum())
    for curve in curves:
        scale = float(np.ptp(curve["y"]))
        # 2 % noise of the range (synth.materials): the model stays within 10 % of it.
        assert np.max(np.abs(np.asarray(curve["model"]) - curve["y"])) < 0.10 * scale
