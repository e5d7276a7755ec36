"""Front light (step 14, ``segment.front_light_profile``): a front-lit bubble is a grey
interior in a bright specular rim on a darker gel. Seen as a dark bubble (``bright_bubble:
false``) its edge is found at the rim's inner edge and R_eff reads low by the rim's width;
the rim check sees the ring brighter than the gel outside the found edge, flags the sample
with the key to set (every frame kept), and under ``auto`` the movie is segmented again
inverted.

Small clips drawn here (as in test_segment_polarity.py): a circle growing at the tip of a
needle bar, 4 x 4 sub-pixel coverage, a Gaussian PSF, 8-bit frames with noise. Front-lit:
gel 90 grey levels, rim 2.4 x the gel over the outer 12 % of the radius, interior 0.85 x;
back-lit: the polarity test's lens (rim 0.2 x, centre 0.85 x) on a gel of 180.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from cavrheo import segment

H, W = 200, 260
CX, CY = 140.3, 99.6
N_PRE, N_GROW = 12, 16
RIM_W = 0.12


def _radii(r0=12.0, r1=60.0):
    return [r1 - (r1 - r0) * math.exp(-k / 6.0) for k in range(N_GROW)]


def _scene(r, front):
    off = (np.arange(4) + 0.5) / 4 - 0.5
    gx, gy = np.meshgrid(
        (np.arange(W)[:, None] + off).ravel(), (np.arange(H)[:, None] + off).ravel()
    )
    t = np.ones_like(gx)
    if r is not None:
        u = np.hypot(gx - CX, gy - CY) / r
        if front:
            t = np.where(u < 1.0, np.where(u < 1.0 - RIM_W, 0.85, 2.4), 1.0)
        else:
            t = np.where(u < 1.0, np.where(u < 0.6, 0.85, 0.2), 1.0)
    t = np.where((gx < CX) & (np.abs(gy - CY) < 6.0), 0.05, t)
    return cv2.resize(t.astype(np.float32), (W, H), interpolation=cv2.INTER_AREA)


def _movie(front=True, seed=3):
    rng = np.random.default_rng(seed)
    level = 90.0 if front else 180.0
    frames = []
    for r in [None] * N_PRE + _radii():
        img = cv2.GaussianBlur(level * _scene(r, front), (0, 0), 1.0)
        img = img + rng.normal(0, 1.2, img.shape).astype(np.float32)
        frames.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return frames


def _r_eff_err(res):
    """Per growth frame: measured R_eff / true radius - 1 (NaN where not measured)."""
    r = res.frames.set_index("frame")["r_eff_mm"].reindex(range(N_PRE, N_PRE + N_GROW))
    return r.to_numpy() / np.array(_radii()) - 1.0


def _segment(frames, mode, **kw):
    return segment.segment_movie(frames, fps=240.0, um_per_px=1000.0,
                                 options={"bright_bubble": mode, **kw})  # fmt: skip


@pytest.fixture(scope="module")
def front_movie():
    return _movie(front=True)


def test_front_lit_with_false_is_flagged_naming_the_key_and_keeps_its_frames(front_movie):
    res = _segment(front_movie, False)
    err = _r_eff_err(res)
    assert np.isfinite(err).mean() >= 0.8  # every frame measured as before ...
    assert np.nanmedian(err) < -0.05  # ... at the rim's inner edge (the fault)
    rim = res.polarity["rim_check"]
    assert rim["verdict"] == "front-lit" and rim["n_front"] > rim["n_checked"] / 2, rim
    assert rim["excess"] > rim["departure"] and rim["excess"] > rim["threshold"], rim
    assert res.ok and "bright_bubble: true" in res.reason, res.reason


def test_front_lit_with_auto_is_segmented_inverted(front_movie):
    res = _segment(front_movie, "auto")
    assert res.polarity["inverted"] is True, res.polarity
    assert res.polarity["rim_check"]["verdict"] == "as set", res.polarity
    assert res.ok and res.reason == "", res.reason
    err = _r_eff_err(res)
    assert np.isfinite(err).mean() >= 0.8
    assert abs(np.nanmedian(err)) < 0.01, np.round(err, 4)


def test_back_lit_passes_the_check_unchanged():
    frames = _movie(front=False)
    res = _segment(frames, False)
    rim = res.polarity["rim_check"]
    assert rim["verdict"] == "as set" and rim["n_front"] == 0, rim
    assert rim["departure"] > rim["excess"], rim
    assert res.ok and res.reason == ""
    assert abs(np.nanmedian(_r_eff_err(res))) < 0.01
    off = _segment(frames, False, front_rim_reach=0.0)  # the check off: the same frames
    assert off.polarity["rim_check"]["verdict"] == "off"
    assert off.frames.equals(res.frames)


def test_front_rim_reach_is_validated():
    with pytest.raises(ValueError, match="front_rim_reach"):
        segment.SegmentOptions(front_rim_reach=-0.1)
