"""cavrheo.synth: the demo's truth follows the paper's laws and comes back from its files."""

from __future__ import annotations

import dataclasses
import json
import math

import av
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavrheo import reference, synth
from cavrheo.synth.scene import ellipse_area_perimeter, outline_area_perimeter

SEED = 7


def _truth(sample: str, **kw) -> synth.SampleTruth:
    gel, rate, batch = sample.split("_")
    return synth.sample_truth(sample, gel, int(batch[1:]), int(rate), seed=SEED, **kw)


ALL_IDS = list(synth.demo_sample_table()["sample"])


def test_demo_sample_table_layout():
    table = synth.demo_sample_table()
    assert list(table.columns) == [
        "sample", "gel", "batch", "rate_ul_min", "movie", "pressure", "fps", "um_per_px",
    ]  # fmt: skip
    assert len(table) == 36 and table["sample"].is_unique
    row = table.iloc[0]
    assert row["sample"] == "E_0500_b1"
    assert row["movie"] == "movies/E_0500_b1.mp4" and row["pressure"] == "pressure/E_0500_b1.txt"
    assert row["fps"] == 240 and row["um_per_px"] == 36.0
    assert synth.demo_sample_table(width_px=1920)["um_per_px"].iloc[0] == 12.0
    with pytest.raises(ValueError, match="Table 4"):
        synth.demo_sample_table(rates_ul_min=(750,))


@pytest.mark.parametrize("sample", ["E_0500_b1", "E_8000_b3", "VE_1000_b2", "VE_8000_b1"])
def test_drawn_r_eff_is_the_growth_law(sample):
    """2A/P of the drawn ellipse (exact area and perimeter) equals eq. 12 on every growth
    frame (float rounding only), starts at R0 on the onset frame, and the bubble is gone
    from collapse_frame on."""
    truth = _truth(sample)
    frames = synth.frame_truth_table(truth)
    growth = frames.iloc[truth.onset_frame : truth.onset_frame + truth.n_growth + 1]
    t = (growth["frame"] - truth.onset_frame) / truth.fps
    law = truth.r0_mm + truth.r1_mm * (1 - np.exp(-t / (truth.tau_ms / 1e3)))
    np.testing.assert_allclose(growth["r_eff_mm"], law, rtol=1e-12)
    a, b = growth["major_mm"] / 2, growth["minor_mm"] / 2
    shape = synth.ellipse_at(truth, 0.0).shape
    area_perim = [outline_area_perimeter(x, y, shape) for x, y in zip(a, b, strict=True)]
    np.testing.assert_allclose(growth["area_mm2"], [p[0] for p in area_perim], rtol=1e-12)
    np.testing.assert_allclose(growth["perimeter_mm"], [p[1] for p in area_perim], rtol=1e-12)
    ellipse_r_eff = [
        2 * x / y for x, y in (ellipse_area_perimeter(x, y) for x, y in zip(a, b, strict=True))
    ]
    if truth.gel == "VE":  # rough by default: the axes are those of the underlying ellipse,
        # whose own 2A/P is larger (the rough outline is longer for about the same area)
        assert shape is not None and shape.rms == pytest.approx(synth.VE_ROUGHNESS_RMS)
        excess = np.asarray(ellipse_r_eff) / growth["r_eff_mm"].to_numpy() - 1
        assert np.all((excess > 5e-4) & (excess < 1e-2)), excess
    else:
        assert shape is None
        np.testing.assert_allclose(growth["r_eff_mm"], ellipse_r_eff, rtol=1e-12)
    assert growth["r_eff_mm"].iloc[0] == pytest.approx(truth.r0_mm, rel=1e-12)
    assert frames["detected"].iloc[: truth.onset_frame].eq(0).all()
    assert frames["detected"].iloc[truth.collapse_frame :].eq(0).all()
    assert frames["r_eff_mm"].iloc[truth.collapse_frame :].isna().all()
    shrinking = frames.iloc[truth.onset_frame + truth.n_growth + 1 : truth.collapse_frame]
    assert len(shrinking) == truth.n_shrink and shrinking["phase"].eq("collapse").all()
    assert growth["phase"].eq("growth").all() and growth["frame"].iloc[-1] == truth.peak_frame
    assert (shrinking["r_eff_mm"] < growth["r_eff_mm"].iloc[-1]).all()
    np.testing.assert_allclose(frames["time_s"], frames["frame"] / 240.0)


