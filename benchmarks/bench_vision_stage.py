"""Where the movie stage's CPU goes at 1080p, against another ``segment.py`` in the same run.

By hand (the machine may be shared: CPU times, each the least of ``--reps`` interleaved
repetitions, and ratios within one run)::

    git show main:src/cavrheo/segment.py > /tmp/s0.py
    python benchmarks/bench_vision_stage.py --baseline /tmp/s0.py --reps 7
    python benchmarks/bench_vision_stage.py --baseline /tmp/s0.py --pre-s 2   # lab lead-in
    python benchmarks/bench_vision_stage.py --new /tmp/s1.py --baseline /tmp/s0.py --hot
    python benchmarks/bench_vision_stage.py --streamed --reps 7   # decoding beside it

Part 0 (``--hot``), per call on one frame, repeated (cache-hot, so the least sensitive to
other processes): a pre-onset frame's onset test (``_blob``) and a tracked frame's
``measure_frame`` (cheap path), each tree with its own arguments captured from its own run.
Part 1, the segmenter alone on pre-decoded frames (``segment_movie`` over a list): the
thread CPU time of the whole movie and, inclusive, of its parts (the pre-roll
accumulation, the background model, the onset detector, the per-frame measurement and
its steps), per movie and per call, for both trees. Part 2, the stage as the workflow
runs it: CPU (all threads; the main thread's; the persistent pool threads') and wall time
of decoding alone, of decoding + this tree's segmenter and of decoding + the baseline's,
interleaved, and their ratios.

``--streamed``: part 1 of this tree on pre-decoded frames against frames decoded as
the movie is read (in the segmenter's thread, and ahead in a thread).

Writes results/benchmarks/vision_stage_parts.csv and vision_stage.csv
(vision_stage_parts_streamed.csv with ``--streamed``).
"""

from __future__ import annotations

import argparse
import functools
import os
import threading
import time
import timeit
from collections import defaultdict

import numpy as np
import pandas as pd
from bench_vision import load_baseline
from bench_vision_scenes import OUT, PHONE_BITRATE, clip

from cavrheo import segment, video

PARTS = (
    "_MovieTracker._accumulate",
    "_MovieTracker._freeze",
    "_MovieTracker._pre_roll",
    "_blob",
    "measure_frame",
    "sample_rays",
    "_ray_ratio",
    "_ratio_p90",
    "find_edge",
    "classify_rays",
    "fit_ellipse_robust",
    "edge_width_noise",
    "_blur_corrected",
    "_outline_and_gaps",
    "_unclipped_r_eff_sd",
    "_MovieTracker._row",
    "_MovieTracker.settle",
)


def instrument(module, acc: dict, calls: dict) -> None:
    """Wrap the parts of ``module`` that exist with inclusive thread-CPU timers."""
    for name in PARTS:
        owner, *path = [module, *name.split(".")]
        for attr in path[:-1]:
            owner = getattr(owner, attr, None)
        f = getattr(owner, path[-1], None) if owner is not None else None
        if f is None:
            continue

        def timed(*args, _f=f, _name=name, **kwargs):
            t0 = time.thread_time()
            try:
                return _f(*args, **kwargs)
            finally:
                acc[_name] += time.thread_time() - t0
                calls[_name] += 1

        setattr(owner, path[-1], functools.wraps(f)(timed))


def parts(modules: dict, frames: list, kw: dict, reps: int) -> pd.DataFrame:
    """Least thread CPU (ms) over ``reps`` of each part, per tree."""
    rows = []
    best = {tag: defaultdict(lambda: np.inf) for tag in modules}
    counts = {}
    for _ in range(reps):
        for tag, mod in modules.items() if _ % 2 == 0 else reversed(modules.items()):
            acc, calls = mod._bench_acc, mod._bench_calls
            acc.clear()
            calls.clear()
            t0 = time.thread_time()
            mod.segment_movie(iter(frames), **kw)
            acc["TOTAL segment_movie"] = time.thread_time() - t0
            calls["TOTAL segment_movie"] = 1
            for k, v in acc.items():
                best[tag][k] = min(best[tag][k], v)
            counts[tag] = dict(calls)
    for name in ("TOTAL segment_movie", *PARTS):
        row = {"part": name}
        for tag in modules:
            n = counts[tag].get(name, 0)
            ms = 1e3 * best[tag][name] if n else np.nan
            row |= {
                f"{tag}_calls": n,
                f"{tag}_ms": ms,
                f"{tag}_ms_per_call": ms / n if n else np.nan,
            }
        rows.append(row)
    return pd.DataFrame(rows)


