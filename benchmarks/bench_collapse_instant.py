"""Sub-frame collapse instant: is its se honest on collapse shapes the demo does not draw?

Each family draws a growth law like the demo's (R0 1.2 mm, R1 2 mm, tau 25 ms, a 240 fps
movie ending at the last growth frame), a collapse instant uniform within the next frame
gap (the demo always draws it mid-gap), and the shrinking frames of its shape:

- ``abrupt``: the bubble is gone in the next frame (no shrinking frame);
- ``linear_1f`` / ``linear_2f`` / ``linear_4f``: a linear shrink to zero in 1, 2 (the
  demo's range) or 4 frames;
- ``exp_0.5f`` / ``exp_1f`` / ``exp_2f``: exponential shrink, time constant in frames;
- ``cosine_2f``: ``R cos(pi a / 2w)``, an accelerating shrink outside the estimator's
  shape family;
- ``blur_2f``: linear in 2 frames, each frame read at a random moment of its 1/480 s
  exposure (a blurred edge caught anywhere in its travel).

Radius noise 0.3 % per frame (the segmenter's); a frame is detected while R_eff >
0.1 mm (~3 px). The growth window is found as the pipeline finds it
(``cavrheo.window.growth_window``: a first shrinking frame within its 3 % drop counts as
growth, ``window_late``), then ``cavrheo.window.collapse_instant``; z = (estimate -
truth) / se.

    python benchmarks/bench_collapse_instant.py --draws 300

Writes results/benchmarks/collapse_instant.csv (one row per draw),
collapse_instant_summary.csv and collapse_instant.png (|error| and se per family).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo.window import collapse_instant, growth_window

OUT = Path("results/benchmarks")
FPS = 240.0
DT = 1.0 / FPS
R0, R1, TAU = 1.2, 2.0, 0.025
N_GROWTH = 30  # frames 0..30: t_last = 30 / 240 s = 5 tau
NOISE = 0.003
DETECT_MM = 0.1
EXPOSURE_FRAMES = 0.5


def growth_mm(t):
    return R0 + R1 * (1.0 - np.exp(-np.asarray(t, dtype=float) / TAU))


def shrink_mm(family: str, age_frames: np.ndarray, r_c: float) -> np.ndarray:
    a = np.asarray(age_frames, dtype=float)
    kind, _, width = family.partition("_")
    w = float(width[:-1]) if width else 1.0
    if kind == "abrupt":
        return np.zeros_like(a)
    if kind in ("linear", "blur"):
        return r_c * np.clip(1.0 - a / w, 0.0, None)
    if kind == "exp":
        return r_c * np.exp(-a / w)
    if kind == "cosine":
        return r_c * np.where(a < w, np.cos(0.5 * math.pi * np.clip(a / w, 0, 1)), 0.0)
    raise ValueError(family)


FAMILIES = ("abrupt", "linear_1f", "linear_2f", "linear_4f", "exp_0.5f", "exp_1f", "exp_2f",
            "cosine_2f", "blur_2f")  # fmt: skip


def draw(family: str, rng: np.random.Generator) -> dict:
    t_last = N_GROWTH * DT
    phase = rng.uniform(0.0, 1.0)
    t_c = t_last + phase * DT
    r_c = float(growth_mm(t_c))
    times, radii = [], []  # the frames after the true last growth frame
    for k in range(1, 12):
        t = t_last + k * DT
        read = t
        if family.startswith("blur"):
            read = t + rng.uniform(-0.5, 0.5) * EXPOSURE_FRAMES * DT
        # before the instant (the exposure can reach back across it) the growth radius
        r = (
            float(growth_mm(read))
            if read < t_c
            else float(shrink_mm(family, np.array([(read - t_c) / DT]), r_c)[0])
        )
        if r <= DETECT_MM:
            break
        times.append(t)
        radii.append(r * (1.0 + rng.normal(0.0, NOISE)))
    # The growth window as the pipeline finds it (a first shrinking frame within its 3 %
    # drop counts as growth: the gap searched is then a frame late).
    frames = np.arange(N_GROWTH + 1 + len(times) + 1)
    r_all = np.concatenate((growth_mm(frames[: N_GROWTH + 1] * DT)
                            * (1 + rng.normal(0, NOISE, N_GROWTH + 1)), radii, [np.nan]))  # fmt: skip
    span = growth_window(frames, r_all, np.isfinite(r_all), onset_frame=0,
                         collapse_frame=int(frames[-1]))  # fmt: skip
    after = slice(span.last_frame - N_GROWTH, None)
    start = time.process_time()
    est = collapse_instant(
        times[after], radii[after], t_last_s=span.last_frame * DT, frame_dt_s=DT,
        peak_radius_mm=growth_mm, radius_rel_sd=NOISE, exposure_frames=EXPOSURE_FRAMES,
    )  # fmt: skip
    cpu = time.process_time() - start
    return {
        "family": family,
        "phase": phase,
        "window_late": span.last_frame > N_GROWTH,
        "n_frames": est.n_frames,
        "method": est.method,
        "error_ms": 1e3 * (est.t_s - t_c),
        "se_ms": 1e3 * est.se_s,
        "z": (est.t_s - t_c) / est.se_s,
        "midpoint_error_ms": 1e3 * (est.t_mid_s - t_c),
        "cpu_ms": 1e3 * cpu,
    }


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for family, cell in table.groupby("family", sort=False):
        rows.append(
            {
                "family": family,
                "n": len(cell),
                "shrink_frames_median": cell["n_frames"].median(),
                "fraction_sub_frame": (cell["method"] == "shrink").mean(),
                "fraction_window_late": cell["window_late"].mean(),
                "error_rms_ms": float(np.sqrt(np.mean(cell["error_ms"] ** 2))),
                "se_rms_ms": float(np.sqrt(np.mean(cell["se_ms"] ** 2))),
                "z_rms": float(np.sqrt(np.mean(cell["z"] ** 2))),
                "z_abs_p95": cell["z"].abs().quantile(0.95),
                "midpoint_error_rms_ms": float(np.sqrt(np.mean(cell["midpoint_error_ms"] ** 2))),
                "cpu_ms_median": cell["cpu_ms"].median(),
            }
        )
    return pd.DataFrame(rows)


def chart(table: pd.DataFrame, summary: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cavrheo.io import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    x = np.arange(len(summary))
    axes[0].bar(x - 0.2, summary["error_rms_ms"], 0.4, label="rms error (estimate)")
    axes[0].bar(x + 0.2, summary["se_rms_ms"], 0.4, label="rms stated se")
    axes[0].axhline(1e3 * DT / math.sqrt(12), color="k", ls="--", lw=0.8,
                    label="frame prior sd (1.2 ms)")  # fmt: skip
    axes[0].set_xticks(x, summary["family"], rotation=35, ha="right", fontsize=8)
    axes[0].set_ylabel("collapse instant (ms)")
    axes[0].legend(fontsize=8)
    axes[1].bar(x, summary["z_rms"])
    axes[1].axhline(1.0, color="k", ls="--", lw=0.8)
    axes[1].set_xticks(x, summary["family"], rotation=35, ha="right", fontsize=8)
    axes[1].set_ylabel("z rms (1 = honest se)")
    fig.suptitle(f"Sub-frame collapse instant, {len(table)} draws, 240 fps, 0.3 % radius noise")
    fig.tight_layout()
    save_figure(fig, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=300, help="draws per family")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(11)
    table = pd.DataFrame([draw(f, rng) for f in FAMILIES for _ in range(args.draws)])
    table.to_csv(OUT / "collapse_instant.csv", index=False)
    summary = summarise(table)
    summary.to_csv(OUT / "collapse_instant_summary.csv", index=False)
    chart(table, summary, OUT / "collapse_instant.png")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(summary.round(3).to_string(index=False))


if __name__ == "__main__":
    main()
