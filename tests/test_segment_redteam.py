"""Failures found on the independent scenes of benchmarks/bench_vision_redteam.py (issue 9).

The scenes are drawn here as transmission fields with exact pixel coverage (8 x 8
sub-samples on the edge bands), a pillbox defocus PSF and a known circle: R_eff of a circle
is its radius.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from cavrheo import segment

H, W = 200, 240
LEVEL = 190.0
SUB = 8


def _pillbox(radius: float) -> np.ndarray:
    n = int(math.ceil(radius)) + 1
    yy, xx = np.mgrid[-n : n + 1, -n : n + 1].astype(float)
    off = (np.arange(SUB) + 0.5) / SUB - 0.5
    ox, oy = np.meshgrid(off, off)
    k = (np.hypot(xx[..., None] + ox.ravel(), yy[..., None] + oy.ravel()) <= radius).mean(-1)
    return k / k.sum()


def _lens(cx: float, cy: float, r: float, transmission, psf_px: float = 1.5, h=H, w=W):
    """A circular bubble of radius r: ``transmission(depth_px)`` inside (depth from the
    outline inward), 1 outside, pixel-averaged, then the defocus PSF; grey levels."""
    yy, xx = np.mgrid[0:h, 0:w].astype(float)

    def field(x, y):
        depth = r - np.hypot(x - cx, y - cy)
        return np.where(depth > 0, transmission(np.maximum(depth, 0.0)), 1.0)

    t = field(xx, yy)
    band = np.abs(np.hypot(xx - cx, yy - cy) - r) < 1.5
    inner = np.abs(np.hypot(xx - cx, yy - cy) - (r - 3.0)) < 1.5
    band |= inner
    off = (np.arange(SUB) + 0.5) / SUB - 0.5
    ox, oy = np.meshgrid(off, off)
    t[band] = field(xx[band][:, None] + ox.ravel(), yy[band][:, None] + oy.ravel()).mean(1)
    img = cv2.filter2D(LEVEL * t, -1, _pillbox(psf_px), borderType=cv2.BORDER_REFLECT)
    return img.astype(np.float32)


def _thin_rim(depth):
    """A thin dark rim only (3 px), the interior as bright as the gel."""
    return np.where(depth < 3.0, 0.35, 0.95)


def _fading_rim(r):
    """A rim darkest at the outline that fades inward over 40 % of the radius."""
    return lambda depth: 0.3 + 0.62 * (1.0 - np.clip(1.0 - depth / (0.4 * r), 0.0, 1.0) ** 1.5)


def _measure(img, cx, cy, r):
    model = segment.build_background(np.full((H, W), LEVEL, np.float32), n_frames=10)
    return segment.measure_frame(img, model, centre_xy_px=(cx + 2.0, cy - 1.5), radius_px=r,
                                 path="robust")  # fmt: skip


@pytest.mark.parametrize("r", [30.0, 55.0, 80.0])
def test_thin_dark_rim_gives_the_radius(r):
    """A lens seen as a thin dark ring (interior as bright as the gel). The rim level read
    clip(0.15 r, 2, 4) px inside the edge fell on the ring's inner side, half as dark: the
    half level lay outside the outline and R_eff was 0.8-1.0 px (1.3-2.7 %) too large. The
    rim level at its darkest depth 1-4 px inside leaves 0.14 px (the ring's darkest
    samples, 1-2 px inside, are still a little brighter than the ring under the PSF)."""
    cx, cy = 121.3, 98.6
    m = _measure(_lens(cx, cy, r, _thin_rim), cx, cy, r)
    assert m.ok
    assert abs(m.r_eff_px - r) < 0.2


@pytest.mark.parametrize("r", [20.0, 35.0])
def test_rim_that_fades_inward_gives_the_radius_of_a_small_bubble(r):
    """A thick rim whose darkness fades inward from the outline: read 3-4 px inside, the rim
    level of a small bubble was much brighter than at the edge: R_eff +0.43 px at r = 20,
    +0.35 px at r = 35; now +0.25 and +0.16 px."""
    cx, cy = 117.8, 101.2
    m = _measure(_lens(cx, cy, r, _fading_rim(r)), cx, cy, r)
    assert m.ok
    assert abs(m.r_eff_px - r) < 0.3


def _laser_movie(rng):
    """A 256 x 64 strip without a needle: a dark-interior bubble grows past the frame height,
    shrinks, vanishes for 3 frames and rebounds to 0.8 of the frame height; then nothing.
    Returns frames and per-frame truth radius (0: no bubble) and phase."""
    h, w = 64, 256
    cx, cy = 127.4, 31.7
    radii = [0.0] * 10
    radii += [90.0 * math.sin(math.pi * (k + 0.5) / 16) for k in range(16)]  # first cycle
    radii += [0.0] * 3
    radii += [52.0 * math.sin(math.pi * (k + 0.5) / 12) for k in range(12)]  # rebound
    radii += [0.0] * 8
    phase = ["pre"] * 10 + ["growth"] * 16 + ["gap"] * 3 + ["rebound"] * 12 + ["post"] * 8
    frames = []
    for r in radii:
        img = (
            _lens(cx, cy, r, lambda d: 0.45 - 0.15 * (d < 2.0), psf_px=1.2, h=h, w=w)
            if r > 0
            else np.full((h, w), LEVEL, np.float32)
        )
        noisy = img + rng.normal(0, 1.5, img.shape)
        frames.append(np.clip(np.rint(noisy), 0, 255).astype(np.uint8))
    return frames, np.array(radii), np.array(phase), (h, w, cx, cy)


def _visible(r, h, w, cx, cy):
    th = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    x, y = cx + r * np.cos(th), cy + r * np.sin(th)
    return float(((x >= -0.5) & (x <= w - 0.5) & (y >= -0.5) & (y <= h - 0.5)).mean())


def test_rebound_after_the_collapse_is_measured():
    """A laser bubble rebounds after its first collapse. The code before reported nothing
    after the collapse: of the frames with >= 30 % of the outline in view, the rebound's
    were all lost (25 % of such frames measured on the redteam laser family). Now the
    rebound is measured (quality ``rebound``, after the growth window), the gap and the
    frames after it are not."""
    frames, radii, phase, (h, w, cx, cy) = _laser_movie(np.random.default_rng(4))
    res = segment.segment_movie(frames, fps=270000.0, um_per_px=2.76)
    got = res.frames.set_index("frame")
    px = 2.76e-3
    assert res.onset_frame == 10 and res.collapse_frame == 26
    rebound = np.flatnonzero(phase == "rebound")
    seen = [i for i in rebound if _visible(radii[i], h, w, cx, cy) >= 0.3]
    assert len(seen) >= 8
    measured = got.r_eff_mm.reindex(seen).notna()
    assert measured.mean() >= 0.8
    err = (got.r_eff_mm.reindex(seen)[measured] / px / radii[seen][measured.to_numpy()] - 1).abs()
    assert err.max() < 0.03
    assert set(got.quality.reindex(seen)[measured]) == {"rebound"}
    for quiet in ("gap", "post"):
        idx = np.flatnonzero(phase == quiet)
        assert got.detected.reindex(idx).eq(0).all() and got.r_eff_mm.reindex(idx).isna().all()
    # switched off, nothing is reported after the collapse (the former behaviour)
    off = segment.segment_movie(frames, fps=270000.0, um_per_px=2.76, measure_rebounds=False)
    after = off.frames[off.frames.frame >= off.collapse_frame]
    assert after.r_eff_mm.isna().all() and set(after.quality) == {"collapsed"}


def test_crack_remnants_after_the_collapse_are_no_rebound():
    """Crack lines and a crumpled dark patch left where a bubble collapsed are not an
    elliptic, reliable outline: no rebound is reported."""
    rng = np.random.default_rng(9)
    cx, cy, frames = 120.0, 100.0, []
    for _ in range(10):
        frames.append(np.full((H, W), LEVEL, np.uint8))
    for k in range(14):
        frames.append(_lens(cx, cy, 25.0 + 4.0 * k, _fading_rim(25.0 + 4.0 * k)).astype(np.uint8))
    for _ in range(12):
        canvas = np.full((H * 4, W * 4), 1.0, np.float32)
        for j in range(5):
            ang = 2 * np.pi * j / 5 + 0.3
            pts = [(cx + t * 60 * math.cos(ang + 0.2 * math.sin(t * 5)),
                    cy + t * 60 * math.sin(ang + 0.2 * math.sin(t * 5)))
                   for t in np.linspace(0, 1, 12)]  # fmt: skip
            cv2.polylines(canvas, [np.int32(np.array(pts) * 4)], False, 0.45, 7, cv2.LINE_AA)
        th = np.sort(rng.uniform(0, 2 * np.pi, 19))
        rr = 14 * rng.uniform(0.4, 1.0, th.size)
        poly = np.stack([cx + rr * np.cos(th), cy + rr * np.sin(th)], 1)
        cv2.fillPoly(canvas, [np.int32(poly * 4)], 0.4, cv2.LINE_AA)
        t = cv2.resize(canvas, (W, H), interpolation=cv2.INTER_AREA)
        frames.append(np.clip(LEVEL * t + rng.normal(0, 1.5, t.shape), 0, 255).astype(np.uint8))
    res = segment.segment_movie(frames, fps=240.0, um_per_px=20.0)
    assert res.collapse_frame == 24
    post = res.frames[res.frames.frame >= 24]
    assert post.detected.eq(0).all() and "rebound" not in set(post.quality)


def _particle_then_bubble(rng, n_pre=12, n_particle=5, n_bubble=12):
    """Background frames, then a dark gel particle (a Gaussian spot without a rim) drifting
    in from the border for a few frames, then the bubble elsewhere."""
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    frames = [np.full((H, W), LEVEL, np.float32) for _ in range(n_pre)]
    for k in range(n_particle):
        px, py = W - 6.0 - 1.5 * k, 20.0 + 0.5 * k
        spot = 1 - 0.4 * np.exp(-((xx - px) ** 2 + (yy - py) ** 2) / (2 * 4.5**2))
        frames.append((LEVEL * spot).astype(np.float32))
    cx, cy = 110.0, 120.0
    for k in range(n_bubble):
        r = 22.0 + 3.0 * k
        frames.append(_lens(cx, cy, r, _fading_rim(r)))
    out = [np.clip(np.rint(f + rng.normal(0, 1.5, f.shape)), 0, 255).astype(np.uint8)
           for f in frames]  # fmt: skip
    return out, n_pre + n_particle


def test_a_drifting_particle_is_no_onset():
    """A dark particle drifting through the field before the bubble is an unsure blob for a
    few frames. The code before took its frames for the bubble's first ones (onset 5 frames
    early on the redteam 1080p phone scene: growth time zero off by 21 ms); an onset run
    now stays in one place and holds a good frame."""
    frames, onset = _particle_then_bubble(np.random.default_rng(2))
    res = segment.segment_movie(frames, fps=240.0, um_per_px=20.0)
    assert res.onset_frame == onset
    assert res.frames[res.frames.frame < onset].r_eff_mm.isna().all()


def _crack_network_movie(seed: int, n_lines: int = 8, r_max: float = 85.0):
    """A bubble grows to r_max, then collapses into a network of branching dark crack lines
    spread over its footprint (reaching the frame border), which stay."""
    rng, lines_rng = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    cx, cy = 120.0, 100.0
    frames = [np.full((H, W), LEVEL, np.float32) for _ in range(10)]
    for k in range(14):
        r = 25.0 + (r_max - 25.0) * k / 13
        frames.append(_lens(cx, cy, r, _fading_rim(r)))
    lines = []
    for _ in range(n_lines):
        x, y = cx + lines_rng.normal(0, 0.3 * r_max), cy + lines_rng.normal(0, 0.3 * r_max)
        ang, pts = lines_rng.uniform(0, 2 * np.pi), [(x, y)]
        for _ in range(14):
            ang += lines_rng.normal(0, 0.35)
            step = lines_rng.uniform(0.03, 0.07) * r_max
            x, y = x + step * math.cos(ang), y + step * math.sin(ang)
            pts.append((x, y))
        lines.append(np.int32(np.array(pts) * 4))
    canvas = np.ones((H * 4, W * 4), np.float32)
    cv2.polylines(canvas, lines, False, 0.5, 6, cv2.LINE_AA)
    remnant = LEVEL * cv2.resize(canvas, (W, H), interpolation=cv2.INTER_AREA)
    frames += [remnant] * 12
    return [np.clip(np.rint(f + rng.normal(0, 1.5, f.shape)), 0, 255).astype(np.uint8)
            for f in frames]  # fmt: skip


@pytest.mark.parametrize("seed", [0, 3])
def test_collapse_into_a_crack_network_starts_at_its_first_frame(seed):
    """The ellipse of a crack network the frame border clips (an uncertain arc model, its
    area a fifth of the bubble's) was an outline of the bubble to the collapse rule: the
    collapse came a frame late and that frame was reported detected (seed 3). An ellipse
    below collapse_area_fraction of the bubble's area is a remnant's."""
    res = segment.segment_movie(_crack_network_movie(seed), fps=240.0, um_per_px=20.0)
    assert res.onset_frame == 10 and res.collapse_frame == 24
    post = res.frames[res.frames.frame >= 24]
    assert post.detected.eq(0).all() and post.r_eff_mm.isna().all()


def _rough_movie(rng, rms=0.01):
    """A rough bubble (modes 3-20, ``rms`` of the radius) growing past the frame's top and
    bottom; frames and the exact R_eff = 2A/P of each growth frame's outline (0 before)."""
    k = np.arange(3, 21).astype(float)
    amp = rng.normal(size=k.size) / k**0.75
    amp *= rms / math.sqrt(0.5 * float(np.sum(amp**2)))
    phase = rng.uniform(0, 2 * np.pi, k.size)
    cx, cy = 121.2, 99.4

    def radius(theta, r0):
        return r0 * (1.0 + np.cos(np.multiply.outer(theta, k) + phase) @ amp)

    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    off = (np.arange(SUB) + 0.5) / SUB - 0.5
    ox, oy = np.meshgrid(off, off)
    frames, truth = [np.full((H, W), LEVEL, np.float32) for _ in range(10)], [0.0] * 10
    for r0 in np.linspace(60.0, 126.0, 24):

        def field(x, y, r0=r0):
            rho, th = np.hypot(x - cx, y - cy), np.arctan2(y - cy, x - cx)
            rr = radius(th, r0)
            return np.where(rho < rr, 0.3 + 0.62 * np.clip((rr - rho) / (0.4 * rr), 0, 1), 1.0)

        t = field(xx, yy)
        band = np.abs(np.hypot(xx - cx, yy - cy) - r0) < 1.5 + 4 * rms * r0
        t[band] = field(xx[band][:, None] + ox.ravel(), yy[band][:, None] + oy.ravel()).mean(1)
        frames.append(cv2.filter2D(LEVEL * t, -1, _pillbox(1.5), borderType=cv2.BORDER_REFLECT))
        th = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
        x, y = radius(th, r0) * np.cos(th), radius(th, r0) * np.sin(th)
        area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        truth.append(2 * area / np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])).sum())
    out = [np.clip(np.rint(f + rng.normal(0, 1.5, f.shape)), 0, 255).astype(np.uint8)
           for f in frames]  # fmt: skip
    return out, np.array(truth)


def test_rough_bubble_past_the_frame_keeps_its_roughness():
    """A clipped frame's A and P come from an ellipse or circle fitted to the visible arcs,
    which has no roughness: R_eff = 2A/P came out 0.3-0.6 % high on a 0.8-1 % RMS rough
    bubble running past the frame (redteam past_frame family, median 0.37 %; here 0.4-1.4 %,
    0.5 % with >= 80 % of the outline in view). The
    perimeter excess of the outline over its ellipse, measured on the last unclipped
    frames, now scales the model's perimeter."""
    frames, truth = _rough_movie(np.random.default_rng(11))
    res = segment.segment_movie(frames, fps=240.0, um_per_px=20.0)
    got = res.frames.set_index("frame")
    clipped = got.index[(got.clipped == 1) & got.r_eff_mm.notna()]
    assert len(clipped) >= 8
    err = (got.r_eff_mm[clipped] / 0.02 / truth[clipped] - 1).abs()
    # (less visible, the roughness' low modes also bend the arc model: stated in its sd)
    mild = got.visible_fraction[clipped] >= 0.8
    assert mild.sum() >= 3 and err[mild].median() < 0.003  # was 0.5 %
    assert err.max() < 0.015
