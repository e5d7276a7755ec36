"""The blur's bias on edge points and AR (issue 9; benchmarks/bench_vision_ar_bias.py).

The scenes are physically blurred: the exact pixel coverage of an ellipse (16 x 16
sub-samples per pixel on the outline's band), then a Gaussian PSF. Unlike the demo
renderer (the step blurred along the signed distance, which has no curvature term),
such an edge's half level lies ``s^2 kappa / 2`` inside the outline.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.special import ndtr

from cavrheo import segment

H, W = 160, 200


def _blurred_ellipse(a, b, angle_deg, cx, cy, psf_px, rim=0.3, level=200.0, n_sub=16):
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    t = math.radians(angle_deg)

    def rho(x, y):
        u = (x - cx) * math.cos(t) + (y - cy) * math.sin(t)
        v = -(x - cx) * math.sin(t) + (y - cy) * math.cos(t)
        return np.hypot(u / a, v / b)

    r = rho(xx, yy)
    cover = (r < 1).astype(np.float64)
    band = np.abs(r - 1) < 2.5 / b
    sub = (np.arange(n_sub) + 0.5) / n_sub - 0.5
    shape = (int(band.sum()), n_sub, n_sub)
    sx = np.broadcast_to(xx[band][:, None, None] + sub[None, None, :], shape)
    sy = np.broadcast_to(yy[band][:, None, None] + sub[None, :, None], shape)
    cover[band] = (rho(sx, sy) < 1).reshape(len(sx), -1).mean(axis=1)
    img = level * (1 - (1 - rim) * cover)
    return cv2.GaussianBlur(img.astype(np.float32), (0, 0), psf_px)


def test_probit_crossing_finds_a_blurred_step_wherever_the_samples_fall():
    """Linear interpolation misses a blurred step's crossing by up to ~0.02 px, by an
    amount that depends on the sampling phase (a drifting, frame-to-frame correlated
    bias); the probit interpolation finds it to ~1e-3 px."""
    x = np.arange(12.0)
    err_lin, err_probit = [], []
    for s in (0.7, 1.0, 1.4):
        for x0 in 5.0 + np.linspace(0, 1, 21)[:-1] + 0.013:
            profile = (0.3 + 0.7 * ndtr((x - x0) / s))[None, :].astype(np.float32)
            lin, found = segment._outer_crossing(profile, 0.65)
            pro, _ = segment._outer_crossing(profile, 0.65, rim=0.3, contrast=0.7)
            assert found[0]
            err_lin.append(lin[0] - x0)
            err_probit.append(pro[0] - x0)
    assert np.max(np.abs(err_lin)) > 0.01
    assert np.max(np.abs(err_probit)) < 2e-3


@pytest.fixture(scope="module")
def flat_background():
    return segment.build_background(np.full((H, W), 200.0, np.float32))


def _ar_errors(background, correct: bool) -> np.ndarray:
    opts = segment.SegmentOptions(correct_edge_blur=correct)
    errs = []
    b, ar = 20.0, 1.3
    for angle, dx, dy in [(0, 0.1, 0.3), (30, 0.4, 0.7), (60, 0.7, 0.2), (90, 0.25, 0.55),
                          (120, 0.9, 0.9), (150, 0.55, 0.05)]:  # fmt: skip
        cx, cy = W / 2 + dx, H / 2 + dy
        frame = _blurred_ellipse(ar * b, b, angle, cx, cy, psf_px=1.2)
        m = segment.measure_frame(frame, background, centre_xy_px=(cx, cy),
                                  radius_px=b * math.sqrt(ar), options=opts)  # fmt: skip
        assert m.ok and m.measures == "outline+ellipse"
        errs.append(m.ellipse.a_px / m.ellipse.b_px - ar)
    return np.array(errs)


def test_blur_corrected_ar_recovers_a_small_blurred_ellipse(flat_background):
    """b = 20 px, AR 1.3, PSF 1.2 px (edge width ~1.8 px): the raw points' AR is low by
    ~(s^2 / 2)(1/b^2 - 1/a^2) AR ~ 1.2e-3; corrected, within 3e-4 on every orientation."""
    raw = _ar_errors(flat_background, correct=False)
    fixed = _ar_errors(flat_background, correct=True)
    assert raw.mean() < -8e-4 and (raw < 0).all()
    assert abs(fixed.mean()) < 2e-4 and np.abs(fixed).max() < 4e-4
