"""Segmentation: truth from ``cavrheo.synth.scene`` / ``cavrheo.synth`` comes back in our columns.

Tolerances are looser than the benchmark targets (R_eff median 0.3 %, p95 1.5 %; AR median
0.01, p95 0.03) by the margin stated next to each, so that a seed change cannot flip them
while a real regression (a biased edge, a staircase perimeter) still does.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys

import cv2
import numpy as np
import pandas as pd
import pytest

from cavrheo import segment, synth, video
from cavrheo.synth import scene
from cavrheo.synth.scene import EllipseState, SceneStyle

H, W = 360, 640
TIP = (321.3, 170.6)
STYLE = SceneStyle(needle_width_px=19.4)


def _ellipse(r_eff_px: float, ar: float, angle_deg: float, cx=TIP[0], cy=TIP[1]) -> EllipseState:
    a, b = synth.semi_axes_from_r_eff(r_eff_px, ar)
    return EllipseState(cx, cy, float(a), float(b), angle_deg)


@pytest.fixture(scope="module")
def background() -> segment.BackgroundModel:
    rng = np.random.default_rng(0)
    frames = [scene.render_frame(H, W, None, style=STYLE, needle_tip_xy_px=TIP, rng=rng)
              for _ in range(8)]  # fmt: skip
    return segment.build_background(np.mean(frames, axis=0), n_frames=8)


def test_direct_ellipse_fit_recovers_exact_ellipse():
    """Points on an exact ellipse: the algebraic fit is exact up to round-off."""
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    for angle in (-80.0, -30.0, 0.0, 45.0, 89.0):
        th = math.radians(angle)
        u, v = 50.0 * np.cos(t), 30.0 * np.sin(t)
        pts = np.column_stack([100 + u * math.cos(th) - v * math.sin(th),
                               80 + u * math.sin(th) + v * math.cos(th)])  # fmt: skip
        fit = segment.fit_ellipse_direct(pts)
        assert fit.cx_px == pytest.approx(100, abs=1e-6) and fit.cy_px == pytest.approx(
            80, abs=1e-6
        )
        assert fit.a_px == pytest.approx(50, abs=1e-6) and fit.b_px == pytest.approx(30, abs=1e-6)
        assert fit.angle_deg == pytest.approx(angle, abs=1e-6)
        assert fit.residual_px < 1e-6
    assert segment.fit_ellipse_direct(pts[:5]) is None
    with pytest.raises(ValueError, match="shape"):
        segment.fit_ellipse_direct(pts[:, :1])


def test_needle_mask_covers_the_bar_and_not_the_gel(background):
    mask = background.needle_mask
    x0 = int(TIP[0])
    assert mask[5 : int(TIP[1]) - 3, x0].all()  # the bar, top edge down to the tip
    assert not mask[int(TIP[1]) + 8 :, :].any()  # nothing below the tip
    # Margin of 2 px either side of a 19.4 px bar (+1 px of PSF-blurred edge each side).
    assert 19 <= mask[50].sum() <= 27


@pytest.mark.parametrize("r_eff_px", [14.0, 30.0, 90.0])
@pytest.mark.parametrize("ar", [1.0, 1.35])
def test_measure_frame_recovers_reff_and_ar(background, r_eff_px, ar):
    """Noisy frames (sensor noise, no codec) over 12 angles: R_eff and AR from truth."""
    rng = np.random.default_rng(int(r_eff_px * 10 + ar * 100))
    errs, ar_errs = [], []
    for angle in np.linspace(-90, 90, 12, endpoint=False):
        e = _ellipse(r_eff_px, ar, float(angle))
        frame = scene.render_frame(H, W, e, style=STYLE, needle_tip_xy_px=TIP, time_s=0.3, rng=rng)
        blob = segment.detect_blob(frame, background)
        m = segment.measure_frame(
            frame, background, centre_xy_px=(blob.cx_px, blob.cy_px), radius_px=blob.radius_px
        )
        assert m.ok and m.quality == "ok" and not m.clipped
        area, perim = scene.ellipse_area_perimeter(e.a_px, e.b_px)
        errs.append(m.r_eff_px / (2 * area / perim) - 1)
        ar_errs.append(m.ellipse.a_px / m.ellipse.b_px - ar)
        if ar > 1.1:  # the angle is undefined for a circle
            d_angle = (m.ellipse.angle_deg - angle + 90) % 180 - 90
            assert abs(d_angle) < 1.0
    errs = np.abs(errs)
    # Targets: median 0.3 %, p95 1.5 %. The 14 px bubble has half its outline under the
    # needle: allow 2x there; elsewhere the median must meet the target itself.
    factor = 2.0 if r_eff_px < 20 else 1.0
    assert np.median(errs) < 0.003 * factor
    assert errs.max() < 0.015
    assert np.median(np.abs(ar_errs)) < 0.01 * factor and np.abs(ar_errs).max() < 0.03


def test_clipped_bubble_gets_its_ellipse_and_a_flag(background):
    """A bubble whose bottom leaves the frame: the ellipse comes from the visible arc."""
    e = _ellipse(150.0, 1.3, 80.0, cy=240.0)  # semi-major ~170 px down to row ~410 > 359
    frame = scene.render_frame(H, W, e, style=STYLE, needle_tip_xy_px=(TIP[0], 240.0),
                               rng=np.random.default_rng(3))  # fmt: skip
    bg_frame = scene.render_frame(H, W, None, style=STYLE, needle_tip_xy_px=(TIP[0], 240.0))
    model = segment.build_background(bg_frame)
    m = segment.measure_frame(frame, model, centre_xy_px=(TIP[0] + 3, 236.0), radius_px=140.0)
    assert m.ok and m.clipped and m.quality == "clipped"
    area, perim = scene.ellipse_area_perimeter(e.a_px, e.b_px)
    # Half the outline is outside the frame: 0.5 % (ellipse from a partial arc).
    assert m.r_eff_px == pytest.approx(2 * area / perim, rel=0.005)
    assert m.ellipse.a_px / m.ellipse.b_px == pytest.approx(1.3, abs=0.01)


def test_outline_that_is_not_an_ellipse_keeps_its_r_eff(background):
    """Two overlapping lenses (a lobed outline): R_eff = 2A/P of the union, no AR.

    (Before issue 9 such a frame was ``unsure`` with empty measures; R_eff is defined on
    the outline, and only the axes/AR/angle depend on the ellipse.)
    """
    e1, e2 = _ellipse(40.0, 1.0, 0.0), _ellipse(30.0, 1.0, 0.0, cx=TIP[0] + 45)
    flat = scene.render_frame(H, W, None, style=STYLE, needle_tip_xy_px=TIP, quantize=False)
    f1 = scene.render_frame(H, W, e1, style=STYLE, needle_tip_xy_px=TIP, quantize=False)
    f2 = scene.render_frame(H, W, e2, style=STYLE, quantize=False)
    two = f1 * f2 / scene.render_frame(H, W, None, style=STYLE, quantize=False)
    frame = np.clip(np.rint(two), 0, 255).astype(np.uint8)
    model = segment.build_background(flat)
    m = segment.measure_frame(frame, model, centre_xy_px=(TIP[0] + 15, TIP[1]), radius_px=45.0)
    assert m.ok and m.quality == "ok" and m.measures == "outline" and not m.ellipse_ok
    # Union of two discs r1 = 40, r2 = 30 px, 45 px apart (exact area and perimeter).
    r1, r2, d = 40.0, 30.0, 45.0
    a1 = math.acos((d * d + r1 * r1 - r2 * r2) / (2 * d * r1))
    a2 = math.acos((d * d + r2 * r2 - r1 * r1) / (2 * d * r2))
    lens = r1 * r1 * (a1 - math.sin(2 * a1) / 2) + r2 * r2 * (a2 - math.sin(2 * a2) / 2)
    area = math.pi * (r1 * r1 + r2 * r2) - lens
    perim = 2 * math.pi * (r1 + r2) - 2 * a1 * r1 - 2 * a2 * r2
    # The Fourier-smoothed outline rounds the two cusps: 0.3 % measured, 1 % allowed.
    assert m.r_eff_px == pytest.approx(2 * area / perim, rel=0.01)


def _run_sample(sample: str, frames) -> tuple[segment.MovieResult, pd.DataFrame, synth.SampleTruth]:
    gel, rate, batch = sample.split("_")
    truth = synth.sample_truth(sample, gel, int(batch[1:]), float(rate), seed=7)
    res = segment.segment_movie(
        frames(truth) if callable(frames) else frames, fps=truth.fps, um_per_px=truth.um_per_px
    )
    return res, synth.frame_truth_table(truth), truth


def _errors(res: segment.MovieResult, table: pd.DataFrame, truth) -> tuple[np.ndarray, np.ndarray]:
    growth = (table.frame >= truth.onset_frame) & (
        table.frame <= truth.onset_frame + truth.n_growth
    )
    got = res.frames[growth]
    ref = table[growth]
    # Every growth frame is seen; only the first one or two of the fastest growths are
    # motion blurred enough (edge width > 15 % of b) to be flagged instead of measured.
    assert got.detected.all() and got.r_eff_mm.isna().sum() <= 2
    rel = (got.r_eff_mm / ref.r_eff_mm - 1).abs().dropna().to_numpy()
    dar = (got.ar - ref.ar).abs().dropna().to_numpy()
    return rel, dar


@pytest.mark.parametrize("sample", ["E_8000_b1", "VE_2000_b2"])
def test_segment_movie_on_rendered_sample(sample):
    """A whole demo sample rendered (no codec): onset, collapse and per-frame measures."""
    res, table, truth = _run_sample(sample, synth.iter_sample_frames)
    assert res.ok and res.n_frames == truth.n_frames
    assert res.onset_frame == truth.onset_frame
    # The collapse shrinks the bubble over 1-2 frames; allow the frame either side.
    assert abs(res.collapse_frame - truth.collapse_frame) <= 1
    assert list(res.frames.columns[:12]) == list(segment.FRAME_COLUMNS)
    pre = res.frames[res.frames.frame < truth.onset_frame]
    assert (pre.detected == 0).all() and pre.r_eff_mm.isna().all()
    rel, dar = _errors(res, table, truth)
    assert np.median(rel) < 0.003 and np.percentile(rel, 95) < 0.015
    assert np.median(dar) < 0.01 and np.percentile(dar, 95) < 0.03
    assert 1 <= len(res.qc) <= 4


def test_segment_movie_on_encoded_demo_movie(tmp_path):
    """The demo movie as the workflow reads it (H.264 CRF 16, PyAV)."""
    row = {"sample": "E_1000_b2", "gel": "E", "batch": 2, "rate_ul_min": 1000,
           "movie": "movies/E_1000_b2.mp4", "pressure": "pressure/E_1000_b2.txt"}  # fmt: skip
    synth.write_sample(tmp_path, row, seed=7)
    frames = video.iter_frames(tmp_path / row["movie"])
    res, table, truth = _run_sample("E_1000_b2", frames)
    assert res.ok and res.onset_frame == truth.onset_frame
    rel, dar = _errors(res, table, truth)
    # Codec noise on top of sensor noise: same targets as for rendered frames.
    assert np.median(rel) < 0.003 and np.percentile(rel, 95) < 0.015
    assert np.median(dar) < 0.01 and np.percentile(dar, 95) < 0.03
    rgb = segment.draw_qc(res.qc[-1].image, res.qc[-1].row, needle_mask=res.qc[-1].needle_mask,
                          um_per_px=truth.um_per_px)  # fmt: skip
    assert rgb.shape == (*res.qc[-1].image.shape, 3) and rgb.dtype == np.uint8
    green = (rgb[..., 1] > 200) & (rgb[..., 0] < 60)
    assert green.sum() > 100  # the fitted ellipse is drawn


def test_movie_errors_end_the_movie_as_a_failed_result():
    def frames():
        yield np.full((40, 60), 100, np.uint8)
        raise video.MovieError("clip.mov", 1, "decode error: boom")

    res = segment.segment_movie(frames(), fps=240.0, um_per_px=36.0)
    assert not res.ok and "clip.mov" in res.reason and res.n_frames == 1
    assert len(res.frames) == 1


def test_movie_without_bubble_is_not_ok():
    rng = np.random.default_rng(5)
    frames = (scene.render_frame(H, W, None, style=STYLE, needle_tip_xy_px=TIP, rng=rng,
                                 time_s=i / 240) for i in range(30))  # fmt: skip
    res = segment.segment_movie(frames, fps=240.0, um_per_px=36.0)
    assert not res.ok and res.reason == "no bubble detected"
    assert res.onset_frame is None and (res.frames.detected == 0).all()


def test_bad_arguments():
    with pytest.raises(ValueError, match="fps"):
        segment.segment_movie([], fps=0.0, um_per_px=36.0)
    with pytest.raises(ValueError, match="um_per_px"):
        segment.segment_movie([], fps=240.0, um_per_px=-1.0)
    res = segment.segment_movie([], fps=240.0, um_per_px=36.0)
    assert not res.ok and res.reason == "no frames"


def test_fast_numpy_helpers_equal_numpy_bit_for_bit():
    """The segmenter's overhead-free spellings of np.median, np.gradient and the periodic
    np.diff give numpy's own values exactly (float32 and float64, odd and even sizes, ties,
    NaN, strided views), so replacing them moved no result."""
    rng = np.random.default_rng(7)
    for t in range(400):
        n = int(rng.integers(2, 600))
        a = (rng.normal(size=n) * 10.0 ** rng.uniform(-3, 3)).astype(
            [np.float32, np.float64][t % 2]
        )
        if t % 5 == 0:
            a = np.round(a, 1)  # ties
        if t % 9 == 0:
            a[rng.integers(0, n)] = np.nan
        view = a.reshape(-1, 1)[::2] if t % 3 == 0 else a
        want, got = float(np.median(view)), segment._np_median(view)
        assert (math.isnan(want) and math.isnan(got)) or want == got
        if not np.isnan(a).any():
            assert np.array_equal(segment._gradient(a), np.gradient(a))
    t, cos_t, sin_t = segment._angle_grid(96)
    assert np.array_equal(t, np.linspace(0.0, 2 * math.pi, 96, endpoint=False))
    assert np.array_equal(cos_t, np.cos(t)) and not t.flags.writeable


def test_fast_array_helpers_equal_their_plain_spelling_bit_for_bit():
    """The segmenter's faster spellings (sixth session) give the plain ones' values
    exactly: remaps of rays joined into long rows, the last True per row, the frame test
    by extremes, the needle's illumination resized over a few columns, and the rim levels
    of all distances at once (against the loop over distances)."""
    import cv2

    rng = np.random.default_rng(11)

    def remap(im, x, y):
        out = cv2.remap(im, x, y, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return out.astype(np.float32, copy=False)

    for h, w in ((1080, 1920), (360, 640), (37, 53)):
        images = (rng.integers(0, 256, (h, w), dtype=np.uint8),
                  (rng.random((h, w)) * 200 + 20).astype(np.float32))  # fmt: skip
        for shape in ((128, 30), (128, 505), (7, 3), (300, 9), (1, 1)):
            xs = (rng.random(shape) * (w + 20) - 10).astype(np.float32)
            ys = (rng.random(shape) * (h + 20) - 10).astype(np.float32)
            for im in images:
                assert np.array_equal(segment._bilinear(im, xs, ys), remap(im, xs, ys))
            want = (xs >= 0) & (xs <= w - 1) & (ys >= 0) & (ys <= h - 1)
            assert np.array_equal(segment._in_frame(xs, ys, w, h), want)
            inner = (np.clip(xs, 0, w - 1), np.clip(ys, 0, h - 1))
            assert segment._in_frame(*inner, w, h).all()
    for shape in ((128, 505), (200, 300), (128, 30), (1, 20000)):
        for p in (0.0, 0.001, 0.05, 1.0):
            up = rng.random(shape) < p
            want = shape[1] - 1 - np.argmax(up[:, ::-1], axis=1)
            assert np.array_equal(segment._last_true(up), want)
    for h, w in ((1080, 1920), (360, 640), (128, 512), (563, 1000), (20, 15)):
        step = segment.onset_step((h, w))
        small = (rng.random((-(-h // step), -(-w // step))) * 200).astype(np.float32)
        full = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
        for x0, x1 in ((0, w), (w // 3, w // 3 + 1), (w - 2, w), (w // 5, w // 2)):
            assert np.array_equal(segment._upsampled_columns(small, (h, w), x0, x1), full[:, x0:x1])

    def rim_levels_loop(ratio, idx, rows, clear, d_max_px, step):
        n = ratio.shape[1]
        sign = 1.0 if float(np.max(d_max_px)) > 0 else -1.0
        reach, best_i, best = np.abs(d_max_px), None, -math.inf
        for k in range(1, int(math.ceil(float(np.max(reach)) / step)) + 1):
            d = np.minimum(k * step, reach)
            i_k = np.clip(np.rint(idx + sign * d / step).astype(int), 0, n - 1)
            values = ratio[rows[clear], i_k[clear]]
            level = sign * float(np.partition(values, len(values) // 2)[len(values) // 2])
            if level > best:
                best_i, best = i_k, level
        return best_i, sign * best

    for _ in range(40):
        ratio = np.round(rng.random((128, 26)), 2).astype(np.float32)  # ties
        idx = rng.random(128) * 20 + 3
        rows, clear = np.arange(128), rng.random(128) > 0.2
        for d_max in (-segment._rim_depth_px(rng.random(128) * 40), np.full(128, 4.0)):
            for step in (1.0, 0.5):
                want = rim_levels_loop(ratio, idx, rows, clear, d_max, step)
                got = segment._rim_levels(ratio, idx, rows, clear, d_max, step)
                assert np.array_equal(got[0], want[0]) and got[1] == want[1]


def test_seventh_session_spellings_equal_the_plain_ones_bit_for_bit():
    """The seventh session's faster spellings give the plain ones' values exactly: the
    median by one selection on >= 2048 values, periodic interpolation on the ray grid,
    the needle profiles' sliding windows, the robust path's cached ray geometry (a second
    call on the same rays) and the robust ellipse fit's reused distances."""
    rng = np.random.default_rng(13)
    for t in range(60):
        n = int(rng.integers(2048, 20000))
        a = (rng.normal(size=n) * 50).astype([np.float32, np.float64][t % 2])
        if t % 3 == 0:
            a = np.round(a)  # ties
        if t % 7 == 0:
            a[rng.integers(0, n, int(rng.integers(1, n)))] = np.nan
        view = a[: n - n % 2].reshape(-1, 2)[:, 0] if t % 4 == 0 else a
        want, got = float(np.median(view)), segment._np_median(view)
        assert (math.isnan(want) and math.isnan(got)) or want == got
    for n in (8, 96, 127, 128):
        fp = rng.normal(size=n) * 5 + 40
        x = np.r_[rng.uniform(-7, 14, 200), 0.0, 2 * math.pi, -1e-20]
        want = np.interp(x, segment._angle_grid(n)[0], fp, period=2 * math.pi)
        assert np.array_equal(segment._interp_on_grid(x, fp), want)
    vals = rng.random((12, 255)).astype(np.float32)
    want = np.lib.stride_tricks.sliding_window_view(vals, 129, axis=1)
    assert np.array_equal(segment._windows(vals, 129), want)
    image = (rng.random((360, 640)) * 200 + 20).astype(np.float32)
    model = segment.build_background(image)
    frame = rng.integers(0, 256, (360, 640), dtype=np.uint8)
    t, ux, uy = segment._angle_grid(128)
    for cx, cy, n in ((300.0, 180.0, 200), (20.5, 30.25, 400), (300.0, 180.0, 200)):
        r_lo = np.zeros(128)
        got = segment._ray_ratio(frame, model, cx, cy, ux, uy, r_lo, n, 1.0)  # cached ray sets
        s = (r_lo[:, None] + np.arange(n)[None, :]).astype(np.float32)
        xs = np.float32(cx) + ux[:, None].astype(np.float32) * s
        ys = np.float32(cy) + uy[:, None].astype(np.float32) * s
        bg = np.maximum(segment._bilinear(model.image, xs, ys), 1.0)
        assert np.array_equal(got[0], segment._bilinear(frame, xs, ys) / bg)
        assert np.array_equal(got[1], (xs >= 0) & (xs <= 639) & (ys >= 0) & (ys <= 359))
    theta = rng.uniform(0, 2 * math.pi, 90)
    pts = np.column_stack([200 + 40 * np.cos(theta), 150 + 25 * np.sin(theta)])
    pts += rng.normal(0.0, 0.3, pts.shape)
    pts[::17] += 6.0  # outliers: a refit
    fit, inl = segment.fit_ellipse_robust(pts)
    first = segment.fit_ellipse_direct(pts)
    dist = segment.sampson_distance(first.conic, pts)
    assert np.array_equal(inl, dist <= max(3.0 * segment.MAD_TO_SD * segment._median(dist), 0.5))
    assert fit == segment.fit_ellipse_direct(pts[inl]) and not inl.all()


