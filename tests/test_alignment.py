"""Clock alignment and the initiation time: conventions, uncertainties, one sample's record."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from cavrheo.alignment import align_clocks, align_sample, initiation_time_s, parse_override_s

FRAME_DT_S = 1 / 240


def test_align_clocks_convention_and_uncertainty():
    a = align_clocks(12.5, 0.5, pressure_dt_s=0.01, frame_dt_s=FRAME_DT_S)
    assert a.offset_s == pytest.approx(12.0) and a.method == "collapse"
    assert a.to_movie_s(12.5) == pytest.approx(0.5)  # movie = pressure - offset
    assert a.offset_se_s == pytest.approx(math.sqrt((0.01**2 + FRAME_DT_S**2) / 12))
    o = align_clocks(12.5, 0.5, pressure_dt_s=0.01, frame_dt_s=FRAME_DT_S, override_s=11.9)
    assert (o.offset_s, o.offset_se_s, o.method) == (11.9, 0.0, "override")
    with pytest.raises(ValueError):
        align_clocks(math.nan, 0.5, pressure_dt_s=0.01, frame_dt_s=FRAME_DT_S)
    with pytest.raises(ValueError):
        align_clocks(1.0, 0.5, pressure_dt_s=0.0, frame_dt_s=FRAME_DT_S)


def test_initiation_time_fallbacks():
    init = initiation_time_s(2.0, t_onset_kink_s=7.5, t_onset_kink_se_s=0.03, t_start_se_s=0.04)
    assert init.ok and init.method == "pressure_kink"
    assert init.t_init_s == pytest.approx(5.5) and init.t_init_se_s == pytest.approx(0.05)
    weak = initiation_time_s(2.0, t_onset_kink_s=7.5, onset_resolved=False)
    assert not weak.ok and "not resolved" in weak.reason and weak.t_init_s == pytest.approx(5.5)
    none = initiation_time_s(2.0)
    assert not none.ok and none.method == "none"
    with pytest.raises(ValueError, match="alignment"):
        initiation_time_s(2.0, t_first_detected_movie_s=1.0)


def _frames(onset: int, last: int, n: int) -> pd.DataFrame:
    """A growing bubble seen from ``onset`` to ``last``, gone from ``last + 1``."""
    frame = np.arange(n)
    seen = (frame >= onset) & (frame <= last)
    r = np.where(seen, 1.0 + 0.01 * (frame - onset), np.nan)
    return pd.DataFrame({"frame": frame, "r_eff_mm": r, "detected": seen.astype(int)})


def test_align_sample_matches_the_collapse_and_times_the_initiation():
    """Onset at frame 24 (0.1 s), last growth frame 71: the movie collapse is 71.5 frames.

    The Arduino saw the collapse at 10.3 s and the start at 8.0 s, so the offset is
    10.3 - 71.5/240 s and the onset on the Arduino clock is 0.1 s + offset.
    """
    movie = {"status": "ok", "fps": 240.0, "onset_frame": 24, "collapse_frame": 72}
    pressure = {"log": "p.txt", "t_collapse_s": 10.3, "t_start_s": 8.0, "sample_rate_hz": 500}
    meta = align_sample(movie, pressure, _frames(24, 71, 90))
    offset = 10.3 - 71.5 / 240
    assert meta["status"] == "ok" and meta["method"] == "collapse"
    assert meta["offset_s"] == pytest.approx(offset, abs=1e-12)
    assert meta["t_collapse_movie_s"] == pytest.approx(71.5 / 240)
    assert meta["t_init_s"] == pytest.approx(0.1 + offset - 8.0, abs=1e-12)
    assert meta["t_init_method"] == "movie"


def test_align_sample_without_a_pressure_collapse_or_with_an_override():
    movie = {"status": "ok", "fps": 240.0, "onset_frame": 24, "collapse_frame": 72}
    meta = align_sample(movie, {"log": "p.txt"}, _frames(24, 71, 90))
    assert meta["status"] == "flagged" and "no pressure collapse" in meta["reason"]
    assert math.isnan(meta["offset_s"])
    # A pressure stage that flagged (no log, no events) already said so: no second reason.
    no_log = {"status": "flagged", "reason": "no pressure log"}
    assert align_sample(movie, no_log, _frames(24, 71, 90))["reason"] == ""
    forced = align_sample(movie, {"log": "p.txt"}, _frames(24, 71, 90), override_s=2.5)
    assert forced["offset_s"] == 2.5 and forced["method"] == "override"
    assert forced["status"] == "flagged" and "initiation time" in forced["reason"]


def test_parse_override():
    assert parse_override_s("") is None and parse_override_s(None) is None
    assert parse_override_s(float("nan")) is None
    assert parse_override_s("1.5") == 1.5


def test_collapse_offset_se_combines_both_sides():
    """se^2 = fit se^2 + jitter^2 / 2 + (k frame)^2; without a fitted se the sampling
    interval's uniform sd; a known collapse phase (k = 0) leaves the pressure side."""
    from cavrheo.alignment import collapse_offset_se_s

    kw = dict(pressure_dt_s=1e-3, frame_dt_s=FRAME_DT_S)
    se = collapse_offset_se_s(pressure_collapse_se_s=0.2e-3, stamp_jitter_s=0.6e-3, **kw)
    assert se == pytest.approx(math.sqrt(0.2e-3**2 + 0.6e-3**2 / 2 + FRAME_DT_S**2 / 12), rel=1e-6)
    known = collapse_offset_se_s(
        pressure_collapse_se_s=0.2e-3, stamp_jitter_s=0.6e-3, movie_se_frames=0.0, **kw
    )
    assert known == pytest.approx(math.sqrt(0.2e-3**2 + 0.6e-3**2 / 2))
    bare = collapse_offset_se_s(
        pressure_collapse_se_s=math.nan, stamp_jitter_s=0.6e-3, movie_se_frames=0.0, **kw
    )
    assert bare == pytest.approx(1e-3 / math.sqrt(12))


