"""One synthetic experiment through the pressure, clock and growth stages, for the
rheometry tests and benchmark (no movie is rendered).

The demo generator (:mod:`cavrheo.synth`) draws a sample's truth and its Arduino log;
the frames are the generator's per-frame truth with multiplicative radius noise (the
segmenter's ~0.3 % per frame, the default) and additive AR noise. The log goes through
:func:`cavrheo.pressure.analyse_log`, the clocks through
:func:`cavrheo.alignment.align_clocks` by the collapse, the radius through
:func:`cavrheo.growth.fit_growth`: exactly the stage functions the workflow calls, so
:func:`cavrheo.rheometry.analyse_sample` sees what it sees in a run, minus segmentation.
"""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np
import pandas as pd

__all__ = ["DEMO_GELS", "simulate_experiment"]

# The config's gel entries (config/config.yaml), which the demo's truths are drawn around.
DEMO_GELS = {
    "E": {
        "youngs_modulus_kpa": 12.58,
        "c10_kpa": 2.095,
        "viscosity_pa_s": 6.0,
        "surface_tension_n_m": 0.072,
        "density_kg_m3": 1000.0,
        "prony": {"g1": 0.14, "g2": 0.19, "tau1_min": 9.8, "tau2_min": 133.1},
    },
    "VE": {
        "youngs_modulus_kpa": 13.09,
        "c10_kpa": 1.98,
        "viscosity_pa_s": 9.0,
        "surface_tension_n_m": 0.072,
        "density_kg_m3": 1000.0,
        "prony": {"g1": 0.19, "g2": 0.21, "tau1_min": 9.4, "tau2_min": 90.4},
    },
}


def simulate_experiment(
    sample: str,
    gel: str,
    batch: int,
    rate_ul_min: float,
    *,
    seed: int,
    pressure_model: str = "balance",
    r_noise: float = 0.003,
    ar_noise: float = 0.001,
) -> tuple[dict, object]:
    """Inputs of :func:`cavrheo.rheometry.analyse_sample` for one synthetic experiment.

    Returns
    -------
    inputs : dict
        ``pressure_table``, ``pressure_meta``, ``kinetics``, ``align``, ``frames``,
        ``mechanics_table`` (empty) and ``gel``.
    truth : cavrheo.synth.SampleTruth
    """
    from cavrheo.alignment import align_clocks
    from cavrheo.synth.dataset import sample_truth

    truth = sample_truth(sample, gel, batch, rate_ul_min, seed=seed, pressure_model=pressure_model)
    res, pressure_meta = _pressure_stage(truth, seed)
    frames = _noisy_frames(truth, seed, rate_ul_min, batch, r_noise, ar_noise)
    span, kinetics = _growth_stage(frames, truth)
    alignment = align_clocks(
        res.t_collapse_s,
        span.collapse_time_frames / truth.fps,
        pressure_dt_s=1.0 / res.sample_rate_hz,
        frame_dt_s=1.0 / truth.fps,
    )
    inputs = {
        "pressure_table": res.table,
        "pressure_meta": pressure_meta,
        "kinetics": kinetics,
        "align": {
            "offset_s": alignment.offset_s if math.isfinite(alignment.offset_s) else None,
            "offset_se_s": alignment.offset_se_s,
            "method": alignment.method,
            "t_collapse_movie_s": span.collapse_time_frames / truth.fps,
        },
        "frames": frames,
        "mechanics_table": pd.DataFrame(),
        "gel": DEMO_GELS[gel],
    }
    return inputs, truth


def _pressure_stage(truth, seed: int) -> tuple[object, dict]:
    """The sample's Arduino log through :func:`cavrheo.pressure.analyse_log`: the
    result and its side-JSON numbers."""
    from cavrheo.pressure import analyse_log
    from cavrheo.synth.dataset import sample_log
    from cavrheo.synth.pressure import DEMO_CALIBRATION

    log = sample_log(truth, seed=seed)
    fd, path = tempfile.mkstemp(suffix=".txt")
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(log)
        res = analyse_log(path, calibration=DEMO_CALIBRATION)
    finally:
        os.unlink(path)
    pressure_meta = {
        "pc_kpa": res.pc_kpa,
        "pc_se_kpa": res.pc_se_kpa,
        "noise_sd_kpa": res.noise_sd_kpa,
        "t_collapse_s": res.t_collapse_s,
        "t_collapse_se_s": res.t_collapse_se_s,
        "t_collapse_times": res.t_collapse_times,
        "sample_rate_hz": res.sample_rate_hz,
    }
    return res, pressure_meta


def _noisy_frames(
    truth, seed: int, rate_ul_min: float, batch: int, r_noise: float, ar_noise: float
) -> pd.DataFrame:
    """The per-frame truth with multiplicative radius noise and additive AR noise."""
    from cavrheo.synth.dataset import frame_truth_table

    frames = frame_truth_table(truth)
    rng = np.random.default_rng([seed, 7, int(rate_ul_min), batch])
    det = frames["detected"] == 1
    frames.loc[det, "r_eff_mm"] *= 1.0 + rng.normal(0.0, r_noise, int(det.sum()))
    frames.loc[det, "ar"] = np.maximum(
        frames.loc[det, "ar"] + rng.normal(0, ar_noise, det.sum()), 1
    )
    return frames


def _growth_stage(frames: pd.DataFrame, truth) -> tuple[object, dict]:
    """The growth window and :func:`cavrheo.growth.fit_growth` on it: the window span
    and the kinetics side-JSON numbers."""
    from cavrheo.growth import fit_growth
    from cavrheo.window import growth_frames, sample_growth_window

    movie = {"onset_frame": truth.onset_frame, "collapse_frame": truth.collapse_frame}
    span = sample_growth_window(frames, movie)
    window = growth_frames(frames, onset_frame=span.onset_frame, last_frame=span.last_frame)
    t0 = span.onset_frame / truth.fps
    fit = fit_growth(window["time_s"].to_numpy() - t0, window["r_eff_mm"].to_numpy())
    kinetics = {
        "r0_mm": fit.r0_mm,
        "r1_mm": fit.r1_mm,
        "tau_ms": fit.tau_ms,
        "nu": fit.nu,
        "n_growth_frames": span.last_frame - span.onset_frame + 1,
        "growth_t0_movie_s": t0,
        "onset_frame": span.onset_frame,
        "last_growth_frame": span.last_frame,
    }
    return span, kinetics
