"""Decoder choice: PyAV (threads AUTO / none, with and without prefetch) against OpenCV. By hand::

    python benchmarks/bench_vision_decode.py [--reps 5]

Same clips as bench_vision (1080p H.264 64 Mb/s and HEVC 40 Mb/s, 640x360 H.264 CRF 16),
full decode to gray frames through ``cavrheo.video.iter_frames``, interleaved repetitions.
Writes results/benchmarks/vision_decode.csv: wall and CPU ms per frame per decoder
and repetition.
"""

from __future__ import annotations

import argparse
import time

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=5)
    args = parser.parse_args()
    rows = []
    for sample, kw in CLIPS:
        path, _ = clip(sample, **kw)
        for rep in range(args.reps):
            for name, opts in DECODERS.items():
                t0, c0 = time.perf_counter(), time.process_time()
                n = sum(1 for _ in video.iter_frames(path, **opts))
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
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
