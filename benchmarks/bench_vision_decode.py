"""Decoder choice: PyAV (threads AUTO / none, with and without prefetch) against OpenCV. By hand::

    python benchmarks/bench_vision_decode.py [--reps 5]
    python benchmarks/bench_vision_decode.py --rotated-only [--reps 9]

``--rotated``/``--rotated-only``: also the 1080p H.264 clip with a 90 degree display
rotation (a phone held as for portrait; the same stream, ``ffmpeg -display_rotation 90
-c copy``), decoded with the frames rotated by OpenCV (``video._rotate``) and by numpy's
copy of ``np.rot90`` (the previous implementation), interleaved.

Same clips as bench_vision (1080p H.264 64 Mb/s and HEVC 40 Mb/s, 640x360 H.264 CRF 16),
full decode to gray frames through ``cavrheo.video.iter_frames``, interleaved repetitions.
Writes results/benchmarks/vision_decode.csv: wall and CPU ms per frame per decoder
and repetition.
"""

from __future__ import annotations

import argparse
import subprocess
import time

import imageio_ffmpeg
import numpy as np
import pandas as pd
from bench_vision_scenes import OUT, PHONE_BITRATE, clip

from cavrheo import video

DECODERS = {
    "pyav_auto": dict(backend="pyav", threads="AUTO"),
    "pyav_none": dict(backend="pyav", threads="NONE"),
    "pyav_auto_prefetch4": dict(backend="pyav", threads="AUTO", prefetch=4),
    "cv2": dict(backend="cv2"),
}
CLIPS = [
    ("E_8000_b1", dict(width_px=1920, height_px=1080, codec="libx264", bitrate=PHONE_BITRATE["libx264"])),
    ("VE_4000_b1", dict(width_px=1920, height_px=1080, codec="libx265", bitrate=PHONE_BITRATE["libx265"])),
    ("E_0500_b1", dict(width_px=640, height_px=360, crf=16)),
]  # fmt: skip


def _numpy_rotate(image: np.ndarray, rotation_deg: int) -> np.ndarray:
    """The rotation before OpenCV's (for comparison)."""
    k = (rotation_deg // 90) % 4
    return np.ascontiguousarray(np.rot90(image, k=k)) if k else image


def _rotated(path):
    out = path.with_name(path.stem + "_rot90.mov")
    if not out.exists():
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-y", "-display_rotation",
               "90", "-i", str(path), "-c", "copy", str(out)]  # fmt: skip
        subprocess.run(cmd, check=True)
    return out


def _decode(path, opts: dict) -> tuple[int, float, float]:
    rotate = video._rotate
    if opts.get("rotate") == "numpy":
        video._rotate = _numpy_rotate
    try:
        kw = {k: v for k, v in opts.items() if k != "rotate"}
        t0, c0 = time.perf_counter(), time.process_time()
        n = sum(1 for _ in video.iter_frames(path, **kw))
        return n, time.perf_counter() - t0, time.process_time() - c0
    finally:
        video._rotate = rotate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--rotated", action="store_true", help="also the rotated 1080p clip")
    parser.add_argument("--rotated-only", action="store_true", help="only the rotated clip")
    args = parser.parse_args()
    jobs = [] if args.rotated_only else [(clip(s, **kw)[0], DECODERS) for s, kw in CLIPS]
    if args.rotated or args.rotated_only:
        sample, kw = CLIPS[0]
        rot = {"pyav_auto_rot_opencv": dict(backend="pyav", threads="AUTO"),
               "pyav_auto_rot_numpy": dict(backend="pyav", threads="AUTO", rotate="numpy")}  # fmt: skip
        jobs.append((_rotated(clip(sample, **kw)[0]), rot))
    rows = []
    for path, decoders in jobs:
        for rep in range(args.reps):
            for name, opts in decoders.items():
                n, wall, cpu = _decode(path, opts)
                rows.append(
                    {
                        "clip": path.name,
                        "decoder": name,
                        "rep": rep,
                        "n_frames": n,
                        "wall_ms_per_frame": 1e3 * wall / n,
                        "cpu_ms_per_frame": 1e3 * cpu / n,
                    }
                )
    table = pd.DataFrame(rows)
    table.to_csv(OUT / "vision_decode.csv", index=False)
    summary = table.groupby(["clip", "decoder"], sort=False)[
        ["wall_ms_per_frame", "cpu_ms_per_frame"]
    ].agg(["median", "min"])
    print(summary.to_string(float_format=lambda v: f"{v:.2f}"))


if __name__ == "__main__":
    main()
