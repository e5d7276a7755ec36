"""The capture clock from the frames' presentation stamps (dropped frames, uneven bases).

Ground truth is what we write: stamps made from known capture slots (exact, QuickTime's
1/600 s ticks, jittered), tiny movies from which ffmpeg drops known frames with
``select`` + ``-fps_mode passthrough`` (the stamps keep the gaps), a 600 time-base .mov
copy of one, a truncated copy, and frame tables whose time comes from those slots.
"""

from __future__ import annotations

import subprocess
from fractions import Fraction
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pandas as pd
import pytest

from cavrheo import framestore, video
from cavrheo.io import write_csv
from cavrheo.kinetics import sample_kinetics

FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
H, W, N = 48, 64, 40
DROPPED = (5, 11, 12, 13, 30)  # a single drop, a run of three, one late


def _kept(n: int = N, dropped=DROPPED) -> np.ndarray:
    return np.array([i for i in range(n) if i not in dropped])


# -- capture_slots on stamps made from known slots -------------------------------------
@pytest.mark.parametrize(
    ("ticks_per_frame", "jitter", "time_base"),
    [
        (64.0, 0.0, Fraction(1, 15360)),  # ffmpeg's mp4 at 240 fps: exact stamps
        (2.5, 0.0, Fraction(1, 600)),  # QuickTime at 240 fps: steps of 2 and 3 ticks
        (1.0, 0.0, Fraction(1, 240)),  # AVI: one tick a frame
        (375.0, 0.3, Fraction(1, 90000)),  # a jittered phone clock, +-0.3 frame
    ],
)
def test_capture_slots_recover_the_dropped_slots(ticks_per_frame, jitter, time_base):
    slots = _kept(400, dropped=(7, 50, 51, 52, 53, 200, 390)) if jitter == 0 else np.arange(400)
    stamps = np.round((slots + jitter * np.sin(1.7 * slots)) * ticks_per_frame + 1234)
    clock = video.capture_slots(stamps.astype(int).tolist(), time_base)
    assert clock.source == "pts", clock.reason
    np.testing.assert_array_equal(clock.slots, slots)
    assert clock.n_missing_slots == slots[-1] + 1 - slots.size
    assert clock.largest_gap_slots == (4 if jitter == 0 else 0)
    assert clock.step_s == pytest.approx(ticks_per_frame * float(time_base), rel=1e-3)


def test_capture_slots_fall_back_to_the_index_with_the_reason():
    n = 30
    cases = {
        "without a stamp": [None if i == 4 else 64 * i for i in range(n)],
        "repeats": [64 * i if i != 9 else 64 * 8 for i in range(n)],
        "goes back": [64 * i if i != 9 else 64 * 7 for i in range(n)],
        "off the capture grid": [64 * i + (40 if i == 20 else 0) for i in range(n)],
    }
    for why, stamps in cases.items():
        clock = video.capture_slots(stamps, Fraction(1, 15360))
        assert clock.source == "index" and why in clock.reason, (why, clock.reason)
        np.testing.assert_array_equal(clock.slots, np.arange(n))
        assert clock.n_missing_slots == 0
    # a folder of frames (no time base) and too few frames: the index
    assert video.FrameClock().slots(5).source == "index"
    assert video.capture_slots([0, 64], Fraction(1, 15360)).source == "index"


# -- movies written by ffmpeg -----------------------------------------------------------
def _raw_frames() -> bytes:
    frames = np.full((N, H, W), 60, np.uint8)
    for i in range(N):
        frames[i, 20:28, i] = 200  # a bar at a known column: which frame it is
    return frames.tobytes()


def _encode(path: Path, dropped=()) -> Path:
    cmd = [FFMPEG, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "gray",
           "-s", f"{W}x{H}", "-framerate", "240", "-i", "-"]  # fmt: skip
    if dropped:
        expr = "+".join(f"eq(n\\,{d})" for d in dropped)
        cmd += ["-vf", f"select='not({expr})'", "-fps_mode", "passthrough"]
    cmd += ["-c:v", "libx264", "-crf", "10", "-preset", "ultrafast", "-pix_fmt", "yuv420p",
            "-movflags", "faststart"]  # fmt: skip
    subprocess.run([*cmd, str(path)], input=_raw_frames(), check=True)
    return path


@pytest.fixture(scope="module")
def movies(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("clock")
    out = {"even": _encode(folder / "even.mp4"), "gaps": _encode(folder / "gaps.mp4", DROPPED)}
    out["mov600"] = folder / "gaps600.mov"
    subprocess.run([FFMPEG, "-y", "-loglevel", "error", "-i", str(out["gaps"]), "-c", "copy",
                    "-video_track_timescale", "600", str(out["mov600"])], check=True)  # fmt: skip
    return out


def _decode(path: Path) -> tuple[list[np.ndarray], video.FrameClock, Exception | None]:
    clock, frames, error = video.FrameClock(), [], None
    try:
        for frame in video.iter_frames(path, clock=clock):
            frames.append(frame)
    except video.MovieError as err:
        error = err
    return frames, clock, error


def _which(frame: np.ndarray) -> int:
    """The rendered frame a decoded one shows (the bar's column)."""
    return int(np.argmax(frame[24].astype(int)))


@pytest.mark.parametrize("name", ["gaps", "mov600"])
def test_dropped_frames_keep_their_capture_slots(movies, name):
    frames, clock, error = _decode(movies[name])
    assert error is None
    kept = _kept()
    assert [_which(f) for f in frames] == kept.tolist()  # the movie is what we think
    record = clock.slots().record()
    assert record["source"] == "pts", record["reason"]
    np.testing.assert_array_equal(clock.slots().slots, kept)
    assert (record["n_missing_slots"], record["largest_gap_slots"]) == (len(DROPPED), 3)
    assert record["step_s"] == pytest.approx(1 / 240, rel=1e-2)  # 1/600 s ticks


def test_a_movie_without_drops_is_timed_by_its_index(movies):
    frames, clock, _ = _decode(movies["even"])
    slots = clock.slots()
    assert slots.source == "pts" and slots.n_missing_slots == 0
    np.testing.assert_array_equal(slots.slots, np.arange(len(frames)))


def test_a_truncated_movie_keeps_the_slots_of_the_frames_decoded(movies, tmp_path):
    cut = tmp_path / "cut.mp4"
    data = movies["gaps"].read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.9)])  # the first frame is most of the bytes
    frames, clock, error = _decode(cut)
    assert 0 < len(frames) < len(_kept())
    slots = clock.slots(len(frames))
    assert slots.source == "pts", slots.reason
    np.testing.assert_array_equal(slots.slots, _kept()[: len(frames)])
    assert [_which(f) for f in frames] == _kept()[: len(frames)].tolist()
    assert "truncated" in str(error)


