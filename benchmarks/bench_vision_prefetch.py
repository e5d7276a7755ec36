"""The movie stage with and without decoding ahead in a thread, against decoding alone,
interleaved on one clip (the workflow's choice: cavrheo.segment.DECODE_PREFETCH_FRAMES,
which ``segment_movie`` applies to any generator of frames). Run by hand, never by pytest::

    python benchmarks/bench_vision_prefetch.py CLIP [--reps 30]
    python benchmarks/bench_vision_prefetch.py CLIP --variants 0,4,4:si0.5,4:tc6,4:nice5
    python benchmarks/bench_vision_prefetch.py CLIP --reps 40 --wait-quiet-s 3000
    python benchmarks/bench_vision_prefetch.py CLIP --variants 4,4:base --baseline /tmp/s0.py

A variant is a prefetch depth (0: decoded in the segmenter's thread), optionally with
``:siMS``, the interpreter's thread switch interval (``sys.setswitchinterval``, ms; 5 by
default) while the stage runs: how long the decoding thread may wait for the GIL while
the segmenter holds it, ``:tcN``, FFmpeg's decoder threads (decoding alone of the
pair too; default: automatic, cores + 1), and ``:niceN``, the segmenter measuring in a
thread N nice levels below the decoder's (``segment_movie(segmenter_nice=N)``), and
``:base``, the segmenter of another ``segment.py`` (``--baseline``: before and after a
change, interleaved in one run), and ``:trSPEC``, the segment option ``transfer`` (e.g.
``:tr1.35``, the untagged default's power curve, against the linear path ``segment_movie``
takes on frames without a file). ``--wait-quiet-s`` times a pair only when the
rest of the machine has been idle for a second (a shared machine's quiet moments). Prints, per variant, the median and IQR of (decode-only wall
time) / (movie stage wall time) and of the same ratio of process CPU times, each
movie-stage run timed right after its own decode-only run, over all repetitions and
over the quiet ones (the rest of the machine idle meanwhile, from /proc/stat: on a
shared machine only those measure the overlap of decoding and segmenting). Writes
results/benchmarks/vision_prefetch.csv (one row per variant and repetition) and
vision_prefetch.png (the ratios per variant; ``--out`` renames both). Clips:
results/benchmarks/clips/ (made by ``bench_vision.py --speed-only``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import pandas as pd

from cavrheo import segment, video

AHEAD = segment.DECODE_PREFETCH_FRAMES
OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"


def _busy_jiffies() -> tuple[int, int]:
    """(busy, total) CPU jiffies of the whole machine since boot (Linux /proc/stat)."""
    try:
        with open("/proc/stat") as handle:
            values = [int(v) for v in handle.readline().split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    idle = values[3] + (values[4] if len(values) > 4 else 0)  # idle + iowait
    return sum(values) - idle, sum(values)


def _others_cores(seconds: float) -> float:
    """Cores the rest of the machine keeps busy, sampled over ``seconds`` (this process
    idle meanwhile)."""
    busy0, _ = _busy_jiffies()
    time.sleep(seconds)
    busy1, _ = _busy_jiffies()
    return (busy1 - busy0) / os.sysconf("SC_CLK_TCK") / seconds


def _decode(path: str, thread_count: int) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in video.iter_frames(path, gray=True, thread_count=thread_count):
        pass
    return time.perf_counter() - t0, time.process_time() - c0


def _stage(path: str, variant: dict, um_per_px: float, base=None) -> tuple[float, float]:
    seg = base if variant["base"] else segment
    old = sys.getswitchinterval()
    t0, c0 = time.perf_counter(), time.process_time()
    if variant["si"] is not None:
        sys.setswitchinterval(variant["si"])
    try:
        frames = video.iter_frames(path, gray=True, thread_count=variant["tc"])
        extra = {} if variant["tr"] is None else {"transfer": variant["tr"]}
        seg.segment_movie(frames, fps=240.0, um_per_px=um_per_px, prefetch=variant["depth"],
                          segmenter_nice=variant["nice"], **extra)  # fmt: skip
    finally:
        sys.setswitchinterval(old)
    return time.perf_counter() - t0, time.process_time() - c0


def _parse(spec: str) -> dict:
    """``DEPTH[:siMS][:tcN][:niceN][:base][:trSPEC]``: prefetch depth, switch interval (ms),
    decoder threads, the segmenter thread's lower priority, the baseline's segmenter, the
    segment option ``transfer`` (e.g. ``tr1.35``, ``trbt709``; default: ``auto``, which
    ``segment_movie`` reads as linear)."""
    depth, *opts = spec.split(":")
    out = {"depth": int(depth), "si": None, "tc": 0, "nice": 0, "base": False, "tr": None}
    for opt in opts:
        if opt == "base":
            out["base"] = True
        elif opt.startswith("tr"):
            out["tr"] = opt[2:]
        elif opt.startswith("si"):
            out["si"] = float(opt[2:]) * 1e-3
        elif opt.startswith("tc"):
            out["tc"] = int(opt[2:])
        elif opt.startswith("nice"):
            out["nice"] = int(opt[4:])
        else:
            raise ValueError(f"unknown variant option {opt!r} in {spec!r}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip")
    parser.add_argument("--reps", type=int, default=30)
    parser.add_argument("--variants", default=f"0,{AHEAD}",
                        help="comma-separated DEPTH[:siMS] (default: 0 and the workflow's)")  # fmt: skip
    parser.add_argument("--out", default="vision_prefetch.csv", help="CSV name")
    parser.add_argument("--wait-quiet-s", type=float, default=0.0,
                        help="time each pair only when the rest of the machine is quiet, "
                             "waiting for such moments for at most this long (s)")  # fmt: skip
    parser.add_argument("--um-per-px", type=float, default=12.0, help="the clip's scale")
    parser.add_argument("--baseline", default="", metavar="SEGMENT_PY",
                        help="the segment.py of the :base variants")  # fmt: skip
    parser.add_argument("--quiet-cores", type=float, default=0.1,
                        help="a pair counts as quiet when the rest of the machine used at "
                             "most this many cores meanwhile (/proc/stat)")  # fmt: skip
    args = parser.parse_args()
    variants = args.variants.split(",")
    parsed = {spec: _parse(spec) for spec in variants}
    base = None
    if any(v["base"] for v in parsed.values()):
        if not args.baseline:
            parser.error("a :base variant needs --baseline SEGMENT_PY")
        from bench_vision import load_baseline

        base = load_baseline(args.baseline)
    _decode(args.clip, 0)  # warm the file cache and the imports
    rows = []
    deadline = time.time() + args.wait_quiet_s
    for rep in range(args.reps):
        k = rep % len(variants)  # each first in turn
        for spec in variants[k:] + variants[:k]:
            while args.wait_quiet_s and time.time() < deadline:
                if _others_cores(1.0) <= args.quiet_cores:
                    break
                time.sleep(4.0)  # the machine is busy: wait for a quiet moment
            if args.wait_quiet_s and time.time() >= deadline:
                break
            busy0, mine0 = _busy_jiffies()[0], time.process_time()
            wall_d, cpu_d = _decode(args.clip, parsed[spec]["tc"])
            wall_s, cpu_s = _stage(args.clip, parsed[spec], args.um_per_px, base)
            busy1, mine1 = _busy_jiffies()[0], time.process_time()
            # CPU the rest of the machine used meanwhile, in cores (0: a quiet machine).
            ticks = os.sysconf("SC_CLK_TCK")
            others = ((busy1 - busy0) / ticks - (mine1 - mine0)) / (wall_d + wall_s)
            rows.append({"variant": spec, "rep": rep, "decode_wall_s": wall_d,
                         "decode_cpu_s": cpu_d, "stage_wall_s": wall_s, "stage_cpu_s": cpu_s,
                         "wall_ratio": wall_d / wall_s, "cpu_ratio": cpu_d / cpu_s,
                         "others_cores": others,
                         "load_avg_1min": os.getloadavg()[0]})  # fmt: skip
        OUT.mkdir(parents=True, exist_ok=True)
        pd.DataFrame(rows).to_csv(OUT / args.out, index=False)  # so far (long runs)
    table = pd.DataFrame(rows)
    loads = table.load_avg_1min
    print(f"{Path(args.clip).name}: load {loads.min():.1f}-{loads.max():.1f}")
    quiet = table[table.others_cores <= args.quiet_cores]
    print(f"{len(quiet)} of {len(table)} pairs quiet (others <= {args.quiet_cores} cores)")
    for name, sel in (("all", table), ("quiet", quiet)):
        print(f"-- {name} repetitions")
        _summary(sel, variants)
    plot(table, variants, args.quiet_cores, OUT / Path(args.out).with_suffix(".png").name)


def plot(table: pd.DataFrame, variants: list[str], quiet_cores: float, path: Path) -> None:
    """Wall and CPU ratios per variant (boxes 25-75 %, whiskers 5-95 %): all repetitions,
    and the quiet ones where there are any; the goal (0.85) and this branch's aim (0.93)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    quiet = table[table.others_cores <= quiet_cores]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, col in zip(axes, ("wall_ratio", "cpu_ratio"), strict=True):
        data, labels = [], []
        for spec in variants:
            for name, sel in (("all", table), ("quiet", quiet)):
                values = sel.loc[sel.variant == spec, col].to_numpy()
                if len(values) >= 2:
                    data.append(values)
                    labels.append(f"{spec}\n{name} ({len(values)})")
        ax.boxplot(data, whis=(5, 95), showfliers=False)
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
        ax.axhline(0.85, color="tab:red", ls="--", lw=1, label="goal 0.85")
        ax.axhline(0.93, color="tab:green", ls="--", lw=1, label="aim 0.93")
        ax.set_title(col.replace("_", " ") + " (decoding alone / movie stage)", fontsize=9)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("ratio")
    fig.suptitle(
        "Movie stage against decoding alone, by prefetch variant (DEPTH[:siMS][:tcN][:niceN])"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)


def _summary(table: pd.DataFrame, variants: list[str]) -> None:
    for spec in variants:
        sub = table[table.variant == spec]
        if len(sub) < 2:
            print(f"prefetch {spec}: {len(sub)} repetitions")
            continue
        parts = []
        for col in ("wall_ratio", "cpu_ratio"):
            q = statistics.quantiles(sub[col], n=4)
            parts.append(f"{col} median {sub[col].median():.3f} (IQR {q[0]:.3f}-{q[2]:.3f})")
        print(f"prefetch {spec}: n {len(sub)}, " + ", ".join(parts))


if __name__ == "__main__":
    main()
