"""Scene families of cavrheo.synth (SceneVariant): the truth says what the frames show."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cavrheo import synth
from cavrheo.synth import dataset, scene

V = synth.SceneVariant


def _truth(variant: V, **kw) -> synth.SampleTruth:
    return synth.sample_truth("E_2000_b1", "E", 1, 2000, seed=5, variant=variant, **kw)


def test_rebound_regrows_after_the_first_collapse():
    truth = _truth(V(rebound_fraction=0.5, rebound_frames=6))
    table = synth.frame_truth_table(truth)
    start = truth.rebound_start_frame
    assert start == truth.collapse_frame + dataset.N_REBOUND_GAP
    assert len(table) == truth.n_frames == truth.collapse_frame + 3 + 6 + truth.n_post
    rebound = table[table.phase == "rebound"]
    assert rebound.frame.tolist() == list(range(start, start + 6))
    assert rebound.detected.eq(1).all()
    r_peak = table.r_eff_mm[truth.peak_frame]
    k = np.arange(6)
    np.testing.assert_allclose(rebound.r_eff_mm, 0.5 * r_peak * np.sin(np.pi * (k + 0.5) / 6))
    gap = table.iloc[truth.collapse_frame : start]
    assert gap.detected.eq(0).all() and gap.phase.eq("post").all()
    frames = list(synth.iter_sample_frames(truth, noise=False))
    centre = (int(round(truth.cy_px)), int(round(truth.cx_px)) + 5)  # beside the needle
    rim = lambda f: frames[f][centre[0], :].min()  # noqa: E731
    assert rim(start + 3) < 0.6 * rim(truth.collapse_frame + 1)


def test_flash_frames_are_brighter_and_listed():
    truth = _truth(V(flash_every=5, flash_gain=1.3))
    table = synth.frame_truth_table(truth)
    assert table.flash.tolist() == [int(f % 5 == 4) for f in range(truth.n_frames)]
    frames = list(synth.iter_sample_frames(truth, noise=False))
    corner = np.array([f[:20, :20].mean() for f in frames])
    ratio = corner[4] / corner[3]
    assert ratio == pytest.approx(1.3, rel=0.02)


def test_occluder_dust_speckle_are_static_and_remnants_follow_the_collapse():
    truth = _truth(V(occlusion=0.2, n_dust=20, speckle_contrast=0.05, n_remnants=4))
    feats = dataset._features(truth)
    assert len(feats.marks) == 21 and len(feats.remnants) >= 4 * 4
    occluder = feats.marks[-1]
    r_peak_px = float(synth.r_eff_mm(truth, truth.growth_window_s)) * 1e3 / truth.um_per_px
    # A disc centred on the peak outline covering 20 % of its angle.
    assert occluder.r_px == pytest.approx(2 * r_peak_px * math.sin(math.pi * 0.1))
    assert math.hypot(occluder.cx_px - truth.cx_px, occluder.cy_px - truth.cy_px) == (
        pytest.approx(r_peak_px)
    )
    frames = list(synth.iter_sample_frames(truth, noise=False))
    row, col = int(round(occluder.cy_px)), int(round(occluder.cx_px))
    assert frames[0][row, col] < 0.3 * frames[0][0:10, 0:10].mean()  # in the pre-roll too
    # Speckle and dust are static: two pre-roll frames differ by the drift factor only.
    ratio = frames[15][:100, :200].astype(float) / frames[0][:100, :200]
    assert ratio.std() < 0.01 and frames[0][:100, :200].std() > 5
    table = synth.frame_truth_table(truth)
    post = table[table.phase == "post"]
    assert post.detected.eq(0).all()
    # Remnant lines darken the frame after the collapse, not before the onset.
    before, after = frames[truth.onset_frame - 1], frames[truth.collapse_frame + 2]
    diff = before.astype(int) - after.astype(int)
    assert (diff > 30).sum() > 50
    assert np.all(np.abs(frames[0].astype(int) - before.astype(int)) <= 12)  # drift only


def test_interior_texture_stays_inside_and_keeps_the_outline():
    """Crack lines and specks change the interior, not the half-level outline."""
    rng = np.random.default_rng(3)
    tex = scene.textured_interior(rng, n_cracks=10, n_specks=20)
    plain = scene.EllipseState(320.0, 180.0, 80.0, 64.0, 10.0)
    textured = scene.EllipseState(320.0, 180.0, 80.0, 64.0, 10.0, interior=tex)
    a = scene.render_frame(360, 640, plain, quantize=False)
    b = scene.render_frame(360, 640, textured, quantize=False)
    yy, xx = np.mgrid[0:360, 0:640]
    t = math.radians(10.0)
    u = (xx - 320) * math.cos(t) + (yy - 180) * math.sin(t)
    v = -(xx - 320) * math.sin(t) + (yy - 180) * math.cos(t)
    rho = np.hypot(u / 80, v / 64)
    assert np.abs(a - b)[rho > 0.93].max() == 0
    assert (np.abs(a - b)[rho < 0.85] > 20).sum() > 100  # dark lines and bright specks
    assert (b > a + 20).any() and (b < a - 20).any()


def test_custom_scale_and_no_needle_and_penny():
    big = _truth(V(needle=False), width_px=512, height_px=128, um_per_px=10.0)
    assert big.um_per_px == 10.0
    table = synth.frame_truth_table(big)
    assert table.clipped[big.peak_frame] == 1  # R ~ 3 mm = 300 px > the 128 px height
    frame = next(iter(synth.iter_sample_frames(big, noise=False)))
    assert frame.min() > 100  # no needle
    penny = _truth(V(tip_exponent=1.0, ar_fixed=8.0))
    st = synth.ellipse_at(penny, penny.growth_window_s)
    assert st.a_px / st.b_px == pytest.approx(8.0)
    area, perim = scene.outline_area_perimeter(st.a_px, st.b_px, st.shape)
    assert area == pytest.approx(8 * st.a_px * st.b_px / 3, rel=1e-7)
    r_px = synth.frame_truth_table(penny).r_eff_mm[penny.peak_frame] * 1e3 / penny.um_per_px
    assert 2 * area / perim == pytest.approx(r_px, rel=1e-9)
