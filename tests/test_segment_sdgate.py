"""The gate on an unclipped frame's own R_eff sd (``max_unclipped_r_eff_sd_fraction``,
step 10): an interlaced onset frame, one field without the bubble yet, states an R_eff sd
of ~12 % and reads -68 %: it is unsure with empty measures, a detection all the same, and
the onset stays on it; a progressive frame of the same scene stands.

The frames are those of ``benchmarks/bench_vision_redteam4.py``'s generator (no codec) for
its ``interlaced_640x360_4190``, with 3 pre-roll frames instead of 14 (the movie where the
failure was found: redteam4's onset frame measured ``ok`` at -62 %).
"""

from __future__ import annotations

import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

from cavrheo import segment

N_PRE = 3


@pytest.fixture(scope="module")
def rt4():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import bench_vision_redteam4 as rt4

    return rt4


def _frames(rt4, interlaced: bool, n: int):
    """The first ``n`` frames (uint8) and truths of the scene, ``N_PRE`` pre-roll frames."""
    old = rt4.PRE
    rt4.PRE = N_PRE
    try:
        sc = next(s for s in rt4.scenes(1, False) if s.name == "interlaced_640x360_4190")
        sc = dataclasses.replace(sc, interlaced=interlaced)
        return list(itertools.islice(rt4.make_frames(sc), n))
    finally:
        rt4.PRE = old


@pytest.fixture(scope="module")
def interlaced(rt4):
    return _frames(rt4, True, N_PRE + 4)


def test_interlaced_onset_frame_is_gated_by_its_own_sd(interlaced, rt4):
    """Measured as the tracker measures an onset frame (robust path from the blob): the
    frame states R_eff sd > 1 % and is unsure, reason naming the sd and the bound; the
    same scene progressive, two frames later (b ~ 17 px), stands within 1 % of the truth
    and its sd within the bound."""
    opts = segment.SegmentOptions()
    frames = [f for f, _ in interlaced]
    model = segment.build_background(np.mean(frames[:N_PRE], axis=0), n_frames=N_PRE)
    blob = segment.detect_blob(frames[N_PRE], model)
    m = segment.measure_frame(frames[N_PRE], model, centre_xy_px=(blob.cx_px, blob.cy_px),
                              radius_px=blob.radius_px, options=opts, path="robust")  # fmt: skip
    assert not m.ok and m.quality == "unsure" and not m.clipped
    assert "R_eff sd" in m.reason and f"> {opts.max_unclipped_r_eff_sd_fraction:.2%}" in m.reason
    assert np.isnan(m.r_eff_px) and m.measures == "none"
    # Without the gate the same frame stands, 60 % off: the gate is what makes it unsure.
    loose = segment.SegmentOptions(max_unclipped_r_eff_sd_fraction=1.0)
    m_loose = segment.measure_frame(frames[N_PRE], model, centre_xy_px=(blob.cx_px, blob.cy_px),
                                    radius_px=blob.radius_px, options=loose, path="robust")  # fmt: skip
    truth = interlaced[N_PRE][1]["r_eff_px"]
    assert m_loose.ok and abs(m_loose.r_eff_px / truth - 1) > 0.3
    assert m_loose.r_eff_sd_px > 0.05 * m_loose.r_eff_px

    clean = _frames(rt4, False, N_PRE + 3)
    frame, tr = clean[N_PRE + 2]
    model = segment.build_background(np.mean([f for f, _ in clean[:N_PRE]], axis=0),
                                     n_frames=N_PRE)  # fmt: skip
    blob = segment.detect_blob(frame, model)
    m = segment.measure_frame(frame, model, centre_xy_px=(blob.cx_px, blob.cy_px),
                              radius_px=blob.radius_px, options=opts, path="robust")  # fmt: skip
    assert m.ok and m.quality == "ok", m.reason
    assert m.r_eff_sd_px <= opts.max_unclipped_r_eff_sd_fraction * m.r_eff_px
    assert abs(m.r_eff_px / tr["r_eff_px"] - 1) < 0.01


def test_gated_onset_frame_keeps_its_detection_and_the_onset(interlaced):
    """The movie (3 pre-roll frames as background): the onset is the first growth frame,
    which is detected, unsure, without R_eff; a later frame is measured."""
    frames = [f for f, _ in interlaced]
    opts = segment.SegmentOptions(n_background=N_PRE)
    res = segment.segment_movie(iter(frames), fps=240.0, um_per_px=1000.0, options=opts)
    rows = res.frames.set_index("frame")
    assert res.onset_frame == N_PRE
    first = rows.loc[N_PRE]
    assert first.detected == 1 and first.quality == "unsure" and first.measures == "none"
    assert np.isnan(first.r_eff_mm)
    later = rows.loc[N_PRE + 2 :]
    assert (later.quality == "ok").any()
