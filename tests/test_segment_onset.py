"""The bubble's onset frame (step 11): with no tracked outline yet, a frame whose rays from
the blob's centre find the edge on too few of them is measured from the hull of the dark
regions about the blob (:func:`cavrheo.segment._blob_hull`). A back-lit bubble's thick dark
ring, cut into arcs by the needle and a bright stretch, leaves the onset detector only
one arc as its largest dark region (redteam5's ``backlit_ring_1920x1080_5900``, frame 12:
the arc's box centre 29 px from the bubble's, the edge found on 27 % of the rays).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from cavrheo import segment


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
