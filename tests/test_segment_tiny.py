"""A bubble's first frames below ``min_semi_minor_px`` (segment step 12c) and the collapse
of an elongated bubble (step 13: a rim contrast at the noise is no outline of the bubble).

Step 12c scenes from ``cavrheo.synth.scene`` (its own lens profile and PSF); the collapse
on the frames of ``benchmarks/bench_vision_redteam4.py``'s generator (no codec), where it
was found.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

from cavrheo import segment

TIP = (320.0, 170.0)
N_PRE = 10


def _sharp_movie(states_by_frame, seed: int, psf_px: float = 0.5):
    """Frames of ``cavrheo.synth.scene`` (8 px needle ending at ``TIP``): ``N_PRE`` of gel,
    then one per entry (an EllipseState or None: gel only)."""
    from cavrheo.synth.scene import SceneStyle, render_frame

    style = SceneStyle(needle_width_px=8.0, psf_sigma_px=psf_px)
    rng = np.random.default_rng(seed)
    frames = [render_frame(360, 640, None, style=style, needle_tip_xy_px=TIP, rng=rng)
              for _ in range(N_PRE)]  # fmt: skip
    frames += [render_frame(360, 640, e, style=style, needle_tip_xy_px=TIP, rng=rng)
               for e in states_by_frame]  # fmt: skip
    return frames


def _growing(b_px):
    from cavrheo.synth.scene import EllipseState

    return [EllipseState(TIP[0] + 0.4, TIP[1] + 0.3, 1.2 * b, b, 30.0) for b in b_px]


def _r_eff_true(e) -> float:
    from cavrheo.synth.scene import ellipse_area_perimeter

    area, perim = ellipse_area_perimeter(e.a_px, e.b_px)
    return 2 * area / perim


def test_first_frame_below_the_floor_is_measured_once_confirmed():
    """A sharp movie (PSF 0.5 px: edge width ~0.85 px) whose first growth frame has
    b = 7 px, under min_semi_minor_px (9): the blur's bias (s / b)^2 ~ 0.8 % is within
    max_clipped_r_eff_sd_fraction, and the next frame (b = 20 px, grown 2.8x: a track
    started on the tiny outline would take it for a size jump) confirms it: measured
    within 1.2 % (main: unsure, "too small"); the onset and every later frame as before."""
    states = _growing([7.0, 20.0, 26.0, 31.0, 35.0, 38.0])
    res = segment.segment_movie(_sharp_movie(states, 3), fps=240.0, um_per_px=1000.0)
    assert res.onset_frame == N_PRE and res.collapse_frame is None
    rows = res.frames.set_index("frame")
    rel = rows.r_eff_mm.loc[N_PRE:].to_numpy() / np.array([_r_eff_true(e) for e in states]) - 1
    assert np.isfinite(rel).all(), rows.quality.loc[N_PRE:].tolist()
    assert abs(rel[0]) < 0.012, rel[0]
    assert np.all(np.abs(rel[1:]) < 0.01), rel


def test_first_frame_too_blurred_for_its_size_stays_unsure():
    """The same first frame at PSF 1.0 px (edge width ~1.4 px): the bias bound (s / b)^2
    ~ 2 % fails and the frame stays unsure (redteam4's first frames, (s / b)^2 1.9-4 %,
    read -7 to +11 % without the floor); the onset does not move. (A guard: main never
    measures it. Step 12d's image fit, switched off here, measures it: +1.3 % at a stated
    sd of 0.64 %, tests/test_segment_imagefit.py.)"""
    states = _growing([7.0, 20.0, 26.0, 31.0])
    res = segment.segment_movie(_sharp_movie(states, 4, psf_px=1.0), fps=240.0,
                                um_per_px=1000.0, fit_small_bubbles=False)  # fmt: skip
    rows = res.frames.set_index("frame")
    assert res.onset_frame == N_PRE
    assert rows.quality.loc[N_PRE] == "unsure" and np.isnan(rows.r_eff_mm.loc[N_PRE])
    assert np.isfinite(rows.r_eff_mm.loc[N_PRE + 1 :]).all()


def test_a_tiny_speck_before_the_bubble_is_not_its_first_frame():
    """A speck (b = 7 px, sharp: within the bias bound) for one frame, 150 px from the
    needle tip, then gel, then the bubble: the speck starts no track and is not measured
    (the next frame does not confirm it); the onset is the bubble's first frame. The same
    speck where the bubble will grow, two frames before it, is dropped too. (Guards: main
    never measures a frame under the floor.)"""
    from cavrheo.synth.scene import EllipseState

    bubble = _growing([12.0, 18.0, 24.0, 29.0, 33.0])
    for speck_xy in [(TIP[0] + 150.0, TIP[1] + 60.0), (TIP[0] + 0.4, TIP[1] + 0.3)]:
        speck = EllipseState(*speck_xy, 8.4, 7.0, 10.0)
        res = segment.segment_movie(_sharp_movie([speck, None, None, *bubble], 5), fps=240.0,
                                    um_per_px=1000.0)  # fmt: skip
        rows = res.frames.set_index("frame")
        assert res.onset_frame == N_PRE + 3, res.onset_frame
        assert np.isnan(rows.r_eff_mm.loc[N_PRE]), rows.loc[N_PRE].to_dict()
        assert np.isfinite(rows.r_eff_mm.loc[N_PRE + 3 :]).all()


def test_elongated_bubble_vanishing_collapses_on_the_frame_it_vanished():
    """redteam4's ar_cubic_640x360_4151 (its generator's frames, no codec): the bubble at
    AR 2.84 vanishes at frame 58; on the frames after, the robust search from the tracked
    centre fits an ellipse to the gel's noise (rim contrast 4.3 x that frame's noise, 2.3
    x the tracked rim's, 4 % of the bubble's rim; residual 22 px, clipped), which main
    kept as the bubble's outline: collapse at 60, 2 frames late, frame 58 detected.
    Its rim contrast is at the noise: the collapse is frame 58, every growth frame stays."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import bench_vision_redteam4 as rt4

    sc = next(s for s in rt4.scenes(2, False) if s.name == "ar_cubic_640x360_4151")
    frames, truth = zip(*itertools.islice(rt4.make_frames(sc), 64), strict=True)
    vanished = next(i for i, t in enumerate(truth) if t["phase"] == "post")
    assert vanished == 58
    res = segment.segment_movie(list(frames), fps=240.0, um_per_px=sc.px_um, transfer="linear")
    assert res.collapse_frame == vanished
    rows = res.frames.set_index("frame")
    assert rows.detected.loc[vanished:].eq(0).all()
    growth = [i for i, t in enumerate(truth) if t["phase"] == "growth"]
    # (the first two are unsure: b < 9 px, then "edge profile uncertain", as in the movie)
    assert np.isfinite(rows.r_eff_mm.loc[growth[2:]]).all()
