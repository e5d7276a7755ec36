"""How often does ``video.capture_slots`` place frames right from their stamps?

Random stamp sequences made from known capture slots: movies of 10-3000 frames, a frame
step of 1-512 ticks (1.25 and 2.5: QuickTime's 1/600 s ticks at 480 and 240 fps; 20.02:
29.97 fps; 64: ffmpeg's mp4 at 240 fps; 375: 1/90000 s), random drops (0-10 % of the
frames), a jitter of the capture times (0-0.3 frame; 0.3 without drops, as redteam3's VFR
movie), stamps rounded or truncated to the tick. Each case is right (the true slots),
index (fell back, with a reason) or WRONG (slots from the stamps that are not the true
ones). ``feasible``: jitter + rounding error below half a step (a grid exists on which
every stamp rounds to its slot). Writes results/benchmarks/clock_stamps.csv.

    python benchmarks/bench_clock_stamps.py [--cases 2000] [--seed 2]
"""

from __future__ import annotations

import argparse
from collections import Counter
from fractions import Fraction
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.video import capture_slots

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"
STEPS = (1.0, 1.25, 2.0, 2.5, 5.0, 20.02, 64.0, 100.1, 375.0, 512.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    for _ in range(args.cases):
        n = int(rng.integers(10, 3000))
        d = float(rng.choice(STEPS))
        jitter = float(rng.choice([0.0, 0.05, 0.1, 0.3]))
        frac = 0.0 if jitter == 0.3 else float(rng.choice([0.0, 0.01, 0.05, 0.1]))
        drop = rng.random(n) < frac
        drop[0] = False
        slots = np.flatnonzero(~drop)
        rounding = str(rng.choice(["round", "floor"]))
        t = (slots + jitter * np.sin(1.7 * slots + rng.uniform(0, 6))) * d + 1000
        stamps = np.round(t) if rounding == "round" else np.floor(t)
        clock = capture_slots(stamps.astype(int).tolist(), Fraction(1, 600))
        right = clock.source == "pts" and np.array_equal(clock.slots, slots - slots[0])
        outcome = "right" if right else ("WRONG" if clock.source == "pts" else "index")
        q = (0.5 if rounding == "round" else 1.0) / d
        rows.append({"n": n, "ticks_per_frame": d, "jitter_frames": jitter, "drop_fraction": frac,
                     "rounding": rounding, "feasible": jitter + q < 0.5, "outcome": outcome,
                     "reason": clock.reason})  # fmt: skip
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    table.to_csv(OUT / "clock_stamps.csv", index=False)
    for feasible in (True, False):
        part = table[table.feasible == feasible]
        print(f"feasible={feasible}: {len(part)} cases", dict(Counter(part.outcome)))
    by = table[table.feasible].groupby(["ticks_per_frame", "jitter_frames"]).outcome
    print(by.value_counts().unstack(fill_value=0).to_string())


if __name__ == "__main__":
    main()
