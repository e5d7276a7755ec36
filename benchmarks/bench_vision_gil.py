"""How long a second thread waits for the GIL while the segmenter runs (the decoding
thread of ``segment_movie`` needs it a few times a frame, between FFmpeg's calls).
Run by hand, never by pytest::

    python benchmarks/bench_vision_gil.py [--reps 3] [--switch-ms 5,0.5,0.1]

A probe thread times ``time.sleep(0)`` (release and re-acquire the GIL) every 0.5 ms
while the main thread either sleeps (the probe's own cost: a system call) or runs
``segment_movie`` on the pre-decoded growth-heavy 1080p H.264 clip, for each switch
interval (``sys.setswitchinterval``: after it a waiting thread forces the holder to let
go). Prints the median, 90th percentile and largest wait per setting and writes
results/benchmarks/vision_gil.csv. On a loaded machine the waits include the time the
probe waits for a core.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time

import numpy as np
import pandas as pd
from bench_vision_scenes import OUT, PHONE_BITRATE, clip

from cavrheo import segment, video


def _probe(stop: threading.Event, waits: list) -> None:
    while not stop.is_set():
        t0 = time.perf_counter()
        time.sleep(0)
        waits.append(time.perf_counter() - t0)
        time.sleep(0.0005)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--switch-ms", default="5,0.5,0.1")
    args = parser.parse_args()
    path, truth = clip("E_8000_b1", width_px=1920, height_px=1080, codec="libx264",
                       bitrate=PHONE_BITRATE["libx264"])  # fmt: skip
    frames = list(video.iter_frames(path))
    kw = dict(fps=truth.fps, um_per_px=truth.um_per_px)
    old = sys.getswitchinterval()
    rows = []
    for rep in range(args.reps):
        for switch_ms in (float(v) for v in args.switch_ms.split(",")):
            for work in ("idle", "segment_movie"):
                waits, stop = [], threading.Event()
                sys.setswitchinterval(switch_ms * 1e-3)
                thread = threading.Thread(target=_probe, args=(stop, waits))
                thread.start()
                try:
                    if work == "idle":
                        time.sleep(0.12)
                    else:
                        segment.segment_movie(iter(frames), **kw)
                finally:
                    stop.set()
                    thread.join()
                    sys.setswitchinterval(old)
                ms = 1e3 * np.array(waits)
                rows.append({"rep": rep, "switch_ms": switch_ms, "main": work,
                             "n_probes": len(ms), "wait_median_ms": np.median(ms),
                             "wait_p90_ms": np.percentile(ms, 90), "wait_max_ms": ms.max(),
                             "load_avg_1min": os.getloadavg()[0]})  # fmt: skip
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "vision_gil.csv", index=False)
    print(f"load {table.load_avg_1min.min():.1f}-{table.load_avg_1min.max():.1f}")
    cols = ["n_probes", "wait_median_ms", "wait_p90_ms", "wait_max_ms"]
    print(table.groupby(["switch_ms", "main"])[cols].median().round(3).to_string())


if __name__ == "__main__":
    main()