def parts_streamed(mod, frames: list, path, kw: dict, reps: int) -> pd.DataFrame:
    """The same inclusive part timers (thread CPU of the segmenter's thread, least of
    ``reps``) on pre-decoded frames and on frames decoded as the movie is read, in the
    segmenter's thread (``prefetch=0``) and ahead in a thread (the default): what
    decoding beside the segmenter costs the segmenter itself."""
    modes = {
        "predecoded": lambda: mod.segment_movie(iter(frames), **kw),
        "decoded_in_thread": lambda: mod.segment_movie(video.iter_frames(path), **kw, prefetch=0),
        "decoded_ahead": lambda: mod.segment_movie(video.iter_frames(path), **kw),
    }
    best = {m: defaultdict(lambda: np.inf) for m in modes}
    acc = mod._bench_acc
    for rep in range(reps):
        for name in list(modes)[rep % 3 :] + list(modes)[: rep % 3]:
            acc.clear()
            t0 = time.thread_time()
            modes[name]()
            acc["TOTAL segmenter thread"] = time.thread_time() - t0
            for k, v in acc.items():
                best[name][k] = min(best[name][k], v)
    rows = []
    for part in ("TOTAL segmenter thread", *PARTS):
        rows.append({"part": part, **{f"{m}_ms": 1e3 * best[m][part] for m in modes}})
    return pd.DataFrame(rows).replace(np.inf, np.nan)


def capture(mod, frames: list, kw: dict, index: int) -> dict:
    """The arguments of ``mod``'s calls on frame ``index`` (its onset test or its cheap
    measurement), from a run of its own ``segment_movie``."""
    got, seen = {}, {"frame": -1}
    feed, blob, measure = mod._MovieTracker.feed, mod._blob, mod.measure_frame

    def feed_w(self, i, frame):
        seen["frame"] = i
        return feed(self, i, frame)

    def blob_w(*args, **kwargs):
        if seen["frame"] == index and "_blob" not in got:
            got["_blob"] = (args, kwargs)
        return blob(*args, **kwargs)

    def measure_w(*args, **kwargs):
        if seen["frame"] == index and kwargs.get("path", "cheap") == "cheap":
            got.setdefault("measure_frame", (args, kwargs))
        return measure(*args, **kwargs)

    mod._MovieTracker.feed, mod._blob, mod.measure_frame = feed_w, blob_w, measure_w
    try:
        mod.segment_movie(iter(frames), **kw)
    finally:
        mod._MovieTracker.feed, mod._blob, mod.measure_frame = feed, blob, measure
    return got


def hot(modules: dict, frames: list, kw: dict, reps: int) -> pd.DataFrame:
    """Least thread CPU per call (us) of the onset test on a pre-onset frame and of the
    cheap measurement on a tracked frame, per tree."""
    res = modules["new"].segment_movie(iter(frames), **kw)
    pre = max(0, res.onset_frame - 5)  # after the background froze (n_background = 10)
    tracked = res.onset_frame + (res.collapse_frame - res.onset_frame) // 2
    rows = []
    for name, index in (("_blob", pre), ("measure_frame", tracked)):
        row = {"call": f"{name} (frame {index})"}
        for tag, mod in modules.items():
            args, kwargs = capture(mod, frames, kw, index)[name]
            f = getattr(mod, name)
            n = 200
            t = min(timeit.repeat(lambda f=f, a=args, k=kwargs: f(*a, **k), number=n, repeat=reps,
                                  timer=time.thread_time)) / n  # fmt: skip
            row[f"{tag}_us"] = 1e6 * t
        rows.append(row)
    return pd.DataFrame(rows)


def _thread_cpu_ns() -> dict[int, int]:
    """CPU time (ns) of each live thread of this process (Linux schedstat; {} elsewhere)."""
    out = {}
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/schedstat") as handle:
                out[int(tid)] = int(handle.read().split()[0])
        except (OSError, ValueError, IndexError):
            continue
    return out


