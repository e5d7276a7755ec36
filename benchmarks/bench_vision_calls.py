"""Per-call CPU of each segment.py function at one frame of the 1080p clip, against another
``segment.py``, interleaved (cache-hot; the least sensitive measure on a shared machine).

By hand::

    git show main:src/cavrheo/segment.py > /tmp/s0.py
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py              # frame 50
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py --frame 64 --nth 2  # robust
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py --frame 20 --only needle_offset

Each tree runs its own ``segment_movie`` once on the pre-decoded frames, with every
module-level function wrapped to capture the arguments of its first call at ``--frame``;
then each captured call is repeated (``--number`` calls, ``--reps`` times, the trees
alternating first) and the least thread CPU per call is kept. Inclusive times: a
function's callees count in it. The arguments are each tree's own (its measurements of
the earlier frames), so they can differ a little where the trees' results do; for a
lever that keeps the frames bit-identical they are the same. A function that caches
results of earlier calls (e.g. the robust rays' geometry) is timed on the cache's state
after the movie, i.e. as its repeated calls run.

Writes results/benchmarks/vision_calls.csv.
"""

from __future__ import annotations

import argparse
import inspect
import os
import time
import timeit

import pandas as pd
from bench_vision import load_baseline
from bench_vision_scenes import OUT, PHONE_BITRATE, clip

from cavrheo import segment, video


def capture(mod, frames: list, kw: dict, index: int, only: set | None, nth: int = 1):
    """The functions of ``mod`` (unwrapped) and the arguments of their ``nth`` call while
    frame ``index`` is fed."""
    names = [n for n, f in vars(mod).items()
             if inspect.isfunction(f) and f.__module__ == mod.__name__
             and n != "segment_movie" and (only is None or n in only)]  # fmt: skip
    origs = {n: getattr(mod, n) for n in names}
    got, seen, count = {}, {"frame": -1}, dict.fromkeys(names, 0)
    feed = mod._MovieTracker.feed

    def feed_w(self, i, frame):
        seen["frame"] = i
        return feed(self, i, frame)

    def wrap(name, f):
        def w(*args, **kwargs):
            if seen["frame"] == index:
                count[name] += 1
                if count[name] == nth:
                    got[name] = (args, kwargs)
            return f(*args, **kwargs)

        return w

    for name, f in origs.items():
        setattr(mod, name, wrap(name, f))
    mod._MovieTracker.feed = feed_w
    try:
        mod.segment_movie(iter(frames), **kw)
    finally:
        mod._MovieTracker.feed = feed
        for name, f in origs.items():
            setattr(mod, name, f)
    return origs, got


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", required=True, metavar="SEGMENT_PY")
    parser.add_argument("--frame", type=int, default=50, help="frame index (50: growth)")
    parser.add_argument("--only", default="", help="comma-separated function names")
    parser.add_argument("--nth", type=int, default=1, help="which call at the frame (1: first)")
    parser.add_argument("--reps", type=int, default=9)
    parser.add_argument("--number", type=int, default=100, help="calls per repetition")
    args = parser.parse_args()
    path, truth = clip("E_8000_b1", width_px=1920, height_px=1080, codec="libx264",
                       bitrate=PHONE_BITRATE["libx264"])  # fmt: skip
    kw = dict(fps=truth.fps, um_per_px=truth.um_per_px)
    frames = list(video.iter_frames(path))
    only = set(args.only.split(",")) if args.only else None
    trees = {"new": segment, "base": load_baseline(args.baseline)}
    caps = {tag: capture(mod, frames, kw, args.frame, only, args.nth) for tag, mod in trees.items()}
    rows = []
    for name in sorted(set(caps["new"][1]) & set(caps["base"][1])):
        best = dict.fromkeys(trees, float("inf"))
        for rep in range(args.reps):
            for tag in list(trees) if rep % 2 == 0 else list(trees)[::-1]:
                f, (a, k) = caps[tag][0][name], caps[tag][1][name]
                t = timeit.timeit(lambda f=f, a=a, k=k: f(*a, **k), number=args.number,
                                  timer=time.thread_time)  # fmt: skip
                best[tag] = min(best[tag], t / args.number)
        rows.append({"function": name, "base_us": 1e6 * best["base"], "new_us": 1e6 * best["new"]})
    if only is None or "from_mapping" in only:  # once a movie (segment_movie's options)
        best = {tag: min(timeit.repeat(mod.SegmentOptions.from_mapping, number=args.number,
                                       repeat=args.reps, timer=time.thread_time)) / args.number
                for tag, mod in trees.items()}  # fmt: skip
        rows.append({"function": "SegmentOptions.from_mapping", "base_us": 1e6 * best["base"],
                     "new_us": 1e6 * best["new"]})  # fmt: skip
    table = pd.DataFrame(rows).sort_values("base_us", ascending=False)
    table["diff_us"] = table["new_us"] - table["base_us"]
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "vision_calls.csv", index=False)
    print(f"{path.name}, frame {args.frame}: load {os.getloadavg()[0]:.1f}")
    print(table.round(1).to_string(index=False))


if __name__ == "__main__":
    main()
