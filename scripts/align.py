"""Align the Arduino clock to the movie clock by the collapse; initiation time."""

import math

import pandas as pd

from cavrheo import plots
from cavrheo.io import number, open_log, read_json, save_figure, write_json
from cavrheo.pressure import align_clocks, initiation_time_s

log = open_log(snakemake.log[0], "align")
movie = read_json(snakemake.input.frames_meta)
pressure = read_json(snakemake.input.pressure_meta)
frames = pd.read_csv(snakemake.input.frames)
trace = pd.read_csv(snakemake.input.pressure)
override = snakemake.params.override_s
override_s = float(override) if override not in ("", None) and override == override else None

meta = {"status": "ok", "reason": "", "offset_s": math.nan, "t_init_s": math.nan}
fps = movie["fps"]
t_collapse_pressure = number(pressure.get("t_collapse_s"))
collapse_frame = movie.get("collapse_frame")
t_collapse_movie = number(movie.get("collapse_time_s", math.nan))
if not math.isfinite(t_collapse_movie) and collapse_frame is not None:
    # First frame without the bubble: the collapse lies within the frame before it.
    t_collapse_movie = (collapse_frame - 0.5) / fps
onset_frame = movie.get("onset_frame")
t_onset_movie = onset_frame / fps if onset_frame is not None else math.nan

if override_s is None and not (
    math.isfinite(t_collapse_pressure) and math.isfinite(t_collapse_movie)
):
    missing = "pressure collapse" if not math.isfinite(t_collapse_pressure) else "movie collapse"
    status = (
        "flagged" if pressure["status"] != "failed" and movie["status"] != "failed" else "failed"
    )
    meta.update(status=status, reason=f"clocks not aligned: no {missing}")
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
    t_start = number(pressure.get("t_start_s"))
    if math.isfinite(t_onset_movie):
        meta["t_onset_pressure_s"] = t_onset_movie + alignment.offset_s
    meta["t_init_s"] = initiation_time_s(
        t_start_s=t_start,
        t_onset_movie_s=t_onset_movie,
        offset_s=alignment.offset_s,
        t_onset_pressure_s=number(pressure.get("t_onset_s")),
    )
meta.update(t_collapse_movie_s=t_collapse_movie, t_onset_movie_s=t_onset_movie)
write_json(snakemake.output.meta, meta)
fig = plots.aligned(
    trace,
    frames,
    offset_s=meta["offset_s"],
    sample=snakemake.wildcards.sample,
    t_onset_movie_s=t_onset_movie,
)
save_figure(fig, snakemake.output.figure)
log.info("offset %s s, t_init %s s (%s)", meta["offset_s"], meta["t_init_s"], meta["reason"])
