"""Per-frame stores: streamed tables equal the whole-table writes, byte for byte."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from cavrheo import framestore, segment, synth
from cavrheo.io import write_csv

COLUMNS = ["frame", "time_s", "r_eff_mm", "detected", "quality"]


def _row(i: int) -> dict:
    return {"frame": i, "time_s": i / 240, "r_eff_mm": math.nan if i % 3 else i * 1e-3,
            "detected": int(i % 3 == 0), "quality": "ok" if i % 3 == 0 else "lost"}  # fmt: skip


@pytest.mark.parametrize("csv", [True, False])
def test_frame_rows_settle_rewrite_and_match_write_csv(tmp_path, monkeypatch, csv):
    monkeypatch.setattr(framestore, "CHUNK_ROWS", 4)
    path = tmp_path / "frames.csv"
    rows = framestore.FrameRows(COLUMNS, int_columns=["detected"], csv_path=path if csv else None)
    for i in range(23):
        rows.append(_row(i))
        rows.settle(i - 5)  # the last 5 rows may still change
    assert rows[20]["frame"] == 20
    rows[20] = {**_row(20), "quality": "collapsed"}  # a late decision rewrites a recent row
    with pytest.raises(IndexError):
        rows[3]  # settled rows left memory
    assert not path.exists()  # nothing appears before the end
    table = rows.finish()
    expected = pd.DataFrame([_row(i) for i in range(23)], columns=COLUMNS)
    expected.loc[20, "quality"] = "collapsed"
    write_csv(tmp_path / "whole.csv", expected)
    if csv:
        assert table is None and path.read_bytes() == (tmp_path / "whole.csv").read_bytes()
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    else:
        pd.testing.assert_frame_equal(table, expected)


def test_frame_rows_abort_leaves_nothing(tmp_path):
    rows = framestore.FrameRows(COLUMNS, csv_path=tmp_path / "frames.csv")
    rows.append(_row(0))
    rows.abort()
    assert list(tmp_path.iterdir()) == []


def test_streamed_segmentation_writes_the_same_files(tmp_path, monkeypatch):
    """A rendered demo sample with a collapse: streamed (one row at a time) = in memory."""
    truth = synth.sample_truth("E_8000_b1", "E", 1, 8000.0, seed=7)
    kw = {"fps": truth.fps, "um_per_px": truth.um_per_px}
    whole = segment.segment_movie(synth.iter_sample_frames(truth), **kw)
    assert whole.collapse_frame is not None
    monkeypatch.setattr(framestore, "CHUNK_ROWS", 1)  # settle as early as the tracker allows
    csv, npz = tmp_path / "f.csv", tmp_path / "o.npz"
    streamed = segment.segment_movie(
        synth.iter_sample_frames(truth), frames_csv=csv, outlines_npz=npz, **kw
    )
    assert streamed.frames is None and streamed.outlines == []
    assert (streamed.onset_frame, streamed.collapse_frame) == (
        whole.onset_frame,
        whole.collapse_frame,
    )
    write_csv(tmp_path / "whole.csv", whole.frames)
    assert csv.read_bytes() == (tmp_path / "whole.csv").read_bytes()
    segment.write_outlines(tmp_path / "whole.npz", whole.outlines)
    with np.load(npz) as got, np.load(tmp_path / "whole.npz") as ref:
        assert sorted(got.files) == sorted(ref.files)
        for name in ref.files:
            assert got[name].dtype == ref[name].dtype
            np.testing.assert_array_equal(got[name], ref[name])
        assert len(ref["frame_index"]) > 10
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "f.csv",
        "o.npz",
        "whole.csv",
        "whole.npz",
    ]
