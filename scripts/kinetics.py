"""Growth-law fit, AR turn and GVG minimum of one sample's R_eff/AR series."""

import numpy as np
import pandas as pd

from cavrheo import plots
from cavrheo.growth import ar_turn, fit_growth, growth_law_mm, gvg_from_data, gvg_min_ms
from cavrheo.io import open_log, read_json, save_figure, write_json
from cavrheo.window import growth_window

log = open_log(snakemake.log[0], "kinetics")
frames = pd.read_csv(snakemake.input.frames)
movie = read_json(snakemake.input.frames_meta)
options = snakemake.params.options
meta = {"status": "ok", "reason": ""}
t_ms = r_mm = ar = np.empty(0)
fit_record, turn_record, model_ms, model_mm = {}, {}, None, None

span = growth_window(
    frames["frame"], frames["r_eff_mm"], frames["detected"],
    onset_frame=movie.get("onset_frame"), collapse_frame=movie.get("collapse_frame"),
)
if movie["status"] == "failed" or not span.ok:
    meta.update(status="failed", reason=f"no growth window: {span.reason or movie['reason']}")
else:
    onset = span.onset_frame
    in_window = (frames["frame"] >= onset) & (frames["frame"] <= span.last_frame)
    window = frames[in_window & (frames["detected"] == 1)]
    meta.update(last_growth_frame=span.last_frame, collapse_time_frames=span.collapse_time_frames)
    if "quality" in window:
        # Clipped outlines understate R_eff and unsure frames are past the segmenter's
        # break point: neither enters the fits.
        usable = window["quality"] == "ok"
        meta["n_frames_excluded"] = int((~usable).sum())
        window = window[usable]
    t0 = onset / movie["fps"]
    t_s = window["time_s"].to_numpy() - t0
    t_ms, r_mm, ar = t_s * 1000, window["r_eff_mm"].to_numpy(), window["ar"].to_numpy()
    fit = fit_growth(
        t_s, r_mm, min_points=options["min_points"], allow_richards=options["allow_richards"]
    )
    fit_record = fit.summary()
    meta.update(fit_record)
    if not fit.ok:
        meta.update(status="flagged", reason=f"growth fit: {fit.reason}")
    if np.isfinite(fit.tau_ms):
        model_ms = np.linspace(0, t_ms.max() if len(t_ms) else 1, 300)
        nu = fit.nu if fit.nu is not None else 1.0
        model_mm = growth_law_mm(model_ms / 1000, fit.r0_mm, fit.r1_mm, fit.tau_ms, nu=nu)
        meta["t_gvg_min_ms"] = gvg_min_ms(fit.r0_mm, fit.r1_mm, fit.tau_ms, nu=nu)
    turn = ar_turn(t_s, ar)
    turn_record = {"kind": turn.kind, "t_ms": turn.t_ms}
    meta.update(
        ar_turn_kind=turn.kind,
        t_ar_turn_ms=turn.t_ms,
        t_ar_turn_se_ms=turn.t_se_ms,
        ar_at_turn=turn.ar_at_turn,
        ar_noise_sd=turn.noise_sd,
        ar_turn_reason=turn.reason,
    )
    contiguous = len(window) > 1 and np.all(np.diff(window["frame"].to_numpy()) == 1)
    if contiguous:
        gvg = gvg_from_data(t_s, r_mm)
        meta.update(t_gvg_min_data_ms=gvg.t_min_ms, gvg_data_reason=gvg.reason)
    meta.update(n_growth_frames=len(window), growth_t0_movie_s=t0)

write_json(snakemake.output.meta, meta)
fig = plots.growth(
    t_ms,
    r_mm,
    ar,
    fit=fit_record,
    model_ms=model_ms,
    model_mm=model_mm,
    turn=turn_record,
    sample=snakemake.wildcards.sample,
)
save_figure(fig, snakemake.output.figure)
log.info("status %s %s", meta["status"], meta["reason"])
