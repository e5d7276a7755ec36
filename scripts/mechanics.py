"""Wall stresses of one sample: RP terms from the growth law against the chosen
mechanics level (closed form, 1D FE or 2D axisymmetric FE), with the measured pressure."""

import pandas as pd

from cavrheo.io import open_log, read_json, write_csv, write_json
from cavrheo.sidecar import with_fitted_materials
from cavrheo.wall_stress import sample_wall_stresses

log = open_log(snakemake.log[0], "mechanics")
material = dict(snakemake.params.material)
if snakemake.input.get("fitted"):
    fitted = read_json(snakemake.input.fitted)
    material = with_fitted_materials(material, fitted, snakemake.params.gel)
    log.info("using fitted materials: %s", material)
table, meta = sample_wall_stresses(
    read_json(snakemake.input.kinetics),
    read_json(snakemake.input.align),
    pd.read_csv(snakemake.input.frames),
    pd.read_csv(snakemake.input.pressure),
    material=material,
    options=snakemake.params.options,
    rayleigh_plesset=snakemake.params.rayleigh_plesset,
    logger=log,
)
write_csv(snakemake.output.table, table)
write_json(snakemake.output.meta, meta)
log.info(
    "%s: model %s (%s)", snakemake.wildcards.sample, meta["model"], meta.get("model_reason", "")
)
log.info("level error estimates: %s", meta.get("level_error_estimates"))
log.info("status %s %s", meta["status"], meta["reason"])
