"""Segmenter CPU alone on one movie's decoded frames: this tree against another segment.py.

The frames are decoded once and held in memory, so decoding is out of the measure; each
repetition runs ``segment_movie`` (``prefetch=0``) on them with this tree, this tree with
options set by ``--set key=value`` (e.g. ``front_rim_reach=0``: step 14 off), and the
baseline, interleaved, so that load from other processes hits all of them. CPU time of
this process (``time.process_time``); the minimum over the repetitions is the figure
least touched by load. By hand::

    git show 7cd0fe4:src/cavrheo/segment.py > /tmp/s0.py
    python benchmarks/bench_vision_segmenter_cpu.py /tmp/lead9/clip_E8000.mp4 \
        --baseline /tmp/s0.py --set front_rim_reach=0 --reps 3

Writes results/benchmarks/vision_segmenter_cpu.csv (one row per variant and repetition).
"""

from __future__ import annotations

import argparse
import time

import pandas as pd
import yaml
from bench_vision import load_baseline
from bench_vision_scenes import OUT

from cavrheo import segment, video


def cpu_s(module, frames, fps: float, um_per_px: float, options: dict | None) -> float:
    start = time.process_time()
    module.segment_movie(frames, fps=fps, um_per_px=um_per_px, options=options, prefetch=0)
    return time.process_time() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("movie")
    ap.add_argument("--baseline", default="", help="another segment.py")
    ap.add_argument("--set", action="append", default=[], help="key=value (YAML value)")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--fps", type=float, default=240.0)
    ap.add_argument("--um-per-px", type=float, default=36.0)
    ap.add_argument("--out", default="vision_segmenter_cpu.csv")
    args = ap.parse_args()
    frames = [frame.copy() for frame in video.iter_frames(args.movie)]
    variants = {"this tree": (segment, None)}
    if args.set:
        options = {}
        for item in args.set:
            key, _, value = item.partition("=")
            options[key] = yaml.safe_load(value)
        variants["this tree, " + ", ".join(args.set)] = (segment, options)
    if args.baseline:
        variants["baseline"] = (load_baseline(args.baseline), None)
    rows = []
    for rep in range(args.reps):
        for name, (module, options) in variants.items():
            rows.append(
                {
                    "variant": name,
                    "rep": rep,
                    "frames": len(frames),
                    "cpu_s": cpu_s(module, frames, args.fps, args.um_per_px, options),
                }
            )
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / args.out, index=False)
    for name, group in table.groupby("variant", sort=False):
        values = ", ".join(f"{v:.3f}" for v in group["cpu_s"])
        print(f"{name}: min CPU {group['cpu_s'].min():.3f} s ({values})")


if __name__ == "__main__":
    main()