def test_truth_draws_follow_the_tables():
    """Over all 36 samples: Pc within +/- 2 sd of Table 3, t_init = 4000/rate +/- 10 %,
    R0, R1, tau within 5 lognormal sigmas (0.05) of Table 4, windows and roll lengths as
    specified, E-gel AR turns inside [0.25, 0.65] T."""
    for sample in ALL_IDS:
        tr = _truth(sample)
        rate = int(tr.rate_ul_min)
        mean, sd = synth.TABLE3_PC_KPA[tr.gel][rate]
        assert abs(tr.pc_kpa - mean) <= 2 * sd + 1e-12
        assert 0.9 - 1e-12 <= tr.t_init_s * rate / 4000 <= 1.1 + 1e-12
        for got, table in zip(
            (tr.r0_mm, tr.r1_mm, tr.tau_ms), synth.TABLE4[tr.gel][rate], strict=True
        ):
            assert abs(math.log(got / table)) < 0.25
        window_ms = tr.growth_window_s * 1e3
        assert abs(window_ms - max(4 * tr.tau_ms, 100.0)) <= 0.5e3 / 240
        assert 20 <= tr.n_pre <= 40 and 10 <= tr.n_post <= 20 and tr.n_shrink in (1, 2)
        assert tr.sample_rate_hz in (100, 200, 500, 1000)
        if tr.gel == "E":
            assert 0.25 * window_ms - 1e-9 <= tr.t_ar_turn_ms <= 0.65 * window_ms + 1e-9
        else:
            assert 0.2 * window_ms <= tr.t_ar_turn_ms <= 0.5 * window_ms
        assert tr.t_onset_s - tr.t_start_s == pytest.approx(tr.t_init_s)
        assert tr.onset_frame / tr.fps + tr.clock_offset_s == pytest.approx(tr.t_onset_s)
        last_growth = tr.onset_frame + tr.n_growth
        # The log drops when the drawn bubble starts to shrink, half a frame later.
        shrink_start = (last_growth + 0.5) / tr.fps
        assert shrink_start + tr.clock_offset_s == pytest.approx(tr.t_collapse_s)


def test_ar_patterns_turn_where_the_truth_says():
    """E: on a 0.01 ms grid the AR minimum is at t_ar_turn_ms (+/- grid) with value
    ar_at_turn, AR(0) in [1.25, 1.35], AR(T) in [1.3, 1.5]. VE: monotone decay, 95 % of
    the excess gone at t_ar_turn_ms, i.e. AR there = ar_at_turn."""
    for sample in ("E_0500_b1", "E_4000_b2", "E_8000_b3"):
        tr = _truth(sample)
        t = np.arange(0.0, tr.growth_window_s, 1e-5)
        ar = synth.aspect_ratio(tr, t)
        assert t[np.argmin(ar)] * 1e3 == pytest.approx(tr.t_ar_turn_ms, abs=0.01)
        # Grid half-step 5e-6 s off the vertex: a_pre (dt / t_m)^2 < 1e-8.
        assert ar.min() == pytest.approx(tr.ar_at_turn, abs=1e-7)
        assert 1.03 <= tr.ar_at_turn <= 1.08
        assert 1.25 <= ar[0] <= 1.35
        assert 1.3 <= synth.aspect_ratio(tr, tr.growth_window_s) <= 1.5
        assert tr.ar_turn_kind == "minimum"
    for sample in ("VE_0500_b1", "VE_8000_b2"):
        tr = _truth(sample)
        t = np.arange(0.0, tr.growth_window_s, 1e-4)
        ar = synth.aspect_ratio(tr, t)
        assert np.all(np.diff(ar) < 0) and 1.2 <= ar[0] <= 1.3
        ar_inf = tr.ar_floor
        at_turn = synth.aspect_ratio(tr, tr.t_ar_turn_ms / 1e3)
        assert (at_turn - ar_inf) / (ar[0] - ar_inf) == pytest.approx(0.05, rel=1e-9)
        assert at_turn == pytest.approx(tr.ar_at_turn, rel=1e-12)
        assert tr.ar_turn_kind == "plateau"
    frames = synth.frame_truth_table(_truth("E_0500_b1"))
    detected = frames[frames["detected"] == 1]
    np.testing.assert_allclose(detected["ar"], detected["major_mm"] / detected["minor_mm"])


