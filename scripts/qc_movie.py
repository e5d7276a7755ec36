"""QC overlay movie of one sample: growth window, outline and ellipse, quality colours."""

import pandas as pd

from cavrheo.io import manifest_paths, open_log, read_json, timed_stage
from cavrheo.qc_movie import write_qc_movie

log = open_log(snakemake.log[0], "qc_movie")
p = snakemake.params
segment = manifest_paths(snakemake.input.segment)  # the segment job's files (cavrheo.io)
meta = read_json(segment["meta"]) if segment["meta"].is_file() else {}
try:
    frames = pd.read_csv(segment["frames"])
except (OSError, ValueError) as err:  # an empty or broken table: a status movie
    log.error("cannot read %s: %s", segment["frames"], err)
    frames = pd.DataFrame()
with timed_stage(log, "qc_movie"):
    result = write_qc_movie(
        snakemake.input.movie,
        frames,
        snakemake.output.movie,
        fps=p.camera["fps"],
        um_per_px=p.camera["um_per_px"],
        meta=meta,
        outlines=segment["outlines"],
        sample=snakemake.wildcards.sample,
        margin_frames=p.options["margin_frames"],
        max_width_px=p.options["max_width_px"],
        crf=p.options["crf"],
        movie_fps=p.options["fps"],
    )
log.info("%s: %s", snakemake.output.movie, result)
