"""cavrheo.kinetics.sample_kinetics on the demo generator's per-frame truth (no movie)."""

import numpy as np

from cavrheo import synth
from cavrheo.kinetics import sample_kinetics

OPTIONS = {
    "min_points": 8,
    "allow_richards": True,
    "ar_turn_method": "split_cubic",
    "ar_turn_k_sigma": 3.0,
    "ar_turn_min_rise_fraction": 0.05,
}


def _movie(truth, status="ok"):
    return {
        "status": status,
        "fps": truth.fps,
        "onset_frame": truth.onset_frame,
        "collapse_frame": truth.collapse_frame,
    }


def test_sample_kinetics_recovers_truth_with_gaps():
    """Growth constants and the AR turn from the frame truth, 3 frames undetected."""
    for gel, kind in (("E", "minimum"), ("VE", "plateau")):
        truth = synth.sample_truth(f"{gel}_1000_b1", gel, 1, 1000.0, seed=3)
        frames = synth.frame_truth_table(truth)
        rng = np.random.default_rng(1)
        growth = frames.index[frames["phase"] == "growth"]
        frames["ar"] = frames["ar"] + rng.normal(0.0, 0.001, len(frames))
        missing = growth[[5, 6, 12]]
        frames.loc[missing, ["detected", "r_eff_mm", "ar"]] = [0, np.nan, np.nan]
        meta = sample_kinetics(frames, _movie(truth), OPTIONS)
        assert meta["status"] == "ok", meta["reason"]
        assert abs(meta["r0_mm"] / truth.r0_mm - 1) < 0.02
        assert abs(meta["tau_ms"] / truth.tau_ms - 1) < 0.05
        assert meta["ar_turn_kind"] == kind
        assert abs(meta["t_ar_turn_ms"] - truth.t_ar_turn_ms) < 1e3 / truth.fps
        assert "t_gvg_min_data_ms" not in meta  # gaps: no model-free GVG


def test_sample_kinetics_failed_segmentation_keeps_its_reason():
    truth = synth.sample_truth("E_1000_b1", "E", 1, 1000.0, seed=3)
    frames = synth.frame_truth_table(truth)
    meta = sample_kinetics(frames, _movie(truth, status="failed"), OPTIONS)
    assert meta == {"status": "failed", "reason": ""}