def _shrink_frames(shape, phase, *, n_max=8, noise=0.003, seed=0):
    """Frames after the last growth frame (t = 0.1 s) of a bubble whose radius follows
    ``shape(age_frames)`` x R from the instant ``phase`` frames after it."""
    from cavrheo.window import collapse_instant

    rng = np.random.default_rng(seed)
    t_last, r_peak = 0.1, 2.0
    times, radii = [], []
    for k in range(1, n_max + 1):
        r = r_peak * shape(k - phase)
        if r <= 0.1:
            break
        times.append(t_last + k * FRAME_DT_S)
        radii.append(r * (1 + rng.normal(0, noise)))
    est = collapse_instant(
        times, radii, t_last_s=t_last, frame_dt_s=FRAME_DT_S,
        peak_radius_mm=lambda t: np.full_like(np.asarray(t, dtype=float), r_peak),
        radius_rel_sd=noise, exposure_frames=0.5,
    )  # fmt: skip
    return est, t_last + phase * FRAME_DT_S


def test_collapse_instant_falls_back_to_the_frame_prior_without_information():
    """A bubble gone in the next frame, or caught shrinking in one frame only: the
    instant is the gap's midpoint with the uniform prior's sd."""
    prior = FRAME_DT_S / math.sqrt(12)
    for shape in (lambda a: 0.0, lambda a: max(1 - a / 1.0, 0.0)):
        est, _ = _shrink_frames(shape, 0.3)
        assert est.method == "frame_prior" and est.n_frames <= 1
        assert est.t_s == pytest.approx(est.t_mid_s) and est.se_s == pytest.approx(prior)


def test_collapse_instant_recovers_a_sub_frame_instant_from_a_resolved_shrink():
    """Three or more shrinking frames (a linear shrink over 4 frames, an exponential one
    of 2 frames): the instant within 3 se, the se well below the frame prior's."""
    prior = FRAME_DT_S / math.sqrt(12)
    for shape in (lambda a: max(1 - a / 4.0, 0.0), lambda a: math.exp(-a / 2.0)):
        for phase in (0.15, 0.5, 0.85):
            est, truth = _shrink_frames(shape, phase)
            assert est.method == "shrink" and est.n_frames >= 3
            assert abs(est.t_s - truth) < 3 * est.se_s
            assert est.se_s < 0.7 * prior
