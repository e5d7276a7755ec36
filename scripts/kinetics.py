"""Growth-law fit, AR turn and GVG minimum of one sample's R_eff/AR series."""

import pandas as pd

from cavrheo.io import open_log, read_json, write_json
from cavrheo.kinetics import sample_kinetics

log = open_log(snakemake.log[0], "kinetics")
frames = pd.read_csv(snakemake.input.frames)
movie = read_json(snakemake.input.frames_meta)
meta = sample_kinetics(frames, movie, snakemake.params.options)
write_json(snakemake.output.meta, meta)
log.info("status %s %s", meta["status"], meta["reason"])
