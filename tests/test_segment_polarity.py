"""The polarity probe (``bright_bubble: auto``, ``segment._PolarityProbe``): it decides
only on a departure from the pre-roll that grows like a bubble, and otherwise leaves the
movie undecided (transmitted light, the ``false`` default).

Small clips drawn here: a circular lens (dark rim, brighter centre) growing at the tip of
an opaque needle bar on a flat gel, 4 x 4 sub-pixel coverage, a Gaussian PSF, 8-bit
frames; the dark-field version is the same scene inverted and dimmed (255 - 0.9 v: a
bright bubble and a bright needle on a dark gel). "Noiseless" clips are rounded to whole
grey levels with no noise at all, as a low-bitrate codec leaves them.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pandas as pd
import pytest

from cavrheo import segment

H, W = 200, 260
LEVEL = 180.0
CX, CY = 140.3, 99.6
N_PRE = 14


def _scene(r, needle=True):
    """Transmission (H, W) of the gel, the needle from the left to the bubble's centre
    (``needle``) and a bubble of radius r px (None: none)."""
    off = (np.arange(4) + 0.5) / 4 - 0.5
    gx, gy = np.meshgrid(
        (np.arange(W)[:, None] + off).ravel(), (np.arange(H)[:, None] + off).ravel()
    )
    t = np.ones_like(gx)
    if r is not None:
        u = np.hypot(gx - CX, gy - CY) / r
        t = np.where(u < 1.0, np.where(u < 0.6, 0.85, 0.2), 1.0)
    if needle:
        t = np.where((gx < CX) & (np.abs(gy - CY) < 6.0), 0.05, t)
    return cv2.resize(t.astype(np.float32), (W, H), interpolation=cv2.INTER_AREA)


def _radii(n_grow=18, r0=9.0, r1=60.0):
    return [r1 - (r1 - r0) * math.exp(-k / 7.0) for k in range(n_grow)]


def _movie(*, bright=False, noise=1.5, seed=1, extra=None, bubble=True, needle=True):
    """uint8 frames: N_PRE still frames, then the growing bubble. ``extra(k, img)``
    returns the frame's light after a disturbance (k: the frame's index)."""
    rng = np.random.default_rng(seed)
    radii = [None] * N_PRE + (_radii() if bubble else [None] * 18)
    frames = []
    for k, r in enumerate(radii):
        img = cv2.GaussianBlur(LEVEL * _scene(r, needle), (0, 0), 1.0)
        if extra is not None:
            img = extra(k, img)
        if noise:
            img = img + rng.normal(0, noise, img.shape).astype(np.float32)
        if bright:
            img = 255.0 - 0.9 * img
        frames.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return frames


def _probe(frames, **overrides):
    """The probe alone on the frames, as ``_segment_frames`` offers them."""
    probe = segment._PolarityProbe(segment.SegmentOptions(bright_bubble="auto", **overrides))
    for k, frame in enumerate(frames):
        if probe.offer(k, frame) == "decided":
            break
    return probe.evidence()


def _same_as_set(frames, bright):
    auto = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0,
                                 options={"bright_bubble": "auto"})  # fmt: skip
    given = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0,
                                  options={"bright_bubble": bright})  # fmt: skip
    pd.testing.assert_frame_equal(auto.frames, given.frames)
    assert auto.onset_frame == given.onset_frame
    return auto


@pytest.mark.parametrize("noise", [1.5, 0.0])
@pytest.mark.parametrize("bright", [False, True])
def test_known_polarity_recovered(bright, noise):
    """Transmitted light and dark field, with sensor noise and noiseless (a low-bitrate
    codec's whole grey levels): decided from the growing bubble's first frames, and the
    frames are those of the option set by hand; the radius comes back."""
    frames = _movie(bright=bright, noise=noise)
    res = _same_as_set(frames, bright)
    assert res.polarity["inverted"] is bright
    ev = res.polarity["evidence"]
    assert ev["decided"] and ev["bright"] is bright, ev
    assert N_PRE <= ev["frames"][0] <= N_PRE + 3, ev
    assert math.hypot(ev["centre_px"][0] - CX, ev["centre_px"][1] - CY) < 12.0, ev
    # recorded: at the tip (the dark-field scene's needle is bright: no needle found)
    assert ev["at_needle_tip"] is (None if bright else True), ev
    assert res.onset_frame == N_PRE
    r_eff = res.frames.set_index("frame")["r_eff_mm"].to_numpy()[N_PRE + 3 : N_PRE + 18]
    assert np.isfinite(r_eff).mean() >= 0.9
    assert np.nanmedian(np.abs(r_eff / np.array(_radii()[3:]) - 1)) < 0.01


def _edge_brightening(k, img):
    """A brightening at the frame's left edge (to x = 26-38 px) from three frames before
    the bubble on, growing (redteam3's lowbit_600k: the rate control lifting the blocks
    of the first columns); 3-6 %, twice the seventh session's, so that it departs beyond
    the noiseless movie's quantisation floor."""
    if k < N_PRE - 3:
        return img
    j = min(k - N_PRE + 3, 3)
    out = img.copy()
    out[40:170, 0 : 26 + 4 * j] *= np.float32(1.03 + 0.01 * j)
    return out


@pytest.mark.parametrize("needle", [True, False])
def test_low_bitrate_edge_brightening_is_not_a_bubble(needle):
    """The seventh session's break: in a noiseless movie (0.6 Mb/s), a brightening at the
    frame's edge three frames before the bubble gave the old probe z 58-66 (its noise
    term at the floor); the movie was decided dark field (here: frames 11-13, centre
    x = 25 px) and then "no bubble detected". The brightening touches the frame's edge
    (and is no step), so the transmitted bubble decides: dark, the
    frames as with ``false``."""
    frames = _movie(noise=0.0, extra=_edge_brightening, needle=needle)
    ev = _probe(frames)
    assert ev["decided"] and not ev["bright"], ev
    assert ev["rejected"]["edge"] > 0, ev  # the brightening departed, and was turned down
    res = _same_as_set(frames, False)
    assert res.polarity["inverted"] is False
    assert res.onset_frame == N_PRE


def _flash(k, img):
    return np.minimum(img * np.float32(1.5), 255.0) if k in (16, 17, 24) else img


def _pumping(k, img):
    return img * np.float32(1.0 + 0.25 * math.sin(0.9 * k))


def _ramp(k, img):
    return img * np.float32(0.7 + 0.02 * k)


def _dome(k, img):
    """Exposure pumping through the vignette: the light at the needle's tip rises against
    the corners, more every frame (a bright, compact, growing region at the tip)."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    rho2 = ((xx - CX) ** 2 + (yy - CY) ** 2) / 120.0**2
    return img * (1.0 + max(k - 10, 0) * 0.012 * np.exp(-rho2)).astype(np.float32)


def _bump(k, img):
    """A spot of light at the tip whose amplitude grows 40 % a frame up to +38 % (a
    lamp's hot spot warming up, short of clipping): a bright, compact region at the tip
    that grows, by less than its peak."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    spot = np.exp(-((xx - CX - 6) ** 2 + (yy - CY) ** 2) / (2 * 14.0**2))
    return img * (1.0 + min(0.01 * 1.4 ** max(k - 8, 0), 0.38) * spot).astype(np.float32)


def _vignette_ramp(k, img):
    """A slow exposure ramp through a vignette into clipping: the clipped centre grows."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    vig = 1.0 / (1.0 + ((xx - W / 2) ** 2 + (yy - H / 2) ** 2) / 150.0**2) ** 2
    return np.minimum(img * vig * np.float32(1.0 + 0.03 * k), 255.0)


def _lens_spot(k, img):
    """A flare spot near the tip that brightens and fades (AE pumping on a clipped spot)."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    spot = np.exp(-((xx - CX - 20) ** 2 + (yy - CY + 15) ** 2) / (2 * 7.0**2))
    return img + np.float32(40.0 * (1 + math.sin(0.7 * k))) * spot


def _dust(k, img):
    """A bright, defocused dust speck drifting past the tip, 4 px a frame."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    x = CX - 40.0 + 4.0 * k
    return img + 60.0 * np.exp(-((xx - x) ** 2 + (yy - CY - 12) ** 2) / (2 * 5.0**2))


@pytest.mark.parametrize("needle", [True, False])
@pytest.mark.parametrize("noise", [1.5, 0.0])
@pytest.mark.parametrize("extra", [_flash, _pumping, _ramp, _vignette_ramp, _dome, _bump,
                                   _lens_spot, _dust, _edge_brightening])  # fmt: skip
def test_changes_that_do_not_grow_like_a_bubble_decide_nothing(extra, noise, needle):
    """No bubble, only a change: flash frames, exposure pumping, a slow ramp, a growing
    dome of light at the tip, a pulsing lens spot, drifting dust, an edge brightening;
    with and without a needle (then a bubble could be anywhere). None is decided bright;
    all but one stay undecided (the side record says why): transmitted light. The ramp
    into clipping is decided dark, correctly for its polarity: the clipped centre can
    no longer follow the gain, so it reads as a dark disc growing with the ramp."""
    ev = _probe(_movie(noise=noise, extra=extra, bubble=False, needle=needle))
    assert ev["noise"] is not None and ev["floor"] > 0
    if extra is _vignette_ramp:
        assert ev["decided"] and not ev["bright"], ev
        return
    assert not ev["decided"], ev
    assert "transmitted light assumed" in ev["reason"]


@pytest.mark.parametrize("extra", [_flash, _pumping, _dust])
def test_dark_field_found_through_the_changes(extra):
    """The same changes in a dark-field movie with a bubble: still decided bright."""
    ev = _probe(_movie(bright=True, extra=extra))
    assert ev["decided"] and ev["bright"], ev


def test_undecided_when_the_bubble_is_faint():
    """A dark-field bubble whose contrast is below the threshold's step test (noise x
    onset_noise_k, floor): undecided, so transmitted light (the old default) is kept
    and the reason is recorded."""
    frames = _movie(bright=True, noise=1.5)
    gel = np.median(frames[0]).astype(np.float32)
    faint = [np.clip(np.round(gel + 0.02 * (f.astype(np.float32) - gel)), 0, 255).astype(np.uint8)
             for f in frames]  # fmt: skip
    res = segment.segment_movie(faint, fps=240.0, um_per_px=1000.0,
                                options={"bright_bubble": "auto"})  # fmt: skip
    assert res.polarity["inverted"] is False
    ev = res.polarity["evidence"]
    assert not ev["decided"] and "transmitted light assumed" in ev["reason"], ev


def test_polarity_shape_options_validated():
    assert segment.SegmentOptions().polarity_min_fill == 0.4
    with pytest.raises(ValueError, match="polarity_max_aspect"):
        segment.SegmentOptions(polarity_max_aspect=-1.0)
