"""Align the Arduino clock to the movie clock by the collapse; initiation time."""

import math

import pandas as pd

from cavrheo.io import number, open_log, read_json, write_json
from cavrheo.pressure import align_clocks, initiation_time_s
from cavrheo.window import sample_growth_window

log = open_log(snakemake.log[0], "align")
movie = read_json(snakemake.input.frames_meta)
pressure = read_json(snakemake.input.pressure_meta)
frames = pd.read_csv(snakemake.input.frames)
override = snakemake.params.override_s
override_s = float(override) if override not in ("", None) and override == override else None

meta = {"status": "ok", "reason": "", "offset_s": math.nan, "t_init_s": math.nan}
fps = movie["fps"]
t_collapse_pressure = number(pressure.get("t_collapse_s"))
span = sample_growth_window(frames, movie)
t_collapse_movie = span.collapse_time_frames / fps
onset_frame = movie.get("onset_frame")
t_onset_movie = onset_frame / fps if onset_frame is not None else math.nan

if override_s is None and not (
    math.isfinite(t_collapse_pressure) and math.isfinite(t_collapse_movie)
):
    missing = "pressure collapse" if not math.isfinite(t_collapse_pressure) else "movie collapse"
    # When the log or the movie is the cause, its own reason already says so.
    upstream = movie["status"] == "failed" or pressure.get("status", "ok") != "ok"
    status = "failed" if movie["status"] == "failed" else "flagged"
    meta.update(status=status, reason="" if upstream else f"clocks not aligned: no {missing}")
else:
    alignment = align_clocks(
        t_collapse_pressure,
        t_collapse_movie,
        pressure_dt_s=1.0 / number(pressure.get("sample_rate_hz") or math.nan),
        frame_dt_s=1.0 / fps,
        override_s=override_s,
    )
    meta.update(
        offset_s=alignment.offset_s, offset_se_s=alignment.offset_se_s, method=alignment.method
    )
    initiation = initiation_time_s(
        number(pressure.get("t_start_s")),
        t_start_se_s=number(pressure.get("t_start_se_s")) or 0.0,
        t_first_detected_movie_s=t_onset_movie,
        alignment=alignment,
        frame_dt_s=1.0 / fps,
        t_onset_kink_s=number(pressure.get("t_onset_s")),
        t_onset_kink_se_s=number(pressure.get("t_onset_se_s")) or 0.0,
        onset_resolved=bool(pressure.get("onset_resolved")),
    )
    meta.update(
        t_init_s=initiation.t_init_s,
        t_init_se_s=initiation.t_init_se_s,
        t_onset_pressure_s=initiation.t_onset_pressure_s,
        t_init_method=initiation.method,
    )
    if not initiation.ok:
        meta.update(status="flagged", reason=f"initiation time: {initiation.reason}")
meta.update(t_collapse_movie_s=t_collapse_movie, t_onset_movie_s=t_onset_movie)
write_json(snakemake.output.meta, meta)
log.info("offset %s s, t_init %s s (%s)", meta["offset_s"], meta["t_init_s"], meta["reason"])