def test_gvg_minimum_reference_check():
    """docs/physics.md section 11: Table 4's E-gel means give t* = 34.1, 30.8, 34.0, 39.0, 41.1, 21.5 ms
    (printed to 0.1 ms, hence 0.06); and t* is the minimum of R R'' + 1.5 R'^2."""
    expected = (34.1, 30.8, 34.0, 39.0, 41.1, 21.5)
    for rate, want in zip(synth.RATES_UL_MIN, expected, strict=True):
        r0, r1, tau = synth.TABLE4["E"][rate]
        assert synth.gvg_min_time_ms(r0, r1, tau) == pytest.approx(want, abs=0.06)
    tr = _truth("E_0500_b1")
    tau = tr.tau_ms / 1e3
    t = np.arange(0.0, 0.2, 1e-6)
    u = np.exp(-t / tau)
    r = tr.r0_mm + tr.r1_mm * (1 - u)
    gvg = r * (-tr.r1_mm / tau**2 * u) + 1.5 * (tr.r1_mm / tau * u) ** 2
    assert t[np.argmin(gvg)] * 1e3 == pytest.approx(tr.t_gvg_min_ms, abs=2e-3)
    assert synth.gvg_min_time_ms(1.0, 0.2, 10.0) is None  # 5 R1 <= R0 + R1


def test_fracture_energy_and_deborah():
    """docs/physics.md section 11: the Gc checks (1.477 and 2.413 J/m^2) and De = tau2 Rdot/R at the turn."""
    e = dataclasses.replace(_truth("E_0500_b1"), pc_kpa=11.39)
    ve = dataclasses.replace(_truth("VE_0500_b1"), pc_kpa=14.85)
    assert e.gc_j_m2 == pytest.approx(1.477, abs=5e-4)
    assert ve.gc_j_m2 == pytest.approx(2.413, abs=5e-4)
    tr = _truth("E_2000_b2")
    t, tau = tr.t_ar_turn_ms / 1e3, tr.tau_ms / 1e3
    h = 1e-7
    law = [tr.r0_mm + tr.r1_mm * (1 - math.exp(-x / tau)) for x in (t - h, t, t + h)]
    rdot = (law[2] - law[0]) / (2 * h)
    assert tr.deborah == pytest.approx(reference.TAU2_MIN["E"] * 60 * rdot / law[1], rel=1e-6)


def test_determinism():
    """Same seed: identical truth and frames; another seed or sample: different truth."""
    a, b = _truth("VE_2000_b1"), _truth("VE_2000_b1")
    assert a == b
    assert synth.sample_truth("VE_2000_b1", "VE", 1, 2000, seed=SEED + 1) != a
    assert _truth("VE_2000_b2").r0_mm != a.r0_mm
    frames_a = synth.iter_sample_frames(a)
    frames_b = synth.iter_sample_frames(b)
    for _ in range(a.onset_frame + 3):
        fa, fb = next(frames_a), next(frames_b)
    assert np.array_equal(fa, fb)
    # Truth is resolution-independent (draws do not depend on the frame size).
    big = _truth("VE_2000_b1", width_px=1920, height_px=1080)
    assert (big.r0_mm, big.pc_kpa, big.n_frames) == (a.r0_mm, a.pc_kpa, a.n_frames)


