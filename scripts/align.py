"""Align the Arduino clock to the movie clock by the collapse; initiation time."""

import pandas as pd

from cavrheo.alignment import align_sample, parse_override_s
from cavrheo.io import open_log, read_json, write_json

log = open_log(snakemake.log[0], "align")
meta = align_sample(
    read_json(snakemake.input.frames_meta),
    read_json(snakemake.input.pressure_meta),
    pd.read_csv(snakemake.input.frames),
    override_s=parse_override_s(snakemake.params.override_s),
)
write_json(snakemake.output.meta, meta)
log.info("offset %s s, t_init %s s (%s)", meta["offset_s"], meta["t_init_s"], meta["reason"])
