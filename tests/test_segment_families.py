"""Issue 9 on scenes the demo does not make (cavrheo.synth scene variants, rendered).

Rough and lobed outlines keep their R_eff (goal 1) and never end the growth (goal 2);
crack-like remnants after the collapse are not reported (goal 2).
"""

from __future__ import annotations

import numpy as np
import pytest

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
