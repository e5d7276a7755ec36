"""Issue 9 on scenes the demo does not make (cavrheo.synth scene variants, rendered).

Rough and lobed outlines keep their R_eff (goal 1) and never end the growth (goal 2);
crack-like remnants after the collapse are not reported (goal 2).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import growing_penny_movie

from cavrheo import segment, synth

V = synth.SceneVariant


def _run(variant, sample="VE_2000_b2", seed=11):
    gel, rate, batch = sample.split("_")
    truth = synth.sample_truth(sample, gel, int(batch[1:]), float(rate), seed=seed,
                               variant=variant)  # fmt: skip
    res = segment.segment_movie(synth.iter_sample_frames(truth), fps=truth.fps,
                                um_per_px=truth.um_per_px)  # fmt: skip
    table = synth.frame_truth_table(truth)
    growth = (table.frame >= truth.onset_frame) & (table.frame <= truth.peak_frame)
    return res, table, truth, growth


@pytest.mark.parametrize(
    "variant",
    [V(roughness_rms=0.015), V(lobes=3, lobe_amplitude=0.10, roughness_rms=0.004)],
    ids=["rough_1.5pct", "lobed_10pct"],
)
def test_rough_and_lobed_outlines_are_measured_through_the_growth(variant):
    res, table, truth, growth = _run(variant)
    assert res.ok and res.onset_frame == truth.onset_frame
    assert truth.peak_frame < res.collapse_frame <= truth.collapse_frame + 1  # not cut short
    got, ref = res.frames[growth], table[growth]
    rel = (got.r_eff_mm / ref.r_eff_mm - 1).abs()
    assert rel.notna().mean() >= 0.95  # the old ellipse gate kept 5 of 27 such frames
    assert rel.median() < 0.003 and rel.quantile(0.95) < 0.015
    assert set(got.measures.dropna()) <= {"outline+ellipse", "outline"}
    if variant.lobes:  # AR is left empty where the ellipse does not describe the outline
        assert (got.measures == "outline").mean() > 0.5
        assert got.ar[got.measures == "outline"].isna().all()


def test_remnant_cracks_after_the_collapse_are_not_bubbles():
    res, table, truth, growth = _run(V(n_remnants=8), sample="E_4000_b1")
    post = res.frames[res.frames.frame >= truth.collapse_frame]
    assert len(post) >= 10
    assert post.detected.mean() <= 0.02 and post.r_eff_mm.isna().all()
    # The collapse is placed in the shrinking frames, after the last growth frame.
    assert truth.peak_frame < res.collapse_frame <= truth.collapse_frame + 1
    assert not any(f >= res.collapse_frame for f, _ in res.outlines)


def test_heavily_clipped_circle_is_measured_with_its_uncertainty():
    """Discs larger than a 512x128 frame: two arcs, 44 % and 36 % of the outline visible;
    at 28 % (below min_visible_fraction) the frame is unsure, not measured."""
    from cavrheo.synth.scene import EllipseState, SceneStyle, render_frame

    style = SceneStyle(needle_width_px=0.0, rim_fraction=0.3)
    bg = render_frame(128, 512, None, style=style, needle_tip_xy_px=(256, -50))
    model = segment.build_background(bg)
    rng = np.random.default_rng(2)
    for radius, visible in ((100.0, 0.44), (120.0, 0.36), (150.0, 0.28)):
        e = EllipseState(256.3, 63.7, radius, radius, 0.0)
        frame = render_frame(128, 512, e, style=style, needle_tip_xy_px=(256, -50), rng=rng)
        m = segment.measure_frame(frame, model, centre_xy_px=(250.0, 60.0), radius_px=100.0)
        assert m.visible_fraction == pytest.approx(visible, abs=0.02)
        if visible < 0.3:
            assert not m.ok and m.quality == "unsure" and "inside the frame" in m.reason
            continue
        assert m.ok and m.quality == "clipped" and m.measures in ("circle", "ellipse")
        assert m.r_eff_px == pytest.approx(radius, rel=0.01)
        assert 0 < m.r_eff_sd_px < 0.01 * radius


def _needle_scene(rim_level: float, *, seed: int):
    """The 640x360 scene of the penny and contrast tests: style, needle tip, the noise
    generator after 8 rendered pre-roll frames, and the background built from them."""
    from cavrheo.synth.scene import SceneStyle, render_frame

    style = SceneStyle(needle_width_px=19.4, rim_level=rim_level)
    tip = (320.0, 170.0)
    rng = np.random.default_rng(seed)
    pre = [render_frame(360, 640, None, style=style, needle_tip_xy_px=tip, rng=rng)
           for _ in range(8)]  # fmt: skip
    model = segment.build_background(np.mean(pre, axis=0), n_frames=8)
    return style, tip, rng, model


def _penny_frames(rim_level: float, n: int = 3):
    """A pre-roll background and ``n`` frames of one penny crack seen edge-on (AR 4,
    sharp tips, one tip near the needle side), rendered with sensor noise."""
    from cavrheo.synth.scene import EllipseState, penny_outline, render_frame

    style, tip, rng, model = _needle_scene(rim_level, seed=5)
    e = EllipseState(321.4, 171.2, 150.0, 37.5, 27.0, shape=penny_outline(1.0))
    frames = [render_frame(360, 640, e, style=style, needle_tip_xy_px=tip, rng=rng)
              for _ in range(n)]  # fmt: skip
    return model, frames, e


def test_penny_crack_with_sharp_tips_keeps_its_r_eff():
    """Edge-on penny crack, AR 4, tip half-angle 27 deg: the polar series alone rounded the
    tips (R_eff +9.8 %); the rays cast into the wide gaps and the curve through the points
    follow them (the tips are still blunted by the PSF, within 1 %)."""
    from cavrheo.synth.scene import outline_area_perimeter

    model, frames, e = _penny_frames(rim_level=0.32)
    area, perim = outline_area_perimeter(e.a_px, e.b_px, e.shape)
    r_true = 2 * area / perim
    for frame in frames:
        blob = segment.detect_blob(frame, model)
        m = segment.measure_frame(frame, model, centre_xy_px=(blob.cx_px, blob.cy_px),
                                  radius_px=blob.radius_px)  # fmt: skip
        assert m.ok and m.measures in ("outline", "outline+ellipse")
        assert m.r_eff_px == pytest.approx(r_true, rel=0.01)
        assert m.area_px2 == pytest.approx(area, rel=0.01)
        assert m.perimeter_px == pytest.approx(perim, rel=0.015)


@pytest.mark.parametrize(("angle_deg", "seed"), [(36.0, 3), (-60.0, 4)])
def test_growing_penny_at_ar_8_is_tracked_with_its_tips(angle_deg, seed):
    """A penny crack seen edge-on, AR 8 (tip half-angle 14 deg), growing 4.4 px a frame at
    its tips (a 150 -> 190 px): 128 rays at equal angles about the centre miss the tips
    and the band about the previous outline cut them again (R_eff +4.7 to +6.1 % on every
    frame); rays at equal arc length on the previous outline, a band that grows with it
    and does not stand when the lens runs past it, and step 5b at the sharp turns keep
    every frame within 1 %, on the tracked (cheap) path."""
    frames, truth_px = growing_penny_movie(seed, angle_deg, 10)
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0)
    rows = res.frames.iloc[10:]
    rel = np.abs(rows.r_eff_mm.to_numpy() / truth_px - 1)  # 1 mm = 1 px here
    assert res.onset_frame == 10 and (rows.quality == "ok").all()
    assert (rows.method == "rays-cheap").mean() >= 0.8
    assert np.all(rel < 0.01), np.round(100 * rel, 2)


@pytest.mark.parametrize(("angle_deg", "tip_exponent"), [(80.0, 1.0), (100.0, 1.0), (90.0, 2.0)])
def test_tiny_penny_under_the_needle_is_not_reported_good(angle_deg, tip_exponent):
    """First frame of a penny crack (b 10 px, AR 3) lying along the needle, which hides
    most of it: the ellipse through the short visible arc ran along the needle and R_eff
    came out 26-44 % high, reported ok (tip exponent 2: not an ellipse, measured as an outline). The stretch the ellipse bridges is now measured
    by arc length and its jackknife uncertainty enters r_eff_sd: unsure, or within 3 %."""
    from cavrheo.synth.scene import EllipseState, penny_outline, render_frame
    from cavrheo.synth.scene import outline_area_perimeter as true_area_perimeter

    style, tip, rng, model = _needle_scene(0.32, seed=5)
    e = EllipseState(320.7, 170.0, 30.0, 10.0, angle_deg, shape=penny_outline(tip_exponent))
    area, perim = true_area_perimeter(e.a_px, e.b_px, e.shape)
    r_true = 2 * area / perim
    frame = render_frame(360, 640, e, style=style, needle_tip_xy_px=tip, rng=rng)
    blob = segment.detect_blob(frame, model)
    assert blob is not None
    m = segment.measure_frame(frame, model, centre_xy_px=(blob.cx_px, blob.cy_px),
                              radius_px=blob.radius_px)  # fmt: skip
    if m.ok:
        assert m.r_eff_px == pytest.approx(r_true, rel=0.03)
    else:
        assert m.quality == "unsure" and "bridged" in m.reason


@pytest.mark.parametrize("rim_level", [0.9, 0.93])
def test_low_rim_contrast_is_detected_from_the_frame_noise(rim_level):
    """Rim contrast 0.10 and 0.07 (the old fixed thresholds 0.15 / 0.12 saw nothing): the
    thresholds are multiples of the noise measured in the frame, and the outline is exact."""
    from cavrheo.synth.scene import EllipseState, ellipse_area_perimeter, render_frame

    style, tip, rng, model = _needle_scene(rim_level, seed=8)
    e = EllipseState(322.3, 171.8, 62.0, 50.0, 35.0)
    area, perim = ellipse_area_perimeter(e.a_px, e.b_px)
    r_true = 2 * area / perim
    for _ in range(3):
        frame = render_frame(360, 640, e, style=style, needle_tip_xy_px=tip, rng=rng)
        blob = segment.detect_blob(frame, model)
        assert blob is not None and abs(blob.cx_px - e.cx_px) < 10
        m = segment.measure_frame(frame, model, centre_xy_px=(blob.cx_px, blob.cy_px),
                                  radius_px=blob.radius_px)  # fmt: skip
        assert m.ok, m.reason
        assert m.r_eff_px == pytest.approx(r_true, rel=0.005)
    # Pure noise (no bubble) stays empty at these thresholds.
    empty = render_frame(360, 640, None, style=style, needle_tip_xy_px=tip, rng=rng)
    assert segment.detect_blob(empty, model) is None
    m = segment.measure_frame(empty, model, centre_xy_px=(e.cx_px, e.cy_px), radius_px=60.0)
    assert not m.ok


def _strip_movie(diameter_over_height: float, sample: str, seed: int, **variant):
    """A 256x64 strip without a needle, the bubble's peak diameter that many frame heights
    (``bench_vision_scenes.family_truth``'s ``diameter_over_height`` family, at half size)."""
    gel, rate, batch = sample.split("_")
    kw = dict(seed=seed, variant=V(ar_fixed=1.05, needle=False, **variant), width_px=256,
              height_px=64)  # fmt: skip
    truth = synth.sample_truth(sample, gel, int(batch[1:]), float(rate), **kw)
    r_mm = float(synth.r_eff_mm(truth, truth.growth_window_s))
    kw["um_per_px"] = 2e3 * r_mm / (diameter_over_height * 64)
    truth = synth.sample_truth(sample, gel, int(batch[1:]), float(rate), **kw)
    res = segment.segment_movie(synth.iter_sample_frames(truth), fps=truth.fps,
                                um_per_px=truth.um_per_px)  # fmt: skip
    return res, synth.frame_truth_table(truth), truth


def test_bubble_four_times_the_frame_height_collapses_when_it_vanishes():
    """From ~30 % of the outline inside on, the frames cannot be measured; the bubble stays
    present by its arcs, then by its rim at the border where it left the frame. The code
    before placed the collapse at frame 48 (a blob inside the dark crescent won over the
    tracked arcs; truth: peak 91, collapse 94)."""
    res, table, truth = _strip_movie(4.0, "VE_4000_b2", 0)
    assert res.onset_frame == truth.onset_frame
    assert truth.peak_frame < res.collapse_frame <= truth.collapse_frame + 1
    rel = (res.frames.r_eff_mm / table.r_eff_mm - 1).abs().dropna()
    assert len(rel) >= 5 and rel.max() < 0.03  # the frames measured are right
    present = res.frames[(res.frames.frame > truth.onset_frame + 10)
                         & (res.frames.frame <= truth.peak_frame)]  # fmt: skip
    assert (present.detected == 1).all() and present.r_eff_mm.isna().mean() > 0.8


@pytest.mark.parametrize(
    "ratio, sample, seed, variant",
    [
        (4.0, "E_4000_b1", 1, dict(n_remnants=16, rebound_fraction=0.4)),
        (4.0, "VE_4000_b2", 1, dict(n_remnants=8)),
        (2.5, "E_4000_b1", 0, dict(n_remnants=16, rebound_fraction=0.4)),
    ],
    ids=["4x_remnants16_rebound", "4x_remnants8", "2.5x_remnants16_rebound"],
)
def test_remnants_of_a_bubble_larger_than_the_frame_are_not_reported(ratio, sample, seed, variant):
    """Crack networks left where a strip-filling bubble was are no evidence that it is still
    there. Taking a clipped frame's size from its arc model (33f752b, reverted) or the
    darkness of the bubble's footprint kept the growth alive after the collapse (false
    positives 0.19-1.0 of these frames); the code before ended the growth early (frame 26
    to 55 for a peak at 53 to 91)."""
    res, table, truth = _strip_movie(ratio, sample, seed, **variant)
    assert truth.peak_frame < res.collapse_frame <= truth.collapse_frame + 1
    post = res.frames[res.frames.frame >= truth.collapse_frame]
    assert len(post) >= 10 and post.detected.mean() <= 0.02 and post.r_eff_mm.isna().all()
