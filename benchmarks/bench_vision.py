"""Vision benchmark: accuracy of the movie stage on the demo and on hard 1080p scenes,
and its throughput against decoding alone. Run by hand, never by pytest::

    python benchmarks/bench_vision.py                 # demo (36 samples) + 1080p (3+3)
    python benchmarks/bench_vision.py --demo 6 --hard 2 --speed-reps 3
    python benchmarks/bench_vision.py --accuracy-only   (or --speed-only)
    python benchmarks/bench_vision.py --speed-only --pre-s 2   (timing clips with a lab movie's 2 s still lead-in)

Writes under results/benchmarks/:
- vision_accuracy.csv: one row per (scene set, sample): onset/collapse found vs truth,
  R_eff median/p95 |relative error| (%), AR median/p95 |error|, measured fraction.
- vision_accuracy_frames.csv: the per-frame errors behind it.
- vision_speed.csv: per clip and repetition, decode-only and decode+segment wall times
  (same file, same decoder, interleaved; the movie stage as called by default, which
  decodes ahead in a thread, and with ``prefetch=0``, decoding in the segmenter's
  thread), their ratios, and the peak traced memory of the movie stage over the first
  half and the whole clip.
- vision_accuracy.png: per-frame |R_eff error| and AR error distributions per scene set.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
import tracemalloc
from itertools import islice

import pandas as pd
from bench_vision_scenes import OUT, PHONE_BITRATE, clip, demo_samples, growth_errors, summarise

from cavrheo import segment, video

SPEED_COLS = [
    "decode_ms_per_frame",
    "movie_stage_ms_per_frame",
    "throughput_ratio",
    "throughput_ratio_no_prefetch",
    "throughput_ratio_best",
    "throughput_ratio_no_prefetch_best",
    "decode_cpu_ms_per_frame",
    "movie_stage_cpu_ms_per_frame",
    "cpu_ratio",
    "peak_mib_half",
    "peak_mib_full",
]
PREFETCH = segment.DECODE_PREFETCH_FRAMES  # segment_movie's decode-ahead of a generator
HARD = [("E_8000_b1", "VE_1000_b2", "E_2000_b3"), ("VE_4000_b1", "E_0500_b2", "VE_8000_b3")]


def scene_sets(n_demo: int, n_hard: int) -> list[tuple[str, str, dict]]:
    """(set name, sample, clip kwargs) for every clip of the run."""
    out = [
        ("demo_640_h264_crf16", s, dict(width_px=640, height_px=360, crf=16))
        for s in demo_samples()[:: max(1, 36 // max(n_demo, 1))][:n_demo]
    ]
    for codec, names in zip(("libx264", "libx265"), HARD, strict=True):
        tag = "h264" if codec == "libx264" else "hevc"
        for s in names[:n_hard]:
            kw = dict(width_px=1920, height_px=1080, codec=codec, bitrate=PHONE_BITRATE[codec])
            out.append((f"hard_1080_{tag}_{PHONE_BITRATE[codec]}", s, kw))
    return out


def accuracy(sets) -> tuple[pd.DataFrame, pd.DataFrame]:
    rows, frames = [], []
    for name, sample, kw in sets:
        path, truth = clip(sample, **kw)
        t0 = time.perf_counter()
        res = segment.segment_movie(
            video.iter_frames(path), fps=truth.fps, um_per_px=truth.um_per_px
        )
        wall = time.perf_counter() - t0
        err = growth_errors(res.frames, truth).assign(set=name, sample=sample)
        frames.append(err)
        rows.append(
            {
                "set": name,
                "sample": sample,
                "ok": res.ok,
                "onset_found": res.onset_frame,
                "onset_true": truth.onset_frame,
                "onset_exact": int(res.onset_frame == truth.onset_frame),
                "collapse_found": res.collapse_frame,
                "collapse_true": truth.collapse_frame,
                "clipped_frames_true": int(err.clipped_true.sum()),
                "wall_s": wall,
                **summarise(err),
            }
        )
        print(f"{name} {sample}: {rows[-1]}", flush=True)
    return pd.DataFrame(rows), pd.concat(frames, ignore_index=True)


def load_baseline(path: str, name: str = "segment_baseline"):
    """Another ``segment.py`` (e.g. ``git show REF:src/cavrheo/segment.py > /tmp/s.py``),
    imported under its own name, to be timed side by side with this one."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def speed(clips, reps: int, baseline=None) -> pd.DataFrame:
    rows = []
    for name, sample, kw in clips:
        path, truth = clip(sample, **kw)
        for rep in range(reps):
            # Interleaved in the same run so that load from other processes hits both.
            t0, c0 = time.perf_counter(), time.process_time()
            n = sum(1 for _ in video.iter_frames(path))
            t_decode, c_decode = time.perf_counter() - t0, time.process_time() - c0
            t0, c0 = time.perf_counter(), time.process_time()
            segment.segment_movie(video.iter_frames(path), fps=truth.fps, um_per_px=truth.um_per_px)
            t_full, c_full = time.perf_counter() - t0, time.process_time() - c0
            t0 = time.perf_counter()
            segment.segment_movie(video.iter_frames(path), fps=truth.fps,
                                  um_per_px=truth.um_per_px, prefetch=0)  # fmt: skip
            t_pre = time.perf_counter() - t0
            extra = {}
            if baseline is not None:  # the same stage with the other segment.py, interleaved
                t0, c0 = time.perf_counter(), time.process_time()
                baseline.segment_movie(video.iter_frames(path), fps=truth.fps,
                                       um_per_px=truth.um_per_px)  # fmt: skip
                t_b, c_b = time.perf_counter() - t0, time.process_time() - c0
                extra = {
                    "baseline_stage_cpu_ms_per_frame": 1e3 * c_b / n,
                    "baseline_cpu_ratio": c_decode / c_b,
                    "baseline_throughput_ratio": t_decode / t_b,
                }
            rows.append(
                {
                    "set": name,
                    "sample": sample,
                    "rep": rep,
                    "n_frames": n,
                    "decode_ms_per_frame": 1e3 * t_decode / n,
                    "movie_stage_ms_per_frame": 1e3 * t_full / n,
                    "throughput_ratio": t_decode / t_full,
                    "movie_stage_no_prefetch_ms_per_frame": 1e3 * t_pre / n,
                    "throughput_ratio_no_prefetch": t_decode / t_pre,
                    # CPU seconds of all threads: what the stage adds to decoding, much
                    # less sensitive than wall time to other processes on a shared machine.
                    "decode_cpu_ms_per_frame": 1e3 * c_decode / n,
                    "movie_stage_cpu_ms_per_frame": 1e3 * c_full / n,
                    "cpu_ratio": c_decode / c_full,
                    "load_avg_1min": os.getloadavg()[0],
                    **extra,
                }
            )
            print(rows[-1], flush=True)
        # Peak traced memory of the movie stage: half the clip vs all of it.
        peaks = []
        for n_take in (n // 2, n):
            tracemalloc.start()
            segment.segment_movie(
                islice(video.iter_frames(path), n_take), fps=truth.fps, um_per_px=truth.um_per_px
            )
            peaks.append(tracemalloc.get_traced_memory()[1] / 2**20)
            tracemalloc.stop()
        for r in rows:
            if r["sample"] == sample and r["set"] == name:
                r["peak_mib_half"], r["peak_mib_full"] = peaks
    table = pd.DataFrame(rows)
    # Best of the repetitions: the run least disturbed by other processes.
    best = table.groupby(["set", "sample"])[
        ["decode_ms_per_frame", "movie_stage_ms_per_frame", "movie_stage_no_prefetch_ms_per_frame"]
    ].transform("min")
    table["throughput_ratio_best"] = best.decode_ms_per_frame / best.movie_stage_ms_per_frame
    table["throughput_ratio_no_prefetch_best"] = (
        best.decode_ms_per_frame / best.movie_stage_no_prefetch_ms_per_frame
    )
    return table


def plot(frames: pd.DataFrame, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = list(dict.fromkeys(frames["set"]))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    meas = frames[frames.measured == 1]
    data_r = [100 * meas[meas["set"] == s].r_eff_rel.abs().to_numpy() for s in sets]
    data_a = [meas[meas["set"] == s].ar_abs.to_numpy() for s in sets]
    for ax, data, label, target in (
        (axes[0], data_r, "|R_eff error| (%)", (0.3, 1.5)),
        (axes[1], data_a, "|AR error|", (0.01, 0.03)),
    ):
        ax.boxplot(data, whis=(5, 95), showfliers=False)
        ax.set_xticks(range(1, len(sets) + 1), [s.replace("_", "\n", 2) for s in sets], fontsize=7)
        ax.set_yscale("log")
        ax.axhline(target[0], color="tab:green", ls="--", lw=1, label="median target")
        ax.axhline(target[1], color="tab:red", ls="--", lw=1, label="p95 target")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fig.suptitle("Movie stage accuracy per frame (growth window; boxes 25-75 %, whiskers 5-95 %)")
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--demo", type=int, default=36, help="demo samples (640x360 H.264)")
    parser.add_argument("--hard", type=int, default=3, help="1080p samples per codec")
    parser.add_argument("--speed-reps", type=int, default=3, help="repetitions of the timing")
    parser.add_argument("--speed-only", action="store_true", help="skip the accuracy part")
    parser.add_argument("--accuracy-only", action="store_true", help="skip the timing part")
    parser.add_argument("--pre-s", type=float, default=0.0,
                        help="timing clips: seconds of still gel before the onset, as a lab "
                             "movie records them (0: the demo's 20-40 frames)")  # fmt: skip
    parser.add_argument("--baseline", default="", metavar="SEGMENT_PY",
                        help="also time this segment.py, interleaved (before/after)")  # fmt: skip
    args = parser.parse_args()
    baseline = load_baseline(args.baseline) if args.baseline else None
    OUT.mkdir(parents=True, exist_ok=True)
    sets = scene_sets(args.demo, args.hard)
    hard = [c for c in sets if c[0].startswith("hard")]
    fast = [next(c for c in hard if "h264" in c[0]), next(c for c in hard if "hevc" in c[0])]
    if args.pre_s > 0:  # the same clips with a lab movie's still lead-in before the onset
        fast = [
            (f"{name}_pre{args.pre_s:g}s", s, {**kw, "pre_s": args.pre_s}) for name, s, kw in fast
        ]
    if args.speed_only:
        sp = speed(fast, args.speed_reps, baseline)
        sp.to_csv(OUT / "vision_speed.csv", index=False)
        cols = [c for c in [*SPEED_COLS, "baseline_stage_cpu_ms_per_frame", "baseline_cpu_ratio",
                            "baseline_throughput_ratio"] if c in sp]  # fmt: skip
        print(sp.groupby("set")[cols].median().T.to_string())
        return
    table, frames = accuracy(sets)
    table.to_csv(OUT / "vision_accuracy.csv", index=False)
    frames.to_csv(OUT / "vision_accuracy_frames.csv", index=False)
    plot(frames, OUT / "vision_accuracy.png")
    overall = []
    for name, grp in frames.groupby("set", sort=False):
        s = summarise(grp)
        s["onset_exact_fraction"] = table[table["set"] == name].onset_exact.mean()
        overall.append({"set": name, **s})
    print(pd.DataFrame(overall).to_string(index=False))
    if args.accuracy_only:
        return
    sp = speed(fast, args.speed_reps)
    sp.to_csv(OUT / "vision_speed.csv", index=False)
    print(sp.groupby("set")[SPEED_COLS].median().to_string())


if __name__ == "__main__":
    main()