# -- the frames table -------------------------------------------------------------------
def test_retimed_rows_match_the_table_written_whole(tmp_path, monkeypatch):
    """time_s rewritten in settled (streamed) and recent rows: the bytes of write_csv."""
    monkeypatch.setattr(framestore, "CHUNK_ROWS", 8)
    rows = [{"frame": i, "time_s": i / 240, "ar": 1.0 + i / 7 if i % 3 else np.nan,
             "quality": "ok" if i % 2 else "none"} for i in range(30)]  # fmt: skip
    times = _kept(40)[:30] / 240
    for path in (tmp_path / "streamed.csv", None):
        store = framestore.FrameRows(["frame", "time_s", "ar", "quality"], int_columns=("frame",),
                                     csv_path=path)  # fmt: skip
        for row in rows:
            store.append(dict(row))
        store.settle(20)
        store.retime("time_s", times)
        table = store.finish()
        expected = pd.DataFrame(rows).assign(time_s=times)
        if path is None:
            pd.testing.assert_frame_equal(table, expected)
        else:
            write_csv(tmp_path / "whole.csv", expected)
            assert path.read_bytes() == (tmp_path / "whole.csv").read_bytes()


def test_segment_sample_times_the_frames_from_the_stamps(movies, tmp_path):
    from cavrheo.segment import segment_movie

    for name, slots in (("gaps", _kept()), ("even", np.arange(N))):
        clock = video.FrameClock()
        result = segment_movie(video.iter_frames(movies[name], clock=clock), fps=240.0,
                               um_per_px=5.0, clock=clock)  # fmt: skip
        np.testing.assert_array_equal(result.frames["frame"], np.arange(len(slots)))
        np.testing.assert_array_equal(result.frames["time_s"], slots / 240.0)
        assert result.clock["n_missing_slots"] == N - len(slots)
        # slow motion: 240 fps frames stored at 30 fps keep the sheet's capture rate
        assert result.clock["source"] == "pts"


# -- kinetics on the capture clock ------------------------------------------------------
OPTIONS = {"min_points": 8, "allow_richards": True, "ar_turn_method": "split_cubic",
           "ar_turn_k_sigma": 3.0, "ar_turn_min_rise_fraction": 0.05}  # fmt: skip


def test_kinetics_on_a_movie_with_dropped_frames():
    """A growth law and an AR minimum in capture time; frames dropped before the onset
    and in the growth: tau, the AR turn and t0 as without the drops."""
    fps, onset, n_growth, tau_ms, turn_ms = 240.0, 12, 60, 40.0, 90.0
    slots = np.arange(onset + n_growth + 10)
    t_ms = (slots - onset) * 1000 / fps
    growth = (slots >= onset) & (slots < onset + n_growth)
    rng = np.random.default_rng(7)
    r = 0.02 + 0.5 * (1 - np.exp(-np.maximum(t_ms, 0) / tau_ms)) + rng.normal(0, 5e-4, slots.size)
    ar = 1.2 + 4e-5 * (t_ms - turn_ms) ** 2 + rng.normal(0, 1e-3, slots.size)
    r, ar = np.where(growth, r, np.nan), np.where(growth, ar, np.nan)
    full = pd.DataFrame({"time_s": slots / fps, "detected": growth.astype(int), "r_eff_mm": r,
                         "ar": ar, "quality": np.where(growth, "ok", "none")})  # fmt: skip
    drop = [4, 9, onset + 7, onset + 8, onset + 20, onset + 33]
    results = {}
    for label, table in (("all", full), ("dropped", full.drop(index=drop))):
        table = table.reset_index(drop=True)
        table.insert(0, "frame", np.arange(len(table)))  # the decoded index
        detected = table.index[table["detected"] == 1]
        movie = {"status": "ok", "fps": fps, "onset_frame": int(detected[0]),
                 "collapse_frame": int(detected[-1]) + 1}  # fmt: skip
        results[label] = sample_kinetics(table, movie, OPTIONS)
    a, b = results["all"], results["dropped"]
    assert b["growth_t0_movie_s"] == pytest.approx(onset / fps)  # not its index / fps
    assert b["tau_ms"] == pytest.approx(a["tau_ms"], rel=0.01)
    assert b["tau_ms"] == pytest.approx(tau_ms, rel=0.02)
    assert b["ar_turn_kind"] == "minimum"
    assert abs(b["t_ar_turn_ms"] - turn_ms) < 0.25 * 1000 / fps
    assert "t_gvg_min_data_ms" not in b  # a dropped frame: no model-free GVG
