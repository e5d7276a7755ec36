"""cavrheo.qc_movie: the QC overlay movie decodes with the window's frames and the size."""

from __future__ import annotations

import math

import av
import numpy as np
import pandas as pd
import pytest

from cavrheo import qc_movie, synth
from cavrheo.synth import scene


def _decode(path) -> tuple[int, int, int, list[np.ndarray]]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    h, w = frames[0].shape[:2]
    return len(frames), w, h, frames


N, ONSET, COLLAPSE = 30, 8, 22  # frames; the bubble grows on frames 8 ... 21
W, H, UM_PER_PX, FPS = 800, 200, 20.0, 240.0


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 30-frame 800x200 movie of a growing rough bubble, its frames table and outlines."""
    d = tmp_path_factory.mktemp("qc")
    shape = scene.rough_outline(0.01, np.random.default_rng(0))
    states = {
        f: scene.EllipseState(400.3, 99.6, 20 + 4 * k * 1.2, 20 + 4 * k, 30.0, shape=shape)
        for k, f in enumerate(range(ONSET, COLLAPSE))
    }
    rng = np.random.default_rng(1)
    frames = (
        scene.render_frame(H, W, states.get(f), needle_tip_xy_px=(400.3, 99.6), rng=rng)
        for f in range(N)
    )
    movie = d / "movie.mp4"
    synth.write_movie(movie, frames, width_px=W, height_px=H, n_frames=N)
    rows, index, offsets, xs, ys = [], [], [0], [], []
    theta = np.linspace(-math.pi, math.pi, 90, endpoint=False)
    mm = UM_PER_PX / 1e3
    for f in range(N):
        st = states.get(f)
        row = {"frame": f, "time_s": f / FPS, "detected": int(st is not None)}
        row["quality"] = "no_bubble" if st is None else ("clipped" if f == 20 else "ok")
        if st is not None:
            area, perim = scene.outline_area_perimeter(st.a_px, st.b_px, shape)
            row.update(
                r_eff_mm=2 * area / perim * mm, ar=st.a_px / st.b_px, angle_deg=st.angle_deg,
                centroid_x_mm=st.cx_px * mm, centroid_y_mm=st.cy_px * mm,
                major_mm=2 * st.a_px * mm, minor_mm=2 * st.b_px * mm,
            )  # fmt: skip
            r = scene.outline_polar_radius(st, theta)
            xs.append(st.cx_px + r * np.cos(theta))
            ys.append(st.cy_px + r * np.sin(theta))
            index.append(f)
            offsets.append(offsets[-1] + len(theta))
        rows.append(row)
    npz = d / "outlines.npz"
    np.savez_compressed(
        npz,
        frame_index=np.array(index, np.int64),
        offsets=np.array(offsets, np.int64),
        x_px=np.concatenate(xs).astype(np.float32),
        y_px=np.concatenate(ys).astype(np.float32),
    )
    meta = {"onset_frame": ONSET, "collapse_frame": COLLAPSE}
    return d, movie, pd.DataFrame(rows), npz, meta


def test_movie_shows_the_window_downscaled_with_overlays(clip):
    d, movie, table, npz, meta = clip
    out = d / "qc" / "S1.mp4"
    res = qc_movie.write_qc_movie(
        movie, table, out, fps=FPS, um_per_px=UM_PER_PX, meta=meta,
        outlines=npz, sample="S1", margin_frames=4, max_width_px=400, crf=26,
    )  # fmt: skip
    first, last = ONSET - 4, COLLAPSE + 4
    assert res.status == "ok" and res.first_frame == first
    n, w, h, frames = _decode(out)
    assert n == res.n_frames == last - first + 1
    # 800x200 halved to 400x100, plus the header (34 px) and the legend (16 px).
    assert (w, h) == (400, 150) == (res.width_px, res.height_px)
    assert res.size_bytes == out.stat().st_size < 400_000
    # The outline is drawn in the quality colour (green for ok) on a growth frame, not
    # on a pre-roll frame; the header strip of an ok frame is green too.
    # (a 1-px antialiased line through 4:2:0 chroma: greenness, not pure green)
    green = lambda img: img[:, :, 1].astype(int) - img[:, :, [0, 2]].mean(axis=2) > 30  # noqa: E731
    body = slice(34, 134)
    assert green(frames[0][body]).sum() < 5
    grown = frames[COLLAPSE - 3 - first]
    assert green(grown[body]).sum() > 150
    assert green(grown[:34, :5]).mean() > 0.8
    orange = frames[20 - first][:34, :5]  # the clipped frame's colour
    assert np.all(np.abs(orange.mean(axis=(0, 1)) - [255, 150, 0]) < 40)


def test_failed_and_empty_samples_get_a_labelled_short_movie(clip, tmp_path):
    d, movie, table, npz, meta = clip
    bad = qc_movie.write_qc_movie(
        tmp_path / "missing.mp4", table, tmp_path / "a.mp4", fps=240.0, um_per_px=36.0,
        sample="x",
    )  # fmt: skip
    assert bad.status == "failed" and "missing.mp4" in bad.reason
    assert _decode(tmp_path / "a.mp4")[:3] == (24, 640, 410)
    empty = qc_movie.write_qc_movie(
        movie, pd.DataFrame(columns=table.columns), tmp_path / "b.mp4", fps=240.0,
        um_per_px=UM_PER_PX, meta={"status": "failed", "reason": "no bubble"},
        outlines=tmp_path / "absent.npz", max_width_px=400,
    )  # fmt: skip
    assert empty.status == "empty" and "no bubble" in empty.reason
    assert _decode(tmp_path / "b.mp4")[:3] == (24, 400, 150)
    # A broken outline file is reported, the movie still written.
    (tmp_path / "broken.npz").write_bytes(b"not a zip")
    res = qc_movie.write_qc_movie(
        movie, table, tmp_path / "c.mp4", fps=FPS, um_per_px=UM_PER_PX,
        meta=meta, outlines=tmp_path / "broken.npz", margin_frames=1,
    )  # fmt: skip
    assert res.status == "ok" and "outlines not drawn" in res.reason
    assert _decode(tmp_path / "c.mp4")[0] == COLLAPSE - ONSET + 3
