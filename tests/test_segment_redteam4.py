"""Failures found on the independent scenes of benchmarks/bench_vision_redteam4.py (issue 9).

A bubble whose bright interior carries crack lines near the needle tip: the rays beside
the needle run into it inside the bubble, and their outermost crossing is a crack's.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from cavrheo import segment

W, H, S = 320, 240, 4  # frame, supersampling
CX, CY, R = 160.3, 131.7, 70.0
TIP_Y = CY - 30.0
# cracks (start x, start y, direction deg with y down, length px): across the needle's
# axis between the centre and the tip, as a laser- or needle-damaged interior shows them
CRACKS = [(CX - 14, CY - 12, 8, 26), (CX - 10, CY - 22, -12, 22), (CX + 12, CY - 5, 200, 20)]


def _scene(bubble: bool, cracks: bool, seed: int, tip_y: float = TIP_Y) -> np.ndarray:
    """Code values: gel 170, a dark rim (12 px, 0.3) around a bright interior (0.9), an
    opaque needle from the top to ``tip_y``, dark crack lines (0.45) inside."""
    ys, xs = np.mgrid[0 : H * S, 0 : W * S].astype(float)
    xs, ys = (xs + 0.5) / S, (ys + 0.5) / S
    t = np.ones_like(xs)
    if bubble:
        rho = np.hypot(xs - CX, ys - CY)
        t = np.where(rho < R, np.where(rho < R - 12.0, 0.9, 0.3), 1.0)
        if cracks:
            for x0, y0, ang, length in CRACKS:
                dx, dy = math.cos(math.radians(ang)), math.sin(math.radians(ang))
                along = (xs - x0) * dx + (ys - y0) * dy
                across = np.abs(-(xs - x0) * dy + (ys - y0) * dx)
                on = (along > 0) & (along < length) & (across < 0.8)
                t = np.where(on, t * 0.45, t)
    needle = (np.abs(xs - CX) < 5.0) & (ys < tip_y)
    t = np.where(needle, 0.15, t)
    img = 170.0 * t.reshape(H, S, W, S).mean(axis=(1, 3))
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    img += np.random.default_rng(seed).normal(0, 2.0, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cracks_beside_the_needle_are_not_the_outline(seed):
    # main: the rays beside the needle end on the cracks (r ~ 10-25 px); the outline
    # series takes their run for an inward feature: R_eff -21 % (54.98 px for 70)
    bg = segment.build_background(
        np.mean([_scene(False, False, 100 + k) for k in range(8)], axis=0), n_frames=8
    )
    frame = _scene(True, True, seed)
    m = segment.measure_frame(frame, bg, centre_xy_px=(CX, CY), radius_px=R, path="robust")
    assert m.ok, m.reason
    assert abs(m.r_eff_px / R - 1) < 0.005, m.r_eff_px


def test_bubble_off_the_tip_keeps_the_rays_toward_the_needle():
    # the tip 4 px above the bubble: the rays toward the needle end on the outline, and
    # the needle beyond it hides nothing (none of them is moved to the needle class)
    tip = CY - R - 4.0
    bg = segment.build_background(
        np.mean([_scene(False, False, 100 + k, tip) for k in range(8)], axis=0), n_frames=8
    )
    frame = _scene(True, False, 5, tip)
    m = segment.measure_frame(frame, bg, centre_xy_px=(CX, CY), radius_px=R, path="robust")
    assert m.ok, m.reason
    assert abs(m.r_eff_px / R - 1) < 0.005, m.r_eff_px
    assert m.needle_fraction == 0.0
