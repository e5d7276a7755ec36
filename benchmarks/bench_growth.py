"""Accuracy and speed of cavrheo.growth on the demo generator's own truth draws.

For every demo sample (2 gels x 6 rates x 3 batches) and several dataset seeds, the
per-frame truth of ``cavrheo.synth`` (R_eff from the growth law, AR from the E/VE
conventions, 240 fps over the growth window) gets Gaussian noise (R: ``--r-noise`` of R;
AR: each of ``--ar-noise``) and two outlier frames, and is analysed by ``fit_growth``,
``ar_turn`` and ``gvg_min_ms``. Prints, per AR noise level, the share of samples meeting
the issue's goals (R0, R1 within 2 %, tau within 5 %, AR kind right, turn time within one
frame, t_gvg_min within half a frame), the worst errors, and the rms of the turn-time error
divided by its reported standard error (~1 when ``t_se_ms`` is honest).

    python benchmarks/bench_growth.py --seeds 5
    python benchmarks/bench_growth.py --seeds 3 --ar-noise 0.005 --gaps runs

``--gaps random`` drops 15 % of the frames at random, ``--gaps runs`` one or two runs of
2-5 frames (uneven time sampling, as undetected frames leave it).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cavrheo import aspect_turn, growth, synth

FRAME_MS = 1e3 / synth.FPS


def _gap_mask(size: int, rng: np.random.Generator, gaps: str) -> np.ndarray:
    """Frames kept: all, 85 % at random (ends kept), or all but 1-2 runs of 2-5 frames."""
    keep = np.ones(size, bool)
    if gaps == "random":
        keep[1:-1] = rng.random(size - 2) > 0.15
    elif gaps == "runs":
        for _ in range(int(rng.integers(1, 3))):
            n = int(rng.integers(2, 6))
            start = int(rng.integers(1, size - n - 1))
            keep[start : start + n] = False
    return keep


def _draw(truth: synth.SampleTruth, rng: np.random.Generator, r_noise: float, ar_noise: float):
    t = np.arange(truth.n_growth + 1) / truth.fps
    r = synth.r_eff_mm(truth, t)
    ar = synth.aspect_ratio(truth, t)
    r_obs = r + rng.normal(0.0, r_noise * r)
    ar_obs = ar + rng.normal(0.0, ar_noise, t.size)
    for series, size in ((r_obs, 0.1 * truth.r1_mm), (ar_obs, 0.08)):
        idx = rng.choice(np.arange(2, t.size), 2, replace=False)
        series[idx] += rng.choice([-1.0, 1.0], 2) * size
    return t, r_obs, ar_obs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--r-noise", type=float, default=0.003)
    parser.add_argument("--ar-noise", type=float, nargs="+", default=[0.001, 0.005, 0.01, 0.02])
    parser.add_argument(
        "--gaps", choices=["none", "random", "runs"], default="none", help="missing frames"
    )
    args = parser.parse_args()
    table = synth.demo_sample_table()
    for ar_noise in args.ar_noise:
        rows = []
        cpu = 0.0
        for seed in range(args.seeds):
            rng = np.random.default_rng([seed, 12345])
            for rec in table.itertuples():
                truth = synth.sample_truth(
                    rec.sample, rec.gel, rec.batch, rec.rate_ul_min, seed=seed
                )
                t, r, ar = _draw(truth, rng, args.r_noise, ar_noise)
                keep = _gap_mask(t.size, rng, args.gaps)
                t, r, ar = t[keep], r[keep], ar[keep]
                start = time.process_time()
                fit = growth.fit_growth(t, r)
                turn = aspect_turn.ar_turn(t, ar)
                t_gvg = growth.gvg_min_ms(fit.r0_mm, fit.r1_mm, fit.tau_ms)
                cpu += time.process_time() - start
                rows.append(
                    (
                        rec.gel,
                        fit.ok,
                        abs(fit.r0_mm / truth.r0_mm - 1),
                        abs(fit.r1_mm / truth.r1_mm - 1),
                        abs(fit.tau_ms / truth.tau_ms - 1),
                        turn.kind == truth.ar_turn_kind,
                        abs(turn.t_ms - truth.t_ar_turn_ms),
                        abs(t_gvg - truth.t_gvg_min_ms),
                        (turn.t_ms - truth.t_ar_turn_ms) / turn.t_se_ms,
                    )
                )
        gel = np.array([row[0] for row in rows])
        arr = np.array([row[1:] for row in rows], dtype=float)
        print(f"AR noise {ar_noise}: {len(rows)} samples, {1e3 * cpu / len(rows):.1f} ms CPU each")
        for g in ("E", "VE"):
            a = arr[gel == g]
            print(
                f"  {g:2s} fit ok {a[:, 0].mean():.3f} | R0<2% {np.mean(a[:, 1] < 0.02):.3f} "
                f"R1<2% {np.mean(a[:, 2] < 0.02):.3f} tau<5% {np.mean(a[:, 3] < 0.05):.3f} "
                f"(max {a[:, 1].max():.4f} {a[:, 2].max():.4f} {a[:, 3].max():.4f}) | "
                f"kind {a[:, 4].mean():.3f} turn<1fr {np.mean(a[:, 5] < FRAME_MS):.3f} "
                f"(p95 {np.nanpercentile(a[:, 5], 95):.2f} ms, max {np.nanmax(a[:, 5]):.2f}) | "
                f"gvg<0.5fr {np.mean(a[:, 6] < 0.5 * FRAME_MS):.3f} (max {a[:, 6].max():.3f} ms) | "
                f"turn z rms {np.sqrt(np.nanmean(a[:, 7] ** 2)):.2f}"
            )


if __name__ == "__main__":
    main()
