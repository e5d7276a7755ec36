"""Shared scenes and scoring for the vision benchmarks (not a benchmark itself).

Clips are demo samples from ``cavrheo.synth`` (truth from ``synth.frame_truth_table``),
rendered at a chosen size and encoded either at a CRF (the demo) or at a phone-like
bitrate (iPhone slo-mo 1080p240: ~64 Mb/s H.264, ~40 Mb/s HEVC). Encoded clips are
cached under ``results/benchmarks/clips/`` so that reruns time the reading, not the
rendering.
"""

from __future__ import annotations

import dataclasses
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
    pre_s: float = 0.0,
    lead_in_frames: int = 0,
) -> tuple[Path, synth.SampleTruth]:
    """Encode (once) and return the path of a sample's movie and its truth.

    ``pre_s``: seconds recorded before the onset (0: the demo's 20-40 frames). A lab
    movie starts before the pump, so seconds of still gel precede the bubble.
    ``lead_in_frames``: the same as a frame count (overrides ``pre_s``; e.g. 480 = 2 s at
    240 fps): still gel, the needle and fresh sensor noise in every frame, then the
    sample's growth.
    """
    truth = truth_of(sample, width_px, height_px)
    pre_tag = ""
    if lead_in_frames > 0 or pre_s > 0:
        n_pre = int(lead_in_frames) if lead_in_frames > 0 else round(pre_s * truth.fps)
        truth = dataclasses.replace(truth, n_pre=n_pre)
        pre_tag = f"_pre{n_pre}"
    rate_tag = f"crf{crf}" if bitrate is None else f"b{bitrate}"
    path = CLIPS / f"{sample}_{width_px}x{height_px}_{codec}_{rate_tag}{pre_tag}.mp4"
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


# --- Scene families the demo does not make (issue 9, goal 6) -------------------------
# family -> (severity values, first = the easy end). Each point is a demo-like movie
# (``synth.sample_truth(variant=...)``) with one factor changed from a smooth, plain scene.
FAMILIES: dict[str, list[float]] = {
    "roughness_rms_pct": [0.0, 0.4, 0.8, 1.2, 1.6, 2.0],  # % of the radius, modes 3-20
    "lobe_amplitude_pct": [0.0, 3.0, 6.0, 10.0, 15.0, 20.0],  # 4 lobes, % of the radius
    "penny_ar": [1.0, 2.0, 4.0, 8.0, 12.0],  # 1: face-on (faint disc); > 1: edge-on lens
    "interior_cracks": [0.0, 3.0, 6.0, 12.0, 24.0],  # crack lines (+ 2 specks per crack)
    "occlusion_pct": [0.0, 5.0, 10.0, 20.0, 30.0],  # % of the peak outline behind a disc
    "rebound_pct": [0.0, 20.0, 40.0, 60.0, 80.0],  # rebound peak R_eff, % of the peak
    "flash_gain": [1.0, 1.1, 1.2, 1.4, 1.8],  # every 7th frame that much brighter
    "rim_level": [0.32, 0.5, 0.7, 0.8, 0.9, 0.93, 0.95],  # rim transmission (contrast 1 - level)
    "speckle_pct": [0.0, 2.0, 5.0, 10.0, 20.0],  # static speckle, relative sd
    "dust": [0.0, 30.0, 100.0, 300.0, 1000.0],  # small static dark discs in the frame
    "diameter_over_height": [0.5, 0.9, 1.5, 2.5, 4.0],  # 512x128 strip, no needle
    "remnant_branches": [0.0, 2.0, 4.0, 8.0, 16.0],  # crack-like remnants after collapse
}
FAMILY_SAMPLES = ["E_2000_b1", "VE_4000_b2", "E_8000_b3", "VE_1000_b1"]


def family_truth(family: str, value: float, rep: int) -> synth.SampleTruth:
    """The truth of one movie of a family at one severity (``rep`` picks the sample)."""
    sample = FAMILY_SAMPLES[rep % len(FAMILY_SAMPLES)]
    gel, rate, batch = sample.split("_")
    V = synth.SceneVariant
    variant = {
        "roughness_rms_pct": lambda v: V(roughness_rms=v / 100),
        "lobe_amplitude_pct": lambda v: V(lobes=4, lobe_amplitude=v / 100),
        "penny_ar": lambda v: (
            V(ar_fixed=1.02, rim_level=0.75, centre_level=0.85)
            if v <= 1
            else V(tip_exponent=1.0, ar_fixed=v)
        ),
        "interior_cracks": lambda v: V(n_cracks=int(v), n_specks=2 * int(v)),
        "occlusion_pct": lambda v: V(occlusion=v / 100),
        "rebound_pct": lambda v: V(rebound_fraction=v / 100),
        "flash_gain": lambda v: V(flash_every=7 if v > 1 else 0, flash_gain=v),
        "rim_level": lambda v: V(rim_level=v),
        "speckle_pct": lambda v: V(speckle_contrast=v / 100),
        "dust": lambda v: V(n_dust=int(v)),
        "diameter_over_height": lambda v: V(ar_fixed=1.05, needle=False),
        "remnant_branches": lambda v: V(n_remnants=int(v)),
    }[family](value)
    kw = dict(seed=SEED + 1000 * rep, variant=variant)
    if family == "diameter_over_height":
        kw.update(width_px=512, height_px=128)
    truth = synth.sample_truth(sample, gel, int(batch[1:]), float(rate), **kw)
    if family == "penny_ar" and value > 1:  # scale: peak semi-major axis = 0.3 x width
        a_px = synth.ellipse_at(truth, truth.growth_window_s).a_px
        kw["um_per_px"] = truth.um_per_px * a_px / (0.3 * truth.width_px)
        truth = synth.sample_truth(sample, gel, int(batch[1:]), float(rate), **kw)
    if family == "diameter_over_height":  # peak diameter = value x frame height
        r_mm = float(synth.r_eff_mm(truth, truth.growth_window_s))
        kw["um_per_px"] = 2e3 * r_mm / (value * truth.height_px)
        truth = synth.sample_truth(sample, gel, int(batch[1:]), float(rate), **kw)
    return truth
