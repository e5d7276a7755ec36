"""A phone .MOV with a QuickTime time base of 600: the container's rate lies, the frames
keep their slots.

240 fps in ticks of 1/600 s gives stamps 2 and 3 ticks apart, and the container reports
238.1 fps (OpenCV too). Time must be capture slot / capture fps, the slots consecutive:
the same frames table, to the bit, as from the evenly stamped original.
"""

from __future__ import annotations

import json
import subprocess

import imageio_ffmpeg
import numpy as np
import pandas as pd

from cavrheo import video
from cavrheo.segment import segment_movie
from cavrheo.synth import demo_sample_table, write_sample


def test_time_base_600_movie_is_timed_by_frame_index(tmp_path):
    row = demo_sample_table(gels=("E",), rates_ul_min=(8000,), batches=(1,)).iloc[0].to_dict()
    write_sample(tmp_path, row, seed=11)
    original = tmp_path / "movies" / f"{row['sample']}.mp4"
    quicktime = tmp_path / "phone.mov"
    subprocess.run(
        [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-v",
            "error",
            "-i",
            str(original),
            "-c",
            "copy",
            "-video_track_timescale",
            "600",
            str(quicktime),
        ],
        check=True,
    )
    info = video.probe(quicktime, fps=240.0)
    assert info.fps == 240.0
    assert abs(info.fps_container - 240.0) > 0.5, "the scene is meant to have a lying container"

    truth = json.loads((tmp_path / "truth" / "samples" / f"{row['sample']}.json").read_text())
    result = segment_movie(video.iter_frames(quicktime), fps=240.0, um_per_px=row["um_per_px"])
    assert result.ok, result.reason
    assert result.n_frames == truth["n_frames"]
    assert result.onset_frame == truth["onset_frame"]
    np.testing.assert_array_equal(result.frames["time_s"], np.arange(result.n_frames) / 240.0)
    reference = segment_movie(video.iter_frames(original), fps=240.0, um_per_px=row["um_per_px"])
    pd.testing.assert_frame_equal(result.frames, reference.frames)
    # its stamps (2 and 3 ticks apart) place every frame in the next slot: no gap, no repeat
    clock = video.FrameClock()
    n = sum(1 for _ in video.iter_frames(quicktime, clock=clock))
    assert sorted(set(np.diff(clock.pts))) == [2, 3]
    slots = clock.slots()
    assert slots.source == "pts" and slots.n_missing_slots == 0, slots.reason
    np.testing.assert_array_equal(slots.slots, np.arange(n))
