"""First growth frames below ``min_semi_minor_px`` measured by an image-model fit
(segment step 12d, :func:`cavrheo.segment.fit_small_bubble`).

Single frames drawn here (a dark rim 2.5 px wide around a bright interior, 16 x 16
sub-pixel coverage, Gaussian PSF, Gaussian noise of 2.5 grey levels on a gel of 170 (redteam4's
noise after its codec: 2.1-3.2 levels), a needle bar ending in the bubble: redteam4's look); a movie from ``cavrheo.synth.scene`` (its own lens
profile) for the tracker.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from cavrheo import segment

GEL = 170.0


def _ellipse_truth(a, b):
    area, perim = segment.ellipse_area_perimeter_px(a, b)
    return 2 * area / perim


def _frame(cx, cy, a, b, angle_deg, sigma, rng, *, n=64, rim=(0.3, 0.9), needle=True,
           noise=2.5, bubble=True):  # fmt: skip
    """Grey frame (n x n) with an optional bubble and a needle bar (8 px, level 0.15 of the
    gel) coming from the top and ending at the bubble's centre."""
    s = 16
    ys, xs = np.mgrid[0 : n * s, 0 : n * s]
    xs = (xs + 0.5) / s - 0.5
    ys = (ys + 0.5) / s - 0.5
    t = np.ones((n * s, n * s))
    if bubble:
        c, sn = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
        xr, yr = c * (xs - cx) + sn * (ys - cy), -sn * (xs - cx) + c * (ys - cy)
        u = np.sqrt((xr / a) ** 2 + (yr / b) ** 2)
        q = 1 - 2.5 / math.sqrt(a * b)
        t = np.where(u < q, rim[1], np.where(u < 1, rim[0], 1.0))
    if needle:
        bar = (np.abs(xs - cx) <= 4.0) & (ys <= cy)
        t = np.where(bar, 0.15, t)
    img = GEL * t.reshape(n, s, n, s).mean(axis=(1, 3))
    img = cv2.GaussianBlur(img, (0, 0), sigma)
    return img + rng.normal(0, noise, img.shape)


def _background(sigma, rng, n=64, cx=32.0, cy=32.0):
    frames = [_frame(cx, cy, 1, 1, 0, sigma, rng, n=n, bubble=False) for _ in range(10)]
    return segment.build_background(np.mean(frames, axis=0).astype(np.float32), n_frames=10)


def _fit(b, ar, sigma, seed, rim=(0.3, 0.9)):
    rng = np.random.default_rng(seed)
    cx, cy = 32.0 + rng.uniform(-0.5, 0.5), 32.0 + rng.uniform(-0.5, 0.5)
    angle = rng.uniform(-90, 90)
    bg = _background(sigma, rng)
    frame = _frame(cx, cy, ar * b, b, angle, sigma, rng, rim=rim)
    # the start: an outline ellipse a little off (centre 0.7 px, axes 10 %, angle 10 deg)
    start = segment.EllipseFit(cx + 0.7, cy - 0.5, 1.1 * ar * b, 0.9 * b, angle + 10, 0.0, 0,
                               (0.0,) * 6)  # fmt: skip
    opts = segment.SegmentOptions(transfer="linear")
    patch = segment.small_bubble_patch(frame, bg, start, 1.15 * sigma, opts)
    assert patch is not None
    fit = segment.fit_small_bubble(*patch, start, 1.15 * sigma)
    return fit, _ellipse_truth(ar * b, b)


def test_small_blurred_ellipse_recovered_within_its_own_sd():
    """b = 6 px (the floor 9), AR 1.6, PSF sd 1 px, the needle hiding part of it: the
    fitted R_eff is within 3 of its own sd of the truth, that sd within 1 % (taken), over
    4 seeds; the fitted PSF within 20 % of 1 px."""
    for seed in range(4):
        fit, truth = _fit(6.0, 1.6, 1.0, seed)
        assert fit is not None
        err = fit.r_eff_px - truth
        assert fit.r_eff_sd_px <= 0.01 * fit.r_eff_px, (seed, fit)
        assert abs(err) <= 3.0 * fit.r_eff_sd_px, (seed, err / truth, fit.r_eff_sd_px / truth)
        assert abs(fit.sigma_px - 1.0) < 0.2, fit.sigma_px


def test_tiny_frame_under_heavy_blur_states_its_uncertainty():
    """b = 3 px under a PSF of sd 2 px: the blur and the size trade off, and the fit's
    own sd says so (over 1 % of R_eff: the frame must stay unsure); the truth is within 3
    of that sd."""
    for seed in range(3):
        fit, truth = _fit(3.0, 1.3, 2.0, 10 + seed)
        if fit is None:
            continue
        assert fit.r_eff_sd_px > 0.01 * fit.r_eff_px, (seed, fit)
        assert abs(fit.r_eff_px - truth) <= 3.0 * fit.r_eff_sd_px + 0.02 * truth


def _synth_movie(states, seed, psf_px):
    from cavrheo.synth.scene import SceneStyle, render_frame

    tip = (320.0, 170.0)
    style = SceneStyle(needle_width_px=8.0, psf_sigma_px=psf_px)
    rng = np.random.default_rng(seed)
    frames = [render_frame(360, 640, None, style=style, needle_tip_xy_px=tip, rng=rng)
              for _ in range(10)]  # fmt: skip
    frames += [render_frame(360, 640, e, style=style, needle_tip_xy_px=tip, rng=rng)
               for e in states]  # fmt: skip
    return frames


def test_first_frame_below_the_floor_by_the_image_fit_in_a_movie():
    """``cavrheo.synth.scene`` (its own lens profile, PSF 0.5 px), first growth frame b =
    6 px (the floor 9; step 12c's bias bound fails: the outline method leaves it unsure),
    then b = 18, 24, ... px: the first frame is measured (method image-fit) within 3 of
    its stated sd of the truth, the onset is that frame, every later frame is the same as
    with the fit switched off. (At PSF 0.7 px this scene reads +1.2 % at a stated sd of
    0.32 %: its lens has a smoothstep interior and an edge drawn as the PSF's fraction at
    the distance to the outline, not a blurred ellipse; docs/notes/vision.md, tenth
    session.)"""
    from cavrheo.synth.scene import EllipseState, ellipse_area_perimeter

    states = [EllipseState(320.4, 170.3, 1.3 * b, b, 30.0) for b in (6.0, 18.0, 24.0, 29.0, 33.0)]
    frames = _synth_movie(states, 21, 0.5)
    on = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0, fit_small_bubbles=True)
    off = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0, fit_small_bubbles=False)
    rows, base = on.frames.set_index("frame"), off.frames.set_index("frame")
    assert on.onset_frame == off.onset_frame == 10
    assert base.quality.loc[10] == "unsure" and np.isnan(base.r_eff_mm.loc[10])
    area, perim = ellipse_area_perimeter(states[0].a_px, states[0].b_px)
    truth = 2 * area / perim
    assert rows.method.loc[10] == "image-fit" and rows.quality.loc[10] == "ok"
    assert abs(rows.r_eff_mm.loc[10] - truth) <= 3.0 * rows.r_eff_sd_mm.loc[10], (
        rows.r_eff_mm.loc[10] / truth - 1,
        rows.r_eff_sd_mm.loc[10] / truth,
    )
    assert rows.r_eff_sd_mm.loc[10] <= 0.01 * rows.r_eff_mm.loc[10]
    later = rows.loc[11:].drop(columns=["r_eff_sd_mm"])
    assert later.equals(base.loc[11:].drop(columns=["r_eff_sd_mm"]))
