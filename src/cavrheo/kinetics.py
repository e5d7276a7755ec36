"""One sample's kinetics record: growth window, growth-law fit, AR turn and GVG minimum.

Reads a frames table (``results/frames/{sample}.csv``) and its segmentation record (the
JSON side file) and returns the flat record of ``results/kinetics/{sample}.json``. Every
``_ms`` time is on the growth clock (t = 0 at the onset frame).
"""

from __future__ import annotations

import numpy as np

from cavrheo.aspect_turn import ARTurn, ar_turn
from cavrheo.growth import fit_growth, gvg_from_data, gvg_min_ms
from cavrheo.window import frame_time_s, growth_frames, sample_growth_window

__all__ = ["sample_kinetics"]


def sample_kinetics(frames, movie: dict, options: dict) -> dict:
    """Kinetics record of one sample.

    Parameters
    ----------
    frames : pandas.DataFrame
        Frames table (contract columns ``frame``, ``time_s``, ``r_eff_mm``, ``ar``,
        ``detected``; ``quality`` when present).
    movie : dict
        Segmentation record: ``status``, ``fps``, ``onset_frame``, ``collapse_frame``.
    options : dict
        ``config["kinetics"]``: ``min_points``, ``allow_richards``, ``ar_turn_method``,
        ``ar_turn_k_sigma``, ``ar_turn_min_rise_fraction``.

    Returns
    -------
    dict
        ``status`` (``ok``, ``flagged`` or ``failed``), ``reason``, the growth window,
        :meth:`cavrheo.growth.GrowthFit.summary`, ``t_gvg_min_ms``, the AR turn
        (``ar_turn_kind``, ``t_ar_turn_ms``, ``t_ar_turn_se_ms``, ``ar_at_turn``,
        ``ar_noise_sd``, ``ar_turn_reason``, ``ar_turn_method``) and the model-free GVG
        cross-check when the window has no gaps (no frame undetected, none dropped).
    """
    meta = {"status": "ok", "reason": ""}
    span = sample_growth_window(frames, movie)
    if movie["status"] == "failed" or not span.ok:
        # A failed segmentation already carries the reason; say more only when it did not.
        reason = "" if movie["status"] == "failed" else f"no growth window: {span.reason}"
        return {"status": "failed", "reason": reason}
    window = growth_frames(frames, onset_frame=span.onset_frame, last_frame=span.last_frame)
    # growth time zero on the frames' own clock (capture slot / fps: dropped frames count)
    t0 = frame_time_s(frames, span.onset_frame, movie["fps"])
    t_s = window["time_s"].to_numpy() - t0
    r_mm, ar = window["r_eff_mm"].to_numpy(), window["ar"].to_numpy()
    meta.update(
        onset_frame=span.onset_frame,
        last_growth_frame=span.last_frame,
        collapse_time_frames=span.collapse_time_frames,
        n_growth_frames=span.last_frame - span.onset_frame + 1,
        n_fit_frames=len(window),
        growth_t0_movie_s=t0,
    )
    fit = fit_growth(
        t_s, r_mm, min_points=options["min_points"], allow_richards=options["allow_richards"]
    )
    meta.update(fit.summary())
    if not fit.ok:
        meta.update(status="flagged", reason=f"growth fit: {fit.reason}")
    if np.isfinite(fit.tau_ms):
        meta["t_gvg_min_ms"] = gvg_min_ms(fit.r0_mm, fit.r1_mm, fit.tau_ms, nu=fit.nu or 1.0)
    try:
        turn = ar_turn(
            t_s,
            ar,
            method=options["ar_turn_method"],
            k_sigma=options["ar_turn_k_sigma"],
            min_rise_fraction=options["ar_turn_min_rise_fraction"],
        )
    except (ValueError, IndexError, FloatingPointError, np.linalg.LinAlgError) as exc:
        # A series the estimator cannot handle leaves the turn empty with its reason; the
        # sample's other results stand (a bad series never fails the dynamics job).
        turn = ARTurn(False, f"AR turn estimator failed: {type(exc).__name__}: {exc}")
    meta.update(
        ar_turn_kind=turn.kind,
        t_ar_turn_ms=turn.t_ms,
        t_ar_turn_se_ms=turn.t_se_ms,
        ar_at_turn=turn.ar_at_turn,
        ar_noise_sd=turn.noise_sd,
        ar_turn_reason=turn.reason,
        ar_turn_method=turn.method,
    )
    if len(window) > 1 and np.all(np.diff(window["frame"].to_numpy()) == 1) and _even(t_s):
        gvg = gvg_from_data(t_s, r_mm)
        meta.update(t_gvg_min_data_ms=gvg.t_min_ms, gvg_data_reason=gvg.reason)
    return meta


def _even(t_s) -> bool:
    """No frame missing from the clock (a dropped frame leaves a double step)."""
    steps = np.diff(np.asarray(t_s, dtype=float))
    return bool(steps.size) and bool(
        np.all(np.abs(steps - np.median(steps)) <= 0.01 * np.median(steps))
    )
