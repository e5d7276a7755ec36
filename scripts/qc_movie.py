"""QC overlay movie of one sample: growth window, outline and ellipse, quality colours."""

from pathlib import Path

import pandas as pd

from cavrheo.io import open_log, read_json, timed_stage
from cavrheo.qc_movie import write_qc_movie

log = open_log(snakemake.log[0], "qc_movie")
p = snakemake.params
meta_path = Path(snakemake.input.meta)
meta = read_json(meta_path) if meta_path.is_file() else {}
try:
    frames = pd.read_csv(snakemake.input.frames)
except (OSError, ValueError) as err:  # an empty or broken table: a status movie
    log.error("cannot read %s: %s", snakemake.input.frames, err)
    frames = pd.DataFrame()
with timed_stage(log, "qc_movie"):
    result = write_qc_movie(
        snakemake.input.movie,
        frames,
        snakemake.output.movie,
        fps=p.camera["fps"],
        um_per_px=p.camera["um_per_px"],
        meta=meta,
        outlines=snakemake.input.get("outlines"),
        sample=snakemake.wildcards.sample,
        margin_frames=p.options["margin_frames"],
        max_width_px=p.options["max_width_px"],
        crf=p.options["crf"],
        movie_fps=p.options["fps"],
    )
log.info("%s: %s", snakemake.output.movie, result)
