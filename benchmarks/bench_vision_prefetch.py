"""The movie stage with and without the decode prefetch thread, against decoding alone,
interleaved on one clip (the workflow's choice: cavrheo.segment.DECODE_PREFETCH_FRAMES).
Run by hand, never by pytest::

    python benchmarks/bench_vision_prefetch.py CLIP [--reps 30]

Prints, per variant, the median and IQR of (decode-only wall time) / (movie stage wall
time), each movie-stage run timed right after its own decode-only run. Clips:
results/benchmarks/clips/ (made by ``bench_vision.py --speed-only``).
"""

from __future__ import annotations

import argparse
import statistics
import time

from cavrheo import segment, video

AHEAD = segment.DECODE_PREFETCH_FRAMES
VARIANTS = {"no prefetch": 0, f"prefetch {AHEAD}": AHEAD}


def _decode(path: str) -> float:
    start = time.perf_counter()
    for _ in video.iter_frames(path, gray=True):
        pass
    return time.perf_counter() - start


def _stage(path: str, prefetch: int) -> float:
    start = time.perf_counter()
    frames = video.iter_frames(path, gray=True, prefetch=prefetch)
    segment.segment_movie(frames, fps=240.0, um_per_px=5.0)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip")
    parser.add_argument("--reps", type=int, default=30)
    args = parser.parse_args()
    _decode(args.clip)  # warm the file cache and the imports
    ratios: dict[str, list[float]] = {name: [] for name in VARIANTS}
    for _ in range(args.reps):
        for name, prefetch in VARIANTS.items():
            decode_s = _decode(args.clip)
            ratios[name].append(decode_s / _stage(args.clip, prefetch))
    for name, values in ratios.items():
        q = statistics.quantiles(values, n=4)
        print(f"{name}: median {statistics.median(values):.3f}, IQR {q[0]:.3f}-{q[2]:.3f}")


if __name__ == "__main__":
    main()