def test_eighth_session_spellings_equal_the_plain_ones_bit_for_bit():
    """The outline series' shared sort (each subset's spectrum equals the plain
    ``np.interp(..., period)`` one, with ties and angles at 2 pi), the crossing search's
    cached row offsets, and the blur correction built without dataclasses.replace."""
    rng = np.random.default_rng(8)
    for t in range(300):
        n = int(rng.integers(8, 260))
        grid = segment._angle_grid(int(rng.choice([64, 128, 256])))[0]
        phi = rng.uniform(-0.1, 2 * math.pi + 0.1, n) % (2 * math.pi)
        if t % 5 == 0:
            phi[3] = phi[7]  # a tie: the plain call
        if t % 7 == 0:
            phi[0] = np.nextafter(2 * math.pi, 0)
        rad = rng.uniform(50, 60, n)
        fit = segment.EllipseFit(0.0, 0.0, float(rng.uniform(50, 60)), 49.0,
                                 float(rng.uniform(-90, 90)), 0.1, n, (0.0,) * 6)  # fmt: skip
        series = segment._PolarSeries(phi, rad, fit, grid)
        for _ in range(3):
            f = rng.random(n) < 0.8
            want = np.fft.rfft(fit.polar_radius(grid) + np.interp(
                grid, phi[f], rad[f] - fit.polar_radius(phi[f]), period=2 * math.pi))  # fmt: skip
            assert np.array_equal(series.spectrum(f), want)
            assert np.array_equal(series.spectrum(f), want)  # the kept one
    for m, n in ((128, 29), (128, 504), (7, 2)):
        profile = rng.random((m, n + 1)).astype(np.float32)
        below = profile < 0.5
        up = below[:, :-1] > below[:, 1:]
        last = n - 1 - np.argmax(up[:, ::-1], axis=1)
        rows = np.arange(m)
        p0, p1 = profile[rows, last], profile[rows, last + 1]
        frac = np.clip((0.5 - p0) / np.where(p1 != p0, p1 - p0, 1.0), 0.0, 1.0)
        idx, found = segment._outer_crossing(profile, 0.5, confirm=False)
        assert np.array_equal(found, up[rows, last]) and np.array_equal(idx, last + frac)
    import cv2

    for _ in range(8):  # step 8b's blur on the blocks the rays read
        h, w = int(rng.integers(100, 500)), int(rng.integers(100, 500))
        mask = np.zeros((h, w), np.float32)
        ang = np.linspace(0, 2 * math.pi, 90, endpoint=False)
        rr = 0.4 * min(h, w) * (1 + 0.1 * np.sin(5 * ang))
        pts = np.column_stack([w / 2 + rr * np.cos(ang), h / 2 + rr * np.sin(ang)])
        cv2.fillPoly(mask, [np.rint(pts * 16).astype(np.int32)], 1.0, cv2.LINE_AA, 4)
        need = rng.random((-(-h // 32), -(-w // 32))) < 0.3
        sigma = float(rng.uniform(1.0, 8.0))
        got, want = segment._blur_where(mask, sigma, need), cv2.GaussianBlur(mask, (0, 0), sigma)
        blocks = np.kron(need, np.ones((32, 32), dtype=bool))[:h, :w]
        assert np.array_equal(got[blocks], want[blocks])
    pts = np.column_stack([200 + 40 * np.cos(phi), 150 + 25 * np.sin(phi)])
    fit = segment.fit_ellipse_direct(pts)
    got = segment.correct_edge_blur(fit, pts, sigma_px=1.2, level_bias=0.01)
    assert type(got) is segment.EllipseFit and got != fit
    assert got == dataclasses.replace(fit, a_px=got.a_px, b_px=got.b_px,
                                      angle_deg=got.angle_deg, conic=got.conic)  # fmt: skip


def test_segment_movie_runs_a_generator_ahead_in_a_thread_with_the_same_results():
    """A generator of frames is run in a decoding thread (segment_movie's ``prefetch``),
    with the same results as in the caller's thread; a reader error still ends the movie
    with the rows read, and a movie stopped early closes the generator (its thread)."""
    import threading

    rng = np.random.default_rng(3)
    stack = [scene.render_frame(H, W, _ellipse(30 + 2 * max(0, i - 14), 1.2, 10.0) if i >= 14
                                else None, style=STYLE, needle_tip_xy_px=TIP, rng=rng)
             for i in range(24)]  # fmt: skip
    threads, closed = set(), []

    def frames(n=24, fail=False, odd_size_at=None):
        try:
            for i in range(n):
                threads.add(threading.current_thread().name)
                yield stack[i][:, :-1] if i == odd_size_at else stack[i]
            if fail:
                raise video.MovieError("clip.mov", n, "decode error: boom")
        finally:
            closed.append(True)

    ahead = segment.segment_movie(frames(), fps=240.0, um_per_px=36.0)
    assert threads == {"cavrheo-decode"}
    threads.clear()
    here = segment.segment_movie(frames(), fps=240.0, um_per_px=36.0, prefetch=0)
    assert threads == {threading.current_thread().name}
    assert ahead.ok and ahead.onset_frame == here.onset_frame == 14
    pd.testing.assert_frame_equal(ahead.frames, here.frames)
    failed = segment.segment_movie(frames(20, fail=True), fps=240.0, um_per_px=36.0)
    assert not failed.ok and "clip.mov" in failed.reason and len(failed.frames) == 20
    closed.clear()
    stopped = segment.segment_movie(frames(odd_size_at=5), fps=240.0, um_per_px=36.0)
    assert not stopped.ok and "size" in stopped.reason and closed == [True]
    # Measured in a lower-priority thread (Linux nice), decoded in the caller's priority:
    # the same results.
    nices = []

    def niced():
        for frame in frames():
            nices.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))
            yield frame

    low = segment.segment_movie(niced(), fps=240.0, um_per_px=36.0, prefetch=0,
                                segmenter_nice=3)  # fmt: skip
    pd.testing.assert_frame_equal(low.frames, here.frames)
    if sys.platform.startswith("linux"):
        assert set(nices) == {min(os.getpriority(os.PRIO_PROCESS, 0) + 3, 19)}


def test_segment_movie_runs_opencv_single_threaded_and_restores_it():
    """OpenCV's pool is off while a movie is segmented (no call is big enough for it, and
    it busy-waits on the decoder's core) and comes back as it was, also after an error."""
    import cv2

    seen = []

    def frames(n, fail=False):
        for _ in range(n):
            seen.append(cv2.getNumThreads())
            yield np.full((64, 96), 200, np.uint8)
        if fail:
            raise RuntimeError("reader failed")

    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        res = segment.segment_movie(frames(12), fps=240.0, um_per_px=10.0)
        assert not res.ok and res.n_frames == 12  # a still movie: no bubble
        assert seen and set(seen) == {1} and cv2.getNumThreads() == 2
        with pytest.raises(RuntimeError):
            segment.segment_movie(frames(3, fail=True), fps=240.0, um_per_px=10.0)
        assert cv2.getNumThreads() == 2
    finally:
        cv2.setNumThreads(before)


def _needle_offset_plain(frame, prof, near_px=None):
    """needle_offset of the ninth session (numpy throughout; no bubble to avoid)."""
    vals = segment._bilinear(frame, prof.x_px, prof.y_px)
    vals = vals * (float(np.median(prof.ref)) / max(float(np.median(vals)), 1.0))
    j_max = int(prof.reach_px / prof.step_px) - 1
    core = prof.ref[:, j_max : prof.ref.shape[1] - j_max]
    win = np.lib.stride_tricks.sliding_window_view(vals, core.shape[1], axis=1)
    n_shifts = win.shape[1]
    lo, hi = 0, n_shifts
    if near_px is not None:
        c = int(round(near_px / prof.step_px)) + j_max
        w = int(math.ceil(segment._NEEDLE_NEAR_PX / prof.step_px))
        lo, hi = max(0, c - w), min(n_shifts, c + w + 1)

    def msd(lo, hi):
        d = win[:, lo:hi] - core[:, None, :]
        return np.einsum("ksm,ksm->ks", d, d) / core.shape[1]

    ssd = msd(lo, hi)
    local = np.argmin(ssd, axis=1)
    if (((local == 0) & (lo > 0)) | ((local == hi - lo - 1) & (hi < n_shifts))).any():
        lo, ssd = 0, msd(0, n_shifts)
        local = np.argmin(ssd, axis=1)
    best, rows = local + lo, np.arange(len(local))
    b = np.clip(local, 1, ssd.shape[1] - 2)
    s0, s1, s2 = ssd[rows, b - 1], ssd[rows, b], ssd[rows, b + 1]
    den = s0 - 2 * s1 + s2
    inner = (best > 0) & (best < n_shifts - 1)
    frac = np.where(inner & (den > 0), 0.5 * (s0 - s2) / np.where(den > 0, den, 1.0), 0.0)
    shift = (best - j_max + frac) * prof.step_px
    at_min = ssd[rows, local]
    return float(np.median(shift[at_min <= np.median(at_min)]))


def test_tenth_session_spellings_equal_the_plain_ones(background):
    """The tenth session's spellings: the pre-roll frames summed once over row blocks
    give the running cv2.accumulate sum bit for bit (uint8 and float32 frames, blocks
    that do not divide the height, a sum taken midway); needle_offset's Python minima,
    parabolas and medians give the numpy spelling's offset within float noise (the
    bar moved by 0-9 px, searched near a right or a wrong last offset); the onset test's
    early return leaves a flat frame without a blob and still finds a dark disc."""
    rng = np.random.default_rng(21)
    old = segment._SUM_BLOCK_BYTES
    try:
        for dtype, shape, block in ((np.uint8, (97, 64), 4 * 64 * 7), (np.float32, (60, 33), 1)):
            segment._SUM_BLOCK_BYTES = block
            frames = [(rng.random(shape) * 250).astype(dtype) for _ in range(5)]
            tracker = segment._MovieTracker(segment.SegmentOptions(), fps=240.0, mm_per_px=0.01)
            for f in frames[:3]:
                tracker._accumulate(f)
            want = frames[0].astype(np.float32)
            for f in frames[1:3]:
                cv2.accumulate(f, want)
            tracker._acc = tracker._pre_roll_sum()
            assert np.array_equal(tracker._acc, want)
            for f in frames[3:]:
                tracker._accumulate(f)
                cv2.accumulate(f, want)
            assert np.array_equal(tracker._pre_roll_sum(), want)
    finally:
        segment._SUM_BLOCK_BYTES = old
    prof = segment.needle_profiles(background, 12.0)
    assert prof is not None
    for dy in (0.0, 0.7, 2.4, -5.2, 9.1):
        tip = (TIP[0], TIP[1] + dy)
        frame = scene.render_frame(H, W, None, style=STYLE, needle_tip_xy_px=tip, rng=rng)
        for near in (None, 0.0, dy, 8.0):
            want = _needle_offset_plain(frame, prof, near)
            got = segment.needle_offset(frame, prof, near_px=near)
            assert abs(got - want) < 1e-4, (dy, near, got, want)
    flat = (150.0 + rng.normal(0, 1.5, (H, W))).astype(np.float32)
    step = segment.onset_step(flat.shape)
    ref = segment._onset_reference(np.full(flat[::step, ::step].shape, 150.0, np.float32))
    assert segment._blob(flat, ref, 0.02) is None
    yy, xx = np.mgrid[0:H, 0:W]
    disc = np.where(np.hypot(xx - 300, yy - 180) < 40, 0.9 * flat, flat).astype(np.float32)
    blob = segment._blob(disc, ref, 0.02)
    assert blob is not None and abs(blob.cx_px - 300) < 8 and abs(blob.radius_px - 40) < 10


def test_eleventh_session_spellings_equal_the_plain_ones():
    """The eleventh session's spellings: edge_width_noise's two crossing searches in one
    stacked pass give each single search's indices and flags bit for bit (ties at the
    level, negative contrast, a numpy-scalar level); find_edge's rim and background
    levels from one gather give _rim_levels' of each side; bridged_share's bound from
    the gaps' angles is never below the share, and with ``exceeding`` the share is
    skipped only where it cannot exceed that (the caller's test unchanged)."""
    rng = np.random.default_rng(111)
    for t in range(150):
        m, n = int(rng.integers(8, 160)), int(rng.integers(3, 14))
        rim, c = float(rng.uniform(0.2, 0.6)), float(rng.uniform(0.1, 0.6))
        x = np.linspace(-3.0, 3.0, n) + rng.normal(0, 1, (m, 1))
        prof = rim + c * segment.ndtr(x / rng.uniform(0.3, 2.0)) + rng.normal(0, 0.02, (m, n))
        prof = prof.astype(np.float32)
        if t % 7 == 0:
            prof[int(rng.integers(0, m)), :] = np.float32(rim + 0.25 * c)  # ties at a level
        if t % 11 == 0:
            c = -c
        levels = (rim + 0.25 * c, rim + 0.75 * c)
        if t % 13 == 0:
            levels = (np.float64(levels[0]), levels[1])  # a numpy scalar: not cast down
        got = segment._outer_crossings(prof, levels, rim, c)
        for (g_idx, g_found), level in zip(got, levels, strict=True):
            w_idx, w_found = segment._outer_crossing(prof, level, confirm=False, rim=rim,
                                                     contrast=c)  # fmt: skip
            assert g_idx.dtype == w_idx.dtype and np.array_equal(g_idx, w_idx, equal_nan=True)
            assert np.array_equal(g_found, w_found)
    for t in range(40):
        ratio = np.round(rng.random((128, 26)), 2).astype(np.float32)  # ties
        if t % 5 == 0:
            ratio[rng.integers(0, 128, 10), rng.integers(0, 26, 10)] = np.nan
        idx = rng.random(128) * 20 + 3
        rows, clear = np.arange(128), rng.random(128) > 0.2
        sides = (-segment._rim_depth_px(rng.random(128) * 40), np.full(128, 4.0))
        for step in (1.0, 0.5):
            both = segment._rim_levels_sides(ratio, idx, rows, clear, sides, step)
            for got, d_max in zip(both, sides, strict=True):
                want = segment._rim_levels(ratio, idx, rows, clear, d_max, step)
                assert np.array_equal(got[0], want[0]) and got[1] == want[1]
    skipped = 0
    for _ in range(400):
        a = float(rng.uniform(5.0, 400.0))
        b = a / float(rng.uniform(1.0, 12.0) if rng.random() < 0.5 else rng.uniform(1.0, 1.2))
        fit = segment.EllipseFit(500.0, 400.0, a, b, float(rng.uniform(-90, 90)), 0.1, 10,
                                 (0.0,) * 6)  # fmt: skip
        th = np.sort(rng.uniform(-math.pi, math.pi, int(rng.integers(24, 200))))
        for _ in range(int(rng.integers(1, 4))):  # arcs without points (needle, occluders)
            centre, width = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 2.5)
            th = th[np.abs(np.angle(np.exp(1j * (th - centre)))) > width / 2]
        if len(th) < 3:
            continue
        r = fit.polar_radius(th)
        pts = np.column_stack([fit.cx_px + r * np.cos(th), fit.cy_px + r * np.sin(th)])
        share = segment.bridged_share(fit, pts)
        phi = np.sort(np.arctan2(pts[:, 1] - fit.cy_px, pts[:, 0] - fit.cx_px))
        step = np.diff(phi, append=phi[0] + 2 * math.pi)
        wide = step > 3.0 * segment._median(step)
        if wide.any():
            assert share <= segment._share_bound(fit, step[wide])
        limit = float(rng.uniform(0.0, 0.6))
        got = segment.bridged_share(fit, pts, exceeding=limit)
        assert (got > limit) == (share > limit) and (got == share or got == 0.0)
        skipped += got != share
    assert skipped >= 5  # the bound does skip (a bound of 1 everywhere would not)


