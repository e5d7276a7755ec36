"""Per-call CPU of each segment.py function at one frame of the 1080p clip, against another
``segment.py``, interleaved (cache-hot; the least sensitive measure on a shared machine).

By hand::

    git show main:src/cavrheo/segment.py > /tmp/s0.py
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py              # frame 50
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py --frame 64 --nth 2  # robust
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py --frame 20 --only needle_offset
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py --per-frame   # feed, per frame
    python benchmarks/bench_vision_calls.py --baseline /tmp/s0.py --per-frame --lead-in-frames 480

Each tree runs its own ``segment_movie`` once on the pre-decoded frames, with every
module-level function wrapped to capture the arguments of its first call at ``--frame``;
then each captured call is repeated (``--number`` calls, ``--reps`` times, the trees
alternating first) and the least thread CPU per call is kept. Inclusive times: a
function's callees count in it. The arguments are each tree's own (its measurements of
the earlier frames), so they can differ a little where the trees' results do; for a
lever that keeps the frames bit-identical they are the same. A function that caches
results of earlier calls (e.g. the robust rays' geometry) is timed on the cache's state
after the movie, i.e. as its repeated calls run.

``--per-frame``: instead, the thread CPU of ``_MovieTracker.feed`` for every frame of the
movie (least of ``--reps`` whole movies, the trees alternating), i.e. where a movie's
CPU goes frame by frame (the pre-roll, the onset, the growth, the collapse), and its
sums and means by phase (pre-roll, pre-onset, growth, from the collapse on: the onset and
collapse frames this tree finds).

``--lead-in-frames N``: the clip with N still frames before the onset instead of the
demo's (``bench_vision_scenes.clip(lead_in_frames=N)``, written once under
results/benchmarks/clips/; 480 = 2 s at 240 fps, as a lab movie films the pressure ramp).

Writes results/benchmarks/vision_calls.csv (vision_calls_frames.csv with ``--per-frame``).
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


def per_frame(trees: dict, frames: list, kw: dict, reps: int) -> pd.DataFrame:
    """Least thread CPU (ms) of each frame's ``feed`` over ``reps`` movies, per tree."""
    best = {tag: [float("inf")] * len(frames) for tag in trees}
    for rep in range(reps):
        for tag in list(trees) if rep % 2 == 0 else list(trees)[::-1]:
            mod = trees[tag]
            feed = mod._MovieTracker.feed

            def timed(self, i, frame, _feed=feed, _best=best[tag]):
                t0 = time.thread_time()
                try:
                    return _feed(self, i, frame)
                finally:
                    _best[i] = min(_best[i], time.thread_time() - t0)

            mod._MovieTracker.feed = timed
            try:
                mod.segment_movie(iter(frames), **kw)
            finally:
                mod._MovieTracker.feed = feed
    return pd.DataFrame({"frame": range(len(frames)),
                         **{f"{tag}_ms": [1e3 * t for t in best[tag]] for tag in trees}})  # fmt: skip


def phases(table: pd.DataFrame, n_background: int, onset: int, collapse: int) -> pd.DataFrame:
    """Per tree, feed's CPU summed and per frame over the pre-roll (the background's
    frames), pre-onset, growth (onset to collapse) and after-collapse frames."""
    f = table["frame"]
    parts = {
        "pre-roll": f < n_background,
        "pre-onset": (f >= n_background) & (f < onset),
        "growth": (f >= onset) & (f < collapse),
        "after": f >= collapse,
    }
    rows = []
    for name, sel in parts.items():
        row = {"phase": name, "frames": int(sel.sum())}
        for col in [c for c in table if c.endswith("_ms")]:
            row[f"{col}_sum"] = table.loc[sel, col].sum()
            row[f"{col}_per_frame"] = table.loc[sel, col].mean() if sel.any() else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", required=True, metavar="SEGMENT_PY")
    parser.add_argument("--frame", type=int, default=50, help="frame index (50: growth)")
    parser.add_argument("--only", default="", help="comma-separated function names")
    parser.add_argument("--nth", type=int, default=1, help="which call at the frame (1: first)")
    parser.add_argument("--reps", type=int, default=9)
    parser.add_argument("--number", type=int, default=100, help="calls per repetition")
    parser.add_argument("--per-frame", action="store_true", help="feed's CPU, frame by frame")
    parser.add_argument("--lead-in-frames", type=int, default=0,
                        help="still frames before the onset (0: the demo's)")  # fmt: skip
    args = parser.parse_args()
    path, truth = clip("E_8000_b1", width_px=1920, height_px=1080, codec="libx264",
                       bitrate=PHONE_BITRATE["libx264"],
                       lead_in_frames=args.lead_in_frames)  # fmt: skip
    kw = dict(fps=truth.fps, um_per_px=truth.um_per_px)
    frames = list(video.iter_frames(path))
    only = set(args.only.split(",")) if args.only else None
    trees = {"new": segment, "base": load_baseline(args.baseline)}
    if args.per_frame:
        table = per_frame(trees, frames, kw, args.reps)
        OUT.mkdir(parents=True, exist_ok=True)
        tag = f"_pre{args.lead_in_frames}" if args.lead_in_frames else ""
        table.to_csv(OUT / f"vision_calls_frames{tag}.csv", index=False)
        print(f"{path.name}: load {os.getloadavg()[0]:.1f}")
        if len(table) <= 200:
            print(table.round(3).to_string(index=False))
        res = segment.segment_movie(iter(frames), **kw)
        print(f"onset {res.onset_frame} collapse {res.collapse_frame} (truth onset "
              f"{truth.onset_frame}, collapse {truth.collapse_frame})")  # fmt: skip
        n_bg = segment.SegmentOptions().n_background
        print(
            phases(table, n_bg, res.onset_frame, res.collapse_frame).round(3).to_string(index=False)
        )
        print("sum", table[["new_ms", "base_ms"]].sum().round(2).to_dict())
        return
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
