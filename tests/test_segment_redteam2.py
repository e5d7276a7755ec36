"""Failures found on the independent scenes of benchmarks/bench_vision_redteam2.py (issue 9).

Small clips drawn here: a circular lens (dark rim, brighter centre) on a flat gel with an
opaque needle bar, pixel coverage from 4 x 4 sub-samples, a Gaussian PSF, linear light;
R_eff of a circle is its radius.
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


def _frame(cx, cy, r, shift_xy=(0.0, 0.0), rng=None):
    """Gel, needle from the left to (cx, cy), and a bubble of radius r (None: none),
    everything moved by ``shift_xy`` (the camera), 4 x 4 sub-pixel coverage, PSF 1 px."""
    dx, dy = shift_xy
    off = (np.arange(4) + 0.5) / 4 - 0.5
    ys = (np.arange(H)[:, None] + off).ravel() - dy
    xs = (np.arange(W)[:, None] + off).ravel() - dx
    gx, gy = np.meshgrid(xs, ys)
    t = np.ones_like(gx)
    if r is not None:
        u = np.hypot(gx - cx, gy - cy) / r
        t = np.where(u < 1.0, np.where(u < 0.6, 0.85, 0.2), 1.0)
    needle = (gx < cx) & (np.abs(gy - cy) < 6.0)
    t = np.where(needle, 0.05, t)
    img = cv2.resize(t.astype(np.float32), (W, H), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(LEVEL * img, (0, 0), 1.0)
    if rng is not None:
        img = img + rng.normal(0, 1.5, img.shape).astype(np.float32)
    return img.astype(np.float32)


def _radii(n_grow=24, r0=14.0, r1=70.0):
    return [r1 - (r1 - r0) * math.exp(-k / 7.0) for k in range(n_grow)]


def test_needle_mask_follows_a_shaking_camera():
    """Camera shake of 2-4 px across the needle (a tripod's sway; fifth-session main had
    no motion model): the background's needle mask, 2 px wider than the bar, no longer
    covered it, the rays along the bar's uncovered edge found it as a tip of the outline
    and R_eff came out 5-27 % small (shake_1080 p95 23 %). The mask now follows the bar
    (step 1b): every growth frame within 0.5 % of the radius."""
    rng = np.random.default_rng(4)
    cx, cy = 140.3, 99.6
    frames = [_frame(cx, cy, None, rng=rng) for _ in range(12)]
    radii = _radii()
    shifts = [(0.6 * math.sin(k), 3.5 * (-1) ** k * (0.6 + 0.4 * math.cos(0.7 * k)))
              for k in range(len(radii))]  # fmt: skip
    frames += [_frame(cx, cy, r, s, rng) for r, s in zip(radii, shifts, strict=True)]
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0)
    assert res.onset_frame == 12
    f = res.frames.set_index("frame")
    r_eff = f["r_eff_mm"].to_numpy()[12 : 12 + len(radii)]
    err = np.abs(r_eff / np.array(radii) - 1)
    # the first frames are small (b = 14-20 px): the blur limit, not this test's point
    assert np.nanmax(err[3:]) < 0.005, np.round(100 * err, 2)
    assert np.isfinite(r_eff[3:]).all()


def test_still_camera_keeps_the_mask_in_place():
    """Without shake the needle offset is measured as ~0 and the mask is not moved."""
    rng = np.random.default_rng(5)
    frames = [_frame(130.0, 100.0, None, rng=rng) for _ in range(10)]
    model = segment.build_background(np.mean(frames, axis=0), n_frames=10)
    prof = segment.needle_profiles(model, 6.0)
    assert prof is not None and abs(abs(prof.ny) - 1.0) < 1e-3  # a horizontal bar
    assert abs(segment.needle_offset(_frame(130.0, 100.0, 40.0, rng=rng), prof)) < 0.1
    moved = segment.needle_offset(_frame(130.0, 100.0, 40.0, (0.0, 2.5), rng), prof)
    assert abs(abs(moved) - 2.5) < 0.2


def test_needle_offset_searched_near_the_last_one_equals_the_full_search():
    """The follower searches first within a few px of the last frame's offset (a seventh
    of the CPU at 1080p) and falls back to every shift when a station's minimum lies on
    that window's edge: the same offset as the full search for small and large jumps,
    from a right or a wrong previous offset."""
    rng = np.random.default_rng(6)
    frames = [_frame(130.0, 100.0, None, rng=rng) for _ in range(10)]
    model = segment.build_background(np.mean(frames, axis=0), n_frames=10)
    prof = segment.needle_profiles(model, 12.0)
    assert prof is not None
    for dy in (0.0, 0.7, 2.4, -5.2, 9.6):
        frame = _frame(130.0, 100.0, 40.0, (0.0, dy), rng)
        full = segment.needle_offset(frame, prof)
        assert abs(abs(full) - abs(dy)) < 0.25, (dy, full)
        for near in (0.0, full, -full, 8.0):
            assert segment.needle_offset(frame, prof, near_px=near) == full, (dy, near)


@pytest.mark.parametrize("bright", [False, True])
def test_dark_field_bubble_with_bright_bubble_option(bright):
    """A dark-field movie: the gel dim, the bubble bright (its rim scatters light in).
    The segmenter only knows dark rims: "no bubble detected". With ``bright_bubble`` the
    frames are inverted first and the radius comes back."""
    rng = np.random.default_rng(6)
    cx, cy = 140.3, 99.6
    radii = _radii(16, 22.0, 60.0)
    frames = [255.0 - 0.9 * _frame(cx, cy, None, rng=rng) for _ in range(12)]
    frames += [255.0 - 0.9 * _frame(cx, cy, r, rng=rng) for r in radii]
    frames = [np.clip(f, 0, 255).astype(np.uint8) for f in frames]
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0,
                                options={"bright_bubble": bright})  # fmt: skip
    if not bright:
        assert res.onset_frame is None
        return
    assert res.onset_frame == 12
    r_eff = res.frames.set_index("frame")["r_eff_mm"].to_numpy()[12 : 12 + len(radii)]
    err = np.abs(r_eff / np.array(radii) - 1)
    assert np.isfinite(r_eff).mean() >= 0.9
    assert np.nanmedian(err) < 0.005


def _fibre_movie(rng, n_pre=12, n_grow=14):
    """A small bubble (PSF 1.6 px: its first frames are too blurred to measure) and an
    out-of-focus fibre across the field that drifts in two frames later."""
    cx, cy = 150.3, 100.6
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    frames, radii = [], []
    for k in range(n_pre + n_grow):
        j = k - n_pre
        r = None if j < 0 else 11.0 + 2.5 * j
        img = _frame(cx, cy, r)  # noise-free, PSF 1 px
        img = cv2.GaussianBlur(img, (0, 0), 1.25)  # total blur sd 1.6 px
        if j >= 2:  # the fibre drifts into the field two frames after the bubble
            x_f = 70.0 + 1.5 * (j - 2)
            img = img * (1.0 - 0.45 * np.exp(-0.5 * ((xx - x_f - 0.1 * yy) / 1.8) ** 2))
        frames.append((img + rng.normal(0, 1.5, img.shape)).astype(np.float32))
        if r is not None:
            radii.append(r)
    return frames, radii


def test_fibre_across_the_field_does_not_delay_the_onset():
    """While the bubble's first frames are unsure (too blurred for their size) there is no
    tracked outline, and the blob detector took the fibre, the largest dark region: the
    bubble's place was not measured, the run of detections broke and the onset came two
    frames late (fibre_640 of bench_vision_redteam2). The run's last detection is now
    measured too."""
    frames, radii = _fibre_movie(np.random.default_rng(8))
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0)
    assert res.onset_frame == 12
    r_eff = res.frames.set_index("frame")["r_eff_mm"].to_numpy()[12 : 12 + len(radii)]
    first = int(np.argmax(np.isfinite(r_eff)))
    assert first <= 5 and np.isfinite(r_eff[first:]).all()  # then every frame, the bubble's
    assert np.max(np.abs(r_eff[first:] / np.array(radii[first:]) - 1)) < 0.01


def _small_fast_movie(exposure, seed, n_pre=12, n_grow=22, n_sub=3):
    """A bubble born at r = 11 px growing 4.9 px a frame at first (slowing with tau 12
    frames), PSF sd 1.3 px (its static edge is 1.87 px wide: wider than max(0.1 b,
    1.5 px) on the first frames), linear light. ``exposure``: the fraction of the frame
    interval the shutter is open; the frame averages ``n_sub`` renders over it (the
    motion smear of the growth)."""
    rng = np.random.default_rng(seed)
    cx, cy, r0, r1, tau = 140.3, 99.6, 11.0, 70.0, 12.0

    def radius(t):
        return r1 - (r1 - r0) * math.exp(-t / tau)

    frames, radii = [], []
    for k in range(n_pre + n_grow):
        j = k - n_pre
        if j < 0:
            img = _frame(cx, cy, None)
        else:
            times = [j + exposure * ((s + 0.5) / n_sub - 0.5) for s in range(n_sub)]
            img = np.mean([_frame(cx, cy, radius(t)) for t in times], axis=0)
            radii.append(radius(j))
        img = cv2.GaussianBlur(img, (0, 0), math.sqrt(1.3**2 - 1.0))  # PSF sd 1.3 px
        frames.append((img + rng.normal(0, 1.5, img.shape)).astype(np.float32))
    return frames, np.array(radii)


def test_first_frames_of_a_small_blurred_bubble_are_measured():
    """redteam2's 240 fps scenes (PSF sd 1.1-1.3 px): the first 1-4 growth frames were
    unsure, their static edge (1.6-1.9 px) wider than the plain limit max(0.1 b, 1.5 px)
    or, growing faster than their edge width, taken for motion blur. Step 12b measures the
    movie's blur on its good frames (edge width against growth: static width 1.87 px,
    no widening, so no smear) and takes back the frames whose static-blur bias
    (s0 / b)^2 is within 1 %: the second frame (b = 15.7 px) is measured, within 1 %
    (main: empty); the first (b = 11 px, (s0 / b)^2 = 1.6 %) stays unsure."""
    frames, radii = _small_fast_movie(0.0, seed=10)
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0)
    assert res.onset_frame == 12
    f = res.frames.set_index("frame")
    r_eff = f["r_eff_mm"].to_numpy()[12 : 12 + len(radii)]
    assert np.isnan(r_eff[0]) and np.isfinite(r_eff[1:]).all(), f["quality"].to_numpy()[12:16]
    err = np.abs(r_eff / radii - 1)
    assert err[1] < 0.01 and np.nanmedian(err) < 0.003, np.round(100 * err, 2)


def test_motion_smeared_first_frames_stay_unsure():
    """The same bubble filmed with the shutter open the whole frame interval: the growth
    smears the first edges by 4-5 px, and such a frame measures +6 % (a first version of
    step 12b, with the edge width alone against the static one, took it back: the smear
    narrows a thin rim's contrast rather than widening its edge). The edge widths of the
    good frames fall as the growth slows, which gives the exposure (~1), and the first
    frames stay unsure; every measured frame is within 0.5 %."""
    frames, radii = _small_fast_movie(1.0, seed=9)
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0)
    f = res.frames.set_index("frame")
    r_eff = f["r_eff_mm"].to_numpy()[12 : 12 + len(radii)]
    assert not np.isfinite(r_eff[:2]).any()
    assert np.isfinite(r_eff[3:]).all()
    assert np.nanmax(np.abs(r_eff / radii - 1)) < 0.005


def test_dark_field_detected_with_bright_bubble_auto():
    """``bright_bubble: auto``: the polarity comes from the movie, the sign
    of the first lasting departure from the pre-roll background (main: a dark-field movie
    under the default config was "no bubble detected"). The dark-field movie is measured
    as with ``bright_bubble: true`` (frame for frame), the same bubble in transmitted
    light as with ``false``, and the side record says which and why."""
    rng = np.random.default_rng(6)
    cx, cy = 140.3, 99.6
    radii = _radii(16, 22.0, 60.0)
    light = [_frame(cx, cy, None, rng=rng) for _ in range(12)]
    light += [_frame(cx, cy, r, rng=rng) for r in radii]
    dark = [np.clip(255.0 - 0.9 * f, 0, 255).astype(np.uint8) for f in light]
    for frames, bright in ((dark, True), (light, False)):
        res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0,
                                    options={"bright_bubble": "auto"})  # fmt: skip
        assert res.onset_frame == 12
        assert res.polarity["bright_bubble"] == "auto" and res.polarity["inverted"] is bright
        evidence = res.polarity["evidence"]
        assert evidence["decided"] and evidence["frames"][0] == 12
        assert (evidence["z"] >= 6.0) if bright else (evidence["z"] <= -6.0)
        given = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0,
                                      options={"bright_bubble": bright})  # fmt: skip
        pd.testing.assert_frame_equal(res.frames, given.frames)
        r_eff = res.frames.set_index("frame")["r_eff_mm"].to_numpy()[12 : 12 + len(radii)]
        assert np.isfinite(r_eff).mean() >= 0.9
        assert np.nanmedian(np.abs(r_eff / np.array(radii) - 1)) < 0.005


def test_bright_bubble_is_true_false_or_auto():
    assert segment.SegmentOptions().bright_bubble is False
    assert segment.SegmentOptions.from_mapping({"bright_bubble": "auto"}).bright_bubble == "auto"
    assert segment.SegmentOptions.from_mapping({"bright_bubble": True}).bright_bubble is True
    assert segment.SegmentOptions.from_mapping({"bright_bubble": 0}).bright_bubble is False
    with pytest.raises(ValueError, match="bright_bubble"):
        segment.SegmentOptions.from_mapping({"bright_bubble": "yes"})


def test_needle_followed_after_still_frames_it_was_not_needed_in():
    """The follower runs only in frames whose mask is read (tenth session): before the
    onset, a frame without a blob skips it. The camera moves the bar by 3 px while no
    bubble is there; the first frame measured then searches every shift, and the grown
    bubble at the moved place comes back within 0.5 % (with the mask left unmoved the
    bar's uncovered edge joins the outline: 39 % off)."""
    rng = np.random.default_rng(8)
    cx, cy = 140.3, 99.6
    frames = [_frame(cx, cy, None, rng=rng) for _ in range(12)]
    frames += [_frame(cx, cy, None, (0.0, min(0.25 * k, 3.0)), rng) for k in range(1, 25)]
    radii = _radii(20)
    frames += [_frame(cx, cy, r, (0.0, 3.0), rng) for r in radii]
    res = segment.segment_movie(frames, fps=240.0, um_per_px=1000.0)
    assert res.onset_frame in (35, 36)  # 35: the moved bar's edge the frame before (main too)
    r_eff = res.frames.set_index("frame")["r_eff_mm"].to_numpy()[36:]
    err = np.abs(r_eff / np.array(radii) - 1)
    assert np.isfinite(r_eff[3:]).all()
    assert np.nanmax(err[3:]) < 0.005, np.round(100 * err, 2)
