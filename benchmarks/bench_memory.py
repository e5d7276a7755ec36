"""Benchmark: peak memory of decoding and segmenting a movie against its length.

Run by hand (not by pytest), from the repository root:

    python benchmarks/bench_memory.py [--frames 1000 10000 144000] [--out results/benchmarks]
        [--stage decode segment] [--max-segment-frames N] [--scene loop held]

A 10-minute 240 fps phone movie is 144,000 frames. The movies are made cheaply: one demo
sample (640x360, a bubble growing and collapsing) is encoded once, then made into an
H.264 movie of each length (``-preset ultrafast``), so every movie holds realistic
content: ``--scene loop`` loops the clip with ffmpeg's ``-stream_loop`` (one growth and
collapse, then "collapsed" rows), ``--scene held`` repeats a mid-growth frame so that a
bubble is measured and its outline kept in every frame (the worst case). Each case runs
in a fresh Python process that does what the ``segment`` rule does (``probe``,
``segment_movie(iter_frames(...))`` streaming the frames CSV and the outlines ``.npz``
to their files), or only decodes (``--stage decode``); its peak resident set size comes
from ``os.wait4`` (the child's own ``ru_maxrss``), its CPU time likewise.

Writes ``memory.csv`` (stage, frames, peak_rss_mb, cpu_s, wall_s, frames_per_s, scene)
and ``memory.png`` (peak RSS against movie length: flat means streaming).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import imageio_ffmpeg
import pandas as pd

CHILD = """
import sys
from cavrheo.segment import segment_movie
from cavrheo.video import iter_frames, probe

movie, stage, out = sys.argv[1], sys.argv[2], sys.argv[3]
info = probe(movie, fps=240.0)
if stage == "decode":
    n = sum(1 for _ in iter_frames(movie))
else:  # what the segment rule does: frames table and outlines streamed to their files
    result = segment_movie(iter_frames(movie), fps=240.0, um_per_px=36.0, n_qc_frames=4,
                           frames_csv=out + ".csv", outlines_npz=out + ".npz")
    n = result.n_frames
print(n)
"""

# The demo clip's frame where the bubble is held in the "held" scene (mid-growth).
HOLD_FRAME = 60


def make_movies(folder: Path, lengths: list[int], scene: str = "loop") -> dict[int, Path]:
    """One demo clip made into a movie per length.

    ``loop``: the clip looped (the bubble grows and collapses once, then the tracker
    records "collapsed" rows). ``held``: the clip up to a mid-growth frame, that frame
    then repeated, so a bubble is measured and its outline kept in every frame (the
    worst case for the outlines file).
    """
    from cavrheo.synth import demo_sample_table, write_sample

    table = demo_sample_table(gels=("E",), rates_ul_min=(2000,), batches=(1,), width_px=640)
    row = table.to_dict("records")[0]
    write_sample(folder, row, seed=1, width_px=640, height_px=360)
    clip = folder / row["movie"]
    ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    movies = {}
    for n in lengths:
        path = folder / f"{scene}_{n}.mp4"
        subprocess.run(
            [
                ffmpeg,
                "-v",
                "error",
                "-y",
                *(["-stream_loop", "-1"] if scene == "loop" else []),
                "-i",
                str(clip),
                *(["-vf", f"loop=loop=-1:size=1:start={HOLD_FRAME}"] if scene == "held" else []),
                "-frames:v",
                str(n),
                "-c:v",
                "libx264",
                "-preset",
                "ultrafast",
                "-crf",
                "18",
                "-pix_fmt",
                "yuv420p",
                str(path),
            ],
            check=True,
        )
        movies[n] = path
    return movies


def measure(movie: Path, stage: str, out: str) -> dict:
    """Peak RSS and CPU of one child process decoding or segmenting ``movie``."""
    start = time.perf_counter()
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(movie), stage, str(out)], stdout=subprocess.PIPE
    )
    output = child.stdout.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    if status != 0:
        raise RuntimeError(f"{stage} of {movie} failed with status {status}")
    frames = int(output.split()[-1])
    return {
        "stage": stage,
        "frames": frames,
        "peak_rss_mb": usage.ru_maxrss / 1024.0,  # Linux: kilobytes
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "wall_s": wall,
        "frames_per_s": frames / wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, nargs="+", default=[1000, 10000, 144000])
    parser.add_argument("--stage", nargs="+", default=["decode", "segment"])
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    parser.add_argument(
        "--max-segment-frames",
        type=int,
        default=None,
        help="segment only movies up to this length (decode all): a loaded machine",
    )
    parser.add_argument("--scene", nargs="+", default=["loop"], choices=["loop", "held"])
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in args.scene:
            movies = make_movies(Path(tmp), sorted(args.frames), scene)
            for n, movie in movies.items():
                for stage in args.stage:
                    too_long = args.max_segment_frames and n > args.max_segment_frames
                    if stage == "segment" and too_long:
                        continue
                    row = measure(movie, stage, str(Path(tmp) / f"out_{scene}_{n}"))
                    row.update(scene=scene, load_1min=os.getloadavg()[0])
                    rows.append(row)
                    print(
                        f"{scene:4s} {stage:8s} {row['frames']:7d} frames: peak RSS"
                        f" {row['peak_rss_mb']:.0f} MB, CPU {row['cpu_s']:.1f} s,"
                        f" {row['frames_per_s']:.0f} frames/s wall",
                        flush=True,
                    )
                movie.unlink()
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "memory.csv", index=False)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for (scene, stage), cell in table.groupby(["scene", "stage"]):
        ax.plot(cell["frames"], cell["peak_rss_mb"], "o-", label=f"{stage} ({scene})")
    ax.set_xscale("log")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("movie length (frames, 640x360 H.264)")
    ax.set_ylabel("peak RSS (MB)")
    ax.set_title("memory against movie length (144,000 = 10 min at 240 fps)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out / "memory.png", dpi=110, metadata={"Software": None})


if __name__ == "__main__":
    main()