def test_written_sample_round_trip(tmp_path):
    """write_sample at a small frame size: the movie decodes (PyAV) to n_frames of the
    right size, close to the rendered frames (CRF 16 keeps the mean within 1 grey level),
    and the truth files and the pressure log are there with the contract names."""
    table = synth.demo_sample_table(gels=("E",), rates_ul_min=(8000,), batches=(1,), width_px=320)
    row = table.iloc[0].to_dict()
    synth.write_sample(tmp_path, row, seed=SEED, width_px=320, height_px=180)
    truth = synth.sample_truth("E_8000_b1", "E", 1, 8000, seed=SEED, width_px=320, height_px=180)
    rendered = synth.iter_sample_frames(truth)
    n = 0
    with av.open(str(tmp_path / row["movie"])) as container:
        for frame in container.decode(video=0):
            image = frame.to_ndarray(format="gray")
            assert image.shape == (180, 320)
            ref = next(rendered).astype(float)
            assert abs(image.mean() - ref.mean()) < 1.0
            n += 1
    assert n == truth.n_frames

    record = json.loads((tmp_path / "truth/samples/E_8000_b1.json").read_text())
    for key in (
        "sample", "gel", "batch", "rate_ul_min", "pc_kpa", "gc_j_m2", "t_init_s", "r0_mm",
        "r1_mm", "tau_ms", "t_ar_turn_ms", "ar_turn_kind", "ar_at_turn", "t_gvg_min_ms",
        "deborah", "onset_frame", "collapse_frame", "n_frames", "fps", "um_per_px",
        "clock_offset_s", "t_start_s", "t_onset_s", "t_collapse_s", "sample_rate_hz",
    ):  # fmt: skip
        assert key in record, key
    assert record["n_frames"] == n and record["um_per_px"] == 72.0
    frames = pd.read_csv(tmp_path / "truth/frames/E_8000_b1.csv")
    assert len(frames) == n and frames["detected"].sum() == truth.collapse_frame - truth.onset_frame
    assert frames.loc[frames["detected"] == 0, "r_eff_mm"].isna().all()
    log = (tmp_path / row["pressure"]).read_text()
    assert "millis" in log and len(log.splitlines()) > 100

    with pytest.raises(ValueError, match="um_per_px"):
        synth.write_sample(
            tmp_path, row | {"um_per_px": 36.0}, seed=SEED, width_px=320, height_px=180
        )


def test_sample_sheet_and_materials(tmp_path):
    table = synth.demo_sample_table()
    synth.write_sample_sheet(tmp_path, table)
    back = pd.read_csv(tmp_path / "samples.tsv", sep="\t")
    pd.testing.assert_frame_equal(back, table)
    synth.write_materials(tmp_path, seed=SEED)
    mats = pd.read_csv(tmp_path / "materials.tsv", sep="\t", dtype=str)
    assert list(mats.columns) == ["gel", "specimen", "test", "path"]
    assert (mats["test"] == "compression").sum() == 8 and (mats["test"] == "relaxation").sum() == 2
    for rel in mats["path"]:
        curve = pd.read_csv(tmp_path / rel)
        assert len(curve) > 50 and "stress_kpa" in curve.columns
    truth = json.loads((tmp_path / "truth/materials.json").read_text())
    assert truth["gels"]["E"]["c10_mean_kpa"] == pytest.approx(reference.TABLE1_C10_MEAN_E_KPA)
    assert truth["gels"]["E"]["e0_kpa"] == pytest.approx(12.57)
    assert truth["gels"]["VE"]["tau2_s"] == pytest.approx(reference.TAU2_MIN["VE"] * 60)


def test_clipped_flags_ellipses_leaving_the_frame():
    """A bubble centred 10 px from the left edge (R0 > 20 px) is clipped on every detected
    frame; the same bubble at the drawn centre never is (largest E bubble < 4 mm)."""
    truth = _truth("E_2000_b1")
    assert synth.frame_truth_table(truth)["clipped"].sum() == 0
    edge = synth.frame_truth_table(dataclasses.replace(truth, cx_px=10.0))
    assert (edge["clipped"] == edge["detected"]).all() and edge["clipped"].sum() > 20


@settings(max_examples=200, deadline=None)
@given(r_eff=st.floats(0.05, 50.0), ar=st.floats(1.0, 3.0))
def test_semi_axes_reproduce_r_eff_and_ar(r_eff, ar):
    """b = 2 E(m) R_eff / pi, a = AR b is the ellipse with 2A/P = R_eff (float rounding)."""
    a, b = synth.semi_axes_from_r_eff(r_eff, ar)
    area, perim = ellipse_area_perimeter(float(a), float(b))
    assert 2 * area / perim == pytest.approx(r_eff, rel=1e-12)
    assert a / b == pytest.approx(ar, rel=1e-12)
