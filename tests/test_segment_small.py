"""Small bubbles and blurred tips (issue 9): the edge placed by a fitted blurred-rim profile
(segment step 6b), tips restored by a blur model (step 8b), no collapse before the first
measurable frame. Scenes from ``cavrheo.synth.scene`` (its own lens profile and PSF)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import growing_penny_movie

from cavrheo import segment, synth


def _small_scene(psf_px: float, seed: int, needle_px: float = 8.0):
    from cavrheo.synth.scene import SceneStyle, render_frame

    style = SceneStyle(needle_width_px=needle_px, psf_sigma_px=psf_px)
    tip = (320.0, 170.0)
    rng = np.random.default_rng(seed)
    pre = [render_frame(360, 640, None, style=style, needle_tip_xy_px=tip, rng=rng)
           for _ in range(8)]  # fmt: skip
    return style, tip, rng, segment.build_background(np.mean(pre, axis=0), n_frames=8)


def _small_r_eff_error(psf_px, b_px, seed, **options):
    from cavrheo.synth.scene import EllipseState, ellipse_area_perimeter, render_frame

    style, tip, rng, model = _small_scene(psf_px, seed)
    e = EllipseState(320.6 + 0.3 * seed, 170.4, 1.2 * b_px, b_px, 25.0 + 20.0 * seed)
    area, perim = ellipse_area_perimeter(e.a_px, e.b_px)
    frame = render_frame(360, 640, e, style=style, needle_tip_xy_px=tip, rng=rng)
    blob = segment.detect_blob(frame, model)
    m = segment.measure_frame(frame, model, centre_xy_px=(blob.cx_px, blob.cy_px),
                              radius_px=blob.radius_px,
                              options=segment.SegmentOptions(**options))  # fmt: skip
    return m, m.r_eff_px / (2 * area / perim) - 1


@pytest.mark.parametrize(
    ("psf_px", "b_px", "seed"), [(1.0, 11.0, 0), (1.0, 13.0, 1), (1.3, 13.0, 2)]
)
def test_small_bubble_edge_from_its_fitted_profile(psf_px, b_px, seed):
    """A bubble at needle-tip size (b 11-13 px, 8 px needle): its dark rim (0.2 b) is
    hardly wider than the blur, the rim sample reads bright and the half level put the
    edge too far out: R_eff +0.4 to +0.7 % at PSF 1 px, and at PSF 1.3 px the edge
    width test (0.1 b) left the frame unsure. The fitted rim profile places the edge:
    within 0.3 % (0.45 % at PSF 1.3)."""
    m, rel = _small_r_eff_error(psf_px, b_px, seed)
    assert m.ok, m.reason
    assert abs(rel) < (0.003 if psf_px <= 1.0 else 0.0045), rel
    old, rel_old = _small_r_eff_error(psf_px, b_px, seed, fit_edge_profile=False)
    assert not old.ok or rel_old > 0.003  # the half-level edge alone: biased or unsure


def test_bubble_too_small_to_measure_is_not_a_collapse():
    """A bubble that stays at b ~ 7 px (under min_semi_minor_px: every frame unsure) for
    14 frames after its onset, then grows: the run of unsure frames before its first
    measurable frame is no collapse (it was, after max_unsure_run = 12 frames, and the
    growth was lost); the later frames are measured."""
    from cavrheo.synth.scene import EllipseState, ellipse_area_perimeter, render_frame

    style, tip, rng, _ = _small_scene(0.8, 7)
    frames = [render_frame(360, 640, None, style=style, needle_tip_xy_px=tip, rng=rng)
              for _ in range(10)]  # fmt: skip
    b = [7.0] * 14 + list(np.linspace(12.0, 20.0, 6))
    states = [EllipseState(320.6, 170.8, 1.15 * v, v, 30.0) for v in b]
    frames += [render_frame(360, 640, e, style=style, needle_tip_xy_px=tip, rng=rng)
               for e in states]  # fmt: skip
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0)
    assert res.onset_frame is not None and res.onset_frame <= 12
    assert res.collapse_frame is None
    rows = res.frames.iloc[24:]
    truth = [2 * np.divide(*ellipse_area_perimeter(e.a_px, e.b_px)) for e in states[14:]]
    rel = rows.r_eff_mm.to_numpy() / np.array(truth) - 1
    assert np.isfinite(rel).all() and np.all(np.abs(rel) < 0.01), rel


def test_penny_tips_deblurred_at_ar_8():
    """A penny crack seen edge-on at AR 8 (tip half-angle 14 deg): the blur rounds the
    last px of each tip and R_eff came out +0.3 to +0.8 % on every frame (the perimeter
    short by the tips). A and P from the outline whose blurred image crosses half
    contrast at the measured points: median |error| within 0.3 % and smaller than
    without (``deblur_tips`` false)."""
    frames, truth = growing_penny_movie(3, 36.0, 8)
    errors = {}
    for deblur in (True, False):
        opts = segment.SegmentOptions(deblur_tips=deblur)
        res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0, options=opts)
        rel = res.frames.r_eff_mm.to_numpy()[10:] / truth - 1
        assert np.isfinite(rel).all()
        errors[deblur] = float(np.median(np.abs(rel)))
    assert errors[True] < 0.003, errors
    assert errors[False] > 0.003 and errors[True] < errors[False], errors


def test_motion_blurred_fast_growth_frame_is_not_measured_by_the_profile(monkeypatch):
    """The demo's E_8000 growth doubles the radius in the frame after the onset
    (b ~ 23 px, motion blur widens its edge past 0.1 b). The fitted rim profile (a
    Gaussian blur) would place that edge -1.1 % off, which moved the growth law's R0 by
    -7 % on the demo's E_8000_b3; the frame is unsure, as the width test made it before
    step 6b. Every frame measured in the first ten of the growth is within 0.3 %."""
    truth = synth.sample_truth("E_8000_b3", "E", 3, 8000.0, seed=0)
    true_r = synth.frame_truth_table(truth).set_index("frame")["r_eff_mm"]
    kw = {"fps": truth.fps, "um_per_px": truth.um_per_px}

    def first_frames():
        res = segment.segment_movie(synth.iter_sample_frames(truth), **kw)
        f = res.frames.set_index("frame")
        rows = range(res.onset_frame, res.onset_frame + 10)
        return f.loc[rows, "quality"], (f.loc[rows, "r_eff_mm"] / true_r.loc[rows] - 1).abs()

    quality, err = first_frames()
    assert quality.iloc[1] == "unsure"
    assert (quality.iloc[2:] == "ok").all()
    assert err.max() < 0.003, err
    monkeypatch.setattr(segment._MovieTracker, "_motion_blur_check", lambda self, m: m)
    quality, err = first_frames()
    assert quality.iloc[1] == "ok" and err.iloc[1] > 0.008  # the profile's edge, blurred


def _half_level_outline(r_of_theta, sigma_px, ss=4, step_px=1.0):
    """A shape ``r(theta)`` about (0, 0) filled at ``ss`` x (no anti-aliasing), blurred by
    ``sigma_px``, its half-level crossings found along rays ``step_px`` apart in arc
    length: the measured outline (a feature outline through its points), and the true
    area and perimeter of the shape as filled (fillPoly's own outward bias of ~1/(2 ss)
    px taken from the filled area)."""
    import cv2

    th_d = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    r_d = r_of_theta(th_d)
    pad = 8.0 * sigma_px + 12.0
    cx, cy = r_d.max() + pad + 0.3, r_d.max() + pad + 0.7
    side = int(2 * (r_d.max() + pad)) + 2
    x_d, y_d = r_d * np.cos(th_d), r_d * np.sin(th_d)
    area = segment._polygon_area(x_d, y_d)
    perim = segment._polygon_perimeter(x_d, y_d)
    mask = np.zeros((side * ss, side * ss), np.float32)
    pts = np.column_stack([(cx + x_d + 0.5) * ss - 0.5, (cy + y_d + 0.5) * ss - 0.5])
    cv2.fillPoly(mask, [np.rint(pts * 16).astype(np.int32)], 1.0, cv2.LINE_8, 4)
    shift = (float(mask.sum()) / ss**2 - area) / perim
    area, perim = area + shift * perim, perim + 2 * np.pi * shift
    blurred = cv2.GaussianBlur(mask, (0, 0), sigma_px * ss)
    arc = np.r_[0.0, np.cumsum(np.hypot(np.diff(x_d), np.diff(y_d)))]
    theta = np.interp(np.arange(0.0, arc[-1], step_px), arc, th_d)
    r0 = r_of_theta(theta)
    t = np.arange(-6.0, 6.0, 0.02)
    r = r0 + segment._half_crossings(blurred, 0, 0, ss, cx, cy, theta, r0, t)
    outline = segment.PolarOutline(cx, cy, r, float(r.max()), theta_rad=theta, feature=True)
    return outline, 2 * area / perim


def _r_eff(outline):
    a, p = segment._polar_area_perimeter(outline)
    return 2 * a / p


def test_deblurred_penny_tips_recover_r_eff_on_a_clean_outline():
    """Step 8b on the exact half-level outline of a blurred penny (AR 12, b = 16 px, blur
    sd 1 px, no noise): the measured outline reads R_eff +0.09 % (the tips rounded
    off); the tips found by their curvature x blur sd (> ``tip_curvature_blur``) and
    modelled there, the rest moved out by s^2 kappa / 2, give it within 0.03 %. (The
    whole outline's forward model of the eighth session gave -0.13 %.)"""
    a, b = 192.0, 16.0

    def penny(th):
        return 1.0 / np.hypot(np.cos(th) / a, np.sin(th) / b)

    outline, truth = _half_level_outline(penny, 1.0, ss=8)
    before = _r_eff(outline) / truth - 1
    sharp = segment.deblurred_outline(outline, 1.0)
    after = _r_eff(sharp) / truth - 1
    assert before > 0.0006, before
    assert abs(after) < 0.0003, (before, after)
    # The tips are the only stretches modelled: two windows, at the two ends.
    x, y = outline.r_px * np.cos(outline.theta_rad), outline.r_px * np.sin(outline.theta_rad)
    turn, arc, perim = segment._blur_turning(x, y, 2.0)
    windows = segment._tip_windows(turn, arc, perim, 2.0, 4 * 0.2)
    assert len(windows) == 2
    ends = [np.cos(outline.theta_rad[w]).mean() for w in windows]
    assert sorted(np.sign(ends)) == [-1.0, 1.0], ends


def test_folded_outline_is_no_tip():
    """A folded rough outline at 1080p (redteam3's ``wrinkled``: folds 5 % of R, R 250 px,
    blur sd 2.4 px) has no stretch whose curvature x blur sd reaches
    ``tip_curvature_blur``: no forward model runs (on such movies it cost ~10 x the
    decoding). The blur flattens the folds (R_eff of the half-level outline +0.2 %); moved
    out by s^2 kappa / 2 the outline is within 0.05 % of the truth."""

    def folded(th):
        return 250.0 * (1 + 0.05 * np.sin(9 * th + 0.4) + 0.02 * np.sin(23 * th))

    outline, truth = _half_level_outline(folded, 2.4, ss=2, step_px=2.0)
    x, y = outline.r_px * np.cos(outline.theta_rad), outline.r_px * np.sin(outline.theta_rad)
    turn, arc, perim = segment._blur_turning(x, y, 4.8)
    assert not segment._tip_windows(turn, arc, perim, 4.8, 4 * 0.2)
    before = _r_eff(outline) / truth - 1
    after = _r_eff(segment.deblurred_outline(outline, 2.4)) / truth - 1
    assert before > 0.0015 and abs(after) < 0.0005, (before, after)
