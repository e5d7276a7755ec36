"""Shared scenes and scoring for the vision benchmarks (not a benchmark itself).

Clips are demo samples from ``cavrheo.synth`` (truth from ``synth.frame_truth_table``),
rendered at a chosen size and encoded either at a CRF (the demo) or at a phone-like
bitrate (iPhone slo-mo 1080p240: ~64 Mb/s H.264, ~40 Mb/s HEVC). Encoded clips are
cached under ``results/benchmarks/clips/`` so that reruns time the reading, not the
rendering.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from cavrheo import synth

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks"
CLIPS = OUT / "clips"
SEED = 20261214
PHONE_BITRATE = {"libx264": "64M", "libx265": "40M"}


def truth_of(sample: str, width_px: int, height_px: int) -> synth.SampleTruth:
    gel, rate, batch = sample.split("_")
    return synth.sample_truth(
        sample, gel, int(batch[1:]), float(rate), seed=SEED, width_px=width_px, height_px=height_px
    )


def demo_samples() -> list[str]:
    return [
        f"{gel}_{rate:04d}_b{b}"
        for gel in ("E", "VE")
        for rate in (500, 1000, 2000, 4000, 6000, 8000)
        for b in (1, 2, 3)
    ]


def clip(
    sample: str,
    *,
    width_px: int,
    height_px: int,
    codec: str = "libx264",
    crf: int | None = 16,
    bitrate: str | None = None,
) -> tuple[Path, synth.SampleTruth]:
    """Encode (once) and return the path of a sample's movie and its truth."""
    truth = truth_of(sample, width_px, height_px)
    rate_tag = f"crf{crf}" if bitrate is None else f"b{bitrate}"
    path = CLIPS / f"{sample}_{width_px}x{height_px}_{codec}_{rate_tag}.mp4"
    if path.exists():
        return path, truth
    CLIPS.mkdir(parents=True, exist_ok=True)
    synth.write_movie(
        path,
        synth.iter_sample_frames(truth),
        width_px=width_px,
        height_px=height_px,
        n_frames=truth.n_frames,
        codec=codec,
        crf=16 if crf is None else int(crf),
        bitrate=bitrate,
    )
    return path, truth


def growth_errors(frames: pd.DataFrame, truth: synth.SampleTruth) -> pd.DataFrame:
    """Per-frame errors over the growth window (onset ... last growth frame).

    Columns: frame, r_eff_rel (measured/true - 1), ar_abs (|AR - AR_true|), measured (0/1).
    """
    table = synth.frame_truth_table(truth)
    first, last = truth.onset_frame, truth.onset_frame + truth.n_growth
    ref = table[(table.frame >= first) & (table.frame <= last)].set_index("frame")
    got = frames.set_index("frame").reindex(ref.index)
    out = pd.DataFrame(
        {
            "frame": ref.index,
            "r_eff_rel": (got["r_eff_mm"] / ref["r_eff_mm"] - 1.0).to_numpy(),
            "ar_abs": (got["ar"] - ref["ar"]).abs().to_numpy(),
            "clipped_true": ref["clipped"].to_numpy(),
        }
    )
    out["measured"] = np.isfinite(out["r_eff_rel"]).astype(int)
    return out


def summarise(errors: pd.DataFrame) -> dict:
    """Median / p95 of |R_eff error| and AR error over measured frames, and coverage."""
    meas = errors[errors.measured == 1]
    rel = meas.r_eff_rel.abs()
    return {
        "n_frames": len(errors),
        "measured_fraction": float(errors.measured.mean()) if len(errors) else math.nan,
        "r_eff_median_pct": 100 * float(rel.median()) if len(meas) else math.nan,
        "r_eff_p95_pct": 100 * float(rel.quantile(0.95)) if len(meas) else math.nan,
        "ar_median": float(meas.ar_abs.median()) if len(meas) else math.nan,
        "ar_p95": float(meas.ar_abs.quantile(0.95)) if len(meas) else math.nan,
    }