def test_collapse_frame_skips_the_blob_start_that_repeats_the_tracked_one(monkeypatch):
    """Step 11 at the collapse: when the robust measure from the tracked centre is an
    outline (fallen) whose ellipse holds the blob's centre and the blob's start reaches no
    farther, the blob's robust call is skipped; the movie's results are those with the
    call made (rendered demo sample: onset, collapse, every column of the frames table)."""
    gel, rate, batch = "E_8000_b1".split("_")
    truth = synth.sample_truth("E_8000_b1", gel, int(batch[1:]), float(rate), seed=7)
    frames = list(synth.iter_sample_frames(truth))
    skips = []
    repeats = segment._repeats_start
    monkeypatch.setattr(segment, "_repeats_start",
                        lambda *a: skips.append(repeats(*a)) or skips[-1])  # fmt: skip
    kw = dict(fps=truth.fps, um_per_px=truth.um_per_px)
    res = segment.segment_movie(iter(frames), **kw)
    assert sum(skips) >= 1
    monkeypatch.setattr(segment, "_repeats_start", lambda *a: False)
    full = segment.segment_movie(iter(frames), **kw)
    assert (res.onset_frame, res.collapse_frame) == (full.onset_frame, full.collapse_frame)
    assert abs(res.collapse_frame - truth.collapse_frame) <= 1
    pd.testing.assert_frame_equal(res.frames, full.frames)
    fit = segment.EllipseFit(100.0, 80.0, 30.0, 20.0, 30.0, 0.1, 50,
                             segment._ellipse_conic(100.0, 80.0, 30.0, 20.0, math.radians(30.0)))  # fmt: skip
    m = dataclasses.replace(segment._no_measure("", "ok", 128, "robust"), ok=True, ellipse=fit)
    assert repeats(m, (110.0, 85.0), 50.0, 50.0)
    assert not repeats(m, (135.0, 80.0), 50.0, 50.0)  # outside the ellipse
    assert not repeats(m, (110.0, 85.0), 60.0, 50.0)  # reaches farther
    assert not repeats(dataclasses.replace(m, ok=False), (110.0, 85.0), 50.0, 50.0)
