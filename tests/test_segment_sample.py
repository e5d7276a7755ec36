"""segment_sample: the segment rule's work on one sample, outside Snakemake."""

import numpy as np
import pandas as pd

from cavrheo.contract import FRAME_COLUMNS
from cavrheo.segment import segment_sample


def test_unreadable_movie_fails_the_sample_naming_the_file_and_writes_empty_tables(tmp_path):
    movie = tmp_path / "broken.mov"
    movie.write_bytes(b"not a movie at all" * 10)
    out = {k: tmp_path / n for k, n in (("f", "frames.csv"), ("o", "outlines.npz"))}
    meta = segment_sample(str(movie), fps=240.0, um_per_px=36.0, options=None, overrides={},
                          frames_csv=out["f"], outlines_npz=out["o"], qc_dir=tmp_path / "qc")  # fmt: skip
    assert meta["status"] == "failed"
    assert str(movie) in meta["reason"]
    assert meta["n_frames"] == 0
    assert list(pd.read_csv(out["f"]).columns) == list(FRAME_COLUMNS)
    with np.load(out["o"]) as npz:
        assert npz["frame_index"].size == 0 and npz["x_px"].size == 0
    assert (tmp_path / "qc").is_dir()