def stage(modules: dict, path, kw: dict, reps: int) -> pd.DataFrame:
    """Decoding alone and decoding + each segmenter, interleaved: CPU and wall per rep.

    The CPU is also split: the main thread (Python, the segmenter, PyAV's share of the
    decoding) and the threads that outlive a run (OpenCV's pool; FFmpeg's decoder threads
    end with the movie), whose time would be busy-waiting.
    """
    rows = []
    main = threading.get_native_id()
    for rep in range(reps):
        row = {"rep": rep}
        order = [("decode", None), *modules.items()]
        k = rep % len(order)  # each first in turn: no run always follows the same one
        for tag, run in order[k:] + order[:k]:
            before = _thread_cpu_ns()
            t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
            if run is None:
                n = sum(1 for _ in video.iter_frames(path))
            else:
                run.segment_movie(video.iter_frames(path), **kw)
            row[f"{tag}_main_thread_cpu_ms"] = 1e3 * (time.thread_time() - m0)
            row[f"{tag}_cpu_ms"] = 1e3 * (time.process_time() - c0)
            row[f"{tag}_wall_ms"] = 1e3 * (time.perf_counter() - t0)
            after = _thread_cpu_ns()
            row[f"{tag}_pool_threads_cpu_ms"] = 1e-6 * sum(
                after[t] - before[t] for t in before if t in after and t != main
            )
        row["n_frames"] = n
        for tag in modules:
            row[f"{tag}_cpu_ratio"] = row["decode_cpu_ms"] / row[f"{tag}_cpu_ms"]
            row[f"{tag}_throughput_ratio"] = row["decode_wall_ms"] / row[f"{tag}_wall_ms"]
            row[f"{tag}_added_cpu_ms_per_frame"] = (row[f"{tag}_cpu_ms"] - row["decode_cpu_ms"]) / n
        row["load_avg_1min"] = os.getloadavg()[0]
        rows.append(row)
        print({k: round(v, 3) for k, v in row.items()}, flush=True)
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", default="", metavar="SEGMENT_PY")
    parser.add_argument("--new", default="", metavar="SEGMENT_PY",
                        help="time this segment.py instead of the tree's (one lever: "
                             "two consecutive commits' files as --new and --baseline)")  # fmt: skip
    parser.add_argument("--reps", type=int, default=7)
    parser.add_argument("--codec", default="libx264", choices=sorted(PHONE_BITRATE))
    parser.add_argument("--pre-s", type=float, default=0.0, help="lead-in before the onset, s")
    parser.add_argument("--parts-only", action="store_true", help="skip the decoding part")
    parser.add_argument("--hot", action="store_true", help="only the per-call part 0")
    parser.add_argument("--streamed", action="store_true",
                        help="only the parts of this tree on pre-decoded and on streamed "
                             "frames (decoded in the segmenter's thread, and ahead)")  # fmt: skip
    args = parser.parse_args()
    sample = "E_8000_b1" if args.codec == "libx264" else "VE_4000_b1"
    path, truth = clip(sample, width_px=1920, height_px=1080, codec=args.codec,
                       bitrate=PHONE_BITRATE[args.codec], pre_s=args.pre_s)  # fmt: skip
    kw = dict(fps=truth.fps, um_per_px=truth.um_per_px)
    modules = {"new": load_baseline(args.new, "segment_new") if args.new else segment}
    if args.baseline:
        modules["base"] = load_baseline(args.baseline)
    OUT.mkdir(parents=True, exist_ok=True)
    frames = list(video.iter_frames(path))
    if args.hot:
        calls = hot(modules, frames, kw, args.reps)
        calls.to_csv(OUT / "vision_stage_hot.csv", index=False)
        print(f"{path.name}: load {os.getloadavg()[0]:.1f}")
        print(calls.round(1).to_string(index=False))
        return
    for mod in modules.values():
        mod._bench_acc, mod._bench_calls = defaultdict(float), defaultdict(int)
        instrument(mod, mod._bench_acc, mod._bench_calls)
    if args.streamed:
        mod = modules["new"]
        table = parts_streamed(mod, frames, path, kw, args.reps)
        table.to_csv(OUT / "vision_stage_parts_streamed.csv", index=False)
        print(f"{path.name}: {len(frames)} frames, load {os.getloadavg()[0]:.1f}")
        print(table.round(2).to_string(index=False))
        return
    table = parts(modules, frames, kw, args.reps)
    n = len(frames)
    del frames
    for tag in modules:
        table[f"{tag}_ms_per_frame"] = table[f"{tag}_ms"] / n
    table.to_csv(OUT / "vision_stage_parts.csv", index=False)
    print(f"{path.name}: {n} frames, load {os.getloadavg()[0]:.1f}")
    print(table.round(3).to_string(index=False))
    if args.parts_only:
        return
    for mod in modules.values():  # the stage untimed inside: no wrappers
        for name in PARTS:
            owner, *attrs = [mod, *name.split(".")]
            for attr in attrs[:-1]:
                owner = getattr(owner, attr, None)
            f = getattr(owner, attrs[-1], None) if owner is not None else None
            if f is not None and hasattr(f, "__wrapped__"):
                setattr(owner, attrs[-1], f.__wrapped__)
    sp = stage(modules, path, kw, args.reps)
    sp.to_csv(OUT / "vision_stage.csv", index=False)
    print(sp.median().round(3).to_string())


if __name__ == "__main__":
    main()
