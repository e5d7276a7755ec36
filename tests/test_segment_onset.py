"""The bubble's first frames (steps 11, 12b): a first frame held for its edge width is
judged by the blur its own outline was placed with, and the robust path of an onset frame
starts from the hull of the dark regions when the largest is one arc of a cut ring.

The first test runs the frames of ``benchmarks/bench_vision_redteam5.py``'s generator (no
codec) for ``defocus_640x360_5020``: its second growth frame (b ~ 13 px, edge width 1.7
px against the plain limit 1.5) is held by step 12b; the movie's static width W0 (2.4 px,
from the larger, more defocused frames) put the bias bound at (W0 / 1.349 / b)^2 ~ 0.019
and refused it; its own blur gives ~0.009.
"""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from cavrheo import segment


def _redteam5_frames(family: str, seed: int, n: int):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import bench_vision_redteam5 as rt5

    sc = next(s for s in rt5.scenes(False) if s.family == family and s.seed == seed)
    out = []
    for code, truth in itertools.islice(rt5.Renderer(sc).frames(), n):
        grey = code[..., 0] if code.ndim == 3 else code
        out.append((np.round(grey * 255).astype(np.uint8), truth))  # full-range BT.709
    return out, rt5.PRE


def test_first_frame_held_for_its_width_is_measured_by_its_own_blur():
    """The defocused movie's second growth frame is measured (main: unsure, "edge width
    1.7 px > 1.5 (blurred)") within 1 % of the truth, as is every later frame; the
    first growth frame (b ~ 7 px, below the floor) stays unmeasured; onset exact."""
    frames, pre = _redteam5_frames("defocus", 5020, 22)
    res = segment.segment_movie(
        iter([f for f, _ in frames]), fps=240.0, um_per_px=1000.0, transfer="bt709:full"
    )
    tab = res.frames
    assert res.onset_frame == pre
    assert math.isnan(tab.r_eff_mm.iloc[pre])
    for i in range(pre + 1, len(frames)):
        row, truth = tab.iloc[i], frames[i][1]["r_eff_px"]
        assert row.quality == "ok", (i, row.quality)
        assert abs(row.r_eff_mm / truth - 1) < 0.01, (i, row.r_eff_mm, truth)


def _cover(d: np.ndarray) -> np.ndarray:
    return np.clip(0.5 - d, 0.0, 1.0)


def test_onset_ring_cut_into_arcs_is_measured_from_the_hull():
    """A back-lit bubble whose thick dark ring the needle (above) and a bright foot
    (below) cut into two arcs: the onset detector's largest dark region is one arc,
    whose centre lies on the ring (the robust path from there is unsure); the hull of
    both arcs is centred on the bubble, and from it the outline stands within 0.5 %."""
    h, w = 360, 640
    cx, cy, radius, inner = 330.4, 190.7, 28.0, 15.0
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    rho = np.hypot(x - cx, y - cy)
    gel = 200.0 * (1 + 0.05 * (x / w - 0.5))
    needle = _cover(np.abs(x - cx) - 8.0) * _cover(y - cy)

    def scene(bubble: bool) -> np.ndarray:
        t = np.ones((h, w))
        if bubble:
            ring = _cover(rho - radius) * (1 - _cover(rho - inner))
            foot = _cover(np.abs(x - cx) - 8.0) * _cover(cy - y)  # the ring at the gel's level
            t = t * (1 - 0.85 * ring * (1 - foot)) * (1 + 0.1 * _cover(rho - inner))
        t = t * (1 - needle) + 0.06 * needle
        return cv2.GaussianBlur(gel * t, (0, 0), 1.0)

    rng = np.random.default_rng(7)

    def shot(img: np.ndarray) -> np.ndarray:
        return np.clip(np.round(img + rng.normal(0, 1.5, img.shape)), 0, 255).astype(np.uint8)

    model = segment.build_background(
        np.mean([shot(scene(False)) for _ in range(10)], axis=0), n_frames=10
    )
    frame = shot(scene(True))
    blob = segment.detect_blob(frame, model)
    assert blob is not None and math.hypot(blob.cx_px - cx, blob.cy_px - cy) > 10.0
    opts = segment.SegmentOptions()
    arc = segment.measure_frame(frame, model, centre_xy_px=(blob.cx_px, blob.cy_px),
                                radius_px=blob.radius_px, options=opts, path="robust")  # fmt: skip
    assert not arc.ok
    assert blob.hull is not None
    hx, hy, hr = blob.hull
    assert math.hypot(hx - cx, hy - cy) < 4.0
    m = segment.measure_frame(frame, model, centre_xy_px=(hx, hy), radius_px=hr,
                              options=opts, path="robust")  # fmt: skip
    assert m.ok, m.reason
    assert abs(m.r_eff_px / radius - 1) < 0.005
